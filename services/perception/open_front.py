"""Chests under an open jacket: told by their flat front, read at the half of them that is the
body's own.

An open jacket's flaps hang from the shoulders to a hem over the hips, standing off the shirt.
Their upper half turns with the chest and their lower half with the hips, so on a body whose
chest is turned from its hips each trunk read as a whole is pulled toward the other. On the
varied development sets' exact part masks, frontal lower trunks (under 1.5 deg) under a turned
chest read 3.8-25.9 deg, and frontal chests over hips turned 31-35 deg read 8.0-13.8 deg.

The flaps also flatten the chest's front (the valley between them), and that tells a jacket:
the chest's measured section aspect (`trunk.trunk_aspect`) sits at the bottom of
`trunk_front.MEASURED_ASPECT_RANGE` on 944 of 1,012 frames of open jackets, 17 of 2,042 other
frames of the varied world and 1 of 1,265 of the standard one (oracle masks, development sets
11000, 13000 and 12800). On such a frame the chest is read at its half by the shoulders, away
from the flaps' lower half.

Frames: OpenCV camera frame, metres; `down` the unit vertical. Pure numpy; no bus.
"""

from __future__ import annotations

import numpy as np

from .ellipsoids import Ellipsoid
from .trunk import section_offsets, trunk_aspect
from .trunk_front import MEASURED_ASPECT_RANGE

#: the band of each trunk read under an open jacket: (from, to) as fractions of its points
#: ordered along the long axis from the bottom. Only the chest is: its half by the shoulders.
#: The lower trunk's lowest 35 %, above the hips and below the flaps' hem, was tried too
#: (docs/nisa.md, "Chests under an open jacket"): over a skirt, or turned far, that band reads
#: the skirt's top and the hips 10-25 deg less turned than they are, and a fresh set lost levels.
BANDS = {"upper_trunk": (0.5, 1.0)}
#: fewest points a band is read from: the trunk fits need 40, and a far trunk on the view's grid
#: has few; with fewer the trunk is read as a whole
BAND_MIN_POINTS = 60


def _finite(points: np.ndarray) -> np.ndarray:
    pts = np.asarray(points, float)
    return pts[np.all(np.isfinite(pts), axis=1)]


def flat_front(
    chest: Ellipsoid | None, points: np.ndarray | None, down: np.ndarray, spine: np.ndarray | None
) -> bool:
    """Whether the chest (its moment fit and points (N, 3) m) has the flat front of an open
    jacket: its measured aspect on `spine` (None: its own moment axis) at the bottom of the
    measured range. False without a chest or with fewer than `BAND_MIN_POINTS` points."""
    if chest is None or points is None:
        return False
    pts = _finite(points)
    if len(pts) < BAND_MIN_POINTS:
        return False
    return trunk_aspect(chest, pts, down, spine) <= MEASURED_ASPECT_RANGE[0]


def band_points(
    part: str, e: Ellipsoid, points: np.ndarray, down: np.ndarray, spine: np.ndarray | None
) -> np.ndarray | None:
    """The points (M, 3) m of `part`'s band (`BANDS`) along `spine` (None: e's moment axis), or
    None for another part or when the band would have fewer than `BAND_MIN_POINTS`."""
    if part not in BANDS:
        return None
    lo, hi = BANDS[part]
    pts = _finite(points)
    if len(pts) * (hi - lo) < BAND_MIN_POINTS:
        return None
    _, _, t, _ = section_offsets(e, pts, down, spine)
    a, b = np.quantile(t, [lo, hi])
    return pts[(t >= a) & (t <= b)]
