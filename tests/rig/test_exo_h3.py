"""Exo-H3 rig side: CAN codec, python-can transport, client, and the client against the emulator."""

from __future__ import annotations

import itertools
import math
import struct
import time
import uuid

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hapc_drake.rig.codecs import exo_h3_can as codec
from hapc_drake.rig.codecs.exo_h3_can import (
    CommMode,
    ControlType,
    DecodeError,
    DecodeErrorKind,
    ExoErrorFlags,
    Quantity,
    Side,
)
from hapc_drake.rig.devices.exo_h3 import ExoH3Link, ExoReading
from hapc_drake.rig.emulators.exo_h3 import DampedLegs, ExoH3Emulator, LegsState
from hapc_drake.rig.transports.can_bus import CanTransportError, open_bus

DEG = math.pi / 180.0
TENTH_DEG = math.pi / 1800.0

# ============================================================================ codec

control_types = st.sampled_from(list(ControlType))
int16 = st.integers(-32768, 32767)
TRIPLE_IDS = range(50, 58)


@given(st.lists(control_types, min_size=6, max_size=6))
def test_control_type_round_trip(types):
    msg = codec.ControlTypeCommand(tuple(types))
    frame = codec.encode(msg)
    assert frame.arbitration_id == 71 and frame.data == bytes(int(t) for t in types)
    assert codec.decode(*frame) == msg


@given(st.lists(st.integers(-50, 50), min_size=6, max_size=6))
def test_torque_round_trip(torques):
    frame, sent = codec.encode_torque(torques)
    assert sent == tuple(torques)
    assert codec.decode(*frame) == codec.TorqueCommand(tuple(torques))


@given(st.sampled_from(list(CommMode)))
def test_comm_mode_round_trip(mode):
    frame = codec.encode_comm_mode(mode)
    assert frame == codec.Frame(85, bytes((int(mode), 0, 0, 0, 0, 0)))
    assert codec.decode(*frame) == codec.CommModeCommand(mode)


@given(st.sampled_from(TRIPLE_IDS), st.tuples(int16, int16, int16))
def test_status_triple_bytes_round_trip(aid, raw):
    """Any wire triple decodes to SI and encodes back to the very same bytes."""
    data = struct.pack("<3h", *raw)
    msg = codec.decode(aid, data)
    assert isinstance(msg, codec.LegTriple)
    assert codec.encode(msg) == codec.Frame(aid, data)


@given(
    st.sampled_from(list(Quantity)),
    st.sampled_from(list(Side)),
    st.tuples(*[st.floats(-3000.0, 3000.0)] * 3),
)
def test_status_triple_si_round_trip_within_half_quantum(quantity, side, values_wire_units):
    """SI → wire → SI loses at most half a 0.1 unit (0.05° or 0.05 N·m)."""
    per_unit = DEG if quantity in (Quantity.ANGLE, Quantity.VELOCITY) else 1.0
    values_si = tuple(v * per_unit for v in values_wire_units)
    msg = codec.decode(*codec.encode_leg_triple(quantity, side, values_si))
    assert isinstance(msg, codec.LegTriple) and (msg.quantity, msg.side) == (quantity, side)
    for got, want in zip(msg.values, values_si, strict=True):
        assert abs(got - want) <= 0.05 * per_unit + 1e-12


@given(st.tuples(*[st.booleans()] * 4), st.integers(0, 0xFFFF), st.integers(0, 255))
def test_foot_switch_round_trip(switches, battery_x10, trigger):
    data = struct.pack("<4BHB", *[int(s) for s in switches], battery_x10, trigger)
    msg = codec.decode(58, data)
    assert msg == codec.FootSwitches(*switches, battery_v=battery_x10 / 10.0, trigger=trigger)
    assert codec.encode(msg) == codec.Frame(58, data)


@given(st.lists(control_types, min_size=6, max_size=6), st.integers(0, 255), st.integers(0, 255))
def test_exo_state_round_trip(types, flags, counter):
    msg = codec.ExoState(tuple(types), flags, counter)
    frame = codec.encode(msg)
    assert len(frame.data) == 8
    assert codec.decode(*frame) == msg


