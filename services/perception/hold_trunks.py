"""The hold model's trunks: yaws measured against the line of sight, the spine, and each kept
frame's trunks refined when the frame arrives.

Both trunks of a hold share one long axis, the spine from the lower to the upper trunk's median
centre (lean is a rotation of both about the hips). `refine_trunks` refines one kept frame's two
trunks (`trunk.refine_trunk_orientation`) against the spine of the hold's kept frames so far
(`running_spine`: that frame included), so that the frame declaring a pose, and each refit,
only takes medians of yaws already measured. The trunk the model keeps is then turned onto the
spine of the frames it combines (`onto_axis`), so that the lean it reads is that spine's, as
when every trunk is refined at the declaration against that spine.

Frames: OpenCV camera frame, metres; `down` the unit vertical. Pure numpy; no bus.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np

from .ellipsoids import Ellipsoid
from .open_front import BANDS, band_points, flat_front
from .trunk import frontal_column, frontal_normal, refine_trunk_orientation, vertical_column


class KeptFrame(Protocol):
    """What the trunk helpers read of a kept frame (hold_model.FrameFits; a protocol, so that
    this module need not import the one that imports it)."""

    fits: dict[str, Ellipsoid | None]
    points: dict[str, np.ndarray]
    trunks: dict[str, Ellipsoid]
    trunk_yaw: dict[str, float]
    trunk_axis: np.ndarray | None


TRUNKS = ("upper_trunk", "lower_trunk")
#: `refine_trunk_orientation` method per trunk (measured on dev: "slope" reads the lower trunk
#: better, "pca" the upper trunk on our segmentation).
TRUNK_METHODS = {"upper_trunk": "pca", "lower_trunk": "slope"}
#: the section aspect b/a that `refine_trunk_orientation` undoes the chord's turn with, per
#: trunk: None measures it from the trunk's own front (`trunk_front.measured_aspect`). An assumed
#: 0.62 read chests in open jackets turned 1.4-1.6 times too far. The lower trunk keeps 0.62:
#: under a jacket its front is the flaps hanging from the chest, not the hips, and measured
#: they made its reading worse (docs/nisa.md, "The chest's own aspect").
TRUNK_ASPECT: dict[str, float | None] = {"upper_trunk": None, "lower_trunk": 0.62}


def spine_axis(
    upper: np.ndarray | None, lower: np.ndarray | None, down: np.ndarray
) -> np.ndarray | None:
    """Lower-to-upper trunk centre direction (3,), or None when implausible (short, or more than
    ~37 deg from the vertical)."""
    if upper is None or lower is None:
        return None
    d = np.asarray(upper, float) - np.asarray(lower, float)
    n = float(np.linalg.norm(d))
    if n < 0.1 or abs(float(d @ down)) < 0.8 * n:
        return None
    return d


def running_spine(centres: dict[str, list[np.ndarray]], down: np.ndarray) -> np.ndarray | None:
    """`spine_axis` of the median (coordinate-wise) of each trunk's centres (3,) m so far."""
    med = {
        part: np.median(np.stack(centres[part]), axis=0) if centres.get(part) else None
        for part in TRUNKS
    }
    return spine_axis(med["upper_trunk"], med["lower_trunk"], down)


def refine_part(
    part: str,
    e: Ellipsoid,
    points: np.ndarray,
    down: np.ndarray,
    spine: np.ndarray | None,
    method: str | None = None,
    *,
    open_front: bool = False,
) -> Ellipsoid:
    """`refine_trunk_orientation` of one trunk as the hold model refines it: with `method`
    (None: `TRUNK_METHODS[part]`) and that trunk's `TRUNK_ASPECT`, on `spine` (None: its own
    moment axis). open_front: the frame's chest is an open jacket's (`open_front.flat_front`):
    a trunk with a band there (`open_front.BANDS`: the chest) is read at it. points (N, 3)
    metres, camera frame; down (3,) unit."""
    method = TRUNK_METHODS[part] if method is None else method
    band = band_points(part, e, points, down, spine) if open_front else None
    return refine_trunk_orientation(
        e,
        points if band is None else band,
        down,
        axis=spine,
        method=method,
        aspect=TRUNK_ASPECT[part],
    )


