"""Exo-H3 client on a python-can bus: configure, command torque, stop safely, read status cycles.

The client is single-threaded by design: the rig loop calls :meth:`ExoH3Link.poll` and
:meth:`ExoH3Link.send_torques` once per 10 ms tick from one thread. Everything is in the
package's joint order (``right_hip, right_knee, left_hip, left_knee``) and SI units.

Status cycles: the H3 (16-bit mode) sends frames 50–59 every 10 ms; 59 ends a cycle. A
cycle counts only when all ten frames arrived and decoded; a repeated identifier before 59
means a new cycle started without its end, so the partial one is discarded.

Staleness follows Technaid's own rule (last frame > 20 ms late or nothing for 30 ms) in
one test: :meth:`ExoH3Link.is_stale` is true when the last complete cycle ended more than
``limit_s`` (30 ms) ago on the client's monotonic clock, as seen by the latest ``poll``.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import can
import numpy as np

from hapc_drake.rig.codecs import exo_h3_can as codec
from hapc_drake.rig.codecs.exo_h3_can import ControlType, DecodeError, Side
from hapc_drake.rig.transports.can_bus import CanTransportError

#: Control types :meth:`ExoH3Link.configure` sets: torque on hips and knees, ankles held.
CONFIGURED_CONTROL_TYPES: tuple[ControlType, ...] = (
    ControlType.TORQUE, ControlType.TORQUE, ControlType.MOTOR_STOPPED,
    ControlType.TORQUE, ControlType.TORQUE, ControlType.MOTOR_STOPPED,
)
#: Control types :meth:`ExoH3Link.safe_stop` sets on every joint.
SAFE_CONTROL_TYPES: tuple[ControlType, ...] = (ControlType.MOTOR_STOPPED,) * 6

DEFAULT_STALE_LIMIT_S = 0.030
_MAX_DRAIN = 1000  # frames per poll; bounds the time one poll can take on a flooded bus


@dataclass(frozen=True)
class ExoReading:
    """One complete H3 status cycle in SI, our 4-joint order, plus what went wrong meanwhile."""

    angles_rad: np.ndarray  # (4,)
    velocities_rad_s: np.ndarray  # (4,)
    joint_torques_nm: np.ndarray  # (4,) strain-gauge joint torque
    motor_torques_nm: np.ndarray  # (4,)
    foot_switches: tuple[bool, bool, bool, bool]  # right heel, right toe, left heel, left toe
    battery_v: float
    trigger: int
    control_types: tuple[ControlType, ...]  # in force, 6 joints, bus order (frame 59)
    error_flags: int  # frame 59 byte 6, see codec.ExoErrorFlags
    counter: int  # frame 59 cycle counter (mod 256)
    received_at: float  # client monotonic time at which frame 59 of this cycle was drained
    bus_timestamp: float  # python-can's timestamp of frame 59 (interface clock, for logs)
    cycle_index: int  # complete cycles received by this client so far (1 = first)
    decode_errors: tuple[DecodeError, ...] = field(default=())  # since the previous reading
    incomplete_cycles: int = 0  # partial cycles discarded since the previous reading


@dataclass(frozen=True)
class SafeStopReport:
    """Outcome of :meth:`ExoH3Link.safe_stop`: whether each frame went out, and any error."""

    control_type_sent: bool
    zero_torque_sent: bool
    error: str | None = None

    @property
    def ok(self) -> bool:
        """True when both the motor-stopped control type and the zero set-point were sent."""
        return self.control_type_sent and self.zero_torque_sent


class ExoH3Link:
    """Client of one Exo-H3 on a python-can bus (real PCAN-USB, SocketCAN or virtual)."""

    def __init__(
        self,
        bus: can.BusABC,
        clock: Callable[[], float] = time.monotonic,
        send_timeout_s: float = 0.002,
    ) -> None:
        """Wrap an open bus; `clock` stamps received cycles (monotonic seconds)."""
        self.bus = bus
        self._clock = clock
        self._send_timeout_s = send_timeout_s
        self._pending: dict[int, codec.Message] = {}
        self._latest: ExoReading | None = None
        self._last_cycle_time: float | None = None
        self._cycles = 0
        self._errors: list[DecodeError] = []
        self._incomplete = 0
        self.decode_error_count = 0
        self.incomplete_cycle_count = 0
        # Pre-built messages: only the data bytes change on the hot path.
        self._torque_msg = can.Message(
            arbitration_id=codec.CMD_TORQUE, is_extended_id=False, data=bytes(6)
        )

    # ------------------------------------------------------------------ commands

    def _send(self, frame: codec.Frame) -> None:
        """Send one standard frame; python-can errors become CanTransportError."""
        msg = can.Message(
            arbitration_id=frame.arbitration_id, data=frame.data, is_extended_id=False
        )
        self._send_msg(msg)

    def _send_msg(self, msg: can.Message) -> None:
        """Send a prepared message with the link's timeout; wrap failures."""
        try:
            self.bus.send(msg, timeout=self._send_timeout_s)
        except Exception as exc:
            raise CanTransportError(
                getattr(self.bus, "interface", type(self.bus).__name__),
                str(getattr(self.bus, "channel_info", "?")),
                f"send of CAN id {msg.arbitration_id} failed: {type(exc).__name__}: {exc}",
            ) from exc

    def configure(self) -> None:
        """Select 16-bit status, zero the set-point, then torque on hips/knees with ankles held."""
        self._send(codec.encode_comm_mode(codec.CommMode.STATUS_16BIT))
        self._send(codec.encode_torque([0.0] * 6)[0])  # no stale set-point when torque mode starts
        self._send(codec.encode_control_type(CONFIGURED_CONTROL_TYPES))

    def send_torques(self, torque_nm_4: Sequence[float] | np.ndarray) -> np.ndarray:
        """Send our 4 joint torques (ankles 0), clamped ±50 and rounded to 1 N·m; return those sent.

        Raises ValueError (nothing sent) for NaN/inf or a wrong shape, CanTransportError when
        the bus refuses the frame.
        """
        t = np.asarray(torque_nm_4, dtype=float)
        if t.shape != (4,):
            raise ValueError(f"expected 4 torques (our joint order), got shape {t.shape}")
        sent = [codec.quantize_torque(x) for x in t.tolist()]  # raises on NaN/inf
        r_hip, r_knee, l_hip, l_knee = sent
        self._torque_msg.data = bytearray(
            b & 0xFF for b in (r_hip, r_knee, 0, l_hip, l_knee, 0)
        )
        self._send_msg(self._torque_msg)
        return np.array(sent, dtype=float)

    def safe_stop(self) -> SafeStopReport:
        """Put every joint in control type 5 (motor stopped), zero the set-point; never raises."""
        errors: list[str] = []
        ct_sent = zero_sent = False
        try:
            self._send(codec.encode_control_type(SAFE_CONTROL_TYPES))
            ct_sent = True
        except Exception as exc:
            errors.append(f"control type 5: {exc}")
        try:
            self._send(codec.encode_torque([0.0] * 6)[0])
            zero_sent = True
        except Exception as exc:
            errors.append(f"zero torque: {exc}")
        return SafeStopReport(ct_sent, zero_sent, "; ".join(errors) or None)

    # ------------------------------------------------------------------ status

    def poll(self) -> ExoReading | None:
        """Drain received frames without blocking; return the latest complete cycle (or None).

        The returned reading is the newest complete cycle, possibly the same as last time
        (compare ``cycle_index``); its ``decode_errors`` and ``incomplete_cycles`` cover
        everything seen since the previous reading was returned. Bus read errors are
        recorded as decode errors of kind MALFORMED; poll itself does not raise.
        """
        new_cycle = False
        for _ in range(_MAX_DRAIN):
            try:
                msg = self.bus.recv(timeout=0.0)
            except Exception as exc:
                self._record_error(DecodeError(-1, b"", codec.DecodeErrorKind.MALFORMED,
                                               f"bus receive failed: {type(exc).__name__}: {exc}"))
                break
            if msg is None:
                break
            new_cycle |= self._handle(msg)
        if self._latest is None:
            return None
        if new_cycle or self._errors or self._incomplete:
            self._latest = _with_errors(self._latest, tuple(self._errors), self._incomplete)
            self._errors.clear()
            self._incomplete = 0
        else:
            self._latest = _with_errors(self._latest, (), 0)
        return self._latest

    def wait_for_reading(self, timeout_s: float, poll_every_s: float = 0.001
                         ) -> ExoReading | None:
        """Poll until a complete status cycle has come (returned) or `timeout_s` has passed
        on the link's clock (None)."""
        deadline = self._clock() + timeout_s
        while self._clock() < deadline:
            reading = self.poll()
            if reading is not None:
                return reading
            time.sleep(poll_every_s)
        return None

    def is_stale(self, now: float, limit_s: float = DEFAULT_STALE_LIMIT_S) -> bool:
        """True when no complete cycle has been seen within `limit_s` before `now` (or ever).

        With a 10 ms cycle, 30 ms without a complete cycle is both of Technaid's rules: the
        cycle's last frame (59) is more than 20 ms late, or nothing usable came for 30 ms.
        Uses what :meth:`poll` has drained, so call poll first in the same tick.
        """
        return self._last_cycle_time is None or now - self._last_cycle_time > limit_s

    @property
    def latest(self) -> ExoReading | None:
        """The latest complete cycle seen by poll (None before the first)."""
        return self._latest

    @property
    def cycles_received(self) -> int:
        """Number of complete status cycles received so far."""
        return self._cycles

    def _record_error(self, err: DecodeError) -> None:
        """Keep a decode error for the next reading and count it."""
        self.decode_error_count += 1
        if len(self._errors) < 100:  # bounded: a flooded bus must not grow memory
            self._errors.append(err)

    def _discard_pending(self) -> None:
        """Drop a partial cycle, counting it."""
        if self._pending:
            self._incomplete += 1
            self.incomplete_cycle_count += 1
        self._pending = {}

    def _handle(self, msg: can.Message) -> bool:
        """Process one received frame; True when it completed a status cycle."""
        decoded = codec.decode_frame(msg)
        if isinstance(decoded, DecodeError):
            self._record_error(decoded)
            return False
        aid = msg.arbitration_id
        if aid not in _CYCLE_SET:
            return False  # a command echoed by another node: not ours to read
        if aid in self._pending:
            self._discard_pending()  # a new cycle began before the previous one ended
        self._pending[aid] = decoded
        if aid != codec.STATUS_EXO_STATE:
            return False
        if len(self._pending) != len(_CYCLE_SET):
            self._discard_pending()
            return False
        self._cycles += 1
        now = self._clock()
        self._last_cycle_time = now
        self._latest = _assemble(self._pending, now, float(msg.timestamp), self._cycles)
        self._pending = {}
        return True


