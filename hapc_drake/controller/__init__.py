"""The controller: `make_controller(loaded)` builds the HAPC Diagram of the agents; the variants
(HAPC, HPC, EPC, FPC) and the reference path Q_ref it tracks. It does not know whether it
drives a simulation or the rig."""

from hapc_drake.controller.diagram import controller_bank, make_controller
from hapc_drake.controller.variants import VARIANT_FLAGS, Variant

__all__ = ["VARIANT_FLAGS", "Variant", "controller_bank", "make_controller"]