@settings(max_examples=300)
@given(
    st.integers(-10, 0x2000),
    st.binary(max_size=9),
    st.booleans(), st.booleans(), st.booleans(),
)
def test_decode_never_raises(aid, data, ext, rtr, err):
    out = codec.decode(aid, data, is_extended_id=ext, is_remote_frame=rtr, is_error_frame=err)
    assert isinstance(out, (DecodeError, *codec.Message.__args__))


def test_torque_frame_hand_derived_bytes():
    # 10 → 0x0a, −5 → 0xfb, 0, 3, 50 → 0x32, −50 → 0xce (two's complement bytes)
    frame, sent = codec.encode_torque([10.0, -5.0, 0.0, 3.0, 50.0, -50.0])
    assert frame == codec.Frame(73, bytes([0x0A, 0xFB, 0x00, 0x03, 0x32, 0xCE]))
    assert sent == (10, -5, 0, 3, 50, -50)


def test_status_angle_frame_hand_derived_bytes():
    # 12.3° → 123 = 0x007b → 7b 00; −4.5° → −45 = 0xffd3 → d3 ff; 0° → 00 00
    data = bytes([0x7B, 0x00, 0xD3, 0xFF, 0x00, 0x00])
    msg = codec.decode(50, data)
    assert isinstance(msg, codec.LegTriple)
    assert (msg.quantity, msg.side) == (Quantity.ANGLE, Side.RIGHT)
    assert msg.values == pytest.approx((12.3 * DEG, -4.5 * DEG, 0.0), abs=1e-12)
    frame = codec.encode_leg_triple(Quantity.ANGLE, Side.RIGHT, (12.3 * DEG, -4.5 * DEG, 0.0))
    assert frame == codec.Frame(50, data)


def test_velocity_and_torque_frames_scale():
    # 90.0 °/s → 900 = 0x0384 → 84 03 → π/2 rad/s ; 12.5 N·m → 125 = 0x007d → 7d 00
    vel = codec.decode(53, bytes([0x84, 0x03, 0, 0, 0, 0]))
    assert isinstance(vel, codec.LegTriple) and vel.side is Side.LEFT
    assert vel.values[0] == pytest.approx(math.pi / 2, abs=1e-12)
    tq = codec.decode(54, bytes([0x7D, 0x00, 0x83, 0xFF, 0, 0]))  # 12.5, −12.5 N·m
    assert isinstance(tq, codec.LegTriple) and tq.quantity is Quantity.JOINT_TORQUE
    assert tq.values == pytest.approx((12.5, -12.5, 0.0))


def test_foot_switch_and_state_frames_hand_derived_bytes():
    # r heel 1, r toe 0, l heel 0, l toe 1; 24.5 V → 245 = 0x00f5 → f5 00; trigger 1
    data = bytes([1, 0, 0, 1, 0xF5, 0x00, 1])
    assert codec.decode(58, data) == codec.FootSwitches(True, False, False, True, 24.5, 1)
    assert codec.encode_foot_switches(True, False, False, True, 24.5, 1).data == data
    state = codec.decode(59, bytes([3, 3, 5, 3, 3, 5, 0x02, 7]))
    assert state == codec.ExoState(
        (ControlType.TORQUE,) * 2 + (ControlType.MOTOR_STOPPED,) + (ControlType.TORQUE,) * 2
        + (ControlType.MOTOR_STOPPED,),
        int(ExoErrorFlags.TORQUE_LIMIT), 7,
    )


@pytest.mark.parametrize(
    ("torque", "sent"),
    [
        (49.6, 50), (50.4, 50), (-73.0, -50), (73.0, 50), (1e9, 50),
        # the rule: nearest integer, halves away from zero
        (0.5, 1), (-0.5, -1), (1.5, 2), (2.5, 3), (-2.5, -3), (0.49999999999999994, 0),
        (-49.5, -50), (0.4, 0), (-0.6, -1), (0.0, 0), (-0.0, 0),
    ],
)
def test_torque_rounding_and_clamping(torque, sent):
    assert codec.quantize_torque(torque) == sent


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_torque_refused(bad):
    with pytest.raises(ValueError):
        codec.quantize_torque(bad)
    with pytest.raises(ValueError):
        codec.encode_torque([0, 0, 0, bad, 0, 0])
    with pytest.raises(ValueError):
        codec.encode_leg_triple(Quantity.ANGLE, Side.LEFT, (0.0, bad, 0.0))


