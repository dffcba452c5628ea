"""Each agent (LeafSystem) alone, its inputs fixed, one tick at a time, against hand values."""
# ruff: noqa: N806 - K, K_f follow the paper

import numpy as np
import pytest

from hapc_drake.agents.band_adapter import BandAdapter
from hapc_drake.agents.exo_controller import EXO_TELEMETRY, RATE_FILTER_HZ, ExoController
from hapc_drake.agents.fes_controller import FesController
from hapc_drake.agents.gait_fsm import GAIT, GaitFSM
from hapc_drake.agents.path_tracker import TRACKING, PathTracker
from hapc_drake.controller import controller_bank
from hapc_drake.controller.reference_path import default_path
from hapc_drake.laws.fes_law import fes_gain
from tests.helpers import tick

DT = 0.01
R_DB, R0 = np.deg2rad(2.0), np.deg2rad(6.0)


def tracking_vector(err=(0, 0, 0, 0), s=(0.1, 0.6)) -> np.ndarray:
    return TRACKING.pack(err=err, progress=s)


def gait_vector(phase=(0, 0), cycle=(0, 0), complete=(1, 1, 1, 1)) -> np.ndarray:
    return GAIT.pack(phase=phase, cycle=cycle, complete=complete)


def test_path_tracker_projects_onto_the_closest_point():
    points = default_path().points
    tracker = PathTracker(points, tie=np.deg2rad(0.25))
    context = tracker.CreateDefaultContext()
    # a point 1° off the middle of segment 30 (right leg) and on vertex 70 (left leg)
    mid = 0.5 * (points[30] + points[31])
    normal = np.array([-(points[31] - points[30])[1], (points[31] - points[30])[0]])
    normal /= np.linalg.norm(normal)
    q = np.concatenate([mid + np.deg2rad(1.0) * normal, points[70]])
    tracker.GetInputPort("joint.position").FixValue(context, q)
    previous = tracker.GetInputPort("tracking.previous")
    previous.FixValue(context, np.zeros(TRACKING.size))  # the hold before the first tick
    y = tracker.GetOutputPort("tracking").Eval(context)
    np.testing.assert_allclose(y[TRACKING.ref][:2], mid, atol=1e-12)
    np.testing.assert_allclose(y[TRACKING.err][:2], -np.deg2rad(1.0) * normal, atol=1e-12)
    assert y[TRACKING.progress][0] == pytest.approx(30.5 / 100)
    assert y[TRACKING.progress][1] == pytest.approx(0.70)
    assert y[TRACKING.valid][0] == 1.0
    along = (points[31] - points[30]) / np.linalg.norm(points[31] - points[30])
    np.testing.assert_allclose(y[TRACKING.tangent][:2], along, atol=1e-12)
    assert np.linalg.norm(y[TRACKING.tangent][2:]) == pytest.approx(1.0)
    # moving the leg back 10 segments: the closest point follows it (no timing imposed)
    previous.FixValue(context, y)
    q[:2] = points[20]
    tracker.GetInputPort("joint.position").FixValue(context, q)
    y = tracker.GetOutputPort("tracking").Eval(context)
    assert y[TRACKING.progress][0] == pytest.approx(0.20)
    np.testing.assert_allclose(y[TRACKING.err][:2], 0.0, atol=1e-15)


def test_path_tracker_keeps_its_branch_where_two_are_as_close():
    """At a point equidistant (within the tie) from two branches, the held previous progress
    picks the branch; with no previous point (valid 0) the global closest wins."""
    points = np.array([[np.cos(a), np.sin(a)] for a in np.linspace(0, 2 * np.pi, 100,
                                                                     endpoint=False)])
    tracker = PathTracker(points, tie=0.05)
    context = tracker.CreateDefaultContext()
    # the centre of the circle is equally far from every segment
    tracker.GetInputPort("joint.position").FixValue(context, np.zeros(4))
    previous = tracker.GetInputPort("tracking.previous")
    for s_prev in (0.25, 0.6):
        previous.FixValue(context, TRACKING.pack(progress=s_prev, valid=1.0))
        y = tracker.GetOutputPort("tracking").Eval(context)
        np.testing.assert_allclose(y[TRACKING.progress], s_prev, atol=0.01)
    previous.FixValue(context, TRACKING.pack(progress=0.6, valid=0.0))
    free = tracker.GetOutputPort("tracking").Eval(context)[TRACKING.progress]
    assert abs(free[0] - 0.6) > 0.05  # no previous point: not drawn to s = 0.6


