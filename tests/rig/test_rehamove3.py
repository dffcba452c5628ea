"""RehaMove3 client against its emulator, in memory and over a real pty with pyserial."""

import math
import os
import time

import pytest

from hapc_drake.rig.codecs import sciencemode3 as sm3
from hapc_drake.rig.codecs.sciencemode3 import (
    HighVoltage,
    LlChannelConfig,
    LlChannelConfigAck,
    Point,
    Result,
    StimulationState,
    StreamDecoder,
    biphasic_pulse,
    encode,
    encode_frame,
)
from hapc_drake.rig.devices.rehamove3 import (
    EventKind,
    RehaMove3,
    RehaMove3Error,
    RehaMove3TimeoutError,
)
from hapc_drake.rig.emulators.rehamove3 import RehaMove3Emulator, emulate_on_pty
from hapc_drake.rig.transports.byte_stream import (
    ByteStream,
    PipeStream,
    SerialStream,
    TransportError,
    open_pty_pair,
)

HAS_PTY = hasattr(os, "openpty")
needs_pty = pytest.mark.skipif(not HAS_PTY, reason="os.openpty is unavailable")
CAPS = dict(max_width_us=500.0, max_current_ma=40.0)


def _pipe_rig(**emulator_kwargs):
    client_end, device_end = PipeStream.pair()
    return RehaMove3Emulator(device_end, **emulator_kwargs), client_end


def _pty_rig(**emulator_kwargs):
    emulator, path = emulate_on_pty(**emulator_kwargs)
    return emulator, SerialStream(path)


@pytest.fixture(params=["pipe", pytest.param("pty", marks=needs_pty)])
def rig(request):
    """(emulator, client) over an in-memory pipe or over a pty with pyserial."""
    emulator, stream = (_pipe_rig if request.param == "pipe" else _pty_rig)()
    client = RehaMove3(stream, **CAPS, ack_timeout_s=1.0)  # tests of timeouts shorten it
    yield emulator, client
    emulator.clear_faults()
    client.stop(timeout_s=0.2)
    client.close()
    emulator.close()


@pytest.fixture
def pipe_rig():
    """(emulator, client) over an in-memory pipe."""
    emulator, stream = _pipe_rig()
    client = RehaMove3(stream, **CAPS, ack_timeout_s=1.0)
    yield emulator, client
    emulator.clear_faults()
    client.stop(timeout_s=0.2)
    client.close()
    emulator.close()


def poll_until(client, predicate, timeout_s=2.0):
    """Poll until ``predicate(accumulated widths, accumulated events)`` holds; return both."""
    widths, events = {}, []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        result = client.poll()
        widths.update(result.delivered_width_us)
        events += result.events
        if predicate(widths, events):
            break
        time.sleep(0.002)
    return widths, events


def elapsed(fn, *args, **kwargs):
    """(result, seconds) of one call."""
    start = time.monotonic()
    result = fn(*args, **kwargs)
    return result, time.monotonic() - start


# ---------------------------------------------------------------------------------------------
# Transports


def test_pipe_stream_is_bidirectional_and_reports_a_closed_peer():
    a, b = PipeStream.pair()
    assert isinstance(a, ByteStream)
    a.write(b"abc")
    b.write(b"xyz")
    assert b.read(2, 0.1) == b"ab" and b.read(10, 0.1) == b"c"
    assert a.read(10, 0.1) == b"xyz"
    start = time.monotonic()
    assert a.read(10, 0.05) == b""
    assert 0.04 <= time.monotonic() - start < 0.5
    b.write(b"last")
    b.close()
    assert a.read(10, 0.0) == b"last"  # what was written before the close is still delivered
    with pytest.raises(TransportError):
        a.read(10, 0.1)
    with pytest.raises(TransportError):
        a.write(b"x")


def test_serial_stream_names_the_port_it_cannot_open():
    with pytest.raises(TransportError, match="/dev/does-not-exist-rm3"):
        SerialStream("/dev/does-not-exist-rm3")


@needs_pty
def test_pty_pair_carries_every_byte_value_through_pyserial():
    master_fd, slave_path = open_pty_pair()
    port = SerialStream(slave_path)
    try:
        everything = bytes(range(256))
        port.write(everything)
        got = b""
        deadline = time.monotonic() + 1.0
        while len(got) < 256 and time.monotonic() < deadline:
            got += os.read(master_fd, 512)
        assert got == everything
        os.write(master_fd, everything)
        got = b""
        while len(got) < 256 and time.monotonic() < deadline:
            got += port.read(512, 0.05)
        assert got == everything
    finally:
        port.close()
        os.close(master_fd)


