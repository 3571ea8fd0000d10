"""The ellipsoid model of a static pose fitted over the whole hold, not over one frame.

One frame's segmentation jitters (a forearm's box, the trunk's border): the per-frame fits of a
held pose scatter by several degrees and centimetres around the truth, which is as large as the
T/N (3 deg) and arms (+-8 cm) margins. `HoldBuffer` fits every kept frame when it arrives
(`frame_fits`: the per-part moment fits, the points behind them and the forearms' pixel
distances), so the frame that declares a pose only combines fits already made. `combine_fits`
takes robust medians of them (`fit_hold` = `frame_fits` of each frame, then `combine_fits`):
part centres coordinate-wise, the trunks' yaw as the median frame's (the trunk of the
median-yaw frame, moved to the median centre). Both trunks share one long axis, the spine from
the lower to the upper trunk's median centre (lean is a rotation of both trunks about the hips).
The upper trunk's yaw is averaged with the upper arms' left-right line (`shoulder_yaw`), and the
forearms are placed at the median distance of their pixels (see `combine_fits`).

Frames: OpenCV camera frame, metres. Pure numpy; no bus.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from schemas.vocab import PARTS

from .ellipsoids import Ellipsoid, ReverseTreeModel, fit_ellipsoid
from .segmentation import LABEL
from .trunk import frontal_normal, refine_trunk_orientation

TRUNKS = ("upper_trunk", "lower_trunk")
FOREARMS = ("left_lower_arm", "right_lower_arm")
MAX_POINTS = 1500


@dataclass(frozen=True)
class FrameFits:
    """What the hold model needs of one kept frame: `fit_frame`'s per-part moment fits and (N, 3)
    points (camera frame, metres), and each forearm's median camera distance of its pixels (m,
    None with fewer than 15 pixels)."""

    frame_index: int
    fits: dict[str, Ellipsoid | None]
    points: dict[str, np.ndarray]
    forearm_distance_m: dict[str, float | None]


def frame_fits(points: np.ndarray, labels: np.ndarray, frame_index: int = 0) -> FrameFits:
    """The per-frame half of the hold model: points (h, w, 3) float32 metres (NaN = no depth) and
    labels (h, w) uint8 of one frame."""
    seen = _part_points(points, labels)
    fits, pts = _fit_parts(seen)
    dist = {part: _median_distance_of(seen[part]) for part in FOREARMS}
    return FrameFits(int(frame_index), fits, pts, dist)


def _part_points(points: np.ndarray, labels: np.ndarray) -> dict[str, np.ndarray]:
    """Each part's (N, 3) points with a depth reading, in image order: the rows
    `points[labels == LABEL[part]]` would give, found with one stable sort of the labels instead
    of one full-image comparison per part (the fits and the forearm distances share them)."""
    flat_p = points.reshape(-1, 3)
    flat_l = labels.reshape(-1)
    order = np.argsort(flat_l, kind="stable")
    bounds = np.searchsorted(flat_l[order], np.arange(257))
    out: dict[str, np.ndarray] = {}
    for part in PARTS:
        v = LABEL[part]
        p = flat_p[order[bounds[v] : bounds[v + 1]]]
        out[part] = p[np.isfinite(p[:, 2])]
    return out


class HoldBuffer:
    """The `FrameFits` of the decimated frames of the current still run, fitted on arrival.

    keep_hz : frames kept per second of stream time (the rest are skipped; neighbouring frames
    carry nearly the same segmentation). max_frames : oldest frames beyond this are dropped
    (bounds memory on very long holds). `last_fit_ms` : time `add` spent fitting (0 when the
    frame was not kept).
    """

    def __init__(self, *, keep_hz: float = 5.0, max_frames: int = 80) -> None:
        if keep_hz <= 0:
            raise ValueError(f"keep_hz: must be > 0, got {keep_hz}")
        self.keep_hz = float(keep_hz)
        self.max_frames = int(max_frames)
        self.run_start: int | None = None
        self.frames: list[FrameFits] = []
        self.last_fit_ms = 0.0
        self._last_t: float | None = None

    def clear(self) -> None:
        self.run_start = None
        self.frames = []
        self._last_t = None

    def add(
        self,
        run_start: int | None,
        frame_index: int,
        time_s: float,
        points: np.ndarray,
        labels: np.ndarray,
    ) -> bool:
        """points (h, w, 3) float32 metres (NaN = no depth) and labels (h, w) uint8 of one frame;
        run_start the frame where the current still run began (None: not still). True when the
        frame was kept (and fitted)."""
        self.last_fit_ms = 0.0
        if run_start is None:
            self.clear()
            return False
        if run_start != self.run_start:
            self.clear()
            self.run_start = run_start
        if self._last_t is not None and time_s - self._last_t < 1.0 / self.keep_hz - 1e-6:
            return False
        self._last_t = time_s
        t0 = time.perf_counter()
        self.frames.append(frame_fits(points, labels, frame_index))
        self.last_fit_ms = (time.perf_counter() - t0) * 1e3
        if len(self.frames) > self.max_frames:
            del self.frames[0]
        return True

    def since(self, start_frame: int, *, max_frames: int = 15) -> list[FrameFits]:
        """Up to `max_frames` evenly spaced kept frames with index >= start_frame."""
        fr = [f for f in self.frames if f.frame_index >= start_frame]
        if len(fr) > max_frames:
            idx = np.round(np.linspace(0, len(fr) - 1, max_frames)).astype(int)
            fr = [fr[i] for i in idx]
        return fr


def fit_frame(
    points: np.ndarray, labels: np.ndarray, *, min_points: int = 30, max_points: int = MAX_POINTS
) -> tuple[dict[str, Ellipsoid | None], dict[str, np.ndarray]]:
    """Moment fits of every part of one frame, and each part's (N, 3) points.

    A part with more than `max_points` points keeps an even stride of them (in image order, so
    the sample covers the whole part): moments of ~1,500 surface points are as good as of 8,000,
    and the fits sit on the declaring frame's pose -> level latency path."""
    return _fit_parts(_part_points(points, labels), min_points=min_points, max_points=max_points)


