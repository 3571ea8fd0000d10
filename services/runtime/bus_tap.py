"""Every sample of a key expression, latched topics' last values first (record and view).

A plain subscriber misses what latched topics (level, static pose, interaction state, health)
published before it started. Advanced subscribers ask the publishers' caches for those values
first; then one plain subscriber takes over every key (one subscriber keeps the bus order
across keys, which replay reproduces) and the advanced ones are withdrawn. A sample that both
delivered while they overlapped is passed on once.
"""

from __future__ import annotations

import threading
import time
from typing import Callable

import zenoh
import zenoh.ext as zext

from schemas.topics import ALL_TOPICS, ROOT

#: key expressions of every latched topic, any robot
LATCHED_KEYS: tuple[str, ...] = (
    *(f"{ROOT}/*/{t.suffix}" for t in ALL_TOPICS if t.latched),
    f"{ROOT}/*/*/health",
)

#: (key, payload, receive time ns, sender's timestamp ns)
SampleCallback = Callable[[str, bytes, int, int], None]


class BusTap:
    """Subscribe to ``keys`` and hand each sample to ``callback`` (on Zenoh's threads).

    history: False skips the latched topics' cached values (a rate must not count them).
    """

    def __init__(
        self,
        session: zenoh.Session,
        keys: str,
        callback: SampleCallback,
        *,
        history: bool = True,
        history_wait_s: float = 0.3,
    ) -> None:
        self._keys = zenoh.KeyExpr(keys)
        self._callback = callback
        self._lock = threading.Lock()
        self._from_history: set[tuple[str, bytes]] = set()
        self._from_live: set[tuple[str, bytes]] | None = set()  # None once history is closed
        caches = (
            [
                zext.declare_advanced_subscriber(
                    session,
                    k,
                    self._on_history,
                    history=zext.HistoryConfig(detect_late_publishers=True, max_samples=1),
                )
                for k in LATCHED_KEYS
                if self._keys.intersects(zenoh.KeyExpr(k))
            ]
            if history
            else []
        )
        if caches and history_wait_s > 0:
            time.sleep(history_wait_s)  # the cached values go out before the live stream
        self._sub = session.declare_subscriber(self._keys, self._on_sample)
        for sub in caches:
            sub.undeclare()
        with self._lock:
            self._from_live = None

    def _emit(self, key: str, payload: bytes, sample: zenoh.Sample) -> None:
        ts = sample.timestamp
        pub_ns = int(ts.get_time().timestamp() * 1e9) if ts is not None else time.time_ns()
        self._callback(key, payload, time.time_ns(), pub_ns)

    def _on_history(self, sample: zenoh.Sample) -> None:
        key, payload = str(sample.key_expr), sample.payload.to_bytes()
        if not self._keys.intersects(sample.key_expr):
            return
        with self._lock:
            if self._from_live is None or (key, payload) in self._from_live:
                return
            self._from_history.add((key, payload))
        self._emit(key, payload, sample)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        key, payload = str(sample.key_expr), sample.payload.to_bytes()
        if self._from_history or self._from_live is not None:
            with self._lock:
                if (key, payload) in self._from_history:
                    self._from_history.discard((key, payload))
                    return
                if self._from_live is not None:
                    self._from_live.add((key, payload))
        self._emit(key, payload, sample)

    def close(self) -> None:
        self._sub.undeclare()