def test_gait_fsm_phase_and_cycle_with_hysteresis():
    fsm = GaitFSM(0.6, DT)
    context = fsm.CreateDefaultContext()
    gait = fsm.get_output_port(0)

    def step(s_right, s_left=0.5):
        fsm.get_input_port(0).FixValue(context, tracking_vector(s=(s_right, s_left)))
        tick(fsm, context)
        return gait.Eval(context)

    first = step(0.10)  # the run starts with the right leg 10 % into stance
    assert list(first[GAIT.phase]) == [0, 0] and list(first[GAIT.cycle]) == [0, 0]
    assert step(0.65)[GAIT.phase][0] == 1  # swing past the stance fraction
    step(0.95)
    y = step(0.02)
    assert y[GAIT.cycle][0] == 1  # wrap: right cycle ends ...
    # ... with a partial stance (it began before the run) and a complete swing
    assert list(y[GAIT.complete]) == [0, 0, 1, 0]  # [stance R, stance L, swing R, swing L]
    assert step(0.97)[GAIT.cycle][0] == 1  # jitter back across the seam does not count ...
    assert step(0.03)[GAIT.cycle][0] == 1  # ... until the leg has passed mid-cycle again
    step(0.5)
    step(0.9)
    y = step(0.05)
    assert y[GAIT.cycle][0] == 2
    assert list(y[GAIT.complete]) == [1, 0, 1, 0]  # a whole cycle: both phases


def test_gait_fsm_first_cycle_is_complete_only_from_its_start():
    fsm = GaitFSM(0.6, DT)
    context = fsm.CreateDefaultContext()

    def step(s_right, s_left):
        fsm.get_input_port(0).FixValue(context, tracking_vector(s=(s_right, s_left)))
        tick(fsm, context)
        return fsm.get_output_port(0).Eval(context)

    # right at the cycle's start (within 2 %), left half a cycle later, inside stance
    step(0.01, 0.5)
    step(0.3, 0.61)  # left enters swing: its swing is complete
    step(0.55, 0.95)
    y = step(0.62, 0.01)  # left wraps
    assert list(y[GAIT.cycle]) == [0, 1]
    assert list(y[GAIT.complete]) == [0, 0, 0, 1]  # left: partial stance, complete swing
    step(0.95, 0.5)
    y = step(0.01, 0.55)  # right wraps: started at its cycle's start, both phases complete
    assert list(y[GAIT.complete]) == [1, 0, 1, 1]


@pytest.fixture
def bank(loaded):
    return controller_bank(loaded)


def make_fes(bank, **kwargs):
    fes = FesController(bank, period_s=DT, r_db=R_DB, r_fesb0=R0, normaliser=R_DB, phi=0.95,
                        gamma0=1.0, stim_frequency_hz=25.0, **kwargs)
    return fes, fes.CreateDefaultContext()


