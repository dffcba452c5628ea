"""ScienceMode 3 low-level codec for the Hasomed RehaMove3: framing, stuffing, CRC, typed packets.

Plain Python: no I/O, no Drake. The wire facts come from ``shared/protocols.md``; this docstring
states how they were read and every choice made where that summary is silent.

Frame on the wire::

    0xF0 | length (4 B) | checksum (4 B) | number+command (2 B) | data (n B) | 0x0F
           always stuffed  always stuffed  \\_____ stuffed where needed _____/

Readings
--------
* **Stuffing.** Between start and stop, any 0xF0, 0x0F or 0x81 is sent as ``0x81, byte ^ 0x55``.
  The length and checksum fields are *always* sent that way (each of their 2 bytes, so 4 B on
  the wire each), even when the byte is not special. Consequently a raw 0xF0/0x0F/0x81 can appear
  in the escaped half of those fields (e.g. length byte 0xA5 -> ``0x81 0xF0``); the decoder
  therefore reads the 8 field bytes by position and only searches for the stop byte after them.
* **Length** is the length *on the wire*, start and stop included, after stuffing (that is what
  the vendor document means): ``length = 10 + len(stuffed number+command+data)``. A decoded frame
  must satisfy ``len(frame) == length``. Frames above 1200 B are rejected.
* **Checksum** is CRC-16/XMODEM (poly 0x1021, init 0, no reflection, no final xor) computed over
  the *stuffed* number+command+data bytes, i.e. exactly the bytes that follow the checksum field.
* **Byte order** is big-endian for every multi-byte field (length, checksum, the
  number+command word, the 32-bit point words, 16-bit fields in answers).
* **Number+command word** (16 bit): packet number 0-63 in bits 15-10, command in bits 9-0.
* **Ll_init data** (1 B): bits 1-3 high-voltage level, bits 0 and 4-7 zero. Levels 2-6 are read
  as 30, 60, 90, 120, 150 V (protocols.md gives "2 = 30 V ... 6 = 150 V"); level 7 is undefined
  and rejected.
* **Ll_channel_config data**: byte 0 = bit 7 execute, bits 6-5 channel, bit 4 zero, bits 3-0
  number of points - 1; then per point one 32-bit big-endian word laid out as
  ``duration_us << 20 | current_code << 10 | reserved`` -- duration in the top 12 bits
  (0-4095 us), current code in the next 10 bits (``code = 2 * mA + 300``, so -150..+150 mA in
  0.5 mA steps, codes 0..600), the low 10 bits reserved and zero. Codes 601-1023 and non-zero
  reserved bits are rejected as field errors.

Choices where protocols.md is silent
------------------------------------
* Every answer except the unknown-command answer carries a leading result byte; ``Ll_init_ack``
  and ``Ll_stop_ack`` carry only that byte; ``Ll_channel_config_ack`` carries result and the
  electrode-error channel byte (0 when there is no electrode error).
* General answers: version (51) = result, major, minor, revision (1 B each); device id (53) =
  result + 0-64 ASCII bytes; battery (55) = result + percent (0-100); stimulation status (63) =
  result + state byte (:class:`StimulationState`) + high-voltage byte (:class:`HighVoltage`);
  general error (66) = result byte; unknown command (67) = result byte (11) + the offending
  command as a 16-bit word. Requests (50, 52, 54, 58, 62) and ``Ll_stop`` carry no data.
  Reset (58) has no answer.
* Result bytes outside :class:`Result` are kept as plain ints, not rejected, so an answer from a
  newer firmware still matches its request.
* :class:`StreamDecoder` reports, never raises: every malformed input becomes a
  :class:`DecodeError` in the returned list (garbage before a start byte is reported once per
  run, with its size). After a bad frame it resumes at the first 0xF0 after the failed start
  byte if there is one (a real start can hide in a false start's 8 field bytes), otherwise after
  the stop byte, so a good frame behind garbage is not lost. Stuffing is checked strictly: an
  escape must decode to 0xF0, 0x0F or 0x81.
* The encoder refuses (``FieldError``, a ``ValueError``) anything the wire cannot carry; every
  packet validates its fields on construction, so decoded packets are always valid too. Device
  limits narrower than the encoding (130 mA, 16000 us per shape) are the device's to check.
"""

from __future__ import annotations

import binascii
import enum
from dataclasses import dataclass
from typing import ClassVar, TypeVar

