"""What every body-part segmenter of the pipeline takes and gives (the pipeline's segmentation
stage is pluggable: the paper's skin-region method, a learned per-pixel classifier, or, for
evaluation only, the synthetic world's own part labels).

A segmenter sees one frame's user (`UserView`) and returns its seven-part labels on the grid
the pipeline asks for (`UserView.scale`), so the hold model downstream gets the same shapes
whichever method ran.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from .body_model import BodyModel
from .part_labels import Segmentation
from .persons import HeadShoulders
from .stage_timing import stage_timer


@dataclass(frozen=True)
class UserView:
    """One frame's user, as the stages before segmentation found them.

    color: (H, W, 3) uint8 BGR, the whole frame; depth_mm: (H, W) uint16 millimetres, the whole
    frame; box: the user's box (x0, y0, x1, y1) in pixels; user_mask: (y1 - y0, x1 - x0) bool
    over the box; points: (y1 - y0, x1 - x0, 3) float32 camera-frame metres over the box, NaN
    without a reading; head: the head-and-shoulders fit (full-resolution pixels); body: the
    anthropometric body model (camera frame, metres); median_depth_m: the user's median depth;
    fx, fy: focal lengths in pixels; scale: the grid the labels must be returned on (labels[r, c]
    covers box pixels (k r .. k r + k, k c .. k c + k)).
    """

    frame_index: int
    time_s: float
    color: np.ndarray
    depth_mm: np.ndarray
    box: tuple[int, int, int, int]
    user_mask: np.ndarray
    points: np.ndarray
    head: HeadShoulders
    body: BodyModel
    median_depth_m: float
    fx: float
    fy: float
    scale: int


@dataclass
class PartSegmentation:
    """A segmenter's answer: the labels (`Segmentation` on the view's grid), and for the
    skin-region method the classes of its regions and the regions themselves (debugging and
    training of the region classifier: label image over the box, kept ids, (R, F) features)."""

    segmentation: Segmentation
    region_classes: list[str] = field(default_factory=list)
    skin_regions: tuple[np.ndarray, list[int], np.ndarray] | None = None


@runtime_checkable
class PartSegmenter(Protocol):
    """Labels the user's pixels with the seven parts. `name` is what reports call the method;
    `segment` may add its own sub-stage timings (ms) to `timings_ms` under schemas.vocab STAGES
    names."""

    name: str

    def segment(self, view: UserView, timings_ms: dict[str, float]) -> PartSegmentation: ...


class GridLabelSegmenter:
    """Base of the segmenters that only label pixels (no skin regions): a subclass gives
    ``labels(view) -> (h, w) uint8`` on the view's grid, and this wraps them as the stage's
    answer, timed under "segmentation"."""

    def labels(self, view: UserView) -> np.ndarray:
        raise NotImplementedError

    def segment(self, view: UserView, timings_ms: dict[str, float]) -> PartSegmentation:
        with stage_timer(timings_ms, "segmentation"):
            seg = Segmentation(view.box, self.labels(view), [], scale=view.scale)
        return PartSegmentation(seg)
