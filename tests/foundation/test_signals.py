"""SIGTERM stops a process even when it lands while the main thread holds the stop event's lock.

Each case runs in its own interpreter (a handler installed in a test worker would outlive the
test), killed with SIGKILL if it hangs: a deadlocked handler also ignores the SIGTERM that
`subprocess`'s timeout would send.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def run_script(body: str, timeout_s: float = 30.0) -> str:
    proc = subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent(body)],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        out, _ = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
        raise AssertionError(f"hung for {timeout_s} s: {out!r}") from None
    assert proc.returncode == 0, out
    return out


def test_a_signal_inside_the_events_own_lock_still_sets_it():
    # Event.wait takes the event's lock for a few bytecodes before it blocks; a handler that ran
    # event.set() right there waited on that lock for ever. `accessibot up` once hung after its
    # ready line had been read and SIGTERM sent, the moment it enters that wait.
    out = run_script(
        """
        import os, signal, time
        from services.runtime.signals import stop_on_signals
        stop = stop_on_signals()
        with stop._cond:  # as Event.wait holds it
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.2)
        print("stopped" if stop.wait(10) else "not stopped")
        """
    )
    assert out.strip() == "stopped"


def test_on_signals_passes_each_signal_to_the_callback():
    out = run_script(
        """
        import os, queue, signal
        from services.runtime.signals import on_signals
        got = queue.Queue()
        on_signals(got.put)
        for s in (signal.SIGINT, signal.SIGTERM):
            os.kill(os.getpid(), s)
            print(int(got.get(timeout=10)))
        """
    )
    assert [int(x) for x in out.split()] == [int(signal.SIGINT), int(signal.SIGTERM)]
