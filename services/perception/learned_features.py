"""Per-pixel features of the user for the learned part segmenters (Shotton et al., CVPR 2011).

Depth-difference features f = d(x + u/d) - d(x + v/d): offsets u, v are metric (metres at the
user's distance), so the same feature probes the same body distance near or far. Shotton scales
by each pixel's own depth; we scale by the user's median depth, which differs by < 20 % over a
person and turns every probe into one gather over the whole user. Probes off the user (or with
no reading) read `FAR_M`, the "large positive constant" of the paper. Besides depth: the pixel's
position relative to the head-and-shoulders fit (metres, and in statures), and its colour in
YCrCb, raw and relative to the face's colour (clothes of any colour, skin of any tone).

Everything runs on the view's grid (`UserView.scale`): pixel (r, c) of the grid is box pixel
(k r, k c).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from .jit import compiled
from .part_segmenter import UserView

#: Depth (metres, relative to the user's median) a probe reads off the user.
FAR_M = 2.0
#: The reach of a probe from its pixel, metres at the user's distance.
MAX_OFFSET_M = 0.6
N_POSITION = 5
N_COLOUR = 6


@dataclass(frozen=True)
class FeatureBank:
    """The candidate features: `depth_pairs` (Fd, 4) metric offsets (du, dv, eu, ev) of the two
    probes (metres, image right / down; the second probe (0, 0) for a unary feature) and
    `colour_probes` (Fc, 3): offset (du, dv) and which YCrCb channel. Feature order: depth
    pairs, colour probes, then N_POSITION position and N_COLOUR colour features."""

    depth_pairs: np.ndarray
    colour_probes: np.ndarray

    @property
    def n_features(self) -> int:
        return len(self.depth_pairs) + len(self.colour_probes) + N_POSITION + N_COLOUR

    @classmethod
    def sample(cls, seed: int, n_depth: int = 96, n_colour: int = 24) -> FeatureBank:
        rng = np.random.default_rng([seed, 31])
        # Probe offsets concentrate near the pixel (most structure is local) but reach a limb.
        r = MAX_OFFSET_M * rng.random((n_depth, 2)) ** 1.5
        a = rng.uniform(0, 2 * np.pi, (n_depth, 2))
        uv = np.stack([r * np.cos(a), r * np.sin(a)], axis=2).reshape(n_depth, 4)
        uv[: n_depth // 2, 2:] = 0.0
        rc = 0.25 * rng.random(n_colour) ** 1.5
        ac = rng.uniform(0, 2 * np.pi, n_colour)
        col = np.stack([rc * np.cos(ac), rc * np.sin(ac), rng.integers(0, 3, n_colour)], 1)
        return cls(uv.astype(np.float32), col.astype(np.float32))

    def as_dict(self) -> dict:
        return {"depth_pairs": self.depth_pairs, "colour_probes": self.colour_probes}


@dataclass
class GridView:
    """A view on its grid: `mask` (h, w) bool user pixels with a reading; `rel_depth` (h, w)
    float32 metres relative to the median, FAR_M off the user; `ycc` (h, w, 3) float32 YCrCb;
    `px_per_m` grid pixels per metre at the user's distance; the head fit on the grid."""

    mask: np.ndarray
    rel_depth: np.ndarray
    ycc: np.ndarray
    px_per_m: float
    head_r: float
    head_c: float
    shoulder_r: float
    stature_m: float
    face_ycc: np.ndarray
    _pads: dict = field(default_factory=dict, repr=False)

    def padded(self, plane: str, pad: int) -> np.ndarray:
        """`plane` padded by `pad` grid pixels, flat: "depth" (rel_depth; FAR_M beyond the grid:
        a probe off the grid is off the user) or "ycc" ((h, w, 3) YCrCb, channels interleaved;
        the edge's colour beyond the grid). Made once per view and pad."""
        key = (plane, pad)
        if key not in self._pads:
            if plane == "depth":
                big = cv2.copyMakeBorder(
                    self.rel_depth, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=FAR_M
                )
            elif plane == "ycc":
                big = cv2.copyMakeBorder(self.ycc, pad, pad, pad, pad, cv2.BORDER_REPLICATE)
            else:
                raise ValueError(f"plane: {plane!r} is not 'depth' or 'ycc'")
            self._pads[key] = big.ravel()
        return self._pads[key]


def grid_view(view: UserView) -> GridView:
    k = view.scale
    x0, y0, x1, y1 = view.box
    z = view.points[::k, ::k, 2]
    mask = view.user_mask[::k, ::k] & np.isfinite(z)
    zm = float(view.median_depth_m)
    rel = np.where(mask, z - zm, FAR_M).astype(np.float32)
    crop = np.ascontiguousarray(view.color[y0:y1:k, x0:x1:k])
    ycc = cv2.cvtColor(crop, cv2.COLOR_BGR2YCrCb).astype(np.float32)
    hs = view.head
    head_r, head_c = (hs.top_y - y0) / k, (hs.head_cx - x0) / k
    shoulder_r = (hs.shoulder_y - y0) / k
    # The face: the head's central band between the top and the neck, on the user.
    fr0 = int(head_r + 0.35 * (hs.neck_y - hs.top_y) / k)
    fr1 = int(max(fr0 + 1, (hs.neck_y - y0) / k))
    half = max(1, int(0.3 * hs.head_width_px / k))
    c0 = int(np.clip(head_c - half, 0, mask.shape[1] - 1))
    c1 = int(np.clip(head_c + half + 1, c0 + 1, mask.shape[1]))
    fm = mask[fr0:fr1, c0:c1]
    face = ycc[fr0:fr1, c0:c1][fm]
    face_ycc = np.median(face, axis=0) if len(face) >= 4 else np.array([128.0, 150.0, 110.0])
    return GridView(
        mask,
        rel,
        ycc,
        view.fx / (k * max(zm, 0.3)),
        head_r,
        head_c,
        shoulder_r,
        float(view.body.stature_m),
        face_ycc.astype(np.float32),
    )


