"""The PSG-10 definition: geometry that reproduces the paper's CAD contacts, and its file."""

from __future__ import annotations

import math

import numpy as np
import pytest

from suregrip.errors import InputError
from suregrip.gripper.model import GripperModel
from suregrip.protocol.loading import load_gripper
from suregrip.sim.scene import TruncatedCone
from suregrip.sim.truth import cone_contacts
from tests.conftest import REPO


def test_rig_file_is_the_default_gripper():
    assert load_gripper(REPO / "rigs" / "psg10.yaml") == GripperModel()


def test_cad_contacts_on_the_60_degree_cone():
    """Paper Table IV CAD values: u = ±53.9 mm, v = 40.94 mm on the 61 mm / Ø135 mm 60° cone."""
    contacts = cone_contacts(TruncatedCone(0, 0, 135.0, 61.0, 60.0), load_gripper(REPO / "rigs" / "psg10.yaml"))
    assert all(c is not None for c in contacts)
    for c in contacts:
        assert abs(abs(c.u_mm) - 53.9) < 0.05
        assert abs(c.v_mm - 40.94) < 0.05
        assert c.slope_deg == pytest.approx(60.0)
    assert [c.u_mm > 0 for c in contacts] == [True] * 5 + [False] * 5


def test_five_section_planes_from_ten_fingers():
    g = GripperModel()
    np.testing.assert_allclose(g.plane_angles_deg, [18, 54, 90, 126, 162])
    np.testing.assert_allclose(g.finger_angles_deg[5:], [198, 234, 270, 306, 342])
    assert list(g.is_upper) == [True] * 5 + [False] * 5
    # an eight-finger gripper gets four planes 45° apart
    g8 = GripperModel(finger_count=8, first_finger_deg=22.5, upper_fingers=(1, 2, 3, 4))
    np.testing.assert_allclose(np.diff(g8.plane_angles_deg), 45.0)


def test_theory_slope_and_grip_force_follow_the_equations():
    g = GripperModel(spine_angle_deg=20.0, friction_coefficient=0.8)
    assert g.theta_s_min_theory_deg == pytest.approx(20.0 + math.degrees(math.atan(1 / 0.8)))
    s = g.spring
    assert g.grip_force_N == pytest.approx(
        s.n_springs * s.stiffness_N_mm * (s.stretched_mm - s.unstretched_mm) * s.lever_arm_mm / g.finger_length_mm
    )


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("gripper: {finger_count: 9}", "finger_count"),
        ("gripper: {upper_fingers: [1, 12]}", "upper_fingers"),
        ("gripper: {finger_length_mm: -3}", "finger_length_mm"),
        ("gripper: {fingers: 10}", "fingers"),
        ("gripper: [1, 2", "not valid YAML"),
    ],
)
def test_bad_gripper_files_name_the_field(tmp_path, text, fragment):
    p = tmp_path / "g.yaml"
    p.write_text(text)
    with pytest.raises(InputError, match=fragment) as info:
        load_gripper(p)
    assert str(p) in str(info.value) and "\n" not in str(info.value)
