"""The Dynamixel gripper driver against a byte-exact Protocol 2.0 peer on a pty, through the real dynamixel-sdk."""

from __future__ import annotations

import random
import threading

import dynamixel_sdk as dxl
import pytest

from suregrip.devices.dynamixel import DynamixelServo
from suregrip.devices.dynamixel_bus import DEG_PER_PULSE, DynamixelBus
from suregrip.devices.interfaces import DeviceError, Servo
from suregrip.sim.peers.dynamixel import DynamixelPeer
from suregrip.sim.peers.dynamixel_packets import (
    PING,
    READ,
    SYNC_READ,
    WRITE,
    Packet,
    crc16,
    decode_packets,
    encode_packet,
    status_packet,
    stuff,
    unstuff,
)
from tests.waiting import GENEROUS_S, wait_until

SDK = dxl.PacketHandler(2.0)
#: reply window for exchanges that must succeed: a loaded two-core runner can stall the peer thread for
#: a few hundred ms, and the SDK's own window is 36 ms. Tests that expect silence use the default 0.1 s.
LENIENT_S = 1.0

#: hardware.md B1, the e-manual's byte-exact examples, with how the peer's codec builds each one
B1_EXAMPLES = {
    "ping id 1": ("FF FF FD 00 01 03 00 01 19 4E", lambda: encode_packet(1, PING)),
    "ping reply XM430-W210 fw 38": ("FF FF FD 00 01 07 00 55 00 06 04 26 65 5D",
                                    lambda: status_packet(1, 0, (1030).to_bytes(2, "little") + bytes([38]))),
    "ping broadcast": ("FF FF FD 00 FE 03 00 01 31 42", lambda: encode_packet(0xFE, PING)),
    "read present position": ("FF FF FD 00 01 07 00 02 84 00 04 00 1D 15",
                              lambda: encode_packet(1, READ, bytes([132, 0, 4, 0]))),
    "read reply 166": ("FF FF FD 00 01 08 00 55 00 A6 00 00 00 8C C0",
                       lambda: status_packet(1, 0, (166).to_bytes(4, "little"))),
    "write goal position 512": ("FF FF FD 00 01 09 00 03 74 00 00 02 00 00 CA 89",
                                lambda: encode_packet(1, WRITE, bytes([116, 0]) + (512).to_bytes(4, "little"))),
    "write ack": ("FF FF FD 00 01 04 00 55 00 A1 0C", lambda: status_packet(1)),
    "sync read ids 1,2": ("FF FF FD 00 FE 09 00 82 84 00 04 00 01 02 CE FA",
                          lambda: encode_packet(0xFE, SYNC_READ, bytes([132, 0, 4, 0, 1, 2]))),
}


@pytest.fixture
def peer():
    with DynamixelPeer({1: "XL330-M288", 2: "XM430-W350"}) as p:
        yield p


@pytest.fixture
def bus(peer):
    b = DynamixelBus(peer.port, 57600, reply_timeout_s=LENIENT_S)
    yield b
    b.close()


@pytest.fixture
def servo(peer):
    s = DynamixelServo(port=peer.port, reply_timeout_s=LENIENT_S)
    yield s
    s.close()


def sent_tail(peer: DynamixelPeer, n: int) -> bytes:
    return bytes(peer.received[-n:])


# ---------------------------------------------------------------------------------------------- (1) codec

@pytest.mark.parametrize("name", list(B1_EXAMPLES))
def test_codec_matches_emanual_examples(name):
    expected = bytes.fromhex(B1_EXAMPLES[name][0])
    built = B1_EXAMPLES[name][1]()
    assert built == expected
    assert crc16(expected[:-2]) == SDK.updateCRC(0, list(expected), len(expected) - 2) \
        == int.from_bytes(expected[-2:], "little")
    (packet,) = decode_packets(bytearray(expected))
    assert packet == Packet(expected[4], expected[7], expected[8:-2], True)


def test_crc_is_crc16_buypass_and_agrees_with_sdk_table():
    assert crc16(b"123456789") == 0xFEE8
    rng = random.Random(7)
    for _ in range(50):
        data = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 80)))
        assert crc16(data) == SDK.updateCRC(0, list(data), len(data))


