"""Frames of the synthetic world (services.sensor.world), with their ground truth."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np

from .base import SourceFrame, SyntheticTruth


class SyntheticSource:
    """Frames of a SyntheticWorld; with `loop` the script repeats (time keeps increasing)."""

    def __init__(
        self,
        *,
        seed: int = 0,
        fps: float = 30.0,
        script: str | Path | None = None,
        seconds: float = 120.0,
        loop: bool = True,
        gravity: bool = True,
    ):
        from ..world import SyntheticWorld

        self.world = SyntheticWorld(
            seed, fps, seconds=seconds, script=script, write_gravity=gravity
        )
        self.fps, self.loop = float(fps), loop
        self.intrinsics = self.world.intrinsics
        self.gravity = self.world.gravity if gravity else None

    def __iter__(self) -> Iterator[SourceFrame]:
        n, k = len(self.world), 0
        while True:
            for i in range(n):
                f = self.world.render(i)
                yield SourceFrame(
                    k * n + i,
                    (k * n + i) / self.fps,
                    f.color_bgr,
                    f.depth_mm,
                    self.intrinsics,
                    self.gravity,
                    SyntheticTruth(f.labels, f.truth, f.joints),
                )
            k += 1
            if not self.loop:
                return

    def background_frames(self, n: int) -> list[np.ndarray]:
        return self.world.background_frames(n)

    def close(self) -> None:
        pass
