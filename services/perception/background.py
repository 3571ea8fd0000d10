"""Per-pixel mixture-of-Gaussians model of the empty scene's depth (paper III.C.1, after [42]).

Each pixel holds K Gaussians over depth (millimetres) with weights. Learning (Stauffer-Grimson
style, vectorised over all pixels): a reading matches the first component within `match_sigma`
standard deviations and updates it with a running average; an unmatched reading replaces the
weakest component. No-reading pixels (0) never enter the model; a pixel with no valid reading in
training is *unknown* (weight sum 0).

Foreground test: a reading is a candidate when its two-sided tail probability under the mixture,
p = sum_k w_k erfc(|d - mu_k| / (sigma_k sqrt 2)), is below `p_fg` (paper: 0.1 %). To keep the
per-frame cost at a few integer comparisons, each component gets a half-width
h_k = sigma_k * sqrt(2) * erfcinv(p_fg / (K w_k)): a reading outside every [mu_k - h_k, mu_k + h_k]
has every term below p_fg / K, so p < p_fg for sure, and any reading with p < p_fg lies outside
every interval widened by at most ~0.15 sigma (the test is exact up to that sliver). A 0 in the
frame is never foreground; a valid reading at an unknown pixel is a candidate.

The standard-deviation floor follows Kinect v1 depth noise, sigma ~ 2.85e-3 z^2 (z in m;
Khoshelham & Elberink 2012), plus quantisation.
"""

from __future__ import annotations

import cv2
import numpy as np
from scipy.special import erfcinv


def kinect_sigma_mm(depth_mm: np.ndarray, *, floor_mm: float = 4.0) -> np.ndarray:
    """Kinect v1 depth noise standard deviation (mm) at depth `depth_mm` (mm)."""
    z = np.asarray(depth_mm, dtype=np.float32) * 1e-3
    return np.maximum(2.85 * z * z, floor_mm).astype(np.float32)