def test_stuffing_round_trips_and_counts_in_the_length():
    params = bytes([112, 0, 0xFF, 0xFF, 0xFD, 0x00])     # profile velocity 0x00FDFFFF: FF FF FD in the data
    packet = encode_packet(1, WRITE, params)
    assert packet == bytes.fromhex("FF FF FD 00 01 0A 00 03 70 00 FF FF FD FD 00") + packet[-2:]
    assert int.from_bytes(packet[-2:], "little") == SDK.updateCRC(0, list(packet), len(packet) - 2)
    (decoded,) = decode_packets(bytearray(packet))
    assert decoded.params == params and decoded.crc_ok
    unstuffed = list(packet[:5]) + [9, 0, WRITE, *params, 0, 0]
    assert bytes(SDK.addStuffing(unstuffed))[:-2] == packet[:-2]      # the SDK's own stuffer agrees
    tricky = b"\xff\xff\xfd\xfd\xff\xff\xfd"                # already looks stuffed: must survive unchanged
    assert unstuff(stuff(tricky)) == tricky
    assert stuff(tricky) == b"\xff\xff\xfd\xfd\xfd\xff\xff\xfd\xfd"


def test_decoder_resyncs_on_junk_keeps_partial_tail_and_flags_bad_crc():
    good = encode_packet(1, PING)
    bad = bytearray(encode_packet(2, PING))
    bad[-1] ^= 0x55
    buffer = bytearray(b"\x00\xff\x13" + good + bytes(bad) + good[:5])
    packets = decode_packets(buffer)
    assert [(p.id, p.crc_ok) for p in packets] == [(1, True), (2, False)]
    assert bytes(buffer) == good[:5]
    buffer += good[5:]
    assert [p.id for p in decode_packets(buffer)] == [1] and not buffer


# ---------------------------------------------------------------------------------------------- (2) SDK on the pty

def test_ping_both_ids_with_firmware(bus):
    assert bus.ping(1) == (1200, 38)
    assert bus.ping(2) == (1020, 38)


def test_read_and_write_send_the_emanual_bytes(peer, bus):
    bus.write(1, 116, 4, 512)
    assert sent_tail(peer, 16) == bytes.fromhex(B1_EXAMPLES["write goal position 512"][0])
    assert peer.value(1, 116, 4) == 512
    assert bus.read(1, 116, 4) == 512
    peer.poke(1, 132, 4, 166)                   # torque is off: the motor model leaves it there
    assert bus.read(1, 132, 4, signed=True) == 166
    assert sent_tail(peer, 14) == bytes.fromhex(B1_EXAMPLES["read present position"][0])


def test_header_like_data_through_the_sdk(peer, bus):
    value = 0x00FDFFFF                          # bytes FF FF FD 00
    bus.write(1, 112, 4, value)
    params = bytes([112, 0]) + value.to_bytes(4, "little")
    stuffed = encode_packet(1, WRITE, params)
    head = bytes.fromhex("FF FF FD 00 01 09 00 03") + params
    unstuffed = head + crc16(head).to_bytes(2, "little")
    # dynamixel-sdk 4.1.0's txPacket drops addStuffing's result, so the wire packet is not stuffed; a servo
    # (and the peer) finds nothing to strip and reads the value right. Either form is valid here.
    assert peer.log[-1].params == params and peer.log[-1].crc_ok
    assert bytes(peer.received[-len(unstuffed):]) == unstuffed or sent_tail(peer, len(stuffed)) == stuffed
    assert peer.value(1, 112, 4) == value
    assert bus.read(1, 112, 4) == value         # the peer stuffs its status packet; the SDK strips it


def test_signed_values_and_sync_read_over_two_ids(peer, bus):
    peer.poke(1, 132, 4, -1234)
    peer.poke(1, 126, 2, -56)
    peer.poke(2, 132, 4, 70000)
    assert bus.read(1, 132, 4) == 2**32 - 1234            # what the SDK hands back: unsigned
    assert bus.read(1, 132, 4, signed=True) == -1234
    assert bus.read(1, 126, 2, signed=True) == -56
    assert bus.sync_read([1, 2], 132, 4, signed=True) == {1: -1234, 2: 70000}
    assert sent_tail(peer, 16) == bytes.fromhex(B1_EXAMPLES["sync read ids 1,2"][0])


