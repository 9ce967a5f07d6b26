"""A stored depth frame and the handholds found on it, as a PNG for the live page, drawn on request.

The runner stores every frame (and a map trial's relief map) with its handholds JSON beside it (contracts §4.3);
the page draws from those two files only and never runs detection. Depth is false colour (nearer warmer, no
reading black), each handhold its outline, centroid and id: green when suitable, orange when not.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

SUITABLE, UNSUITABLE = (60, 200, 60), (0, 140, 255)        # BGR
MIN_WIDTH_PX = 480                                          # a small frame is enlarged to stay legible


def _false_colour(depth: np.ndarray) -> np.ndarray:
    d = depth.astype(np.float64)
    ok = np.isfinite(d) & (d > 0)
    if not ok.any():
        return np.zeros((*d.shape, 3), np.uint8)
    lo, hi = np.percentile(d[ok], [1, 99])
    grey = np.where(ok, (1 - np.clip((d - lo) / max(hi - lo, 1e-9), 0, 1)) * 255, 0).astype(np.uint8)
    img = cv2.applyColorMap(grey, cv2.COLORMAP_TURBO)
    img[~ok] = 0
    return img


def frame_png(depth_path: str | Path, handholds_path: str | Path, relief: bool = False) -> bytes:
    """The PNG bytes of one stored frame with its handholds; ValueError when the frame cannot be read. `relief`: the
    file is a terrain map's relief (mm above the wall, one pixel a cell), drawn as a depth with higher nearer."""
    depth = np.load(depth_path, allow_pickle=False)
    if depth.ndim != 2:
        raise ValueError(f"{Path(depth_path).name}: not a 2-D depth frame (shape {depth.shape})")
    if relief:
        r = depth.astype(np.float64)
        seen = np.isfinite(r)
        depth = np.where(seen, (np.nanmax(r) if seen.any() else 0.0) + 1.0 - r, np.nan)   # > 0 where seen
    try:
        holds = json.loads(Path(handholds_path).read_text()).get("handholds") or []
    except (OSError, ValueError):
        holds = []                             # the picture without outlines is still worth showing
    img = _false_colour(depth)
    k = max(1, int(np.ceil(MIN_WIDTH_PX / max(img.shape[1], 1))))
    if k > 1:
        img = cv2.resize(img, None, fx=k, fy=k, interpolation=cv2.INTER_NEAREST)
    for h in holds:
        colour = SUITABLE if h.get("suitable") else UNSUITABLE
        c = np.asarray(h.get("contour_px") or [], float).reshape(-1, 2)
        if len(c):
            cv2.polylines(img, [np.round(c * k).astype(np.int32)], True, colour, 2, cv2.LINE_AA)
        u, v = (float(x) for x in (h.get("centroid_px") or (np.nan, np.nan)))
        if np.isfinite([u, v]).all():
            p = (int(u * k), int(v * k))
            cv2.drawMarker(img, p, (255, 255, 255), cv2.MARKER_CROSS, 12, 2)
            ident = h.get("table_id") if h.get("table_id") is not None else h.get("id")
            cv2.putText(img, f"#{ident}", (p[0] + 7, p[1] - 7), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 2,
                        cv2.LINE_AA)
    ok, png = cv2.imencode(".png", img)
    if not ok:
        raise ValueError("could not encode the frame as PNG")
    return png.tobytes()
