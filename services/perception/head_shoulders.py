"""Head-and-shoulders contour fit to the top of one depth component (paper III.C.1).

Pixels of a component crop (bool), its median depth for the metric scale. Pure numpy.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np


@dataclass(frozen=True)
class HeadShoulders:
    """Head-and-shoulders fit in full-image pixels."""

    top_y: int
    head_cx: float
    head_width_px: float
    head_width_m: float
    neck_y: int
    shoulder_y: int
    shoulder_width_m: float

    def on_grid(self, k: int, *, centre_offset: float = 0.0) -> "HeadShoulders":
        """This fit on a k-times subsampled pixel grid: rows // k, the head's centre column
        (x - centre_offset) / k, its width / k (metric widths unchanged)."""
        return replace(
            self,
            top_y=self.top_y // k,
            head_cx=(self.head_cx - centre_offset) / k,
            head_width_px=self.head_width_px / k,
            neck_y=self.neck_y // k,
            shoulder_y=self.shoulder_y // k,
        )

    def from_grid(self, k: int, *, centre_offset: float = 0.0) -> "HeadShoulders":
        """The inverse of `on_grid`: a fit made on a k-times subsampled grid, in image pixels."""
        return replace(
            self,
            top_y=self.top_y * k,
            head_cx=self.head_cx * k + centre_offset,
            head_width_px=self.head_width_px * k,
            neck_y=self.neck_y * k,
            shoulder_y=self.shoulder_y * k,
        )


def run_at(row: np.ndarray, col: int) -> tuple[int, int]:
    """(start, end) exclusive of the run of True in `row` containing `col`; (col, col) if none."""
    if col < 0 or col >= row.size or not row[col]:
        return col, col
    left = row[:col][::-1]
    right = row[col:]
    nl = int(np.argmin(left)) if not left.all() else left.size
    nr = int(np.argmin(right)) if not right.all() else right.size
    return col - nl, col + nr


def run_widths(block: np.ndarray, col: int) -> np.ndarray:
    """(rows,) width (pixels) of the run of True containing column `col` in each row of the 2-D
    bool `block`, 0 where there is none: `run_at` of every row at once."""
    n, w = block.shape
    if col < 0 or col >= w:
        return np.zeros(n, np.intp)
    right = block[:, col:]
    nr = np.where(right.all(axis=1), right.shape[1], np.argmin(right, axis=1))
    if col > 0:
        left = block[:, col - 1 :: -1]
        nl = np.where(left.all(axis=1), col, np.argmin(left, axis=1))
    else:
        nl = np.zeros(n, np.intp)
    return np.where(block[:, col], nl + nr, 0)


def longest_run(row: np.ndarray) -> tuple[int, int]:
    d = np.diff(np.concatenate([[0], row.astype(np.int8), [0]]))
    starts, ends = np.nonzero(d == 1)[0], np.nonzero(d == -1)[0]
    if starts.size == 0:
        return 0, 0
    k = int(np.argmax(ends - starts))
    return int(starts[k]), int(ends[k])


def nearest_run(row: np.ndarray, col: int) -> tuple[int, int]:
    """The run of True in `row` containing `col`, else the nearest one; (col, col) if none."""
    if 0 <= col < row.size and row[col]:
        return run_at(row, col)
    d = np.diff(np.concatenate([[0], row.astype(np.int8), [0]]))
    starts, ends = np.nonzero(d == 1)[0], np.nonzero(d == -1)[0]
    if starts.size == 0:
        return col, col
    dist = np.minimum(np.abs(starts - col), np.abs(ends - 1 - col))
    k = int(np.argmin(dist))
    return int(starts[k]), int(ends[k])


def fit_head_shoulders(
    comp: np.ndarray,
    z_m: float,
    fx: float,
    fy: float,
    *,
    x_off: int = 0,
    y_off: int = 0,
    relaxed: bool = False,
    shoulder_frac: float = 0.85,
) -> HeadShoulders | None:
    """Fit a head-and-shoulders contour to the top of one component.

    comp : (h, w) bool crop of the component; z_m its median depth; offsets map crop -> image.
    relaxed : accept narrower heads (a person cut by the image's side border).

    Shoulders first, as they are the most robust cue: the first band at least 21 cm below the
    top (a hand on the head raises the top by up to ~8 cm) that is >= 28 cm wide for 8 cm. The neck
    is the narrowest row up to 14 cm above it,
    taking the run nearest the shoulders' centre; the head is the run through the neck's centre
    above it, so a hand or forearm resting on the head shifts neither the head's centre nor (much)
    its top. Accepted when the head is 9-34 cm wide and the shoulders >= 1.35 x the head, or (a
    hand on the head widens it) when the neck is <= 1/1.6 of the shoulders.
    """
    counts = comp.sum(axis=1)
    rows = np.nonzero(counts >= 2)[0]
    if rows.size == 0:
        return None
    top = int(rows[0])
    mpy = z_m / fy
    mpx = z_m / fx
    n_rows = comp.shape[0]

    def px(m: float) -> int:
        return int(round(m / mpy))

    wide = counts * mpx >= 0.28
    run = max(2, px(0.08))
    start = top + px(0.21)
    if start + run >= n_rows:
        return None
    ok = np.convolve(wide[start:].astype(np.int32), np.ones(run, np.int32), "valid") >= run
    if not ok.any():
        return None
    r_s = start + int(np.argmax(ok))
    sh_band = counts[r_s : min(n_rows, r_s + px(0.15))]
    sh_w = float(np.percentile(sh_band, 80)) * mpx
    s0, s1 = longest_run(comp[min(n_rows - 1, r_s + px(0.05))])
    sh_cx = (s0 + s1) // 2
    # The neck lies below the head's widest row (seen from below, the crown is narrower than
    # the neck) and at most 14 cm above the shoulders.
    widest = top + int(np.argmax(counts[top : min(r_s, top + px(0.17))]))
    n0, n1 = max(top + px(0.08), widest + 1, r_s - px(0.14)), r_s
    if n1 - n0 < 2:
        return None
    neck = n0 + int(np.argmin(counts[n0:n1]))
    a0, a1 = nearest_run(comp[neck], sh_cx)
    cx = (a0 + a1) // 2
    neck_w = (a1 - a0) * mpx
    # Head: rows above the neck, on the run through the neck's centre column.
    h0, h1 = max(top, neck - px(0.16)), max(top, neck - px(0.04))
    widths = run_widths(comp[h0:h1], cx)
    widths = widths[widths > 0]
    head_w = float(np.median(widths)) * mpx if widths.size else 0.0
    lo_head = 0.05 if relaxed else 0.09
    head_ok = lo_head <= head_w <= 0.34 and sh_w >= (1.15 if relaxed else 1.35) * head_w
    neck_ok = 0.05 <= neck_w <= 0.30 and sh_w >= 1.6 * neck_w and head_w >= lo_head
    if not (0.22 <= sh_w <= 1.2) or not (head_ok or neck_ok):
        return None
    head_w = min(head_w, 0.24)
    col = comp[:neck, cx]
    gap = np.nonzero(~col[::-1])[0]
    top_cx = neck - int(gap[0]) if gap.size else 0
    top_y = max(top, top_cx, neck - px(0.30))
    ys, xs = np.nonzero(comp[h0:h1])
    near = np.abs(xs - cx) <= 0.5 * head_w / mpx
    head_cx = float(xs[near].mean()) + x_off if near.any() else float(cx + x_off)
    # The silhouette widens above the acromion (trapezius): the shoulder row is where the width
    # first reaches 85 % of the shoulders' width.
    full = np.nonzero(counts[neck:] * mpx >= shoulder_frac * sh_w)[0]
    shoulder = neck + int(full[0]) if full.size else r_s
    return HeadShoulders(
        top_y + y_off, head_cx, head_w / mpx, head_w, neck + y_off, shoulder + y_off, sh_w
    )


def head_top_point(
    points: np.ndarray,
    user_mask: np.ndarray,
    hs: HeadShoulders,
    box: tuple[int, int, int, int],
    camera,
    *,
    head_band_m: float = 0.15,
    head_band_min_rows: int = 4,
    head_depth_m: float = 0.06,
) -> np.ndarray:
    """(3,) top of the head on the head's centre plane, camera-frame metres.

    points: (h, w, 3) float32 camera-frame metres over `box` (x0, y0, x1, y1) px, NaN without a
    reading; user_mask: (h, w) bool over the box; hs: the fit in full-image pixels; camera:
    fx, fy, cx, cy in pixels (a geometry.camera.Intrinsics). The depth is the median over a band
    `head_band_m` tall (at least `head_band_min_rows` rows) under the head top, pushed
    `head_depth_m` back (stage_config.BodyModelConfig).
    """
    z_user = points[..., 2][user_mask]
    r = hs.top_y - box[1]
    rows = max(
        head_band_min_rows, int(head_band_m * camera.fy / max(float(np.nanmedian(z_user)), 0.3))
    )
    band = points[r : r + rows, :, 2][user_mask[r : r + rows]]
    band = band[np.isfinite(band)]
    z = float(np.median(band)) if band.size else float(np.nanmedian(z_user))
    u = (hs.head_cx - camera.cx) / camera.fx
    v = (hs.top_y - camera.cy) / camera.fy
    # The median over the head band is the face/skull front; the top of the head lies on the
    # head's centre plane, behind it.
    z = z + head_depth_m
    return np.array([u * z, v * z, z])
