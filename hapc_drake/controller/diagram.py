"""make_controller: the HAPC controller Diagram (PathTracker → GaitFSM → FesController,
ExoController ← BandAdapter). It neither knows nor cares whether it drives a simulation."""

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import ZeroOrderHold

from hapc_drake.agents.band_adapter import BandAdapter
from hapc_drake.agents.exo_controller import ExoController
from hapc_drake.agents.fes_controller import FesController
from hapc_drake.agents.gait_fsm import GaitFSM
from hapc_drake.agents.path_tracker import TRACKING, PathTracker
from hapc_drake.body.plant import joint_inertias
from hapc_drake.config.muscle_bank import MuscleBank
from hapc_drake.config.scenario import LoadedScenario
from hapc_drake.controller.reference_path import default_path
from hapc_drake.controller.variants import VARIANT_FLAGS
from hapc_drake.ports import N_JOINTS, STATION_INPUTS

# The station outputs the controller reads (hapc_drake.ports), by the same names.
CONTROLLER_INPUTS = ("joint.position", "joint.velocity")


def controller_bank(loaded: LoadedScenario) -> MuscleBank:
    """The controller's muscle model: the subject file's (estimated) parameters."""
    channels = loaded.scenario.channels
    return MuscleBank.from_params(channels, [loaded.subject.muscles[c] for c in channels])


def make_controller(loaded: LoadedScenario) -> Diagram:
    """The controller Diagram with inputs CONTROLLER_INPUTS (joint.position, rad, for the path
    error; joint.velocity, rad/s, for the exo's rate of it) and outputs exo.torque,
    fes.pulse_width plus telemetry (tracking, gait, exo.telemetry, fes.telemetry, fes.fitness,
    r_fesb)."""
    s = loaded.scenario
    c = s.controller
    flags = VARIANT_FLAGS[c.variant]
    period = 1.0 / c.rate_hz
    r_db, r_fesb0 = np.deg2rad(c.r_db_deg), np.deg2rad(c.r_fesb0_deg)
    normaliser = np.deg2rad(c.ilc_normaliser_deg)
    bank = controller_bank(loaded)
    fes_joints = np.zeros(N_JOINTS, dtype=bool)
    if flags.fes:
        fes_joints[bank.joint] = True

    builder = DiagramBuilder()
    tracker = builder.AddNamedSystem("path_tracker", PathTracker(
        default_path().points, np.deg2rad(c.path_tie_tolerance_deg)))
    # The tracker's memory: its output as the agents used it at the last tick (logged too).
    hold = builder.AddNamedSystem("tracking_hold", ZeroOrderHold(period, TRACKING.size))
    builder.Connect(tracker.GetOutputPort("tracking"), hold.get_input_port())
    builder.Connect(hold.get_output_port(), tracker.GetInputPort("tracking.previous"))
    fsm = builder.AddNamedSystem("gait_fsm", GaitFSM(c.stance_fraction, period))
    fes = builder.AddNamedSystem("fes_controller", FesController(
        bank, period_s=period, r_db=r_db, r_fesb0=r_fesb0, normaliser=normaliser, phi=c.phi_f,
        gamma0=c.gamma0, stim_frequency_hz=c.stim_frequency_hz, enabled=flags.fes,
        adaptive=flags.adapt_fes))
    exo = builder.AddNamedSystem("exo_controller", ExoController(
        joint_inertias(loaded.subject), fes_joints, period_s=period, r_db=r_db,
        normaliser=normaliser, phi=c.phi_e, K0=c.k0_nm_per_rad,
        torque_limit=c.exo_torque_limit_nm, enabled=flags.exo, adaptive=flags.adapt_exo,
        rate=c.exo_rate))
    band = builder.AddNamedSystem("band_adapter", BandAdapter(
        bank.size, r_fesb0, r_db, period_s=period, adaptive=flags.adapt_band and flags.fes))

    builder.ExportInput(tracker.GetInputPort("joint.position"), "joint.position")
    builder.ExportInput(exo.GetInputPort("joint.velocity"), "joint.velocity")
    tracking = tracker.GetOutputPort("tracking")
    for system in (fsm, fes, exo):
        builder.Connect(tracking, system.GetInputPort("tracking"))
    for system in (fes, exo):
        builder.Connect(fsm.GetOutputPort("gait"), system.GetInputPort("gait"))
    builder.Connect(fes.GetOutputPort("fitness"), band.GetInputPort("fitness"))
    builder.Connect(band.GetOutputPort("r_fesb"), exo.GetInputPort("r_fesb"))

    builder.ExportOutput(exo.GetOutputPort("exo.torque"), "exo.torque")
    builder.ExportOutput(fes.GetOutputPort("fes.pulse_width"), "fes.pulse_width")
    builder.ExportOutput(hold.get_output_port(), "tracking")
    builder.ExportOutput(fsm.GetOutputPort("gait"), "gait")
    builder.ExportOutput(exo.GetOutputPort("telemetry"), "exo.telemetry")
    builder.ExportOutput(fes.GetOutputPort("telemetry"), "fes.telemetry")
    builder.ExportOutput(fes.GetOutputPort("fitness"), "fes.fitness")
    builder.ExportOutput(band.GetOutputPort("r_fesb"), "r_fesb")
    return builder.Build()


def connect_station(builder: DiagramBuilder, station: Diagram, controller: Diagram) -> None:
    """Wire a station and the controller by port name: the joints the controller reads
    (CONTROLLER_INPUTS) and the commands it sends (STATION_INPUTS)."""
    for name in CONTROLLER_INPUTS:
        builder.Connect(station.GetOutputPort(name), controller.GetInputPort(name))
    for name in STATION_INPUTS:
        builder.Connect(controller.GetOutputPort(name), station.GetInputPort(name))