def refine_trunks(
    fits: dict[str, Ellipsoid | None],
    points: dict[str, np.ndarray],
    down: np.ndarray,
    spine: np.ndarray | None,
    methods: dict[str, str] | None = None,
) -> tuple[dict[str, Ellipsoid], dict[str, float]]:
    """One frame's trunks refined on `spine` (None: each on its own moment axis), and their
    `yaw`s (rad): fits and points as `hold_model.FrameFits`, down (3,) unit."""
    methods = TRUNK_METHODS if methods is None else methods
    trunks: dict[str, Ellipsoid] = {}
    yaws: dict[str, float] = {}
    jacket = flat_front(fits.get("upper_trunk"), points.get("upper_trunk"), down, spine)
    for part in TRUNKS:
        e = fits.get(part)
        if e is None:
            continue
        r = refine_part(part, e, points[part], down, spine, methods[part], open_front=jacket)
        trunks[part] = r
        yaws[part] = yaw(r, down)
    return trunks, yaws


def onto_axis(e: Ellipsoid, axis: np.ndarray, down: np.ndarray) -> Ellipsoid:
    """A refined trunk `e` with its long axis (its column nearest the vertical) replaced by
    `axis` (3,) and its frontal normal rebuilt from the same horizontal facing, the way
    `refine_trunk_orientation` builds it on a given axis: the horizontal direction in the plane
    of e's long axis and normal, made orthogonal to the new axis. Centre and semi-axes stay."""
    rot = e.rotation
    k = vertical_column(e, down)
    i, j = sorted((c for c in range(3) if c != k), key=lambda c: e.axes[c], reverse=True)
    old_vert, old_normal = rot[:, k], rot[:, j]
    vert = np.asarray(axis, float) / max(_norm(np.asarray(axis, float)), 1e-12)
    if vert @ old_vert < 0:
        vert = -vert
    # The refined normal is (horizontal facing) - vert (facing . vert), normalised: the facing
    # is the horizontal vector of the plane those two span.
    den = float(old_vert @ down)
    facing = (
        old_normal - old_vert * (float(old_normal @ down) / den)
        if abs(den) > 1e-9
        else (old_normal - down * float(old_normal @ down))
    )
    normal = facing - vert * float(facing @ vert)
    normal = normal / max(_norm(normal), 1e-12)
    if normal @ old_normal < 0:
        normal = -normal
    lateral = np.cross(vert, normal)
    out = np.empty((3, 3))
    out[:, k], out[:, j], out[:, i] = vert, normal, lateral
    if np.linalg.det(out) * np.linalg.det(rot) < 0:
        out[:, i] = -lateral
    return replace(e, rotation=out)