def test_encoders_refuse_bad_arguments():
    with pytest.raises(ValueError):
        codec.encode_control_type([3] * 5)
    with pytest.raises(ValueError):
        codec.encode_control_type([3, 3, 4, 3, 3, 3])  # 4 is not a control type
    with pytest.raises(ValueError):
        codec.encode_comm_mode(2)
    with pytest.raises(ValueError):
        codec.encode_torque([0.0] * 4)


def test_status_encoder_saturates_at_int16():
    frame = codec.encode_leg_triple(Quantity.VELOCITY, Side.RIGHT, (1e6, -1e6, 0.0))
    assert struct.unpack("<3h", frame.data) == (32767, -32768, 0)


_GOOD = {
    71: bytes([3, 3, 5, 3, 3, 5]), 73: bytes(6), 85: bytes([3, 0, 0, 0, 0, 0]),
    **{i: bytes(6) for i in TRIPLE_IDS}, 58: bytes([0, 0, 0, 0, 240, 0, 0]),
    59: bytes([5] * 6 + [0, 0]),
}


@pytest.mark.parametrize("aid", sorted(_GOOD))
def test_every_known_frame_rejects_wrong_length(aid):
    good = _GOOD[aid]
    assert not isinstance(codec.decode(aid, good), DecodeError)
    for data in (good[:-1], good + b"\x00", b""):
        err = codec.decode(aid, data)
        assert isinstance(err, DecodeError) and err.kind is DecodeErrorKind.WRONG_LENGTH
        assert err.arbitration_id == aid and str(len(good)) in err.detail


@pytest.mark.parametrize(
    ("aid", "data", "kwargs", "kind"),
    [
        (60, bytes(6), {}, DecodeErrorKind.UNKNOWN_ID),
        (0, b"", {}, DecodeErrorKind.UNKNOWN_ID),
        (0x7FF, bytes(8), {}, DecodeErrorKind.UNKNOWN_ID),
        (72, bytes(6), {}, DecodeErrorKind.UNSUPPORTED_ID),  # position set-point
        (110, bytes(6), {}, DecodeErrorKind.UNSUPPORTED_ID),  # 8-bit status
        (50, bytes(6), {"is_extended_id": True}, DecodeErrorKind.EXTENDED_ID),
        (0x1234567, bytes(6), {"is_extended_id": True}, DecodeErrorKind.EXTENDED_ID),
        (0x800, bytes(6), {}, DecodeErrorKind.ID_OUT_OF_RANGE),
        (-1, bytes(6), {}, DecodeErrorKind.ID_OUT_OF_RANGE),
        (50, b"", {"is_remote_frame": True}, DecodeErrorKind.REMOTE_FRAME),
        (0, b"", {"is_error_frame": True}, DecodeErrorKind.ERROR_FRAME),
        (71, bytes([3, 3, 4, 3, 3, 3]), {}, DecodeErrorKind.BAD_VALUE),
        (71, bytes([3, 3, 3, 3, 3, 8]), {}, DecodeErrorKind.BAD_VALUE),
        (71, bytes([255, 0, 0, 0, 0, 0]), {}, DecodeErrorKind.BAD_VALUE),
        (59, bytes([3, 3, 3, 3, 3, 4, 0, 0]), {}, DecodeErrorKind.BAD_VALUE),
        (85, bytes([2, 0, 0, 0, 0, 0]), {}, DecodeErrorKind.BAD_VALUE),
        (85, bytes(6), {}, DecodeErrorKind.BAD_VALUE),
        (58, bytes([0, 2, 0, 0, 0, 0, 0]), {}, DecodeErrorKind.BAD_VALUE),
        (50, None, {}, DecodeErrorKind.MALFORMED),
        (50, 6, {}, DecodeErrorKind.MALFORMED),
        (50, [1, 2, 3, 4, 5, 300], {}, DecodeErrorKind.MALFORMED),
    ],
)
def test_malformed_frames_rejected_with_reason(aid, data, kwargs, kind):
    err = codec.decode(aid, data, **kwargs)
    assert isinstance(err, DecodeError)
    assert err.kind is kind
    assert str(err)  # printable for logs