def test_fes_controller_law_by_hand(bank):
    fes, context = make_fes(bank)
    err = np.deg2rad([0.0, 5.0, 0.0, 0.0])  # right knee wants 5° more flexion, stance
    fes.GetInputPort("tracking").FixValue(context, tracking_vector(err))
    fes.GetInputPort("gait").FixValue(context, gait_vector())
    tick(fes, context)
    pw = fes.GetOutputPort("fes.pulse_width").Eval(context)
    ch = list(bank.channels)
    ham, quad = ch.index("hamstrings_r"), ch.index("quadriceps_r")
    K_f = fes_gain(250.0, 600.0, R0)  # Table I right hamstring
    assert pw[ham] == pytest.approx(250.0 + K_f * np.deg2rad(3.0))  # μ = γ = 1, 5° − 2°
    assert pw[quad] == 0.0  # the antagonist stays off
    assert np.count_nonzero(pw) == 1
    # its estimated activation after one tick (T_e = 0.06: two poles) is between 0 and the
    # first-order value, and the estimated fitness starts falling only from the next tick
    a = fes.GetOutputPort("telemetry").Eval(context)[fes.telemetry_layout.activation][ham]
    e = (pw[ham] - 250.0) / 350.0
    assert 0.0 < a < e * (1 - np.exp(-DT / 0.2440))
    assert fes.GetOutputPort("fitness").Eval(context)[ham] == 1.0


def test_fes_gamma_ilc_after_a_cycle(bank):
    fes, context = make_fes(bank)
    k = bank.size
    err = np.deg2rad([0.0, 4.0, 0.0, 0.0])  # Δq_f = 2° = r_db: normalised rms 1 ... in stance
    fes.GetInputPort("tracking").FixValue(context, tracking_vector(err))
    fes.GetInputPort("gait").FixValue(context, gait_vector())
    for _ in range(30):
        tick(fes, context)
    fes.GetInputPort("tracking").FixValue(context, tracking_vector(np.zeros(4)))
    fes.GetInputPort("gait").FixValue(context, gait_vector(phase=(1, 0)))  # swing, error 0
    for _ in range(20):
        tick(fes, context)
    fes.GetInputPort("gait").FixValue(context, gait_vector(cycle=(1, 0)))  # right cycle ends
    tick(fes, context)
    tel = fes.GetOutputPort("telemetry").Eval(context)
    gamma_st, gamma_sw = tel[fes.telemetry_layout.gamma].reshape(2, k)
    ch = list(bank.channels)
    for name in ("hamstrings_r", "quadriceps_r"):  # both knee muscles learn from the knee
        m = ch.index(name)
        assert gamma_st[m] == pytest.approx(1.0)  # 0.95·1 + 0.05·1
        assert gamma_sw[m] == pytest.approx(0.95)  # 0.95·1 + 0.05·0
    for name in ("hip_flexor_r",):
        m = ch.index(name)
        assert gamma_st[m] == pytest.approx(0.95) and gamma_sw[m] == pytest.approx(0.95)
    for name in ("hamstrings_l", "hip_flexor_l"):  # the left leg's cycle did not end
        m = ch.index(name)
        assert gamma_st[m] == 1.0 and gamma_sw[m] == 1.0
    rms = tel[fes.telemetry_layout.rms]
    assert rms[1] == pytest.approx(1.0) and rms[4 + 1] == 0.0


def test_fes_gamma_learns_only_from_complete_phases(bank):
    fes, context = make_fes(bank)
    k = bank.size
    fes.GetInputPort("tracking").FixValue(context, tracking_vector(np.zeros(4)))
    fes.GetInputPort("gait").FixValue(context, gait_vector(phase=(1, 0)))  # swing, error 0
    for _ in range(10):  # ten swing samples of a swing that began before the run
        tick(fes, context)
    fes.GetInputPort("gait").FixValue(context, gait_vector(cycle=(1, 0), complete=(0, 1, 0, 1)))
    tick(fes, context)
    gamma_st, gamma_sw = fes.GetOutputPort("telemetry").Eval(context)[
        fes.telemetry_layout.gamma].reshape(2, k)
    assert np.all(gamma_sw == 1.0) and np.all(gamma_st == 1.0)  # nothing learned