def _sight_axes(centre: np.ndarray, down: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Horizontal unit line of sight from `centre` (3,) m to the camera, and the horizontal unit
    direction 90 deg from it (down x sight): the frame in which yaws are measured."""
    s = -centre - down * (-centre @ down)
    s = s / max(_norm(s), 1e-12)
    ref = _cross(down, s)
    return s, ref / max(_norm(ref), 1e-12)


def _norm(v: np.ndarray) -> float:
    """np.linalg.norm of a (3,) float64 vector, the same bits (sqrt of its dot with itself)."""
    return math.sqrt(float(v.dot(v)))


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """np.cross of two (3,) float64 vectors, the same products and differences in the same
    order (numpy's own costs more in argument handling than in arithmetic at this size)."""
    a0, a1, a2 = (float(v) for v in a)
    b0, b1, b2 = (float(v) for v in b)
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def signed_yaw(direction: np.ndarray, centre: np.ndarray, down: np.ndarray) -> float:
    """Signed horizontal angle (rad) of `direction` (3,) from the line of sight at `centre`."""
    s, ref = _sight_axes(centre, down)
    return float(np.arctan2(direction @ ref, direction @ s))


def yaw(e: Ellipsoid, down: np.ndarray) -> float:
    """Signed horizontal angle (rad) of the frontal normal from the line of sight to the camera."""
    n = frontal_normal(e, down)
    return signed_yaw(n - down * (n @ down), e.center, down)


def with_yaw(e: Ellipsoid, yaw_rad: float, down: np.ndarray) -> Ellipsoid:
    """e turned about its most vertical axis so that `yaw` of the result is `yaw_rad`."""
    s, ref = _sight_axes(e.center, down)
    n_h = np.cos(yaw_rad) * s + np.sin(yaw_rad) * ref
    k = vertical_column(e, down)
    vert = e.rotation[:, k]
    j = frontal_column(e, down)  # the axis `yaw` reads: never the vertical one
    i = 3 - k - j
    # Tilted onto the long axis along the vertical, so that its horizontal direction, which
    # `yaw` reads, stays n_h (along the axis would turn it when the trunk leans both ways).
    normal = n_h - down * (float(n_h @ vert) / float(vert @ down))
    normal /= max(np.linalg.norm(normal), 1e-12)
    rot = e.rotation.copy()
    rot[:, j] = normal
    rot[:, i] = np.cross(vert, normal)
    if np.linalg.det(rot) < 0:
        rot[:, i] = -rot[:, i]
    return replace(e, rotation=rot)


def shoulder_yaw(
    left: np.ndarray,
    right: np.ndarray,
    trunk_centre: np.ndarray,
    down: np.ndarray,
    *,
    min_span_m: float = 0.32,
) -> float | None:
    """Signed yaw (rad, `yaw` convention) of the frontal direction given by the upper arms'
    centres (left, right (3,) m: they hang from the shoulders), or None for a short span.

    min_span_m : shortest horizontal centre-to-centre span (m) for which the premise holds.
    Upper arms hanging beside the trunk are at least the shoulder width apart (0.259 H, Drillis:
    >= 0.39 m for a 1.5 m adult, plus the arms' own thickness); a span below ~0.8 of that
    means at least one upper arm is swung in front of or across the chest, and its centre no
    longer marks its shoulder (on dev such spans read the trunk's yaw 7-58 deg off, mostly
    turning a frontal trunk to N or A).
    """
    span = np.asarray(left, float) - np.asarray(right, float)
    span = span - down * (span @ down)
    if float(np.linalg.norm(span)) < min_span_m:
        return None
    fwd = np.cross(span, -down)  # forward = left x up
    if fwd @ _sight_axes(trunk_centre, down)[0] < 0:  # the frontal normal faces the camera
        fwd = -fwd
    return signed_yaw(fwd, trunk_centre, down)


@dataclass(frozen=True)
class _TrunkCandidate:
    """One frame's refined trunk, its yaw (rad), the spine it was refined on (None: its own
    moment axis) and the moment fit it was refined from."""

    ellipsoid: Ellipsoid
    yaw: float
    axis: np.ndarray | None
    fit: Ellipsoid


def trunk_candidates_of(
    per: list[KeptFrame], part: str, down: np.ndarray, spine: np.ndarray | None, method: str
) -> list[_TrunkCandidate]:
    """The refined `part` of every frame that has it, in frame order: as refined on arrival
    when it was (with `method`), else refined now on `spine`."""
    out = []
    for f in per:
        e = f.fits[part]
        if e is None:
            continue
        if part in f.trunks and TRUNK_METHODS[part] == method:
            out.append(_TrunkCandidate(f.trunks[part], f.trunk_yaw[part], f.trunk_axis, e))
            continue
        jacket = part in BANDS and flat_front(
            f.fits.get("upper_trunk"), f.points.get("upper_trunk"), down, spine
        )
        r = refine_part(part, e, f.points[part], down, spine, method, open_front=jacket)
        out.append(_TrunkCandidate(r, yaw(r, down), spine, e))
    return out


def same_axis(a: np.ndarray | None, b: np.ndarray | None) -> bool:
    """Whether two spines (3,) are the same one, bit for bit (None: a moment axis)."""
    if a is None or b is None:
        return a is None and b is None
    return bool(np.array_equal(a, b))


def median_index(values: np.ndarray) -> int:
    """The index of the median of `values` (1-D): the middle one in sorted order; of an even
    count, the earlier (by index) of the two middle ones. Picking the value nearest the mean of
    the two middle ones would be a tie broken by floating-point rounding, which differs between
    numpy builds: the same hold would then pick another frame on another machine."""
    order = np.argsort(np.asarray(values), kind="stable")
    n = len(order)
    if n == 0:
        raise ValueError("median_index of no values")
    if n % 2:
        return int(order[n // 2])
    return int(min(order[n // 2 - 1], order[n // 2]))
