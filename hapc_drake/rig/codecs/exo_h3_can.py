"""Technaid Exo-H3 CAN frames: encoders and a never-raising decoder; SI outside, degrees on wire.

The bus: 1 Mbit/s, standard 11-bit identifiers. Joint order in every frame is the H3's
bus order ``right hip, right knee, right ankle, left hip, left knee, left ankle``; the
package uses ``right_hip, right_knee, left_hip, left_knee`` (ankles dropped), see
:func:`bus_to_ours` / :func:`ours_to_bus`.

Frames this module speaks (``[n]`` = data length):

=====  ===  ==============================================================================
ID     len  content
=====  ===  ==============================================================================
71     6    control type, one byte per joint (:class:`ControlType`)
73     6    torque set-point, one signed byte per joint, N·m (1 N·m resolution, ±50 clamp)
85     6    communication mode in byte 0 (:class:`CommMode`); bytes 1–5 sent as 0, ignored
50/51  6    right/left joint angles: 3 × int16 LE, 0.1 ° (hip, knee, ankle)
52/53  6    right/left joint velocities: 3 × int16 LE, 0.1 °/s
54/55  6    right/left joint (strain-gauge) torques: 3 × int16 LE, 0.1 N·m
56/57  6    right/left motor torques: 3 × int16 LE, 0.1 N·m
58     7    foot switches and battery (our layout, see below)
59     8    exo state, last frame of each status cycle (our layout, see below)
=====  ===  ==============================================================================

Our layouts where the public material gives the content but not the bytes:

* **58**: bytes 0–3 = right heel, right toe, left heel, left toe, each 0 (open) or 1
  (pressed), any other value is rejected; bytes 4–5 = battery voltage × 10, uint16 LE;
  byte 6 = trigger input, uint8, passed through raw.
* **59**: bytes 0–5 = control type in force per joint (bus order, :class:`ControlType`);
  byte 6 = error flags (bit field, :class:`ExoErrorFlags`; unknown bits are kept, not
  rejected); byte 7 = status-cycle counter, uint8, wraps 255 → 0.
* **85**: sent as 6 bytes like the other commands (mode in byte 0, then zeros).

Rounding of the torque set-point: clamp to ±50 N·m, then round half away from zero
(0.5 → 1, −0.5 → −1, 2.5 → 3); NaN and ±inf raise :class:`ValueError`.
Status encoders (used by the emulator) round the same way to 0.1 units and saturate
at the int16 range.
"""

from __future__ import annotations

import enum
import math
import struct
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

# --------------------------------------------------------------------------- identifiers

CMD_CONTROL_TYPE = 71
CMD_TORQUE = 73
CMD_COMM_MODE = 85

STATUS_ANGLES_RIGHT = 50
STATUS_ANGLES_LEFT = 51
STATUS_VELOCITIES_RIGHT = 52
STATUS_VELOCITIES_LEFT = 53
STATUS_JOINT_TORQUES_RIGHT = 54
STATUS_JOINT_TORQUES_LEFT = 55
STATUS_MOTOR_TORQUES_RIGHT = 56
STATUS_MOTOR_TORQUES_LEFT = 57
STATUS_FOOT_SWITCHES = 58
STATUS_EXO_STATE = 59

#: Every frame of one 16-bit status cycle, in sending order; 59 ends the cycle.
STATUS_CYCLE_IDS: tuple[int, ...] = tuple(range(50, 60))

#: Documented H3 identifiers this codec does not implement (decoded as UNSUPPORTED_ID):
#: position, stiffness, min/max angle, assistance, task commands; the 8-bit status frames.
UNSUPPORTED_IDS: frozenset[int] = frozenset({72, 74, 75, 76, 80, 81, *range(110, 151)})

MAX_STANDARD_ID = 0x7FF
TORQUE_LIMIT_NM = 50
N_BUS_JOINTS = 6

BUS_JOINTS: tuple[str, ...] = (
    "right_hip", "right_knee", "right_ankle", "left_hip", "left_knee", "left_ankle",
)
OUR_JOINTS: tuple[str, ...] = ("right_hip", "right_knee", "left_hip", "left_knee")
#: Index into the 6-joint bus order of each of our 4 joints.
OUR_TO_BUS_INDEX: tuple[int, ...] = (0, 1, 3, 4)


class ControlType(enum.IntEnum):
    """Per-joint control type of the H3 (command 71 and state frame 59)."""

    MOTOR_DISABLED = 0
    POSITION = 1
    STIFFNESS = 2
    TORQUE = 3
    MOTOR_STOPPED = 5
    OPEN_LOOP = 6
    TASK = 7