def test_fes_disabled_and_non_adaptive(bank):
    fes, context = make_fes(bank, enabled=False)
    fes.GetInputPort("tracking").FixValue(context, tracking_vector(np.deg2rad([9, 9, -9, -9])))
    fes.GetInputPort("gait").FixValue(context, gait_vector())
    tick(fes, context)
    assert not fes.GetOutputPort("fes.pulse_width").Eval(context).any()
    fes, context = make_fes(bank, adaptive=False)
    fes.GetInputPort("tracking").FixValue(context, tracking_vector(np.zeros(4)))
    fes.GetInputPort("gait").FixValue(context, gait_vector())
    tick(fes, context)
    fes.GetInputPort("gait").FixValue(context, gait_vector(cycle=(1, 1)))
    tick(fes, context)
    gamma = fes.GetOutputPort("telemetry").Eval(context)[fes.telemetry_layout.gamma]
    np.testing.assert_array_equal(gamma, 1.0)


def make_exo(fes_joints=(1, 1, 0, 0), torque_limit=50.0, **kwargs):
    """An ExoController (hip inertia 4, knee 0.7 kg·m²) and its context, the joints still."""
    exo = ExoController(np.array([4.0, 0.7, 4.0, 0.7]), np.array(fes_joints, dtype=bool),
                        period_s=DT, r_db=R_DB, normaliser=R_DB, phi=0.95, K0=340.0,
                        torque_limit=torque_limit, **kwargs)
    context = exo.CreateDefaultContext()
    exo.GetInputPort("joint.velocity").FixValue(context, np.zeros(4))
    return exo, context


def test_exo_pd_outside_band_by_hand():
    """The sampled-difference reading: Δq̇_e is the filtered one-tick difference of Δq_e."""
    exo, context = make_exo(rate="sampled_difference")
    err = np.deg2rad([8.0, 1.0, 8.0, 1.0])
    exo.GetInputPort("tracking").FixValue(context, tracking_vector(err))
    exo.GetInputPort("gait").FixValue(context, gait_vector())
    exo.GetInputPort("r_fesb").FixValue(context, [R0])
    tick(exo, context)
    tau = exo.GetOutputPort("exo.torque").Eval(context)
    dq_hip_r = np.deg2rad(2.0)  # right hip has FES: band r_fesb = 6°
    dq_hip_l = np.deg2rad(6.0)  # left hip has none: band = dead band 2°
    alpha = exo._alpha
    for j, dq in ((0, dq_hip_r), (2, dq_hip_l)):
        rate = alpha * dq / DT  # first tick: Δq_e rose from 0
        expected = 340.0 * dq + 2.0 * np.sqrt(4.0) * np.sqrt(340.0) * rate
        assert tau[j] == pytest.approx(min(expected, 50.0))
    assert tau[1] == 0.0  # 1° is inside the band
    # steady error: the rate decays, the torque tends to K·Δq_e
    for _ in range(50):
        tick(exo, context)
    tau = exo.GetOutputPort("exo.torque").Eval(context)
    assert tau[0] == pytest.approx(340.0 * dq_hip_r, rel=1e-6)


def test_exo_measured_rate_by_hand():
    """The default reading: Δq̇_e = −(I − t̂t̂ᵀ)q̇ from joint.velocity and the path's tangent,
    outside the band; a velocity along the path is not damped."""
    exo, context = make_exo()
    err = np.deg2rad([8.0, 8.0, 8.0, 1.0])
    tangent = [0.6, 0.8, 1.0, 0.0]
    velocity = np.array([1.0, 0.0, 0.0, 2.0])  # left knee: normal to its path, inside the band
    exo.GetInputPort("tracking").FixValue(context, TRACKING.pack(
        err=err, tangent=tangent, progress=(0.1, 0.6)))
    exo.GetInputPort("joint.velocity").FixValue(context, velocity)
    exo.GetInputPort("gait").FixValue(context, gait_vector())
    exo.GetInputPort("r_fesb").FixValue(context, [R0])
    tick(exo, context)
    tau = exo.GetOutputPort("exo.torque").Eval(context)
    dq = np.deg2rad([2.0, 2.0, 6.0, 0.0])  # bands 6° (FES) on the right, 2° on the left
    rate = np.array([-0.64, 0.48, 0.0, 0.0])  # t̂·(t̂ᵀq̇) − q̇; left hip: q̇ along the path
    B = 2.0 * np.sqrt([4.0, 0.7, 4.0, 0.7]) * np.sqrt(340.0)
    np.testing.assert_allclose(tau, 340.0 * dq + B * rate, rtol=1e-12)
    with pytest.raises(ValueError, match="one of \\['measured', 'sampled_difference'\\]"):
        make_exo(rate="backward")


