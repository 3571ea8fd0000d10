"""Skin colour detection in YCbCr (paper III.C.2, after Chai & Ngan 1999).

The fixed rule keeps pixels whose chroma lies in a published box (Cb 77-127, Cr 133-173). The
adaptive rule fits a Gaussian in (Cb, Cr) to the user's own face skin (fixed-rule pixels inside a
seed region, e.g. the head found by the head-and-shoulders fit) and keeps pixels within a
Mahalanobis radius of it, which follows the person's skin tone and the scene's lighting.
"""

from __future__ import annotations

import cv2
import numpy as np

#: Chai-Ngan chroma box, (Cb, Cr) ranges inclusive.
CHAI_NGAN = {"cb_min": 77, "cb_max": 127, "cr_min": 133, "cr_max": 173}


def _check_bgr(bgr: np.ndarray) -> np.ndarray:
    bgr = np.asarray(bgr)
    if bgr.dtype != np.uint8:
        raise ValueError(f"bgr: expected uint8, got {bgr.dtype}")
    if bgr.ndim == 2 and bgr.shape[1] == 3:  # (N, 3) pixel list
        return bgr[:, None, :]
    if bgr.ndim != 3 or bgr.shape[2] != 3:
        raise ValueError(f"bgr: expected (H, W, 3), got shape {bgr.shape}")
    return bgr


def skin_mask(
    bgr: np.ndarray,
    *,
    cb_min: int = 77,
    cb_max: int = 127,
    cr_min: int = 133,
    cr_max: int = 173,
    ycrcb: np.ndarray | None = None,
) -> np.ndarray:
    """Fixed YCbCr range rule.

    bgr : (H, W, 3) uint8 (or (N, 3) uint8 pixel list). Returns (H, W) bool (or (N,) bool).
    ycrcb : the image already converted (cv2.COLOR_BGR2YCrCb), to skip the conversion.
    """
    for name, v in (("cb_min", cb_min), ("cb_max", cb_max), ("cr_min", cr_min), ("cr_max", cr_max)):
        if not 0 <= v <= 255:
            raise ValueError(f"{name}: must be in 0..255, got {v}")
    if cb_min > cb_max:
        raise ValueError(f"cb_min: {cb_min} exceeds cb_max {cb_max}")
    if cr_min > cr_max:
        raise ValueError(f"cr_min: {cr_min} exceeds cr_max {cr_max}")
    flat = np.asarray(bgr).ndim == 2
    img = _check_bgr(bgr)
    ycrcb = cv2.cvtColor(img, cv2.COLOR_BGR2YCrCb) if ycrcb is None else ycrcb  # Y, Cr, Cb
    mask = cv2.inRange(ycrcb, (0, cr_min, cb_min), (255, cr_max, cb_max)) > 0
    return mask[:, 0] if flat else mask


def fit_skin_gaussian(
    bgr: np.ndarray,
    seed_mask: np.ndarray,
    *,
    min_pixels: int = 30,
    ycrcb: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray] | None:
    """Mean (2,) and covariance (2, 2) of (Cb, Cr) over fixed-rule skin inside `seed_mask`.

    Returns None when fewer than `min_pixels` seed pixels are skin by the fixed rule.
    ycrcb : the image already converted (cv2.COLOR_BGR2YCrCb), to skip the conversion.
    """
    img = _check_bgr(bgr)
    seed = np.asarray(seed_mask, dtype=bool).reshape(img.shape[:2])
    ycrcb = cv2.cvtColor(img, cv2.COLOR_BGR2YCrCb) if ycrcb is None else ycrcb
    # Widened box for the seed so a dark or saturated face still seeds; the Gaussian then tightens.
    box = cv2.inRange(ycrcb, (20, 125, 65), (255, 185, 135)) > 0
    sel = seed & box
    if int(sel.sum()) < min_pixels:
        return None
    crcb = ycrcb[sel][:, 1:3].astype(np.float64)
    cbcr = crcb[:, ::-1]
    mean = cbcr.mean(axis=0)
    cov = np.cov(cbcr, rowvar=False) + np.eye(2) * 4.0  # floor: 2 levels of chroma noise
    return mean, cov


def face_luma_floor(
    bgr: np.ndarray, seed_mask: np.ndarray, *, frac: float = 0.6, ycrcb: np.ndarray | None = None
) -> int:
    """Luma floor for skin: `frac` of the 5th percentile of the seed's luma (shaded skin is darker
    than the face, but not as dark as black clothes)."""
    img = _check_bgr(bgr)
    ycrcb = cv2.cvtColor(img, cv2.COLOR_BGR2YCrCb) if ycrcb is None else ycrcb
    y = ycrcb[..., 0][np.asarray(seed_mask, bool)]
    return int(frac * np.percentile(y, 5)) if y.size else 0