# ---------------------------------------------------------------------------------------------
# Round trip


def test_init_pulses_acks_stop_round_trip(rig):
    emulator, client = rig
    _, init_s = elapsed(client.initialise, 0.5, HighVoltage.V90)
    assert 0.035 <= init_s < 0.5  # Ll_init_ack comes after ~40 ms
    assert client.initialised and emulator.initialised and emulator.high_voltage is HighVoltage.V90

    sent_at = time.monotonic()
    assert client.send_pulses([200.0, 0.0, 300.4, 150.0], 25.0) == (0, 2, 3)
    widths, events = poll_until(client, lambda w, e: len(w) == 3)
    ack_s = time.monotonic() - sent_at
    assert widths == {0: 200, 2: 300, 3: 150} and events == []
    assert ack_s < 0.25  # three short pulses run one after another, each acked ~2 ms after it ran
    assert client.outstanding == 0

    pulses = emulator.pulses()
    assert [(p.channel, p.width_us, p.current_ma) for p in pulses] == [
        (0, 200, 25.0), (2, 300, 25.0), (3, 150, 25.0)
    ]  # fmt: skip
    assert pulses[1].points == biphasic_pulse(300, 25.0, 100)
    assert pulses[0].time_s < pulses[1].time_s < pulses[2].time_s
    assert emulator.latest_widths_us() == (200, 0, 300, 150)

    report, stop_s = elapsed(client.stop, 0.5)
    assert report.ok and report.acknowledged and report.result == Result.OK
    assert 0.035 <= stop_s < 0.5
    assert not client.initialised and not emulator.initialised
    assert emulator.high_voltage is HighVoltage.OFF
    assert emulator.latest_widths_us() == (0, 0, 0, 0)


def test_general_queries(rig):
    emulator, client = rig
    assert client.get_version() == emulator.version
    assert client.get_device_id() == "HAPC-EMU-RM3"
    assert client.get_battery_percent() == 100
    status = client.get_stimulation_status()
    assert status.state is StimulationState.IDLE and status.high_voltage is HighVoltage.OFF
    client.initialise()
    status = client.get_stimulation_status()
    assert status.state is StimulationState.LOW_LEVEL_READY
    assert status.high_voltage is HighVoltage.DEFAULT_150V


def test_on_pulse_callback_receives_each_pulse(pipe_rig):
    emulator, client = pipe_rig
    seen = []
    emulator.set_on_pulse(lambda channel, width, current: seen.append((channel, width, current)))
    client.initialise()
    client.send_pulses([0, 120, 0, 90], 12.5)
    poll_until(client, lambda w, e: len(w) == 2)
    assert seen == [(1, 120, 12.5), (3, 90, 12.5)]


def test_packet_numbers_cycle_and_wrap_63_to_0(pipe_rig):
    emulator, client = pipe_rig
    client.initialise()  # number 0
    acked = 0
    for _ in range(70):
        client.send_pulses([20, 0, 0, 0], 5.0)
        widths, _ = poll_until(client, lambda w, e: 0 in w)
        acked += widths == {0: 20}
    assert acked == 70
    numbers = [p.number for p in emulator.received() if isinstance(p, LlChannelConfig)]
    assert numbers == [n % 64 for n in range(1, 71)]  # ..., 62, 63, 0, 1, ...


def test_acks_arriving_during_a_blocking_call_reach_the_next_poll(pipe_rig):
    emulator, client = pipe_rig
    client.initialise()
    client.send_pulses([300, 300, 300, 300], 20.0)
    client.get_version()  # waits while the four pulses run and are acked
    time.sleep(0.02)
    widths, events = poll_until(client, lambda w, e: len(w) == 4)
    assert widths == {0: 300, 1: 300, 2: 300, 3: 300} and events == []


# ---------------------------------------------------------------------------------------------
# Guard


def test_guard_rejects_over_limit_pulses_before_sending_anything(pipe_rig):
    emulator, client = pipe_rig
    client.initialise()
    before = len(emulator.received())
    for widths, current in (
        ([100, 501, 0, 0], 20.0),  # one width over the cap: nothing of the call is sent
        ([100, 0, 0, 0], 40.5),  # current over the cap
        ([100, 0, 0, 0], 0.0),
        ([-1, 0, 0, 0], 20.0),
        ([math.nan, 0, 0, 0], 20.0),
        ([100, 0, 0, 0, 100], 20.0),  # five channels
    ):
        with pytest.raises(ValueError):
            client.send_pulses(widths, current)
    time.sleep(0.01)
    assert len(emulator.received()) == before
    assert emulator.pulses() == []


