"""FesMuscles: the simulated subject's stimulated muscles — their true activation and fatigue
(separate from the controller's estimate) and the Hill-type joint torque they produce."""

import numpy as np
from pydrake.systems.framework import LeafSystem

from hapc_drake.config.muscle_bank import MuscleBank
from hapc_drake.laws.jit import jit
from hapc_drake.laws.muscle_states import MuscleStateModel, muscle_states_step
from hapc_drake.packed import VectorLayout
from hapc_drake.ports import N_JOINTS
from hapc_drake.sim.muscle_geometry import TorqueTables, muscle_torques


def true_state_layout(k: int) -> VectorLayout:
    """The `true_state` output for k channels: the simulated subject's own muscle state."""
    return VectorLayout("true muscle state", activation=k, fitness=k, adot=k)


class FesMuscles(LeafSystem):
    """Inputs fes.pulse_width (µs), joint.position/velocity; state outputs fes.delivered (µs),
    `true_state` (layout `true_state_layout`: a, μ, ȧ per channel) and `torque` (N·m per
    joint, held for a tick): F = a·μ·recruitment·F_max·f_L·f_V·cos α (rigid tendon),
    torque = F × moment arm."""

    def __init__(self, bank: MuscleBank, tables: TorqueTables, *, period_s: float,
                 stim_frequency_hz: float):
        super().__init__()
        k = bank.size
        self._bank, self._tables = bank, tables
        self._model = MuscleStateModel(bank, period_s, stim_frequency_hz)
        self._pw_in = self.DeclareVectorInputPort("fes.pulse_width", k)
        self._q = self.DeclareVectorInputPort("joint.position", N_JOINTS)
        self._v = self.DeclareVectorInputPort("joint.velocity", N_JOINTS)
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
        b, t, m, S = self._bank, self._tables, self._model, self.true_layout
        true = discrete_state.get_mutable_value(self._true)
        muscles_tick(self._pw_in.Eval(context), self._q.Eval(context), self._v.Eval(context),
                     b.cap, b.u_thr, b.u_sat, b.mu_min, b.t_fat, b.t_rec, m.rho, m.dt, m.coef,
                     b.joint, t.start, t.step, t.capacity, t.velocity_gain,
                     discrete_state.get_mutable_value(self._delivered),
                     true[S.activation], true[S.fitness], true[S.adot],
                     discrete_state.get_mutable_value(self._torque))


@jit
def muscles_tick(command, q, v, cap, u_thr, u_sat, mu_min, t_fat, t_rec, rho, dt, coef, joint,
                 start, step, capacity, velocity_gain, delivered, a, mu, adot, torque) -> None:
    """One tick of the stimulated muscles in place: the stimulator's safety cap, the true
    activation and fatigue, and the Hill-type joint torques."""
    for i in range(command.shape[0]):
        delivered[i] = min(command[i], cap[i])
    muscle_states_step(a, adot, mu, delivered, u_thr, u_sat, mu_min, t_fat, t_rec, rho, dt,
                       coef)
    muscle_torques(q, v, a * mu, joint, start, step, capacity, velocity_gain, torque)
