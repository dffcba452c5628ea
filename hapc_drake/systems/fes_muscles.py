"""FesMuscles: the simulated subject's stimulated muscles — their true activation and fatigue
(separate from the controller's estimate) and the Hill-type joint torque they produce."""

import numpy as np
from pydrake.systems.framework import LeafSystem

from hapc_drake.muscle_bank import MuscleBank, MuscleStateModel
from hapc_drake.muscle_geometry import TorqueTables, muscle_torques
from hapc_drake.systems import layout as L


class FesMuscles(LeafSystem):
    """Inputs fes.pulse_width (µs), joint.position/velocity; state outputs fes.delivered (µs),
    `true_state` = [a (k), μ (k)] and `torque` (N·m per joint, held for a tick):
    F = a·μ·recruitment·F_max·f_L·f_V·cos α (rigid tendon), torque = F × moment arm."""

    def __init__(self, bank: MuscleBank, tables: TorqueTables, *, period_s: float,
                 stim_frequency_hz: float):
        super().__init__()
        k = bank.size
        self._k, self._bank, self._tables = k, bank, tables
        self._model = MuscleStateModel(bank, period_s, stim_frequency_hz)
        self._pw_in = self.DeclareVectorInputPort("fes.pulse_width", k)
        self._q = self.DeclareVectorInputPort("joint.position", L.N_JOINTS)
        self._v = self.DeclareVectorInputPort("joint.velocity", L.N_JOINTS)
        self._delivered = self.DeclareDiscreteState(np.zeros(k))
        self._true = self.DeclareDiscreteState(np.concatenate([np.zeros(k), np.ones(k)]))
        self._torque = self.DeclareDiscreteState(np.zeros(L.N_JOINTS))
        self._adot = self.DeclareDiscreteState(np.zeros(k))
        self.DeclareStateOutputPort("fes.delivered", self._delivered)
        self.DeclareStateOutputPort("true_state", self._true)
        self.DeclareStateOutputPort("torque", self._torque)
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._update)

    def _update(self, context, discrete_state) -> None:
        # discrete_state starts as a copy of the current state: update it in place.
        k, b, t = self._k, self._bank, self._tables
        command = self._pw_in.Eval(context)
        delivered = discrete_state.get_mutable_vector(self._delivered).get_mutable_value()
        state = discrete_state.get_mutable_vector(self._true).get_mutable_value()
        adot = discrete_state.get_mutable_vector(self._adot).get_mutable_value()
        torque = discrete_state.get_mutable_vector(self._torque).get_mutable_value()
        np.minimum(command, b.cap, out=delivered)  # the stimulator's safety cap
        a, mu = state[:k], state[k:]
        self._model.step(a, adot, mu, delivered)
        muscle_torques(self._q.Eval(context), self._v.Eval(context), a * mu, b.joint, t.start,
                       t.step, t.capacity, t.velocity_gain, torque)
