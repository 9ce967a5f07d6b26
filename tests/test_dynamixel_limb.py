"""The Dynamixel limb against a byte-exact Protocol 2.0 peer with three ids on one bus, through the real SDK."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from suregrip.devices.dynamixel import DynamixelServo
from suregrip.devices.dynamixel_bus import DEG_PER_PULSE
from suregrip.devices.dynamixel_limb import DynamixelLimb
from suregrip.devices.interfaces import DeviceError, Limb
from suregrip.errors import InputError
from suregrip.gripstate.evaluation import evaluate_trial
from suregrip.gripstate.kinematics import DHChain
from suregrip.protocol.loading import load_rig
from suregrip.runner.bench import build_device
from suregrip.sim.peers.dynamixel import (
    ADDR_GOAL_POSITION,
    ADDR_MAX_POSITION,
    ADDR_MIN_POSITION,
    ADDR_OPERATING_MODE,
    ADDR_TORQUE,
    DynamixelPeer,
)
from suregrip.sim.peers.dynamixel_packets import SYNC_READ, SYNC_WRITE
from tests.waiting import wait_until

REPO = Path(__file__).resolve().parents[1]
RIG = REPO / "rigs" / "bench-limb.yaml"
LENIENT_S = 1.0          # reply window for exchanges that must succeed (see test_servo_dynamixel.py)
IDS = [2, 3, 4]
#: the leg of rigs/bench-limb.yaml; at the peer's power-on 2048 pulses it stands at q = (0°, +30°, -90°)
LIMB = dict(ids=IDS, dh=[{"a_mm": 40.0, "alpha_deg": 90.0}, {"a_mm": 120.0, "alpha_deg": 0.0},
                         {"a_mm": 140.0, "alpha_deg": 0.0}],
            zero_position=[2048, 1707, 3072], direction=[1, 1, 1],
            limits_deg=[[-60.0, 60.0], [-20.0, 90.0], [-150.0, -20.0]], damping=0.05)
MOVE_MM = np.array([0.0, 20.0, 0.0])       # up the wall: mostly hip yaw (joint 1, id 2) at this pose
DURATION_S, RATE_HZ = 1.0, 30.0
CHAIN = DHChain(LIMB["dh"], LIMB["limits_deg"])


@pytest.fixture
def peer():
    with DynamixelPeer({i: "XM430-W350" for i in IDS}) as p:
        yield p


def make_limb(peer: DynamixelPeer, **kw) -> DynamixelLimb:
    return DynamixelLimb(peer.port, **(LIMB | {"reply_timeout_s": LENIENT_S} | kw))


@pytest.fixture
def limb(peer):
    device = make_limb(peer)
    yield device
    device.close()


def instructions(peer: DynamixelPeer, since: int) -> Counter:
    return Counter(p.instruction for p in peer.log[since:] if p.crc_ok)


def steady_r(samples) -> np.ndarray:
    t = np.array([s.t_s for s in samples])
    series = evaluate_trial(t, np.array([s.commanded_mm for s in samples]), np.array([s.odometry_mm for s in samples]),
                            np.array([s.odometry_var_mm2 for s in samples]), baseline_s=0.2, window=10)
    r = series.R[t <= DURATION_S]              # while the command moves
    return r[np.isfinite(r)], series


def test_connect_sets_position_mode_limits_and_torque(peer, limb):
    assert isinstance(limb, Limb)
    for k, dxl_id in enumerate(IDS):
        assert peer.value(dxl_id, ADDR_OPERATING_MODE, 1) == 3
        assert peer.value(dxl_id, ADDR_TORQUE, 1) == 1
        lo, hi = (LIMB["zero_position"][k] + np.array(LIMB["limits_deg"][k]) / DEG_PER_PULSE)
        assert peer.value(dxl_id, ADDR_MIN_POSITION, 4) == np.floor(lo)
        assert peer.value(dxl_id, ADDR_MAX_POSITION, 4) == np.ceil(hi)
    ident = limb.identify()
    assert "id 2 XM430-W350" in ident and "id 4" in ident and peer.port in ident
    # FK at the start: x = 40 + 120 cos30° + 140 cos60°, z = 120 sin30° − 140 sin60°, to a pulse
    q = limb.joint_angles_deg()
    np.testing.assert_allclose(q, [0.0, 30.0, -90.0], atol=DEG_PER_PULSE)
    np.testing.assert_allclose(limb.pose_mm(), [40 + 60 * np.sqrt(3) + 70, 0, 60 - 70 * np.sqrt(3)], atol=0.5)
    # a second connect finds the limb set up: no torque-off, no EEPROM writes
    n = len(peer.writes())
    again = make_limb(peer)
    assert peer.writes()[n:] == []
    again.close()


def test_straight_move_follows_the_line_one_sync_write_and_read_per_sample(peer, limb):
    since = len(peer.log)
    samples = list(limb.move_straight(MOVE_MM, DURATION_S, RATE_HZ))
    sent = instructions(peer, since)
    assert len(samples) == 31
    # one Sync Write (goals) and one Sync Read (present positions) per sample, plus the read of the start
    assert sent == {SYNC_WRITE: len(samples), SYNC_READ: len(samples) + 1}
    writes = [p for p in peer.log[since:] if p.instruction == SYNC_WRITE]
    assert writes[0].params[:4] == bytes([ADDR_GOAL_POSITION, 0, 4, 0])
    assert [writes[0].params[4 + 5 * k] for k in range(3)] == IDS
    # paced on the sample grid: the k-th sample never before k periods (a late one is not made up by bunching
    # is the driver's business; how late they come is the machine's)
    t = np.array([s.t_s for s in samples])
    assert np.all(t >= np.arange(len(t)) / RATE_HZ - 1e-9) and np.all(np.diff(t) > 0)
    cmd = np.array([s.commanded_mm for s in samples])
    odo = np.array([s.odometry_mm for s in samples])
    # commanded: the straight line, to the encoder resolution (half a pulse per joint through the Jacobian)
    quant_mm = 0.5 * np.deg2rad(DEG_PER_PULSE) * np.abs(CHAIN.position_jacobian([0, 30, -90])).sum(axis=1).max()
    along = cmd @ MOVE_MM / np.linalg.norm(MOVE_MM)
    off_line = np.linalg.norm(cmd - np.outer(along, MOVE_MM / np.linalg.norm(MOVE_MM)), axis=1)
    assert off_line.max() < 2 * quant_mm
    np.testing.assert_allclose(cmd[-1], MOVE_MM, atol=2 * quant_mm)
    # measured: the peer turns a joint at 5120 pulses/s, the largest goal step of a sample is a few pulses
    # (< 1 ms of motion against a 33 ms period), so each reading is at most one sample's step behind its
    # command: |odometry_i - commanded_i| <= |commanded_i - commanded_(i-1)|. A loaded runner may stall the
    # peer thread now and then: allow that on a few samples, never more than three steps.
    step_mm = np.r_[0.0, np.linalg.norm(np.diff(cmd, axis=0), axis=1)]
    lag = np.linalg.norm(odo - cmd, axis=1)
    within = lag <= step_mm + 0.05
    assert within.mean() >= 0.9, np.round(lag, 3)
    assert lag.max() <= 3 * step_mm.max() + 0.05
    r, _ = steady_r(samples)
    assert np.median(r) < 0.15                    # free: the velocities agree
    assert samples[0].odometry_var_mm2 == pytest.approx(0.0065, rel=0.2)   # 1/12 pulse² through J
    # at rest after the move the limb is where it was sent
    np.testing.assert_allclose(limb.pose_mm() - CHAIN.position_mm(np.array([0, 30, -90.0])), cmd[-1], atol=0.5)


def test_an_obstacle_on_a_joint_is_the_caught_signature(peer, limb):
    peer.obstacle_position[2] = 2048 + 3          # hip yaw stalls 0.26° into the move, as on a hooked gripper
    since = len(peer.log)
    samples = list(limb.move_straight(MOVE_MM, DURATION_S, RATE_HZ))
    cmd = np.array([s.commanded_mm for s in samples])
    odo = np.array([s.odometry_mm for s in samples])
    assert np.linalg.norm(cmd[-1]) == pytest.approx(20.0, abs=0.5)
    assert odo[-1, 1] < 2.0 and np.linalg.norm(odo[-1]) < 3.0      # stopped short: ~1 mm along y of the 20
    r, series = steady_r(samples)
    assert np.median(r) > 0.9 and series.W_max > 0.89           # R near 1: the paper's successful-grasp W
    # the stalled joint is re-commanded to where it stands (one more Sync Write, which gets no reply: wait
    # for the peer to apply it), so it does not leap when the hold lets go
    wait_until(lambda: peer.value(2, ADDR_GOAL_POSITION, 4, signed=True) == 2051, "the re-command to land")
    assert instructions(peer, since)[SYNC_WRITE] == len(samples) + 1


def test_a_silent_joint_is_named(peer):
    limb = make_limb(peer, reply_timeout_s=0.1)
    peer.mute_ids.add(3)
    with pytest.raises(DeviceError) as err:
        list(limb.move_straight(MOVE_MM, DURATION_S, RATE_HZ))
    assert "joint 2 (dynamixel id 3)" in str(err.value) and peer.port in str(err.value)
    assert "no reply" in err.value.cause
    limb.close()
    with pytest.raises(DeviceError, match=r"joint 2 \(dynamixel id 3\).*no reply"):
        make_limb(peer, reply_timeout_s=0.1)         # connecting pings every id


def test_a_move_it_cannot_track_is_refused_before_anything_moves(peer, limb):
    since = len(peer.log)
    with pytest.raises(DeviceError, match="cannot move .* straight line"):
        next(limb.move_straight(np.array([0.0, 0.0, 400.0]), DURATION_S, RATE_HZ))
    assert SYNC_WRITE not in instructions(peer, since)


def test_a_joint_outside_its_limits_is_a_fault(peer):
    with pytest.raises(DeviceError, match=r"joint 3 \(dynamixel id 4\).*outside limits_deg"):
        make_limb(peer, zero_position=[2048, 1707, 2048])    # q3 = 0°, limits [-150, -20]


def rig_text(port: str, **replace: str) -> str:
    text = RIG.read_text().replace("/tmp/suregrip/dynamixel ", f"{port} ")
    text = text.replace("gripper: psg10.yaml", f"gripper: {REPO / 'rigs' / 'psg10.yaml'}")
    text = text.replace("reply_timeout_s: 0.1", f"reply_timeout_s: {LENIENT_S}")
    for old, new in replace.items():
        text = text.replace(old, new)
    return text


def test_limb_and_gripper_from_the_rig_file_share_one_bus(tmp_path):
    with DynamixelPeer({1: "XL330-M288", **{i: "XM430-W350" for i in IDS}}, obstacle_position={1: 2600}) as peer:
        path = tmp_path / "rig.yaml"
        path.write_text(rig_text(peer.port))
        rig = load_rig(path)
        limb = build_device("limb", rig, None)
        servo = build_device("servo", rig, None)
        try:
            assert isinstance(limb, DynamixelLimb) and isinstance(servo, DynamixelServo)
            assert limb.settle_s == 0.2 and limb.port == servo.port == peer.port
            assert servo.close_grip() is True                 # the gripper, id 1, on the same bus
            samples = list(limb.move_straight(np.array([0.0, 10.0, 0.0]), 0.3, RATE_HZ))
            assert len(samples) == 10 + 6                     # 0.3 s at 30 Hz, then 0.2 s settling
            np.testing.assert_allclose(samples[-1].odometry_mm, samples[-1].commanded_mm, atol=1e-9)
            np.testing.assert_allclose(samples[-1].commanded_mm, [0, 10, 0], atol=0.5)
            servo.open()
        finally:
            limb.close()
            servo.close()


def test_rig_file_lengths_must_agree(tmp_path):
    path = tmp_path / "rig.yaml"
    path.write_text(rig_text("/dev/null", **{"zero_position: [2048, 1707, 3072]": "zero_position: [2048, 1707]"}))
    with pytest.raises(InputError, match=r"rig.yaml:\d+:\d+: .*zero_position.*2 entries but ids has 3"):
        load_rig(path)