START = 0xF0
STOP = 0x0F
STUFF = 0x81
STUFF_XOR = 0x55
MAX_FRAME_BYTES = 1200
FRAME_OVERHEAD_BYTES = 10  # start + 4 B length + 4 B checksum + stop
MAX_NUMBER = 63
N_CHANNELS = 4
MAX_POINTS = 16
MAX_POINT_DURATION_US = 4095
ENCODABLE_CURRENT_MA = 150.0
DEVICE_MAX_CURRENT_MA = 130.0
CURRENT_CODE_OFFSET = 300
MAX_DEVICE_ID_BYTES = 64
CHANNEL_NAMES = ("red", "blue", "black", "white")


class Command(enum.IntEnum):
    """ScienceMode 3 command numbers used in the low 10 bits of the number+command word."""

    LL_INIT = 0
    LL_INIT_ACK = 1
    LL_CHANNEL_CONFIG = 2
    LL_CHANNEL_CONFIG_ACK = 3
    LL_STOP = 4
    LL_STOP_ACK = 5
    GET_VERSION = 50
    GET_VERSION_ACK = 51
    GET_DEVICE_ID = 52
    GET_DEVICE_ID_ACK = 53
    GET_BATTERY = 54
    GET_BATTERY_ACK = 55
    RESET = 58
    GET_STIMULATION_STATUS = 62
    GET_STIMULATION_STATUS_ACK = 63
    GENERAL_ERROR = 66
    UNKNOWN_COMMAND = 67


class Result(enum.IntEnum):
    """Result byte of the device's answers."""

    OK = 0
    TRANSFER_ERROR = 1
    PARAMETER_ERROR = 2
    STIMULATION_TIMEOUT = 4
    NOT_INITIALISED = 7
    ELECTRODE_ERROR = 10
    UNKNOWN_COMMAND = 11


class HighVoltage(enum.IntEnum):
    """High-voltage level of Ll_init (bits 1-3); 0 is the standard 150 V."""

    DEFAULT_150V = 0
    OFF = 1
    V30 = 2
    V60 = 3
    V90 = 4
    V120 = 5
    V150 = 6


class StimulationState(enum.IntEnum):
    """State byte of the stimulation-status answer (our layout; see module docstring)."""

    IDLE = 0  # low level not initialised, high voltage off
    LOW_LEVEL_READY = 1  # Ll_init done, no pulse queued
    LOW_LEVEL_STIMULATING = 2  # Ll_init done, pulses queued or running


class DecodeErrorKind(enum.Enum):
    """Why :class:`StreamDecoder` rejected some bytes."""

    GARBAGE = "garbage"  # bytes outside any frame
    TRUNCATED = "truncated"  # a new start byte before the stop byte
    OVERSIZE = "oversize"  # more than 1200 B without a stop byte, or a longer frame
    BAD_STUFFING = "bad stuffing"
    BAD_LENGTH = "bad length"
    BAD_CRC = "bad crc"
    UNKNOWN_COMMAND = "unknown command"
    WRONG_SIZE = "wrong data size"
    BAD_FIELD = "bad field"  # data of the right size with an invalid value
    INTERNAL = "internal"  # a decoder bug caught so that feed() never raises


@dataclass(frozen=True, slots=True)
class DecodeError:
    """A rejected frame or run of bytes; ``number``/``command`` are set when the header was read."""

    kind: DecodeErrorKind
    detail: str
    number: int | None = None
    command: int | None = None
    raw: bytes = b""

    def __str__(self) -> str:
        """One line for logs."""
        where = "" if self.command is None else f" (command {self.command}, number {self.number})"
        return f"{self.kind.value}: {self.detail}{where}"


@dataclass(frozen=True, slots=True)
class Frame:
    """An unstuffed, checksum-verified frame: packet number, command and raw data."""

    number: int
    command: int
    data: bytes


class FieldError(ValueError):
    """A packet field cannot be encoded or a decoded field is invalid."""


class DataSizeError(ValueError):
    """A command's data has the wrong number of bytes."""


# --------------------------------------------------------------------------------------------
# CRC and stuffing


def crc16_xmodem(data: bytes, crc: int = 0) -> int:
    """CRC-16/XMODEM (poly 0x1021, init 0) of ``data``; the checksum of a frame."""
    return binascii.crc_hqx(data, crc)


_SPECIAL = bytes((START, STOP, STUFF))
_STUFFED = tuple(
    bytes((STUFF, b ^ STUFF_XOR)) if b in _SPECIAL else bytes((b,)) for b in range(256)
)
_UNSTUFFABLE = frozenset(b ^ STUFF_XOR for b in _SPECIAL)


def stuff(data: bytes) -> bytes:
    """Escape 0xF0, 0x0F and 0x81 as ``0x81, byte ^ 0x55`` (the packet-body rule)."""
    if len(data.translate(None, _SPECIAL)) == len(data):
        return bytes(data)
    return b"".join([_STUFFED[b] for b in data])


