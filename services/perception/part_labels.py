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

    def full_labels(self) -> np.ndarray:
        """Labels over the full-resolution box, (y1 - y0, x1 - x0) uint8."""
        x0, y0, x1, y1 = self.box
        lab = self.labels
        if self.scale > 1:
            lab = np.repeat(np.repeat(lab, self.scale, axis=0), self.scale, axis=1)
        return lab[: y1 - y0, : x1 - x0]
