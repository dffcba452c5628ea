"""ExoController: the exoskeleton's PD outside the FES band, τ = K·Δq_e + c_cr·√K·Δq̇_e
(paper eqs. 14–15), with the per-phase stiffness ILC (eqs. 16–18). Δq̇_e is read from the
measured joint velocity, or (option) as the sampled difference of Δq_e."""

import numpy as np
from pydrake.systems.framework import LeafSystem

from hapc_drake.agents.gait_fsm import GAIT
from hapc_drake.agents.ilc_memory import (
    ACCUMULATOR_INDEX,
    accumulate,
    close_ended_cycles,
    cycle_ended,
)
from hapc_drake.agents.path_tracker import TRACKING
from hapc_drake.config.scenario import EXO_RATES
from hapc_drake.laws.exo_law import (
    critical_damping_coefficient,
    exo_torques,
    measured_error_rates,
    sampled_error_rates,
)
from hapc_drake.laws.ilc import update_stiffness
from hapc_drake.laws.jit import jit
from hapc_drake.packed import VectorLayout
from hapc_drake.ports import JOINT_PHASE_SIZE, N_JOINTS, N_LEGS

RATE_FILTER_HZ = 15.0  # cut-off of the first-order filter on the sampled Δq̇_e (that reading only)

# The `telemetry` output: what the controller used and learned (per (phase, joint) entries
# phase-major, see agents.joints).
EXO_TELEMETRY = VectorLayout(
    "exo telemetry",
    stiffness=JOINT_PHASE_SIZE,  # K per phase and joint (N·m/rad)
    dq_e=N_JOINTS,  # Δq_e this tick (rad)
    rms=JOINT_PHASE_SIZE,  # rms(Δq_e/r_db) of the last closed cycle, per phase and joint
)
# The controller's own memory (a state of its own, not an output).
EXO_MEMORY = VectorLayout(
    "exo memory",
    sum_sq=JOINT_PHASE_SIZE,  # Σ Δq_e² over the current cycle, per phase and joint
    count=JOINT_PHASE_SIZE,  # samples in those sums
    cycles_seen=N_LEGS,  # the gait FSM's cycle count at the last update, per leg
    dq_prev=N_JOINTS,  # the previous tick's Δq_e (rad; the sampled-difference reading's)
    rate=N_JOINTS,  # Δq̇_e of this tick (rad/s; the sampled-difference reading's filter state)
)


class ExoController(LeafSystem):
    """Inputs `tracking`, `gait`, `r_fesb` (rad), `joint.velocity` (rad/s); state outputs
    `exo.torque` (N·m) and `telemetry` (layout EXO_TELEMETRY); its memory is the state
    EXO_MEMORY.

    The band of a joint is r_fesb where FES acts on that joint, else the dead band r_db.
    `enabled=False` (FPC) commands 0 N·m; `adaptive=False` (HPC) holds K = K⁰. `rate` (one of
    EXO_RATES) is the reading of Δq̇_e: "measured" from joint.velocity and the path's tangent
    (`measured_error_rates`), "sampled_difference" the filtered backward difference of Δq_e
    (`sampled_error_rates`; joint.velocity is then unused).
    """

    def __init__(self, joint_inertia: np.ndarray, fes_joints: np.ndarray, *, period_s: float,
                 r_db: float, normaliser: float, phi: float, K0: float, torque_limit: float,
                 enabled: bool = True, adaptive: bool = True, rate: str = "measured"):
        super().__init__()
        if rate not in EXO_RATES:
            raise ValueError(f"the exo's rate reading must be one of {list(EXO_RATES)}, "
                             f"got {rate!r}")
        self._c_cr = critical_damping_coefficient(np.asarray(joint_inertia, dtype=float))
        self._fes_joints = np.asarray(fes_joints, dtype=float)
        self._dt = period_s
        tau = 1.0 / (2.0 * np.pi * RATE_FILTER_HZ)
        self._alpha = period_s / (tau + period_s)
        self._normaliser, self._phi, self._K0, self._adaptive = normaliser, phi, K0, adaptive
        self._constants = np.array([r_db, torque_limit, period_s, self._alpha, float(enabled),
                                    float(rate == "measured")])
        self._tracking = self.DeclareVectorInputPort("tracking", TRACKING.size)
        self._gait = self.DeclareVectorInputPort("gait", GAIT.size)
        self._r_fesb = self.DeclareVectorInputPort("r_fesb", 1)
        self._velocity = self.DeclareVectorInputPort("joint.velocity", N_JOINTS)
        self._torque = self.DeclareDiscreteState(np.zeros(N_JOINTS))
        self._tel = self.DeclareDiscreteState(EXO_TELEMETRY.pack(stiffness=K0))
        self._memory = self.DeclareDiscreteState(EXO_MEMORY.pack())
        self.DeclareStateOutputPort("exo.torque", self._torque)
        self.DeclareStateOutputPort("telemetry", self._tel)
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._update)

    def _update(self, context, discrete_state) -> None:
        # discrete_state starts as a copy of the current state: update it in place.
        gait = self._gait.Eval(context)
        tel = discrete_state.get_mutable_value(self._tel)
        mem = discrete_state.get_mutable_value(self._memory)
        args = (self._tracking.Eval(context), self._velocity.Eval(context), gait,
                self._r_fesb.Eval(context), self._constants, self._fes_joints, self._c_cr, tel, mem,
                discrete_state.get_mutable_value(self._torque))
        if exo_tick(*args):
            return
        # a cycle ended: close it (and learn from it) first, then tick
        T, M = EXO_TELEMETRY, EXO_MEMORY
        K = tel[T.stiffness]
        rms, learn = close_ended_cycles(gait[GAIT.cycle], mem[M.cycles_seen], mem[M.sum_sq],
                                        mem[M.count], gait[GAIT.complete], self._normaliser,
                                        tel[T.rms])
        if self._adaptive:
            K[learn] = update_stiffness(K[learn], rms[learn], self._phi, self._K0)
        exo_tick(*args)