def unstuff(data: bytes) -> bytes:
    """Undo :func:`stuff`; raises :class:`FieldError` on a dangling or invalid escape."""
    if STUFF not in data:
        if START in data or STOP in data:
            raise FieldError("raw start/stop byte inside a frame")
        return bytes(data)
    out = bytearray()
    escaped = False
    for b in data:
        if escaped:
            if b not in _UNSTUFFABLE:
                raise FieldError(f"escape 0x81 followed by 0x{b:02X}, which is not a stuffed byte")
            out.append(b ^ STUFF_XOR)
            escaped = False
        elif b == STUFF:
            escaped = True
        elif b in (START, STOP):
            raise FieldError("raw start/stop byte inside a frame")
        else:
            out.append(b)
    if escaped:
        raise FieldError("escape 0x81 at the end of the frame")
    return bytes(out)


def _stuff_always(value: int) -> bytes:
    """A 16-bit field sent big-endian with both bytes escaped (length and checksum)."""
    return bytes((STUFF, (value >> 8) ^ STUFF_XOR, STUFF, (value & 0xFF) ^ STUFF_XOR))


def _read_always_stuffed(field: bytes) -> int | None:
    """Value of a 4-byte always-stuffed field, or None when its escape bytes are wrong."""
    if field[0] != STUFF or field[2] != STUFF:
        return None
    return ((field[1] ^ STUFF_XOR) << 8) | (field[3] ^ STUFF_XOR)


def encode_frame(number: int, command: int, data: bytes = b"") -> bytes:
    """Frame raw data on the wire (also for commands this codec has no packet type for)."""
    if not 0 <= number <= MAX_NUMBER:
        raise FieldError(f"packet number {number} outside 0..{MAX_NUMBER}")
    if not 0 <= command <= 0x3FF:
        raise FieldError(f"command {command} outside 0..1023")
    body = stuff(((number << 10) | command).to_bytes(2, "big") + data)
    length = FRAME_OVERHEAD_BYTES + len(body)
    if length > MAX_FRAME_BYTES:
        raise FieldError(f"frame of {length} B exceeds {MAX_FRAME_BYTES} B")
    crc = crc16_xmodem(body)
    return b"\xf0" + _stuff_always(length) + _stuff_always(crc) + body + b"\x0f"


def _peek_header(stuffed_body: bytes) -> tuple[int | None, int | None]:
    """Best-effort (number, command) of a damaged frame, to answer it; (None, None) if unread."""
    head = bytearray()
    escaped = False
    for b in stuffed_body[:4]:
        if escaped:
            head.append(b ^ STUFF_XOR)
            escaped = False
        elif b == STUFF:
            escaped = True
        else:
            head.append(b)
        if len(head) == 2:
            word = int.from_bytes(head, "big")
            return word >> 10, word & 0x3FF
    return None, None


def decode_frame(frame: bytes) -> Frame | DecodeError:
    """Check and unstuff one complete wire frame (start to stop byte inclusive)."""
    frame = bytes(frame)
    n = len(frame)
    if n < FRAME_OVERHEAD_BYTES + 2 or frame[0] != START or frame[-1] != STOP:
        return DecodeError(DecodeErrorKind.BAD_LENGTH, f"{n} B is not a frame", raw=frame)
    if n > MAX_FRAME_BYTES:
        return DecodeError(DecodeErrorKind.OVERSIZE, f"{n} B > {MAX_FRAME_BYTES} B", raw=frame[:64])
    length = _read_always_stuffed(frame[1:5])
    crc = _read_always_stuffed(frame[5:9])
    body = frame[9:-1]
    number, command = _peek_header(body)
    if length is None or crc is None:
        kind, detail = DecodeErrorKind.BAD_STUFFING, "length/checksum field not stuffed"
        return DecodeError(kind, detail, number, command, frame)
    if length != n:
        kind, detail = DecodeErrorKind.BAD_LENGTH, f"length field {length} B, frame {n} B"
        return DecodeError(kind, detail, number, command, frame)
    actual = crc16_xmodem(body)
    if actual != crc:
        detail = f"checksum 0x{crc:04X}, computed 0x{actual:04X}"
        return DecodeError(DecodeErrorKind.BAD_CRC, detail, number, command, frame)
    try:
        plain = unstuff(body)
    except FieldError as exc:
        return DecodeError(DecodeErrorKind.BAD_STUFFING, str(exc), number, command, frame)
    if len(plain) < 2:
        return DecodeError(DecodeErrorKind.BAD_LENGTH, "no number+command word", raw=frame)
    word = int.from_bytes(plain[:2], "big")
    return Frame(word >> 10, word & 0x3FF, plain[2:])


