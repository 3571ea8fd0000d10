"""Per-service counters and stage timings, turned into a Health message."""

from __future__ import annotations

import os
import socket
import threading
import time
from collections import defaultdict, deque
from contextlib import contextmanager
from typing import Iterator

import numpy as np

from schemas.health import Health, StageTiming


class HealthReporter:
    """Thread-safe counters (received, published, malformed, stale drops), stage timings, state.

    Timings keep the last ``window`` samples per stage; medians and p95 are over that window.
    """

    def __init__(self, service: str, *, window: int = 300, clock=time.time) -> None:
        self.service = service
        self.instance = f"{socket.gethostname()}-{os.getpid()}"
        self._clock = clock
        self._started = clock()
        self._lock = threading.Lock()
        self._window = window
        self._received: dict[str, int] = defaultdict(int)
        self._published: dict[str, int] = defaultdict(int)
        self._malformed: dict[str, int] = defaultdict(int)
        self._stale: dict[str, int] = defaultdict(int)
        self._stages: dict[str, deque[float]] = {}
        self._stage_counts: dict[str, int] = defaultdict(int)
        self._counters: dict[str, float] = {}
        self.last_error = ""
        self.state = "starting"
        self.detail = ""

    def received(self, topic: str) -> None:
        with self._lock:
            self._received[topic] += 1

    def published(self, topic: str) -> None:
        with self._lock:
            self._published[topic] += 1

    def malformed(self, topic: str, error: str) -> None:
        with self._lock:
            self._malformed[topic] += 1
            self.last_error = f"{topic}: {error}"[:500]

    def stale(self, topic: str, n: int = 1) -> None:
        with self._lock:
            self._stale[topic] += n

    def error(self, error: str) -> None:
        with self._lock:
            self.last_error = error[:500]

    def set_counter(self, name: str, value: float) -> None:
        with self._lock:
            self._counters[name] = float(value)

    def increment(self, name: str, by: float = 1.0) -> None:
        with self._lock:
            self._counters[name] = self._counters.get(name, 0.0) + by

    def set_state(self, state: str, detail: str = "") -> None:
        self.state, self.detail = state, detail[:500]

    def record_stage(self, stage: str, ms: float) -> None:
        with self._lock:
            q = self._stages.get(stage)
            if q is None:
                q = self._stages[stage] = deque(maxlen=self._window)
            q.append(float(ms))
            self._stage_counts[stage] += 1

    def record_stages(self, timings_ms: dict[str, float]) -> None:
        for stage, ms in timings_ms.items():
            self.record_stage(stage, ms)

    @contextmanager
    def stage(self, stage: str) -> Iterator[None]:
        """Time the block as ``stage`` (milliseconds)."""
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.record_stage(stage, (time.perf_counter() - t0) * 1e3)

    def count(self, kind: str, topic: str) -> int:
        """A counter's value (kind: received, published, malformed, stale)."""
        table = {
            "received": self._received,
            "published": self._published,
            "malformed": self._malformed,
            "stale": self._stale,
        }[kind]
        with self._lock:
            return table.get(topic, 0)

    def snapshot(self) -> Health:
        with self._lock:
            stages = {}
            for name, q in self._stages.items():
                arr = np.fromiter(q, dtype=float)
                stages[name] = StageTiming(
                    count=self._stage_counts[name],
                    median_ms=float(np.median(arr)),
                    p95_ms=float(np.percentile(arr, 95)),
                )
            return Health(
                service=self.service,
                instance=self.instance,
                pid=os.getpid(),
                started_time_s=self._started,
                time_s=self._clock(),
                state=self.state
                if self.state in ("starting", "ok", "degraded", "stopping")
                else "ok",
                detail=self.detail,
                received=dict(self._received),
                published=dict(self._published),
                malformed=dict(self._malformed),
                dropped_stale=dict(self._stale),
                last_error=self.last_error,
                stages=stages,
                counters=dict(self._counters),
            )
