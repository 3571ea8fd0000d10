"""The five normalised skin-region features of Table II (9 numbers per region).

Per region i of R regions: area share N_i / sum N (1); centroid (x, y) normalised (2); perimeter
share P_i / sum P (1); eccentricity sqrt(1 - b^2/a^2) of the ellipse with the region's second
moments (1); the bounding box's two opposite vertices, normalised (4).

Normalisation frame: the paper divides pixel coordinates by the image size (T_x, T_y). With
`ref_box` (x0, y0, x1, y1) the coordinates are taken relative to that box instead (the user's
bounding box), which makes the features independent of where the person stands; the region model
records which frame it was trained with.
"""

from __future__ import annotations

import cv2
import numpy as np

FEATURE_NAMES = (
    "area",
    "cx",
    "cy",
    "perimeter",
    "eccentricity",
    "x_min",
    "y_min",
    "x_max",
    "y_max",
)

_CROSS = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))


def perimeter_pixels(region: np.ndarray) -> int:
    """Pixels of `region` ((h, w) bool) with a 4-neighbour outside it (image border counts)."""
    m = np.pad(region.astype(np.uint8), 1)
    inner = cv2.erode(m, _CROSS, borderType=cv2.BORDER_CONSTANT, borderValue=0)
    return int(np.count_nonzero(m & ~inner.astype(bool)))


def eccentricity(region: np.ndarray) -> float:
    """sqrt(1 - b^2/a^2) of the moment ellipse of `region`; 0 for a disc, -> 1 for a line."""
    m = cv2.moments(region.astype(np.uint8), binaryImage=True)
    if m["m00"] <= 0:
        return 0.0
    mu20, mu02, mu11 = m["mu20"] / m["m00"], m["mu02"] / m["m00"], m["mu11"] / m["m00"]
    common = np.sqrt(((mu20 - mu02) / 2.0) ** 2 + mu11**2)
    l1 = (mu20 + mu02) / 2.0 + common
    l2 = (mu20 + mu02) / 2.0 - common
    if l1 <= 0:
        return 0.0
    return float(np.sqrt(max(0.0, 1.0 - max(l2, 0.0) / l1)))


def region_features(
    labels: np.ndarray,
    ids: list[int] | np.ndarray,
    *,
    image_size: tuple[int, int] | None = None,
    ref_box: tuple[int, int, int, int] | None = None,
    stats: np.ndarray | None = None,
) -> np.ndarray:
    """Features (R, 9) float64 of regions `ids` in the label image `labels` ((H, W) int).

    image_size : (T_x, T_y); default labels' (W, H). ref_box : normalise relative to this box.
    Pixel coordinates are pixel centres (x = column index). stats : the (n, 5) array of
    cv2.connectedComponentsWithStats for `labels`, to work on each region's box only (faster).
    """
    ids = list(ids)
    h, w = labels.shape
    tx, ty = image_size if image_size is not None else (w, h)
    if ref_box is not None:
        ox, oy = float(ref_box[0]), float(ref_box[1])
        tx, ty = float(max(ref_box[2] - ref_box[0], 1)), float(max(ref_box[3] - ref_box[1], 1))
    else:
        ox, oy = 0.0, 0.0
    rows = []
    for i in ids:
        if stats is not None:
            bx, by, bw, bh = (int(v) for v in stats[i, :4])
            ys, xs = np.nonzero(labels[by : by + bh, bx : bx + bw] == i)
            ys = ys + by
            xs = xs + bx
        else:
            ys, xs = np.nonzero(labels == i)
        if xs.size == 0:
            rows.append([0.0] * 9)
            continue
        x0, x1, y0, y1 = xs.min(), xs.max(), ys.min(), ys.max()
        sub = labels[y0 : y1 + 1, x0 : x1 + 1] == i
        rows.append(
            [
                float(xs.size),
                (xs.mean() - ox) / tx,
                (ys.mean() - oy) / ty,
                float(perimeter_pixels(sub)),
                eccentricity(sub),
                (x0 - ox) / tx,
                (y0 - oy) / ty,
                (x1 - ox) / tx,
                (y1 - oy) / ty,
            ]
        )
    f = np.asarray(rows, dtype=np.float64).reshape(-1, 9)
    if f.shape[0]:
        f[:, 0] /= max(f[:, 0].sum(), 1.0)
        f[:, 3] /= max(f[:, 3].sum(), 1.0)
    return f


CONTEXT_NAMES = ("head_overlap", "depth_offset_m")


def context_features(
    labels: np.ndarray,
    ids: list[int] | np.ndarray,
    head_mask: np.ndarray,
    depth_m: np.ndarray,
    user_depth_m: float,
    *,
    stats: np.ndarray | None = None,
) -> np.ndarray:
    """Two features beyond Table II, (R, 2): the share of the region inside the head prior (the
    ellipse under the head-and-shoulders fit), and the region's median depth minus the user's (m,
    clipped to +-1; NaN depth ignored). Offered to the classifier search as a second feature
    set; whether they help is measured there (models/regions-v1.md: within noise so far)."""
    out = np.zeros((len(ids), 2))
    for k, i in enumerate(ids):
        if stats is not None:
            bx, by, bw, bh = (int(v) for v in stats[i, :4])
            win = (slice(by, by + bh), slice(bx, bx + bw))
        else:
            win = (slice(None), slice(None))
        m = labels[win] == i
        n = int(m.sum())
        if n == 0:
            continue
        out[k, 0] = float(np.count_nonzero(m & head_mask[win])) / n
        z = depth_m[win][m]
        z = z[np.isfinite(z)]
        out[k, 1] = float(np.clip(np.median(z) - user_depth_m, -1, 1)) if z.size else 0.0
    return out
