"""Training and held-out frames for the learned part segmenters, from the synthetic world.

Each frame goes through the pipeline's own stages up to the segmentation (background, persons,
head-and-shoulders, body model), so a segmenter learns on exactly the `UserView` it sees live;
the world's per-pixel truth labels over the user's box, on the view's grid, are the targets.
Only training and evaluation read those labels.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from schemas.vocab import PARTS, TRUTH_LABELS

from .part_segmenter import PartSegmentation, UserView
from .segmentation import Segmentation

#: The classes a segmenter learns: the truth labels of the user's own body (0 = anything else:
#: room, furniture, another person). The seven PARTS are classes 1..7, as in the output.
CLASSES: tuple[str, ...] = TRUTH_LABELS[: TRUTH_LABELS.index("legs") + 1]
_TO_CLASS = np.array([i if i < len(CLASSES) else 0 for i in range(256)], np.uint8)


def grid_shape(view: UserView) -> tuple[int, int]:
    x0, y0, x1, y1 = view.box
    k = view.scale
    return (y1 - y0 + k - 1) // k, (x1 - x0 + k - 1) // k


class _Capture:
    """A segmenter that keeps the view it is given and labels nothing."""

    name = "capture"

    def __init__(self) -> None:
        self.view: UserView | None = None

    def segment(self, view: UserView, timings_ms: dict[str, float]) -> PartSegmentation:
        self.view = view
        return PartSegmentation(
            Segmentation(view.box, np.zeros(grid_shape(view), np.uint8), [], scale=view.scale)
        )


@dataclass
class LabelledView:
    """A view and its truth: `classes` (h, w) uint8 CLASSES index on the view's grid."""

    seed: int
    frame: int
    view: UserView
    classes: np.ndarray


def labelled_views(
    seeds: list[int],
    *,
    frames_per_seed: int,
    variety: bool = True,
    seconds: float = 40.0,
    fps: float = 30.0,
    seg_scale: int = 2,
) -> Iterator[LabelledView]:
    """Views of `frames_per_seed` frames spread over each seed's session (seeded offsets)."""
    from services.sensor.world import SyntheticWorld

    from .pipeline import PerceptionPipeline

    for seed in seeds:
        world = SyntheticWorld(seed=int(seed), fps=fps, seconds=seconds, variety=variety)
        cap = _Capture()
        pipe = PerceptionPipeline(
            world.intrinsics,
            fps=fps,
            gravity=world.gravity,
            segmenter=cap,
            bg_update_rows=0,
            seg_scale=seg_scale,
        )
        pipe.set_background(world.background_frames(6))
        rng = np.random.default_rng([int(seed), 41])
        n = len(world)
        idx = np.linspace(0, n - 1, frames_per_seed, endpoint=False).astype(int)
        idx = np.minimum(idx + rng.integers(0, max(n // frames_per_seed, 1), len(idx)), n - 1)
        for i in idx:
            fr = world.render(int(i))
            cap.view = None
            pipe.process(fr.color_bgr, fr.depth_mm, frame_index=int(i), time_s=fr.time_s)
            v = cap.view
            if v is None:
                continue
            x0, y0, x1, y1 = v.box
            k = v.scale
            yield LabelledView(int(seed), int(i), v, _TO_CLASS[fr.labels[y0:y1:k, x0:x1:k]])


def part_labels(classes: np.ndarray) -> np.ndarray:
    """CLASSES indices -> output labels (1..7 = PARTS, 0 = none)."""
    return np.where(classes <= len(PARTS), classes, 0).astype(np.uint8)


def part_iou(pred: np.ndarray, truth: np.ndarray, mask: np.ndarray) -> dict[str, tuple[int, int]]:
    """Per part (intersection, union) pixel counts of predicted vs true part labels (1..7)
    inside `mask`; sum them over frames for a pooled IoU."""
    out = {}
    for j, p in enumerate(PARTS, start=1):
        a, b = (pred == j) & mask, (truth == j) & mask
        out[p] = (int((a & b).sum()), int((a | b).sum()))
    return out


def sample_pixels(
    classes: np.ndarray, mask: np.ndarray, n: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Up to n (rows, cols) of `mask`, drawn without replacement, P ~ class frequency^-1/2."""
    rows, cols = np.nonzero(mask)
    if len(rows) <= n:
        return rows, cols
    y = classes[rows, cols]
    freq = np.bincount(y, minlength=len(CLASSES)).astype(float)
    w = 1.0 / np.sqrt(freq[y])
    pick = rng.choice(len(rows), n, replace=False, p=w / w.sum())
    return rows[pick], cols[pick]
