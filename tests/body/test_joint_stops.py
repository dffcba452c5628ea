"""The continuous plant's end stops (hapc_drake.body.joint_stops): the law by hand, and the
joints held at their limits by the stops as by the discrete solver's own limits."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from hapc_drake.body.joint_stops import make_joint_stops
from hapc_drake.body.plant import (
    add_leg_plant,
    apply_integrator,
    joint_index_maps,
    joint_limits,
    stop_inertias,
)
from hapc_drake.config.scenario import PlantConfig
from hapc_drake.config.subject import Subject

DT = 0.01
LOWER, UPPER = np.array([-0.5, -0.1]), np.array([1.8, 1.8])
INERTIA = np.array([1.0, 0.2])  # kg·m²


def stop_torque(q, v) -> np.ndarray:
    """The stops' torque for one state, sampled at a tick (t = 0)."""
    stops = make_joint_stops(LOWER, UPPER, INERTIA, INERTIA, DT)
    simulator = Simulator(stops)
    stops.GetInputPort("joint.state").FixValue(simulator.get_mutable_context(),
                                               np.concatenate([q, v]))
    simulator.AdvanceTo(1e-4)  # the tick at t = 0 has sampled the state
    return stops.GetOutputPort("torque").Eval(simulator.get_context())


def test_stop_torque_by_hand():
    # knee at −0.08 rad moving at −4 rad/s: p = −0.08 − 1.5·0.01·4 = −0.14, 0.04 past −0.1
    # → (0.2 / 0.01²)·0.04 = 80 N·m of extension stop; the hip stays inside: 0
    np.testing.assert_allclose(stop_torque([0.0, -0.08], [0.0, -4.0]), [0.0, 80.0])
    # hip at 1.79 rad flexing at 2 rad/s: p = 1.82, 0.02 past 1.8 → −(1/1e-4)·0.02
    np.testing.assert_allclose(stop_torque([1.79, 0.0], [2.0, 0.0]), [-200.0, 0.0])
    # past the limit but leaving fast enough: no pull
    np.testing.assert_allclose(stop_torque([-0.51, -0.11], [2.0, 2.0]), [0.0, 0.0])
    # resting 0.001 rad past the limit: pushed back, (0.2/1e-4)·0.001 = 2 N·m
    np.testing.assert_allclose(stop_torque([0.0, -0.101], [0.0, 0.0]), [0.0, 2.0], rtol=1e-9)
    # on the limit, at rest: nothing yet
    np.testing.assert_allclose(stop_torque([-0.5, -0.1], [0.0, 0.0]), [0.0, 0.0])


def test_a_joint_reaching_its_stop_comes_to_rest_on_it_in_two_ticks():
    """Deadbeat: a unit inertia arriving at 1 rad/s, 0.01 rad from its limit, held by the
    sampled stop torque (exact integration of a constant torque over each tick)."""
    q, v, inertia = -0.09, -1.0, 0.2
    positions = []
    for _ in range(4):
        tau = stop_torque([0.0, q], [0.0, v])[1]
        q, v = q + DT * v + 0.5 * DT**2 * tau / inertia, v + DT * tau / inertia
        positions.append(q)
    np.testing.assert_allclose(positions[1:], -0.1, atol=1e-12)  # on the limit from tick 2
    assert positions[0] >= -0.1 - 0.005  # at most 0.005 rad past it on the way


@pytest.mark.parametrize("plant_config", [PlantConfig(time_step_s=0.005), PlantConfig()],
                         ids=["discrete SAP 5 ms (its own limits)", "continuous + stops"])
def test_h3_joint_ranges_and_limits_hold(plant_config):
    builder = DiagramBuilder()
    plant = add_leg_plant(builder, Subject(), plant_config)
    lower, upper = joint_limits(plant)
    np.testing.assert_allclose(np.rad2deg(lower), [-30, -5, -30, -5], atol=1e-4)
    np.testing.assert_allclose(np.rad2deg(upper), [105, 105, 105, 105], atol=1e-4)
    if plant_config.time_step_s == 0.0:
        stops = builder.AddSystem(make_joint_stops(lower, upper,
                                                   *stop_inertias(Subject(), plant), DT))
        builder.Connect(plant.get_state_output_port(), stops.GetInputPort("joint.state"))
        builder.Connect(stops.GetOutputPort("torque"),
                        plant.get_applied_generalized_force_input_port())
    # the exo motors push every joint hard towards a limit for 2 s (50 N·m cannot lift the
    # straight leg to 105° hip flexion, so the hips are pushed into extension)
    push = builder.AddSystem(ConstantVectorSource([-50.0, 50.0, -50.0, -50.0]))
    builder.Connect(push.get_output_port(), plant.get_actuation_input_port())
    simulator = Simulator(builder.Build())
    apply_integrator(simulator, plant_config)
    context = plant.GetMyContextFromRoot(simulator.get_context())
    worst_over = 0.0
    for t in np.arange(DT, 2.0, DT):
        simulator.AdvanceTo(t)
        q = plant.GetPositions(context)[joint_index_maps(plant)[0]]
        worst_over = max(worst_over, np.max(q - upper), np.max(lower - q))
    if plant_config.time_step_s > 0.0:
        assert worst_over < np.deg2rad(1.0)  # the limits hold (within SAP's compliance)
        np.testing.assert_allclose(np.rad2deg(q), [-30, 105, -30, -5], atol=0.5)
    else:
        # A steady push u holds a joint u·dt²/I past its stop (the stop's stiffness is I/dt²):
        # 50 N·m alone would be 0.29° at the right hip (I = 0.99 kg·m²) and 0.48° at the right
        # knee's flexion stop (0.59); gravity takes some of it. The right leg (one joint at
        # each stop) comes to rest between its stops and those depths.
        lower_inertia, upper_inertia = stop_inertias(Subject(), plant)
        held = np.rad2deg(50.0 * DT**2 / np.array([lower_inertia[0], upper_inertia[1]]))
        hip, knee = np.rad2deg(q[:2])
        assert -30 - held[0] - 0.1 <= hip <= -30 + 0.1
        assert 105 - 0.1 <= knee <= 105 + held[1] + 0.1
        # The left leg has both joints pushed into their stops at once, which these per-joint
        # stops do not resolve together: its hip and knee take turns leaving their stops
        # (README: joint stops), never more than 2.5° past.
        assert worst_over < np.deg2rad(2.5)
