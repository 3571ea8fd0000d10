"""Where a partly hidden trunk's own axis is, and which of its columns to read its yaw from.

A trunk's yaw is read from the shape of its visible front (`services.perception.trunk`) about
its middle column: the front's depth slope there is the chord angle, which the trunk's aspect
turns into the yaw. By default that is the visible extent's middle. An arm hanging beside a
twisted chest, a forearm or a hand by the hip hides one side's rim over part of the trunk's
height, so there the visible extent ends early on one side only: its middle moves toward the
other side, and a slope read off-centre is off by 2 c2 delta (c2 the front's curvature, about
2 / m on a 15 cm half-width trunk: a 1 cm shift turns the read yaw by about 4 deg). The bias is
the same in every frame of a hold (bench/trunk_yaw.py: it goes when the arms are removed).

An occluder only ever narrows a slice of the trunk, never widens it. So the trunk's own rims
are the outermost ends over its slices along the long axis (`rim_centre`), and each slice
keeps only the columns symmetric about that centre that it shows on both sides
(`symmetric_columns`): every even term of the profile then cancels in the slope, whichever
side is hidden. A slice widened by mislabelled pixels (arm or background taken as trunk) would
move that centre as much: `trunk.rim_columns` takes the rims from the points on the trunk's
smooth front only.

Coordinates: the trunk's horizontal frame of `trunk.refine_trunk_orientation`, metres: p
lateral (image right), t along the trunk's long axis (up).
"""

from __future__ import annotations

import numpy as np

#: slices along the long axis (a hanging forearm covers 1-3 of them at 1.5 m)
N_SLICES = 8
#: a slice's ends are its points' `RIM_PERCENT` and 100 - `RIM_PERCENT` percentiles (as the
#: visible extent's, `trunk.central_columns`: a few stray pixels do not widen it)
RIM_PERCENT = 2.0
#: slices with fewer points than this say nothing about the rims
MIN_SLICE_POINTS = 20


def slice_index(t: np.ndarray, n_slices: int = N_SLICES) -> np.ndarray:
    """(N,) int slice of each point: equal-count quantiles of the long-axis offsets t (m)."""
    t = np.asarray(t, float)
    if n_slices < 1:
        raise ValueError(f"n_slices must be >= 1, got {n_slices!r}")
    if t.size == 0:
        return np.zeros(0, int)
    edges = np.quantile(t, np.linspace(0.0, 1.0, n_slices + 1)[1:-1])
    return np.searchsorted(edges, t, side="right").astype(int)


def rim_centre(
    p: np.ndarray, band: np.ndarray, *, percent: float = RIM_PERCENT
) -> tuple[float, float] | None:
    """(centre, half-width) in metres of the trunk from the outermost slice ends on each side,
    or None when no slice has `MIN_SLICE_POINTS` points. p (N,) lateral offsets, band (N,) the
    slice of each point (`slice_index`)."""
    p = np.asarray(p, float)
    band = np.asarray(band, int)
    lo, hi = np.inf, -np.inf
    for k in np.unique(band):
        pk = p[band == k]
        if pk.size < MIN_SLICE_POINTS:
            continue
        a, b = np.percentile(pk, [percent, 100.0 - percent])
        lo, hi = min(lo, float(a)), max(hi, float(b))
    if not np.isfinite(lo) or hi <= lo:
        return None
    return 0.5 * (lo + hi), 0.5 * (hi - lo)


def symmetric_columns(
    p: np.ndarray,
    band: np.ndarray,
    centre: float,
    *,
    edge_keep: float = 0.8,
    percent: float = RIM_PERCENT,
) -> np.ndarray:
    """(N,) bool: in each slice, the points within `edge_keep` of the half-width that slice
    shows on both sides of `centre` (the nearer of its two ends). A slice that does not reach
    past `centre` on both sides, or has fewer than `MIN_SLICE_POINTS` points, keeps none."""
    p = np.asarray(p, float)
    band = np.asarray(band, int)
    keep = np.zeros(p.size, bool)
    for k in np.unique(band):
        m = band == k
        if m.sum() < MIN_SLICE_POINTS:
            continue
        a, b = np.percentile(p[m], [percent, 100.0 - percent])
        half = min(centre - float(a), float(b) - centre)
        if half <= 0:
            continue
        keep |= m & (np.abs(p - centre) <= edge_keep * half)
    return keep
