"""Per-stage wall time of one frame (the `timings_ms` of FrameResult and of health)."""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager


@contextmanager
def stage_timer(timings_ms: dict[str, float], stage: str) -> Iterator[None]:
    """Add the block's wall time (ms) to `timings_ms[stage]` (a stage may run in pieces)."""
    t0 = time.perf_counter()
    try:
        yield
    finally:
        timings_ms[stage] = timings_ms.get(stage, 0.0) + (time.perf_counter() - t0) * 1e3
