"""RehaMove3 emulator: a thread that speaks ScienceMode 3 low level on one ByteStream end.

It serves the master end of a pty (:func:`emulate_on_pty`, so the client runs the real pyserial
path) or one end of a :class:`PipeStream`. Behaviour, from ``protocols.md`` plus our choices:

* ``Ll_init`` -> ``Ll_init_ack`` after ``init_ack_delay_s`` (40 ms); ``Ll_stop`` -> ack after
  ``stop_ack_delay_s`` (40 ms), discarding queued pulses (their acks never come) and zeroing the
  latest widths; reset (58) does the same without an answer.
* ``Ll_channel_config``: result 7 before ``Ll_init``; result 2 for a current above 130 mA, a
  shape longer than 16000 us, or an 11th pulse while 10 are queued (the device's buffer; what
  the real device does then is not documented). Pulses run one after another (one current
  source); each is recorded when it ends and acked ``pulse_ack_latency_s`` later. A config
  without the execute bit is acked ok and delivers nothing.
* Frames with a bad CRC, length or stuffing get result 1 (transfer error) in the answer type of
  their command when the header is readable, else a general error (66) with number 0; a wrong
  data size or an invalid field gets result 2; an unknown command gets 67 with result 11.
* Faults: an electrode error on a channel (its pulses are not delivered, acks carry result 10
  and the channel), corrupted answers (bad checksum), injected random bytes, and silence (the
  emulator ignores everything it receives and sends nothing; queued pulses still run).
"""

from __future__ import annotations

import collections
import contextlib
import functools
import heapq
import itertools
import random
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from hapc_drake.rig.codecs.sciencemode3 import (
    DEVICE_MAX_CURRENT_MA,
    N_CHANNELS,
    DecodeError,
    DecodeErrorKind,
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
    Point,
    Reset,
    Result,
    StimulationState,
    StreamDecoder,
    UnknownCommand,
    encode,
    error_answer,
)
from hapc_drake.rig.realtime import hold_fifo
from hapc_drake.rig.transports.byte_stream import (
    ByteStream,
    FdStream,
    TransportError,
    open_pty_pair,
)

HISTORY = 100_000  # delivered pulses the emulator keeps, newest last

MAX_PULSE_DURATION_US = 16_000
DEVICE_BUFFER_PULSES = 10
_MAX_IDLE_WAIT_S = 0.005
_TRANSFER_KINDS = {
    DecodeErrorKind.BAD_CRC,
    DecodeErrorKind.BAD_LENGTH,
    DecodeErrorKind.BAD_STUFFING,
    DecodeErrorKind.TRUNCATED,
    DecodeErrorKind.OVERSIZE,
    DecodeErrorKind.INTERNAL,
}

PulseCallback = Callable[[int, int, float], None]


@dataclass(frozen=True, slots=True)
class DeliveredPulse:
    """A pulse the emulated device put out: start (monotonic s), channel, phase width, current."""

    time_s: float
    channel: int
    width_us: int  # duration of the first point (the phase width of a biphasic pulse)
    current_ma: float  # current of the first point
    points: tuple[Point, ...]
    number: int