# --------------------------------------------------------------------------------------------
# Packets


def _check_number(number: int) -> None:
    """Packet numbers are 6 bits."""
    if not (isinstance(number, int) and 0 <= number <= MAX_NUMBER):
        raise FieldError(f"packet number {number!r} outside 0..{MAX_NUMBER}")


def _check_byte(name: str, value: int, high: int = 255) -> None:
    """An integer field that fits in a byte (or up to ``high``)."""
    if not (isinstance(value, int) and 0 <= value <= high):
        raise FieldError(f"{name} {value!r} outside 0..{high}")


def _as_result(value: int) -> int:
    """A known result byte as :class:`Result`, any other byte as a plain int."""
    try:
        return Result(value)
    except ValueError:
        return value


def _expect_size(data: bytes, size: int, what: str) -> None:
    """Raise :class:`DataSizeError` unless ``data`` has exactly ``size`` bytes."""
    if len(data) != size:
        raise DataSizeError(f"{what} needs {size} B of data, got {len(data)} B")


P = TypeVar("P", bound="Packet")


class Packet:
    """Base of the typed packets: a command number, a packet number and a data payload."""

    __slots__ = ()
    COMMAND: ClassVar[Command]
    number: int

    def __post_init__(self) -> None:
        """Validate the fields so that an invalid packet cannot exist."""
        _check_number(self.number)
        result = getattr(self, "result", 0)
        _check_byte("result", result)
        self._validate()

    def _validate(self) -> None:
        """Type-specific checks; raise FieldError."""

    def payload(self) -> bytes:
        """The data bytes after the number+command word (unstuffed)."""
        return b""

    @classmethod
    def from_payload(cls: type[P], number: int, data: bytes) -> P:
        """Build the packet from its data; raises DataSizeError / FieldError."""
        _expect_size(data, 0, cls.__name__)
        return cls(number=number)  # type: ignore[call-arg]


class _ResultOnly(Packet):
    """Answers whose data is just the result byte."""

    __slots__ = ()
    result: int

    def payload(self) -> bytes:
        """One result byte."""
        return bytes((self.result,))

    @classmethod
    def from_payload(cls: type[P], number: int, data: bytes) -> P:
        """Parse the result byte."""
        _expect_size(data, 1, cls.__name__)
        return cls(_as_result(data[0]), number=number)  # type: ignore[call-arg]


@dataclass(frozen=True, slots=True)
class LlInit(Packet):
    """Ll_init (0): enter low-level mode and set the high-voltage level."""

    COMMAND: ClassVar[Command] = Command.LL_INIT
    high_voltage: HighVoltage = HighVoltage.DEFAULT_150V
    number: int = 0

    def _validate(self) -> None:
        """Check the high-voltage level."""
        try:
            object.__setattr__(self, "high_voltage", HighVoltage(self.high_voltage))
        except ValueError as exc:
            raise FieldError(f"high-voltage level {self.high_voltage!r} undefined") from exc

    def payload(self) -> bytes:
        """Level in bits 1-3."""
        return bytes((int(self.high_voltage) << 1,))

    @classmethod
    def from_payload(cls, number: int, data: bytes) -> LlInit:
        """Parse the level byte; other bits must be zero."""
        _expect_size(data, 1, "Ll_init")
        if data[0] & ~0x0E:
            raise FieldError(f"Ll_init byte 0x{data[0]:02X} has reserved bits set")
        return cls((data[0] >> 1) & 0x07, number=number)


@dataclass(frozen=True, slots=True)
class LlInitAck(_ResultOnly):
    """Ll_init_ack (1): result of Ll_init, about 40 ms later."""

    COMMAND: ClassVar[Command] = Command.LL_INIT_ACK
    result: int = Result.OK
    number: int = 0


@dataclass(frozen=True, slots=True)
class Point:
    """One point of a pulse shape: 0-4095 us at a current in +-150 mA (0.5 mA steps)."""

    duration_us: int
    current_ma: float

    def __post_init__(self) -> None:
        """Reject what the 12-bit duration / 10-bit current code cannot represent."""
        _check_byte("point duration (us)", self.duration_us, MAX_POINT_DURATION_US)
        doubled = 2.0 * self.current_ma
        if not (abs(self.current_ma) <= ENCODABLE_CURRENT_MA and doubled == round(doubled)):
            raise FieldError(
                f"point current {self.current_ma!r} mA is not a 0.5 mA step in +-150 mA"
            )

    def word(self) -> int:
        """The 32-bit word: duration in bits 31-20, current code in 19-10, zeros in 9-0."""
        code = int(round(2.0 * self.current_ma)) + CURRENT_CODE_OFFSET
        return (self.duration_us << 20) | (code << 10)

    @classmethod
    def from_word(cls, word: int) -> Point:
        """Inverse of :meth:`word`; rejects codes above 600 and set reserved bits."""
        if word & 0x3FF:
            raise FieldError(f"point word 0x{word:08X} has reserved bits set")
        code = (word >> 10) & 0x3FF
        if code > 2 * ENCODABLE_CURRENT_MA + CURRENT_CODE_OFFSET:
            raise FieldError(f"current code {code} above 600")
        return cls(word >> 20, (code - CURRENT_CODE_OFFSET) / 2.0)