def _grid_offsets(du, dv, s: float) -> tuple[np.ndarray, np.ndarray]:
    """(rows, cols) int64 grid offsets of metric probe offsets (du right, dv down, metres) at
    `s` grid pixels per metre."""
    return np.rint(np.asarray(dv) * s).astype(np.int64), np.rint(np.asarray(du) * s).astype(
        np.int64
    )


def _run(sel: np.ndarray) -> slice | np.ndarray:
    """Column indices `sel` (ascending ints, or a bool mask) as a slice when they are one run
    (models list their features in bank order, so each kind is one run): slices write in place,
    index arrays copy."""
    idx = np.nonzero(sel)[0] if sel.dtype == bool else sel
    if len(idx) and idx[-1] - idx[0] == len(idx) - 1 and np.all(np.diff(idx) == 1):
        return slice(int(idx[0]), int(idx[-1]) + 1)
    return idx


def _put(out: np.ndarray, sel: np.ndarray, values: np.ndarray) -> None:
    out[:, _run(sel)] = values


@compiled
def _differences(plane, base, first, second, out, at):  # pragma: no cover
    # out[i, at[j]] = plane[base[i] + first[j]] - plane[base[i] + second[j]], compiled: numpy
    # writes it as two (N, K) index arrays and two gathers (features' other branch, the same
    # bits); every index is in the padded plane by construction.
    for i in range(base.shape[0]):
        b = base[i]
        for j in range(first.shape[0]):
            out[i, at[j]] = plane[b + first[j]] - plane[b + second[j]]


def features(
    g: GridView,
    bank: FeatureBank,
    rows: np.ndarray,
    cols: np.ndarray,
    columns: np.ndarray | None = None,
) -> np.ndarray:
    """(N, F) float32 features of grid pixels (rows, cols); `columns` picks a subset of the
    bank's features (the ones a model uses), in that order."""
    w = g.mask.shape[1]
    rows = np.asarray(rows, np.intp)
    cols = np.asarray(cols, np.intp)
    nd, nc = len(bank.depth_pairs), len(bank.colour_probes)
    want = np.arange(bank.n_features) if columns is None else np.asarray(columns)
    out = np.empty((len(rows), len(want)), np.float32)
    s = g.px_per_m
    sel_d = np.nonzero(want < nd)[0]
    if len(sel_d):
        pad = int(np.ceil(MAX_OFFSET_M * s)) + 1  # the farthest probe stays on the padding
        dpad = g.padded("depth", pad)
        wp = w + 2 * pad
        base = (rows + pad) * wp + (cols + pad)
        uv = bank.depth_pairs[want[sel_d]]
        ra, ca = _grid_offsets(uv[:, 0], uv[:, 1], s)
        rb, cb = _grid_offsets(uv[:, 2], uv[:, 3], s)
        oa, ob = ra * wp + ca, rb * wp + cb
        if _differences is not None:
            _differences(dpad, base, oa, ob, out, sel_d)
        else:
            d = np.take(dpad, base[:, None] + oa[None, :])
            # A second probe on the pixel itself (the unary features) is one gather for them.
            one = ob == 0
            if one.any():
                d[:, _run(one)] -= np.take(dpad, base)[:, None]
            if not one.all():
                d[:, _run(~one)] -= np.take(dpad, base[:, None] + ob[~one][None, :])
            _put(out, sel_d, d)
    sel_c = np.nonzero((want >= nd) & (want < nd + nc))[0]
    if len(sel_c):
        pc = bank.colour_probes[want[sel_c] - nd]
        dr, dc = _grid_offsets(pc[:, 0], pc[:, 1], s)
        ch = pc[:, 2].astype(np.intp)
        # Colour probes reach less far than depth probes: a padding of their own reach.
        pad = int(max(np.abs(dr).max(), np.abs(dc).max()))
        cpad = g.padded("ycc", pad)
        wp = w + 2 * pad
        base = ((rows + pad) * wp + (cols + pad)) * 3
        oa = (dr * wp + dc) * 3 + ch
        if _differences is not None:
            _differences(cpad, base, oa, ch, out, sel_c)
        else:
            probe = np.take(cpad, base[:, None] + oa[None, :])
            probe -= np.take(cpad, base[:, None] + ch[None, :])
            _put(out, sel_c, probe)
    rest = want - nd - nc
    sel_p = np.nonzero(rest >= 0)[0]
    if len(sel_p):
        dx = (cols - g.head_c) / s
        dy = (rows - g.head_r) / s
        ycc = g.ycc[rows, cols]
        extra = {0: dx, 1: dy, 2: dy / g.stature_m, 3: (rows - g.shoulder_r) / s, 4: np.abs(dx)}
        for ch in range(3):
            extra[N_POSITION + ch] = ycc[:, ch]
            extra[N_POSITION + 3 + ch] = ycc[:, ch] - g.face_ycc[ch]
        for j in sel_p:
            out[:, j] = extra[int(rest[j])]
    return out
