"""FesMuscles: the simulated subject's stimulated muscles — their true activation and fatigue
(separate from the controller's estimate) and the Hill-type joint torque they produce."""

import numpy as np
from pydrake.systems.framework import LeafSystem

from hapc_drake.config.muscle_bank import MuscleBank
from hapc_drake.laws.jit import jit
from hapc_drake.laws.muscle_states import MuscleStateModel, muscle_states_tick
from hapc_drake.packed import VectorLayout
from hapc_drake.ports import N_JOINTS
from hapc_drake.sim.muscle_geometry import TorqueTables, muscle_torques


def true_state_layout(k: int) -> VectorLayout:
    """The `true_state` output for k channels: the simulated subject's own muscle state."""
    return VectorLayout("true muscle state", activation=k, fitness=k, adot=k)


class FesMuscles(LeafSystem):
    """Inputs fes.pulse_width (µs), joint.state ([q (rad), q̇ (rad/s)]); state outputs
    fes.delivered (µs), `true_state` (layout `true_state_layout`: a, μ, ȧ per channel) and
    `torque` (N·m per joint, held for a tick): F = a·μ·recruitment·F_max·f_L·f_V·cos α
    (rigid tendon), torque = F × moment arm."""

    def __init__(self, bank: MuscleBank, tables: TorqueTables, *, period_s: float,
                 stim_frequency_hz: float):
        super().__init__()
        k = bank.size
        self._bank, self._tables = bank, tables
        self._model = MuscleStateModel(bank, period_s, stim_frequency_hz)
        self._pw_in = self.DeclareVectorInputPort("fes.pulse_width", k)
        self._x = self.DeclareVectorInputPort("joint.state", 2 * N_JOINTS)
        self.true_layout = true_state_layout(k)
        self._delivered = self.DeclareDiscreteState(np.zeros(k))
        self._true = self.DeclareDiscreteState(self.true_layout.pack(fitness=1.0))
        self._torque = self.DeclareDiscreteState(np.zeros(N_JOINTS))
        self.DeclareStateOutputPort("fes.delivered", self._delivered)
        self.DeclareStateOutputPort("true_state", self._true)
        self.DeclareStateOutputPort("torque", self._torque)
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._update)

    def _update(self, context, discrete_state) -> None:
        # discrete_state starts as a copy of the current state: update it in place.
        t, m, S = self._tables, self._model, self.true_layout
        true = discrete_state.get_mutable_value(self._true)
        muscles_tick(self._pw_in.Eval(context), self._x.Eval(context),
                     self._bank.cap, m.table, m.dt, m.coef, self._bank.joint, t.start, t.step,
                     t.capacity, t.velocity_gain,
                     discrete_state.get_mutable_value(self._delivered),
                     true[S.activation], true[S.fitness], true[S.adot],
                     discrete_state.get_mutable_value(self._torque))


@jit
def muscles_tick(command, x, cap, table, dt, coef, joint, start, step, capacity,
                 velocity_gain, delivered, a, mu, adot, torque) -> None:
    """One tick of the stimulated muscles in place: the stimulator's safety cap, the true
    activation and fatigue (constants in `table`, MuscleStateModel.table), and the Hill-type
    joint torques. x = [q, q̇] of the joints."""
    n = torque.shape[0]
    for i in range(command.shape[0]):
        delivered[i] = min(command[i], cap[i])
    muscle_states_tick(a, adot, mu, delivered, table, dt, coef)
    muscle_torques(x[:n], x[n:], a * mu, joint, start, step, capacity, velocity_gain, torque)