@dataclass(frozen=True, slots=True)
class LlChannelConfig(Packet):
    """Ll_channel_config (2): one pulse shape of 1-16 points on one channel (0-3)."""

    COMMAND: ClassVar[Command] = Command.LL_CHANNEL_CONFIG
    channel: int
    points: tuple[Point, ...]
    execute: bool = True
    number: int = 0

    def _validate(self) -> None:
        """Validate the fields."""
        _check_byte("channel", self.channel, N_CHANNELS - 1)
        points = tuple(self.points)
        if not 1 <= len(points) <= MAX_POINTS:
            raise FieldError(f"{len(points)} points, need 1..{MAX_POINTS}")
        if not all(isinstance(p, Point) for p in points):
            raise FieldError("points must be Point instances")
        object.__setattr__(self, "points", points)

    def payload(self) -> bytes:
        """Channel byte then one big-endian word per point."""
        head = (0x80 if self.execute else 0) | (self.channel << 5) | (len(self.points) - 1)
        words = b"".join([p.word().to_bytes(4, "big") for p in self.points])
        return bytes((head,)) + words

    @classmethod
    def from_payload(cls, number: int, data: bytes) -> LlChannelConfig:
        """Parse the channel byte and the point words."""
        if not data:
            raise DataSizeError("Ll_channel_config needs at least 5 B of data, got 0 B")
        head = data[0]
        n_points = (head & 0x0F) + 1
        _expect_size(data, 1 + 4 * n_points, f"Ll_channel_config with {n_points} points")
        if head & 0x10:
            raise FieldError("Ll_channel_config reserved bit 4 set")
        words = (int.from_bytes(data[i : i + 4], "big") for i in range(1, len(data), 4))
        points = tuple(Point.from_word(w) for w in words)
        return cls((head >> 5) & 0x03, points, bool(head & 0x80), number=number)

    @property
    def duration_us(self) -> int:
        """Total duration of the pulse shape."""
        return sum(p.duration_us for p in self.points)


@dataclass(frozen=True, slots=True)
class LlChannelConfigAck(Packet):
    """Ll_channel_config_ack (3): sent after the pulse ran; result and electrode-error channel."""

    COMMAND: ClassVar[Command] = Command.LL_CHANNEL_CONFIG_ACK
    result: int = Result.OK
    electrode_channel: int = 0
    number: int = 0

    def _validate(self) -> None:
        """Check the type-specific fields."""
        _check_byte("electrode channel", self.electrode_channel, N_CHANNELS - 1)

    def payload(self) -> bytes:
        """Result byte, electrode-error channel byte."""
        return bytes((self.result, self.electrode_channel))

    @classmethod
    def from_payload(cls, number: int, data: bytes) -> LlChannelConfigAck:
        """Parse result and channel."""
        _expect_size(data, 2, "Ll_channel_config_ack")
        return cls(_as_result(data[0]), data[1], number=number)


@dataclass(frozen=True, slots=True)
class LlStop(Packet):
    """Ll_stop (4): leave low-level mode and switch the high voltage off."""

    COMMAND: ClassVar[Command] = Command.LL_STOP
    number: int = 0


@dataclass(frozen=True, slots=True)
class LlStopAck(_ResultOnly):
    """Ll_stop_ack (5): result of Ll_stop, about 40 ms later."""

    COMMAND: ClassVar[Command] = Command.LL_STOP_ACK
    result: int = Result.OK
    number: int = 0


@dataclass(frozen=True, slots=True)
class GetVersion(Packet):
    """Get version (50)."""

    COMMAND: ClassVar[Command] = Command.GET_VERSION
    number: int = 0


@dataclass(frozen=True, slots=True)
class GetVersionAck(Packet):
    """Version answer (51): result, major, minor, revision."""

    COMMAND: ClassVar[Command] = Command.GET_VERSION_ACK
    result: int = Result.OK
    major: int = 0
    minor: int = 0
    revision: int = 0
    number: int = 0

    def _validate(self) -> None:
        """Validate the fields."""
        for name in ("result", "major", "minor", "revision"):
            _check_byte(name, getattr(self, name))

    def payload(self) -> bytes:
        """Four bytes."""
        return bytes((self.result, self.major, self.minor, self.revision))

    @classmethod
    def from_payload(cls, number: int, data: bytes) -> GetVersionAck:
        """Parse the four bytes."""
        _expect_size(data, 4, "version answer")
        return cls(_as_result(data[0]), data[1], data[2], data[3], number=number)


