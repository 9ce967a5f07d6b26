"""Depth image to handhold candidates: wall, mask, contours, centroids, sections (pure numpy / OpenCV)."""
