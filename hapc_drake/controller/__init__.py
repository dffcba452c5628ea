"""The controller: `make_controller(loaded)` builds the HAPC Diagram of the agents and
`connect_station` wires it to a station by port name; the variants
(HAPC, HPC, EPC, FPC) and the reference path Q_ref it tracks. It does not know whether it
drives a simulation or the rig."""

from hapc_drake.controller.diagram import (
    CONTROLLER_INPUTS,
    connect_station,
    controller_bank,
    make_controller,
)
from hapc_drake.controller.variants import VARIANT_FLAGS, Variant

__all__ = ["CONTROLLER_INPUTS", "VARIANT_FLAGS", "Variant", "connect_station", "controller_bank",
           "make_controller"]
