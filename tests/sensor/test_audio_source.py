"""The robot's microphone: WAV and PortAudio sources, and the path sensor -> router -> wizard
console -> a listening page."""

from __future__ import annotations

import asyncio
import time
import wave
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from services.runtime import ServiceThread, free_tcp_port, wait_until
from services.runtime.settings import SettingsError, load_settings
from services.sensor.audio_source import (
    AudioSourceError,
    PortAudioSource,
    WavSource,
    open_audio_source,
)
from services.sensor.service import SensorService, SensorSettings


def _wav(path, seconds=0.5, rate=16000, width=2, channels=1):
    n = int(seconds * rate)
    x = (np.sin(np.arange(n * channels) / 7.0) * 9000).astype("<i2")
    with wave.open(str(path), "wb") as w:
        w.setsampwidth(width)
        w.setnchannels(channels)
        w.setframerate(rate)
        w.writeframes(x.tobytes() if width == 2 else (x // 256 + 128).astype("u1").tobytes())
    return x.tobytes()


def test_wav_source_emits_the_file_in_chunks(tmp_path):
    pcm = _wav(tmp_path / "a.wav", seconds=0.33)
    src = WavSource(tmp_path / "a.wav", chunk_ms=50, pace=False)
    got = []
    src.start(lambda seq, data, rate, ch: got.append((seq, data, rate, ch)))
    assert src.finished.wait(5)
    src.close()
    assert [g[0] for g in got] == list(range(len(got))) and len(got) == 7
    assert b"".join(g[1] for g in got) == pcm
    assert {(g[2], g[3]) for g in got} == {(16000, 1)}
    assert len(got[0][1]) == 800 * 2  # 50 ms of 16 kHz mono 16-bit


def test_bad_sources_are_one_line(tmp_path):
    _wav(tmp_path / "8bit.wav", width=1)
    (tmp_path / "junk.wav").write_bytes(b"not a wav at all")
    cases = {
        f"wav:{tmp_path / '8bit.wav'}": "8-bit samples",
        f"wav:{tmp_path / 'junk.wav'}": "not a PCM WAV file",
        f"wav:{tmp_path / 'none.wav'}": "does not exist",
        "speaker": "use none, mic, mic:DEVICE or wav:PATH",
    }
    for spec, message in cases.items():
        with pytest.raises(AudioSourceError) as exc:
            open_audio_source(spec)
        assert message in str(exc.value) and "\n" not in str(exc.value)
    assert open_audio_source("none") is None


def test_mic_without_portaudio_says_what_to_install():
    try:
        import sounddevice  # noqa: F401
    except (ImportError, OSError):
        with pytest.raises(AudioSourceError, match="sounddevice|PortAudio"):
            PortAudioSource()
    else:
        with pytest.raises(AudioSourceError, match="no input device"):
            PortAudioSource(device="no such microphone 123")


def test_sensor_setting_names_a_bad_audio_file(tmp_path):
    with pytest.raises((SettingsError, ValueError)) as exc:
        settings = load_settings(SensorSettings, "sensor", ["--audio", f"wav:{tmp_path / 'x.wav'}"])
        SensorService(settings).prepare()
    assert "does not exist" in str(exc.value)


def _page_headers(wiz) -> dict:
    """What the console's page sends with its websocket (token and origin, where it checks)."""
    policy = getattr(wiz.web, "policy", None)
    if policy is None:
        return {}
    return {
        "Authorization": f"Bearer {policy.token_for('operator')}",
        "Origin": wiz.web.url.rstrip("/"),
    }


def test_microphone_reaches_the_operator_console(router, tmp_path):
    """sensor (WAV source) -> in-process router -> wizard console -> a listening web client."""
    aiohttp = pytest.importorskip("aiohttp")
    from services.wizard.service import WizardService, WizardSettings

    pcm = _wav(tmp_path / "voice.wav", seconds=0.6)
    # a console with access control keeps its tokens in a file: keep that file in tmp_path
    extra = (
        {"token_file": tmp_path / "console.tokens"}
        if "token_file" in WizardSettings.model_fields
        else {}
    )
    wiz = WizardService(
        WizardSettings(
            connect=[router.endpoint],
            health_period_s=0.5,
            http=True,
            http_port=free_tcp_port(),
            audio=True,
            **extra,
        )
    )
    sensor = SensorService(
        SensorSettings(
            connect=[router.endpoint],
            health_period_s=0.5,
            source="synthetic",
            fps=2.0,
            max_frames=1,
            audio=f"wav:{tmp_path / 'voice.wav'}",
            audio_chunk_ms=50,
        )
    )
    sensor_thread = ServiceThread(sensor)

    async def listen() -> bytes:
        async with aiohttp.ClientSession() as s:
            async with s.ws_connect(wiz.web.url + "ws", headers=_page_headers(wiz)) as ws:
                assert (await ws.receive_json())["type"] == "snapshot"
                await ws.send_json({"type": "listen", "on": True})
                while (await ws.receive_json())["type"] != "listen":
                    pass
                sensor_thread.start()  # the robot starts talking once the operator listens
                got = b""
                deadline = time.monotonic() + 20
                while len(got) < len(pcm) and time.monotonic() < deadline:
                    msg = await asyncio.wait_for(ws.receive(), 10)
                    if msg.type == aiohttp.WSMsgType.BINARY and msg.data[0] == 2:
                        assert int.from_bytes(msg.data[1:5], "little") == 16000
                        assert msg.data[5] == 1
                        got += msg.data[6:]
                return got

    with ServiceThread(wiz):
        try:
            with ThreadPoolExecutor(1) as pool:
                got = pool.submit(asyncio.run, listen()).result(40)
            chunks = lambda: sensor.health.snapshot().counters.get("audio_chunks", 0)  # noqa: E731
            assert wait_until(lambda: chunks() >= 12, 5)
        finally:
            sensor_thread.stop()
    assert got == pcm
