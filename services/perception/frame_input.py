"""The frame the pipeline accepts: one colour and one depth image of the stream's size."""

from __future__ import annotations

import cv2
import numpy as np


def checked_frame(
    color_bgr: np.ndarray, depth_mm: np.ndarray, shape: tuple[int, int]
) -> tuple[np.ndarray, np.ndarray] | str:
    """(colour (H, W, 3) uint8 BGR, depth (H, W) uint16 mm) for `shape` (H, W), other dtypes
    converted (colour clipped to 0..255), or the state that says why the frame is unusable:
    "bad_resolution", or "empty_depth" when under 1 % of the depth pixels have a reading."""
    depth = np.asarray(depth_mm)
    color = np.asarray(color_bgr)
    if depth.shape != shape or color.shape[:2] != shape or color.ndim != 3:
        return "bad_resolution"
    if depth.dtype != np.uint16:
        depth = depth.astype(np.uint16)
    if color.dtype != np.uint8:
        color = np.clip(color, 0, 255).astype(np.uint8)
    if cv2.countNonZero(depth) < 0.01 * depth.size:
        return "empty_depth"
    return color, depth