def test_sync_write_and_bulk_read(peer, bus):
    bus.sync_write(116, 4, {1: 1000, 2: 3000})
    bus.sync_write(104, 4, {1: -5, 2: 7})       # goal velocity, signed
    wait_until(lambda: peer.value(2, 104, 4, signed=True) == 7, "the broadcast sync write to land")   # no reply
    assert (peer.value(1, 116, 4), peer.value(2, 116, 4)) == (1000, 3000)
    assert peer.value(1, 104, 4, signed=True) == -5
    assert bus.bulk_read({1: (116, 4), 2: (0, 2)}) == {1: (1000).to_bytes(4, "little"), 2: (1020).to_bytes(2, "little")}
    assert peer.log[-1].instruction == 0x92 and peer.log[-1].params == bytes([1, 116, 0, 4, 0, 2, 0, 0, 2, 0])


def test_broadcast_scan_finds_every_id(bus):
    assert bus.scan() == {1: (1200, 38), 2: (1020, 38)}


def test_gripper_setup_sequence(peer, servo):
    assert isinstance(servo, Servo)
    assert servo.identify() == f"Dynamixel XL330-M288 id 1 fw 38 on {peer.port} (suregrip-peer)"
    assert peer.writes(1) == [(1, 64, b"\x00"), (1, 11, b"\x05"), (1, 102, (300).to_bytes(2, "little")),
                              (1, 64, b"\x01")]
    mode_write = encode_packet(1, WRITE, bytes([11, 0, 5]))
    assert mode_write in bytes(peer.received)
    assert (peer.value(1, 11, 1), peer.value(1, 102, 2), peer.value(1, 64, 1)) == (5, 300, 1)


def test_open_moves_at_a_finite_speed_and_waits(peer):
    """open() returns only once the servo has stopped at open_position: while it is on its way, it waits."""
    servo = DynamixelServo(port=peer.port, reply_timeout_s=LENIENT_S, move_timeout_s=GENEROUS_S)
    try:
        peer.poke(1, 132, 4, 3072)              # 1024 pulses from open
        peer.speed_pulses_s = 10.0              # ... 100 s at this speed: open() cannot be done before we say
        since = len(peer.log)
        failed: list[BaseException] = []

        def do_open() -> None:
            try:
                servo.open()
            except BaseException as exc:        # noqa: BLE001 - handed to the test thread
                failed.append(exc)

        opener = threading.Thread(target=do_open)
        opener.start()
        polls = lambda: sum(p.instruction == READ for p in peer.log[since:])  # noqa: E731
        wait_until(lambda: peer.value(1, 132, 4) <= 3072 - 5 and polls() >= 3, "the servo to be on its way")
        assert opener.is_alive() and peer.value(1, 122, 1) == 1      # moving, and open() still waits
        peer.speed_pulses_s = 5120.0
        opener.join(GENEROUS_S)
        assert not opener.is_alive() and not failed, failed
        assert servo.position_deg() == pytest.approx(2048 * DEG_PER_PULSE) == pytest.approx(180.0)
        assert peer.value(1, 122, 1) == 0
    finally:
        servo.close()


def test_close_grip_stalls_on_the_hold_and_detects_it_by_current(peer, servo):
    servo.open()
    peer.obstacle_position[1] = 2600
    assert servo.close_grip() is True
    assert servo.position_deg() == pytest.approx(2600 * DEG_PER_PULSE)
    assert servo.current_mA() >= 150 and servo.gripped()
    wait_until(lambda: servo.current_mA() == 300.0, "the stall current to rise to the goal current")
    assert peer.value(1, 122, 1) == 0
    servo.open()
    assert not servo.gripped()


def test_close_grip_without_a_hold_returns_false(peer, servo):
    servo.open()
    assert servo.close_grip() is False
    assert servo.position_deg() == pytest.approx(270.0)
    assert servo.current_mA() == 0.0 and not servo.gripped()


def test_negative_position_and_current_closing_downwards(peer):
    peer.obstacle_position[1] = -200            # mirrored gripper: closing is towards smaller positions
    servo = DynamixelServo(port=peer.port, open_position=200, close_position=-400, reply_timeout_s=LENIENT_S)
    try:
        servo.open()
        assert servo.close_grip() is True
        wait_until(lambda: servo.current_mA() == -300.0, "the stall current to reach -300 mA")
        assert servo.position_deg() == pytest.approx(-200 * DEG_PER_PULSE)
        assert servo.bus.read(1, 126, 2) == 2**16 - 300 and servo.bus.read(1, 126, 2, signed=True) == -300
    finally:
        servo.close()


