"""Shared fixtures: rendered scenes are deterministic, so each is ray-cast once per session."""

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


def labrun(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    """Run the real console script, as an operator would."""
    exe = Path(sys.executable).with_name("labrun")
    env = dict(os.environ, COLUMNS="160")
    return subprocess.run([str(exe), *args], capture_output=True, text=True, cwd=cwd or REPO, env=env, timeout=120)
