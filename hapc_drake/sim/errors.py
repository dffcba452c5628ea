"""The simulation's own error, importable without Drake (the CLI turns it into one line)."""


class SimulationDivergedError(RuntimeError):
    """The simulated legs left any physical range (or the plant's solver failed): the run is
    stopped and nothing is written."""
