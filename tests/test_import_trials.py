"""`labrun import`: grip-state trials from CSV and ROS 1 / ROS 2 bags (written here with rosbags) become a run
folder that `labrun derive` reads like a live run; every bad file fails its trial with one line naming it."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_typestore

from suregrip.errors import InputError
from suregrip.protocol.loading import REPO_ROOT, load_protocol
from tests.conftest import labrun

PROTOCOL = REPO_ROOT / "protocols" / "grip_state.yaml"
T0_S = 1_700_000_000        # header stamps are wall-clock times, as on a robot
MOVE_MM_S = 4.0             # 20 mm in 5 s, as in the shipped protocol
SIGMA_MM = 0.05             # VO position noise
ROS1 = get_typestore(Stores.ROS1_NOETIC)
ROS2 = get_typestore(Stores.ROS2_HUMBLE)


# ---------------------------------------------------------------------------------------------- synthetic trials


def motion(hooked: bool, seed: int, des_hz: float = 50.0, vo_hz: float = 30.0):
    """Commanded straight-line move and what VO sees: free → follows it, hooked → stays within 0.3 mm.

    The two streams have their own clocks (50 Hz and 30 Hz, offset), as two ROS nodes would.
    """
    rng = np.random.default_rng(seed)
    t_des = np.arange(0.0, 5.25, 1 / des_hz)
    t_vo = np.arange(0.07, 5.1, 1 / vo_hz)
    des = np.zeros((len(t_des), 3))
    des[:, 1] = MOVE_MM_S * t_des
    if hooked:
        vo = np.clip(rng.normal(0.0, SIGMA_MM, (len(t_vo), 3)) + 0.1 * np.sin(t_vo)[:, None], -0.3, 0.3)
    else:
        vo = np.column_stack([np.zeros_like(t_vo), MOVE_MM_S * t_vo, np.zeros_like(t_vo)])
        vo += rng.normal(0.0, SIGMA_MM, vo.shape)
    return t_des, des, t_vo, vo


def _stamp(store, t_s: float):
    ns = int(round((T0_S + t_s) * 1e9))
    return store.types["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)


def _header(store, t_s: float, seq: int):
    H = store.types["std_msgs/msg/Header"]
    if store is ROS1:
        return H(seq=seq, stamp=_stamp(store, t_s), frame_id="world")
    return H(stamp=_stamp(store, t_s), frame_id="world")


def _pose(store, p_m):
    T = store.types
    return T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=p_m[0], y=p_m[1], z=p_m[2]),
                                       orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0))


def messages(store, t_des, des_mm, t_vo, vo_mm, var_mm2, odom_type: str, stamps_des=None, stamps_vo=None,
             desired_topic="/desired_pose", odom_topic="/odom"):
    """(topic, msgtype, message, bag time ns) in bag-time order; positions in metres, covariance in m²."""
    T = store.types
    stamps_des = t_des if stamps_des is None else stamps_des
    stamps_vo = t_vo if stamps_vo is None else stamps_vo
    out = []
    for i, (t, p) in enumerate(zip(t_des, des_mm / 1000.0, strict=True)):
        msg = T["geometry_msgs/msg/PoseStamped"](header=_header(store, stamps_des[i], i), pose=_pose(store, p))
        out.append((desired_topic, "geometry_msgs/msg/PoseStamped", msg, t))
    for i, (t, p) in enumerate(zip(t_vo, vo_mm / 1000.0, strict=True)):
        cov = np.zeros(36)
        cov[[0, 7, 14]] = var_mm2[i] * 1e-6
        pwc = T["geometry_msgs/msg/PoseWithCovariance"](pose=_pose(store, p), covariance=cov)
        if odom_type == "nav_msgs/msg/Odometry":
            v3 = T["geometry_msgs/msg/Vector3"]
            twist = T["geometry_msgs/msg/TwistWithCovariance"](
                twist=T["geometry_msgs/msg/Twist"](linear=v3(x=0.0, y=0.0, z=0.0), angular=v3(x=0.0, y=0.0, z=0.0)),
                covariance=np.zeros(36))
            msg = T[odom_type](header=_header(store, stamps_vo[i], i), child_frame_id="camera", pose=pwc, twist=twist)
        elif odom_type == "geometry_msgs/msg/PoseWithCovarianceStamped":
            msg = T[odom_type](header=_header(store, stamps_vo[i], i), pose=pwc)
        else:   # a PoseStamped where the protocol expects covariance: the field path is wrong for it
            msg = T[odom_type](header=_header(store, stamps_vo[i], i), pose=_pose(store, p))
        out.append((odom_topic, odom_type, msg, t))
    out.sort(key=lambda m: m[3])
    return out


def write_ros1(path: Path, msgs) -> Path:
    with Writer1(path) as w:
        conns = {}
        for topic, typ, msg, t in msgs:
            if topic not in conns:
                conns[topic] = w.add_connection(topic, typ, typestore=ROS1)
            w.write(conns[topic], int(round((T0_S + t) * 1e9)), ROS1.serialize_ros1(msg, typ))
    return path


def write_ros2(path: Path, msgs, plugin: StoragePlugin = StoragePlugin.SQLITE3) -> Path:
    with Writer2(path, version=9, storage_plugin=plugin) as w:
        conns = {}
        for topic, typ, msg, t in msgs:
            if topic not in conns:
                conns[topic] = w.add_connection(topic, typ, typestore=ROS2)
            w.write(conns[topic], int(round((T0_S + t) * 1e9)), ROS2.serialize_cdr(msg, typ))
    return path


def bag(kind: str, path: Path, hooked: bool, seed: int, odom_type: str = "nav_msgs/msg/Odometry",
        edit=None, **kw) -> Path:
    """A trial as a ROS 1 .bag, a ROS 2 sqlite3 folder, or a ROS 2 .mcap file (inside its folder)."""
    t_des, des, t_vo, vo = motion(hooked, seed)
    var = np.full(len(t_vo), SIGMA_MM**2)
    parts = {"t_des": t_des, "des": des, "t_vo": t_vo, "vo": vo, "var": var, "stamps_des": None, "stamps_vo": None}
    if edit:
        edit(parts)
    store = ROS1 if kind == "ros1" else ROS2
    msgs = messages(store, parts["t_des"], parts["des"], parts["t_vo"], parts["vo"], parts["var"], odom_type,
                    parts["stamps_des"], parts["stamps_vo"], **kw)
    if kind == "ros1":
        return write_ros1(path, msgs)
    if kind == "mcap":
        write_ros2(path, msgs, StoragePlugin.MCAP)
        return next(path.glob("*.mcap"))
    return write_ros2(path, msgs)


def csv_trial(path: Path, hooked: bool, seed: int, drop: str | None = None, names: dict | None = None) -> Path:
    """One row per sample on the odometry clock, positions in mm (the desired stream resampled by the lab)."""
    t_des, des, t_vo, vo = motion(hooked, seed)
    des_on_vo = np.column_stack([np.interp(t_vo, t_des, des[:, j]) for j in range(3)])
    cols = {"t_s": t_vo, "des_x_mm": des_on_vo[:, 0], "des_y_mm": des_on_vo[:, 1], "des_z_mm": des_on_vo[:, 2],
            "vo_x_mm": vo[:, 0], "vo_y_mm": vo[:, 1], "vo_z_mm": vo[:, 2], "var_mm2": np.full(len(t_vo), SIGMA_MM**2)}
    df = pd.DataFrame(cols).drop(columns=[drop] if drop else []).rename(columns=names or {})
    df.to_csv(path, index=False)
    return path


def index(folder: Path, rows: list[tuple[str, str]], rep: bool = False) -> Path:
    p = folder / "index.csv"
    lines = ["file,case" + (",rep" if rep else "")]
    lines += [f"{Path(f).relative_to(folder).as_posix()},{c}" for f, c in rows]
    p.write_text("\n".join(lines) + "\n")
    return p


def run_folder(stdout: str, results: Path) -> Path:
    runs = sorted((results / "grip_state").iterdir())
    assert len(runs) == 1, runs
    assert str(runs[0]) in stdout
    return runs[0]


# ---------------------------------------------------------------------------------------------- the good import


@pytest.fixture(scope="module")
def good(tmp_path_factory):
    """Two trials per case over every format: ROS 1 Odometry, ROS 2 sqlite3 / mcap PoseWithCovarianceStamped, CSV."""
    d = tmp_path_factory.mktemp("good")
    (d / "trials").mkdir()
    pwcs = "geometry_msgs/msg/PoseWithCovarianceStamped"
    files = [
        (bag("ros1", d / "trials" / "gs1.bag", True, 1), "grasp_success"),
        (bag("ros1", d / "trials" / "gf1.bag", False, 2), "grasp_fail"),
        (bag("ros2", d / "trials" / "rs1", False, 3, pwcs), "release_success"),
        (bag("mcap", d / "trials" / "rf1", True, 4, pwcs), "release_fail"),
        (csv_trial(d / "trials" / "gs2.csv", True, 5), "grasp_success"),
        (csv_trial(d / "trials" / "gf2.csv", False, 6), "grasp_fail"),
        (bag("ros1", d / "trials" / "rs2.bag", False, 7), "release_success"),
        (bag("ros2", d / "trials" / "rf2", True, 8), "release_fail"),
    ]
    idx = index(d, files)
    results = d / "results"
    r = labrun("import", str(PROTOCOL), str(idx), "--out", str(results))
    return d, r, results, files


def test_import_writes_a_measured_run_folder(good):
    d, r, results, files = good
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr
    run = run_folder(r.stdout, results)
    assert r.stdout.strip().splitlines()[-1] == f"{run}: complete, 8 ok, 0 failed of 8 trials"
    m = json.loads((run / "manifest.json").read_text())
    assert m["source"] == "measured" and m["simulated"] is False and m["status"] == "complete"
    assert m["procedure"] == "grip_state" and m["rig"] is None and m["n_trials"] == 8
    assert m["protocol"]["text"] == PROTOCOL.read_text() and len(m["protocol"]["sha256"]) == 64
    assert [s["file"] for s in m["imported_from"]] == [f.relative_to(d).as_posix() for f, _ in files]
    assert all(len(s["sha256"]) == 64 for s in m["imported_from"])
    assert m["recorded"]["odometry_topic"] == "/odom" and m["recorded"]["units"] == "m"


def test_trials_csv_has_the_grip_state_columns_and_w_separates_hooked_from_free(good):
    _, r, results, files = good
    run = run_folder(r.stdout, results)
    df = pd.read_csv(run / "trials.csv")
    assert list(df.columns[:8]) == ["trial", "rep", "status", "error", "case", "gripper", "W_min", "W_max"]
    assert (df["status"] == "ok").all() and df["error"].isna().all()
    assert list(df["case"]) == [c for _, c in files]
    assert list(df["rep"]) == [1, 1, 1, 1, 2, 2, 2, 2]
    assert list(df["gripper"]) == ["closed" if c.startswith("grasp") else "open" for _, c in files]
    hooked = df["case"].isin(["grasp_success", "release_fail"])
    assert (df.loc[hooked, "W_min"] > 0.8).all(), df
    assert (df.loc[~hooked, "W_max"] < 0.35).all(), df
    for trial in df["trial"]:
        s = pd.read_parquet(run / "samples" / f"trial{trial:04d}_gripstate.parquet")
        assert list(s.columns) == ["t_s", "v_des_mm_s", "v_vo_mm_s", "sigma2", "R", "W"]
        assert s["t_s"].iloc[0] == 0 and np.all(np.diff(s["t_s"]) > 0) and len(s) > 100
        # the commanded 4 mm/s survives resampling from 50 Hz onto the 30 Hz odometry clock, metres → mm
        assert np.nanmedian(s["v_des_mm_s"]) == pytest.approx(MOVE_MM_S, rel=1e-3)
        assert np.nanmedian(s["sigma2"]) == pytest.approx(2 * SIGMA_MM**2 / 0.2**2, rel=0.3)


def test_derive_puts_w_th_between_the_groups(good):
    _, r, results, _ = good
    run = run_folder(r.stdout, results)
    df = pd.read_csv(run / "trials.csv")
    d = labrun("derive", str(run), "--json")
    assert d.returncode == 0, d.stderr
    th = json.loads(d.stdout)
    by = df.groupby("case")
    lo, hi = by["W_max"].max()["grasp_fail"], by["W_min"].min()["grasp_success"]
    assert th["W_th_grasp_interval"] == pytest.approx([lo, hi], abs=1e-6)
    assert lo < th["W_th_grasp"] < hi
    lo, hi = by["W_max"].max()["release_success"], by["W_min"].min()["release_fail"]
    assert th["W_th_release_interval"] == pytest.approx([lo, hi], abs=1e-6)
    assert lo < th["W_th_release"] < hi


def test_report_reads_an_imported_run(good, tmp_path):
    _, r, results, _ = good
    out = tmp_path / "rep"
    rep = labrun("report", str(run_folder(r.stdout, results)), "--out", str(out), "--format", "html")
    assert rep.returncode == 0, rep.stderr
    assert "W_th" in (out / "report.html").read_text()


# ---------------------------------------------------------------------------------------------- options


def test_recorded_block_options(tmp_path):
    """Custom topics, mm positions, bag time, a constant variance, renamed CSV columns."""
    proto = tmp_path / "gs_custom.yaml"
    text = PROTOCOL.read_text().replace("  baseline_s: 0.2 ", """  recorded:
    desired_topic: /limb/command
    odometry_topic: /vo/pose
    odometry_position: pose.pose.position
    variance_mm2: 0.0025
    units: mm
    time: bag
    csv: {t_s: time, odometry_mm: [x, y, z]}
  baseline_s: 0.2 """)
    assert "recorded:" in text
    proto.write_text(text)
    assert load_protocol(proto).model.procedure.recorded.units == "mm"

    def in_mm(parts):   # a stack that publishes mm, with header stamps that are useless (all zero)
        for k in ("des", "vo"):
            parts[k] = parts[k] * 1000.0
        parts["var"] = np.zeros_like(parts["var"])
        parts["stamps_des"] = np.full(len(parts["t_des"]), -T0_S)
        parts["stamps_vo"] = np.full(len(parts["t_vo"]), -T0_S)

    kw = {"desired_topic": "/limb/command", "odom_topic": "/vo/pose", "edit": in_mm}
    files = [(bag("ros1", tmp_path / "a.bag", True, 1, **kw), "grasp_success"),
             (bag("ros2", tmp_path / "b", False, 2, "geometry_msgs/msg/PoseWithCovarianceStamped", **kw),
              "grasp_fail"),
             (csv_trial(tmp_path / "c.csv", True, 3, drop="var_mm2",
                        names={"t_s": "time", "vo_x_mm": "x", "vo_y_mm": "y", "vo_z_mm": "z"}), "release_fail")]
    r = labrun("import", str(proto), str(index(tmp_path, files)), "--out", str(tmp_path / "res"))
    assert r.returncode == 0, r.stderr
    df = pd.read_csv(run_folder(r.stdout, tmp_path / "res") / "trials.csv")
    assert (df["status"] == "ok").all(), df["error"].tolist()
    assert df["W_min"].iloc[0] > 0.8 and df["W_max"].iloc[1] < 0.35 and df["W_min"].iloc[2] > 0.8


def test_protocol_recorded_block_mistakes_are_one_line(tmp_path):
    base = PROTOCOL.read_text()
    for block, where, what in (
        ("  recorded: {units: cm}\n", "procedure.recorded.units", "expected one of 'm', 'mm'"),
        ("  recorded: {odometry_position: pose..position}\n", "procedure.recorded.odometry_position",
         "not a field path"),
        ("  recorded: {odometry_variance: 'pose.covariance[x]'}\n", "procedure.recorded.odometry_variance",
         "not a field path"),
        ("  recorded: {odometry_variance: 'pose.covariance[0]', variance_mm2: 0.01}\n",
         "procedure.recorded.variance_mm2", "not both"),
        ("  recorded: {variance_mm2: 0}\n", "procedure.recorded.variance_mm2", "above 0"),
        ("  recorded: {topic: /odom}\n", "procedure.recorded.topic", ""),
    ):
        p = tmp_path / "p.yaml"
        p.write_text(base.replace("  window: 10 ", block + "  window: 10 "))
        with pytest.raises(InputError) as exc:
            load_protocol(p)
        msg = str(exc.value)
        assert msg.startswith(f"{p}:") and f": {where}: " in msg and what in msg and "\n" not in msg, msg


# ---------------------------------------------------------------------------------------------- bad inputs


def _swap(i: int, key: str):
    def edit(parts):
        s = parts["t_vo" if key == "stamps_vo" else "t_des"].copy()
        s[i], s[i + 1] = s[i + 1], s[i]
        parts[key] = s
    return edit


def _dup(i: int, key: str):
    def edit(parts):
        s = parts["t_des" if key == "stamps_des" else "t_vo"].copy()
        s[i + 1] = s[i]
        parts[key] = s
    return edit


def _nan(parts):
    parts["vo"] = parts["vo"].copy()
    parts["vo"][10, 1] = np.nan


def _zero_var(parts):
    parts["var"] = parts["var"].copy()
    parts["var"][20] = 0.0


def test_each_bad_trial_fails_alone_with_one_line_naming_file_and_field(tmp_path):
    d = tmp_path
    (d / "garbage.bag").write_bytes(b"#ROSBAG V2.0\nthis is not a bag")
    t = csv_trial(d / "unsorted.csv", False, 9)
    df = pd.read_csv(t)
    df.loc[[5, 6], "t_s"] = df.loc[[6, 5], "t_s"].to_numpy()
    df.to_csv(t, index=False)
    cases = [
        (bag("ros1", d / "good.bag", True, 1), "grasp_success", None),
        (bag("ros1", d / "notopic.bag", True, 2, odom_topic="/vo"), "grasp_success",
         ["recorded.odometry_topic", "'/odom'", "/desired_pose, /vo"]),
        (bag("ros1", d / "unsorted.bag", False, 3, edit=_swap(30, "stamps_vo")), "grasp_fail",
         ["/odom (header time)", "out of order", "message 32"]),
        (bag("ros2", d / "duplicate", False, 4, edit=_dup(40, "stamps_des")), "release_success",
         ["/desired_pose (header time)", "duplicate timestamp", "message 42"]),
        (bag("ros1", d / "nan.bag", True, 5, edit=_nan), "release_fail",
         ["/odom pose.pose.position", "NaN", "message 11"]),
        (bag("mcap", d / "zerovar", True, 6, edit=_zero_var), "release_fail",
         ["/odom pose.covariance[0]", "variance 0", "message 21", "recorded.variance_mm2"]),
        (bag("ros2", d / "posestamped", True, 7, odom_type="geometry_msgs/msg/PoseStamped"), "grasp_success",
         ["/odom", "no field 'pose.pose'", "recorded.odometry_position"]),
        (csv_trial(d / "nocol.csv", True, 8, drop="vo_z_mm"), "grasp_success",
         ["vo_z_mm: no such column", "recorded.csv.odometry_mm"]),
        (t, "grasp_fail", ["t_s: out of order", "line 8"]),
        (d / "garbage.bag", "grasp_fail", ["not a readable ROS 1 bag"]),
    ]
    r = labrun("import", str(PROTOCOL), str(index(d, [(f, c) for f, c, _ in cases])), "--out", str(d / "res"))
    assert r.returncode == 1, r.stderr           # a run with failed trials exits 1 (contracts §4.1), import too
    assert "Traceback" not in r.stderr
    run = run_folder(r.stdout, d / "res")
    assert f"{run}: complete, 1 ok, 9 failed of 10 trials" in r.stdout
    df = pd.read_csv(run / "trials.csv", dtype={"error": str})
    for (f, _, expect), row in zip(cases, df.itertuples(), strict=True):
        if expect is None:
            assert row.status == "ok", row.error
            continue
        assert row.status == "failed"
        assert row.error.startswith(f"{f}: ") and "\n" not in row.error, row.error
        for part in expect:
            assert part in row.error, (part, row.error)
        assert f"trial {row.trial} failed: {row.error}" in r.stderr
    assert sorted(p.name for p in (run / "samples").iterdir()) == ["trial0001_gripstate.parquet"]


def test_bad_index_or_nothing_readable_is_exit_2_with_one_line(tmp_path):
    d = tmp_path
    good = bag("ros1", d / "g.bag", True, 1)
    (d / "nocase.csv").write_text("file\ng.bag\n")
    (d / "badcase.csv").write_text("file,case\ng.bag,grasped\n")
    (d / "missing.csv").write_text("file,case\nnope.bag,grasp_success\n")
    (d / "badrep.csv").write_text("file,case,rep\ng.bag,grasp_success,0\n")
    (d / "duprep.csv").write_text("file,case,rep\ng.bag,grasp_success,1\ng.bag,grasp_success,1\n")
    (d / "clash.csv").write_text("file,case,W_min\ng.bag,grasp_success,1\n")
    (d / "empty.csv").write_text("")
    shutil.copy(good, d / "g2.bag")
    (d / "broken.bag").write_bytes(b"not a bag at all")
    (d / "allbad.csv").write_text("file,case\nbroken.bag,grasp_success\n")
    for args, expect in (
        ([str(PROTOCOL), str(d / "nocase.csv")], "nocase.csv:1: no column 'case'"),
        ([str(PROTOCOL), str(d / "badcase.csv")], "badcase.csv:2: case: 'grasped' is not one of"),
        ([str(PROTOCOL), str(d / "missing.csv")], "missing.csv:2: file: 'nope.bag' not found"),
        ([str(PROTOCOL), str(d / "badrep.csv")], "badrep.csv:2: rep: '0'"),
        ([str(PROTOCOL), str(d / "duprep.csv")], "duprep.csv:3: rep: grasp_success rep 1 is already on line 2"),
        ([str(PROTOCOL), str(d / "clash.csv")], "clash.csv:1: column 'W_min' is filled by the import"),
        ([str(PROTOCOL), str(d / "empty.csv")], "empty.csv: empty index"),
        ([str(PROTOCOL), str(d / "none.csv")], "none.csv: index file not found"),
        ([str(REPO_ROOT / "protocols" / "pull_cone.yaml"), str(d / "allbad.csv")], "labrun import reads grip_state"),
        ([str(PROTOCOL), str(d / "allbad.csv")], "none of the 1 recorded trial(s) could be imported (first: "),
    ):
        r = labrun("import", *args, "--out", str(d / "res"))
        assert r.returncode == 2, (args, r.stdout, r.stderr)
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
        assert lines[0].startswith("labrun: error: ") and expect in lines[0], lines[0]
    # only the all-bad import made a run folder, and it says it was aborted
    runs = list((d / "res" / "grip_state").iterdir())
    assert len(runs) == 1 and json.loads((runs[0] / "manifest.json").read_text())["status"] == "aborted"
