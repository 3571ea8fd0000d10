"""The user followed from frame to frame, as the prior of `persons.find_persons`.

A hand resting on the head or an arm raised beside it can defeat the head-and-shoulders fit for a
whole hold while the silhouette stays where the person was; `find_persons` then carries the
previous frame's head over to the component that overlaps its box. This class decides which
previous user may serve as that prior, and whether the prior stays the user while someone else
is nearer: a passer-by crossing between the robot and its participant is in view for a second
or two, a new participant stepping up stays. Times are the stream's clock, seconds.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from .persons import PersonDetection, PersonsResult, find_persons

#: another person counts as nearer than the user beyond this margin (m; persons' tie margin)
NEARER_M = 0.05


class UserTrack:
    """Last frame's user, kept as a prior for at most `max_gap_s` between frames and
    `max_track_s` since the last real (not carried-over) head-and-shoulders fit; it stays the
    user (`keeps_user`) until another person has been nearer for `switch_s`."""

    def __init__(
        self, *, max_gap_s: float = 0.5, max_track_s: float = 30.0, switch_s: float = 3.0
    ) -> None:
        if max_gap_s <= 0 or max_track_s <= 0 or switch_s < 0:
            raise ValueError("max_gap_s and max_track_s must be > 0, switch_s >= 0")
        self.max_gap_s = float(max_gap_s)
        self.max_track_s = float(max_track_s)
        self.switch_s = float(switch_s)
        self._user: PersonDetection | None = None
        self._t = 0.0
        self._fitted_t = 0.0
        self._nearer_since: float | None = None

    def update(
        self, user: PersonDetection, time_s: float, persons: Sequence[PersonDetection] = ()
    ) -> None:
        """Record this frame's user (`user.tracked`: its head was carried over) among the
        `persons` found on the frame: one nearer than the user by over `NEARER_M` starts (or
        goes on with) the time since someone else was nearer; none resets it."""
        if not user.tracked or self._user is None:
            self._fitted_t = float(time_s)
        self._user, self._t = user, float(time_s)
        nearer = any(p.median_depth_m < user.median_depth_m - NEARER_M for p in persons)
        if not nearer:
            self._nearer_since = None
        elif self._nearer_since is None:
            self._nearer_since = float(time_s)

    def keeps_user(self, time_s: float) -> bool:
        """Whether `find_persons` should keep the prior as the user on a frame at `time_s`
        (`keep_prior`): until someone else has been nearer for `switch_s`."""
        return self._nearer_since is None or time_s - self._nearer_since < self.switch_s

    def prior(self, time_s: float) -> PersonDetection | None:
        """The user to pass as `find_persons(prior=...)` for a frame at `time_s`, or None."""
        if self._user is None or time_s < self._t:
            return None
        if time_s - self._t > self.max_gap_s or time_s - self._fitted_t > self.max_track_s:
            return None
        return self._user

    def find(
        self,
        depth_mm: np.ndarray,
        candidates: np.ndarray,
        intrinsics: dict,
        time_s: float,
        *,
        scale: int = 1,
    ) -> PersonsResult:
        """`persons.find_persons` on a frame at `time_s` with this track's prior, kept as the
        user while `keeps_user`; arguments as find_persons'. `update` records the user."""
        return find_persons(
            depth_mm,
            candidates,
            intrinsics,
            scale=scale,
            prior=self.prior(time_s),
            keep_prior=self.keeps_user(time_s),
        )
