"""The ellipsoid model of a static pose fitted over the whole hold, not over one frame.

One frame's segmentation jitters (a forearm's box, the trunk's border): the per-frame fits of a
held pose scatter by several degrees and centimetres around the truth, which is as large as the
T/N (3 deg) and arms (+-8 cm) margins. `HoldBuffer` fits every kept frame when it arrives
(`frame_fits`: the per-part moment fits, the points behind them and the forearms' pixel
distances) and, given the vertical, refines its two trunks on the spine of the hold's kept
frames so far (hold_trunks.refine_trunks), so that the frame that declares a pose, and each
refit, only combines results already made. `combine_fits` takes robust medians of them
(`fit_hold` = `frame_fits` of each frame, then `combine_fits`): part centres coordinate-wise,
the trunks' yaw as the median frame's (the trunk of the median-yaw frame, moved to the median
centre and turned onto the spine of the combined frames: both trunks share one long axis, the
spine from the lower to the upper trunk's median centre; lean is a rotation of both trunks
about the hips). The upper trunk's yaw is pulled toward the upper arms' left-right line
(`shoulder_yaw`, `shoulder_blend`), and the forearms are placed at the median distance of
their pixels (see `combine_fits`).

Frames: OpenCV camera frame, metres. Pure numpy; no bus.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from schemas.vocab import PARTS

from .ellipsoids import Ellipsoid, ReverseTreeModel, fit_ellipsoid
from .hidden_forearm import FOREARMS, place_hidden_forearm
from .hold_trunks import (
    TRUNK_METHODS,
    TRUNKS,
    _cross,
    _norm,
    median_index,
    onto_axis,
    refine_trunks,
    running_spine,
    same_axis,
    shoulder_yaw,
    spine_axis,
    trunk_candidates_of,
)
from .hold_trunks import with_yaw as _with_yaw
from .hold_trunks import yaw as _yaw
from .segmentation import LABEL
from .trunk import moment_axis

__all__ = [
    "FOREARMS",
    "TRUNKS",
    "FrameFits",
    "HoldBuffer",
    "combine_fits",
    "fit_frame",
    "fit_hold",
    "frame_fits",
    "shoulder_blend",
    "shoulder_yaw",
    "spine_axis",
    "_cross",
    "_norm",
    "_with_yaw",
    "_yaw",
]

MAX_POINTS = 1500
#: The most the upper arms' line moves the upper trunk's surface yaw (deg, `shoulder_blend`).
SHOULDER_MAX_PULL_DEG = 2.0


@dataclass(frozen=True)
class FrameFits:
    """What the hold model needs of one kept frame: `fit_frame`'s per-part moment fits and (N, 3)
    points (camera frame, metres), and each forearm's median camera distance of its pixels (m,
    None with fewer than 15 pixels). pixel_count: each part's pixels with a depth reading (the
    points are thinned to at most MAX_POINTS; empty: take the points' count).

    trunks, trunk_yaw : the frame's trunks refined on `trunk_axis` (hold_trunks.refine_trunks)
    and their yaws (rad), empty when the frame was not refined (combine_fits then refines it on
    the combined frames' spine); trunk_axis : the spine (3,) they were refined on, None for
    each trunk's own moment axis.
    """

    frame_index: int
    fits: dict[str, Ellipsoid | None]
    points: dict[str, np.ndarray]
    forearm_distance_m: dict[str, float | None]
    trunks: dict[str, Ellipsoid] = field(default_factory=dict)
    trunk_yaw: dict[str, float] = field(default_factory=dict)
    trunk_axis: np.ndarray | None = None
    pixel_count: dict[str, int] = field(default_factory=dict)

    def pixels(self, part: str) -> int:
        """The part's pixel count on this frame (`pixel_count`, else its points')."""
        n = self.pixel_count.get(part)
        return len(self.points[part]) if n is None else n


def frame_fits(points: np.ndarray, labels: np.ndarray, frame_index: int = 0) -> FrameFits:
    """The per-frame half of the hold model: points (h, w, 3) float32 metres (NaN = no depth) and
    labels (h, w) uint8 of one frame."""
    seen = _part_points(points, labels)
    fits, pts = _fit_parts(seen)
    dist = {part: _median_distance_of(seen[part]) for part in FOREARMS}
    count = {part: len(seen[part]) for part in PARTS}
    return FrameFits(int(frame_index), fits, pts, dist, pixel_count=count)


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
    (bounds memory on very long holds). down : the unit vertical (3,) in the camera frame; when
    set, each kept frame's trunks are also refined on arrival, on the spine of the run's kept
    frames so far, that frame included (None: combine_fits refines them). `last_fit_ms` : time
    `add` spent fitting (0 when it fitted nothing).
    """

    def __init__(
        self, *, keep_hz: float = 5.0, max_frames: int = 80, down: np.ndarray | None = None
    ) -> None:
        if keep_hz <= 0:
            raise ValueError(f"keep_hz: must be > 0, got {keep_hz}")
        self.keep_hz = float(keep_hz)
        self.max_frames = int(max_frames)
        self.down = None if down is None else np.asarray(down, float) / np.linalg.norm(down)
        self.run_start: int | None = None
        self.frames: list[FrameFits] = []
        self.last_fit_ms = 0.0
        self._last_t: float | None = None
        self._pending: tuple[int, np.ndarray, np.ndarray] | None = None

    def clear(self) -> None:
        self.run_start = None
        self.frames = []
        self._last_t = None
        self._pending = None

    def add(
        self,
        run_start: int | None,
        frame_index: int,
        time_s: float,
        points: np.ndarray,
        labels: np.ndarray,
        *,
        defer: bool = False,
    ) -> bool:
        """points (h, w, 3) float32 metres (NaN = no depth) and labels (h, w) uint8 of one frame;
        run_start the frame where the current still run began (None: not still). True when the
        frame was kept. A frame kept with `defer` is fitted by the next `add` or `flush`, before
        anything else (so in the same order, and on the same frames, as without it), and is not
        in `since` until then: the declaring frame's own fit then follows its published model."""
        self.last_fit_ms = 0.0
        if run_start is None:
            self.clear()
            return False
        if run_start != self.run_start:
            self.clear()
            self.run_start = run_start
        self.flush()
        if self._last_t is not None and time_s - self._last_t < 1.0 / self.keep_hz - 1e-6:
            return False
        self._last_t = time_s
        if defer:
            self._pending = (int(frame_index), points, labels)
            return True
        t0 = time.perf_counter()
        self._append(frame_fits(points, labels, frame_index))
        self.last_fit_ms += (time.perf_counter() - t0) * 1e3
        return True

    def flush(self) -> None:
        """Fit the deferred frame now, if there is one (its time is added to `last_fit_ms`)."""
        if self._pending is None:
            return
        frame_index, points, labels = self._pending
        self._pending = None
        t0 = time.perf_counter()
        self._append(frame_fits(points, labels, frame_index))
        self.last_fit_ms += (time.perf_counter() - t0) * 1e3

    def _append(self, f: FrameFits) -> None:
        if self.down is not None:
            f = refined(f, self.down, self.frames)
        self.frames.append(f)
        if len(self.frames) > self.max_frames:
            del self.frames[0]

    def since(self, start_frame: int, *, max_frames: int = 15) -> list[FrameFits]:
        """Up to `max_frames` evenly spaced kept frames with index >= start_frame."""
        fr = [f for f in self.frames if f.frame_index >= start_frame]
        if len(fr) > max_frames:
            idx = np.round(np.linspace(0, len(fr) - 1, max_frames)).astype(int)
            fr = [fr[i] for i in idx]
        return fr


