"""The user followed from frame to frame, as the prior of `persons.find_persons`.

A hand resting on the head or an arm raised beside it can defeat the head-and-shoulders fit for a
whole hold while the silhouette stays where the person was; `find_persons` then carries the
previous frame's head over to the component that overlaps its box. This class decides which
previous user may serve as that prior. Times are the stream's clock, seconds.
"""

from __future__ import annotations

from .persons import PersonDetection


class UserTrack:
    """Last frame's user, kept as a prior for at most `max_gap_s` between frames and
    `max_track_s` since the last real (not carried-over) head-and-shoulders fit."""

    def __init__(self, *, max_gap_s: float = 0.5, max_track_s: float = 30.0) -> None:
        if max_gap_s <= 0 or max_track_s <= 0:
            raise ValueError("max_gap_s and max_track_s must be > 0")
        self.max_gap_s = float(max_gap_s)
        self.max_track_s = float(max_track_s)
        self._user: PersonDetection | None = None
        self._t = 0.0
        self._fitted_t = 0.0

    def update(self, user: PersonDetection, time_s: float) -> None:
        """Record this frame's user (`user.tracked`: its head was carried over)."""
        if not user.tracked or self._user is None:
            self._fitted_t = float(time_s)
        self._user, self._t = user, float(time_s)

    def prior(self, time_s: float) -> PersonDetection | None:
        """The user to pass as `find_persons(prior=...)` for a frame at `time_s`, or None."""
        if self._user is None or time_s < self._t:
            return None
        if time_s - self._t > self.max_gap_s or time_s - self._fitted_t > self.max_track_s:
            return None
        return self._user