def branch_jump_torques(rate: str) -> tuple[np.ndarray, np.ndarray]:
    """The right knee's exo torque and Δq_e over a recorded sequence crossing between two
    branches of a thin closed path (knee 0° and 8°, hip 0–40°): the hip held at 20°, the knee
    rising 0.1° per tick from 1° to 7° (10°/s, normal to both branches), so the closest point
    jumps from the lower branch to the upper one once the upper is closer by the tie (0.25°).
    PathTracker → ExoController at each tick, as in the controller Diagram."""
    path = np.deg2rad([[0.0, 0.0], [40.0, 0.0], [40.0, 8.0], [0.0, 8.0]])
    tracker = PathTracker(path, tie=np.deg2rad(0.25))
    tracker_context = tracker.CreateDefaultContext()
    exo, context = make_exo(fes_joints=(0, 0, 0, 0), torque_limit=1e4, rate=rate)
    exo.GetInputPort("gait").FixValue(context, gait_vector())
    exo.GetInputPort("r_fesb").FixValue(context, [R0])
    velocity = np.deg2rad([0.0, 10.0, 0.0, 0.0])
    exo.GetInputPort("joint.velocity").FixValue(context, velocity)
    previous = np.zeros(TRACKING.size)
    torque, dq_e = [], []
    for n in range(60):
        q = np.deg2rad([20.0, 1.0 + 0.1 * n, 20.0, 0.0])  # the left leg rests on the path
        tracker.GetInputPort("joint.position").FixValue(tracker_context, q)
        tracker.GetInputPort("tracking.previous").FixValue(tracker_context, previous)
        previous = tracker.GetOutputPort("tracking").Eval(tracker_context).copy()
        exo.GetInputPort("tracking").FixValue(context, previous)
        tick(exo, context)
        torque.append(exo.GetOutputPort("exo.torque").Eval(context)[1])
        dq_e.append(exo.GetOutputPort("telemetry").Eval(context)[EXO_TELEMETRY.dq_e][1])
    return np.array(torque), np.array(dq_e)


def test_a_branch_jump_of_the_closest_point_injects_no_damping_when_measured():
    """Measured: the damping part τ − K·Δq_e is −B·q̇ on every tick outside the band, the jump
    included; the sampled difference turns the jump of Δq_e into a damping impulse."""
    tau, dq = branch_jump_torques("measured")
    jump = int(np.argmax(np.abs(np.diff(dq)))) + 1
    assert dq[jump - 1] < 0.0 < dq[jump]  # lower branch (ε < 0), then the upper one
    # knee 4.1° → 4.2°: Δq_e from −(4.1° − 2°) (lower branch, 2° band) to 8° − 4.2° − 2°
    assert np.rad2deg([dq[jump - 1], dq[jump]]) == pytest.approx([-2.1, 1.8])
    B = 2.0 * np.sqrt(0.7) * np.sqrt(340.0)
    outside = dq != 0.0
    damping = tau - 340.0 * dq
    np.testing.assert_allclose(damping[outside], -B * np.deg2rad(10.0), rtol=1e-9)
    tau_s, dq_s = branch_jump_torques("sampled_difference")
    np.testing.assert_array_equal(dq_s, dq)  # the same error: only the rate differs
    damping_s = tau_s - 340.0 * dq_s
    v, steady = np.deg2rad(10.0), abs(damping[jump])
    assert damping_s[jump - 1] == pytest.approx(-steady, rel=1e-3)  # smooth motion: alike
    # the filter, at −v before the jump, takes the jump's difference quotient: an impulse
    alpha = DT / (1.0 / (2.0 * np.pi * RATE_FILTER_HZ) + DT)
    impulse = B * (-v + alpha * ((dq[jump] - dq[jump - 1]) / DT + v))
    assert damping_s[jump] == pytest.approx(impulse, rel=1e-3)
    assert damping_s[jump] > 15 * steady
    assert damping_s[jump + 10] == pytest.approx(-steady, abs=0.01 * impulse)  # decayed


