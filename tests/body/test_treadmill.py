"""The treadmill: its plant parts against hand-derived values, the ground reactions balancing
the weight the harness leaves on the legs, the bundled walking table against its derivation,
the deficits, and the walking station's start."""

import dataclasses as dc
from pathlib import Path

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from hapc_drake.body.plant import add_leg_plant
from hapc_drake.body.treadmill import (
    FOOT_BODIES,
    GRAVITY_M_S2,
    exo_mass_kg,
    harness_force_n,
    sole_height,
    treadmill_parts,
)
from hapc_drake.config.data_files import models_dir
from hapc_drake.config.scenario import (
    Behaviour,
    Deficit,
    PlantConfig,
    TreadmillConfig,
    load_scenario,
)
from hapc_drake.config.subject import Subject
from hapc_drake.config.typed_yaml import ConfigError
from hapc_drake.sim.ground_reactions import GroundReactions
from hapc_drake.sim.human_behaviour import deficit_scale
from hapc_drake.sim.station import make_sim_station, start_on_intention
from hapc_drake.sim.walking import WALKING_FILE, walking_table
from tests.helpers import high_low_error_with

REFERENCE = Path(__file__).resolve().parents[3] / "shared" / "reference"
WALKING = TreadmillConfig(suspended=False)


def test_harness_force_by_hand():
    # 30 % of an 80 kg subject and the H3's own 11 kg: (24 + 11) kg × 9.81 m/s²
    config = dc.replace(WALKING, body_weight_support=0.3)
    assert harness_force_n(config, 80.0, 11.0) == pytest.approx(35.0 * 9.81)


def test_treadmill_plant_parts():
    builder = DiagramBuilder()
    plant = add_leg_plant(builder, Subject(height_m=1.80), PlantConfig(time_step_s=0.01),
                          WALKING)
    model = plant.GetBodyByName("pelvis").model_instance()
    parts = treadmill_parts(plant, model)
    # hips, knees, ankles, the pelvis's rail and the belt: one dof each
    assert plant.num_positions() == plant.num_velocities() == 8
    # H3 links: 2 × (3 + 2.5) kg
    assert exo_mass_kg(plant) == pytest.approx(11.0)
    # standing straight, the soles are below the pelvis origin by the hip's 0.0661 m, the
    # femur's 0.3958 m, the tibia's 0.43 m and the spheres' 0.067 m under the ankle
    assert parts.pelvis_height_at_zero_m == pytest.approx(0.0661 + 0.3958 + 0.43 + 0.067,
                                                          abs=2e-3)
    # the whole body is on the plant: the legs, the H3 and the upper body on the pelvis
    total = plant.CalcTotalMass(plant.CreateDefaultContext(), [model])
    assert total == pytest.approx(80.0 + 11.0, rel=1e-6)