class DepthBackgroundModel:
    """Mixture of `k` Gaussians per pixel over depth (mm).

    Learned state: mu_ (K, H, W) float32 mm, var_ (K, H, W) float32 mm^2, w_ (K, H, W) float32.
    """

    def __init__(
        self,
        *,
        k: int = 3,
        p_fg: float = 1e-3,
        match_sigma: float = 2.5,
        learning_rate: float = 0.002,
        min_weight: float = 0.05,
        sigma_floor_mm: float = 4.0,
        sigma_scale: float = 1.5,
    ) -> None:
        if k < 1:
            raise ValueError(f"k: must be >= 1, got {k}")
        if not 0 < p_fg < 1:
            raise ValueError(f"p_fg: must be in (0, 1), got {p_fg}")
        if not 0 < learning_rate < 1:
            raise ValueError(f"learning_rate: must be in (0, 1), got {learning_rate}")
        self.k = k
        self.p_fg = p_fg
        self.match_sigma = match_sigma
        self.learning_rate = learning_rate
        self.min_weight = min_weight
        self.sigma_floor_mm = sigma_floor_mm
        self.sigma_scale = sigma_scale
        self.mu_: np.ndarray | None = None

    @property
    def shape(self) -> tuple[int, int] | None:
        return None if self.mu_ is None else self.mu_.shape[1:]

    def _floor_var(self, mu: np.ndarray) -> np.ndarray:
        s = kinect_sigma_mm(mu, floor_mm=self.sigma_floor_mm) * self.sigma_scale
        return s * s

    def _match(self, d: np.ndarray, valid: np.ndarray) -> np.ndarray:
        """Index of the first matching component per pixel, -1 when none: (H, W) int8."""
        best = np.full(d.shape, -1, dtype=np.int8)
        for k in range(self.k - 1, -1, -1):  # ascending priority: component 0 wins ties
            dist2 = (d - self.mu_[k]) ** 2
            m = valid & (self.cnt_[k] > 0) & (dist2 <= (self.match_sigma**2) * self.var_[k])
            best[m] = k
        return best

    def fit(self, frames: list[np.ndarray] | np.ndarray) -> "DepthBackgroundModel":
        """Learn from background depth frames, each (H, W) uint16 mm (0 = no reading)."""
        stack = [np.asarray(f) for f in frames]
        if not stack:
            raise ValueError("frames: need at least one background depth frame")
        h, w = stack[0].shape[:2]
        for f in stack:
            if f.shape != (h, w):
                raise ValueError(f"frames: mixed shapes {stack[0].shape} and {f.shape}")
        K = self.k
        self.mu_ = np.zeros((K, h, w), np.float32)
        self.var_ = np.zeros((K, h, w), np.float32)
        self.cnt_ = np.zeros((K, h, w), np.float32)
        for f in stack:
            d = f.astype(np.float32)
            valid = d > 0
            best = self._match(d, valid)
            for k in range(K):
                m = best == k
                n = self.cnt_[k][m] + 1.0
                delta = d[m] - self.mu_[k][m]
                self.mu_[k][m] += delta / n
                self.var_[k][m] += (delta * (d[m] - self.mu_[k][m]) - self.var_[k][m]) / n
                self.cnt_[k][m] = n
            # Unmatched readings replace the weakest component.
            um = valid & (best < 0)
            if um.any():
                weakest = np.argmin(self.cnt_, axis=0)
                for k in range(K):
                    m = um & (weakest == k)
                    self.mu_[k][m] = d[m]
                    self.var_[k][m] = 0.0
                    self.cnt_[k][m] = 1.0
        total = np.maximum(self.cnt_.sum(axis=0), 1.0)
        self.w_ = self.cnt_ / total
        # Components seen in too few frames are noise (flicker), not background.
        self.w_[self.w_ < self.min_weight] = 0.0
        self.var_ = np.maximum(self.var_, self._floor_var(self.mu_))
        self._update_bounds()
        return self

    def _update_bounds(self, rows: slice = slice(None)) -> None:
        """Per-component accept interval [lo, hi] in mm (uint16); empty where weight is 0."""
        K = self.k
        if rows == slice(None):
            self.lo_ = np.zeros(self.mu_.shape, np.uint16)
            self.hi_ = np.zeros(self.mu_.shape, np.uint16)
        live = self.w_[:, rows] > 0
        # Only live components have an interval, and most pixels have one of K: erfcinv, the
        # costly part, runs on those alone (the same element-wise operations, the same bits).
        w = np.clip(self.w_[:, rows][live], 1e-12, 1.0)
        arg = np.clip(self.p_fg / (K * w), 1e-300, 2.0)
        half = np.zeros(live.shape)  # float64, as sqrt(var) * np.sqrt(2.0) is
        half[live] = (
            np.sqrt(self.var_[:, rows][live]) * np.sqrt(2.0) * erfcinv(arg).astype(np.float32)
        )
        lo = np.where(live, np.clip(self.mu_[:, rows] - half, 1, 65535), 65535)
        hi = np.where(live, np.clip(self.mu_[:, rows] + half, 0, 65535), 0)
        self.lo_[:, rows] = lo.astype(np.uint16)
        self.hi_[:, rows] = hi.astype(np.uint16)

    def foreground(self, depth_mm: np.ndarray) -> np.ndarray:
        """Candidate mask (H, W) bool: valid readings with p < p_fg under the model."""
        if self.mu_ is None:
            raise ValueError("background model: not learned yet (call fit)")
        d = np.asarray(depth_mm)
        if d.shape != self.mu_.shape[1:]:
            raise ValueError(f"depth_mm: shape {d.shape} does not match model {self.mu_.shape[1:]}")
        if d.dtype != np.uint16:
            d = d.astype(np.uint16)
        inside = np.zeros(d.shape, np.uint8)
        for k in range(self.k):
            inside |= cv2.inRange(d, self.lo_[k], self.hi_[k])
        return (inside == 0) & (d > 0)

    def update(
        self, depth_mm: np.ndarray, background_mask: np.ndarray, *, rows: slice = slice(None)
    ) -> None:
        """Slow online update with pixels known to be background ((H, W) bool), in `rows` only.

        Matched components move by `learning_rate`; weights decay toward the matched component.
        Unknown pixels that now read steadily get a first component.
        """
        if self.mu_ is None:
            return
        d = np.asarray(depth_mm)[rows].astype(np.float32)
        bg = np.asarray(background_mask, bool)[rows] & (d > 0)
        mu, var, w = self.mu_[:, rows], self.var_[:, rows], self.w_[:, rows]
        a = self.learning_rate
        matched_any = np.zeros(d.shape, bool)
        for k in range(self.k):
            m = bg & ~matched_any & (w[k] > 0) & ((d - mu[k]) ** 2 <= self.match_sigma**2 * var[k])
            matched_any |= m
            delta = d[m] - mu[k][m]
            mu[k][m] += a * delta
            var[k][m] = np.maximum(
                var[k][m] + a * (delta * delta - var[k][m]), self._floor_var(mu[k][m])
            )
            w[k] = np.where(bg, (1 - a) * w[k] + a * m, w[k])
        # Background pixels matched by nothing seed the weakest component with a low weight.
        nm = bg & ~matched_any
        if nm.any():
            weakest = np.argmin(w, axis=0)
            for k in range(self.k):
                m = nm & (weakest == k)
                mu[k][m] = d[m]
                var[k][m] = self._floor_var(d[m])
                w[k][m] = max(a, self.min_weight)
        s = np.maximum(w.sum(axis=0), 1e-12)
        w /= np.where(s > 0, s, 1.0)
        self._update_bounds(rows)


def update_background_rows(
    model: DepthBackgroundModel,
    depth_mm: np.ndarray,
    candidates: np.ndarray,
    start_row: int,
    n_rows: int,
    *,
    margin_px: int = 8,
) -> int:
    """Re-learn rows start_row .. start_row + n_rows of `model` from `depth_mm` ((H, W) uint16
    mm) where no candidate ((H, W) bool) lies within `margin_px` pixels; returns the next start
    row (0 after the last row), so successive calls sweep the image."""
    height = depth_mm.shape[0]
    r0 = start_row
    rows = slice(r0, min(r0 + n_rows, height))
    lo = max(0, r0 - margin_px)
    band = candidates[lo : min(height, r0 + n_rows + margin_px)].view(np.uint8)
    size = 2 * margin_px + 1
    grown = cv2.dilate(band, np.ones((size, size), np.uint8)).astype(bool)
    off = r0 - lo
    bgm = np.zeros(depth_mm.shape, bool)
    bgm[rows] = ~grown[off : off + (rows.stop - rows.start)]
    model.update(depth_mm, bgm, rows=rows)
    return 0 if rows.stop >= height else rows.stop
