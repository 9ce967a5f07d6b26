"""Pictures of a detection: handholds drawn on the image detection ran on, and each stage's image.

The image is the depth frame (pixel path) or the wall map (oblique frames, point clouds, maps):
relief or depth in false colour, each handhold's outline, its id, and a dot per finger contact:
green qualifies, yellow observed but too flat, red unobserved (a flank the camera did not see).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np

from suregrip.errors import InputError
from suregrip.output_paths import image_file, output_folder

QUALIFIES, FLAT, UNOBSERVED = (60, 200, 60), (0, 220, 255), (40, 40, 230)     # BGR


#: a gripper.evaluate.Detection, taken by its attributes: the report layer imports nothing from gripper
Detected = Any


def _false_colour(values: np.ndarray, nearer_is_higher: bool) -> np.ndarray:
    """Finite values stretched over their 1-99 % range (turbo), unmeasured black."""
    v = np.asarray(values, np.float64)
    ok = np.isfinite(v) & (v != 0) if nearer_is_higher else np.isfinite(v)
    out = np.zeros((*v.shape, 3), np.uint8)
    if not ok.any():
        return out
    lo, hi = np.percentile(v[ok], [1, 99])
    scaled = np.clip((v - lo) / max(hi - lo, 1e-9), 0, 1)
    if nearer_is_higher:
        scaled = 1 - scaled
    grey = np.where(ok, scaled * 255, 0).astype(np.uint8)
    out = cv2.applyColorMap(grey, cv2.COLORMAP_TURBO)
    out[~ok] = 0
    return out


def base_image(det: Detected) -> np.ndarray:
    """The image detection ran on, false colour (BGR): the wall map's relief, else the frame's depth."""
    if det.map is not None:
        return _false_colour(det.map.relief_mm, False)
    if det.geometry is None:
        raise InputError("overlay: the detection keeps no image to draw on")
    return _false_colour(det.geometry.raw.astype(np.float64), True)


def overlay_bgr(det: Detected, scale: int | None = None) -> np.ndarray:
    """Handholds, ids and finger contacts drawn on base_image, enlarged so small maps stay legible."""
    img = base_image(det)
    k = scale or max(1, int(np.ceil(640 / max(img.shape[1], 1))))
    if k > 1:
        img = cv2.resize(img, None, fx=k, fy=k, interpolation=cv2.INTER_NEAREST)
    for h in det.handholds:
        cv2.drawContours(img, [np.asarray(h.contour_px, np.int32) * k], -1, (255, 255, 255), 1, cv2.LINE_AA)
        pts = h.image_px if h.image_px is not None else np.asarray([h.centroid_px])
        c = pts[0] * k
        if np.isfinite(c).all():
            cv2.drawMarker(img, (int(c[0]), int(c[1])), (255, 255, 255), cv2.MARKER_CROSS, 10, 2)
            cv2.putText(img, str(h.id), (int(c[0]) + 6, int(c[1]) - 6), cv2.FONT_HERSHEY_SIMPLEX, 0.6,
                        (255, 255, 255), 2, cv2.LINE_AA)
        for f, p in enumerate(pts[1:]):
            if not h.fit.contact[f] or not np.isfinite(p).all():
                continue
            colour = UNOBSERVED if not h.fit.observed[f] else QUALIFIES if h.metrics.qualifies[f] else FLAT
            cv2.circle(img, (int(p[0] * k), int(p[1] * k)), 4, colour, -1, cv2.LINE_AA)
    return img


def write_png(path: str | Path, bgr: np.ndarray, what: str = "--overlay") -> Path:
    """One picture, in the format its suffix names; the path is checked first (output_paths.image_file, named
    `what` in the error), and a full disk is the OSError of the write itself."""
    p = image_file(Path(path), what)
    ok, encoded = cv2.imencode(p.suffix, bgr)
    if not ok:
        raise InputError(f"{p}: could not encode the picture as {p.suffix} (give a .png path)")
    p.write_bytes(encoded.tobytes())
    return p


def write_stages(det: Detected, folder: str | Path, what: str = "--debug-dir") -> list[Path]:
    """--debug-dir: each stage's image as a PNG (the input, observed mask, local wall, labels, overlay)."""
    d = output_folder(Path(folder), what)
    d.mkdir(parents=True, exist_ok=True)
    out = [write_png(d / "0_input.png", base_image(det), what)]
    g = det.geometry
    if g is not None:
        observed = np.isfinite(g.raw) & (g.raw > 0) if g.raw.dtype.kind == "f" else g.raw > 0
        out.append(write_png(d / "1_observed.png", observed.astype(np.uint8) * 255, what))
        if g.local_wall is not None:
            out.append(write_png(d / "2_local_wall.png", _false_colour(g.local_wall.wall_mm, False), what))
        labels = np.zeros(g.raw.shape, np.uint8)
        for c in g.candidates:
            x, y, w, h = c.region.box
            labels[y : y + h, x : x + w][c.region.mask] = 255
        out.append(write_png(d / "3_candidates.png", labels, what))
    out.append(write_png(d / "4_overlay.png", overlay_bgr(det), what))
    return out
