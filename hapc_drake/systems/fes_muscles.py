"""FesMuscles: the simulated subject's stimulated muscles — their true activation and fatigue
(separate from the controller's estimate) and the Hill-type joint torque they produce."""

import numpy as np
from pydrake.systems.framework import LeafSystem

from hapc_drake.laws.jit import jit
from hapc_drake.muscle_bank import MuscleBank, MuscleStateModel, muscle_states_step
from hapc_drake.muscle_geometry import TorqueTables, muscle_torques
from hapc_drake.systems import layout as L


class FesMuscles(LeafSystem):
    """Inputs fes.pulse_width (µs), joint.position/velocity; state outputs fes.delivered (µs),
    `true_state` = [a (k), μ (k), ȧ (k)] and `torque` (N·m per joint, held for a tick):
    F = a·μ·recruitment·F_max·f_L·f_V·cos α (rigid tendon), torque = F × moment arm."""

    def __init__(self, bank: MuscleBank, tables: TorqueTables, *, period_s: float,
                 stim_frequency_hz: float):
        super().__init__()
        k = bank.size
        self._bank, self._tables = bank, tables
        self._model = MuscleStateModel(bank, period_s, stim_frequency_hz)
        self._pw_in = self.DeclareVectorInputPort("fes.pulse_width", k)
        self._q = self.DeclareVectorInputPort("joint.position", L.N_JOINTS)
        self._v = self.DeclareVectorInputPort("joint.velocity", L.N_JOINTS)
        self._delivered = self.DeclareDiscreteState(np.zeros(k))
        self._true = self.DeclareDiscreteState(np.concatenate([np.zeros(k), np.ones(k),
                                                               np.zeros(k)]))
        self._torque = self.DeclareDiscreteState(np.zeros(L.N_JOINTS))
        self.DeclareStateOutputPort("fes.delivered", self._delivered)
        self.DeclareStateOutputPort("true_state", self._true)
        self.DeclareStateOutputPort("torque", self._torque)
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._update)

    def _update(self, context, discrete_state) -> None:
        # discrete_state starts as a copy of the current state: update it in place.
        b, t, m = self._bank, self._tables, self._model
        muscles_tick(self._pw_in.Eval(context), self._q.Eval(context), self._v.Eval(context),
                     b.cap, b.u_thr, b.u_sat, b.mu_min, b.t_fat, b.t_rec, m.rho, m.dt, m.coef,
                     b.joint, t.start, t.step, t.capacity, t.velocity_gain,
                     discrete_state.get_mutable_vector(self._delivered).get_mutable_value(),
                     discrete_state.get_mutable_vector(self._true).get_mutable_value(),
                     discrete_state.get_mutable_vector(self._torque).get_mutable_value())


@jit
def muscles_tick(command, q, v, cap, u_thr, u_sat, mu_min, t_fat, t_rec, rho, dt, coef, joint,
                 start, step, capacity, velocity_gain, delivered, state, torque) -> None:
    """One tick of the stimulated muscles in place: the stimulator's safety cap, the true
    activation and fatigue, and the Hill-type joint torques (state = [a, μ, ȧ])."""
    k = command.shape[0]
    a, mu, adot = state[:k], state[k:2 * k], state[2 * k:]
    for i in range(k):
        delivered[i] = min(command[i], cap[i])
    muscle_states_step(a, adot, mu, delivered, u_thr, u_sat, mu_min, t_fat, t_rec, rho, dt,
                       coef)
    muscle_torques(q, v, a * mu, joint, start, step, capacity, velocity_gain, torque)
