"""Shared fixtures: rendered scenes are deterministic, so each is ray-cast once per session; the seven protocols
are run on the simulated rig once per session for every test that reads their run folders."""

from __future__ import annotations

import functools
import os
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

from suregrip.gripper.model import GripperModel
from suregrip.sim import scenes

REPO = Path(__file__).resolve().parents[1]

# No property test may fail because this shared machine is slow: no per-example deadline, and no
# health check that times data generation (hypothesis' defaults do both).
settings.register_profile("suregrip", deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("suregrip")


@functools.cache
def cone(incline_deg: float, **kw) -> scenes.RenderedScene:
    return scenes.cone_scene(incline_deg, **kw)


@functools.cache
def fig7() -> scenes.RenderedScene:
    return scenes.fig7_scene()


@functools.cache
def climblab(which: str, distance_mm: float = 450.0) -> scenes.RenderedScene:
    return scenes.climblab_scene(which, distance_mm)


@pytest.fixture(scope="session")
def gripper() -> GripperModel:
    return GripperModel()


#: every protocol kind of protocols/, run once a session by `protocol_runs`
SEVEN_PROTOCOLS = ("pull_cone", "finger_combinations", "detect_localize", "slope_cone60", "evaluate_samples",
                   "grip_state", "map_wall")
#: the xdist group of the tests that read `protocol_runs`: one worker runs them all and the protocols once
#: (make test: --dist loadgroup)
SEVEN_PROTOCOL_RUNS = "seven_protocol_runs"


@pytest.fixture(scope="session")
def protocol_runs(tmp_path_factory) -> dict[str, Path]:
    """Each of the seven protocols run with labrun on the simulated rig (seed 1), side by side, into one results
    folder: protocol name -> its run folder (the results folder is `.parent.parent` of any). Read them, copy them
    to change them: the tests that share them must not write into them."""
    out = tmp_path_factory.mktemp("runs")
    exe = str(Path(sys.executable).with_name("labrun"))
    env = dict(os.environ, COLUMNS="160")
    procs = {p: subprocess.Popen([exe, str(REPO / "protocols" / f"{p}.yaml"), "--yes", "--seed", "1",
                                  "--out", str(out)], cwd=REPO, env=env, stdout=subprocess.DEVNULL,
                                 stderr=subprocess.PIPE, text=True) for p in SEVEN_PROTOCOLS}
    dirs = {}
    for name, proc in procs.items():
        _, err = proc.communicate(timeout=900)   # a hang bound, not a speed goal
        assert proc.returncode == 0, f"{name}: {err[-2000:]}"
        (d,) = [p for p in (out / name).iterdir() if (p / "manifest.json").exists()]
        dirs[name] = d
    return dirs


def labrun(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    """Run the real console script, as an operator would."""
    exe = Path(sys.executable).with_name("labrun")
    env = dict(os.environ, COLUMNS="160")
    return subprocess.run([str(exe), *args], capture_output=True, text=True, cwd=cwd or REPO, env=env, timeout=120)
