"""make_sim_station: the simulated subject as a station Diagram with the port contract
(hapc_drake.ports): the MultibodyPlant (leg + exo), the FES muscles and the human."""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import (
    Adder,
    ConstantValueSource,
    ConstantVectorSource,
    Demultiplexer,
    DiscreteTimeIntegrator,
    MatrixGain,
    Saturation,
    TrajectorySource,
)

from hapc_drake.body.exo_h3 import H3_TORQUE_LIMIT_NM  # the H3 clamps its torque set-point
from hapc_drake.body.joint_stops import make_joint_stops
from hapc_drake.body.plant import (
    PELVIS_HEIGHT_M,
    SDF_JOINT,
    add_leg_plant,
    joint_index_maps,
    joint_limits,
    stop_inertias,
)
from hapc_drake.body.treadmill import (
    ANKLE_JOINTS,
    BELT_JOINT,
    GRAVITY_M_S2,
    RAIL_JOINT,
    exo_mass_kg,
    harness_force_n,
    stand_on_belt,
    treadmill_parts,
)
from hapc_drake.config.muscle_bank import MuscleBank
from hapc_drake.config.scenario import LoadedScenario
from hapc_drake.controller.reference_path import default_path
from hapc_drake.ports import JOINT_NAMES, N_JOINTS, StationFault
from hapc_drake.sim.fes_muscles import FesMuscles
from hapc_drake.sim.ground_reactions import BODY_STATE, GROUND_REACTIONS, GroundReactions
from hapc_drake.sim.human import Feedback, Human
from hapc_drake.sim.human_behaviour import cycle_schedule, intent_table
from hapc_drake.sim.muscle_geometry import subject_geometry, torque_tables
from hapc_drake.sim.walking_schedule import ankle_trajectory, belt_speed


def make_sim_station(loaded: LoadedScenario) -> Diagram:
    """The simulation station: the port contract's ports plus sim.* diagnostic outputs
    (human torque and state, true muscle state, FES torque)."""
    s, subject = loaded.scenario, loaded.subject
    period = 1.0 / s.controller.rate_hz
    builder = DiagramBuilder()
    plant = add_leg_plant(builder, subject, s.plant, s.treadmill, damping=tuple(
        subject.mass_kg * np.asarray(subject.reflex.damping_nm_s_per_rad_kg)))

    limit = np.full(N_JOINTS, H3_TORQUE_LIMIT_NM)
    clamp = builder.AddNamedSystem("exo_clamp", Saturation(-limit, limit))
    if s.treadmill.suspended:
        joint_state, applied = _suspended_wiring(builder, plant, clamp)
    else:
        joint_state, applied = _treadmill_wiring(builder, plant, clamp, loaded)
    joints = builder.AddNamedSystem("joint_state", Demultiplexer(2 * N_JOINTS, N_JOINTS))
    builder.Connect(joint_state, joints.get_input_port())
    position, velocity = joints.get_output_port(0), joints.get_output_port(1)

    # Human and FES muscles act as generalised forces on the joints.
    path = default_path()
    tables = [intent_table(path, b, subject, walking=not s.treadmill.suspended)
              for b in s.human.behaviours]
    schedule = cycle_schedule(s.human, s.seed)
    feedback = (Feedback.suspended(s.human) if s.treadmill.suspended
                else Feedback.walking(subject, period))
    human = builder.AddNamedSystem("human", Human(s.human, tables, schedule, period, feedback))
    channels = s.channels
    true_params = [loaded.true_muscle(c) for c in channels]
    bank = MuscleBank.from_params(channels, true_params)
    geometry = subject_geometry(subject)
    model_muscles = [geometry[p.model_muscle] for p in true_params]
    recruited = np.array([m.max_force * p.recruitment
                          for m, p in zip(model_muscles, true_params, strict=True)])
    muscles = builder.AddNamedSystem("fes_muscles", FesMuscles(
        bank, torque_tables(model_muscles, recruited), period_s=period,
        stim_frequency_hz=s.controller.stim_frequency_hz))
    systems = [human, muscles]
    if s.plant.time_step_s == 0.0:  # a continuous plant does not enforce its joint limits
        stops = builder.AddNamedSystem("joint_stops", make_joint_stops(
            *joint_limits(plant), *stop_inertias(subject, plant), period))
        systems.append(stops)
    for system in systems:
        builder.Connect(joint_state, system.GetInputPort("joint.state"))
    torques = [system.GetOutputPort("torque") for system in systems]
    total = builder.AddNamedSystem("joint_torque_sum", Adder(len(torques), N_JOINTS))
    for i, torque in enumerate(torques):
        builder.Connect(torque, total.get_input_port(i))
    builder.Connect(total.get_output_port(), applied)

    fault = builder.AddNamedSystem("fault", ConstantValueSource(
        AbstractValue.Make(StationFault())))

    builder.ExportInput(clamp.get_input_port(), "exo.torque")
    builder.ExportInput(muscles.GetInputPort("fes.pulse_width"), "fes.pulse_width")
    builder.ExportOutput(position, "joint.position")
    builder.ExportOutput(velocity, "joint.velocity")
    builder.ExportOutput(clamp.get_output_port(), "exo.torque_measured")
    builder.ExportOutput(muscles.GetOutputPort("fes.delivered"), "fes.delivered")
    builder.ExportOutput(fault.get_output_port(), "station.fault")
    builder.ExportOutput(human.GetOutputPort("torque"), "sim.human_torque")
    builder.ExportOutput(human.GetOutputPort("state"), "sim.human_state")
    builder.ExportOutput(muscles.GetOutputPort("true_state"), "sim.true_muscle_state")
    builder.ExportOutput(muscles.GetOutputPort("torque"), "sim.fes_torque")
    builder.ExportOutput(builder.GetSubsystemByName("scene_graph").get_query_output_port(),
                         "sim.geometry_query")  # for a MeshcatVisualizer (the live view)
    if s.treadmill.suspended:  # no ground; the pelvis held still, the ankles welded at 0
        grf = builder.AddNamedSystem("ground_reactions", ConstantVectorSource(
            np.zeros(GROUND_REACTIONS.size)))
        body = builder.AddNamedSystem("body_state", ConstantVectorSource(
            BODY_STATE.pack(pelvis_height=PELVIS_HEIGHT_M)))
    else:
        grf = builder.GetSubsystemByName("ground_reactions")
        body = builder.AddNamedSystem("body_state", MatrixGain(_rows(
            plant.num_multibody_states(), _body_rows(plant))))
        builder.Connect(plant.get_state_output_port(), body.get_input_port())
    builder.ExportOutput(grf.get_output_port(), "sim.ground_reactions")
    builder.ExportOutput(body.get_output_port(), "sim.body_state")
    return builder.Build()


