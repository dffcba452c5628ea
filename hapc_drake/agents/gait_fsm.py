"""GaitFSM: stance/swing per leg from the path progress and the cycle count (ILC trigger)."""

from pydrake.systems.framework import LeafSystem

from hapc_drake.agents.path_tracker import TRACKING
from hapc_drake.laws.gait_phase import gait_step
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
        gait = discrete_state.get_mutable_value(self._gait)
        memory = discrete_state.get_mutable_value(self._memory)
        gait_step(self._tracking.Eval(context)[TRACKING.progress], self._stance,
                  gait[GAIT.phase], gait[GAIT.cycle], gait[GAIT.complete],
                  memory[GAIT_MEMORY.s_prev], memory[GAIT_MEMORY.armed],
                  memory[GAIT_MEMORY.entered])