def test_bad_control_type_names_the_joint():
    err = codec.decode(71, bytes([3, 3, 3, 3, 4, 3]))
    assert isinstance(err, DecodeError) and "left_knee" in err.detail and "4" in err.detail


def test_joint_order_helpers():
    bus = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])  # r hip, r knee, r ankle, l hip, l knee, l ankle
    assert codec.bus_to_ours(bus).tolist() == [1.0, 2.0, 4.0, 5.0]
    assert codec.ours_to_bus([1.0, 2.0, 4.0, 5.0]).tolist() == [1.0, 2.0, 0.0, 4.0, 5.0, 0.0]
    assert codec.legs_to_ours((1, 2, 3), (4, 5, 6)).tolist() == [1.0, 2.0, 4.0, 5.0]
    assert codec.ours_to_legs([1, 2, 4, 5]) == ((1.0, 2.0, 0.0), (4.0, 5.0, 0.0))
    assert [codec.BUS_JOINTS[i] for i in codec.OUR_TO_BUS_INDEX] == list(codec.OUR_JOINTS)
    with pytest.raises(ValueError):
        codec.bus_to_ours([1.0] * 4)
    with pytest.raises(ValueError):
        codec.ours_to_bus([1.0] * 6)


# ============================================================================ transport


def test_open_bus_refuses_unknown_interface_naming_it():
    with pytest.raises(CanTransportError) as info:
        open_bus("kvaser", "0")
    assert info.value.interface == "kvaser" and info.value.channel == "0"
    assert "kvaser:0" in str(info.value) and "pcan" in str(info.value)


def test_open_bus_failure_names_interface_and_channel():
    # Not a rig host: no PCAN-Basic library / no such SocketCAN device here.
    with pytest.raises(CanTransportError) as info:
        open_bus("socketcan", "hapc_no_such_can9")
    assert "socketcan:hapc_no_such_can9" in str(info.value)


def test_open_virtual_bus_pair_talks():
    name = f"t-{uuid.uuid4().hex}"
    a, b = open_bus("virtual", name), open_bus("virtual", name)
    try:
        a.send(_msg(*codec.encode_comm_mode(CommMode.STATUS_16BIT)))
        got = b.recv(timeout=1.0)
        assert got is not None and got.arbitration_id == 85 and not got.is_extended_id
        assert a.recv(timeout=0.0) is None  # receive_own_messages=False
    finally:
        a.shutdown()
        b.shutdown()


# ============================================================================ client + emulator


def _msg(aid: int, data: bytes, extended: bool = False):
    import can

    return can.Message(arbitration_id=aid, data=data, is_extended_id=extended)


class FixedLegs:
    """Legs with a constant state; records the torques they were given."""

    def __init__(self, angles_deg, velocities_deg_s=(0, 0, 0, 0), torques=(0, 0, 0, 0)):
        self.state = LegsState(
            np.deg2rad(angles_deg), np.deg2rad(velocities_deg_s), np.asarray(torques, float),
            (True, False, False, True),
        )
        self.torques: list[np.ndarray] = []

    def step(self, torque_nm, dt_s):
        assert torque_nm.shape == (4,) and dt_s == pytest.approx(0.010)
        self.torques.append(np.array(torque_nm))
        return self.state


@pytest.fixture
def rig():
    """A fresh virtual channel with an emulator (DampedLegs) and a client; closed afterwards."""
    made = []

    def make(legs=None):
        name = f"h3-{uuid.uuid4().hex}"
        emu = ExoH3Emulator(name, legs=legs)
        bus = open_bus("virtual", name)
        made.append((emu, bus))
        return emu, ExoH3Link(bus)

    yield make
    for emu, bus in made:
        emu.close()
        bus.shutdown()
        assert emu.thread_error is None