def _rows(width: int, picks: list[int]) -> np.ndarray:
    """A selection matrix: row i picks entry picks[i] of a vector of `width`."""
    out = np.zeros((len(picks), width))
    out[np.arange(len(picks)), picks] = 1.0
    return out


def _body_rows(plant) -> list[int]:
    """Where BODY_STATE's entries (pelvis height m, ankles rad) are in the plant's state, in
    its order."""
    model = plant.GetBodyByName("pelvis").model_instance()
    parts = treadmill_parts(plant, model)
    return [parts.rail_q, *parts.ankle_q]


def _suspended_wiring(builder, plant, clamp):
    """The leg in the air: the plant's state is [q, v] in port order, the exo's clamp drives
    its motors; returns (joint state output, joint torque input)."""
    # The model declares its joints (and motors) in the port order, so the plant's state is
    # [q, v] in JOINT_NAMES order and no reordering is needed; check it rather than assume.
    q_index, v_index = joint_index_maps(plant)
    actuated = [plant.get_joint_actuator(i).joint().velocity_start()
                for i in plant.GetJointActuatorIndices()]
    order = np.arange(N_JOINTS)
    if not (np.array_equal(q_index, order) and np.array_equal(v_index, order)
            and np.array_equal(actuated, order) and plant.num_velocities() == N_JOINTS):
        raise RuntimeError(f"the leg model's joints are not in the port order {JOINT_NAMES}")
    builder.Connect(clamp.get_output_port(), plant.get_actuation_input_port())
    return plant.get_state_output_port(), plant.get_applied_generalized_force_input_port()


def _self_paced(builder, belt, grf, desired, gain: float, mass_kg: float, period_s: float):
    """A self-paced belt: its speed, from the `belt` source's, changes at `gain` (m/s² per body
    weight) times the feet's net fore-aft push, so it slows while the belt drags the feet
    back and speeds up while they push it on; held between 0 and twice the start speed."""
    start = -belt.get_output_port().Eval(belt.CreateDefaultContext())[1]
    push = np.zeros((1, GROUND_REACTIONS.size))
    push[0, GROUND_REACTIONS.fore_aft] = gain / (mass_kg * GRAVITY_M_S2)
    pushed = builder.AddNamedSystem("belt_push", MatrixGain(push))
    builder.Connect(grf.get_output_port(), pushed.get_input_port())
    change = builder.AddNamedSystem("belt_speed_change", DiscreteTimeIntegrator(1, period_s))
    builder.Connect(pushed.get_output_port(), change.get_input_port())
    held = builder.AddNamedSystem("belt_speed_range", Saturation([-start], [start]))
    builder.Connect(change.get_output_port(), held.get_input_port())
    to_desired = builder.AddNamedSystem("belt_desired_change", MatrixGain(
        np.array([[0.0], [-1.0]])))
    builder.Connect(held.get_output_port(), to_desired.get_input_port())
    total = builder.AddNamedSystem("belt_desired", Adder(2, 2))
    builder.Connect(belt.get_output_port(), total.get_input_port(0))
    builder.Connect(to_desired.get_output_port(), total.get_input_port(1))
    builder.Connect(total.get_output_port(), desired)


