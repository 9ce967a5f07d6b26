"""`labrun rig check` and `labrun record` on the simulated rig, and their answers to bad rigs."""

from __future__ import annotations

import json

from tests.conftest import REPO, labrun


def test_sim_rig_check_answers_for_every_role():
    r = labrun("rig", "check", str(REPO / "rigs" / "sim.yaml"), "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["rig"] == "sim" and out["simulated"] is True
    roles = {d["role"]: d for d in out["devices"]}
    assert set(roles) == {"camera", "gauge", "servo", "limb"}
    assert all(d["ok"] and d["error"] is None and d["identity"] for d in roles.values())
    cam = roles["camera"]["reading"]
    assert (cam["width"], cam["height"]) == (640, 480) and 384 <= cam["fx"] <= 385
    assert 0.9 < cam["valid_share"] <= 1.0
    assert "force_N" in roles["gauge"]["reading"]


def test_rig_check_table_is_readable():
    r = labrun("rig", "check", str(REPO / "rigs" / "sim.yaml"))
    assert r.returncode == 0 and "camera" in r.stdout and "valid_share" in r.stdout


def test_rig_check_of_a_missing_file_is_one_line():
    r = labrun("rig", "check", "rigs/nope.yaml")
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "rig file not found" in r.stderr


def test_record_from_the_sim_camera_then_detect(tmp_path):
    out = tmp_path / "cone.db3"
    r = labrun("record", str(REPO / "rigs" / "sim.yaml"), str(out), "--frames", "2", "--scene", "cone60")
    assert r.returncode == 0, r.stderr
    assert out.read_bytes()[:16] == b"SQLite format 3\x00"
    d = labrun("detect", str(out), "--frame", "1")
    assert d.returncode == 0, d.stderr
    holds = json.loads(d.stdout)["handholds"]
    assert len(holds) == 1 and holds[0]["GR"] >= 0.4


def test_record_refuses_a_bad_scene_and_suffix(tmp_path):
    r = labrun("record", str(REPO / "rigs" / "sim.yaml"), str(tmp_path / "x.db3"), "--scene", "moon")
    assert r.returncode == 2 and "not built in" in r.stderr and r.stderr.count("\n") == 1
    r = labrun("record", str(REPO / "rigs" / "sim.yaml"), str(tmp_path / "x.mp4"), "--frames", "1")
    assert r.returncode == 2 and ".db3" in r.stderr and r.stderr.count("\n") == 1


def test_peer_command_serves_a_bench_that_rig_check_reaches(tmp_path):
    """`labrun peer mark10 dynamixel` prints where each listens; a rig pointing there checks out."""
    import os
    import signal
    import subprocess
    import sys
    from pathlib import Path

    exe = Path(sys.executable).with_name("labrun")
    folder = tmp_path / "ports"
    proc = subprocess.Popen([str(exe), "peer", "mark10", "dynamixel", "--dir", str(folder)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        lines = [proc.stdout.readline().strip() for _ in range(2)]
        ports = dict(line.split(": ", 1) for line in lines)
        assert ports == {"mark10": str(folder / "mark10"), "dynamixel": str(folder / "dynamixel")}
        rig = tmp_path / "rig.yaml"
        rig.write_text(f"name: peers\ngauge: {{driver: mark10, port: {ports['mark10']}}}\n"
                       f"servo: {{driver: dynamixel, port: {ports['dynamixel']}, close_position: 3072}}\n")
        r = labrun("rig", "check", str(rig), "--json")
        assert r.returncode == 0, r.stdout + r.stderr
        devices = {d["role"]: d for d in json.loads(r.stdout)["devices"]}
        assert devices["gauge"]["driver"] == "mark10" and "force_N" in devices["gauge"]["reading"]
        assert devices["servo"]["reading"]["position_pulses"] == 2048          # the open position, in the
        assert devices["servo"]["reading"]["position_deg"] == 180.0           # rig file's unit and in degrees
        assert "suregrip-peer" in devices["gauge"]["identity"] and "suregrip-peer" in devices["servo"]["identity"]
        assert json.loads(r.stdout)["simulated"] is True                      # camera and limb are sim
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(10)
    assert proc.returncode == 130 and not os.path.lexists(folder / "mark10")


def test_rig_check_names_each_device_that_does_not_answer(tmp_path):
    rig = tmp_path / "rig.yaml"
    rig.write_text(f"name: unplugged\ngauge: {{driver: mark10, port: {tmp_path}/ttyUSB9}}\n"
                   "servo: {driver: modbus, port: x}\n")
    r = labrun("rig", "check", str(rig))
    assert r.returncode == 2 and "servo.driver" in r.stderr          # a gauge driver in the servo role
    rig.write_text(f"name: unplugged\ngauge: {{driver: mark10, port: {tmp_path}/ttyUSB9}}\n"
                   f"servo: {{driver: dynamixel, port: {tmp_path}/ttyUSB8}}\n")
    r = labrun("rig", "check", str(rig), "--json")
    assert r.returncode == 1
    devices = {d["role"]: d for d in json.loads(r.stdout)["devices"]}
    assert devices["camera"]["ok"] and devices["limb"]["ok"]
    assert not devices["gauge"]["ok"] and "ttyUSB9" in devices["gauge"]["error"]
    assert not devices["servo"]["ok"] and "ttyUSB8" in devices["servo"]["error"]
    failed = [line for line in r.stderr.splitlines() if line.startswith("labrun: ")]
    assert len(failed) == 2 and "gauge (mark10)" in failed[0] and "servo (dynamixel)" in failed[1]
    assert "Traceback" not in r.stderr


def test_record_from_the_sim_camera_without_a_scene_says_it_filmed_a_bare_wall(tmp_path):
    r = labrun("record", str(REPO / "rigs" / "sim.yaml"), str(tmp_path / "bare.db3"), "--frames", "1")
    assert r.returncode == 0, r.stderr
    assert "bare wall" in r.stderr and "--scene" in r.stderr
    r = labrun("record", str(REPO / "rigs" / "sim.yaml"), str(tmp_path / "cone.db3"), "--frames", "1",
               "--scene", "cone60")
    assert r.returncode == 0 and "bare wall" not in r.stderr


def _rig(tmp_path, name: str, body: str):
    rig = tmp_path / f"{name}.yaml"
    rig.write_text(f"name: {name}\n{body}")
    return rig


def test_a_modbus_gauge_without_its_link_is_refused_at_validate(tmp_path):
    """transport tcp without host (or rtu without port) is a rig-file mistake: FILE:LINE:COL, exit 2, before any
    device is opened; it passed validate as '(hardware)' and failed only at rig check, with exit 1."""
    cases = {"tcp": ("gauge: {driver: modbus, transport: tcp, tcp_port: 5020}\n", "host"),
             "rtu": ("gauge: {driver: modbus, transport: rtu, host: 127.0.0.1}\n", "port")}
    for transport, (body, missing) in cases.items():
        rig = _rig(tmp_path, f"modbus-{transport}", body)
        for args in (("validate", "protocols/pull_cone.yaml", "--rig", str(rig)), ("rig", "check", str(rig))):
            r = labrun(*args)
            assert r.returncode == 2, (args, r.stdout, r.stderr)
            assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
            assert f"{rig}:2:" in r.stderr and f"transport {transport} needs {missing}:" in r.stderr


def test_a_baud_rate_no_serial_line_has_is_refused_at_validate(tmp_path):
    """0 (hang up), negative, or past what a serial driver takes (it overflowed to 'OverflowError: signed integer
    is greater than maximum' with neither port nor field named) is one line naming the field."""
    for role, driver in (("gauge", "mark10"), ("gauge", "imada"), ("servo", "dynamixel")):
        for baud in (0, -9600, 4000000000):
            rig = _rig(tmp_path, "baud", f"{role}: {{driver: {driver}, port: /dev/ttyUSB9, baudrate: {baud}}}\n")
            r = labrun("validate", "protocols/pull_cone.yaml", "--rig", str(rig))
            assert r.returncode == 2, (driver, baud, r.stdout, r.stderr)
            assert r.stderr.count("\n") == 1 and f"{role}.baudrate" in r.stderr and str(baud) in r.stderr
            assert "from 50 to 4000000" in r.stderr, r.stderr      # the range in full, not 4e+06


def test_a_port_that_is_no_serial_port_is_named_as_such(tmp_path):
    """A folder, a regular file or /dev/null as port: says the rig file names the wrong thing (it blamed the
    cable, 'Inappropriate ioctl for device', or the Modbus gauge 'held by another program ... dialout group')."""
    folder = tmp_path / "ports"
    folder.mkdir()
    plain = tmp_path / "gauge.txt"
    plain.write_text("not a tty\n")
    for port, what in ((folder, "is a folder, not a serial port"), (plain, "is a regular file, not a serial port"),
                       ("/dev/null", "is not a serial port")):
        for gauge in (f"{{driver: mark10, port: {port}}}", f"{{driver: modbus, transport: rtu, port: {port}}}"):
            rig = _rig(tmp_path, "wrong-port", f"gauge: {gauge}\nservo: {{driver: dynamixel, port: {port}}}\n")
            r = labrun("rig", "check", str(rig), "--json")
            assert r.returncode == 1, r.stdout + r.stderr
            devices = {d["role"]: d for d in json.loads(r.stdout)["devices"]}
            for role in ("gauge", "servo"):
                error = devices[role]["error"]
                assert devices[role]["ok"] is False and devices[role]["source"] is None
                assert f"{port} {what}" in error and "set port: in the rig file" in error, error
            assert len(r.stderr.strip().splitlines()) == 2 and "Traceback" not in r.stderr
