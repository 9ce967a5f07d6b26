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


def _binary_median(mask: np.ndarray, ksize: int, value: int) -> np.ndarray:
    """cv2.medianBlur of a 0/value image, as a box count: the median is set when most of the box is.

    Identical to the median filter (same replicated border) on a two-valued image, and several
    times faster: a running box sum instead of a sort per pixel. For 0/255 and ksize <= 15 the
    rounded box mean lies above 127 exactly when more than half the box is set.
    """
    if value == 255 and ksize <= 15:
        mean = cv2.blur(mask, (ksize, ksize), borderType=cv2.BORDER_REPLICATE)
        cv2.threshold(mean, 127, 255, cv2.THRESH_BINARY, dst=mean)
        return mean
    ones = cv2.threshold(mask, 0, 1, cv2.THRESH_BINARY)[1]
    depth = cv2.CV_8U if ksize * ksize <= 255 else cv2.CV_16U
    count = cv2.boxFilter(ones, depth, (ksize, ksize), normalize=False, borderType=cv2.BORDER_REPLICATE)
    return (count > ksize * ksize // 2).astype(np.uint8) * np.uint8(value)


def clean_binary_mask(mask_u8: np.ndarray, median_ksize: int = 5, close_ksize: int = 9) -> np.ndarray:
    """The paper's clean-up of a 0/255 mask: a median against speckle (as a box count), a closing against gaps."""
    if median_ksize > 1:
        mask_u8 = _binary_median(mask_u8, median_ksize, 255)
    if close_ksize > 1:
        kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (close_ksize, close_ksize))
        # in place when the median already made a fresh image (one frame-sized buffer fewer)
        in_place = mask_u8 if median_ksize > 1 else None
        mask_u8 = cv2.morphologyEx(mask_u8, cv2.MORPH_CLOSE, kernel, dst=in_place)
    return mask_u8


def find_regions(mask_u8: np.ndarray, min_area_px: int, offset: tuple[int, int] = (0, 0)) -> list[Region]:
    """Outer contours of the mask with at least min_area_px pixels inside, largest first.

    offset: where the mask's first pixel lies in the image the regions are to describe.
    """
    contours, _ = cv2.findContours(mask_u8, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE, offset=offset)
    regions = [r for c in contours if (r := filled_region(c, min_area_px)) is not None]
    regions.sort(key=lambda r: -r.area_px)
    return regions


def filled_region(contour: np.ndarray, min_area_px: int) -> Region | None:
    """The region inside an outer contour (filled, holes and all), None if under min_area_px pixels."""
    x, y, w, h = cv2.boundingRect(contour)
    if w * h < min_area_px:           # the box bounds the area: no fill needed to reject it
        return None
    local = np.zeros((h, w), np.uint8)
    cv2.drawContours(local, [contour], -1, 1, thickness=cv2.FILLED, offset=(-x, -y))
    area = cv2.countNonZero(local)
    return Region(contour, (x, y, w, h), local.view(bool), area) if area >= min_area_px else None


def clean_regions(mask_u8: np.ndarray, median_ksize: int, close_ksize: int, min_area_px: int) -> list[Region]:
    """find_regions(clean_binary_mask(mask_u8, ...)), on the part of the frame the mask's pixels can reach.

    A few holds on a board set a fifth of the frame; off the box around them the clean-up has only
    zeros to work on. The box is grown so that neither filter can tell it from the frame: the
    median's replicated border then repeats zeros, the closing's dilation cannot reach the box's
    edge, and where its erosion would read past the edge the dilation left zeros to read inside.
    Same regions as on the whole frame.
    """
    x, y, w, h = cv2.boundingRect(mask_u8)
    if w == 0:
        return []
    height, width = mask_u8.shape
    pad = max(median_ksize, 1) // 2 + 2 * (max(close_ksize, 1) // 2) + 2
    x0, y0 = max(x - pad, 0), max(y - pad, 0)
    x1, y1 = min(x + w + pad, width), min(y + h + pad, height)
    if (x0, y0, x1, y1) != (0, 0, width, height):
        # a copy, so no filter can look past the box into the frame around it
        mask_u8 = mask_u8[y0:y1, x0:x1].copy()
    return find_regions(clean_binary_mask(mask_u8, median_ksize, close_ksize), min_area_px, offset=(x0, y0))
