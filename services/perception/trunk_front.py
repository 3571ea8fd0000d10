"""The shape of a trunk's visible front: its principal horizontal axis, and the aspect of its
cross-section as the front's curvature says.

A trunk turned by theta shows the camera the chord between its silhouette tangent points, which
turns by theta (1 - (b/a)^2) for an elliptic section of semi-axes a > b (`trunk.chord_angle`).
Undoing that needs b/a. People differ in it, and clothes that stand off the chest (an open
jacket's flaps) flatten the front so that the chord turns nearly with the trunk: an assumed
0.62 then reads a jacket turned 28 deg as 45. The front's bulge measures b/a instead.

p, q: lateral and depth-away offsets in the horizontal section (metres; `trunk._basis`).
Pure numpy.
"""

from __future__ import annotations

import numpy as np

#: fewest points of a slice, within its central 0.8, that `front_curvature` reads
MIN_FRONT_POINTS = 30


def pca_yaw(p: np.ndarray, q: np.ndarray, weights: np.ndarray | None = None) -> float:
    """Yaw (rad) of the visible points' principal horizontal axis (under-reads true yaw);
    weights: optional (N,) per point (`trunk.footprint_weights`)."""
    c = np.cov(np.stack([p, q]), aweights=weights)
    w, v = np.linalg.eigh(c)
    d = v[:, 1]
    if d[0] < 0:
        d = -d
    return float(np.arctan2(d[1], d[0]))


#: k = CURVATURE_PER_ASPECT * b/a: `front_curvature` of the visible front of an elliptic section
#: with aspect b/a, read as `trunk.trunk_aspect` reads it (profile trimmed, slice by slice), on
#: ray-cast elliptic cylinders 1.5-2.5 m away turned 0-20 deg: k / (b/a) 0.420-0.434 for b/a
#: 0.4-0.7; nearly independent of the turn up to 20 deg, +2 % to +8 % at 30 deg.
CURVATURE_PER_ASPECT = 0.425
#: `measured_aspect` is kept within this range: below it the front is flat (an open jacket's
#: flaps), where the chord turns with the trunk; above it the section would be nearly round.
MEASURED_ASPECT_RANGE = (0.3, 0.8)


def _solve_quadratics(s: list, r: list) -> np.ndarray:
    """(..., 3) coefficients (c2, c1, c0) of least-squares quadratics from their sums
    s[k] = sum(w x^k), k = 0..4, and r[k] = sum(w x^k y), k = 0..2: each a scalar, or an (m,)
    array for m fits at once."""
    a = np.stack(
        [
            np.stack([s[4], s[3], s[2]], -1),
            np.stack([s[3], s[2], s[1]], -1),
            np.stack([s[2], s[1], s[0]], -1),
        ],
        -2,
    )
    return np.linalg.solve(a, np.stack([r[2], r[1], r[0]], -1)[..., None])[..., 0]


def quadratic_fit(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """(c2, c1, c0) of the least-squares quadratic y = c2 x^2 + c1 x + c0, as np.polyfit(x, y,
    2) gives them, from the normal equations: a tenth of its time on a few thousand points, and
    as exact for offsets of a metre or less."""
    x2 = x * x
    s = [float(x.size), x.sum(), x2.sum(), (x2 * x).sum(), (x2 * x2).sum()]
    return _solve_quadratics(s, [y.sum(), (x * y).sum(), (x2 * y).sum()])


def front_curvature(p: np.ndarray, q: np.ndarray, band: np.ndarray | None = None) -> float:
    """The visible front's bulge, dimensionless: in the frame of the points' principal axis
    (the chord), the quadratic coefficient of the profile over the central 0.8 of its extent
    (2nd-98th percentile) times 0.8 of the half-extent. band: optional (N,) slice of each point
    along the long axis (`trunk_visibility.slice_index`): the median over slices of at least
    `MIN_FRONT_POINTS`, so that a section tapering along the trunk is not read as a flatter one.
    p, q (N,) lateral / depth-away offsets, metres. The fit is not biased by depth noise, as
    the points' depth spread would be."""
    p, q = np.asarray(p, float), np.asarray(q, float)
    if p.size < MIN_FRONT_POINTS:
        return 0.0
    phi = pca_yaw(p, q)
    c, s = np.cos(phi), np.sin(phi)
    u, v = c * p + s * q, -s * p + c * q
    band = np.zeros(p.size, int) if band is None else np.asarray(band, int)
    # every slice at once: sorted by slice, then along the chord
    order = np.lexsort((u, band))
    u, v, band = u[order], v[order], band[order]
    first = np.flatnonzero(np.r_[True, band[1:] != band[:-1]])
    n = np.diff(np.r_[first, band.size])
    lo = u[first + np.rint(0.02 * (n - 1)).astype(int)]
    hi = u[first + np.rint(0.98 * (n - 1)).astype(int)]
    mid, reach = 0.5 * (lo + hi), 0.4 * (hi - lo)
    slot = np.repeat(np.arange(first.size), n)
    x = u - mid[slot]
    w = (np.abs(x) <= reach[slot]).astype(float)
    m = first.size
    sums = [np.bincount(slot, w * x**k, minlength=m) for k in range(5)]
    rhs = [np.bincount(slot, w * x**k * v, minlength=m) for k in range(3)]
    ok = (sums[0] >= MIN_FRONT_POINTS) & (reach > 0.0)  # sums[0]: the slice's kept points
    if not ok.any():
        return 0.0
    c2 = _solve_quadratics([t[ok] for t in sums], [t[ok] for t in rhs])[:, 0]
    return float(np.median(c2 * reach[ok]))


def measured_aspect(p: np.ndarray, q: np.ndarray, band: np.ndarray | None = None) -> float:
    """The section's aspect b/a as its visible front's curvature says (`front_curvature`;
    band as there), within `MEASURED_ASPECT_RANGE`: a body's bulge differs from person to
    person, and clothes standing off the chest flatten it, so that the chord turns more with
    the trunk than an assumed aspect allows for."""
    lo, hi = MEASURED_ASPECT_RANGE
    return float(np.clip(front_curvature(p, q, band) / CURVATURE_PER_ASPECT, lo, hi))