def test_guard_caps_must_respect_the_device_limits():
    a, _ = PipeStream.pair()
    with pytest.raises(ValueError):
        RehaMove3(a, max_width_us=4096, max_current_ma=40)
    with pytest.raises(ValueError):
        RehaMove3(a, max_width_us=500, max_current_ma=131)
    client = RehaMove3(a, max_width_us=4095, max_current_ma=130)
    with pytest.raises(AttributeError):
        client.max_width_us = 5000.0  # the caps are fixed at construction
    with pytest.raises(RehaMove3Error):
        client.send_pulses([100], 20.0)  # not initialised


def test_current_is_quantised_down_and_width_rounded(pipe_rig):
    emulator, client = pipe_rig
    client.initialise()
    client.send_pulses([99.6, 0, 0, 0], 20.4)
    poll_until(client, lambda w, e: 0 in w)
    (pulse,) = emulator.pulses()
    assert (pulse.width_us, pulse.current_ma) == (100, 20.0)


def test_at_most_ten_pulses_outstanding():
    emulator, stream = _pipe_rig()
    client = RehaMove3(stream, max_width_us=4000, max_current_ma=5.0)  # long pulses
    client.initialise()
    client.send_pulses([4000] * 4, 5.0)
    client.send_pulses([4000] * 4, 5.0)
    assert client.send_pulses([4000] * 4, 5.0) == (0, 1)
    events = client.poll().events
    assert [e.kind for e in events] == [EventKind.BUFFER_FULL] * 2
    assert [e.channel for e in events] == [2, 3]
    assert client.stop().ok
    emulator.close()


# ---------------------------------------------------------------------------------------------
# Faults


def test_electrode_fault_is_reported_on_its_channel(rig):
    emulator, client = rig
    client.initialise()
    emulator.set_electrode_error(2)
    client.send_pulses([100, 100, 100, 100], 20.0)
    widths, events = poll_until(client, lambda w, e: len(w) == 3 and e)
    assert widths == {0: 100, 1: 100, 3: 100}
    assert [(e.kind, e.channel) for e in events] == [(EventKind.ELECTRODE_ERROR, 2)]
    assert 2 not in {p.channel for p in emulator.pulses()}
    emulator.set_electrode_error(2, active=False)
    client.send_pulses([0, 0, 110, 0], 20.0)
    widths, events = poll_until(client, lambda w, e: 2 in w)
    assert widths == {2: 110} and events == []


def test_silence_gives_timeouts_not_hangs(rig):
    emulator, client = rig
    emulator.silence()
    start = time.monotonic()
    with pytest.raises(RehaMove3TimeoutError):
        client.initialise(0.1)
    assert time.monotonic() - start < 0.5
    report, took = elapsed(client.stop, 0.1)
    assert not report.acknowledged and not report.ok and "no answer" in report.detail
    assert 0.09 <= took < 0.5
    emulator.resume()
    client.initialise()
    emulator.silence()
    client.ack_timeout_s = 0.1
    client.send_pulses([100, 0, 0, 0], 20.0)
    widths, events = poll_until(client, lambda w, e: e)
    assert widths == {}
    assert [(e.kind, e.channel) for e in events] == [(EventKind.ACK_TIMEOUT, 0)]
    assert client.outstanding == 0


def test_an_idle_client_probes_the_link_and_notices_silence(rig):
    """No pulse to send (all widths 0): the client asks for the stimulation status at most
    every probe interval; a live device answers (no event), a silent one is an ack timeout."""
    emulator, client = rig
    client.initialise()
    client.ack_timeout_s, client.probe_interval_s = 0.1, 0.05
    events = []
    for _ in range(30):  # 0.3 s of an idle 100 Hz loop
        client.send_pulses([0, 0, 0, 0], 20.0)
        time.sleep(0.01)
        events += client.poll().events
    assert events == []
    emulator.silence()
    start = time.monotonic()
    while not events and time.monotonic() - start < 1.0:
        client.send_pulses([0, 0, 0, 0], 20.0)
        time.sleep(0.01)
        events += client.poll().events
    assert [e.kind for e in events] == [EventKind.ACK_TIMEOUT]
    assert "status probe" in events[0].detail
    assert time.monotonic() - start < 0.1 + 0.05 + 0.2  # timeout + interval + a machine stall


