"""FesController: the adaptive FES law u_f = μ·γ·K_f·Δq̄_f (paper eqs. 4–5) with the
controller's own estimate of activation and fatigue, and the per-phase γ ILC (eqs. 11–13)."""

import numpy as np
from pydrake.systems.framework import LeafSystem

from hapc_drake.agents.gait_fsm import GAIT
from hapc_drake.agents.ilc_memory import accumulate, close_ended_cycles, cycle_ended
from hapc_drake.agents.path_tracker import TRACKING
from hapc_drake.config.muscle_bank import MuscleBank
from hapc_drake.laws.dead_zone import dead_zone_all
from hapc_drake.laws.fes_law import fes_gain, stimulate
from hapc_drake.laws.ilc import update_gain
from hapc_drake.laws.jit import jit
from hapc_drake.laws.muscle_states import U_SAT, U_THR, MuscleStateModel, muscle_states_tick
from hapc_drake.packed import VectorLayout
from hapc_drake.ports import JOINT_PHASE_SIZE, LEG_OF_JOINT, N_JOINTS, N_LEGS, PHASES


def fes_telemetry_layout(k: int) -> VectorLayout:
    """The `telemetry` output for k channels: what the controller estimated, used and learned."""
    return VectorLayout(
        "fes telemetry",
        activation=k,  # estimated activation a per channel
        gamma=2 * k,  # γ per channel: [stance (k), swing (k)]
        dq_f=N_JOINTS,  # Δq_f = dead-zone(ε, r_db) this tick (rad)
        rms=JOINT_PHASE_SIZE,  # rms(Δq_f/r_db) of the last closed cycle, per phase and joint
    )


def fes_memory_layout(k: int) -> VectorLayout:
    """The controller's own memory for k channels (a state of its own, not an output)."""
    return VectorLayout(
        "fes memory",
        adot=k,  # estimated ȧ per channel (1/s)
        sum_sq=JOINT_PHASE_SIZE,  # Σ Δq_f² over the current cycle, per phase and joint
        count=JOINT_PHASE_SIZE,  # samples in those sums
        cycles_seen=N_LEGS,  # the gait FSM's cycle count at the last update, per leg
    )


class FesController(LeafSystem):
    """Inputs `tracking`, `gait`; state outputs `fes.pulse_width` (µs, per channel), `fitness`
    (estimated μ) and `telemetry` (layout `telemetry_layout`); its memory is the state
    `memory_layout`.

    `enabled=False` (EPC) keeps every channel at 0 µs; `adaptive=False` (HPC) holds γ = γ⁰.
    """

    def __init__(self, bank: MuscleBank, *, period_s: float, r_db: float, r_fesb0: float,
                 normaliser: float, phi: float, gamma0: float, stim_frequency_hz: float,
                 enabled: bool = True, adaptive: bool = True):
        super().__init__()
        k = bank.size
        self._bank, self._k = bank, k
        self._model = MuscleStateModel(bank, period_s, stim_frequency_hz)
        self._K_f = fes_gain(bank.u_thr, bank.u_sat, r_fesb0)
        self._normaliser, self._phi, self._adaptive = normaliser, phi, adaptive
        self._constants = np.array([r_db, period_s, float(enabled)])
        self.telemetry_layout, self.memory_layout = fes_telemetry_layout(k), fes_memory_layout(k)
        layouts = {"telemetry": self.telemetry_layout, "memory": self.memory_layout}
        self._parts = np.array([layouts[v].parts[p].start for v, p in FES_PARTS])
        leg = LEG_OF_JOINT[bank.joint]
        # Index into γ = [stance (k), swing (k)] for every (phase_right, phase_left).
        self._gamma_index = np.array([[np.where(leg == 0, pr, pl) * k + np.arange(k)
                                       for pl in (0, 1)] for pr in (0, 1)])
        # Entry of each muscle's joint in a per-(phase, joint) array, stance then swing.
        self._muscle_entry = (bank.joint, bank.joint + N_JOINTS)
        self._tracking = self.DeclareVectorInputPort("tracking", TRACKING.size)
        self._gait = self.DeclareVectorInputPort("gait", GAIT.size)
        self._pw = self.DeclareDiscreteState(np.zeros(k))
        self._mu = self.DeclareDiscreteState(np.ones(k))
        self._tel = self.DeclareDiscreteState(self.telemetry_layout.pack(gamma=gamma0))
        self._memory = self.DeclareDiscreteState(self.memory_layout.pack())
        self.DeclareStateOutputPort("fes.pulse_width", self._pw)
        self.DeclareStateOutputPort("fitness", self._mu)
        self.DeclareStateOutputPort("telemetry", self._tel)
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._update)

    def _learn(self, gamma: np.ndarray, rms: np.ndarray, learn: np.ndarray) -> None:
        """Cycle end: γ ← φγ + (1 − φ)·rms per muscle, for the (phase, joint) entries to
        learn from (complete phases of the legs that ended)."""
        by_phase = gamma.reshape(len(self._muscle_entry), self._k)  # views: [stance, swing]
        for g, entry in zip(by_phase, self._muscle_entry, strict=True):
            rows = learn[entry]
            g[rows] = update_gain(g[rows], rms[entry][rows], self._phi)

    def _update(self, context, discrete_state) -> None:
        # discrete_state starts as a copy of the current state: update it in place.
        b, m = self._bank, self._model
        gait = self._gait.Eval(context)
        tel = discrete_state.get_mutable_value(self._tel)
        mem = discrete_state.get_mutable_value(self._memory)
        args = (self._tracking.Eval(context), gait, self._constants, self._parts, b.joint,
                b.direction, self._gamma_index, self._K_f, b.cap, m.table, m.coef,
                discrete_state.get_mutable_value(self._pw),
                discrete_state.get_mutable_value(self._mu), tel, mem)
        if fes_tick(*args):
            return
        # a cycle ended: close it (and learn from it) first, then tick
        T, M = self.telemetry_layout, self.memory_layout
        cycle = close_ended_cycles(gait[GAIT.cycle], mem[M.cycles_seen], mem[M.sum_sq],
                                   mem[M.count], gait[GAIT.complete], self._normaliser,
                                   tel[T.rms])
        if self._adaptive:
            self._learn(tel[T.gamma], *cycle)
        fes_tick(*args)