class CommMode(enum.IntEnum):
    """Status format the H3 sends (command 85, byte 0)."""

    STATUS_8BIT = 1
    STATUS_16BIT = 3


class Quantity(enum.Enum):
    """What a three-value status frame (50–57) carries, with its SI unit."""

    ANGLE = "rad"
    VELOCITY = "rad/s"
    JOINT_TORQUE = "N·m"
    MOTOR_TORQUE = "N·m (motor)"


class Side(enum.Enum):
    """Which leg a per-leg status frame describes."""

    RIGHT = "right"
    LEFT = "left"


class ExoErrorFlags(enum.IntFlag):
    """Bits of frame 59 byte 6 (our layout; the emulator sets these, the H3 may set others)."""

    NONE = 0
    ANGLE_LIMIT = 0x01  # a reported angle was clamped to the joint's range
    TORQUE_LIMIT = 0x02  # a torque set-point was clamped to ±50 N·m
    LOW_BATTERY = 0x04
    COMMAND_REJECTED = 0x08  # a malformed or unsupported command was received


class DecodeErrorKind(enum.Enum):
    """Why a frame could not be decoded."""

    EXTENDED_ID = "extended (29-bit) identifier"
    REMOTE_FRAME = "remote frame"
    ERROR_FRAME = "error frame"
    ID_OUT_OF_RANGE = "identifier outside 0..0x7FF"
    UNKNOWN_ID = "unknown identifier"
    UNSUPPORTED_ID = "documented H3 identifier not implemented by this codec"
    WRONG_LENGTH = "wrong data length"
    BAD_VALUE = "value out of range"
    MALFORMED = "malformed input"


# --------------------------------------------------------------------------- messages


class Frame(NamedTuple):
    """One encoded CAN frame: standard identifier and data bytes."""

    arbitration_id: int
    data: bytes


@dataclass(frozen=True)
class ControlTypeCommand:
    """Command 71: the control type of each of the 6 joints (bus order)."""

    control_types: tuple[ControlType, ...]


@dataclass(frozen=True)
class TorqueCommand:
    """Command 73: the torque set-point per joint, whole N·m (bus order)."""

    torques_nm: tuple[int, ...]


@dataclass(frozen=True)
class CommModeCommand:
    """Command 85: the status format to send."""

    mode: CommMode


@dataclass(frozen=True)
class LegTriple:
    """Status 50–57: one quantity for one leg's hip, knee, ankle, in SI (rad, rad/s, N·m)."""

    quantity: Quantity
    side: Side
    values: tuple[float, float, float]


@dataclass(frozen=True)
class FootSwitches:
    """Status 58: the four insole switches (True = pressed), battery voltage and trigger."""

    right_heel: bool
    right_toe: bool
    left_heel: bool
    left_toe: bool
    battery_v: float
    trigger: int


@dataclass(frozen=True)
class ExoState:
    """Status 59 (ends a cycle): control type in force per joint, error flags, cycle counter."""

    control_types: tuple[ControlType, ...]
    error_flags: int
    counter: int


Message = ControlTypeCommand | TorqueCommand | CommModeCommand | LegTriple | FootSwitches | ExoState


@dataclass(frozen=True)
class DecodeError:
    """A frame the decoder refused, with the reason; returned, never raised."""

    arbitration_id: int
    data: bytes
    kind: DecodeErrorKind
    detail: str

    def __str__(self) -> str:
        """Readable one-line description for logs."""
        raw = self.data.hex(" ")
        return f"CAN id {self.arbitration_id} [{raw}]: {self.kind.value}: {self.detail}"


# --------------------------------------------------------------------------- joint order


def bus_to_ours(values6: Sequence[float] | np.ndarray) -> np.ndarray:
    """Pick our 4 joints (right hip, knee, left hip, knee) from a 6-joint bus-order sequence."""
    arr = np.asarray(values6, dtype=float)
    if arr.shape != (N_BUS_JOINTS,):
        raise ValueError(f"expected 6 bus-order values, got shape {arr.shape}")
    return arr[list(OUR_TO_BUS_INDEX)]


def ours_to_bus(values4: Sequence[float] | np.ndarray, ankle: float = 0.0) -> np.ndarray:
    """Spread our 4 joints into the 6-joint bus order, filling both ankles with `ankle`."""
    arr = np.asarray(values4, dtype=float)
    if arr.shape != (len(OUR_JOINTS),):
        raise ValueError(f"expected 4 values (our joint order), got shape {arr.shape}")
    out = np.full(N_BUS_JOINTS, float(ankle))
    out[list(OUR_TO_BUS_INDEX)] = arr
    return out