def test_exo_stiffness_ilc_and_variants():
    exo, context = make_exo()
    exo.GetInputPort("r_fesb").FixValue(context, [R0])
    exo.GetInputPort("gait").FixValue(context, gait_vector())
    exo.GetInputPort("tracking").FixValue(
        context, tracking_vector(np.deg2rad([7.0, 0.0, 0.0, 0.0])))  # Δq_e = 1° = r_db/2
    for _ in range(40):
        tick(exo, context)
    exo.GetInputPort("gait").FixValue(context, gait_vector(cycle=(1, 0)))
    tick(exo, context)
    K = exo.GetOutputPort("telemetry").Eval(context)[EXO_TELEMETRY.stiffness]
    assert K[0] == pytest.approx(0.95 * 340 + 0.05 * 340 * 0.5)  # right hip stance
    assert K[4] == 340.0  # right hip swing had no samples: unchanged
    assert K[1] == pytest.approx(0.95 * 340)  # right knee stance: zero error
    assert K[2] == 340.0  # left leg: no cycle ended
    # a cycle whose phases were not complete (it began before the run) teaches nothing
    exo, context = make_exo()
    exo.GetInputPort("r_fesb").FixValue(context, [R0])
    exo.GetInputPort("gait").FixValue(context, gait_vector())
    exo.GetInputPort("tracking").FixValue(
        context, tracking_vector(np.deg2rad([7.0, 0.0, 0.0, 0.0])))
    for _ in range(40):
        tick(exo, context)
    exo.GetInputPort("gait").FixValue(context, gait_vector(cycle=(1, 0), complete=(0, 0, 1, 1)))
    tick(exo, context)
    telemetry = exo.GetOutputPort("telemetry").Eval(context)
    assert telemetry[EXO_TELEMETRY.stiffness][0] == 340.0  # right hip stance: partial
    assert telemetry[EXO_TELEMETRY.rms][0] == pytest.approx(0.5)  # still reported
    assert telemetry[EXO_TELEMETRY.stiffness][1] == 340.0
    exo, context = make_exo(enabled=False)
    exo.GetInputPort("r_fesb").FixValue(context, [R0])
    exo.GetInputPort("gait").FixValue(context, gait_vector())
    exo.GetInputPort("tracking").FixValue(context, tracking_vector(np.deg2rad([20] * 4)))
    tick(exo, context)
    assert not exo.GetOutputPort("exo.torque").Eval(context).any()


def test_band_adapter():
    band = BandAdapter(4, R0, R_DB, period_s=DT)
    context = band.CreateDefaultContext()
    band.get_input_port(0).FixValue(context, [1.0, 0.5, 0.75, 0.75])
    assert band.get_output_port(0).Eval(context)[0] == R0  # before the first tick
    tick(band, context)
    assert band.get_output_port(0).Eval(context)[0] == pytest.approx(R0 * 0.75)
    # mean μ 0.25 < r_db/r⁰ = 1/3: held at the dead band, FES still acts before the robot
    band.get_input_port(0).FixValue(context, [0.25] * 4)
    tick(band, context)
    assert band.get_output_port(0).Eval(context)[0] == R_DB
    fixed = BandAdapter(4, R0, R_DB, period_s=DT, adaptive=False)
    context = fixed.CreateDefaultContext()
    fixed.get_input_port(0).FixValue(context, [0.1] * 4)
    assert not fixed.GetUniquePeriodicDiscreteUpdateAttribute()
    assert fixed.get_output_port(0).Eval(context)[0] == R0
