"""Overlay pictures like the paper's Fig. 5: segmentation colours, part boxes, ellipsoids."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import cv2
import numpy as np

from schemas.vocab import PARTS
from services.geometry.camera import Intrinsics

from .results import FrameResult

#: BGR colour per part (same order as PARTS).
PART_COLOURS = {
    "head": (0, 215, 255),
    "upper_trunk": (255, 80, 0),
    "lower_trunk": (160, 40, 120),
    "left_upper_arm": (0, 200, 0),
    "left_lower_arm": (120, 255, 120),
    "right_upper_arm": (0, 0, 230),
    "right_lower_arm": (130, 130, 255),
}


def render_debug_image(
    color_bgr: np.ndarray,
    result: FrameResult,
    intrinsics: Intrinsics | Mapping,
    *,
    alpha: float = 0.45,
) -> np.ndarray:
    """(H, W, 3) uint8 overlay of a FrameResult on its colour frame; intrinsics: an Intrinsics
    or a mapping with its keys (pixels)."""
    camera = Intrinsics.from_mapping(intrinsics)
    img = np.asarray(color_bgr, np.uint8).copy()
    seg = result.segmentation
    if seg is not None:
        x0, y0, x1, y1 = seg.box
        over = img[y0:y1, x0:x1].astype(np.float32)
        full = seg.full_labels()
        for i, part in enumerate(PARTS):
            m = full == i + 1
            over[m] = (1 - alpha) * over[m] + alpha * np.array(PART_COLOURS[part], np.float32)
        img[y0:y1, x0:x1] = over.astype(np.uint8)
    elif result.user_mask is not None:
        m = result.user_mask
        img[m] = (0.6 * img[m] + 0.4 * np.array([255, 255, 0])).astype(np.uint8)
    for part, b in (result.part_boxes or {}).items():
        if b is not None:
            cv2.rectangle(img, (b[0], b[1]), (b[2] - 1, b[3] - 1), PART_COLOURS[part], 1)
    for p in result.persons:
        x0, y0, x1, y1 = p.bbox
        cv2.rectangle(
            img, (x0, y0), (x1 - 1, y1 - 1), (255, 255, 255) if p.is_user else (128, 128, 128), 1
        )
        cv2.putText(
            img,
            f"{p.distance_m:.2f} m",
            (x0, max(10, y0 - 3)),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.4,
            (255, 255, 255),
            1,
            cv2.LINE_AA,
        )
    sp = result.static_pose
    if sp is not None:
        t = np.linspace(0, 2 * np.pi, 48)
        for part, e in sp.ellipsoids.items():
            col = PART_COLOURS[part]
            for i, j in ((0, 1), (0, 2), (1, 2)):
                ring = (
                    e.center
                    + np.outer(np.cos(t) * e.axes[i], e.rotation[:, i])
                    + np.outer(np.sin(t) * e.axes[j], e.rotation[:, j])
                )
                uv = camera.project(ring).astype(np.int32)
                cv2.polylines(img, [uv], True, col, 1, cv2.LINE_AA)
    cv2.putText(
        img,
        f"#{result.frame_index} {result.state}",
        (4, img.shape[0] - 6),
        cv2.FONT_HERSHEY_SIMPLEX,
        0.45,
        (255, 255, 255),
        1,
        cv2.LINE_AA,
    )
    return img


def write_debug_image(
    path: str | Path, color_bgr: np.ndarray, result: FrameResult, intrinsics: Intrinsics | Mapping
) -> Path:
    """Write the overlay of `result` to `path` (PNG/JPG by suffix); returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), render_debug_image(color_bgr, result, intrinsics)):
        raise ValueError(f"path: cannot write image {path}")
    return path