def legs_to_ours(right3: Sequence[float], left3: Sequence[float]) -> np.ndarray:
    """Join per-leg (hip, knee, ankle) triples into our 4-joint order, dropping ankles."""
    if len(right3) != 3 or len(left3) != 3:
        raise ValueError("expected (hip, knee, ankle) triples")
    return np.array([right3[0], right3[1], left3[0], left3[1]], dtype=float)


def ours_to_legs(
    values4: Sequence[float] | np.ndarray, ankle: float = 0.0
) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """Split our 4-joint values into right and left (hip, knee, ankle) triples."""
    b = ours_to_bus(values4, ankle)
    return (float(b[0]), float(b[1]), float(b[2])), (float(b[3]), float(b[4]), float(b[5]))


# --------------------------------------------------------------------------- quantisation


def round_half_away(x: float) -> int:
    """Round to the nearest integer, halves away from zero (0.5 → 1, −2.5 → −3)."""
    if not math.isfinite(x):
        raise ValueError(f"cannot round non-finite value {x!r}")
    a = abs(x)
    q = math.floor(a)
    if a - q >= 0.5:  # exact test: avoids floor(a + 0.5) misrounding 0.49999999999999994
        q += 1
    return int(q) if x >= 0 else -int(q)


def quantize_torque(torque_nm: float) -> int:
    """Torque set-point as sent on the bus: clamp to ±50 N·m, round half away from zero."""
    t = float(torque_nm)
    if not math.isfinite(t):
        raise ValueError(f"torque set-point must be finite, got {torque_nm!r}")
    t = min(max(t, -TORQUE_LIMIT_NM), TORQUE_LIMIT_NM)
    return round_half_away(t)


_INT16_MIN, _INT16_MAX = -32768, 32767
_RAD_TO_DECIDEG = 1800.0 / math.pi
_DECIDEG_TO_RAD = math.pi / 1800.0


def _to_tenths(value_si: float, quantity: Quantity) -> int:
    """SI value to the wire's 0.1-unit int16 (degrees for angles/velocities), saturating."""
    v = float(value_si)
    if not math.isfinite(v):
        raise ValueError(f"{quantity.name} value must be finite, got {value_si!r}")
    scaled = v * _RAD_TO_DECIDEG if quantity in (Quantity.ANGLE, Quantity.VELOCITY) else v * 10.0
    scaled = min(max(scaled, float(_INT16_MIN)), float(_INT16_MAX))
    return round_half_away(scaled)


def _from_tenths(raw: int, quantity: Quantity) -> float:
    """The wire's 0.1-unit int16 to SI (rad, rad/s, N·m)."""
    if quantity in (Quantity.ANGLE, Quantity.VELOCITY):
        return raw * _DECIDEG_TO_RAD
    return raw / 10.0


# --------------------------------------------------------------------------- encoders

_TRIPLE_IDS: dict[tuple[Quantity, Side], int] = {
    (Quantity.ANGLE, Side.RIGHT): STATUS_ANGLES_RIGHT,
    (Quantity.ANGLE, Side.LEFT): STATUS_ANGLES_LEFT,
    (Quantity.VELOCITY, Side.RIGHT): STATUS_VELOCITIES_RIGHT,
    (Quantity.VELOCITY, Side.LEFT): STATUS_VELOCITIES_LEFT,
    (Quantity.JOINT_TORQUE, Side.RIGHT): STATUS_JOINT_TORQUES_RIGHT,
    (Quantity.JOINT_TORQUE, Side.LEFT): STATUS_JOINT_TORQUES_LEFT,
    (Quantity.MOTOR_TORQUE, Side.RIGHT): STATUS_MOTOR_TORQUES_RIGHT,
    (Quantity.MOTOR_TORQUE, Side.LEFT): STATUS_MOTOR_TORQUES_LEFT,
}
_ID_TRIPLES: dict[int, tuple[Quantity, Side]] = {v: k for k, v in _TRIPLE_IDS.items()}

_LENGTHS: dict[int, int] = {
    CMD_CONTROL_TYPE: 6,
    CMD_TORQUE: 6,
    CMD_COMM_MODE: 6,
    **{i: 6 for i in _ID_TRIPLES},
    STATUS_FOOT_SWITCHES: 7,
    STATUS_EXO_STATE: 8,
}

_S3H = struct.Struct("<3h")
_S6b = struct.Struct("<6b")
_S58 = struct.Struct("<4BHB")


def _six(values: Sequence[object], what: str) -> tuple:
    """Check a per-joint sequence has the 6 bus-order entries."""
    t = tuple(values)
    if len(t) != N_BUS_JOINTS:
        raise ValueError(f"{what}: expected 6 bus-order values, got {len(t)}")
    return t