def adaptive_skin_mask(
    bgr: np.ndarray,
    seed_mask: np.ndarray,
    *,
    max_mahalanobis: float = 3.0,
    min_seed_pixels: int = 30,
    min_luma: int = 20,
    ycrcb: np.ndarray | None = None,
) -> np.ndarray:
    """Skin adapted to the user's own face: Mahalanobis distance in (Cb, Cr) below
    `max_mahalanobis`, luma at least max(`min_luma`, the face's floor).

    bgr : (H, W, 3) uint8; seed_mask : (H, W) bool, pixels known to be mostly face skin (the head).
    Falls back to the fixed rule when the seed has fewer than `min_seed_pixels` skin pixels.
    ycrcb : the image already converted (cv2.COLOR_BGR2YCrCb), to skip the conversion.
    Returns (H, W) bool.
    """
    if max_mahalanobis <= 0:
        raise ValueError(f"max_mahalanobis: must be > 0, got {max_mahalanobis}")
    img = _check_bgr(bgr)
    ycrcb = cv2.cvtColor(img, cv2.COLOR_BGR2YCrCb) if ycrcb is None else ycrcb
    fixed = skin_mask(img, ycrcb=ycrcb)
    fit = fit_skin_gaussian(img, seed_mask, min_pixels=min_seed_pixels, ycrcb=ycrcb)
    if fit is None:
        return fixed
    floor = max(min_luma, face_luma_floor(img, seed_mask & fixed, ycrcb=ycrcb))
    return gaussian_skin_mask(
        img, fit[0], fit[1], max_mahalanobis=max_mahalanobis, min_luma=floor, ycrcb=ycrcb
    )


def gaussian_skin_mask(
    bgr: np.ndarray,
    mean: np.ndarray,
    cov: np.ndarray,
    *,
    max_mahalanobis: float = 3.0,
    min_luma: int = 20,
    ycrcb: np.ndarray | None = None,
) -> np.ndarray:
    """Pixels within `max_mahalanobis` of a (Cb, Cr) Gaussian (mean (2,), cov (2, 2)); (H, W) bool.

    Implemented as a 256x256 chroma lookup table, so the per-pixel cost is one table read.
    """
    img = _check_bgr(bgr)
    lut = chroma_lut(mean, cov, max_mahalanobis=max_mahalanobis)
    ycrcb = cv2.cvtColor(img, cv2.COLOR_BGR2YCrCb) if ycrcb is None else ycrcb
    mask = lut[ycrcb[..., 2], ycrcb[..., 1]] & (ycrcb[..., 0] >= min_luma)
    return mask


def chroma_lut(
    mean: np.ndarray, cov: np.ndarray, *, max_mahalanobis: float = 3.0, neutral_floor: float = 0.45
) -> np.ndarray:
    """(256, 256) bool table indexed [Cb, Cr]: inside the Mahalanobis ellipse.

    neutral_floor: dark, unsaturated colours (dark clothes, shadows) all have chroma near neutral
    (128, 128), as does dark skin, so a wide Gaussian fitted to a dark face reaches them. Skin is
    always on the red side: a pixel must keep at least this fraction of the face's distance from
    neutral on both axes (Cr - 128 and 128 - Cb).
    """
    inv = np.linalg.inv(np.asarray(cov, dtype=np.float64))
    g = np.arange(256, dtype=np.float64)
    dcb = g[:, None] - mean[0]
    dcr = g[None, :] - mean[1]
    d2 = inv[0, 0] * dcb**2 + 2 * inv[0, 1] * dcb * dcr + inv[1, 1] * dcr**2
    lut = d2 <= max_mahalanobis**2
    if neutral_floor > 0:
        cr_need = neutral_floor * max(mean[1] - 128.0, 0.0)
        cb_need = neutral_floor * max(128.0 - mean[0], 0.0)
        lut &= (g[None, :] - 128.0 >= cr_need) & (128.0 - g[:, None] >= cb_need)
    return lut


def skin_regions(mask: np.ndarray, min_pixels: int) -> tuple[np.ndarray, list[int], np.ndarray]:
    """The 8-connected regions of `mask` ((H, W) bool) with at least `min_pixels` (N_n) pixels:
    (labels (H, W) int32, the kept labels' ids, cv2 stats (n, 5) of every label)."""
    if min_pixels < 0:
        raise ValueError(f"min_pixels: must be >= 0, got {min_pixels}")
    m = np.asarray(mask, dtype=np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(m, connectivity=8)
    ids = [i for i in range(1, n) if stats[i, cv2.CC_STAT_AREA] >= min_pixels]
    return labels, ids, stats


def remove_small_regions(mask: np.ndarray, min_pixels: int) -> np.ndarray:
    """`mask` ((H, W) bool) without its 8-connected regions of fewer than `min_pixels` (N_n)
    pixels."""
    labels, ids, stats = skin_regions(mask, min_pixels)
    keep = np.zeros(len(stats), bool)
    keep[ids] = True
    return keep[labels]


def scores(pred: np.ndarray, truth: np.ndarray) -> dict[str, float]:
    """TPR, FPR, precision, F1 of boolean `pred` against boolean `truth` (same shape)."""
    pred = np.asarray(pred, dtype=bool).ravel()
    truth = np.asarray(truth, dtype=bool).ravel()
    tp = float(np.sum(pred & truth))
    fp = float(np.sum(pred & ~truth))
    fn = float(np.sum(~pred & truth))
    tn = float(np.sum(~pred & ~truth))
    tpr = tp / max(tp + fn, 1.0)
    fpr = fp / max(fp + tn, 1.0)
    prec = tp / max(tp + fp, 1.0)
    f1 = 2 * prec * tpr / max(prec + tpr, 1e-12)
    return {"tpr": tpr, "fpr": fpr, "precision": prec, "f1": f1}
