"""The seven-part label image every segmenter returns, and its part boxes.

Labels are 1 + the index of the part in schemas.vocab PARTS (0 = none), on the user's box,
possibly on a subsampled grid (`Segmentation.scale`).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from schemas.vocab import PARTS

#: Label value of each part.
LABEL = {p: i + 1 for i, p in enumerate(PARTS)}


@dataclass
class Segmentation:
    """labels (h, w) uint8 over the user's box `box` (x0, y0, x1, y1), on a grid subsampled by
    `scale`: 1 + PARTS index, 0 = none. region_classes: the class of every kept skin region."""

    box: tuple[int, int, int, int]
    labels: np.ndarray
    region_classes: list[str]
    scale: int = 1  # labels[r, c] covers image pixels (y0 + k r .. +k, x0 + k c .. +k)

    def part_boxes(self) -> dict[str, tuple[int, int, int, int] | None]:
        out: dict[str, tuple[int, int, int, int] | None] = {}
        x0, y0 = self.box[0], self.box[1]
        for part, lab in LABEL.items():
            m = (self.labels == lab).view(np.uint8)
            if cv2.countNonZero(m) < 8:
                out[part] = None
            else:
                bx, by, bw, bh = cv2.boundingRect(m)
                k = self.scale
                out[part] = (
                    k * bx + x0,
                    k * by + y0,
                    min(k * (bx + bw) + x0, self.box[2]),
                    min(k * (by + bh) + y0, self.box[3]),
                )
        return out

    def part_extents(
        self, trim: float = 0.05
    ) -> dict[str, tuple[float, float, float, float] | None]:
        """Each part's robust extent in image pixels (x0, y0, x1, y1), floats: the `trim` and
        1 - `trim` quantiles of its labelled cells' columns and rows (the cells' far edges for
        x1, y1), None under 8 cells. Unlike `part_boxes`, a few stray cells far from the part
        (speckle of a segmentation) do not move it: they shift a full box by the part's width
        from one frame to the next, which reads as movement. trim 0 gives the full box."""
        if not 0.0 <= trim < 0.5:
            raise ValueError(f"trim must be in [0, 0.5), got {trim!r}")
        lab = self.labels
        h, w = lab.shape
        n = len(LABEL) + 1
        v = np.minimum(lab, n - 1).astype(np.intp)
        # Per-label column and row histograms in two bincounts, not one pass per part.
        cols = np.bincount((v * w + np.arange(w)[None, :]).ravel(), minlength=n * w).reshape(n, w)
        rows = np.bincount((v * h + np.arange(h)[:, None]).ravel(), minlength=n * h).reshape(n, h)
        x0, y0, k = self.box[0], self.box[1], self.scale
        out: dict[str, tuple[float, float, float, float] | None] = {}
        for part, value in LABEL.items():
            total = int(cols[value].sum())
            if total < 8:
                out[part] = None
                continue
            xa, xb = _quantile_cells(cols[value], total, trim)
            ya, yb = _quantile_cells(rows[value], total, trim)
            out[part] = (
                float(k * xa + x0),
                float(k * ya + y0),
                float(min(k * (xb + 1) + x0, self.box[2])),
                float(min(k * (yb + 1) + y0, self.box[3])),
            )
        return out

    def full_labels(self) -> np.ndarray:
        """Labels over the full-resolution box, (y1 - y0, x1 - x0) uint8."""
        x0, y0, x1, y1 = self.box
        lab = self.labels
        if self.scale > 1:
            lab = np.repeat(np.repeat(lab, self.scale, axis=0), self.scale, axis=1)
        return lab[: y1 - y0, : x1 - x0]


def _quantile_cells(hist: np.ndarray, total: int, trim: float) -> tuple[int, int]:
    """The first and last cell index of a histogram's central 1 - 2 trim of its counts."""
    c = np.cumsum(hist)
    cut = trim * total
    lo = int(np.searchsorted(c, cut, side="right"))
    hi = int(np.searchsorted(c, total - cut, side="left"))
    return lo, max(hi, lo)