# What fes_tick reads of its telemetry and memory (sizes k, 2k, joints, entries, legs), by
# the parts' starts in FES_PARTS order; and its scalar constants in FES_CONSTANT_NAMES order.
FES_PARTS = (("telemetry", "activation"), ("telemetry", "gamma"), ("telemetry", "dq_f"),
             ("memory", "adot"), ("memory", "sum_sq"), ("memory", "count"),
             ("memory", "cycles_seen"))
A, GAMMA, DQ_F, ADOT, SUM_SQ, COUNT, SEEN = range(len(FES_PARTS))
FES_CONSTANT_NAMES = ("r_db", "dt", "enabled")
R_DB, DT, ENABLED = range(len(FES_CONSTANT_NAMES))
CYCLE, PHASE, ERR = GAIT.span("cycle"), GAIT.span("phase"), TRACKING.span("err")
N_PHASES = len(PHASES)


@jit
def fes_tick(tracking, gait, constants, parts, joint, direction, gamma_index, K_f, cap, table,
             coef, pw, mu, tel, mem) -> bool:
    """One tick of the FES controller in place (layouts TRACKING, GAIT, the telemetry and
    memory layouts): Δq_f = dead-zone(ε, r_db), accumulate it for the ILC, stimulate, then
    advance the estimated activation and fitness with the pulse widths just commanded (muscle
    constants in `table`, MuscleStateModel.table). Returns False, doing nothing, if the gait
    FSM counted a cycle end since the last tick (the caller closes that cycle first)."""
    if cycle_ended(gait[CYCLE[0]:CYCLE[1]], mem[parts[SEEN]:parts[SEEN] + N_LEGS]):
        return False
    k = pw.shape[0]
    phase_right, phase_left = int(gait[PHASE[0]]), int(gait[PHASE[0] + 1])
    dq_f = tel[parts[DQ_F]:parts[DQ_F] + N_JOINTS]
    sum_sq = mem[parts[SUM_SQ]:parts[SUM_SQ] + JOINT_PHASE_SIZE]
    count = mem[parts[COUNT]:parts[COUNT] + JOINT_PHASE_SIZE]
    gamma = tel[parts[GAMMA]:parts[GAMMA] + N_PHASES * k]  # [stance (k), swing (k)]
    dead_zone_all(tracking[ERR[0]:ERR[1]], constants[R_DB], dq_f)
    accumulate(sum_sq, count, dq_f, phase_right, phase_left)
    pw[:] = 0.0
    if constants[ENABLED] > 0.5:
        stimulate(dq_f, joint, direction, mu, gamma, gamma_index[phase_right, phase_left],
                  K_f, table[U_THR], table[U_SAT], cap, pw)
    muscle_states_tick(tel[parts[A]:parts[A] + k], mem[parts[ADOT]:parts[ADOT] + k], mu, pw,
                       table, constants[DT], coef)
    return True
