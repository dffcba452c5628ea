"""The simulated subject: plant (scaling, joint limits), human, FES muscles, and the station's
and controller's port contract."""

import numpy as np
import pytest

from hapc_drake.body.plant import (
    REFERENCE_MASS_KG,
    scaled_model_sdf,
)
from hapc_drake.config.muscle_bank import MuscleBank
from hapc_drake.config.subject import Subject
from hapc_drake.config.typed_yaml import ConfigError
from hapc_drake.controller import make_controller
from hapc_drake.controller.reference_path import default_path
from hapc_drake.sim.fes_muscles import FesMuscles
from hapc_drake.sim.human import Feedback, Human
from hapc_drake.sim.human_behaviour import cycle_schedule, intent_table
from hapc_drake.sim.muscle_geometry import load_geometry, torque_tables
from hapc_drake.station import make_station
from tests.helpers import tick

DT = 0.01
STRENGTH = np.array([100.0, 60.0, 100.0, 60.0])  # the bundled scenario, [hip, knee] per leg


def test_model_scaling_to_the_subject():
    heavy = scaled_model_sdf(Subject(mass_kg=2 * REFERENCE_MASS_KG, height_m=1.80))
    tall = scaled_model_sdf(Subject(mass_kg=REFERENCE_MASS_KG, height_m=1.98))
    assert "<mass>18.6028</mass>" in heavy  # femur 9.3014 kg doubled
    assert "<mass>3</mass>" in heavy  # exoskeleton thigh link keeps its own mass
    assert "0 -0.187 0" in tall  # femur COM 0.17 m scaled by 1.1


@pytest.fixture(scope="module")
def human_parts(loaded):
    s = loaded.scenario
    tables = [intent_table(default_path(), b, loaded.subject) for b in s.human.behaviours]
    schedule = cycle_schedule(s.human, s.seed)
    return tables, schedule


def test_human_cadence_and_feedforward(loaded, human_parts):
    tables, schedule = human_parts
    human = Human(loaded.scenario.human, tables, schedule, DT,
                  Feedback.suspended(loaded.scenario.human))
    context = human.CreateDefaultContext()
    q, v, ff = human.intention(0.0, 0)
    human.GetInputPort("joint.state").FixValue(context, np.concatenate([q, v]))
    tick(human, context)
    behaviour = loaded.scenario.human.behaviours[0]
    # on the intended trajectory the PD part vanishes: torque = scaled feed-forward
    np.testing.assert_allclose(human.GetOutputPort("torque").Eval(context),
                               np.clip(ff, -STRENGTH, STRENGTH), rtol=1e-9)
    assert ff[0] == pytest.approx(behaviour.feedforward_scale * (
        tables[0].G[0, 0] + tables[0].H[0, 0] / schedule.period[0] ** 2))
    phase = human.GetOutputPort("state").Eval(context)[0]
    assert phase == pytest.approx(DT / schedule.period[0])
    # the cadence is seeded: the same seed gives the same cycles, another seed others
    again = cycle_schedule(loaded.scenario.human, loaded.scenario.seed)
    np.testing.assert_array_equal(again.period, schedule.period)
    other = cycle_schedule(loaded.scenario.human, loaded.scenario.seed + 1)
    assert not np.array_equal(other.period, schedule.period)
    assert schedule.duration == pytest.approx(schedule.period.sum())
    assert np.all(schedule.behaviour[:32] == 0) and np.all(schedule.behaviour[32:] == 1)


def test_human_strength_cap(loaded, human_parts):
    tables, schedule = human_parts
    human = Human(loaded.scenario.human, tables, schedule, DT,
                  Feedback.suspended(loaded.scenario.human))
    context = human.CreateDefaultContext()
    human.GetInputPort("joint.state").FixValue(
        context, np.concatenate([np.deg2rad([80, 100, -80, -100]), np.zeros(4)]))
    tick(human, context)
    torque = human.GetOutputPort("torque").Eval(context)
    np.testing.assert_allclose(np.abs(torque), STRENGTH)


def test_fes_muscles_true_state_and_torque_sign(loaded):
    channels = ["hamstrings_r", "quadriceps_r"]
    params = [loaded.subject.muscles[c] for c in channels]
    bank = MuscleBank.from_params(channels, params)
    geometry = [load_geometry()[p.model_muscle] for p in params]
    forces = np.array([g.max_force * p.recruitment for g, p in zip(geometry, params, strict=True)])
    muscles = FesMuscles(bank, torque_tables(geometry, forces), period_s=DT,
                         stim_frequency_hz=25.0)
    context = muscles.CreateDefaultContext()
    muscles.GetInputPort("joint.state").FixValue(
        context, np.concatenate([np.deg2rad([10, 30, 0, 0]), np.zeros(4)]))
    muscles.GetInputPort("fes.pulse_width").FixValue(context, [5000.0, 0.0])
    for _ in range(100):
        tick(muscles, context)
    delivered = muscles.GetOutputPort("fes.delivered").Eval(context)
    np.testing.assert_array_equal(delivered, [800.0, 0.0])  # clamped to the safety cap
    a, mu, _ = np.split(muscles.GetOutputPort("true_state").Eval(context), 3)
    assert a[0] > 0.9 and a[1] == 0.0
    assert mu[0] < 1.0 and mu[1] == 1.0
    torque = muscles.GetOutputPort("torque").Eval(context)
    assert torque[1] > 5.0  # the hamstring flexes the right knee
    assert torque[0] == 0.0 and not torque[2:].any()


def test_port_contract(loaded):
    station = make_station(loaded)
    controller = make_controller(loaded)
    k = len(loaded.scenario.channels)
    sizes = {"joint.position": 4, "joint.velocity": 4, "exo.torque_measured": 4,
             "fes.delivered": k}
    for name, size in sizes.items():
        assert station.GetOutputPort(name).size() == size
    assert station.GetInputPort("exo.torque").size() == 4
    assert station.GetInputPort("fes.pulse_width").size() == k
    assert station.GetOutputPort("station.fault").Allocate().get_value().code == "none"
    assert controller.GetInputPort("joint.position").size() == 4
    assert controller.GetInputPort("joint.velocity").size() == 4  # the exo's Δq̇_e
    assert controller.GetOutputPort("exo.torque").size() == 4
    assert controller.GetOutputPort("fes.pulse_width").size() == k
    # the rig's RehaMove3 has 4 channels: the 8 simulated ones are refused before any device
    with pytest.raises(ConfigError, match="rig.stimulator.channel_map"):
        make_station(loaded, hardware=True)
