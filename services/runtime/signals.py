"""SIGINT and SIGTERM handlers that cannot deadlock the process they are meant to stop.

Python runs a signal handler on the main thread between two bytecodes, possibly while that
thread holds a lock the handler needs. `threading.Event.wait` holds the event's own lock for a
few bytecodes before it blocks, so a handler that calls `set()` on the event the main thread
is about to wait on can wait for that lock for ever, and the process then ignores every later
SIGTERM too (only SIGKILL ends it). The handlers here only start a short-lived thread, which
runs the callback once the main thread has let go of whatever it held.
"""

from __future__ import annotations

import signal
import threading
from typing import Callable

SIGNALS = (signal.SIGINT, signal.SIGTERM)


def on_signals(callback: Callable[[int], None]) -> None:
    """Run `callback(signum)` in a new thread on each SIGINT or SIGTERM (install from the main
    thread)."""

    def handler(signum: int, _frame: object) -> None:
        threading.Thread(target=callback, args=(signum,), name="on-signal", daemon=True).start()

    for s in SIGNALS:
        signal.signal(s, handler)


def stop_on_signals() -> threading.Event:
    """An event set by SIGINT or SIGTERM."""
    stop = threading.Event()
    on_signals(lambda _signum: stop.set())
    return stop
