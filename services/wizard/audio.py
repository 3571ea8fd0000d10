"""Audio for the operator: synthetic participant speech (espeak-ng) and an optional microphone.

In the embedded default there is no microphone: the scripted participant's lines are spoken by
espeak-ng and put on ``sensor/audio`` as the robot's microphone would, so the operator hears them
in the console. ``espeak-ng`` and ``sounddevice`` are optional; without them this module says so
in one line and the rest of the wizard works.
"""

from __future__ import annotations

import io
import logging
import shutil
import subprocess
import threading
import time
import wave
from typing import Callable, Iterator

log = logging.getLogger(__name__)


class AudioUnavailable(RuntimeError):
    """The requested audio source is not available here (one-line reason)."""


def espeak_available() -> bool:
    return shutil.which("espeak-ng") is not None


def wav_to_pcm(data: bytes) -> tuple[bytes, int, int]:
    """WAV bytes -> (pcm_s16le bytes, sample_rate Hz, channels); ValueError if not 16-bit WAV.

    espeak-ng --stdout writes a streaming header with unknown length (0xFFFFFFFF); the frames
    are then taken as everything after the header.
    """
    try:
        with wave.open(io.BytesIO(data)) as w:
            if w.getsampwidth() != 2:
                raise ValueError(f"WAV has {8 * w.getsampwidth()}-bit samples, need 16")
            rate, channels = w.getframerate(), w.getnchannels()
            frames = w.readframes(w.getnframes())
    except (wave.Error, EOFError) as exc:
        raise ValueError(f"not a WAV file: {exc}") from None
    if not frames:
        idx = data.find(b"data")
        frames = data[idx + 8 :] if idx >= 0 else b""
    frames = frames[: len(frames) - len(frames) % (2 * channels)]
    return frames, rate, channels


def synthesize(
    text: str,
    *,
    voice: str = "en-us",
    rate_wpm: int = 160,
    pitch: int = 50,
    timeout_s: float = 10.0,
) -> tuple[bytes, int]:
    """Speak ``text`` with espeak-ng; (mono pcm_s16le bytes, sample_rate). AudioUnavailable."""
    exe = shutil.which("espeak-ng")
    if exe is None:
        raise AudioUnavailable("espeak-ng is not installed; the scripted participant is silent")
    try:
        proc = subprocess.run(
            [
                exe,
                "--stdout",
                "-v",
                voice,
                "-s",
                str(int(rate_wpm)),
                "-p",
                str(int(pitch)),
                "--",
                text,
            ],
            capture_output=True,
            timeout=timeout_s,
            check=False,
        )
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise AudioUnavailable(f"espeak-ng failed: {exc}") from None
    if proc.returncode != 0:
        raise AudioUnavailable(f"espeak-ng failed: {proc.stderr.decode(errors='replace')[:200]}")
    pcm, sr, _ = wav_to_pcm(proc.stdout)
    return pcm, sr


def chunks(
    pcm: bytes, sample_rate: int, *, channels: int = 1, chunk_ms: int = 100
) -> Iterator[bytes]:
    """Split pcm_s16le bytes into chunks of ``chunk_ms`` (the last may be shorter)."""
    if chunk_ms <= 0:
        raise ValueError(f"chunk_ms must be > 0, not {chunk_ms}")
    step = max(2 * channels, int(sample_rate * chunk_ms / 1000) * 2 * channels)
    for i in range(0, len(pcm), step):
        yield pcm[i : i + step]


class PacedAudioOut:
    """Publishes PCM chunks at real-time pace on a worker thread, one utterance after another.

    ``emit(seq, data, sample_rate, channels, text)`` is called per chunk (the service turns it
    into an AudioChunk). Pacing keeps the bus looking like a live microphone.
    """

    def __init__(
        self,
        emit: Callable[[int, bytes, int, int, str | None], None],
        *,
        chunk_ms: int = 100,
        clock=time.monotonic,
        sleep=time.sleep,
    ) -> None:
        self._emit, self._chunk_ms = emit, chunk_ms
        self._clock, self._sleep = clock, sleep
        self._queue: list[tuple[bytes, int, str | None]] = []
        self._cond = threading.Condition()
        self._stop = False
        self._busy = False
        self.seq = 0
        self._thread = threading.Thread(target=self._run, name="wizard:audio", daemon=True)
        self._thread.start()

    def speak(self, pcm: bytes, sample_rate: int, text: str | None = None) -> None:
        with self._cond:
            self._queue.append((pcm, sample_rate, text))
            self._cond.notify()

    def idle(self) -> bool:
        with self._cond:
            return not self._queue and not self._busy

    def _run(self) -> None:
        while True:
            with self._cond:
                while not self._queue and not self._stop:
                    self._cond.wait(0.5)
                if self._stop:
                    return
                pcm, sr, text = self._queue.pop(0)
                self._busy = True
            t0 = self._clock()
            for i, data in enumerate(chunks(pcm, sr, chunk_ms=self._chunk_ms)):
                if self._stop:
                    return
                delay = t0 + i * self._chunk_ms / 1000 - self._clock()
                if delay > 0:
                    self._sleep(delay)
                try:
                    self._emit(self.seq, data, sr, 1, text if i == 0 else None)
                except Exception:
                    log.exception("audio chunk could not be published")
                self.seq += 1
            with self._cond:
                self._busy = False

    def close(self) -> None:
        with self._cond:
            self._stop = True
            self._cond.notify_all()
        self._thread.join(timeout=2.0)


class Microphone:
    """A real microphone through ``sounddevice`` (imported lazily; optional)."""

    def __init__(
        self,
        emit: Callable[[int, bytes, int, int, str | None], None],
        *,
        sample_rate: int = 16000,
        chunk_ms: int = 100,
        device: str | None = None,
    ) -> None:
        try:
            import sounddevice  # noqa: PLC0415 - optional dependency
        except (ImportError, OSError) as exc:
            raise AudioUnavailable(
                f"microphone disabled: sounddevice is not usable ({exc}); pip install sounddevice"
            ) from None
        self._seq = 0

        def callback(indata, _frames, _time, status) -> None:
            if status:
                log.debug("microphone: %s", status)
            emit(self._seq, bytes(indata), sample_rate, 1, None)
            self._seq += 1

        try:
            self._stream = sounddevice.RawInputStream(
                samplerate=sample_rate,
                channels=1,
                dtype="int16",
                device=device,
                blocksize=int(sample_rate * chunk_ms / 1000),
                callback=callback,
            )
            self._stream.start()
        except Exception as exc:
            raise AudioUnavailable(f"microphone disabled: {exc}".splitlines()[0]) from None

    def close(self) -> None:
        self._stream.stop()
        self._stream.close()