def encode_control_type(control_types: Sequence[ControlType | int]) -> Frame:
    """Command 71 for 6 joints (bus order); raises ValueError on an unknown control type."""
    types = tuple(ControlType(int(c)) for c in _six(control_types, "control type"))
    return Frame(CMD_CONTROL_TYPE, bytes(types))


def encode_torque(torques_nm: Sequence[float] | np.ndarray) -> tuple[Frame, tuple[int, ...]]:
    """Command 73 for 6 joints (bus order) and the whole-N·m values actually put on the wire."""
    sent = tuple(quantize_torque(t) for t in _six(list(torques_nm), "torque"))
    return Frame(CMD_TORQUE, _S6b.pack(*sent)), sent


def encode_comm_mode(mode: CommMode | int) -> Frame:
    """Command 85: choose 8- or 16-bit status; raises ValueError on an unknown mode."""
    return Frame(CMD_COMM_MODE, bytes((int(CommMode(int(mode))), 0, 0, 0, 0, 0)))


def encode_leg_triple(quantity: Quantity, side: Side, values_si: Sequence[float]) -> Frame:
    """Status 50–57: one leg's hip, knee, ankle values given in SI (rad, rad/s, N·m)."""
    if len(values_si) != 3:
        raise ValueError("expected (hip, knee, ankle) values")
    raw = [_to_tenths(v, quantity) for v in values_si]
    return Frame(_TRIPLE_IDS[(quantity, side)], _S3H.pack(*raw))


def encode_foot_switches(
    right_heel: bool, right_toe: bool, left_heel: bool, left_toe: bool,
    battery_v: float, trigger: int = 0,
) -> Frame:
    """Status 58 in our layout: 4 switch bytes 0/1, battery V×10 uint16 LE, trigger byte."""
    if not math.isfinite(battery_v):
        raise ValueError(f"battery voltage must be finite, got {battery_v!r}")
    b10 = min(max(round_half_away(battery_v * 10.0), 0), 0xFFFF)
    if not 0 <= int(trigger) <= 0xFF:
        raise ValueError(f"trigger must fit a byte, got {trigger!r}")
    data = _S58.pack(
        int(bool(right_heel)), int(bool(right_toe)), int(bool(left_heel)), int(bool(left_toe)),
        b10, int(trigger),
    )
    return Frame(STATUS_FOOT_SWITCHES, data)


def encode_exo_state(
    control_types: Sequence[ControlType | int], error_flags: int = 0, counter: int = 0
) -> Frame:
    """Status 59 in our layout: 6 control types, error-flag byte, cycle counter (mod 256)."""
    types = tuple(ControlType(int(c)) for c in _six(control_types, "control type"))
    if not 0 <= int(error_flags) <= 0xFF:
        raise ValueError(f"error flags must fit a byte, got {error_flags!r}")
    return Frame(STATUS_EXO_STATE, bytes((*types, int(error_flags), int(counter) & 0xFF)))


def encode(message: Message) -> Frame:
    """Encode any message of this module (inverse of :func:`decode`, up to quantisation)."""
    if isinstance(message, ControlTypeCommand):
        return encode_control_type(message.control_types)
    if isinstance(message, TorqueCommand):
        return encode_torque(message.torques_nm)[0]
    if isinstance(message, CommModeCommand):
        return encode_comm_mode(message.mode)
    if isinstance(message, LegTriple):
        return encode_leg_triple(message.quantity, message.side, message.values)
    if isinstance(message, FootSwitches):
        m = message
        return encode_foot_switches(
            m.right_heel, m.right_toe, m.left_heel, m.left_toe, m.battery_v, m.trigger
        )
    if isinstance(message, ExoState):
        return encode_exo_state(message.control_types, message.error_flags, message.counter)
    raise TypeError(f"not an Exo-H3 message: {message!r}")


# --------------------------------------------------------------------------- decoder

_CONTROL_TYPE_VALUES = frozenset(int(c) for c in ControlType)
_COMM_MODE_VALUES = frozenset(int(c) for c in CommMode)


def _control_types(aid: int, data: bytes, raw: bytes) -> tuple[ControlType, ...] | DecodeError:
    """Parse 6 control-type bytes, or say which joint carries an unknown value."""
    bad = [(i, v) for i, v in enumerate(raw) if v not in _CONTROL_TYPE_VALUES]
    if bad:
        i, v = bad[0]
        return DecodeError(
            aid, data, DecodeErrorKind.BAD_VALUE,
            f"control type {v} on joint {BUS_JOINTS[i]} (valid: {sorted(_CONTROL_TYPE_VALUES)})",
        )
    return tuple(ControlType(v) for v in raw)