def refined(f: FrameFits, down: np.ndarray, before: list[FrameFits]) -> FrameFits:
    """f with its trunks refined on the spine of the median trunk centres of `before` and f
    (the hold's running spine estimate), down (3,) unit."""
    centres = {
        part: [g.fits[part].center for g in (*before, f) if g.fits[part] is not None]
        for part in TRUNKS
    }
    spine = running_spine(centres, down)
    trunks, yaws = refine_trunks(f.fits, f.points, down, spine)
    return replace(f, trunks=trunks, trunk_yaw=yaws, trunk_axis=spine)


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


def shoulder_blend(surface: float, shoulder: float, weight: float, max_pull: float) -> float:
    """The upper trunk's yaw (rad) from its surface's (`surface`) and the upper arms' line's
    (`shoulder`): moved toward the line by `weight` of their difference, but by at most
    `max_pull` (rad). The line is an independent cue while the arms hang from the shoulders;
    an arm held forward, raised or swung puts it tens of degrees off, and then it should not
    carry the reading (docs/nisa.md, "How far the arms' line may pull")."""
    return surface + float(np.clip(weight * (shoulder - surface), -max_pull, max_pull))


def combine_fits(
    per: list[FrameFits],
    down: np.ndarray,
    tree: ReverseTreeModel,
    *,
    shoulder_weight: float = 0.5,
    shoulder_max_pull_deg: float = SHOULDER_MAX_PULL_DEG,
    lower_trunk_method: str = TRUNK_METHODS["lower_trunk"],
    upper_trunk_method: str = TRUNK_METHODS["upper_trunk"],
    trunk_candidates: dict[str, list[Ellipsoid]] | None = None,
    trunk_yaws: dict[str, list[float]] | None = None,
) -> dict[str, Ellipsoid]:
    """The seven-part reverse-tree model of a hold from its kept frames' fits (`frame_fits`).

    lower_trunk_method, upper_trunk_method : `refine_trunk_orientation` methods
    (hold_trunks.TRUNK_METHODS). A frame whose trunks `HoldBuffer` refined on arrival with these
    methods is not refined again: its yaws are taken as they are, and the picked trunk is turned
    onto the combined frames' spine (hold_trunks.onto_axis) unless it was refined on that very
    spine; other frames are refined here on that spine, as `fit_hold` does for raw frames.
    shoulder_weight : weight of the upper arms' left-right line (`shoulder_yaw`) against the
    upper trunk's surface yaw (our trunk segmentation of a twisted chest is flattened by the arm
    in front of it; the arms' centres are an independent cue; it is dropped when the arms' span
    is shorter than the shoulders, `shoulder_yaw`'s `min_span_m`), by at most
    `shoulder_max_pull_deg` (`shoulder_blend`). The forearms are moved along
    their line of sight to the median distance of their (bare) pixels: the arms rule compares
    forearm and trunk distances, and the ellipsoid centre of a small, partly hidden forearm is
    noisier than its pixels' depth; a forearm hidden over the hold is then placed at the seen
    one's mirror image about the upper trunk (`hidden_forearm`). trunk_candidates: when a dict,
    it receives each trunk's per-frame refined ellipsoids, in frame order (the hold's spread is
    measured on them);
    trunk_yaws: when a dict, it receives their `_yaw`s (rad), in the same order.
    """
    if not 0.0 <= shoulder_weight <= 1.0:
        raise ValueError(f"shoulder_weight must be in [0, 1], got {shoulder_weight!r}")
    if not shoulder_max_pull_deg >= 0.0:
        raise ValueError(f"shoulder_max_pull_deg must be >= 0, got {shoulder_max_pull_deg!r}")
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
        if part in TRUNKS:
            cands = trunk_candidates_of(per, part, down, spine, methods[part])
            if not cands:
                fits[part] = None
                continue
            if trunk_candidates is not None:
                trunk_candidates[part] = [c.ellipsoid for c in cands]
            yaws = np.array([c.yaw for c in cands])
            if trunk_yaws is not None:
                trunk_yaws[part] = [float(y) for y in yaws]
            c = cands[median_index(yaws)]
            e = c.ellipsoid
            target = spine if spine is not None else moment_axis(c.fit, down)
            if not same_axis(c.axis, spine):  # refined on arrival, on the spine of that time
                e = onto_axis(e, target, down)
        else:
            cands = [f.fits[part] for f in per if f.fits[part] is not None]
            if not cands:
                fits[part] = None
                continue
            d = [float(np.linalg.norm(e.center - centres[part])) for e in cands]
            e = cands[int(np.argmin(d))]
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
            y = shoulder_blend(
                _yaw(up_t, down), ys, shoulder_weight, np.radians(shoulder_max_pull_deg)
            )
            fits["upper_trunk"] = _with_yaw(up_t, y, down)
    parts = tree.build(fits, down)
    parts = tree.complete(parts, down)
    for part in FOREARMS:
        e = parts.get(part)
        dist = _median_distance(per, part) if e is not None and not e.estimated else None
        if dist is not None:
            parts[part] = replace(e, center=e.center * (dist / float(np.linalg.norm(e.center))))
    pixels = {part: float(np.median([f.pixels(part) for f in per])) for part in FOREARMS}
    return place_hidden_forearm(parts, pixels, down)
