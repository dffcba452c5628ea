"""RehaMove3 client: ScienceMode 3 low-level stimulation over any ByteStream, no Drake.

The hot path is :meth:`RehaMove3.send_pulses` (one ``Ll_channel_config`` per stimulated channel,
all frames in one write) and :meth:`RehaMove3.poll` (read what arrived, match acks to the packet
numbers still outstanding). Neither blocks. Blocking calls (initialise, stop, queries) keep
handling pulse acks that arrive meanwhile and hand them to the next :meth:`poll`.

Choices beyond ``protocols.md`` (see also the codec's docstring):

* Pulses are biphasic and charge balanced, ``(+I, w), (0, gap), (-I, w)``; ``w`` is the *phase*
  width (the controller's pulse width), ``gap`` fixed per client (100 us by default).
* Widths are rounded to whole microseconds; widths that round to 0 send nothing. Currents are
  quantised *down* to the 0.5 mA step so the emitted current never exceeds the request.
* The guard checks every call before anything is sent: a width above the client's cap (itself
  at most 4095 us, the 12-bit per-phase limit) or a current above its cap (at most 130 mA) raises
  ``ValueError`` and nothing of that call is sent.
* At most 10 pulse commands are outstanding (the device buffers 10); a channel that would exceed
  that is skipped and reported as a ``BUFFER_FULL`` event.
* A pulse whose ack has not come within ``ack_timeout_s`` is dropped from the outstanding set and
  reported as ``ACK_TIMEOUT``. Packet numbers are 6 bits, so an ack that comes later than 64
  commands could be matched to a newer command with the same number; numbers still outstanding
  are never reused.
* A silent stimulator must be noticed while it is idle too (its high voltage stays on): when a
  call of :meth:`RehaMove3.send_pulses` sends no pulse and nothing is outstanding, the client
  asks for the stimulation status (62) at most every ``probe_interval_s``; an unanswered probe
  is an ``ACK_TIMEOUT`` like an unanswered pulse.
* General-error answers (66) are reported as events but do not clear an outstanding pulse (the
  number they echo may be unreadable); the pulse then times out.
* :meth:`RehaMove3.stop` cancels the outstanding pulses (late acks for them are ignored) and
  never raises; :meth:`RehaMove3.poll` never raises either (a dead link is a
  ``TRANSPORT_ERROR`` event). :meth:`RehaMove3.send_pulses` raises ``TransportError`` on a dead
  link so the runner goes to its shutdown path at once.
"""

from __future__ import annotations

import contextlib
import enum
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TypeVar

from hapc_drake.rig.codecs.sciencemode3 import (
    DEVICE_MAX_CURRENT_MA,
    MAX_NUMBER,
    MAX_POINT_DURATION_US,
    N_CHANNELS,
    DecodeError,
    GeneralError,
    GetBattery,
    GetBatteryAck,
    GetDeviceId,
    GetDeviceIdAck,
    GetStimulationStatus,
    GetStimulationStatusAck,
    GetVersion,
    GetVersionAck,
    HighVoltage,
    LlChannelConfig,
    LlChannelConfigAck,
    LlInit,
    LlInitAck,
    LlStop,
    LlStopAck,
    Packet,
    Result,
    StreamDecoder,
    UnknownCommand,
    biphasic_pulse,
    encode,
)
from hapc_drake.rig.transports.byte_stream import ByteStream, TransportError

DEVICE_BUFFER_PULSES = 10
_READ_CHUNK = 4096
_MAX_READS_PER_POLL = 16
ACK_TIMEOUT_S = 0.2  # a pulse unacknowledged this long is reported as ACK_TIMEOUT
_WAIT_SLICE_S = 0.01


class RehaMove3Error(Exception):
    """The stimulator refused a command or answered with an error."""


class RehaMove3TimeoutError(RehaMove3Error):
    """The stimulator did not answer in time."""