# Parts of the layouts as plain ints, which the compiled tick freezes.
ERR, TANGENT = TRACKING.span("err"), TRACKING.span("tangent")
PHASE, CYCLE = GAIT.span("phase"), GAIT.span("cycle")
STIFFNESS, DQ_E = EXO_TELEMETRY.span("stiffness"), EXO_TELEMETRY.span("dq_e")
SUM_SQ, COUNT = EXO_MEMORY.span("sum_sq"), EXO_MEMORY.span("count")
SEEN, DQ_PREV, RATE = (EXO_MEMORY.span(p) for p in ("cycles_seen", "dq_prev", "rate"))
# The controller's scalar constants, in one array (EXO_CONSTANT_NAMES order).
EXO_CONSTANT_NAMES = ("r_db", "torque_limit", "dt", "alpha", "enabled", "measured")
R_DB, LIMIT, DT, ALPHA, ENABLED, MEASURED = range(len(EXO_CONSTANT_NAMES))


@jit
def exo_tick(tracking, velocity, gait, r_fesb, constants, fes_joints, c_cr, tel, mem,
             torque) -> bool:
    """One tick of the exoskeleton controller in place (layouts TRACKING, GAIT,
    EXO_TELEMETRY, EXO_MEMORY): band per joint, Δq_e, its rate (from the measured joint
    velocity, rad/s, or the sampled difference), the PD torque, and the ILC accumulation.
    Returns False, doing nothing, if the gait FSM counted a cycle end since the last tick (the
    caller closes that cycle first, then ticks again)."""
    if cycle_ended(gait[CYCLE[0]:CYCLE[1]], mem[SEEN[0]:SEEN[1]]):
        return False
    phase_right, phase_left = int(gait[PHASE[0]]), int(gait[PHASE[0] + 1])
    r_db = constants[R_DB]
    band = r_db + fes_joints * (r_fesb[0] - r_db)
    dq_e, sum_sq, count = tel[DQ_E[0]:DQ_E[1]], mem[SUM_SQ[0]:SUM_SQ[1]], mem[COUNT[0]:COUNT[1]]
    err, rate = tracking[ERR[0]:ERR[1]], mem[RATE[0]:RATE[1]]
    if constants[MEASURED] > 0.5:
        measured_error_rates(err, band, tracking[TANGENT[0]:TANGENT[1]], velocity, rate)
    else:
        sampled_error_rates(err, band, constants[DT], constants[ALPHA],
                            mem[DQ_PREV[0]:DQ_PREV[1]], rate)
    exo_torques(err, rate, band, tel[STIFFNESS[0]:STIFFNESS[1]],
                ACCUMULATOR_INDEX[phase_right, phase_left], c_cr, constants[LIMIT], dq_e,
                torque)
    accumulate(sum_sq, count, dq_e, phase_right, phase_left)
    if constants[ENABLED] < 0.5:
        torque[:] = 0.0
    return True