@dataclass(frozen=True, slots=True)
class GetDeviceId(Packet):
    """Get device id (52)."""

    COMMAND: ClassVar[Command] = Command.GET_DEVICE_ID
    number: int = 0


@dataclass(frozen=True, slots=True)
class GetDeviceIdAck(Packet):
    """Device id answer (53): result + ASCII id (0-64 characters)."""

    COMMAND: ClassVar[Command] = Command.GET_DEVICE_ID_ACK
    result: int = Result.OK
    device_id: str = ""
    number: int = 0

    def _validate(self) -> None:
        """Check the type-specific fields."""
        if not (self.device_id.isascii() and len(self.device_id) <= MAX_DEVICE_ID_BYTES):
            raise FieldError(f"device id must be <= {MAX_DEVICE_ID_BYTES} ASCII characters")

    def payload(self) -> bytes:
        """Result then the ASCII bytes."""
        return bytes((self.result,)) + self.device_id.encode("ascii")

    @classmethod
    def from_payload(cls, number: int, data: bytes) -> GetDeviceIdAck:
        """Parse result and id."""
        if not 1 <= len(data) <= 1 + MAX_DEVICE_ID_BYTES:
            raise DataSizeError(f"device id answer needs 1..65 B of data, got {len(data)} B")
        try:
            text = data[1:].decode("ascii")
        except UnicodeDecodeError as exc:
            raise FieldError("device id is not ASCII") from exc
        return cls(_as_result(data[0]), text, number=number)


@dataclass(frozen=True, slots=True)
class GetBattery(Packet):
    """Get battery (54)."""

    COMMAND: ClassVar[Command] = Command.GET_BATTERY
    number: int = 0


@dataclass(frozen=True, slots=True)
class GetBatteryAck(Packet):
    """Battery answer (55): result + charge in percent (0-100)."""

    COMMAND: ClassVar[Command] = Command.GET_BATTERY_ACK
    result: int = Result.OK
    percent: int = 0
    number: int = 0

    def _validate(self) -> None:
        """Check the type-specific fields."""
        _check_byte("battery percent", self.percent, 100)

    def payload(self) -> bytes:
        """Two bytes."""
        return bytes((self.result, self.percent))

    @classmethod
    def from_payload(cls, number: int, data: bytes) -> GetBatteryAck:
        """Parse the two bytes."""
        _expect_size(data, 2, "battery answer")
        return cls(_as_result(data[0]), data[1], number=number)


@dataclass(frozen=True, slots=True)
class Reset(Packet):
    """Reset (58): restart the device; there is no answer."""

    COMMAND: ClassVar[Command] = Command.RESET
    number: int = 0


@dataclass(frozen=True, slots=True)
class GetStimulationStatus(Packet):
    """Get stimulation status (62)."""

    COMMAND: ClassVar[Command] = Command.GET_STIMULATION_STATUS
    number: int = 0


@dataclass(frozen=True, slots=True)
class GetStimulationStatusAck(Packet):
    """Stimulation status answer (63): result, state, high-voltage level."""

    COMMAND: ClassVar[Command] = Command.GET_STIMULATION_STATUS_ACK
    result: int = Result.OK
    state: StimulationState = StimulationState.IDLE
    high_voltage: HighVoltage = HighVoltage.OFF
    number: int = 0

    def _validate(self) -> None:
        """Check the type-specific fields."""
        try:
            object.__setattr__(self, "state", StimulationState(self.state))
            object.__setattr__(self, "high_voltage", HighVoltage(self.high_voltage))
        except ValueError as exc:
            raise FieldError(f"status answer: {exc}") from exc

    def payload(self) -> bytes:
        """Three bytes."""
        return bytes((self.result, self.state, self.high_voltage))

    @classmethod
    def from_payload(cls, number: int, data: bytes) -> GetStimulationStatusAck:
        """Parse the three bytes."""
        _expect_size(data, 3, "stimulation status answer")
        return cls(_as_result(data[0]), data[1], data[2], number=number)


@dataclass(frozen=True, slots=True)
class GeneralError(_ResultOnly):
    """General error (66): the device could not handle a frame (e.g. transfer error)."""

    COMMAND: ClassVar[Command] = Command.GENERAL_ERROR
    result: int = Result.TRANSFER_ERROR
    number: int = 0