def test_crc_garbage_is_reported_and_the_client_recovers(pipe_rig):
    emulator, client = pipe_rig
    client.initialise()
    emulator.corrupt_answers()
    client.ack_timeout_s = 0.1
    client.send_pulses([100, 100, 0, 0], 20.0)
    widths, events = poll_until(client, lambda w, e: client.outstanding == 0)
    kinds = [e.kind for e in events]
    assert widths == {}
    assert kinds.count(EventKind.DECODE_ERROR) == 2 and kinds.count(EventKind.ACK_TIMEOUT) == 2
    assert all("bad crc" in e.detail for e in events if e.kind is EventKind.DECODE_ERROR)
    emulator.resume()
    client.ack_timeout_s = 1.0
    emulator.inject_garbage(64)
    time.sleep(0.02)
    assert any(e.kind is EventKind.DECODE_ERROR for e in client.poll().events)
    client.send_pulses([100, 100, 0, 0], 20.0)
    widths, events = poll_until(client, lambda w, e: len(w) == 2)
    assert widths == {0: 100, 1: 100} and events == []
    assert client.stop().ok


@needs_pty
def test_crc_garbage_over_the_pty():
    emulator, stream = _pty_rig()
    client = RehaMove3(stream, **CAPS, ack_timeout_s=0.1)
    try:
        client.initialise()
        emulator.inject_garbage(200)
        emulator.corrupt_answers()
        client.send_pulses([100, 0, 0, 0], 20.0)
        widths, events = poll_until(client, lambda w, e: client.outstanding == 0)
        assert widths == {} and EventKind.DECODE_ERROR in {e.kind for e in events}
        emulator.resume()
        client.ack_timeout_s = 1.0
        client.send_pulses([100, 0, 0, 0], 20.0)
        assert poll_until(client, lambda w, e: 0 in w)[0] == {0: 100}
    finally:
        client.stop(0.2)
        client.close()
        emulator.close()


def test_dead_transport_is_reported_and_stop_never_raises(pipe_rig):
    emulator, client = pipe_rig
    client.initialise()
    emulator.close()  # closes the device end of the pipe
    result = client.poll()
    assert [e.kind for e in result.events] == [EventKind.TRANSPORT_ERROR]
    with pytest.raises(TransportError):
        client.send_pulses([100, 0, 0, 0], 20.0)
    report = client.stop(0.1)
    assert not report.acknowledged and "transport" in report.detail


def test_context_manager_stops_on_exceptions():
    emulator, stream = _pipe_rig()
    try:
        with pytest.raises(RuntimeError), RehaMove3(stream, **CAPS) as client:
            client.initialise()
            raise RuntimeError("controller crashed")
        time.sleep(0.01)
        assert not emulator.initialised
        assert any(isinstance(p, sm3.LlStop) for p in emulator.received())
    finally:
        emulator.close()


# ---------------------------------------------------------------------------------------------
# Emulator protocol details (raw frames)


class RawLink:
    """Raw frames to the emulator and decoded answers back."""

    def __init__(self):
        self.end, device_end = PipeStream.pair()
        self.emulator = RehaMove3Emulator(device_end, init_ack_delay_s=0.005)
        self.decoder = StreamDecoder()

    def ask(self, frame: bytes, timeout_s: float = 0.2):
        self.end.write(frame)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            items = self.decoder.feed(self.end.read(4096, 0.01))
            if items:
                return items
        return []


@pytest.fixture
def raw():
    link = RawLink()
    yield link
    link.emulator.close()


def config(points, number=1, channel=0):
    return encode(LlChannelConfig(channel, tuple(points), True, number))


