"""Grip-state trials recorded by another robot stack (CSV, ROS 1 .bag, ROS 2 folder/.db3/.mcap) as arrays.

Labs with their own stack hand us a file per trial; this reads it the way the protocol's `recorded:`
block says, resamples the commanded positions onto the odometry times, and turns every problem into
one InputError line that names the trial file and the field, so `labrun import` can fail that trial alone.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from suregrip.errors import InputError

if TYPE_CHECKING:
    from suregrip.protocol.robot_procedures import RecordedTopics

#: fewest odometry samples a trial may have (after trimming to the commanded span)
MIN_SAMPLES = 3
BAG_SUFFIXES = (".bag", ".db3", ".mcap")
M_TO_MM = {"m": 1000.0, "mm": 1.0}
_INDEX = re.compile(r"^(?P<path>[^\[]+)(\[(?P<idx>\d+(,\d+)*)\])?$")


@dataclass(frozen=True)
class RecordedTrial:
    """One trial on the odometry clock: t_s from 0, positions in world mm, odometry variance in mm²."""

    t_s: np.ndarray            # (n,)
    desired_mm: np.ndarray     # (n, 3), linearly interpolated onto t_s
    odometry_mm: np.ndarray    # (n, 3)
    var_mm2: np.ndarray        # (n,)
    n_trimmed: int = 0         # odometry samples outside the commanded span, left out


# ---------------------------------------------------------------------------------------------- one trial


def read_trial(path: Path, recorded: RecordedTopics, label: str | None = None) -> RecordedTrial:
    """One recorded trial; InputError `LABEL: field: what` for anything that keeps it from being evaluated."""
    label = label or str(path)
    if path.is_dir() or path.suffix.lower() in BAG_SUFFIXES:
        return _read_bag(path, recorded, label)
    if path.suffix.lower() == ".csv":
        return _read_csv(path, recorded, label)
    raise InputError(f"{label}: unknown format {path.suffix or '(no suffix)'!r}; expected .csv, a ROS 1 .bag, "
                     "or a ROS 2 bag (folder, .db3 or .mcap)")


def _check_times(label: str, field: str, t: np.ndarray, row_offset: int = 0, what: str = "sample") -> None:
    if not np.all(np.isfinite(t)):
        i = int(np.flatnonzero(~np.isfinite(t))[0])
        raise InputError(f"{label}: {field}: no time at {what} {i + row_offset}")
    d = np.diff(t)
    if np.any(d <= 0):
        i = int(np.flatnonzero(d <= 0)[0]) + 1
        kind = "duplicate" if d[i - 1] == 0 else "out of order"
        raise InputError(f"{label}: {field}: {kind} timestamp at {what} {i + row_offset} "
                         f"({t[i]:.6f} s after {t[i - 1]:.6f} s); timestamps must be strictly increasing")


def _check_finite(label: str, field: str, x: np.ndarray, row_offset: int = 0, what: str = "sample") -> None:
    bad = ~np.isfinite(x.reshape(len(x), -1)).all(axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0]) + row_offset
        raise InputError(f"{label}: {field}: NaN or infinite value at {what} {i}")


def _check_variance(label: str, field: str, var: np.ndarray, row_offset: int = 0, what: str = "sample") -> None:
    _check_finite(label, field, var, row_offset, what)
    bad = var <= 0
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InputError(f"{label}: {field}: variance {var[i]:g} at {what} {i + row_offset}; it must be positive "
                         "(set recorded.variance_mm2 for a constant)")


def _enough(label: str, field: str, n: int) -> None:
    if n < MIN_SAMPLES:
        raise InputError(f"{label}: {field}: only {n} sample(s); a trial needs at least {MIN_SAMPLES}")


def _read_csv(path: Path, rec: RecordedTopics, label: str) -> RecordedTrial:
    """One row per sample; commanded and odometry positions share the row's time."""
    c = rec.csv
    try:
        df = pd.read_csv(path, dtype=str, keep_default_na=False, skipinitialspace=True)
    except pd.errors.EmptyDataError:
        raise InputError(f"{label}: empty file; expected a header line with {c.t_s}, ...") from None
    except (pd.errors.ParserError, UnicodeDecodeError, OSError) as exc:
        raise InputError(f"{label}: cannot read the CSV ({str(exc).splitlines()[0]})") from None
    df.columns = [str(x).strip() for x in df.columns]
    want = [("recorded.csv.t_s", c.t_s)] + [("recorded.csv.desired_mm", x) for x in c.desired_mm] \
        + [("recorded.csv.odometry_mm", x) for x in c.odometry_mm]
    if rec.variance_mm2 is None:
        want.append(("recorded.csv.var_mm2", c.var_mm2))
    for field, col in want:
        if col not in df.columns:
            raise InputError(f"{label}: {col}: no such column ({field}); columns: {', '.join(df.columns) or 'none'}")

    def numbers(col: str) -> np.ndarray:
        text = df[col].str.strip()
        num = pd.to_numeric(text.where(text != "", "nan"), errors="coerce").to_numpy(float)
        odd = np.isnan(num) & ~text.str.lower().isin(("", "nan")).to_numpy()
        if odd.any():
            i = int(np.flatnonzero(odd)[0])
            raise InputError(f"{label}: {col}: {text.iloc[i]!r} on line {i + 2} is not a number")
        return num

    _enough(label, c.t_s, len(df))
    t = numbers(c.t_s)
    _check_times(label, c.t_s, t, 2, "line")
    des = np.column_stack([numbers(x) for x in c.desired_mm])
    vo = np.column_stack([numbers(x) for x in c.odometry_mm])
    for cols, arr in ((c.desired_mm, des), (c.odometry_mm, vo)):
        for j, col in enumerate(cols):
            _check_finite(label, col, arr[:, j], 2, "line")
    if rec.variance_mm2 is None:
        var = numbers(c.var_mm2)
        _check_variance(label, c.var_mm2, var, 2, "line")
    else:
        var = np.full(len(t), float(rec.variance_mm2))
    return RecordedTrial(t - t[0], des, vo, var)