@dataclass(frozen=True, slots=True)
class UnknownCommand(Packet):
    """Unknown command (67): the device does not know ``command``; result 11."""

    COMMAND: ClassVar[Command] = Command.UNKNOWN_COMMAND
    result: int = Result.UNKNOWN_COMMAND
    command: int = 0
    number: int = 0

    def _validate(self) -> None:
        """Check the type-specific fields."""
        _check_byte("command", self.command, 0x3FF)

    def payload(self) -> bytes:
        """Result byte then the offending command, big-endian."""
        return bytes((self.result,)) + self.command.to_bytes(2, "big")

    @classmethod
    def from_payload(cls, number: int, data: bytes) -> UnknownCommand:
        """Parse result and command."""
        _expect_size(data, 3, "unknown-command answer")
        return cls(_as_result(data[0]), int.from_bytes(data[1:], "big"), number=number)


PACKET_TYPES: dict[int, type[Packet]] = {
    cls.COMMAND: cls
    for cls in (
        LlInit, LlInitAck, LlChannelConfig, LlChannelConfigAck, LlStop, LlStopAck,
        GetVersion, GetVersionAck, GetDeviceId, GetDeviceIdAck, GetBattery, GetBatteryAck,
        Reset, GetStimulationStatus, GetStimulationStatusAck, GeneralError, UnknownCommand,
    )
}  # fmt: skip

ANSWER_TYPES: dict[int, type[Packet]] = {
    Command.LL_INIT: LlInitAck,
    Command.LL_CHANNEL_CONFIG: LlChannelConfigAck,
    Command.LL_STOP: LlStopAck,
    Command.GET_VERSION: GetVersionAck,
    Command.GET_DEVICE_ID: GetDeviceIdAck,
    Command.GET_BATTERY: GetBatteryAck,
    Command.GET_STIMULATION_STATUS: GetStimulationStatusAck,
}
"""Request command -> the type of its answer (reset has none)."""


def error_answer(command: int | None, number: int | None, result: int) -> Packet:
    """The answer a device gives to a request it could not execute: its ack, else general error."""
    answer = ANSWER_TYPES.get(command) if command is not None else None
    number = number if number is not None and 0 <= number <= MAX_NUMBER else 0
    if answer is None:
        return GeneralError(result, number=number)
    return answer(result, number=number)  # type: ignore[call-arg]


def encode(packet: Packet) -> bytes:
    """The wire bytes of a typed packet."""
    return encode_frame(packet.number, packet.COMMAND, packet.payload())


def packet_from_frame(frame: Frame) -> Packet | DecodeError:
    """Interpret a checked frame as a typed packet, or say why it is not one."""
    cls = PACKET_TYPES.get(frame.command)
    if cls is None:
        detail = f"command {frame.command} is not a ScienceMode 3 command"
        return DecodeError(DecodeErrorKind.UNKNOWN_COMMAND, detail, frame.number, frame.command)
    try:
        return cls.from_payload(frame.number, frame.data)
    except DataSizeError as exc:
        return DecodeError(DecodeErrorKind.WRONG_SIZE, str(exc), frame.number, frame.command)
    except (FieldError, ValueError) as exc:
        return DecodeError(DecodeErrorKind.BAD_FIELD, str(exc), frame.number, frame.command)


def decode(frame: bytes) -> Packet | DecodeError:
    """Decode one complete wire frame to a typed packet."""
    checked = decode_frame(frame)
    return checked if isinstance(checked, DecodeError) else packet_from_frame(checked)


# --------------------------------------------------------------------------------------------
# Pulse shapes


def biphasic_pulse(width_us: int, current_ma: float, gap_us: int = 100) -> tuple[Point, ...]:
    """A charge-balanced biphasic pulse (+I, w), (0, gap), (-I, w), checked against the device."""
    if not (isinstance(width_us, int) and 0 < width_us <= MAX_POINT_DURATION_US):
        raise FieldError(f"phase width {width_us!r} us outside 1..{MAX_POINT_DURATION_US}")
    if not (isinstance(gap_us, int) and 0 <= gap_us <= MAX_POINT_DURATION_US):
        raise FieldError(f"inter-phase gap {gap_us!r} us outside 0..{MAX_POINT_DURATION_US}")
    if not 0.0 < abs(current_ma) <= DEVICE_MAX_CURRENT_MA:
        raise FieldError(f"current {current_ma!r} mA outside 0 < |I| <= {DEVICE_MAX_CURRENT_MA}")
    return (Point(width_us, current_ma), Point(gap_us, 0.0), Point(width_us, -current_ma))


# --------------------------------------------------------------------------------------------
# Stream decoding


