"""The operator's live view: the colour image downscaled, the user's mask and part boxes drawn.

Pure (numpy + OpenCV): bytes in, JPEG bytes out. Composed on the server so that the page gets one
small JPEG (about 10-20 kB at 320x240) per preview, at the rate the service allows.
"""

from __future__ import annotations

import cv2
import numpy as np

from schemas.perception import BBox
from schemas.vocab import PARTS

#: BGR colour of each part's box, in PARTS order (colour-blind-safe palette, Okabe-Ito).
PART_COLOURS = {
    part: colour
    for part, colour in zip(
        PARTS,
        [
            (0, 159, 230),
            (0, 114, 178),
            (178, 114, 0),
            (115, 158, 0),
            (66, 228, 240),
            (167, 121, 204),
            (0, 94, 213),
        ],
        strict=False,
    )
}
MASK_TINT = np.array([255, 180, 60], dtype=np.float32)  # BGR, light blue


def decode_mask(data: bytes) -> np.ndarray:
    """PNG bytes -> (h, w) bool, True = user; ValueError if not an image."""
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise ValueError("mask cannot be decoded")
    return img > 127


def compose(
    bgr: np.ndarray,
    *,
    mask: np.ndarray | None = None,
    parts: dict[str, BBox] | None = None,
    user_box: BBox | None = None,
    width: int = 320,
    quality: int = 70,
) -> bytes:
    """JPEG of ``bgr`` (H, W, 3 uint8) scaled to ``width`` px wide, mask tinted, boxes drawn.

    mask: (h, w) bool at any resolution (resized to the preview). parts / user_box: boxes in
    pixels of ``bgr``.
    """
    if bgr.ndim != 3 or bgr.shape[2] != 3:
        raise ValueError(f"bgr must be (H, W, 3), not {bgr.shape}")
    if width < 16:
        raise ValueError(f"width must be >= 16, not {width}")
    h, w = bgr.shape[:2]
    scale = width / w
    out_h = max(1, round(h * scale))
    small = cv2.resize(bgr, (width, out_h), interpolation=cv2.INTER_AREA)
    if mask is not None and mask.size:
        m = cv2.resize(mask.astype(np.uint8), (width, out_h), interpolation=cv2.INTER_NEAREST) > 0
        blend = small[m].astype(np.float32) * 0.6 + MASK_TINT * 0.4
        small[m] = blend.astype(np.uint8)

    def box(b: BBox, colour, thickness: int) -> None:
        p0 = (int(b.x0 * scale), int(b.y0 * scale))
        p1 = (max(p0[0], int(b.x1 * scale) - 1), max(p0[1], int(b.y1 * scale) - 1))
        cv2.rectangle(small, p0, p1, colour, thickness)

    if user_box is not None:
        box(user_box, (255, 255, 255), 1)
    for part, b in (parts or {}).items():
        box(b, PART_COLOURS.get(part, (255, 255, 255)), 2)
    ok, buf = cv2.imencode(".jpg", small, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise ValueError("preview cannot be encoded")
    return buf.tobytes()


def placeholder(text: str, *, width: int = 320, height: int = 240) -> bytes:
    """A grey JPEG with ``text``, shown before the first frame arrives."""
    img = np.full((height, width, 3), 40, np.uint8)
    cv2.putText(
        img,
        text[:40],
        (10, height // 2),
        cv2.FONT_HERSHEY_SIMPLEX,
        0.5,
        (220, 220, 220),
        1,
        cv2.LINE_AA,
    )
    return cv2.imencode(".jpg", img)[1].tobytes()
