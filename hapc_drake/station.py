"""make_station: the subject side of the diagram, simulated or the rig, with identical ports
(the pattern of Drake's manipulation `MakeHardwareStation(scenario, hardware=...)`)."""

from pydrake.systems.framework import Diagram

from hapc_drake.config.scenario import LoadedScenario
from hapc_drake.ports import StationFault

__all__ = ["StationFault", "make_station"]


def make_station(loaded: LoadedScenario, hardware: bool = False) -> Diagram:
    """The station Diagram. Ports (hapc_drake.ports): joint.position, joint.velocity,
    exo.torque_measured, fes.delivered, station.fault out; exo.torque, fes.pulse_width in.
    The simulation adds sim.* diagnostic outputs, the rig rig.* ones.

    With hardware=True the devices the scenario's `rig` block names are opened (or emulated,
    per `rig.emulate`); `hapc_drake.rig.station.rig_devices(station)` returns them, to be shut
    down by the caller. A session (`hapc rig`, `hapc_drake.rig.session.run_session`) does all
    of that itself."""
    if hardware:
        from hapc_drake.config.scenario import validate_rig
        from hapc_drake.rig.station import make_rig_station, open_devices

        validate_rig(loaded.scenario, loaded.scenario_file, loaded.subject)
        return make_rig_station(loaded, open_devices(loaded))
    from hapc_drake.sim.station import make_sim_station  # deferred: the rig needs no plant

    return make_sim_station(loaded)
