"""Static pose identification (paper III.C.3): a pose held still for at least 4 s.

Generic over per-frame feature vectors, so the multimodal pipeline (part bounding boxes) and the
skeleton baseline (joint positions) share it. Stillness is judged against an *anchor*: the feature
vector where the current still run began (a running median of the first frames of the run). A frame
is still when every feature lies within its tolerance of the anchor. Anchoring (rather than
frame-to-frame differences) means slow drift also ends a pose, while sub-tolerance sway does not.

Time comes from the stream's own clock (`time_s`), never from frame counts, so the detector works
at 30 Hz, at the paper's 6 Hz, or with dropped frames.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class StaticPoseEvent:
    """A static pose starts (declared after the hold) or ends (movement resumed)."""

    kind: str  # "start" | "end"
    pose_id: int
    start_frame: int  # frame where stillness began
    end_frame: int | None  # last still frame (on "end"), None on "start"
    frame_index: int  # frame at which the event was emitted
    time_s: float
    start_time_s: float = 0.0  # stream time where stillness began


class StillnessDetector:
    """Declares a static pose when features hold still for `min_hold_s` seconds.

    Parameters
    ----------
    min_hold_s : hold time before a pose is declared (NISA: 4 s).
    tolerance : scalar or (D,) array, absolute per-feature tolerance (units of the features), or
        None to use `rel_tolerance` x `scale` (e.g. a box's size) per feature.
    rel_tolerance, scale : with `scale` (D,) given per frame to `update`, tolerance is
        `max(rel_tolerance * scale, min_tolerance)`.
    min_tolerance : floor of the tolerance (feature units, e.g. pixels).
    max_gap_s : longest run of missing frames (features None / all NaN) that does not end a run.
    still_quantile, max_ratio : a frame is still when the `still_quantile` quantile of the
        per-feature |deviation| / tolerance is <= 1 and none exceeds `max_ratio` (segmentation
        jitters a box edge now and then; one moving part still moves several features far).
        The defaults (1, 1) are the strict all-features rule.
    group_size, max_moving_groups : with group_size > 1 the features form consecutive groups
        (e.g. 4 numbers per body-part box); a group moves when any of its features is beyond
        tolerance, and a frame is still while at most `max_moving_groups` groups move (one
        part's box jittering, as a segmented forearm's does, is not movement; a real movement
        moves two or more parts: forearm and upper arm, or the trunks). Replaces the quantile
        rule.
    multimodal_anchor : (groups only) a group is still while it lies within tolerance of the
        anchor *or of any exemplar*: the run's first `anchor_frames` frames, including the
        tolerated outliers among them in which at most `max_moving_groups + 1` groups moved.
        A part whose segmentation flips between two states (a hand at the chin taken by the
        head on one frame and by the forearm on the next) then holds still in both, instead of
        breaking the run whenever the flip and one more jittering part coincide. A real movement
        leaves every exemplar and still breaks the run.
    outlier_frames, outlier_frac, outlier_window_s : non-still frames tolerated within the last
        `outlier_window_s` of a run: at least `outlier_frames`, or `outlier_frac` of the frames
        measured in that window (glitches are a minority; a movement makes every frame move, so
        at 30 Hz it ends the pose within ~0.2 s).
    """

    def __init__(
        self,
        min_hold_s: float = 4.0,
        tolerance: float | np.ndarray | None = None,
        *,
        rel_tolerance: float = 0.2,
        min_tolerance: float = 5.0,
        max_gap_s: float = 0.5,
        outlier_frames: int = 1,
        outlier_frac: float = 0.0,
        outlier_window_s: float = 0.5,
        anchor_frames: int = 5,
        still_quantile: float = 1.0,
        max_ratio: float = 1.0,
        group_size: int = 1,
        max_moving_groups: int = 0,
        multimodal_anchor: bool = False,
    ) -> None:
        if min_hold_s <= 0:
            raise ValueError(f"min_hold_s: must be > 0, got {min_hold_s}")
        if rel_tolerance <= 0:
            raise ValueError(f"rel_tolerance: must be > 0, got {rel_tolerance}")
        if max_gap_s < 0:
            raise ValueError(f"max_gap_s: must be >= 0, got {max_gap_s}")
        self.min_hold_s = float(min_hold_s)
        self.tolerance = None if tolerance is None else np.asarray(tolerance, dtype=np.float64)
        self.rel_tolerance = float(rel_tolerance)
        self.min_tolerance = float(min_tolerance)
        self.max_gap_s = float(max_gap_s)
        self.outlier_frames = int(outlier_frames)
        self.outlier_frac = float(outlier_frac)
        self.outlier_window_s = float(outlier_window_s)
        self.anchor_frames = int(anchor_frames)
        if not 0 < still_quantile <= 1:
            raise ValueError(f"still_quantile: must be in (0, 1], got {still_quantile}")
        self.still_quantile = float(still_quantile)
        self.max_ratio = float(max_ratio)
        if group_size < 1:
            raise ValueError(f"group_size: must be >= 1, got {group_size}")
        self.group_size = int(group_size)
        self.max_moving_groups = int(max_moving_groups)
        self.multimodal_anchor = bool(multimodal_anchor)
        self.reset()

    def reset(self) -> None:
        self._run: list[np.ndarray] = []  # first frames of the run, for the anchor
        self._anchor: np.ndarray | None = None
        self._run_start: tuple[int, float] | None = None  # (frame, time) where stillness began
        self._last_still: tuple[int, float] | None = None
        self._miss_times: list[float] = []  # stream times of recent non-still frames
        self._recent: list[float] = []  # stream times of recent measured frames
        self._last_seen_t: float | None = None
        self.active_pose: int | None = None
        self._next_id = 1

    @property
    def still_since_frame(self) -> int | None:
        return None if self._run_start is None else self._run_start[0]

    def _tol(self, scale: np.ndarray | None, d: int) -> np.ndarray:
        if self.tolerance is not None:
            return np.broadcast_to(self.tolerance, (d,))
        if scale is None:
            return np.full(d, self.min_tolerance)
        return np.maximum(
            self.rel_tolerance * np.asarray(scale, dtype=np.float64), self.min_tolerance
        )

    def _end(self, frame_index: int, time_s: float) -> list[StaticPoseEvent]:
        events = []
        if self.active_pose is not None and self._run_start is not None:
            end = self._last_still[0] if self._last_still else frame_index
            events.append(
                StaticPoseEvent(
                    "end",
                    self.active_pose,
                    self._run_start[0],
                    end,
                    frame_index,
                    time_s,
                    self._run_start[1],
                )
            )
        self.active_pose = None
        self._run = []
        self._anchor = None
        self._run_start = None
        self._last_still = None
        self._miss_times = []
        return events

    def _start_run(self, f: np.ndarray, frame_index: int, time_s: float) -> None:
        self._run = [f]
        self._anchor = f.copy()
        self._run_start = (frame_index, time_s)
        self._last_still = (frame_index, time_s)
        self._miss_times = []

    def update(
        self,
        features: np.ndarray | None,
        time_s: float,
        frame_index: int,
        *,
        scale: np.ndarray | None = None,
    ) -> list[StaticPoseEvent]:
        """Feed one frame; returns the events it triggers (often none).

        features : (D,) float, or None when the frame had no usable measurement (missing).
        time_s : the frame's timestamp on the stream clock, seconds (must not decrease).
        scale : optional (D,) per-feature scale for relative tolerances (e.g. box width/height).
        """
        events: list[StaticPoseEvent] = []
        t = float(time_s)
        if self._last_seen_t is not None and t < self._last_seen_t - 1e-9:
            log.debug("time went backwards (%.3f < %.3f): restarting", t, self._last_seen_t)
            events += self._end(frame_index, t)
        f = None if features is None else np.asarray(features, dtype=np.float64).ravel()
        if f is not None and not np.all(np.isfinite(f)):
            f = None
        if f is None:
            # Missing frame: tolerated for max_gap_s since the last still frame, then the run ends.
            if self._last_still is not None and t - self._last_still[1] > self.max_gap_s:
                events += self._end(frame_index, t)
            return events
        self._last_seen_t = t
        # Measured frames of the last outlier_window_s (pruned here, so a long hold does not
        # grow the list).
        self._recent = [r for r in self._recent if t - r <= self.outlier_window_s] + [t]
        if self._anchor is None or self._anchor.shape != f.shape:
            events += self._end(frame_index, t)
            self._start_run(f, frame_index, t)
            return events
        tol = np.maximum(self._tol(scale, f.size), 1e-12)
        ratio = np.abs(f - self._anchor) / tol
        moving = None
        if self.group_size > 1 and f.size % self.group_size == 0:
            g = ratio.reshape(-1, self.group_size).max(axis=1)
            if self.multimodal_anchor and len(self._run) > 1:
                ex = np.abs(f[None, :] - np.stack(self._run)) / tol
                g = np.minimum(
                    g, ex.reshape(len(self._run), -1, self.group_size).max(axis=2).min(axis=0)
                )
            moving = int(np.sum(g > 1.0))
            still = moving <= self.max_moving_groups
        else:
            still = bool(
                np.quantile(ratio, self.still_quantile) <= 1.0 and ratio.max() <= self.max_ratio
            )
        gap = t - self._last_still[1]
        if still and gap <= self.max_gap_s + 1e-9:
            self._last_still = (frame_index, t)
            if len(self._run) < self.anchor_frames:
                self._run.append(f)
                self._anchor = np.median(np.stack(self._run), axis=0)
            if self.active_pose is None and t - self._run_start[1] >= self.min_hold_s - 1e-9:
                self.active_pose = self._next_id
                self._next_id += 1
                events.append(
                    StaticPoseEvent(
                        "start",
                        self.active_pose,
                        self._run_start[0],
                        None,
                        frame_index,
                        t,
                        self._run_start[1],
                    )
                )
            return events
        # Non-still frames are glitches while they stay a minority of the recent window (at most
        # `outlier_frac` of its measured frames, at least `outlier_frames`); a real movement
        # makes every frame non-still.
        self._miss_times = [m for m in self._miss_times if t - m <= self.outlier_window_s] + [t]
        allowed = max(self.outlier_frames, int(self.outlier_frac * max(len(self._recent), 1)))
        broken = len(self._miss_times) > allowed or gap > self.max_gap_s + 1e-9
        if (
            not broken
            and self.multimodal_anchor
            and moving is not None
            and moving <= self.max_moving_groups + 1
            and len(self._run) < self.anchor_frames
        ):
            self._run.append(f)  # a tolerated outlier: possibly a flickering part's other state
        if broken:
            events += self._end(frame_index, t)
            # The new run begins at the first moving frame that is now the new anchor: restart from
            # the latest frame (movement continues until features settle).
            self._start_run(f, frame_index, t)
        return events


#: Parts whose boxes are the stillness features, in order; the two forearms enter as one box.
FEATURE_PARTS = (
    "head",
    "upper_trunk",
    "lower_trunk",
    "left_upper_arm",
    "right_upper_arm",
    "lower_arms",
)


def part_box_features(
    boxes: dict, last: np.ndarray | None
) -> tuple[np.ndarray | None, np.ndarray | None]:
    """Stillness features of one frame's part boxes ({part: (x0, y0, x1, y1) px or None}):
    centre x, y, width, height of each of FEATURE_PARTS (24 numbers), and their scales (box
    width / height per number, for relative tolerances).

    The forearms enter as one box: in crossed or touching arms the split between left and right
    flips from frame to frame while their union holds still. A part missing on this frame keeps
    its value in `last` (the previous frame's features), or, with no `last`, reads 0 with
    scale 1: a part hidden from the stream's first frame on (a far arm behind a trunk turned
    away) holds still while it stays hidden, and moves when it comes into view. More than two
    missing make the frame a missing one: (None, None)."""
    fa = [b for b in (boxes.get("left_lower_arm"), boxes.get("right_lower_arm")) if b is not None]
    union = (
        None
        if not fa
        else (
            min(b[0] for b in fa),
            min(b[1] for b in fa),
            max(b[2] for b in fa),
            max(b[3] for b in fa),
        )
    )
    groups = [boxes.get(p) for p in FEATURE_PARTS[:-1]] + [union]
    f: list[float] = []
    s: list[float] = []
    missing = 0
    for i, b in enumerate(groups):
        if b is None:
            missing += 1
            if last is None:
                f.extend([0.0] * 4)
                s.extend([1.0] * 4)
                continue
            f.extend(last[4 * i : 4 * i + 4])
            s.extend([max(last[4 * i + 2], 1), max(last[4 * i + 3], 1)] * 2)
            continue
        w, h = b[2] - b[0], b[3] - b[1]
        f.extend([(b[0] + b[2]) / 2, (b[1] + b[3]) / 2, w, h])
        s.extend([w, h, w, h])
    if missing > 2:
        return None, None
    return np.asarray(f, float), np.asarray(s, float)
