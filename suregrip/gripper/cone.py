"""Contacts of the spine tips on a truncated cone in closed form: the CAD values of Table IV.

The cone may be any object with base_diameter_mm, height_mm and incline_at(azimuth_deg) (e.g.
suregrip.sim.scene.TruncatedCone); the gripper is centred on its axis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from suregrip.gripper.model import GripperModel


@dataclass(frozen=True)
class ConeContact:
    finger: int
    u_mm: float
    v_mm: float
    slope_deg: float


def _first_hit(segments: list[tuple[np.ndarray, np.ndarray, float]], gripper: GripperModel):
    """First sweep angle at which the tip circle meets one of the (start, end, slope) segments."""
    c = np.array([gripper.pivot_radius_mm, gripper.pivot_drop_mm])
    r = gripper.finger_length_mm
    best = None
    for p0, p1, slope in segments:
        d = p1 - p0
        f = p0 - c
        a, b, cc = d @ d, 2 * f @ d, f @ f - r * r
        disc = b * b - 4 * a * cc
        if disc < 0:
            continue
        for t in ((-b - np.sqrt(disc)) / (2 * a), (-b + np.sqrt(disc)) / (2 * a)):
            if 0 <= t <= 1:
                p = p0 + t * d
                phi = np.rad2deg(np.arctan2(p[1] - c[1], p[0] - c[0]))
                if gripper.open_deg <= phi <= gripper.closed_deg and (best is None or phi < best[0]):
                    best = (phi, p, slope)
    return best


def cone_contacts(cone, gripper: GripperModel) -> list[ConeContact | None]:
    """Per finger, the contact on a cone with the gripper centred on its axis (None: no contact)."""
    o = cone.height_mm + gripper.palm_clearance_mm
    far = gripper.reach_mm + 20
    out: list[ConeContact | None] = []
    for k, ang in enumerate(gripper.finger_angles_deg):
        inc = float(cone.incline_at(np.array(ang)))
        rb = cone.base_diameter_mm / 2
        rt = rb - cone.height_mm / np.tan(np.deg2rad(inc))
        top_v = o - cone.height_mm
        segs = [
            (np.array([0.0, top_v]), np.array([rt, top_v]), 0.0),
            (np.array([rt, top_v]), np.array([rb, o]), inc),
            (np.array([rb, o]), np.array([far, o]), 0.0),
        ]
        hit = _first_hit(segs, gripper)
        if hit is None:
            out.append(None)
        else:
            side = gripper.finger_side[k]
            out.append(ConeContact(k + 1, float(side * hit[1][0]), float(hit[1][1]), float(hit[2])))
    return out
