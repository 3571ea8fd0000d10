"""Warnings logged once per burst: a flood of like messages writes one line, not thousands.

A warning under a given key is logged when none under that key was logged in the last
``period_s`` seconds; the ones in between are counted and the next logged line says how many
were left out. Counting in health stays exact: this only thins the log.
"""

from __future__ import annotations

import logging
import threading
import time
from typing import Callable

#: keys remembered at most (a hostile stream of distinct keys must not grow it without bound)
MAX_KEYS = 256


class BurstLog:
    """Rate-limited warnings per key (a topic, a kind of rejection), thread-safe."""

    def __init__(
        self,
        logger: logging.Logger,
        *,
        period_s: float = 10.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if period_s <= 0:
            raise ValueError(f"period_s: must be > 0, got {period_s}")
        self._logger = logger
        self._period = period_s
        self._clock = clock
        self._lock = threading.Lock()
        self._last: dict[str, float] = {}
        self._held: dict[str, int] = {}

    def warning(self, key: str, msg: str, *args: object) -> bool:
        """Log ``msg % args`` unless ``key`` was logged within the period; True if logged."""
        with self._lock:
            now = self._clock()
            last = self._last.get(key)
            if last is not None and now - last < self._period:
                self._held[key] = self._held.get(key, 0) + 1
                return False
            held = self._held.pop(key, 0)
            self._last.pop(key, None)
            self._last[key] = now
            while len(self._last) > MAX_KEYS:  # forget the oldest key
                old = next(iter(self._last))
                del self._last[old]
                self._held.pop(old, None)
        if held:
            self._logger.warning(
                msg + " (and %d more like it in the last %.0f s)", *args, held, self._period
            )
        else:
            self._logger.warning(msg, *args)
        return True

    def held(self, key: str) -> int:
        """Warnings under ``key`` counted but not logged since its last logged line."""
        with self._lock:
            return self._held.get(key, 0)
