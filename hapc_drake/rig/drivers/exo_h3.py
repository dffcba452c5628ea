"""ExoH3: the Exo-H3 exoskeleton as a Drake LeafSystem with the station's exo ports. It reads
the latest complete status cycle just before each controller tick and sends the torque
command just after it, through the safety limits; any fault latches the supervisor, which
motor-stops the exoskeleton at once."""

import math
import time

import numpy as np
from pydrake.systems.framework import LeafSystem

from hapc_drake.body.exo_h3 import H3_JOINT_RANGES_RAD
from hapc_drake.ports import N_JOINTS
from hapc_drake.rig.devices.exo_h3 import ExoH3Link
from hapc_drake.rig.drivers.timing import ACT_DELAY_S, sense_offset
from hapc_drake.rig.safety import NON_FINITE, TRANSPORT_ERROR, safe_torques
from hapc_drake.rig.supervisor import RigSupervisor

FIRST_READING_TIMEOUT_S = 1.0  # the exoskeleton must report within this long of the start


class ExoH3(LeafSystem):
    """Input exo.torque (N·m, 4 joints); state outputs joint.position (rad), joint.velocity
    (rad/s), exo.torque_measured (N·m, the H3's joint torque sensors), exo.torque_sent (N·m,
    the whole-N·m set-points put on the bus) and exo.foot_switches (r heel, r toe, l heel,
    l toe; 1 = pressed).

    `ramp(t)` scales the torque at the start (0 → 1); `margin_rad` is the band inside each
    H3 range stop where only torque towards the inside passes."""

    def __init__(self, link: ExoH3Link, supervisor: RigSupervisor, *, period_s: float,
                 torque_limit_nm: float, margin_rad: float, ramp, clock=time.monotonic):
        super().__init__()
        self.link, self._supervisor, self._clock = link, supervisor, clock
        self._limit, self._margin, self._ramp = torque_limit_nm, margin_rad, ramp
        self.last_reading_s: float | None = None  # monotonic time of the latest complete cycle
        self.last_sent_age_s = math.nan  # the age of the data behind the latest set-points (s)
        self._cycle = -1
        self._command = self.DeclareVectorInputPort("exo.torque", N_JOINTS)
        self._q = self.DeclareDiscreteState(np.zeros(N_JOINTS))
        self._v = self.DeclareDiscreteState(np.zeros(N_JOINTS))
        self._measured = self.DeclareDiscreteState(np.zeros(N_JOINTS))
        self._sent = self.DeclareDiscreteState(np.zeros(N_JOINTS))
        self._feet = self.DeclareDiscreteState(np.zeros(4))
        for name, index in (("joint.position", self._q), ("joint.velocity", self._v),
                            ("exo.torque_measured", self._measured),
                            ("exo.torque_sent", self._sent), ("exo.foot_switches", self._feet)):
            self.DeclareStateOutputPort(name, index)
        self.DeclareInitializationDiscreteUpdateEvent(self._first_reading)
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, sense_offset(period_s), self._sense)
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, ACT_DELAY_S, self._act)

    def age_s(self) -> float | None:
        """Seconds since the latest complete status cycle (None before the first)."""
        return None if self.last_reading_s is None else self._clock() - self.last_reading_s

    def _take(self, reading, discrete_state) -> None:
        self._cycle, self.last_reading_s = reading.cycle_index, reading.received_at
        discrete_state.get_mutable_value(self._q)[:] = reading.angles_rad
        discrete_state.get_mutable_value(self._v)[:] = reading.velocities_rad_s
        discrete_state.get_mutable_value(self._measured)[:] = reading.joint_torques_nm
        discrete_state.get_mutable_value(self._feet)[:] = reading.foot_switches

    def _first_reading(self, context, discrete_state) -> None:
        """Wait for the first status cycle, so the controller's first tick sees real joints."""
        reading = self.link.wait_for_reading(FIRST_READING_TIMEOUT_S)
        if reading is not None:
            self._take(reading, discrete_state)
            return
        self._supervisor.trip(TRANSPORT_ERROR, "the Exo-H3 sent no status cycle within "
                              f"{FIRST_READING_TIMEOUT_S:g} s of the start", context.get_time())

    def _sense(self, context, discrete_state) -> None:
        reading = self.link.poll()
        if reading is None:
            return
        if reading.cycle_index != self._cycle:
            self._take(reading, discrete_state)
        if reading.decode_errors or reading.incomplete_cycles:
            what = reading.decode_errors[0] if reading.decode_errors else "incomplete cycle"
            self._supervisor.trip(TRANSPORT_ERROR, f"Exo-H3: malformed status: {what}",
                                  context.get_time())

    def _act(self, context, discrete_state) -> None:
        sent = discrete_state.get_mutable_value(self._sent)
        if self._supervisor.tripped:
            sent[:] = 0.0  # the supervisor motor-stopped the exoskeleton
            return
        age = self.age_s()
        if not self._supervisor.fresh_enough(age, "exo torque", context.get_time()):
            sent[:] = 0.0
            return
        self.last_sent_age_s = age
        command = self._command.Eval(context)
        if not np.all(np.isfinite(command)):
            self._supervisor.trip(NON_FINITE, f"non-finite exo.torque command {command}",
                                  context.get_time())
            sent[:] = 0.0
            return
        torque = safe_torques(command, self._limit, angles_rad=context.get_discrete_state(
            self._q).get_value(), ranges_rad=H3_JOINT_RANGES_RAD, margin_rad=self._margin,
            ramp=self._ramp(context.get_time()))
        try:
            sent[:] = self.link.send_torques(torque)
        except Exception as err:  # a dead bus: safe state, never a crashed loop
            self._supervisor.trip(TRANSPORT_ERROR, f"Exo-H3: {err}", context.get_time())
            sent[:] = 0.0