@pytest.mark.parametrize("support", [0.0, 0.4])
def test_standing_feet_carry_the_weight_the_harness_leaves(support):
    """Legs held straight by stiff servos, the belt still: after settling, the ground's
    vertical force on the two feet is (1 − support)·m·g (the H3's weight is the harness's)."""
    config = dc.replace(WALKING, body_weight_support=support)
    subject = Subject(mass_kg=70.0, height_m=1.75)
    builder = DiagramBuilder()
    plant = add_leg_plant(builder, subject, PlantConfig(time_step_s=0.005), config,
                          servo=(3000.0, 60.0, 1000.0))
    model = plant.GetBodyByName("pelvis").model_instance()
    parts = treadmill_parts(plant, model)
    motors = plant.get_desired_state_input_port(model).size() // 2
    for port, size in ((plant.get_desired_state_input_port(model), 2 * motors),
                       (plant.get_desired_state_input_port(parts.belt), 2),
                       (plant.get_actuation_input_port(model), motors),
                       (plant.get_actuation_input_port(parts.belt), 1)):
        builder.Connect(builder.AddSystem(ConstantVectorSource(np.zeros(size)))
                        .get_output_port(), port)
    harness = np.zeros(plant.num_velocities())
    harness[parts.rail_v] = harness_force_n(config, subject.mass_kg, exo_mass_kg(plant))
    builder.Connect(builder.AddSystem(ConstantVectorSource(harness)).get_output_port(),
                    plant.get_applied_generalized_force_input_port())
    grf = builder.AddSystem(GroundReactions(plant))
    builder.Connect(plant.get_contact_results_output_port(), grf.get_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant.GetJointByName("pelvis_height").set_translation(plant_context,
                                                          parts.pelvis_height_at_zero_m)
    simulator.AdvanceTo(1.5)
    forces = grf.get_output_port().Eval(grf.GetMyContextFromRoot(context))
    weight = (1.0 - support) * subject.mass_kg * GRAVITY_M_S2
    assert forces[0] + forces[1] == pytest.approx(weight, rel=0.01)
    assert forces[0] == pytest.approx(forces[1], rel=0.02)  # symmetric stance
    # fore-aft: the rail holds the pelvis and its pitch, so the feet's friction is statically
    # indeterminate (set by the contact compliance); it stays small
    assert abs(forces[2]) + abs(forces[3]) < 0.05 * weight


def test_walking_table_balances_the_weight():
    """Over a cycle the two feet together carry the body's weight on average (the pelvis
    neither rises nor sinks from cycle to cycle): the right foot's mean force, twice."""
    table = walking_table()
    assert 2.0 * table.grf_vertical.mean() == pytest.approx(1.0, abs=0.02)
    # the left foot is the right half a cycle later: never both feet in the air
    both = table.grf_vertical + table.at(table.grf_vertical, table.phase + 0.5)
    assert both.min() > 0.3


def test_bundled_walking_table_is_its_derivation():
    if not (REFERENCE / "subject01_walk_IK.mot").is_file():
        pytest.skip(f"{REFERENCE}: the reference motion is not here")
    import importlib.util

    tool = Path(__file__).resolve().parents[2] / "tools" / "derive_walking_torques.py"
    spec = importlib.util.spec_from_file_location("derive_walking_torques", tool)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    from hapc_drake.sim.walking import derive_walking

    ankle = module.ankle_schedule(module.read_mot(REFERENCE / "subject01_walk_IK.mot"))
    _, text = derive_walking(ankle, source="subject01_walk_IK.mot")
    assert text == (models_dir() / WALKING_FILE).read_text(encoding="utf-8")


def test_deficit_scale_by_hand():
    behaviour = Behaviour(deficits=[
        Deficit(joint="knee", action="extension", phase=0.2, width=0.1, strength=0.4),
        Deficit(joint="knee", action="extension", phase=0.2, width=0.1, strength=0.5),
        Deficit(joint="hip", action="flexion", phase=0.7, width=0.1, strength=0.0)])
    phase = np.array([0.2, 0.25, 0.5, 0.7, 0.2])
    extension = deficit_scale(behaviour, phase, "extension")
    flexion = deficit_scale(behaviour, phase, "flexion")
    # right knee (column 1): the two deficits multiply, 0.4·0.5 at the centre; half-way to
    # the window's edge each raised cosine is 0.5: (1 − 0.6·0.5)(1 − 0.5·0.5) = 0.525; outside
    # the window 1. The left knee (column 3) is half a cycle behind: at 0.7 it is at its 0.2.
    assert extension[:, 1] == pytest.approx([0.2, 0.525, 1.0, 1.0, 0.2])
    assert extension[:, 3] == pytest.approx([1.0, 1.0, 1.0, 0.2, 1.0])
    assert extension[:, 0] == pytest.approx(np.ones(5))  # no hip extension deficit
    # hip flexion gone at the right leg's 0.7 and at the left's (the right's 0.2)
    assert flexion[:, 0] == pytest.approx([1.0, 1.0, 1.0, 0.0, 1.0])
    assert flexion[:, 2] == pytest.approx([0.0, 0.5, 1.0, 1.0, 0.0])
    assert flexion[:, 1] == pytest.approx(np.ones(5))  # knee flexion untouched


def _walking(tmp_path, **plant):
    return high_low_error_with(tmp_path / "walking.yaml", "treadmill: {suspended: false}",
                               "plant: {" + ", ".join(f"{k}: {v}" for k, v in plant.items()) + "}")


def test_treadmill_needs_the_discrete_plant(tmp_path):
    with pytest.raises(ConfigError) as err:
        load_scenario(str(_walking(tmp_path, time_step_s=0.0)))
    assert err.value.field == "plant.time_step_s"
    assert "treadmill" in err.value.problem


def test_walking_station_starts_with_a_sole_on_the_belt(tmp_path):
    loaded = load_scenario(str(_walking(tmp_path, time_step_s=0.01)))
    station = make_sim_station(loaded)
    for port in ("joint.position", "joint.velocity", "exo.torque_measured", "fes.delivered",
                 "sim.ground_reactions", "sim.body_state"):
        assert station.HasOutputPort(port)
    context = station.CreateDefaultContext()
    start_on_intention(station, context)
    plant = station.GetSubsystemByName("plant")
    plant_context = plant.GetMyContextFromRoot(context)
    soles = [sole_height(plant, plant_context, foot) for foot in FOOT_BODIES]
    assert min(soles) == pytest.approx(0.0, abs=1e-9)
    belt = plant.GetJointByName("belt").get_translation_rate(plant_context)
    assert belt < -0.5  # the belt runs back at about the subject's walking speed


def test_self_paced_belt_follows_the_push_by_hand():
    """A steady net push of the feet of 0.1 body weight forward speeds the belt up at
    gain × 0.1 m/s² from its start speed, until it reaches twice the start."""
    from pydrake.systems.primitives import PassThrough

    from hapc_drake.sim.ground_reactions import GROUND_REACTIONS
    from hapc_drake.sim.station import _self_paced

    mass, gain, start, dt = 70.0, 3.0, 1.2, 0.01
    builder = DiagramBuilder()
    belt = builder.AddSystem(ConstantVectorSource([0.0, -start]))
    push = 0.1 * mass * GRAVITY_M_S2
    grf = builder.AddSystem(ConstantVectorSource(GROUND_REACTIONS.pack(
        vertical=[400.0, 300.0], fore_aft=[0.75 * push, 0.25 * push], cop=[0.1, -0.2])))
    desired = builder.AddSystem(PassThrough(2))
    _self_paced(builder, belt, grf, desired.get_input_port(), gain, mass, dt)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    for t, speed in ((0.0, start), (1.0, start + gain * 0.1 * 1.0),
                     (10.0, 2.0 * start)):  # 1.2 + 0.3 t, held at 2.4 m/s
        simulator.AdvanceTo(t)
        value = desired.get_output_port().Eval(desired.GetMyContextFromRoot(context))
        assert value[0] == 0.0
        assert -value[1] == pytest.approx(speed, abs=gain * 0.1 * dt + 1e-9)