def _decode_checked(aid: int, data: bytes) -> Message | DecodeError:
    """Decode a frame whose identifier is known and whose length has been checked."""
    if aid in _ID_TRIPLES:
        quantity, side = _ID_TRIPLES[aid]
        h, k, a = (_from_tenths(r, quantity) for r in _S3H.unpack(data))
        return LegTriple(quantity, side, (h, k, a))
    if aid == STATUS_FOOT_SWITCHES:
        rh, rt, lh, lt, b10, trig = _S58.unpack(data)
        switches = (rh, rt, lh, lt)
        if any(s not in (0, 1) for s in switches):
            return DecodeError(aid, data, DecodeErrorKind.BAD_VALUE,
                               f"foot switch bytes must be 0 or 1, got {switches}")
        return FootSwitches(bool(rh), bool(rt), bool(lh), bool(lt), b10 / 10.0, trig)
    if aid == STATUS_EXO_STATE:
        types = _control_types(aid, data, data[:6])
        if isinstance(types, DecodeError):
            return types
        return ExoState(types, data[6], data[7])
    if aid == CMD_CONTROL_TYPE:
        types = _control_types(aid, data, data)
        if isinstance(types, DecodeError):
            return types
        return ControlTypeCommand(types)
    if aid == CMD_TORQUE:
        return TorqueCommand(_S6b.unpack(data))
    if aid == CMD_COMM_MODE:
        if data[0] not in _COMM_MODE_VALUES:
            return DecodeError(aid, data, DecodeErrorKind.BAD_VALUE,
                               f"communication mode {data[0]} (valid: 1 = 8-bit, 3 = 16-bit)")
        return CommModeCommand(CommMode(data[0]))
    raise AssertionError(f"identifier {aid} has a length but no parser")  # pragma: no cover


def decode(
    arbitration_id: int,
    data: bytes | bytearray | Sequence[int],
    *,
    is_extended_id: bool = False,
    is_remote_frame: bool = False,
    is_error_frame: bool = False,
) -> Message | DecodeError:
    """Decode one received frame to an SI message, or return a DecodeError; never raises."""
    try:
        aid = int(arbitration_id)
        if isinstance(data, int):
            raise TypeError("data must be a byte sequence, not an int")
        raw = bytes(data)
    except Exception as exc:  # the caller's loop must never see an exception
        try:
            aid = int(arbitration_id)
        except Exception:
            aid = -1
        return DecodeError(aid, b"", DecodeErrorKind.MALFORMED, f"{type(exc).__name__}: {exc}")
    try:
        if is_error_frame:
            return DecodeError(aid, raw, DecodeErrorKind.ERROR_FRAME, "bus error frame")
        if is_extended_id:
            return DecodeError(aid, raw, DecodeErrorKind.EXTENDED_ID,
                               "the H3 uses standard 11-bit identifiers only")
        if is_remote_frame:
            return DecodeError(aid, raw, DecodeErrorKind.REMOTE_FRAME, "the H3 sends no RTR frames")
        if not 0 <= aid <= MAX_STANDARD_ID:
            return DecodeError(aid, raw, DecodeErrorKind.ID_OUT_OF_RANGE,
                               f"{aid} does not fit 11 bits")
        if aid in UNSUPPORTED_IDS:
            return DecodeError(aid, raw, DecodeErrorKind.UNSUPPORTED_ID,
                               f"identifier {aid} is not implemented (16-bit status mode only)")
        expected = _LENGTHS.get(aid)
        if expected is None:
            return DecodeError(aid, raw, DecodeErrorKind.UNKNOWN_ID, f"identifier {aid}")
        if len(raw) != expected:
            return DecodeError(aid, raw, DecodeErrorKind.WRONG_LENGTH,
                               f"expected {expected} bytes, got {len(raw)}")
        return _decode_checked(aid, raw)
    except Exception as exc:  # defensive: a codec bug must not stop the loop
        return DecodeError(aid, raw, DecodeErrorKind.MALFORMED, f"{type(exc).__name__}: {exc}")


def decode_frame(frame) -> Message | DecodeError:
    """`decode` of a received frame with python-can's Message attributes (arbitration_id,
    data, is_extended_id, is_remote_frame, is_error_frame); no python-can import here."""
    return decode(frame.arbitration_id, frame.data, is_extended_id=frame.is_extended_id,
                  is_remote_frame=frame.is_remote_frame, is_error_frame=frame.is_error_frame)