class RehaMove3Emulator:
    """Protocol-faithful RehaMove3 stand-in serving one ByteStream end from its own thread."""

    def __init__(
        self,
        stream: ByteStream,
        *,
        init_ack_delay_s: float = 0.040,
        stop_ack_delay_s: float = 0.040,
        pulse_ack_latency_s: float = 0.002,
        general_delay_s: float = 0.001,
        on_pulse: PulseCallback | None = None,
        version: tuple[int, int, int] = (1, 0, 0),
        device_id: str = "HAPC-EMU-RM3",
        battery_percent: int = 100,
        seed: int = 0,
        received_log_size: int = 10_000,
        start: bool = True,
        fifo_priority: int | None = None,
    ) -> None:
        """Serve ``stream`` (a ByteStream); starts the thread unless ``start`` is False.
        ``fifo_priority``: run the thread under SCHED_FIFO at that priority where the OS allows
        (a device answers on hardware of its own, whatever else the computer is doing)."""
        self._stream = stream
        self._fifo_priority = fifo_priority
        self.init_ack_delay_s = init_ack_delay_s
        self.stop_ack_delay_s = stop_ack_delay_s
        self.pulse_ack_latency_s = pulse_ack_latency_s
        self.general_delay_s = general_delay_s
        self.version = version
        self.device_id = device_id
        self.battery_percent = battery_percent
        self._on_pulse = on_pulse
        self._rng = random.Random(seed)
        self._lock = threading.Lock()
        self._stop_event = threading.Event()
        self._thread = threading.Thread(target=self._run, name="RehaMove3Emulator", daemon=True)
        self._decoder = StreamDecoder()
        self._schedule: list[tuple[float, int, Callable[[], None]]] = []
        self._seq = itertools.count()
        # device state: touched by the emulator thread only
        self._initialised = False
        self._high_voltage = HighVoltage.OFF
        self._generation = 0
        self._queued = 0
        self._busy_until = 0.0
        # shared with other threads: under _lock
        # the latest pulses (bounded: a long emulated session must not grow without end)
        self._pulses: collections.deque[DeliveredPulse] = collections.deque(maxlen=HISTORY)
        self._latest_width_us = [0] * N_CHANNELS
        self._electrode_faults: set[int] = set()
        self._corrupt = False
        self._silent = False
        self._garbage = bytearray()
        self._received: collections.deque[Packet | DecodeError] = collections.deque(
            maxlen=received_log_size
        )
        self.callback_errors: list[BaseException] = []
        self.link_error: str | None = None
        if start:
            self.start()

    # ---------------------------------------------------------------------------------------
    # lifetime

    def start(self) -> None:
        """Start serving."""
        self._thread.start()

    def close(self, close_stream: bool = True) -> None:
        """Stop the thread, join it, and close the stream."""
        self._stop_event.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        if close_stream:
            with contextlib.suppress(Exception):
                self._stream.close()

    def __enter__(self) -> RehaMove3Emulator:
        """Context manager closing on exit."""
        return self

    def __exit__(self, *exc_info: object) -> None:
        """Close."""
        self.close()

    # ---------------------------------------------------------------------------------------
    # observation

    @property
    def initialised(self) -> bool:
        """Low-level mode active (Ll_init seen, no stop/reset since)."""
        return self._initialised

    @property
    def high_voltage(self) -> HighVoltage:
        """Current high-voltage level (OFF when not initialised)."""
        return self._high_voltage

    def pulses(self) -> list[DeliveredPulse]:
        """Every pulse delivered so far, in order."""
        with self._lock:
            return list(self._pulses)

    def latest_width_us(self, channel: int) -> int:
        """Phase width of the last pulse delivered on ``channel`` (0 none / after stop)."""
        with self._lock:
            return self._latest_width_us[channel]

    def latest_widths_us(self) -> tuple[int, ...]:
        """:meth:`latest_width_us` for all channels."""
        with self._lock:
            return tuple(self._latest_width_us)

    def received(self) -> list[Packet | DecodeError]:
        """The last ``received_log_size`` items decoded from the client (tests, diagnostics)."""
        with self._lock:
            return list(self._received)

    def set_on_pulse(self, callback: PulseCallback | None) -> None:
        """Install ``callback(channel, width_us, current_ma)``, called from the emulator thread."""
        with self._lock:
            self._on_pulse = callback

    # ---------------------------------------------------------------------------------------
    # faults

    def set_electrode_error(self, channel: int, active: bool = True) -> None:
        """Make the electrode check of ``channel`` fail (result 10) or pass again."""
        with self._lock:
            if active:
                self._electrode_faults.add(channel)
            else:
                self._electrode_faults.discard(channel)

    def corrupt_answers(self, active: bool = True) -> None:
        """Send every answer with a wrong checksum."""
        with self._lock:
            self._corrupt = active

    def inject_garbage(self, n_bytes: int = 32) -> None:
        """Send ``n_bytes`` random bytes (from the seeded generator) at the next opportunity."""
        with self._lock:
            self._garbage += bytes(self._rng.randrange(256) for _ in range(n_bytes))

    def silence(self) -> None:
        """Stop answering: ignore received commands and send nothing."""
        with self._lock:
            self._silent = True

    def resume(self) -> None:
        """End silence and answer corruption (electrode faults stay; see clear_faults)."""
        with self._lock:
            self._silent = False
            self._corrupt = False

    def clear_faults(self) -> None:
        """Remove every injected fault."""
        with self._lock:
            self._silent = self._corrupt = False
            self._electrode_faults.clear()
            self._garbage.clear()

    # ---------------------------------------------------------------------------------------
    # thread

    def _run(self) -> None:
        """Read, answer, run due events, until closed or the link dies."""
        if self._fifo_priority is not None:
            hold_fifo(self._fifo_priority)
        try:
            while not self._stop_event.is_set():
                data = self._stream.read(4096, self._idle_wait())
                if data:
                    self._on_bytes(data)
                self._run_due()
                self._send_garbage()
        except TransportError as exc:
            self.link_error = str(exc)
        except Exception as exc:  # an emulator bug: record it, and let threading report it
            self.link_error = f"emulator failed: {exc!r}"
            raise

    def _idle_wait(self) -> float:
        """How long the next read may wait: until the next due event, at most 5 ms."""
        if not self._schedule:
            return _MAX_IDLE_WAIT_S
        return min(_MAX_IDLE_WAIT_S, max(0.0, self._schedule[0][0] - time.monotonic()))

    def _on_bytes(self, data: bytes) -> None:
        """Decode and act on received bytes (ignored while silent)."""
        items = self._decoder.feed(data)
        with self._lock:
            self._received.extend(items)
            silent = self._silent
        if silent:
            return
        for item in items:
            if isinstance(item, DecodeError):
                self._on_decode_error(item)
            else:
                self._on_packet(item)

    def _at(self, delay_s: float, action: Callable[[], None]) -> None:
        """Schedule ``action`` ``delay_s`` from now."""
        self._at_time(time.monotonic() + delay_s, action)

    def _at_time(self, due_s: float, action: Callable[[], None]) -> None:
        """Schedule ``action`` at monotonic time ``due_s``."""
        heapq.heappush(self._schedule, (due_s, next(self._seq), action))

    def _run_due(self) -> None:
        """Run the scheduled actions whose time has come."""
        now = time.monotonic()
        while self._schedule and self._schedule[0][0] <= now:
            _, _, action = heapq.heappop(self._schedule)
            action()

    def _answer(self, packet: Packet, delay_s: float | None = None) -> None:
        """Send ``packet`` after ``delay_s`` (the general delay by default)."""
        delay = self.general_delay_s if delay_s is None else delay_s
        self._at(delay, lambda: self._send(packet))

    def _send(self, packet: Packet) -> None:
        """Write one answer, unless silent; corrupt its checksum if asked to."""
        with self._lock:
            silent, corrupt = self._silent, self._corrupt
        if silent:
            return
        frame = encode(packet)
        if corrupt:
            frame = frame[:6] + bytes((frame[6] ^ 0xFF,)) + frame[7:]
        self._stream.write(frame)

    def _send_garbage(self) -> None:
        """Write injected random bytes, if any."""
        with self._lock:
            garbage = bytes(self._garbage)
            self._garbage.clear()
        if garbage:
            self._stream.write(garbage)

    # ---------------------------------------------------------------------------------------
    # protocol

    def _on_decode_error(self, error: DecodeError) -> None:
        """Answer a malformed frame the way the device reports it."""
        if error.kind is DecodeErrorKind.GARBAGE:
            return
        if error.kind is DecodeErrorKind.UNKNOWN_COMMAND:
            command, number = error.command or 0, error.number or 0
            self._answer(UnknownCommand(Result.UNKNOWN_COMMAND, command, number=number))
            return
        if error.kind in _TRANSFER_KINDS:
            self._answer(error_answer(error.command, error.number, Result.TRANSFER_ERROR))
            return
        self._answer(error_answer(error.command, error.number, Result.PARAMETER_ERROR))

    def _on_packet(self, packet: Packet) -> None:
        """Dispatch a well-formed request."""
        handler = self._handlers.get(type(packet))
        if handler is None:  # a device-to-PC packet sent to the device
            answer = UnknownCommand(Result.UNKNOWN_COMMAND, packet.COMMAND, number=packet.number)
            self._answer(answer)
            return
        handler(self, packet)

    def _ll_init(self, packet: LlInit) -> None:
        """Enter low-level mode."""
        self._initialised = True
        self._high_voltage = packet.high_voltage
        self._answer(LlInitAck(Result.OK, number=packet.number), self.init_ack_delay_s)

    def _ll_stop(self, packet: LlStop) -> None:
        """Leave low-level mode, drop queued pulses, high voltage off."""
        self._halt()
        self._answer(LlStopAck(Result.OK, number=packet.number), self.stop_ack_delay_s)

    def _reset(self, _packet: Reset) -> None:
        """Like Ll_stop, without an answer."""
        self._halt()

    def _halt(self) -> None:
        """Common part of stop and reset."""
        self._initialised = False
        self._high_voltage = HighVoltage.OFF
        self._generation += 1
        self._queued = 0
        self._busy_until = 0.0
        with self._lock:
            self._latest_width_us = [0] * N_CHANNELS

    def _ll_channel_config(self, packet: LlChannelConfig) -> None:
        """Check the pulse, queue it behind the running ones, ack after it ran."""
        result = self._check_config(packet)
        if result is not Result.OK or not packet.execute:
            self._answer(LlChannelConfigAck(result, number=packet.number))
            return
        start_s = max(time.monotonic(), self._busy_until)
        end_s = start_s + packet.duration_us * 1e-6
        self._busy_until = end_s
        self._queued += 1
        generation = self._generation
        done = functools.partial(self._finish_pulse, packet, start_s, generation)
        self._at_time(end_s + self.pulse_ack_latency_s, done)

    def _check_config(self, packet: LlChannelConfig) -> Result:
        """Result code for a channel config before it runs."""
        if not self._initialised:
            return Result.NOT_INITIALISED
        too_strong = any(abs(p.current_ma) > DEVICE_MAX_CURRENT_MA for p in packet.points)
        if too_strong or packet.duration_us > MAX_PULSE_DURATION_US:
            return Result.PARAMETER_ERROR
        if self._queued >= DEVICE_BUFFER_PULSES:
            return Result.PARAMETER_ERROR
        return Result.OK

    def _finish_pulse(self, packet: LlChannelConfig, start_s: float, generation: int) -> None:
        """The pulse's time is over: deliver it (or fail the electrode check) and ack it."""
        if generation != self._generation:
            return  # cancelled by stop/reset
        self._queued -= 1
        channel = packet.channel
        with self._lock:
            electrode_fault = channel in self._electrode_faults
            callback = self._on_pulse
        if electrode_fault:
            ack = LlChannelConfigAck(Result.ELECTRODE_ERROR, channel, number=packet.number)
            self._send(ack)
            return
        first = packet.points[0]
        pulse = DeliveredPulse(
            start_s, channel, first.duration_us, first.current_ma, packet.points, packet.number
        )
        with self._lock:
            self._pulses.append(pulse)
            self._latest_width_us[channel] = pulse.width_us
        if callback is not None:
            try:
                callback(channel, pulse.width_us, pulse.current_ma)
            except Exception as exc:  # a faulty subscriber must not kill the device
                self.callback_errors.append(exc)
        self._send(LlChannelConfigAck(Result.OK, 0, number=packet.number))

    def _version(self, packet: GetVersion) -> None:
        """Answer the version."""
        self._answer(GetVersionAck(Result.OK, *self.version, number=packet.number))

    def _device_id(self, packet: GetDeviceId) -> None:
        """Answer the device id."""
        self._answer(GetDeviceIdAck(Result.OK, self.device_id, number=packet.number))

    def _battery(self, packet: GetBattery) -> None:
        """Answer the battery level."""
        self._answer(GetBatteryAck(Result.OK, self.battery_percent, number=packet.number))

    def _status(self, packet: GetStimulationStatus) -> None:
        """Answer state and high-voltage level."""
        if not self._initialised:
            state = StimulationState.IDLE
        elif self._queued:
            state = StimulationState.LOW_LEVEL_STIMULATING
        else:
            state = StimulationState.LOW_LEVEL_READY
        ack = GetStimulationStatusAck(Result.OK, state, self._high_voltage, number=packet.number)
        self._answer(ack)

    _handlers: dict[type, Callable[[RehaMove3Emulator, Packet], None]] = {
        LlInit: _ll_init,
        LlStop: _ll_stop,
        LlChannelConfig: _ll_channel_config,
        Reset: _reset,
        GetVersion: _version,
        GetDeviceId: _device_id,
        GetBattery: _battery,
        GetStimulationStatus: _status,
    }  # type: ignore[dict-item]


def emulate_on_pty(**kwargs: object) -> tuple[RehaMove3Emulator, str]:
    """An emulator on the master end of a fresh raw pty, and the slave path for pyserial."""
    master_fd, slave_path = open_pty_pair()
    return RehaMove3Emulator(FdStream(master_fd), **kwargs), slave_path  # type: ignore[arg-type]
