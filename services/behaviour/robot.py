"""Robot adapters consuming RobotAction records: a console renderer and espeak-ng speech.

The console renderer prints one readable line per action (rule, face, voice, gestures,
utterance). The espeak-ng voice speaks each utterance at the action's rate (``-s``, words per
minute) and pitch (``-p``, 0-99), one at a time in order on a worker thread; an action with
``silence`` (emergency stop) drops the queue and kills the utterance being spoken at once. When
espeak-ng is not installed the voice says so once, on one line, and the robot is text-only.
"""

from __future__ import annotations

import logging
import queue
import shutil
import subprocess
import sys
import threading
import time
from typing import IO, Callable

from schemas.interaction import RobotAction

log = logging.getLogger(__name__)


def format_action(a: RobotAction) -> str:
    """One line: ``[rule] face voice gestures: "utterance"``."""
    gestures = ",".join(a.gestures) or "-"
    if a.silence:
        return f"[{a.rule}] SILENCE (emergency stop)"
    level = f" level={a.level}" if a.level else ""
    return (
        f"[{a.rule}] face={a.face} voice={a.voice_rate_wpm}wpm/p{a.voice_pitch} "
        f'gestures={gestures}{level}: "{a.utterance}"'
    )


class ConsoleRobot:
    """Prints :func:`format_action` of each action to ``stream`` (stdout by default)."""

    def __init__(self, stream: IO[str] | None = None) -> None:
        self.stream = stream

    def __call__(self, action: RobotAction) -> None:
        stream = self.stream or sys.stdout
        stream.write(format_action(action) + "\n")
        stream.flush()


class EspeakVoice:
    """Speaks utterances with espeak-ng, sequentially, interruptible by a silence action.

    Parameters
    ----------
    executable : str
        espeak-ng program name or path, looked up with ``which``.
    voice : str
        espeak-ng voice (``-v``).
    popen, which : callables
        Injected for tests (default ``subprocess.Popen`` and ``shutil.which``).
    """

    def __init__(
        self,
        *,
        executable: str = "espeak-ng",
        voice: str = "en",
        popen: Callable[..., subprocess.Popen] = subprocess.Popen,
        which: Callable[[str], str | None] = shutil.which,
    ) -> None:
        self.path = which(executable)
        self.voice = voice
        self._popen = popen
        self._queue: queue.Queue = queue.Queue()  # (epoch, action) or None to stop
        self._pending = 0
        self._current: subprocess.Popen | None = None
        self._lock = threading.Lock()
        self._epoch = 0  # bumped by silence: queued utterances of an older epoch are dropped
        self.spoken = 0
        self.failed = 0
        self._thread: threading.Thread | None = None
        if self.path is None:
            log.warning(
                "%s not found: the robot's speech is text-only (install espeak-ng)", executable
            )

    @property
    def available(self) -> bool:
        return self.path is not None

    def command(self, action: RobotAction) -> list[str]:
        """The espeak-ng command line for ``action`` (text goes to stdin)."""
        return [
            self.path or "espeak-ng",
            "-v",
            self.voice,
            "-s",
            str(action.voice_rate_wpm),
            "-p",
            str(action.voice_pitch),
            "--stdin",
        ]

    def __call__(self, action: RobotAction) -> None:
        """Queue ``action``'s utterance, or silence everything now if ``action.silence``."""
        if action.silence:
            self.silence()
            return
        if not self.available or not action.utterance:
            return
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="espeak", daemon=True)
            self._thread.start()
        with self._lock:
            epoch = self._epoch
            self._pending += 1
        self._queue.put((epoch, action))

    def silence(self) -> None:
        """Drop queued utterances and kill the one being spoken."""
        with self._lock:
            self._epoch += 1
            proc = self._current
        if proc is not None and proc.poll() is None:
            proc.kill()

    def _run(self) -> None:
        while True:
            item = self._queue.get()
            if item is None:
                return
            try:
                self._speak(*item)
            finally:
                with self._lock:
                    self._pending -= 1
                    self._current = None

    def _speak(self, epoch: int, action: RobotAction) -> None:
        with self._lock:
            if epoch != self._epoch:
                return
            try:
                proc = self._popen(
                    self.command(action),
                    stdin=subprocess.PIPE,
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL,
                )
            except OSError as exc:
                self.failed += 1
                log.warning("espeak-ng failed: %s", exc)
                return
            self._current = proc
        try:
            proc.communicate(action.utterance.encode("utf-8"), timeout=120)
        except (subprocess.TimeoutExpired, OSError) as exc:
            proc.kill()
            self.failed += 1
            log.warning("espeak-ng utterance failed: %s", exc)
            return
        if proc.returncode == 0:
            self.spoken += 1
        elif epoch == self._epoch:  # killed by silence is not a failure
            self.failed += 1

    def close(self) -> None:
        """Silence and stop the worker."""
        self.silence()
        if self._thread is not None:
            self._queue.put(None)
            self._thread.join(timeout=2.0)
            self._thread = None

    def wait_idle(self, timeout: float = 5.0) -> bool:
        """Block until the queue is drained (tests and offline runs)."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            with self._lock:
                if self._pending == 0:
                    return True
            time.sleep(0.01)
        return False


class Robot:
    """Console renderer plus (optional) espeak-ng voice: ``robot(action)`` does both."""

    def __init__(
        self,
        *,
        tts: bool = True,
        console: bool = True,
        stream: IO[str] | None = None,
        voice: EspeakVoice | None = None,
    ) -> None:
        self.console = ConsoleRobot(stream) if console else None
        self.voice = voice or (EspeakVoice() if tts else None)

    def __call__(self, action: RobotAction) -> None:
        if self.console is not None:
            self.console(action)
        if self.voice is not None:
            self.voice(action)

    def close(self) -> None:
        if self.voice is not None:
            self.voice.close()