def _fit_parts(
    seen: dict[str, np.ndarray], *, min_points: int = 30, max_points: int = MAX_POINTS
) -> tuple[dict[str, Ellipsoid | None], dict[str, np.ndarray]]:
    """`fit_frame` of the parts' points (`_part_points`)."""
    fits: dict[str, Ellipsoid | None] = {}
    pts: dict[str, np.ndarray] = {}
    for part in PARTS:
        p = seen[part]
        if len(p) > max_points:
            p = p[:: -(-len(p) // max_points)]
        pts[part] = p
        fits[part] = (
            fit_ellipsoid(p, part=part, noise_sigma_m=0.01, min_points=min_points)
            if len(p) >= min_points
            else None
        )
    return fits, pts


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


def _signed_yaw(direction: np.ndarray, centre: np.ndarray, down: np.ndarray) -> float:
    """Signed horizontal angle (rad) of `direction` (3,) from the line of sight at `centre`."""
    s, ref = _sight_axes(centre, down)
    return float(np.arctan2(direction @ ref, direction @ s))


def _yaw(e: Ellipsoid, down: np.ndarray) -> float:
    """Signed horizontal angle (rad) of the frontal normal from the line of sight to the camera."""
    n = frontal_normal(e)
    return _signed_yaw(n - down * (n @ down), e.center, down)


def _with_yaw(e: Ellipsoid, yaw: float, down: np.ndarray) -> Ellipsoid:
    """e turned about its most vertical axis so that `_yaw` of the result is `yaw` (rad)."""
    s, ref = _sight_axes(e.center, down)
    n_h = np.cos(yaw) * s + np.sin(yaw) * ref
    k = int(np.argmax(np.abs(e.rotation.T @ down)))
    vert = e.rotation[:, k]
    j = int(np.argmin(e.axes))
    i = 3 - k - j
    normal = n_h - vert * (n_h @ vert)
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
    """Signed yaw (rad, `_yaw` convention) of the frontal direction given by the upper arms'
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
    return _signed_yaw(fwd, trunk_centre, down)


def _pixel_distance(
    points: np.ndarray, labels: np.ndarray, part: str, *, min_points: int = 15
) -> float | None:
    """Median camera distance (m) of one frame's pixels of `part`, or None."""
    q = points[labels == LABEL[part]]
    return _median_distance_of(q[np.isfinite(q[:, 2])], min_points=min_points)


def _median_distance_of(q: np.ndarray, *, min_points: int = 15) -> float | None:
    """Median camera distance (m) of (N, 3) points with a depth reading, or None."""
    return float(np.median(np.linalg.norm(q, axis=1))) if len(q) >= min_points else None


def _median_distance(frames: list[FrameFits], part: str) -> float | None:
    """Median over frames of the median camera distance (m) of a part's pixels, or None."""
    per = [f.forearm_distance_m[part] for f in frames if f.forearm_distance_m[part] is not None]
    return float(np.median(per)) if per else None


def fit_hold(
    frames: list[tuple[np.ndarray, np.ndarray] | FrameFits],
    down: np.ndarray,
    tree: ReverseTreeModel,
    **kwargs,
) -> dict[str, Ellipsoid]:
    """The seven-part reverse-tree model of a hold from its frames: (points, labels) pairs
    (fitted here) or `FrameFits` already made; keywords as `combine_fits`."""
    per = [f if isinstance(f, FrameFits) else frame_fits(*f) for f in frames]
    return combine_fits(per, down, tree, **kwargs)


def combine_fits(
    per: list[FrameFits],
    down: np.ndarray,
    tree: ReverseTreeModel,
    *,
    shoulder_weight: float = 0.5,
    lower_trunk_method: str = "slope",
    upper_trunk_method: str = "pca",
    trunk_candidates: dict[str, list[Ellipsoid]] | None = None,
    trunk_yaws: dict[str, list[float]] | None = None,
) -> dict[str, Ellipsoid]:
    """The seven-part reverse-tree model of a hold from its kept frames' fits (`frame_fits`).

    lower_trunk_method, upper_trunk_method : `refine_trunk_orientation` methods (measured on
    dev: "slope" reads the lower trunk better, "pca" the upper trunk on our segmentation).
    shoulder_weight : weight of the upper arms' left-right line (`shoulder_yaw`) against the
    upper trunk's surface yaw (our trunk segmentation of a twisted chest is flattened by the arm
    in front of it; the arms' centres are an independent cue; it is dropped when the arms' span
    is shorter than the shoulders, `shoulder_yaw`'s `min_span_m`). The forearms are moved along
    their line of sight to the median distance of their (bare) pixels: the arms rule compares
    forearm and trunk distances, and the ellipsoid centre of a small, partly hidden forearm is
    noisier than its pixels' depth. trunk_candidates: when a dict, it receives each trunk's
    per-frame refined ellipsoids, in frame order (the hold's spread is measured on them);
    trunk_yaws: when a dict, it receives their `_yaw`s (rad), in the same order.
    """
    if not 0.0 <= shoulder_weight <= 1.0:
        raise ValueError(f"shoulder_weight must be in [0, 1], got {shoulder_weight!r}")
    down = np.asarray(down, float) / np.linalg.norm(down)
    centres: dict[str, np.ndarray] = {}
    for part in PARTS:
        c = [f.fits[part].center for f in per if f.fits[part] is not None]
        if c:
            centres[part] = np.median(np.stack(c), axis=0)
    spine = spine_axis(centres.get("upper_trunk"), centres.get("lower_trunk"), down)
    methods = {"upper_trunk": upper_trunk_method, "lower_trunk": lower_trunk_method}
    fits: dict[str, Ellipsoid | None] = {}
    for part in PARTS:
        cands = [(f.fits[part], f.points[part]) for f in per if f.fits[part] is not None]
        if not cands:
            fits[part] = None
            continue
        if part in TRUNKS:
            cands = [
                refine_trunk_orientation(e, p, down, axis=spine, method=methods[part])
                for e, p in cands
            ]
            if trunk_candidates is not None:
                trunk_candidates[part] = list(cands)
            yaws = np.array([_yaw(e, down) for e in cands])
            if trunk_yaws is not None:
                trunk_yaws[part] = [float(y) for y in yaws]
            pick = int(np.argmin(np.abs(yaws - np.median(yaws))))
        else:
            cands = [e for e, _ in cands]
            d = [float(np.linalg.norm(e.center - centres[part])) for e in cands]
            pick = int(np.argmin(d))
        e = cands[pick]
        fits[part] = replace(e, center=centres[part])
    up_t = fits.get("upper_trunk")
    if (
        shoulder_weight > 0
        and up_t is not None
        and "left_upper_arm" in centres
        and "right_upper_arm" in centres
    ):
        ys = shoulder_yaw(centres["left_upper_arm"], centres["right_upper_arm"], up_t.center, down)
        if ys is not None:
            y = (1.0 - shoulder_weight) * _yaw(up_t, down) + shoulder_weight * ys
            fits["upper_trunk"] = _with_yaw(up_t, y, down)
    parts = tree.build(fits, down)
    parts = tree.complete(parts, down)
    for part in FOREARMS:
        e = parts.get(part)
        dist = _median_distance(per, part) if e is not None and not e.estimated else None
        if dist is not None:
            parts[part] = replace(e, center=e.center * (dist / float(np.linalg.norm(e.center))))
    return parts