class EventKind(enum.Enum):
    """What :meth:`RehaMove3.poll` can report besides delivered pulses."""

    ELECTRODE_ERROR = "electrode error"
    TRANSFER_ERROR = "transfer error"
    PARAMETER_ERROR = "parameter error"
    STIMULATION_TIMEOUT = "stimulation timeout"
    NOT_INITIALISED = "not initialised"
    UNKNOWN_COMMAND = "unknown command"
    DEVICE_ERROR = "device error"  # any other non-ok result
    ACK_TIMEOUT = "ack timeout"
    BUFFER_FULL = "device buffer full"
    DECODE_ERROR = "decode error"
    UNEXPECTED_PACKET = "unexpected packet"
    TRANSPORT_ERROR = "transport error"


_RESULT_EVENTS = {
    Result.TRANSFER_ERROR: EventKind.TRANSFER_ERROR,
    Result.PARAMETER_ERROR: EventKind.PARAMETER_ERROR,
    Result.STIMULATION_TIMEOUT: EventKind.STIMULATION_TIMEOUT,
    Result.NOT_INITIALISED: EventKind.NOT_INITIALISED,
    Result.ELECTRODE_ERROR: EventKind.ELECTRODE_ERROR,
    Result.UNKNOWN_COMMAND: EventKind.UNKNOWN_COMMAND,
}


@dataclass(frozen=True, slots=True)
class Event:
    """Something the safety layer must see: kind, channel (if known), packet number, detail."""

    kind: EventKind
    detail: str
    channel: int | None = None
    number: int | None = None


@dataclass(frozen=True, slots=True)
class PollResult:
    """What arrived since the last poll: per channel the width (us) of pulses acked ok; events."""

    delivered_width_us: dict[int, int]
    events: tuple[Event, ...]

    @property
    def electrode_error_channels(self) -> tuple[int, ...]:
        """Channels reported with an electrode error."""
        return tuple(
            e.channel for e in self.events
            if e.kind is EventKind.ELECTRODE_ERROR and e.channel is not None
        )  # fmt: skip


@dataclass(frozen=True, slots=True)
class StopReport:
    """Outcome of :meth:`RehaMove3.stop`: whether the device acknowledged, its result, why not."""

    acknowledged: bool
    result: int | None
    detail: str

    @property
    def ok(self) -> bool:
        """Acknowledged with result ok: the high voltage is off."""
        return self.acknowledged and self.result == Result.OK


@dataclass(slots=True)
class _Outstanding:
    """A pulse command waiting for its ack."""

    channel: int
    width_us: int
    current_ma: float
    sent_s: float


A = TypeVar("A", bound=Packet)


def result_name(result: int | None) -> str:
    """Readable name of a result byte."""
    if result is None:
        return "no result"
    try:
        return Result(result).name.lower()
    except ValueError:
        return f"result {result}"


