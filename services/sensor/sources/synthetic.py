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
        label_margin: bool = False,
    ):
        """label_margin: sample the script with every hold's true measures clear of the
        thresholds by what a coder tells apart (`generate --label-margin`), so that agreement
        with the ground truth is scored on labels a coder could give; not with `script`."""
        from ..world import SyntheticWorld
        from ..world.sampling import sample_script
        from ..world.truth import CODER_MARGINS

        if label_margin and script is not None:
            raise ValueError("label_margin applies to sampled scripts, not to a given script")
        if label_margin:
            script = sample_script(seed, seconds, margins=CODER_MARGINS)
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
