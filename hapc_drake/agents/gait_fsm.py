"""GaitFSM: stance/swing per leg from the path progress and the cycle count (ILC trigger)."""

from pydrake.systems.framework import LeafSystem

from hapc_drake.agents.path_tracker import TRACKING
from hapc_drake.laws.gait_phase import gait_step
from hapc_drake.laws.jit import jit
from hapc_drake.packed import VectorLayout
from hapc_drake.ports import N_LEGS, PHASES

GAIT = VectorLayout(
    "gait",
    phase=N_LEGS,  # 0 stance / 1 swing, per leg
    cycle=N_LEGS,  # completed cycles per leg
    # 1 if that phase of the leg's last completed cycle was observed from its start (only
    # complete phases teach the ILC), phase-major: [stance right, stance left, swing ...]
    complete=len(PHASES) * N_LEGS,
)
# The FSM's memory: previous s per leg (< 0: none yet), whether each leg is armed for a wrap,
# and which phases of the current cycle were entered (as GAIT.complete).
GAIT_MEMORY = VectorLayout("gait memory", s_prev=N_LEGS, armed=N_LEGS,
                           entered=len(PHASES) * N_LEGS)


class GaitFSM(LeafSystem):
    """Input `tracking`; state output `gait` (layout GAIT: phase per leg, 0 stance / 1 swing,
    completed cycles per leg, and which phases of each leg's last cycle were complete). A cycle
    ends when s wraps from the end of the path to its start (with hysteresis)."""

    def __init__(self, stance_fraction: float, period_s: float):
        super().__init__()
        self._stance = stance_fraction
        self._tracking = self.DeclareVectorInputPort("tracking", TRACKING.size)
        self._gait = self.DeclareDiscreteState(GAIT.pack())
        self._memory = self.DeclareDiscreteState(GAIT_MEMORY.pack(s_prev=-1.0, armed=1.0))
        self.DeclareStateOutputPort("gait", self._gait)
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._update)

    def _update(self, context, discrete_state) -> None:
        # discrete_state starts as a copy of the current state: update it in place.
        fsm_tick(self._tracking.Eval(context)[TRACKING.progress], self._stance,
                 discrete_state.get_mutable_value(self._gait),
                 discrete_state.get_mutable_value(self._memory))


# The layouts' parts as plain ints, which the compiled tick freezes.
(P0, P1), (C0, C1), (F0, F1) = (GAIT.span(p) for p in ("phase", "cycle", "complete"))
(S0, S1), (A0, A1), (E0, E1) = (GAIT_MEMORY.span(p) for p in ("s_prev", "armed", "entered"))


@jit
def fsm_tick(s, stance_fraction, gait, memory) -> None:
    """`gait_step` on the FSM's output (layout GAIT) and memory (GAIT_MEMORY) in place."""
    gait_step(s, stance_fraction, gait[P0:P1], gait[C0:C1], gait[F0:F1], memory[S0:S1],
              memory[A0:A1], memory[E0:E1])
