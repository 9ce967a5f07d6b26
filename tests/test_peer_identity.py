"""Peers say they are peers: every protocol peer's identity reply carries `suregrip-peer`, read by the real
driver through the real client library; simulated devices say "simulated"; Bench.identities() gives each
role's identity, source and settings (docs/contracts.md §4.3, device identities).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from suregrip.devices.dynamixel import DynamixelServo
from suregrip.devices.dynamixel_limb import DynamixelLimb
from suregrip.devices.imada import ImadaGauge
from suregrip.devices.interfaces import is_peer_identity
from suregrip.devices.mark10 import Mark10Gauge
from suregrip.devices.modbus_gauge import ModbusGauge
from suregrip.protocol.loading import load_rig
from suregrip.runner.bench import ROLES, build_bench
from suregrip.sim.peers.dynamixel import DynamixelPeer
from suregrip.sim.peers.imada import ImadaPeer
from suregrip.sim.peers.load import Constant
from suregrip.sim.peers.mark10 import Mark10Peer
from suregrip.sim.peers.modbus import ModbusPeer
from tests.conftest import REPO

TIMEOUT_S = 1.0


def test_is_peer_identity():
    assert is_peer_identity("Mark-10 M5-100 s/n suregrip-peer fw 1.07")
    assert is_peer_identity("Dynamixel XL330-M288 id 1 fw 38 on /tmp/x (SureGrip-Peer)")
    assert not is_peer_identity("Mark-10 M5-100 s/n 3456789 fw 1.07")
    assert not is_peer_identity("simulated force gauge (calibrated on published means)")


def test_mark10_peer_identifies_as_a_peer():
    with Mark10Peer(load=Constant(1.0)) as peer:
        gauge = Mark10Gauge(peer.port, timeout_s=TIMEOUT_S)
        try:
            assert is_peer_identity(gauge.identify())
            # a peer built with a real gauge's serial number is not taken for a peer
            peer.serial_number = "3456789"
            assert not is_peer_identity(gauge.identify())
        finally:
            gauge.close()


@pytest.mark.parametrize("series", ["dst", "ds2", "zt"])
def test_imada_peers_identify_as_peers(series):
    with ImadaPeer(series, load=Constant(1.0)) as peer:
        gauge = ImadaGauge(peer.port, series=series, timeout_s=TIMEOUT_S)
        try:
            assert is_peer_identity(gauge.identify())
            assert gauge.settings()["series"] == series and gauge.settings()["unit"] == "N"
        finally:
            gauge.close()
    with ImadaPeer(series, load=Constant(1.0), banner=False) as peer:
        gauge = ImadaGauge(peer.port, series=series, timeout_s=TIMEOUT_S)
        try:
            assert not is_peer_identity(gauge.identify())
        finally:
            gauge.close()


@pytest.mark.parametrize("transport", ["tcp", "rtu"])
def test_modbus_peer_identifies_as_a_peer_by_fc43(transport):
    with ModbusPeer(transport, load=Constant(1.0)) as peer:
        where = {"host": peer.host, "tcp_port": peer.tcp_port} if transport == "tcp" else {"port": peer.port}
        gauge = ModbusGauge(transport=transport, timeout_s=TIMEOUT_S, **where)
        try:
            identity = gauge.identify()
            assert is_peer_identity(identity) and "SureGrip Lab suregrip-peer" in identity
            assert gauge.device_information()["ProductCode"] == "suregrip-peer"
            assert gauge.settings()["model"] == "suregrip-peer" and gauge.settings()["unit"] == "N"
        finally:
            gauge.close()


def test_dynamixel_peer_identifies_as_a_peer():
    with DynamixelPeer({1: "XL330-M288", 2: "XM430-W350"}) as peer:
        servo = DynamixelServo(peer.port, reply_timeout_s=TIMEOUT_S)
        limb = DynamixelLimb(peer.port, ids=[2], dh=[{"a_mm": 100.0, "alpha_deg": 0.0}], zero_position=[2048],
                             direction=[1], limits_deg=[[-90.0, 90.0]], reply_timeout_s=TIMEOUT_S)
        try:
            assert is_peer_identity(servo.identify()) and is_peer_identity(limb.identify())
            settings = servo.settings()
            assert settings["ids"] == [1] and settings["model"] == "XL330-M288"
            assert settings["position_pulses"] == 2048 and settings["position_deg"] == 180.0
            assert limb.settings()["ids"] == [2] and limb.settings()["position_pulses"] == [2048] == limb.joint_pulses()
            assert servo.position_pulses() == 2048
            # a servo whose Model Information is not the peer's is not taken for a peer
            peer.poke(1, 2, 4, 0)
            assert not is_peer_identity(servo.identify())
        finally:
            servo.close()
            limb.close()


def _peer_rig(tmp_path: Path, gauge_port: str, servo_port: str) -> Path:
    text = (REPO / "rigs" / "bench-limb.yaml").read_text().replace("/tmp/suregrip/dynamixel", servo_port)
    text = text.replace("gauge:\n  driver: sim", f"gauge:\n  driver: mark10\n  port: {gauge_port}\n  timeout_s: 2.0")
    assert f"port: {gauge_port}" in text
    rig = tmp_path / "peers.yaml"
    rig.write_text(text.replace("gripper: psg10.yaml", f"gripper: {REPO / 'rigs' / 'psg10.yaml'}"))
    return rig


def test_bench_identities_shape_on_peers_and_simulated_devices(tmp_path):
    servos = {1: "XL330-M288", 2: "XM430-W350", 3: "XM430-W350", 4: "XM430-W350"}
    with Mark10Peer(load=Constant(2.0), unit="lbF") as gauge, DynamixelPeer(servos) as bus:
        bench = build_bench(load_rig(_peer_rig(tmp_path, gauge.port, bus.port)), seed=0, assume_yes=True)
        try:
            ids = bench.identities()
        finally:
            bench.close()
    assert set(ids) == set(ROLES)
    assert all(isinstance(d["identity"], str) and d["identity"] for d in ids.values())
    assert {role: d["source"] for role, d in ids.items()} == {
        "camera": "simulated", "gauge": "peer", "servo": "peer", "limb": "peer"}
    g, s, limb, cam = ids["gauge"], ids["servo"], ids["limb"], ids["camera"]
    assert g["driver"] == "mark10" and g["model"] == "M5-100" and g["unit"] == "N" and "rate_hz" in g
    assert s["ids"] == [1] and s["position_pulses"] == 2048 and s["model"] == "XL330-M288"
    assert limb["ids"] == [2, 3, 4] and len(limb["position_pulses"]) == 3
    assert "simulated" in cam["identity"] and cam["width"] == 640 and cam["depth_units_m"] == pytest.approx(0.001)
    assert set(cam["intrinsics"]) >= {"fx", "fy", "ppx", "ppy", "depth_units"}


def test_bench_identities_of_the_simulated_rig_say_simulated():
    bench = build_bench(load_rig(REPO / "rigs" / "sim.yaml"), seed=0, assume_yes=True)
    try:
        ids = bench.identities()
    finally:
        bench.close()
    for role, d in ids.items():
        assert d["source"] == "simulated" and "simulated" in d["identity"], role
        assert not is_peer_identity(d["identity"])
    assert ids["gauge"]["unit"] == "N" and "intrinsics" in ids["camera"]
