"""The oracle segmentation: the synthetic world's own part labels in place of the paper's method.

For evaluation only (`accessibot eval --segmentation truth`): it runs the same hold model and
rules as the pipeline on part masks that are exactly right, so the score it gives is the ceiling
of the geometric back end, and the gap to the paper's segmentation is what segmentation loses.

It knows nothing but the label images: `labels_of(frame_index)` returns the frame's (H, W)
uint8 truth labels (indices into schemas.vocab.TRUTH_LABELS, 1..7 being PARTS) or None.
Labels are kept only on the user's mask inside the user's box, as the pipeline's own
segmentation is, and returned on the view's grid (every `scale`-th pixel of the box).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable

import numpy as np

from schemas.vocab import PARTS

from .part_labels import Segmentation
from .part_segmenter import PartSegmentation, UserView

log = logging.getLogger(__name__)

LabelSource = Callable[[int], "np.ndarray | None"]
#: The hold model's weight of the upper arms' line (stage_config.HoldConfig.shoulder_weight) on
#: these masks: the line helps a segmentation that flattens a twisted chest at an arm, but on
#: exact masks the chest's own surface reads the upper trunk better and the line only adds the
#: arms' pose (an arm raised, crossed or swung forward moves its centre off the shoulder): on
#: development seed 1900 (57 labelled holds, coder's timing) 0.5 reads the upper trunk's class on
#: 94.7 % of the holds and 0 on 98.2 % (docs/nisa.md, "Upper trunk on exact part masks").
SHOULDER_WEIGHT = 0.0


class TruthSegmenter:
    """A PartSegmenter over given truth labels. labels_of: frame index -> (H, W) uint8 or None
    (a frame without labels gets an empty segmentation)."""

    name = "oracle"

    def __init__(self, labels_of: LabelSource) -> None:
        if not callable(labels_of):
            raise TypeError(f"labels_of: {labels_of!r} is not callable")
        self.labels_of = labels_of
        self.missing = 0  # frames whose labels were absent or of the wrong size

    def segment(self, view: UserView, timings_ms: dict[str, float]) -> PartSegmentation:
        t0 = time.perf_counter()
        x0, y0, x1, y1 = view.box
        k = view.scale
        shape = ((y1 - y0 + k - 1) // k, (x1 - x0 + k - 1) // k)
        full = self.labels_of(view.frame_index)
        if full is None or np.shape(full) != view.depth_mm.shape:
            if self.missing == 0:
                log.warning(
                    "frame %d: no truth labels of the frame's size; empty segmentation",
                    view.frame_index,
                )
            self.missing += 1
            labels = np.zeros(shape, np.uint8)
        else:
            crop = np.asarray(full)[y0:y1, x0:x1]
            # the other truth labels (hair, neck, hands, legs, ...) are no model part
            keep = (crop >= 1) & (crop <= len(PARTS)) & view.user_mask
            labels = np.where(keep, crop, 0).astype(np.uint8)[::k, ::k]
        seg = Segmentation(view.box, np.ascontiguousarray(labels), [], scale=k)
        timings_ms["segmentation"] = (
            timings_ms.get("segmentation", 0.0) + (time.perf_counter() - t0) * 1e3
        )
        return PartSegmentation(seg)