class StreamDecoder:
    """Incremental decoder: feed it whatever the port gave, get packets and errors, never raise."""

    def __init__(self) -> None:
        """Start with an empty buffer."""
        self._buf = bytearray()
        self._discarding = False  # dropping the tail of a frame already reported as bad

    def reset(self) -> None:
        """Forget buffered bytes (e.g. after reopening the port)."""
        self._buf.clear()
        self._discarding = False

    @property
    def buffered_bytes(self) -> int:
        """Bytes held while waiting for the rest of a frame."""
        return len(self._buf)

    def feed(self, data: bytes) -> list[Packet | DecodeError]:
        """Add bytes; return the packets and errors completed by them, in arrival order."""
        out: list[Packet | DecodeError] = []
        for item in self.feed_frames(data):
            out.append(item if isinstance(item, DecodeError) else _safe_packet(item))
        return out

    def feed_frames(self, data: bytes) -> list[Frame | DecodeError]:
        """Like :meth:`feed` but stops at checked raw frames (any command accepted)."""
        out: list[Frame | DecodeError] = []
        self._buf += data
        try:
            while self._step(out):
                pass
        except Exception as exc:  # never let a decoder bug reach the control loop
            out.append(DecodeError(DecodeErrorKind.INTERNAL, repr(exc), raw=bytes(self._buf[:64])))
            self.reset()
        return out

    def _step(self, out: list[Frame | DecodeError]) -> bool:
        """Consume one unit (garbage run, frame, error) from the buffer; False when waiting."""
        buf = self._buf
        if not buf:
            return False
        if self._discarding:
            return self._discard_tail()
        start = buf.find(START)
        if start != 0:
            n = len(buf) if start < 0 else start
            raw = bytes(buf[:n])
            out.append(DecodeError(DecodeErrorKind.GARBAGE, f"{n} B outside a frame", raw=raw))
            del buf[:n]
            return bool(buf)
        return self._step_frame(out)

    def _discard_tail(self) -> bool:
        """Drop bytes up to the next start byte (kept) or through the next stop byte."""
        buf = self._buf
        start, stop = buf.find(START), buf.find(STOP)
        if start >= 0 and (stop < 0 or start < stop):
            del buf[:start]
        elif stop >= 0:
            del buf[: stop + 1]
        else:
            buf.clear()
        self._discarding = start < 0 and stop < 0
        return bool(buf)

    def _step_frame(self, out: list[Frame | DecodeError]) -> bool:
        """The buffer starts with 0xF0: emit a frame or an error once it is decidable."""
        buf = self._buf
        escapes = [i for i in (1, 3, 5, 7) if i < len(buf) and buf[i] != STUFF]
        if escapes:
            detail = f"byte {escapes[0]} of the length/checksum fields is not 0x81"
            out.append(DecodeError(DecodeErrorKind.BAD_STUFFING, detail, raw=bytes(buf[:9])))
            del buf[:1]
            self._discarding = True
            return True
        if len(buf) < 9:
            return False
        stop = buf.find(STOP, 9)
        restart = buf.find(START, 9, stop if stop >= 0 else len(buf))
        if restart >= 0:
            number, command = _peek_header(bytes(buf[9:restart]))
            if restart > MAX_FRAME_BYTES:
                kind, detail = DecodeErrorKind.OVERSIZE, f"no stop byte within {restart} B"
            else:
                kind, detail = DecodeErrorKind.TRUNCATED, f"new start byte after {restart} B"
            raw = bytes(buf[: min(restart, 64)])
            out.append(DecodeError(kind, detail, number, command, raw))
            del buf[: buf.find(START, 1)]  # the real start may hide in the fake's field bytes
            return True
        if stop < 0:
            if len(buf) > MAX_FRAME_BYTES:
                detail = f"no stop byte within {MAX_FRAME_BYTES} B"
                out.append(DecodeError(DecodeErrorKind.OVERSIZE, detail, raw=bytes(buf[:64])))
                resume = buf.find(START, 1)
                del buf[: resume if resume > 0 else len(buf)]
                self._discarding = resume < 0
                return resume > 0
            return False
        frame = bytes(buf[: stop + 1])
        item = decode_frame(frame)
        out.append(item)
        resume = frame.find(START, 1) if isinstance(item, DecodeError) else -1
        del buf[: resume if resume > 0 else stop + 1]
        return True


def _safe_packet(frame: Frame) -> Packet | DecodeError:
    """:func:`packet_from_frame` with any unexpected exception turned into a DecodeError."""
    try:
        return packet_from_frame(frame)
    except Exception as exc:  # a bug in a payload parser must not crash the control loop
        return DecodeError(DecodeErrorKind.INTERNAL, repr(exc), frame.number, frame.command)
