"""Exo-H3 emulator: a thread on its own python-can bus answering commands and sending status.

Behaviour (from the H3 facts in the protocol notes, plus our documented choices):

* Listens for commands 71 (control type), 73 (torque set-point) and 85 (communication mode);
  every received frame is recorded (:attr:`ExoH3Emulator.commands`), malformed ones too.
* Starts as a powered-on H3 would be assumed to: all joints ``MOTOR_DISABLED``, set-point 0,
  communication mode 8-bit. The 8-bit status frames (110–150) are **not** emulated: the
  emulator sends status only once put in 16-bit mode (command 85, byte 0 = 3).
* Every ``period_s`` (10 ms) it steps its :class:`Legs` once with the torque in force —
  the set-point, clamped to ±50 N·m, on joints in ``TORQUE`` control type, 0 on the others —
  then, in 16-bit mode and unless silenced, sends frames 50–59 (59 last). Reported angles
  are clamped to the H3's ranges (hip −30…105°, knee −5…105°); frame 59 carries the control
  types, error flags (ANGLE_LIMIT, TORQUE_LIMIT, COMMAND_REJECTED for that cycle) and a
  cycle counter. Ankles report 0.
* Faults, settable from any thread: :meth:`silence`, :meth:`delay_last_frame`,
  :meth:`corrupt_next_frames`, and :meth:`resume` (clears all).

The legs keep stepping while the emulator is silenced or in 8-bit mode (the body moves
whether or not the bus talks). ``dt_s`` passed to the legs is the nominal period.
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import can
import numpy as np

from hapc_drake.rig.codecs import exo_h3_can as codec
from hapc_drake.rig.codecs.exo_h3_can import (
    CommMode,
    ControlType,
    DecodeError,
    ExoErrorFlags,
    Quantity,
    Side,
)
from hapc_drake.rig.realtime import hold_fifo
from hapc_drake.rig.transports.can_bus import open_bus

HISTORY = 100_000  # received commands the emulator keeps, newest last

#: The H3's joint ranges in our 4-joint order (rad): hip −30…105°, knee −5…105°.
ANGLE_MIN_RAD = np.deg2rad([-30.0, -5.0, -30.0, -5.0])
ANGLE_MAX_RAD = np.deg2rad([105.0, 105.0, 105.0, 105.0])
DEFAULT_PERIOD_S = 0.010


@dataclass(frozen=True)
class LegsState:
    """What the legs report after a step, our 4-joint order, SI."""

    angles_rad: np.ndarray  # (4,)
    velocities_rad_s: np.ndarray  # (4,)
    joint_torques_nm: np.ndarray  # (4,) what the strain gauges would read
    foot_switches: tuple[bool, bool, bool, bool]  # right heel, right toe, left heel, left toe


class Legs(Protocol):
    """The emulated body: advance by `dt_s` under the exo torque, return the new state.

    Called from the emulator thread once per status period with ``torque_nm`` of shape
    (4,) in our joint order (right hip, right knee, left hip, left knee), N·m, already
    clamped to ±50 and 0 on joints not in torque control. Must return within the period
    to keep the 10 ms status rate. A Drake simulation can implement this for
    hardware-in-the-loop runs.
    """

    def step(self, torque_nm: np.ndarray, dt_s: float) -> LegsState:
        """Advance the legs one period under `torque_nm`; return the state reached."""
        ...


class DampedLegs:
    """Default test legs: each joint I·q̈ + b·q̇ + k·(q − q_rest) = τ (semi-implicit Euler).

    Foot switches: both switches of a foot read pressed while that leg's hip flexion is
    below `stance_hip_rad` (10° by default), a crude stance cue for tests.
    """

    def __init__(
        self,
        inertia_kg_m2: float = 0.3,
        damping_nm_s: float = 3.0,
        stiffness_nm: float = 20.0,
        rest_rad: np.ndarray | None = None,
        initial_rad: np.ndarray | None = None,
        stance_hip_rad: float = math.radians(10.0),
    ) -> None:
        """Set the per-joint parameters (scalars for all joints) and the initial angles."""
        self.inertia = inertia_kg_m2
        self.damping = damping_nm_s
        self.stiffness = stiffness_nm
        self.rest = np.zeros(4) if rest_rad is None else np.asarray(rest_rad, float).copy()
        self.q = self.rest.copy() if initial_rad is None else np.asarray(initial_rad, float).copy()
        self.qd = np.zeros(4)
        self.stance_hip_rad = stance_hip_rad
        self.last_torque_nm = np.zeros(4)
        self.steps = 0

    def step(self, torque_nm: np.ndarray, dt_s: float) -> LegsState:
        """Advance every joint one step under its torque."""
        tau = np.asarray(torque_nm, dtype=float).reshape(4)
        self.last_torque_nm = tau.copy()
        qdd = (tau - self.damping * self.qd - self.stiffness * (self.q - self.rest)) / self.inertia
        self.qd = self.qd + dt_s * qdd
        self.q = self.q + dt_s * self.qd
        self.steps += 1
        right_stance = bool(self.q[0] < self.stance_hip_rad)
        left_stance = bool(self.q[2] < self.stance_hip_rad)
        return LegsState(
            angles_rad=self.q.copy(),
            velocities_rad_s=self.qd.copy(),
            joint_torques_nm=tau.copy(),
            foot_switches=(right_stance, right_stance, left_stance, left_stance),
        )


@dataclass(frozen=True)
class ReceivedCommand:
    """One frame the emulator received: monotonic time, identifier, decoded values or error."""

    time_s: float
    arbitration_id: int
    values: tuple[int, ...]  # control types / raw set-points / (mode,); raw bytes if error
    error: DecodeError | None = None


class ExoH3Emulator:
    """Protocol-faithful stand-in for the Exo-H3 on a python-can bus, run in its own thread."""

    def __init__(
        self,
        channel: str,
        *,
        interface: str = "virtual",
        legs: Legs | None = None,
        period_s: float = DEFAULT_PERIOD_S,
        battery_v: float = 24.0,
        initial_comm_mode: CommMode = CommMode.STATUS_8BIT,
        bus: can.BusABC | None = None,
        clock: Callable[[], float] = time.monotonic,
        start: bool = True,
        fifo_priority: int | None = None,
    ) -> None:
        """Open its own bus on `interface`/`channel` (or use `bus`) and start unless told not to.
        `fifo_priority`: run the thread under SCHED_FIFO at that priority where the OS allows
        (a device keeps its own time, whatever else the computer runs)."""
        self._fifo_priority = fifo_priority
        self.legs: Legs = DampedLegs() if legs is None else legs
        self.period_s = float(period_s)
        self.battery_v = float(battery_v)
        self._clock = clock
        self._own_bus = bus is None
        self.bus = open_bus(interface, channel) if bus is None else bus
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._control_types: list[ControlType] = [ControlType.MOTOR_DISABLED] * 6
        self._setpoint_raw: list[int] = [0] * 6
        self._comm_mode = CommMode(initial_comm_mode)
        # the latest commands (bounded: a long emulated session must not grow without end)
        self._commands: deque[ReceivedCommand] = deque(maxlen=HISTORY)
        self._cycles_sent = 0
        self._steps = 0
        self._applied = np.zeros(4)
        self._last_state: LegsState | None = None
        self._rejected_since_cycle = False
        self._silenced = False
        self._late_s = 0.0
        self._corrupt: list[int] = []  # identifiers to send with a wrong length, one per cycle
        self._cycle_cv = threading.Condition(self._lock)
        self.thread_error: BaseException | None = None
        self.send_errors = 0
        self._thread = threading.Thread(target=self._run, name="ExoH3Emulator", daemon=True)
        if start:
            self.start()

    # ------------------------------------------------------------------ lifecycle

    def start(self) -> None:
        """Start the emulator thread."""
        self._thread.start()

    def close(self) -> None:
        """Stop the thread and shut down the bus it opened; safe to call twice."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=1.0)
        if self._own_bus:
            with contextlib.suppress(Exception):  # closing must not fail the caller's teardown
                self.bus.shutdown()
            self._own_bus = False

    def __enter__(self) -> ExoH3Emulator:
        """Use as a context manager; closes on exit."""
        return self

    def __exit__(self, *exc: object) -> None:
        """Close on leaving the with-block."""
        self.close()

    # ------------------------------------------------------------------ observation

    @property
    def control_types(self) -> tuple[ControlType, ...]:
        """Control type per joint, 6 joints in bus order."""
        with self._lock:
            return tuple(self._control_types)

    @property
    def comm_mode(self) -> CommMode:
        """Current communication mode."""
        with self._lock:
            return self._comm_mode

    @property
    def torque_setpoint_nm(self) -> tuple[int, ...]:
        """Last received set-point per joint (bus order) after the ±50 N·m clamp."""
        with self._lock:
            return tuple(_clamp50(v) for v in self._setpoint_raw)

    @property
    def applied_torque_nm(self) -> np.ndarray:
        """Torque given to the legs at the last step, our 4-joint order."""
        with self._lock:
            return self._applied.copy()

    @property
    def commands(self) -> list[ReceivedCommand]:
        """Every frame received so far, in order (a copy)."""
        with self._lock:
            return list(self._commands)

    @property
    def cycles_sent(self) -> int:
        """Number of full status cycles (50–59) sent so far."""
        with self._lock:
            return self._cycles_sent

    @property
    def steps(self) -> int:
        """Number of times the legs were stepped."""
        with self._lock:
            return self._steps

    @property
    def last_state(self) -> LegsState | None:
        """The legs' state after the last step (unclamped)."""
        with self._lock:
            return self._last_state

    def wait_cycles(self, n: int, timeout_s: float = 1.0) -> bool:
        """Block until `n` more status cycles have been sent; False on timeout."""
        with self._cycle_cv:
            target = self._cycles_sent + n
            return self._cycle_cv.wait_for(lambda: self._cycles_sent >= target, timeout_s)

    # ------------------------------------------------------------------ faults

    def silence(self) -> None:
        """Stop sending status frames (legs keep stepping, commands still handled)."""
        with self._lock:
            self._silenced = True

    def delay_last_frame(self, delay_s: float) -> None:
        """Send each cycle's frame 59 `delay_s` after frame 58 (until resume)."""
        with self._lock:
            self._late_s = max(0.0, float(delay_s))

    def corrupt_next_frames(self, count: int = 1, arbitration_id: int = 50) -> None:
        """Send `arbitration_id` one byte short in each of the next `count` cycles."""
        with self._lock:
            self._corrupt.extend([int(arbitration_id)] * int(count))

    def resume(self) -> None:
        """Clear every injected fault."""
        with self._lock:
            self._silenced = False
            self._late_s = 0.0
            self._corrupt.clear()

    # ------------------------------------------------------------------ thread

    def _run(self) -> None:
        """Thread body: serve commands between status cycles on a fixed 10 ms schedule."""
        if self._fifo_priority is not None:
            hold_fifo(self._fifo_priority)
        try:
            next_t = self._clock()
            while not self._stop.is_set():
                now = self._clock()
                if now < next_t:
                    self._serve_until(next_t)
                    continue
                self._cycle()
                next_t += self.period_s
                if next_t < self._clock() - self.period_s:  # fell far behind: resynchronise
                    next_t = self._clock() + self.period_s
        except BaseException as exc:  # recorded for the tests; the thread ends
            self.thread_error = exc

    def _serve_until(self, t_end: float) -> None:
        """Receive and apply commands until `t_end` (monotonic) or stop."""
        while not self._stop.is_set():
            remaining = t_end - self._clock()
            if remaining <= 0:
                return
            msg = self.bus.recv(timeout=min(remaining, 0.005))
            if msg is not None:
                self._apply(msg)

    def _apply(self, msg: can.Message) -> None:
        """Record one received frame and update the joint state it commands."""
        decoded = codec.decode_frame(msg)
        t = self._clock()
        with self._lock:
            if isinstance(decoded, DecodeError):
                self._commands.append(
                    ReceivedCommand(t, msg.arbitration_id, tuple(bytes(msg.data)), decoded)
                )
                self._rejected_since_cycle = True
            elif isinstance(decoded, codec.ControlTypeCommand):
                self._control_types = list(decoded.control_types)
                self._commands.append(ReceivedCommand(
                    t, msg.arbitration_id, tuple(int(c) for c in decoded.control_types)
                ))
            elif isinstance(decoded, codec.TorqueCommand):
                self._setpoint_raw = list(decoded.torques_nm)
                self._commands.append(ReceivedCommand(t, msg.arbitration_id, decoded.torques_nm))
            elif isinstance(decoded, codec.CommModeCommand):
                self._comm_mode = decoded.mode
                self._commands.append(ReceivedCommand(t, msg.arbitration_id, (int(decoded.mode),)))
            else:  # a status frame from another node: not a command, noted but ignored
                self._commands.append(
                    ReceivedCommand(t, msg.arbitration_id, tuple(bytes(msg.data)))
                )

    def _cycle(self) -> None:
        """Step the legs with the torque in force, then send one status cycle if due."""
        with self._lock:
            torque_limited = any(abs(v) > codec.TORQUE_LIMIT_NM for v in self._setpoint_raw)
            applied6 = [
                float(_clamp50(v)) if ct is ControlType.TORQUE else 0.0
                for v, ct in zip(self._setpoint_raw, self._control_types, strict=True)
            ]
        applied = codec.bus_to_ours(applied6)
        state = self.legs.step(applied.copy(), self.period_s)  # outside the lock: may be slow
        with self._lock:
            self._applied = applied
            self._last_state = state
            self._steps += 1
            send = self._comm_mode is CommMode.STATUS_16BIT and not self._silenced
            late_s = self._late_s
            corrupt_id = self._corrupt.pop(0) if send and self._corrupt else None
            flags = ExoErrorFlags.NONE
            if torque_limited:
                flags |= ExoErrorFlags.TORQUE_LIMIT
            if self._rejected_since_cycle:
                flags |= ExoErrorFlags.COMMAND_REJECTED
                self._rejected_since_cycle = False
            control_types = tuple(self._control_types)
            counter = self._cycles_sent
        if not send:
            return
        q = np.asarray(state.angles_rad, dtype=float)
        q_rep = np.clip(q, ANGLE_MIN_RAD, ANGLE_MAX_RAD)
        if np.any(q_rep != q):
            flags |= ExoErrorFlags.ANGLE_LIMIT
        frames = _status_frames(q_rep, state, applied, self.battery_v)
        frames.append(codec.encode_exo_state(control_types, int(flags), counter))
        for frame in frames:
            if frame.arbitration_id == codec.STATUS_EXO_STATE and late_s > 0:
                self._serve_until(self._clock() + late_s)
            data = frame.data[:-1] if frame.arbitration_id == corrupt_id else frame.data
            try:
                self.bus.send(can.Message(
                    arbitration_id=frame.arbitration_id, data=data, is_extended_id=False
                ))
            except can.CanError:
                self.send_errors += 1
        with self._cycle_cv:
            self._cycles_sent += 1
            self._cycle_cv.notify_all()


def _clamp50(v: int) -> int:
    """The H3's set-point clamp, ±50 N·m."""
    return max(-codec.TORQUE_LIMIT_NM, min(codec.TORQUE_LIMIT_NM, int(v)))


def _status_frames(
    q_rad: np.ndarray, state: LegsState, motor_nm: np.ndarray, battery_v: float
) -> list[codec.Frame]:
    """Frames 50–58 of one cycle (ankles 0); frame 59 is added by the caller."""
    frames: list[codec.Frame] = []
    for quantity, values in (
        (Quantity.ANGLE, q_rad),
        (Quantity.VELOCITY, state.velocities_rad_s),
        (Quantity.JOINT_TORQUE, state.joint_torques_nm),
        (Quantity.MOTOR_TORQUE, motor_nm),
    ):
        right, left = codec.ours_to_legs(values)
        frames.append(codec.encode_leg_triple(quantity, Side.RIGHT, right))
        frames.append(codec.encode_leg_triple(quantity, Side.LEFT, left))
    frames.append(codec.encode_foot_switches(*state.foot_switches, battery_v=battery_v))
    return frames