def _poll_until(link: ExoH3Link, pred, timeout_s: float = 1.0) -> ExoReading | None:
    """Poll every ms until pred(reading) holds; return that reading (None on timeout)."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        r = link.poll()
        if r is not None and pred(r):
            return r
        time.sleep(0.001)
    return None


def _wait(pred, timeout_s: float = 1.0) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.001)
    return False


def test_configure_sets_mode_and_control_types(rig):
    emu, link = rig()
    assert emu.comm_mode is CommMode.STATUS_8BIT and emu.cycles_sent == 0  # silent until set
    link.configure()
    assert _wait(lambda: emu.control_types == (3, 3, 5, 3, 3, 5))
    assert emu.comm_mode is CommMode.STATUS_16BIT
    cmds = emu.commands
    assert [c.arbitration_id for c in cmds] == [85, 73, 71]
    assert cmds[0].values == (3,) and cmds[1].values == (0,) * 6
    assert all(c.error is None for c in cmds)
    assert cmds[0].time_s <= cmds[1].time_s <= cmds[2].time_s
    assert _poll_until(link, lambda r: r.cycle_index >= 1) is not None


def test_torques_commanded_reach_the_legs(rig):
    legs = FixedLegs([0, 0, 0, 0])
    emu, link = rig(legs)
    link.send_torques([20.0, 20.0, 20.0, 20.0])  # before configure: motors disabled
    assert emu.wait_cycles(0) and _wait(lambda: len(legs.torques) >= 3)
    assert np.all(legs.torques[-1] == 0.0)
    link.configure()
    sent = link.send_torques([10.2, -5.5, 3.4, 60.0])
    assert sent.tolist() == [10.0, -6.0, 3.0, 50.0]
    assert _wait(lambda: emu.applied_torque_nm.tolist() == [10.0, -6.0, 3.0, 50.0])
    assert _wait(lambda: legs.torques[-1].tolist() == [10.0, -6.0, 3.0, 50.0])
    assert emu.torque_setpoint_nm == (10, -6, 0, 3, 50, 0)  # ankles 0 on the wire
    assert emu.commands[-1].values == (10, -6, 0, 3, 50, 0)
    # the measured motor torque comes back in the status
    r = _poll_until(link, lambda r: r.motor_torques_nm.tolist() == [10.0, -6.0, 3.0, 50.0])
    assert r is not None


def test_send_torques_refuses_nan_and_sends_nothing(rig):
    emu, link = rig()
    link.configure()
    assert _wait(lambda: len(emu.commands) == 3)
    with pytest.raises(ValueError):
        link.send_torques([0.0, math.nan, 0.0, 0.0])
    with pytest.raises(ValueError):
        link.send_torques([0.0, 0.0, 0.0])
    time.sleep(0.02)
    assert len(emu.commands) == 3


def test_readings_every_10_ms_in_si(rig):
    legs = FixedLegs([12.3, -4.5, 30.0, 60.0], [20.0, -20.0, 0.0, 90.0], [1.5, -2.5, 0.0, 7.0])
    emu, link = rig(legs)
    link.configure()
    first = _poll_until(link, lambda r: True)
    assert first is not None
    times, last_index = [], first.cycle_index
    t_end = time.monotonic() + 0.3
    while time.monotonic() < t_end:
        r = link.poll()
        if r is not None and r.cycle_index != last_index:
            times.append(r.received_at)
            last_index = r.cycle_index
            assert r.decode_errors == ()
        time.sleep(0.001)
    # 30 expected; this shared machine stalls now and then (up to ~200 ms, see the README),
    # so the cadence is judged by the median interval, and the count only bounded loosely
    assert 10 <= len(times) <= 35
    assert 0.007 <= float(np.median(np.diff(times))) <= 0.013
    assert r.angles_rad == pytest.approx(np.deg2rad([12.3, -4.5, 30.0, 60.0]), abs=1e-12)
    assert r.velocities_rad_s == pytest.approx(np.deg2rad([20.0, -20.0, 0.0, 90.0]), abs=1e-12)
    assert r.joint_torques_nm == pytest.approx([1.5, -2.5, 0.0, 7.0])
    assert r.foot_switches == (True, False, False, True)
    assert r.battery_v == pytest.approx(24.0)
    assert r.control_types == (3, 3, 5, 3, 3, 5)
    assert r.error_flags == 0
    deadline = time.monotonic() + 1.0  # fresh again within a cycle or two of a machine stall
    while link.is_stale(time.monotonic()) and time.monotonic() < deadline:
        link.poll()
        time.sleep(0.001)
    assert not link.is_stale(time.monotonic())


def test_emulator_clamps_reported_angles_to_h3_ranges(rig):
    emu, link = rig(FixedLegs([120.0, -10.0, -40.0, 110.0]))
    link.configure()
    r = _poll_until(link, lambda r: True)
    assert r is not None
    assert r.angles_rad == pytest.approx(np.deg2rad([105.0, -5.0, -30.0, 105.0]), abs=1e-12)
    assert r.error_flags & ExoErrorFlags.ANGLE_LIMIT


def test_emulator_clamps_setpoint_to_50(rig):
    legs = FixedLegs([0, 0, 0, 0])
    emu, link = rig(legs)
    link.configure()
    link.bus.send(_msg(73, struct.pack("<6b", 100, -128, 0, 51, -51, 0)))  # raw, past the clamp
    assert _wait(lambda: legs.torques[-1].tolist() == [50.0, -50.0, 50.0, -50.0])
    r = _poll_until(link, lambda r: bool(r.error_flags & ExoErrorFlags.TORQUE_LIMIT))
    assert r is not None


def test_damped_legs_move_under_torque(rig):
    emu, link = rig()  # DampedLegs default
    link.configure()
    link.send_torques([5.0, 5.0, -5.0, 0.0])
    r = _poll_until(link, lambda r: r.cycle_index >= 60, timeout_s=2.0)
    assert r is not None
    # steady state q = τ/k = 5/20 rad on the flexed joints, −5/20 on the left hip
    assert r.angles_rad == pytest.approx([0.25, 0.25, -0.25, 0.0], abs=0.03)
    assert r.joint_torques_nm.tolist() == [5.0, 5.0, -5.0, 0.0]


def test_silence_makes_link_stale_within_30_to_40_ms(rig):
    emu, link = rig()
    link.configure()
    assert _poll_until(link, lambda r: r.cycle_index >= 5) is not None
    assert not link.is_stale(time.monotonic())
    t_silence = time.monotonic()
    emu.silence()
    while not link.is_stale(time.monotonic()):
        link.poll()
        time.sleep(0.0005)
        assert time.monotonic() - t_silence < 0.2
    t_stale = time.monotonic()
    since_last_cycle = t_stale - link.latest.received_at
    assert 0.030 <= since_last_cycle <= 0.040
    assert t_stale - t_silence <= 0.040
    emu.resume()
    assert _poll_until(link, lambda r: not link.is_stale(time.monotonic())) is not None


def test_late_last_frame_makes_link_stale(rig):
    emu, link = rig()
    link.configure()
    assert _poll_until(link, lambda r: r.cycle_index >= 3) is not None
    emu.delay_last_frame(0.045)  # frames 50–58 keep coming; 59 is 45 ms late
    assert _wait(lambda: (link.poll(), link.is_stale(time.monotonic()))[1], timeout_s=0.5)
    emu.resume()
    assert _wait(lambda: (link.poll(), not link.is_stale(time.monotonic()))[1], timeout_s=0.5)


def test_safe_stop_holds_motors_and_legs_get_zero(rig):
    legs = FixedLegs([0, 0, 0, 0])
    emu, link = rig(legs)
    link.configure()
    link.send_torques([10.0, 10.0, 10.0, 10.0])
    assert _wait(lambda: legs.torques and legs.torques[-1].tolist() == [10.0] * 4)
    report = link.safe_stop()
    assert report.ok and report.error is None
    assert _wait(lambda: emu.control_types == (ControlType.MOTOR_STOPPED,) * 6)
    assert _wait(lambda: legs.torques[-1].tolist() == [0.0] * 4)
    link.send_torques([10.0, 10.0, 10.0, 10.0])  # a stray command does not re-enable torque
    assert emu.wait_cycles(3)
    assert legs.torques[-1].tolist() == [0.0] * 4
    r = _poll_until(link, lambda r: r.control_types == (5,) * 6)
    assert r is not None


def test_safe_stop_on_dead_bus_reports_and_does_not_raise(rig):
    emu, link = rig()
    link.bus.shutdown()
    report = link.safe_stop()
    assert not report.ok and not report.control_type_sent and not report.zero_torque_sent
    assert report.error and "71" in report.error
    with pytest.raises(CanTransportError):
        link.send_torques([0.0] * 4)
    link.poll()  # a dead bus is reported, not raised
    assert link.decode_error_count >= 1


def test_corrupt_frame_reported_and_client_continues(rig):
    emu, link = rig()
    link.configure()
    r0 = _poll_until(link, lambda r: r.cycle_index >= 2)
    assert r0 is not None
    emu.corrupt_next_frames(1, arbitration_id=50)
    errors, incomplete = [], 0

    def collect(r: ExoReading) -> bool:
        nonlocal incomplete
        errors.extend(r.decode_errors)
        incomplete += r.incomplete_cycles
        return r.cycle_index >= r0.cycle_index + 5 and bool(errors)

    r = _poll_until(link, collect)
    assert r is not None
    assert [(e.arbitration_id, e.kind) for e in errors] == [(50, DecodeErrorKind.WRONG_LENGTH)]
    assert incomplete == 1 and link.incomplete_cycle_count == 1 and link.decode_error_count == 1
    assert not link.is_stale(time.monotonic())


def test_client_reports_foreign_frames_and_keeps_cycles(rig):
    emu, link = rig()
    link.configure()
    assert _poll_until(link, lambda r: True) is not None
    intruder = open_bus("virtual", link.bus.channel_info.split()[-1])
    try:
        intruder.send(_msg(50, bytes(6), extended=True))
        intruder.send(_msg(0x123, bytes(2)))
        seen: list[DecodeError] = []
        r = _poll_until(link, lambda r: bool(seen.extend(r.decode_errors)) or len(seen) >= 2)
        assert r is not None
        assert {e.kind for e in seen} == {DecodeErrorKind.EXTENDED_ID, DecodeErrorKind.UNKNOWN_ID}
    finally:
        intruder.shutdown()
    idx = link.cycles_received
    assert _poll_until(link, lambda r: r.cycle_index >= idx + 2) is not None


def test_emulator_records_malformed_commands(rig):
    emu, link = rig()
    link.bus.send(_msg(71, bytes([3, 3, 4, 3, 3, 3])))
    link.bus.send(_msg(73, bytes(3)))
    assert _wait(lambda: len(emu.commands) == 2)
    kinds = [c.error.kind for c in emu.commands if c.error]
    assert kinds == [DecodeErrorKind.BAD_VALUE, DecodeErrorKind.WRONG_LENGTH]
    assert emu.control_types == (ControlType.MOTOR_DISABLED,) * 6


def test_emulator_close_is_clean_and_idempotent():
    name = f"h3-{uuid.uuid4().hex}"
    emu = ExoH3Emulator(name, legs=DampedLegs())
    assert emu.wait_cycles(0)
    emu.close()
    emu.close()
    assert not emu._thread.is_alive() and emu.thread_error is None


def test_hot_path_cost(rig):
    """poll (one full cycle queued) + send_torques stays far below the 10 ms tick."""
    emu, link = rig()
    emu.close()  # we feed the client by hand for a deterministic measurement
    feeder = open_bus("virtual", link.bus.channel_info.split()[-1])
    frames = [
        _msg(*codec.encode_leg_triple(q, s, (0.1, 0.2, 0.0)))
        for q, s in itertools.product(Quantity, Side)
    ]
    frames.append(_msg(*codec.encode_foot_switches(True, True, False, False, 24.0)))
    frames.append(_msg(*codec.encode_exo_state((3, 3, 5, 3, 3, 5))))
    try:
        n, cost = 300, 0.0
        for _ in range(n):
            for f in frames:
                feeder.send(f)
            t0 = time.perf_counter()
            r = link.poll()
            link.send_torques([1.2, -3.4, 5.6, -7.8])
            cost += time.perf_counter() - t0
            while feeder.recv(timeout=0.0) is not None:
                pass
        assert r is not None and r.cycle_index == n
        per_tick = cost / n
        print(f"\nExo-H3 hot path: poll(10 frames) + send_torques = {per_tick * 1e6:.0f} µs")
        assert per_tick < 0.002
    finally:
        feeder.shutdown()
