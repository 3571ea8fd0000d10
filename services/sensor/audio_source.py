"""The robot's microphone for ``sensor/audio``: PortAudio capture or a WAV file, in chunks.

The paper's operator listened to the participant through a microphone on the robot (V.C); the
sensor service publishes it so the wizard's console plays it. Sources (``--audio``):

- ``none``: no audio (default);
- ``mic`` or ``mic:DEVICE``: PortAudio through ``sounddevice`` (imported only here, so the
  service runs without it); DEVICE is a name or an index as ``python -m sounddevice`` lists;
- ``wav:PATH``: a 16-bit PCM WAV file, paced at real time (tests, demos, a recorded session).

Each source calls ``emit(seq, data, sample_rate, channels)`` from its own thread with
pcm_s16le chunks of ``chunk_ms``. No bus import: the service wires ``emit`` to the publisher.
"""

from __future__ import annotations

import logging
import threading
import time
import wave
from pathlib import Path
from typing import Callable

log = logging.getLogger(__name__)
Emit = Callable[[int, bytes, int, int], None]


class AudioSourceError(ValueError):
    """An audio source that cannot be opened (one line naming why)."""


class WavSource:
    """A 16-bit PCM WAV file played out in ``chunk_ms`` chunks at real-time pace.

    ``loop``: start again at the end; ``pace``: False emits as fast as the consumer takes it.
    """

    def __init__(
        self, path: Path | str, *, chunk_ms: int = 100, loop: bool = False, pace: bool = True
    ) -> None:
        if chunk_ms <= 0:
            raise AudioSourceError(f"chunk_ms must be > 0, got {chunk_ms}")
        self.path = Path(path)
        try:
            with wave.open(str(self.path), "rb") as w:
                width, self.sample_rate = w.getsampwidth(), w.getframerate()
                self.channels = w.getnchannels()
                self.pcm = w.readframes(w.getnframes())
        except FileNotFoundError:
            raise AudioSourceError(f"audio file {self.path} does not exist") from None
        except (wave.Error, EOFError, OSError) as exc:
            raise AudioSourceError(
                f"audio file {self.path} is not a PCM WAV file ({exc})"
            ) from None
        if width != 2:
            raise AudioSourceError(
                f"audio file {self.path} has {8 * width}-bit samples; "
                "sensor/audio carries 16-bit PCM"
            )
        if not 4000 <= self.sample_rate <= 96000 or self.channels not in (1, 2):
            raise AudioSourceError(
                f"audio file {self.path}: {self.sample_rate} Hz, "
                f"{self.channels} channels (need 4-96 kHz, mono or stereo)"
            )
        if not self.pcm:
            raise AudioSourceError(f"audio file {self.path} has no samples")
        self.chunk_ms, self.loop, self.pace = chunk_ms, loop, pace
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.finished = threading.Event()

    def chunks(self) -> list[bytes]:
        step = max(1, int(self.sample_rate * self.chunk_ms / 1000)) * 2 * self.channels
        return [self.pcm[i : i + step] for i in range(0, len(self.pcm), step)]

    def start(self, emit: Emit) -> None:
        self._thread = threading.Thread(
            target=self._run, args=(emit,), name="sensor:audio", daemon=True
        )
        self._thread.start()

    def _run(self, emit: Emit) -> None:
        seq, parts = 0, self.chunks()
        t0 = time.monotonic()
        while not self._stop.is_set():
            for data in parts:
                if self.pace:
                    delay = t0 + seq * self.chunk_ms / 1000 - time.monotonic()
                    if delay > 0 and self._stop.wait(delay):
                        return
                elif self._stop.is_set():
                    return
                try:
                    emit(seq, data, self.sample_rate, self.channels)
                except Exception:  # one bad publish must not end the microphone
                    log.exception("audio chunk %d could not be published", seq)
                seq += 1
            if not self.loop:
                break
        self.finished.set()

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)


class PortAudioSource:
    """The robot's microphone through PortAudio (``sounddevice``), mono 16-bit."""

    def __init__(
        self, *, device: str | int | None = None, sample_rate: int = 16000, chunk_ms: int = 100
    ) -> None:
        try:
            import sounddevice  # noqa: PLC0415 - optional: only a robot with a microphone
        except ImportError:
            raise AudioSourceError(
                "audio mic: the sounddevice package is not installed "
                "(pip install 'accessibot[audio]')"
            ) from None
        except OSError as exc:  # sounddevice is there but the PortAudio library is not
            raise AudioSourceError(
                f"audio mic: PortAudio is not usable ({exc}); apt install libportaudio2"
            ) from None
        self._sd = sounddevice
        self.sample_rate, self.chunk_ms, self.channels = sample_rate, chunk_ms, 1
        try:
            info = sounddevice.query_devices(device, kind="input")
        except Exception as exc:  # PortAudioError or ValueError: no such / no input device
            raise AudioSourceError(
                f"audio mic: no input device {device!r} "
                f"({str(exc).splitlines()[0]}); python -m sounddevice lists "
                "them"
            ) from None
        self.device_name = info.get("name", str(device)) if isinstance(info, dict) else str(device)
        self.device = device
        self._stream = None

    def start(self, emit: Emit) -> None:
        seq = [0]

        def callback(indata, _frames, _time, status) -> None:
            if status:
                log.debug("microphone: %s", status)
            emit(seq[0], bytes(indata), self.sample_rate, 1)
            seq[0] += 1

        try:
            self._stream = self._sd.RawInputStream(
                samplerate=self.sample_rate,
                channels=1,
                dtype="int16",
                device=self.device,
                blocksize=int(self.sample_rate * self.chunk_ms / 1000),
                callback=callback,
            )
            self._stream.start()
        except Exception as exc:
            raise AudioSourceError(f"audio mic: {str(exc).splitlines()[0]}") from None
        log.info("microphone %s at %d Hz", self.device_name, self.sample_rate)

    def close(self) -> None:
        if self._stream is not None:
            self._stream.stop()
            self._stream.close()
            self._stream = None


def open_audio_source(
    spec: str, *, sample_rate: int = 16000, chunk_ms: int = 100, loop: bool = False
) -> WavSource | PortAudioSource | None:
    """The source named by ``spec`` (none | mic | mic:DEVICE | wav:PATH); None for none."""
    if spec in ("", "none"):
        return None
    if spec == "mic" or spec.startswith("mic:"):
        dev: str | int | None = spec[4:] or None
        if isinstance(dev, str) and dev.isdigit():
            dev = int(dev)
        return PortAudioSource(device=dev, sample_rate=sample_rate, chunk_ms=chunk_ms)
    if spec.startswith("wav:"):
        return WavSource(spec[4:], chunk_ms=chunk_ms, loop=loop)
    raise AudioSourceError(f"audio source {spec!r}: use none, mic, mic:DEVICE or wav:PATH")