def test_xm430_current_unit_is_2_69_mA_and_two_servos_share_a_bus(peer, servo):
    xm = DynamixelServo(port=peer.port, id=2, bus=servo.bus)
    assert xm.identify() == f"Dynamixel XM430-W350 id 2 fw 38 on {peer.port} (suregrip-peer)"
    assert peer.value(2, 102, 2) == round(300 / 2.69) == 112
    peer.obstacle_position[2] = 2500
    assert xm.close_grip() is True
    wait_until(lambda: xm.current_mA() == pytest.approx(112 * 2.69), "the XM430's stall current")
    assert xm.position_deg() == pytest.approx(2500 * DEG_PER_PULSE)
    xm.close()                                  # a shared bus stays open
    assert servo.position_deg() == pytest.approx(180.0)


def test_settings_the_servo_cannot_honour_are_refused(peer):
    with pytest.raises(DeviceError, match="Current Limit"):
        DynamixelServo(port=peer.port, grip_current_mA=2000.0, reply_timeout_s=LENIENT_S)   # XL330: 1750 mA
    with pytest.raises(DeviceError, match="grip_detect_mA"):
        DynamixelServo(port=peer.port, grip_current_mA=100.0, grip_detect_mA=150.0)
    peer.poke(1, 0, 2, 1234)
    with pytest.raises(DeviceError, match="model number 1234 is not a supported"):
        DynamixelServo(port=peer.port, reply_timeout_s=LENIENT_S)


# ---------------------------------------------------------------------------------------------- (3) faults

def test_unknown_and_muted_ids_give_no_reply(peer):
    bus = DynamixelBus(peer.port)               # the driver's default reply window
    with pytest.raises(DeviceError, match="no reply") as err:
        bus.ping(7)
    assert "dynamixel id 7" in str(err.value) and peer.port in str(err.value)
    peer.mute_ids = {2}
    with pytest.raises(DeviceError, match="dynamixel id 2 .*no reply"):
        bus.read(2, 132, 4)
    with pytest.raises(DeviceError, match="dynamixel id 2 .*no reply"):
        bus.sync_read([1, 2], 132, 4)
    with pytest.raises(DeviceError, match=f"dynamixel id 2 on {peer.port}: no reply"):
        DynamixelServo(port=peer.port, id=2)
    bus.close()


def test_corrupt_reply_is_reported_and_the_next_call_works(peer, servo):
    peer.corrupt_replies = 1
    with pytest.raises(DeviceError, match="corrupt packet") as err:
        servo.position_deg()
    assert "dynamixel id 1" in str(err.value)
    assert servo.position_deg() == pytest.approx(180.0)


def test_eeprom_write_with_torque_on_is_an_access_error(peer, servo):
    with pytest.raises(DeviceError, match="access error") as err:
        servo.bus.write(1, 11, 1, 3)
    assert "Writing or Reading is not available" in str(err.value)
    assert peer.value(1, 11, 1) == 5
    servo.bus.write(1, 64, 1, 0)
    servo.bus.write(1, 11, 1, 3)
    assert peer.value(1, 11, 1) == 3


def test_close_grip_that_never_gets_there_times_out(peer):
    servo = DynamixelServo(port=peer.port, move_timeout_s=0.3, reply_timeout_s=LENIENT_S)
    try:
        peer.speed_pulses_s = 0.0               # jammed: it draws only the free-running current
        with pytest.raises(DeviceError, match="close_grip timed out"):
            servo.close_grip()
    finally:
        servo.close()


def test_unplug_mid_move_then_the_same_driver_works_after_replug(peer):
    servo = DynamixelServo(port=peer.port, reply_timeout_s=LENIENT_S, move_timeout_s=GENEROUS_S)
    try:
        servo.open()
        peer.speed_pulses_s = 10.0              # 100 s to close: still moving when the cable comes out

        def pull_the_cable_once_moving() -> None:
            wait_until(lambda: peer.value(1, 122, 1) == 1, "the servo to move")
            peer.link.unplug()

        unplug = threading.Thread(target=pull_the_cable_once_moving)
        unplug.start()
        with pytest.raises(DeviceError, match="disconnected") as err:
            servo.close_grip()
        unplug.join()
        assert "dynamixel id 1" in str(err.value) and peer.port in str(err.value)
        with pytest.raises(DeviceError, match=peer.port):
            servo.position_deg()                # still unplugged
        peer.speed_pulses_s = 5120.0
        peer.link.replug()
        assert servo.close_grip() is False      # the servo kept its power and its goal while the cable was out
        assert servo.position_deg() == pytest.approx(270.0)
        assert [w for w in peer.writes(1) if w[1] == 11] == [(1, 11, b"\x05")]     # no needless re-setup
    finally:
        servo.close()