# ---------------------------------------------------------------------------------------------- bags


def _typestore_default():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE)


def _resolve(msg: Any, path: str) -> Any:
    obj = msg
    for name in path.split("."):
        if not hasattr(obj, name):
            raise AttributeError(name)
        obj = getattr(obj, name)
    return obj


def _fields_of(obj: Any) -> str:
    names = getattr(obj, "__dataclass_fields__", None) or getattr(obj, "__slots__", ())
    return ", ".join(n for n in names if not n.startswith("_")) or "none"


def _field_error(label: str, topic: str, msgtype: str, msg: Any, path: str, setting: str) -> InputError:
    """Name the first part of the path the message lacks, and what it has there."""
    obj = msg
    done: list[str] = []
    for name in path.split("."):
        if not hasattr(obj, name):
            where = ".".join(done) or "the message"
            return InputError(f"{label}: {topic}: {msgtype} has no field {'.'.join([*done, name])!r} "
                              f"({setting}: {path}); {where} has: {_fields_of(obj)}")
        obj = getattr(obj, name)
        done.append(name)
    return InputError(f"{label}: {topic}: {path} ({setting}) is not usable in {msgtype}")


def _position_getter(label: str, topic: str, msgtype: str, first: Any, path: str, setting: str):
    try:
        p = _resolve(first, path)
    except AttributeError:
        raise _field_error(label, topic, msgtype, first, path, setting) from None
    if not all(hasattr(p, a) for a in "xyz"):
        raise InputError(f"{label}: {topic}: {path} ({setting}) in {msgtype} is not a point with x, y, z "
                         f"(it has: {_fields_of(p)}); name the position, e.g. pose.position")

    def get(m: Any) -> tuple[float, float, float]:
        q = _resolve(m, path)
        return float(q.x), float(q.y), float(q.z)
    return get


def _variance_getter(label: str, topic: str, msgtype: str, first: Any, spec: str, setting: str):
    m = _INDEX.match(spec)
    assert m is not None   # the schema checked the syntax
    path, idx = m.group("path"), m.group("idx")
    try:
        v = _resolve(first, path)
    except AttributeError:
        raise _field_error(label, topic, msgtype, first, path, setting) from None
    arr = np.asarray(v, dtype=float) if not isinstance(v, str) else np.array([])
    index = [int(i) for i in idx.split(",")] if idx else None
    if index is None:
        if arr.ndim != 0:
            raise InputError(f"{label}: {topic}: {path} ({setting}) holds {arr.size} values; pick one with an "
                             f"index, e.g. {path}[0] (x variance) or {path}[0,7,14] (mean of x, y, z)")
    elif arr.ndim != 1 or max(index) >= arr.size:
        raise InputError(f"{label}: {topic}: {spec} ({setting}) is out of range: {path} holds {arr.size} value(s)")

    def get(msg: Any) -> float:
        a = np.asarray(_resolve(msg, path), dtype=float)
        return float(a) if index is None else float(a[index].mean())
    return get


def _stamp_ns(label: str, topic: str, msgtype: str, msg: Any) -> int:
    stamp = getattr(getattr(msg, "header", None), "stamp", None)
    if stamp is None or not hasattr(stamp, "sec"):
        raise InputError(f"{label}: {topic}: {msgtype} has no header stamp (recorded.time: header); "
                         "use recorded.time: bag for the time the bag recorded it")
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def _open_reader(path: Path, label: str):
    from rosbags.highlevel import AnyReader

    try:
        reader = AnyReader([path], default_typestore=_typestore_default())
        reader.open()
    except Exception as exc:   # rosbags raises many kinds (AnyReaderError, ReaderError, OSError, KeyError, ...)
        text = " ".join(str(exc).split()) or type(exc).__name__
        kind = "ROS 1 bag" if path.suffix == ".bag" and not path.is_dir() else "ROS 2 bag"
        raise InputError(f"{label}: not a readable {kind} ({text[:200]})") from None
    return reader