def test_emulator_checks_channel_config_parameters(raw):
    assert raw.ask(config(biphasic_pulse(100, 10.0))) == [LlChannelConfigAck(7, 0, 1)]
    assert raw.ask(encode(sm3.LlInit(number=2))) == [sm3.LlInitAck(0, number=2)]
    over_current = (Point(100, 130.5), Point(100, -130.5))
    assert raw.ask(config(over_current, 3)) == [LlChannelConfigAck(2, 0, 3)]
    too_long = [Point(4095, 1.0)] * 4  # 16380 us > 16000 us
    assert raw.ask(config(too_long, 4)) == [LlChannelConfigAck(2, 0, 4)]
    code_601 = encode_frame(5, 2, b"\x80" + (100 << 20 | 601 << 10).to_bytes(4, "big"))
    assert raw.ask(code_601) == [LlChannelConfigAck(2, 0, 5)]
    assert raw.ask(encode_frame(6, 2, b"\x80\x00")) == [LlChannelConfigAck(2, 0, 6)]
    no_execute = encode(LlChannelConfig(1, biphasic_pulse(100, 10.0), False, 7))
    assert raw.ask(no_execute) == [LlChannelConfigAck(0, 0, 7)]
    assert raw.emulator.pulses() == []
    assert raw.ask(config(biphasic_pulse(100, 10.0), 8, channel=3)) == [LlChannelConfigAck(0, 0, 8)]
    assert [p.channel for p in raw.emulator.pulses()] == [3]


def test_emulator_answers_unknown_commands_and_transfer_errors(raw):
    assert raw.ask(encode_frame(9, 999)) == [sm3.UnknownCommand(11, 999, number=9)]
    assert raw.ask(encode(sm3.LlInitAck(number=10))) == [sm3.UnknownCommand(11, 1, number=10)]
    good = bytearray(encode(sm3.GetBattery(number=11)))
    good[6] ^= 0x01  # checksum no longer matches
    assert raw.ask(bytes(good)) == [sm3.GetBatteryAck(1, 0, number=11)]
    bad = bytearray(config(biphasic_pulse(100, 10.0), 12))
    bad[-2] ^= 0x01
    assert raw.ask(bytes(bad)) == [LlChannelConfigAck(Result.TRANSFER_ERROR, 0, 12)]
    short = b"\xf0\x81\x55\x81\x58\x81\x00\x81\x00\xff\xff\x0f"  # length 13, 12 B
    assert raw.ask(short) == [sm3.GeneralError(1, number=63)]  # header 0xFFFF: command 1023
    headless = b"\xf0\x81\x55\x81\x5e\x81\x00\x81\x00\x14\x0f"  # 1-byte body
    assert raw.ask(headless) == [sm3.GeneralError(1, number=0)]
    assert raw.ask(b"\x00\x01\x02", timeout_s=0.05) == []  # garbage outside a frame: no answer


def test_emulator_reset_has_no_answer_and_drops_low_level_mode(raw):
    raw.ask(encode(sm3.LlInit(number=1)))
    assert raw.emulator.initialised
    assert raw.ask(encode(sm3.Reset(number=2)), timeout_s=0.05) == []
    assert not raw.emulator.initialised
    assert raw.ask(config(biphasic_pulse(100, 10.0), 3)) == [LlChannelConfigAck(7, 0, 3)]


def test_emulator_close_joins_its_thread():
    emulator, _ = _pipe_rig()
    assert emulator._thread.is_alive()
    _, took = elapsed(emulator.close)
    assert not emulator._thread.is_alive() and took < 0.1


# ---------------------------------------------------------------------------------------------
# Hot path


def test_hot_path_is_cheap(pipe_rig):
    emulator, client = pipe_rig
    client.initialise()
    costs, sent = [], 0
    next_tick = time.monotonic()
    for tick in range(100):  # 1 s of the 100 Hz loop with 4 channels
        start = time.perf_counter()
        sent += len(client.send_pulses([200 + tick % 50, 250, 300, 150], 25.0))
        result = client.poll()
        costs.append(time.perf_counter() - start)
        # on a starved machine acks come late and the 10-pulse device buffer is full: skipped
        assert {e.kind for e in result.events} <= {EventKind.BUFFER_FULL}
        next_tick += 0.01
        time.sleep(max(0.0, next_tick - time.monotonic()))
    costs.sort()
    assert costs[len(costs) // 2] < 2e-3  # measured ~75 us median (client + pipe + emulator)
    _, events = poll_until(client, lambda w, e: client.outstanding == 0)
    assert events == [] and sent >= 300
    assert len(emulator.pulses()) == sent  # every pulse sent was delivered and acked


def test_decode_error_values_are_not_raised_by_poll(pipe_rig):
    emulator, client = pipe_rig
    client.initialise()
    emulator.inject_garbage(500)
    time.sleep(0.02)
    events = client.poll().events
    assert events and all(e.kind is EventKind.DECODE_ERROR for e in events)
    client.send_pulses([100, 0, 0, 0], 20.0)
    assert poll_until(client, lambda w, e: 0 in w)[0] == {0: 100}
