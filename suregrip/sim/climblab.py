"""ClimbLab terrain (BSD-3, data/climblab/): heightfields and Tohoku's graspable points, in mm."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from suregrip.errors import InputError
from suregrip.sim.scene import HeightfieldGrid

DATA_DIR = Path(__file__).resolve().parents[2] / "data" / "climblab"
BOULDER_1M = "climbing_holds_1m_x_1m.mat"
TEST_FIELD = "climbing_holds_map_on_testfield.mat"
TEST_FIELD_POINTS_OFF_BOARD = "graspable_points_of_testfield_without_board.mat"


def _loadmat(name: str | Path) -> dict:
    from scipy.io import loadmat

    path = Path(name) if Path(name).is_absolute() else DATA_DIR / name
    if not path.is_file():
        raise InputError(f"{path}: ClimbLab file not found (expected beside data/climblab/LICENSE)")
    return loadmat(path)


def load_heightfield(name: str | Path) -> HeightfieldGrid:
    m = _loadmat(name)
    return HeightfieldGrid(
        x_mm=np.asarray(m["x"], float).ravel() * 1000.0,
        y_mm=np.asarray(m["y"], float).ravel() * 1000.0,
        z_mm=np.asarray(m["z"], float) * 1000.0,
    )


def load_graspable_points(name: str | Path = TEST_FIELD_POINTS_OFF_BOARD) -> np.ndarray:
    """(N, 3) points in mm, in the heightfield's frame."""
    m = _loadmat(name)
    arr = next(np.asarray(v, float) for k, v in m.items() if not k.startswith("__"))
    return arr.T * 1000.0
