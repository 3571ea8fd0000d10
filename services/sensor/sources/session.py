"""Frames of a recorded session folder ("accessibot-rgbd/1"), depth in millimetres whatever the
session's depth_scale (SessionReader converts frames and background when it reads them)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np

from ..session_format import SessionReader
from .base import SourceFrame, SyntheticTruth


class SessionSource:
    """Frames of a recorded session folder; bad frames are skipped (logged) by default."""

    def __init__(self, path: str | Path, *, loop: bool = False, on_error: str = "skip"):
        self.reader = SessionReader(path, on_error=on_error)
        self.fps, self.loop = self.reader.meta.fps, loop
        self.intrinsics = self.reader.intrinsics
        self.gravity = self.reader.gravity
        self._truth = self.reader.truth()
        self._joints = self.reader.joints()

    def __iter__(self) -> Iterator[SourceFrame]:
        n = len(self.reader)
        span = n / self.fps
        k = 0
        while True:
            for f in self.reader:
                truth = None
                if f.labels is not None or self._truth is not None:
                    truth = SyntheticTruth(
                        f.labels,
                        (self._truth or {}).get(f.index),
                        (self._joints or {}).get(f.index, {}),
                    )
                yield SourceFrame(
                    f.index + k * n,
                    f.timestamp_s + k * span,
                    f.color_bgr,
                    f.depth_mm,
                    self.intrinsics,
                    self.gravity,
                    truth,
                )
            k += 1
            if not self.loop or n == 0:
                return

    def background_frames(self, n: int) -> list[np.ndarray]:
        return self.reader.background()[:n]

    def close(self) -> None:
        pass