def _read_topic(reader, label: str, which: str, topic: str, position: str, variance: str | None,
                time_source: str) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(time ns, positions (n, 3) in bag units, variances (n,) in bag units² or None) of one topic."""
    setting = f"recorded.{which}_position"
    conns = [c for c in reader.connections if c.topic == topic]
    if not conns:
        have = sorted({c.topic for c in reader.connections})
        raise InputError(f"{label}: recorded.{which}_topic: topic {topic!r} is not in the bag; "
                         f"its topics: {', '.join(have) or 'none'}")
    t: list[int] = []
    pos: list[tuple[float, float, float]] = []
    var: list[float] = []
    get_pos = get_var = None
    msgtype = conns[0].msgtype
    try:
        for conn, bag_ns, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            if get_pos is None:
                msgtype = conn.msgtype
                get_pos = _position_getter(label, topic, msgtype, msg, position, setting)
                if variance is not None:
                    get_var = _variance_getter(label, topic, msgtype, msg, variance, "recorded.odometry_variance")
            t.append(_stamp_ns(label, topic, msgtype, msg) if time_source == "header" else int(bag_ns))
            pos.append(get_pos(msg))
            if get_var is not None:
                var.append(get_var(msg))
    except InputError:
        raise
    except Exception as exc:   # a damaged chunk or message the typestore cannot read
        text = " ".join(str(exc).split()) or type(exc).__name__
        raise InputError(f"{label}: {topic}: cannot read message {len(t) + 1} of {msgtype} ({text[:200]})") from None
    _enough(label, topic, len(t))
    return (np.asarray(t, dtype=np.int64), np.asarray(pos, dtype=float).reshape(-1, 3),
            np.asarray(var, dtype=float) if get_var is not None else None)


def _read_bag(path: Path, rec: RecordedTopics, label: str) -> RecordedTrial:
    """Both topics; desired positions linearly interpolated onto the odometry times (trimmed to their overlap)."""
    reader = _open_reader(path, label)
    variance = rec.odometry_variance if rec.variance_mm2 is None else None
    if rec.variance_mm2 is None and variance is None:
        raise InputError(f"{label}: recorded.odometry_variance: no variance source; name a covariance field or set "
                         "recorded.variance_mm2")
    try:
        td, pd_, _ = _read_topic(reader, label, "desired", rec.desired_topic, rec.desired_position, None, rec.time)
        to, po, vo = _read_topic(reader, label, "odometry", rec.odometry_topic, rec.odometry_position, variance,
                                 rec.time)
    finally:
        try:
            reader.close()
        except Exception:   # closing a half-read bag must not hide the reason it was half read
            pass
    what = "message"
    t0 = min(int(td[0]), int(to[0]))
    td_s, to_s = (td - t0) * 1e-9, (to - t0) * 1e-9
    _check_times(label, f"{rec.desired_topic} ({rec.time} time)", td_s, 1, what)
    _check_times(label, f"{rec.odometry_topic} ({rec.time} time)", to_s, 1, what)
    scale = M_TO_MM[rec.units]
    _check_finite(label, f"{rec.desired_topic} {rec.desired_position}", pd_, 1, what)
    _check_finite(label, f"{rec.odometry_topic} {rec.odometry_position}", po, 1, what)
    if vo is not None:
        var_mm2 = vo * scale**2
        _check_variance(label, f"{rec.odometry_topic} {variance}", var_mm2, 1, what)
    else:
        var_mm2 = np.full(len(to_s), float(rec.variance_mm2))  # type: ignore[arg-type]
    inside = (to_s >= td_s[0]) & (to_s <= td_s[-1])
    if inside.sum() < MIN_SAMPLES:
        raise InputError(f"{label}: {rec.odometry_topic}: only {int(inside.sum())} odometry sample(s) fall within "
                         f"the commanded span {td_s[0]:.3f}-{td_s[-1]:.3f} s of {rec.desired_topic}; a trial needs "
                         f"at least {MIN_SAMPLES}")
    t = to_s[inside]
    des_mm = np.column_stack([np.interp(t, td_s, pd_[:, j]) for j in range(3)]) * scale
    return RecordedTrial(t - t[0], des_mm, po[inside] * scale, var_mm2[inside], int((~inside).sum()))


def describe_span(trial: RecordedTrial) -> str:
    """A few words for the journal: samples, duration, rate."""
    n = len(trial.t_s)
    dur = float(trial.t_s[-1]) if n else 0.0
    rate = (n - 1) / dur if dur > 0 else math.nan
    return f"{n} samples over {dur:.2f} s ({rate:.1f} Hz)"