_CYCLE_SET = frozenset(codec.STATUS_CYCLE_IDS)


def _triple(p: dict[int, codec.Message], right_id: int, left_id: int) -> np.ndarray:
    """Our 4 joints from a right/left pair of three-value status frames."""
    r, lf = p[right_id], p[left_id]
    assert isinstance(r, codec.LegTriple) and isinstance(lf, codec.LegTriple)
    assert r.side is Side.RIGHT and lf.side is Side.LEFT and r.quantity is lf.quantity
    out = np.array([r.values[0], r.values[1], lf.values[0], lf.values[1]])
    out.flags.writeable = False  # readings are shared between polls: keep them immutable
    return out


def _assemble(p: dict[int, codec.Message], now: float, bus_t: float, index: int) -> ExoReading:
    """Build a reading from the ten decoded frames of one cycle."""
    fs, st = p[codec.STATUS_FOOT_SWITCHES], p[codec.STATUS_EXO_STATE]
    assert isinstance(fs, codec.FootSwitches) and isinstance(st, codec.ExoState)
    return ExoReading(
        angles_rad=_triple(p, codec.STATUS_ANGLES_RIGHT, codec.STATUS_ANGLES_LEFT),
        velocities_rad_s=_triple(p, codec.STATUS_VELOCITIES_RIGHT, codec.STATUS_VELOCITIES_LEFT),
        joint_torques_nm=_triple(
            p, codec.STATUS_JOINT_TORQUES_RIGHT, codec.STATUS_JOINT_TORQUES_LEFT
        ),
        motor_torques_nm=_triple(
            p, codec.STATUS_MOTOR_TORQUES_RIGHT, codec.STATUS_MOTOR_TORQUES_LEFT
        ),
        foot_switches=(fs.right_heel, fs.right_toe, fs.left_heel, fs.left_toe),
        battery_v=fs.battery_v,
        trigger=fs.trigger,
        control_types=st.control_types,
        error_flags=st.error_flags,
        counter=st.counter,
        received_at=now,
        bus_timestamp=bus_t,
        cycle_index=index,
    )


def _with_errors(r: ExoReading, errors: tuple[DecodeError, ...], incomplete: int) -> ExoReading:
    """Same reading with the errors/incomplete count attached (cheap dataclass copy)."""
    if r.decode_errors == errors and r.incomplete_cycles == incomplete:
        return r
    return ExoReading(
        r.angles_rad, r.velocities_rad_s, r.joint_torques_nm, r.motor_torques_nm,
        r.foot_switches, r.battery_v, r.trigger, r.control_types, r.error_flags, r.counter,
        r.received_at, r.bus_timestamp, r.cycle_index, errors, incomplete,
    )


__all__ = [
    "CONFIGURED_CONTROL_TYPES",
    "SAFE_CONTROL_TYPES",
    "ExoH3Link",
    "ExoReading",
    "SafeStopReport",
]
