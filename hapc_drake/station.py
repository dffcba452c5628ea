"""make_station: the subject side of the diagram, simulated or the rig, with identical ports
(the pattern of Drake's manipulation `MakeHardwareStation(scenario, hardware=...)`)."""

from pydrake.systems.framework import Diagram

from hapc_drake.config.scenario import LoadedScenario
from hapc_drake.ports import StationFault

__all__ = ["StationFault", "make_station"]


def make_station(loaded: LoadedScenario, hardware: bool = False) -> Diagram:
    """The station Diagram. Ports (hapc_drake.ports): joint.position, joint.velocity,
    exo.torque_measured, fes.delivered, station.fault out; exo.torque, fes.pulse_width in.
    The simulation adds sim.* diagnostic outputs."""
    if hardware:
        raise NotImplementedError("the rig station (RehaMove3 + Exo-H3 drivers) is not built yet")
    from hapc_drake.sim.station import make_sim_station  # deferred: the rig needs no plant

    return make_sim_station(loaded)