class RehaMove3:
    """Client of one RehaMove3 in ScienceMode 3 low-level mode, with a pulse-limit guard."""

    def __init__(
        self,
        stream: ByteStream,
        *,
        max_width_us: float,
        max_current_ma: float,
        gap_us: int = 100,
        ack_timeout_s: float = ACK_TIMEOUT_S,
        probe_interval_s: float = 0.1,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        """Use ``stream``; caps must lie within the device limits (4095 us per phase, 130 mA)."""
        if not 0 < max_width_us <= MAX_POINT_DURATION_US:
            raise ValueError(f"max_width_us {max_width_us} outside (0, {MAX_POINT_DURATION_US}]")
        if not 0 < max_current_ma <= DEVICE_MAX_CURRENT_MA:
            raise ValueError(f"max_current_ma {max_current_ma} outside (0, 130]")
        biphasic_pulse(1, 1.0, gap_us)  # validates the gap
        self._stream = stream
        self._max_width_us = float(max_width_us)
        self._max_current_ma = float(max_current_ma)
        self.gap_us = gap_us
        self.ack_timeout_s = ack_timeout_s
        self.probe_interval_s = probe_interval_s
        self._probe: tuple[int, float] | None = None  # (number, sent at) of the status probe
        self._last_probe_s = -math.inf
        self._clock = clock
        self._decoder = StreamDecoder()
        self._next = 0
        self._outstanding: dict[int, _Outstanding] = {}
        self._cancelled: set[int] = set()
        self._waiting: int | None = None
        self._events: list[Event] = []
        self._delivered: dict[int, int] = {}
        self._initialised = False

    # ---------------------------------------------------------------------------------------
    # properties and lifetime

    @property
    def max_width_us(self) -> float:
        """Per-phase width cap set at construction (read-only: the guard cannot be loosened)."""
        return self._max_width_us

    @property
    def max_current_ma(self) -> float:
        """Current cap set at construction (read-only)."""
        return self._max_current_ma

    @property
    def initialised(self) -> bool:
        """Ll_init was acknowledged ok and no stop has been sent since."""
        return self._initialised

    @property
    def outstanding(self) -> int:
        """Pulse commands sent and not yet acknowledged."""
        return len(self._outstanding)

    def close(self) -> None:
        """Close the stream (call :meth:`stop` first)."""
        with contextlib.suppress(Exception):
            self._stream.close()

    def __enter__(self) -> RehaMove3:
        """Context manager: stop and close on every exit path."""
        return self

    def __exit__(self, *exc_info: object) -> None:
        """Stop stimulation (never raises) and close the stream."""
        self.stop()
        self.close()

    # ---------------------------------------------------------------------------------------
    # hot path

    def check_pulse(self, width_us: float, current_ma: float) -> int:
        """The guard: the whole-us width to send, or ValueError if over a cap or invalid."""
        if not (math.isfinite(width_us) and width_us >= 0.0):
            raise ValueError(f"pulse width {width_us!r} us is not a finite value >= 0")
        if width_us > self.max_width_us:
            raise ValueError(f"pulse width {width_us} us above the cap {self.max_width_us} us")
        if not (math.isfinite(current_ma) and 0.0 < current_ma <= self.max_current_ma):
            raise ValueError(f"current {current_ma!r} mA outside (0, {self.max_current_ma}] mA")
        return min(int(width_us + 0.5), int(self.max_width_us))

    def send_pulses(self, widths_us: Sequence[float], current_ma: float) -> tuple[int, ...]:
        """Send one biphasic pulse per channel with width > 0; returns the channels sent."""
        if len(widths_us) > N_CHANNELS:
            raise ValueError(f"{len(widths_us)} widths for {N_CHANNELS} channels")
        widths = [self.check_pulse(w, current_ma) for w in widths_us]
        if not self._initialised:
            raise RehaMove3Error("send_pulses before initialise() (or after stop())")
        current = math.floor(current_ma * 2.0) / 2.0
        if current <= 0.0:
            raise ValueError(f"current {current_ma} mA below the 0.5 mA resolution")
        frames: list[bytes] = []
        sent: list[tuple[int, int, int]] = []
        for channel, width in enumerate(widths):
            if width == 0:
                continue
            if len(self._outstanding) + len(sent) >= DEVICE_BUFFER_PULSES:
                detail = f"{DEVICE_BUFFER_PULSES} pulses outstanding; channel skipped"
                self._events.append(Event(EventKind.BUFFER_FULL, detail, channel))
                continue
            number = self._allocate()
            points = biphasic_pulse(width, current, self.gap_us)
            frames.append(encode(LlChannelConfig(channel, points, True, number)))
            sent.append((number, channel, width))
        now = self._clock()
        if frames:
            self._stream.write(b"".join(frames))
        elif not self._outstanding:
            self._probe_if_due(now)
        for number, channel, width in sent:
            self._outstanding[number] = _Outstanding(channel, width, current, now)
            self._cancelled.discard(number)
        return tuple(channel for _, channel, _ in sent)

    def _probe_if_due(self, now: float) -> None:
        """Idle: ask for the stimulation status (non-blocking), answered by the next polls."""
        if self._probe is not None or now - self._last_probe_s < self.probe_interval_s:
            return
        number = self._allocate()
        self._stream.write(encode(GetStimulationStatus(number=number)))
        self._probe, self._last_probe_s = (number, now), now

    def poll(self) -> PollResult:
        """Read and decode what arrived (non-blocking); report delivered widths and events."""
        try:
            for _ in range(_MAX_READS_PER_POLL):
                data = self._stream.read(_READ_CHUNK, 0.0)
                if not data:
                    break
                self._handle_all(self._decoder.feed(data))
        except TransportError as exc:
            self._events.append(Event(EventKind.TRANSPORT_ERROR, str(exc)))
        self._expire(self._clock())
        result = PollResult(self._delivered, tuple(self._events))
        self._delivered, self._events = {}, []
        return result

    # ---------------------------------------------------------------------------------------
    # blocking commands

    def initialise(
        self, timeout_s: float = 0.5, high_voltage: HighVoltage = HighVoltage.DEFAULT_150V
    ) -> None:
        """Ll_init, wait for the ack; RehaMove3Error if refused, RehaMove3TimeoutError if none."""
        ack = self._request(lambda n: LlInit(high_voltage, number=n), LlInitAck, timeout_s)
        if ack.result != Result.OK:
            raise RehaMove3Error(f"RehaMove3 refused Ll_init: {result_name(ack.result)}")
        self._initialised = True

    def stop(self, timeout_s: float = 0.5) -> StopReport:
        """Ll_stop (high voltage off) and wait for its ack; never raises, reports instead."""
        self._initialised = False
        self._cancelled.update(self._outstanding)
        self._outstanding.clear()
        if self._probe is not None:
            self._cancelled.add(self._probe[0])
            self._probe = None
        try:
            ack = self._request(lambda n: LlStop(number=n), LlStopAck, timeout_s)
        except TransportError as exc:
            return StopReport(False, None, f"transport failed: {exc}")
        except Exception as exc:  # stop runs on every exit path: report, never raise
            return StopReport(False, None, str(exc))
        return StopReport(True, ack.result, result_name(ack.result))

    def get_version(self, timeout_s: float = 0.2) -> tuple[int, int, int]:
        """Firmware version (major, minor, revision)."""
        ack = self._query(lambda n: GetVersion(number=n), GetVersionAck, timeout_s)
        return ack.major, ack.minor, ack.revision

    def get_device_id(self, timeout_s: float = 0.2) -> str:
        """Device id string."""
        return self._query(lambda n: GetDeviceId(number=n), GetDeviceIdAck, timeout_s).device_id

    def get_battery_percent(self, timeout_s: float = 0.2) -> int:
        """Battery charge in percent."""
        return self._query(lambda n: GetBattery(number=n), GetBatteryAck, timeout_s).percent

    def get_stimulation_status(self, timeout_s: float = 0.2) -> GetStimulationStatusAck:
        """Stimulation state and high-voltage level."""
        return self._query(
            lambda n: GetStimulationStatus(number=n), GetStimulationStatusAck, timeout_s
        )

    # ---------------------------------------------------------------------------------------
    # internals

    def _query(self, make: Callable[[int], Packet], answer: type[A], timeout_s: float) -> A:
        """A request whose answer must be ok."""
        ack = self._request(make, answer, timeout_s)
        result = ack.result  # type: ignore[attr-defined]
        if result != Result.OK:
            raise RehaMove3Error(f"{answer.__name__}: {result_name(result)}")
        return ack

    def _request(self, make: Callable[[int], Packet], answer: type[A], timeout_s: float) -> A:
        """Send a request and wait for the answer with its number, handling everything else."""
        number = self._allocate()
        request = make(number)
        self._waiting = number
        try:
            self._stream.write(encode(request))
            return self._wait_for(answer, number, timeout_s, type(request).__name__)
        finally:
            self._waiting = None

    def _wait_for(self, answer: type[A], number: int, timeout_s: float, what: str) -> A:
        """Read until the answer to ``number`` arrives or the timeout passes."""
        deadline = self._clock() + timeout_s
        while True:
            remaining = deadline - self._clock()
            if remaining <= 0:
                raise RehaMove3TimeoutError(f"no answer to {what} within {timeout_s * 1e3:.0f} ms")
            data = self._stream.read(_READ_CHUNK, min(remaining, _WAIT_SLICE_S))
            found: Packet | None = None
            for item in self._decoder.feed(data) if data else ():
                is_answer = isinstance(item, (answer, GeneralError, UnknownCommand))
                if found is None and is_answer and item.number == number:
                    found = item
                else:
                    self._handle(item)
            if isinstance(found, (GeneralError, UnknownCommand)):
                raise RehaMove3Error(f"{what}: device answered {found}")
            if found is not None:
                return found  # type: ignore[return-value]

    def _allocate(self) -> int:
        """Next free packet number 0..63 (numbers still outstanding are skipped)."""
        for _ in range(MAX_NUMBER + 1):
            number = self._next
            self._next = (self._next + 1) % (MAX_NUMBER + 1)
            probe = self._probe[0] if self._probe is not None else None
            if number not in self._outstanding and number not in (self._waiting, probe):
                return number
        raise RehaMove3Error("all 64 packet numbers are outstanding")

    def _handle_all(self, items: list[Packet | DecodeError]) -> None:
        """Handle decoded items in order."""
        for item in items:
            self._handle(item)

    def _handle(self, item: Packet | DecodeError) -> None:
        """Match one decoded item to the outstanding pulses, or record it as an event."""
        if isinstance(item, LlChannelConfigAck):
            self._on_pulse_ack(item)
        elif isinstance(item, GetStimulationStatusAck) and (
                self._probe is not None and item.number == self._probe[0]):
            self._probe = None  # the device answers: the link is alive
        elif isinstance(item, GetStimulationStatusAck) and item.number in self._cancelled:
            pass  # a probe's answer after stop()
        elif isinstance(item, DecodeError):
            self._events.append(Event(EventKind.DECODE_ERROR, str(item), number=item.number))
        elif isinstance(item, GeneralError):
            kind = _RESULT_EVENTS.get(item.result, EventKind.DEVICE_ERROR)
            detail = f"general error: {result_name(item.result)}"
            self._events.append(Event(kind, detail, number=item.number))
        elif isinstance(item, UnknownCommand):
            pending = self._outstanding.pop(item.number, None)
            channel = pending.channel if pending else None
            detail = f"device does not know command {item.command}"
            self._events.append(Event(EventKind.UNKNOWN_COMMAND, detail, channel, item.number))
        else:
            detail = f"unexpected {item!r}"
            self._events.append(Event(EventKind.UNEXPECTED_PACKET, detail, number=item.number))

    def _on_pulse_ack(self, ack: LlChannelConfigAck) -> None:
        """A pulse ran (result ok) or was refused; update delivered widths or events."""
        pending = self._outstanding.pop(ack.number, None)
        if pending is None:
            if ack.number not in self._cancelled:
                detail = f"ack for packet {ack.number}, which is not outstanding"
                self._events.append(Event(EventKind.UNEXPECTED_PACKET, detail, number=ack.number))
            return
        if ack.result == Result.OK:
            self._delivered[pending.channel] = pending.width_us
            return
        kind = _RESULT_EVENTS.get(ack.result, EventKind.DEVICE_ERROR)
        channel = ack.electrode_channel if kind is EventKind.ELECTRODE_ERROR else pending.channel
        detail = f"pulse on channel {pending.channel}: {result_name(ack.result)}"
        self._events.append(Event(kind, detail, channel, ack.number))

    def _expire(self, now: float) -> None:
        """Report and forget pulses (and the status probe) whose answer is overdue."""
        if self._probe is not None and now - self._probe[1] > self.ack_timeout_s:
            number, self._probe = self._probe[0], None
            detail = f"no answer to a status probe in {self.ack_timeout_s * 1e3:.0f} ms"
            self._events.append(Event(EventKind.ACK_TIMEOUT, detail, number=number))
        if not self._outstanding:
            return
        late = [n for n, p in self._outstanding.items() if now - p.sent_s > self.ack_timeout_s]
        for number in late:
            pending = self._outstanding.pop(number)
            waited_ms = self.ack_timeout_s * 1e3
            detail = f"no ack for the pulse on channel {pending.channel} in {waited_ms:.0f} ms"
            self._events.append(Event(EventKind.ACK_TIMEOUT, detail, pending.channel, number))
