"""What the pipeline gives per frame (`FrameResult`) and per declared static pose
(`StaticPoseModel`); `pipeline` re-exports both."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from schemas.perception import PerceptionState
from schemas.vocab import PARTS

from .ellipsoids import Ellipsoid
from .hold_spread import HoldSpread
from .part_labels import Segmentation
from .persons import PersonDetection
from .static_pose import StaticPoseEvent


@dataclass
class StaticPoseModel:
    """The reverse-tree ellipsoid model of one declared static pose."""

    pose_id: int
    start_frame: int
    declared_frame: int
    end_frame: int | None
    ellipsoids: dict[str, Ellipsoid]
    gravity: np.ndarray
    start_time_s: float = 0.0
    declared_time_s: float = 0.0
    #: The measurements' spread over the kept frames the model combined.
    spread: HoldSpread | None = None
    #: Probability of the level the model reads (its measures' error model), None without one.
    confidence: float | None = None


@dataclass
class FrameResult:
    """One frame's reading; docs/perception.md lists the fields (boxes in pixels, x1/y1
    exclusive; timings_ms per stage)."""

    frame_index: int
    time_s: float
    state: PerceptionState
    persons: list[PersonDetection] = field(default_factory=list)
    user_mask: np.ndarray | None = None
    part_boxes: dict[str, tuple[int, int, int, int] | None] = field(
        default_factory=lambda: {p: None for p in PARTS}
    )
    timings_ms: dict[str, float] = field(default_factory=dict)
    events: list[StaticPoseEvent] = field(default_factory=list)
    static_pose: StaticPoseModel | None = None
    flags: tuple[str, ...] = ()
    segmentation: Segmentation | None = None
    region_classes: list[str] = field(default_factory=list)
    #: Skin regions of the user (for training and debugging): label image over the user's box
    #: (h, w) int32, the kept region ids and their (R, 9) Table II features.
    skin_regions: tuple[np.ndarray, list[int], np.ndarray] | None = None