def _treadmill_wiring(builder, plant, clamp, loaded: LoadedScenario):
    """The walking patient: the joints picked out of the plant's state, their torques spread
    into its generalised forces beside the harness's, the exo's clamp on the hip and knee
    motors, the ankle motors on the schedule of the patient's gait phase and the belt at its
    speed; returns (joint state output, joint torque input)."""
    s, subject = loaded.scenario, loaded.subject
    model = plant.GetBodyByName("pelvis").model_instance()
    parts = treadmill_parts(plant, model)
    q_index, v_index = joint_index_maps(plant)
    nq, nv = plant.num_positions(), plant.num_velocities()
    pick = builder.AddNamedSystem("joint_pick", MatrixGain(_rows(
        nq + nv, [*q_index, *(nq + v_index)])))
    builder.Connect(plant.get_state_output_port(), pick.get_input_port())
    spread = builder.AddNamedSystem("joint_spread", MatrixGain(_rows(nv, list(v_index)).T))
    harness = np.zeros(nv)
    harness[parts.rail_v] = harness_force_n(s.treadmill, subject.mass_kg, exo_mass_kg(plant))
    forces = builder.AddNamedSystem("generalized_forces", Adder(2, nv))
    builder.Connect(spread.get_output_port(), forces.get_input_port(0))
    builder.Connect(builder.AddNamedSystem("harness", ConstantVectorSource(harness))
                    .get_output_port(), forces.get_input_port(1))
    builder.Connect(forces.get_output_port(), plant.get_applied_generalized_force_input_port())

    motors = [plant.get_joint_actuator(i) for i in plant.GetJointActuatorIndices(model)]
    names = [m.joint().name() for m in motors]
    exo = np.zeros((len(motors), N_JOINTS))
    for j, name in enumerate(JOINT_NAMES):
        exo[names.index(SDF_JOINT[name]), j] = 1.0
    to_motors = builder.AddNamedSystem("exo_motors", MatrixGain(exo))
    builder.Connect(clamp.get_output_port(), to_motors.get_input_port())
    builder.Connect(to_motors.get_output_port(), plant.get_actuation_input_port(model))
    schedule = cycle_schedule(s.human, s.seed)
    ankles = builder.AddNamedSystem("ankle_schedule", TrajectorySource(ankle_trajectory(
        schedule, 1.0 / s.controller.rate_hz, [names.index(a) for a in ANKLE_JOINTS],
        len(motors))))
    builder.Connect(ankles.get_output_port(), plant.get_desired_state_input_port(model))
    grf = builder.AddNamedSystem("ground_reactions", GroundReactions(plant))
    builder.Connect(plant.get_contact_results_output_port(), grf.get_input_port())
    belt = builder.AddNamedSystem("belt_speed", ConstantVectorSource(
        [0.0, -belt_speed(loaded)]))
    if s.treadmill.self_paced:
        _self_paced(builder, belt, grf, plant.get_desired_state_input_port(parts.belt),
                    s.treadmill.self_paced_gain, subject.mass_kg, 1.0 / s.controller.rate_hz)
    else:
        builder.Connect(belt.get_output_port(), plant.get_desired_state_input_port(parts.belt))
    builder.Connect(builder.AddNamedSystem("belt_feed_forward", ConstantVectorSource([0.0]))
                    .get_output_port(), plant.get_actuation_input_port(parts.belt))
    return pick.get_output_port(), spread.get_input_port()


def start_on_intention(station: Diagram, root_context) -> None:
    """Put the plant where the simulated patient intends to be at the start of their first
    cycle; on the treadmill with the ankles on their schedule, the belt at its speed and the
    pelvis at the height where the lower sole touches the belt."""
    human = station.GetSubsystemByName("human")
    plant = station.GetSubsystemByName("plant")
    context = plant.GetMyMutableContextFromRoot(root_context)
    q0, v0, _ = human.intention(0.0, 0)
    q_index, v_index = joint_index_maps(plant)
    q, v = plant.GetPositions(context), plant.GetVelocities(context)
    q[q_index], v[v_index] = q0, v0
    plant.SetPositions(context, q)
    plant.SetVelocities(context, v)
    if plant.HasJointNamed(RAIL_JOINT):
        model = plant.GetBodyByName("pelvis").model_instance()
        ankles = station.GetSubsystemByName("ankle_schedule")
        start = ankles.get_output_port().Eval(ankles.GetMyContextFromRoot(root_context))
        motors = [plant.get_joint_actuator(i) for i in plant.GetJointActuatorIndices(model)]
        names = [m.joint().name() for m in motors]
        for name in ANKLE_JOINTS:
            plant.GetJointByName(name, model).set_angle(context, start[names.index(name)])
        stand_on_belt(plant, context)
        belt = station.GetSubsystemByName("belt_speed")
        desired = belt.get_output_port().Eval(belt.GetMyContextFromRoot(root_context))
        plant.GetJointByName(BELT_JOINT).set_translation_rate(context, desired[1])
