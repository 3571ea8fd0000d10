"""Pixel IoU of a part segmentation against the synthetic world's truth labels, pooled.

Pooled over frames and over the whole image: per part, the sum over frames of the pixels both
label as that part, divided by the sum of the pixels either does. A frame where the pipeline
found no user still counts (its truth pixels are all union, no intersection). Truth labels are
indices into schemas.vocab.TRUTH_LABELS; only 1..7 (PARTS) are parts, the rest count as none.
"""

from __future__ import annotations

import numpy as np

from schemas.vocab import PARTS

_N = len(PARTS) + 1  # 0 = no part


class PartIoU:
    """Accumulates per-part intersections and unions over frames."""

    def __init__(self) -> None:
        self.intersection = np.zeros(len(PARTS), np.int64)
        self.union = np.zeros(len(PARTS), np.int64)
        self.frames = 0

    def add(self, predicted: np.ndarray | None, truth: np.ndarray) -> None:
        """predicted: (H, W) labels 0..7 over the whole image (None: no segmentation this frame);
        truth: (H, W) uint8 TRUTH_LABELS indices."""
        t = np.asarray(truth)
        t = np.where(t < _N, t, 0).astype(np.int64)
        p = np.zeros_like(t) if predicted is None else np.asarray(predicted).astype(np.int64)
        if p.shape != t.shape:
            raise ValueError(f"predicted {p.shape} and truth {t.shape} differ in shape")
        p = np.where(p < _N, p, 0)
        conf = np.bincount((p * _N + t).ravel(), minlength=_N * _N).reshape(_N, _N)
        diag = np.diag(conf)[1:]
        self.intersection += diag
        self.union += conf.sum(axis=0)[1:] + conf.sum(axis=1)[1:] - diag
        self.frames += 1

    def result(self) -> dict[str, float] | None:
        """Part -> IoU (0..1) and "mean" over the parts seen; None before any frame."""
        if not self.frames:
            return None
        out = {
            part: float(i / u)
            for part, i, u in zip(PARTS, self.intersection, self.union, strict=False)
            if u > 0
        }
        if out:
            out["mean"] = float(np.mean(list(out.values())))
        return out


def full_image_labels(segmentation, shape: tuple[int, int]) -> np.ndarray | None:
    """A pipeline Segmentation's labels over the whole (H, W) image, or None."""
    if segmentation is None:
        return None
    out = np.zeros(shape, np.uint8)
    x0, y0 = segmentation.box[:2]
    full = segmentation.full_labels()
    out[y0 : y0 + full.shape[0], x0 : x0 + full.shape[1]] = full
    return out
