"""make_sim_station: the simulated subject as a station Diagram with the port contract
(hapc_drake.ports): the MultibodyPlant (leg + exo), the FES muscles and the human."""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Adder, ConstantValueSource, Demultiplexer, Saturation

from hapc_drake.body.joint_stops import make_joint_stops
from hapc_drake.body.plant import (
    add_leg_plant,
    joint_index_maps,
    joint_limits,
    stop_inertias,
)
from hapc_drake.config.muscle_bank import MuscleBank
from hapc_drake.config.scenario import LoadedScenario
from hapc_drake.controller.reference_path import default_path
from hapc_drake.ports import JOINT_NAMES, N_JOINTS, StationFault
from hapc_drake.sim.fes_muscles import FesMuscles
from hapc_drake.sim.human import Human
from hapc_drake.sim.human_behaviour import cycle_schedule, intent_table
from hapc_drake.sim.muscle_geometry import subject_geometry, torque_tables

H3_TORQUE_LIMIT_NM = 50.0  # the H3 clamps its torque set-point to ±50 N·m


def make_sim_station(loaded: LoadedScenario) -> Diagram:
    """The simulation station: the port contract's ports plus sim.* diagnostic outputs
    (human torque and state, true muscle state, FES torque)."""
    s, subject = loaded.scenario, loaded.subject
    period = 1.0 / s.controller.rate_hz
    builder = DiagramBuilder()
    plant = add_leg_plant(builder, subject, s.plant)

    # The model declares its joints (and motors) in the port order, so the plant's state is
    # [q, v] in JOINT_NAMES order and no reordering is needed; check it rather than assume.
    q_index, v_index = joint_index_maps(plant)
    actuated = [plant.get_joint_actuator(i).joint().velocity_start()
                for i in plant.GetJointActuatorIndices()]
    order = np.arange(N_JOINTS)
    if not (np.array_equal(q_index, order) and np.array_equal(v_index, order)
            and np.array_equal(actuated, order) and plant.num_velocities() == N_JOINTS):
        raise RuntimeError(f"the leg model's joints are not in the port order {JOINT_NAMES}")
    joints = builder.AddNamedSystem("joint_state", Demultiplexer(2 * N_JOINTS, N_JOINTS))
    builder.Connect(plant.get_state_output_port(), joints.get_input_port())
    position, velocity = joints.get_output_port(0), joints.get_output_port(1)

    # Exoskeleton motors: the H3 clamp on the plant's joint actuators.
    limit = np.full(N_JOINTS, H3_TORQUE_LIMIT_NM)
    clamp = builder.AddNamedSystem("exo_clamp", Saturation(-limit, limit))
    builder.Connect(clamp.get_output_port(), plant.get_actuation_input_port())

    # Human and FES muscles act as generalised forces on the joints.
    path = default_path()
    tables = [intent_table(path, b, subject) for b in s.human.behaviours]
    schedule = cycle_schedule(s.human, s.seed)
    human = builder.AddNamedSystem("human", Human(s.human, tables, schedule, period))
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
        builder.Connect(plant.get_state_output_port(), system.GetInputPort("joint.state"))
    torques = [system.GetOutputPort("torque") for system in systems]
    total = builder.AddNamedSystem("joint_torque_sum", Adder(len(torques), N_JOINTS))
    for i, torque in enumerate(torques):
        builder.Connect(torque, total.get_input_port(i))
    builder.Connect(total.get_output_port(), plant.get_applied_generalized_force_input_port())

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
    return builder.Build()


def start_on_intention(station: Diagram, root_context) -> None:
    """Put the plant where the simulated patient intends to be at the start of their first
    cycle (the plant's dofs are in joint order)."""
    human = station.GetSubsystemByName("human")
    plant = station.GetSubsystemByName("plant")
    q0, v0, _ = human.intention(0.0, 0)
    plant.SetPositionsAndVelocities(plant.GetMyMutableContextFromRoot(root_context),
                                    np.concatenate([q0, v0]))
