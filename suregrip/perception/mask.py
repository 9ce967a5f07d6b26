"""Candidate mask (paper eq. 5 with a margin) and its outer contours, one region per handhold."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class Region:
    """One candidate handhold in the image: its outer contour, filled mask within its box, area."""

    contour: np.ndarray           # (K, 1, 2) int32, OpenCV layout
    box: tuple[int, int, int, int]  # x, y, w, h
    mask: np.ndarray              # bool (h, w) within box
    area_px: int


def candidate_mask(relief_mm: np.ndarray, margin_mm: float, median_ksize: int = 5,
                   close_ksize: int = 9) -> np.ndarray:
    """Pixels standing out of the wall by more than margin_mm, cleaned by a median and a closing."""
    return clean_mask((relief_mm > margin_mm).astype(np.uint8) * 255, median_ksize, close_ksize)


def clean_mask(raw: np.ndarray, median_ksize: int = 5, close_ksize: int = 9) -> np.ndarray:
    """The paper's clean-up of the binary mask: a median against speckle, a closing against gaps."""
    if median_ksize > 1:
        raw = cv2.medianBlur(raw, median_ksize)
    if close_ksize > 1:
        kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (close_ksize, close_ksize))
        raw = cv2.morphologyEx(raw, cv2.MORPH_CLOSE, kernel)
    return raw


def find_regions(mask_u8: np.ndarray, min_area_px: int) -> list[Region]:
    """Outer contours of the mask with at least min_area_px pixels inside, largest first."""
    contours, _ = cv2.findContours(mask_u8, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    regions = []
    for c in contours:
        x, y, w, h = cv2.boundingRect(c)
        if w * h < min_area_px:
            continue
        local = np.zeros((h, w), np.uint8)
        cv2.drawContours(local, [c - np.array([x, y], np.int32)], -1, 1, thickness=cv2.FILLED)
        area = int(np.count_nonzero(local))
        if area >= min_area_px:
            regions.append(Region(c, (x, y, w, h), local.astype(bool), area))
    regions.sort(key=lambda r: -r.area_px)
    return regions
