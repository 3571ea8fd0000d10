"""The body-model stage: the user found among the persons, as the part segmenter sees them
(a part_segmenter.UserView: the user's points, head top and anthropometric body model)."""

from __future__ import annotations

from dataclasses import asdict

import numpy as np

from services.geometry.camera import Intrinsics

from .body_model import init_body_model
from .head_shoulders import head_top_point
from .part_segmenter import UserView
from .persons import PersonDetection
from .stage_config import BodyModelConfig


def user_view(
    color: np.ndarray,
    depth: np.ndarray,
    user: PersonDetection,
    user_mask: np.ndarray,
    *,
    frame_index: int,
    time_s: float,
    camera: Intrinsics,
    down: np.ndarray,
    floor_m: float | None,
    config: BodyModelConfig,
    seg_scale: int,
) -> UserView:
    """The user's view of one frame: color (H, W, 3) uint8 BGR and depth (H, W) uint16 mm, the
    whole frame; user_mask (H, W) bool; down the (3,) unit vertical and floor_m the floor's
    distance (m, or None), both in the camera frame; seg_scale the labels' grid (pixels)."""
    box = user.bbox
    hs = user.head
    umask = user_mask[box[1] : box[3], box[0] : box[2]]
    pts = camera.backproject(depth, box)
    head_top = head_top_point(pts, umask, hs, box, camera, **asdict(config))
    body = init_body_model(
        head_top,
        gravity=down,
        floor_m=floor_m,
        shoulder_drop_m=(hs.shoulder_y - hs.top_y) * head_top[2] / camera.fy,
        shoulder_width_m=None,
    )
    return UserView(
        frame_index,
        time_s,
        color,
        depth,
        box,
        umask,
        pts,
        hs,
        body,
        float(user.median_depth_m),
        camera.fx,
        camera.fy,
        seg_scale,
    )
