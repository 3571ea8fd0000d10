"""The sensor service on a real router: pacing, lossless depth, truth on its own key.

No assertion on a measured rate (the machine may be loaded): frames must arrive in order,
complete where delivery is reliable, and never ahead of the source's clock.
"""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from schemas import BackgroundRequest, FrameTruth, RgbdFrame, SkeletonFrame, topics
from services.runtime import Service, ServiceThread, wait_until
from services.sensor.codecs import decode_color, decode_depth
from services.sensor.service import SensorService, SensorSettings
from services.sensor.session_format import SessionReader
from services.sensor.sources import open_source


class Collector(Service):
    name = "perception"

    def setup(self):
        self.lock = threading.Lock()
        self.frames: list[tuple[float, RgbdFrame]] = []
        self.truth: list[FrameTruth] = []
        self.skeletons: list[SkeletonFrame] = []
        self.background = []
        self.bus.subscribe(topics.RGBD_FRAME, self.on_frame, latest=False)
        self.bus.subscribe(topics.FRAME_TRUTH, self.truth.append, latest=False)
        self.bus.subscribe(topics.SKELETON, self.skeletons.append, latest=False)
        self.bus.subscribe(topics.BACKGROUND_FRAME, self.background.append)
        self.req = self.bus.publisher(topics.BACKGROUND_REQUEST)

    def on_frame(self, f: RgbdFrame):
        with self.lock:
            self.frames.append((time.monotonic(), f))


def assert_paced(frames, *, slack_s: float = 0.02) -> None:
    """Frames in stream order, each sent no earlier than its stream time after the first.

    A paced source may fall behind its clock on a loaded machine, never run ahead of it.
    """
    msgs = [f for _, f in frames]
    idx = [m.frame_index for m in msgs]
    assert idx == sorted(set(idx)), "frames reordered or repeated"
    t0, s0 = msgs[0].capture_time_s, msgs[0].stream_time_s
    for m in msgs[1:]:
        assert m.stream_time_s > s0
        assert m.capture_time_s - t0 >= (m.stream_time_s - s0) - slack_s, (
            f"frame {m.frame_index} sent ahead of the source clock"
        )


def test_synthetic_source_at_30_hz_with_exact_depth(router, settings_for):
    sensor = SensorService(
        settings_for(
            router, SensorSettings, fps=30.0, seed=3, seconds=10.0, max_frames=60, start_delay_s=0.5
        )
    )
    col = Collector(settings_for(router))
    with ServiceThread(col), ServiceThread(sensor):
        assert wait_until(lambda: sensor.health.snapshot().counters.get("frames") == 60, 60)
        # frames and truth are latest-only (the publisher drops under congestion): on a loaded
        # machine some are dropped (a suite run once saw more than 10 of 60 go), never reordered;
        # lossless delivery is the next test's
        assert wait_until(lambda: len(col.frames) >= 30 and len(col.truth) >= 30, 10)
        col.req.put(BackgroundRequest(request_id="bg1", count=3))
        assert wait_until(lambda: len(col.background) == 3, 20)
    # paced to the source clock: never ahead of 30 Hz; how close to 30 Hz rendering gets on a
    # loaded 2-core machine is a benchmark figure (bench/render.py), not a test
    assert_paced(col.frames)
    src = iter(open_source("synthetic", seed=3, fps=30.0, seconds=10.0, loop=False))
    expected = {f.index: f for f in (next(src) for _ in range(60))}
    for _, msg in col.frames[:5]:
        exp = expected[msg.frame_index]
        assert msg.color_codec == "jpeg"
        depth = decode_depth(msg.depth, msg.depth_codec, exp.depth_mm.shape)
        np.testing.assert_array_equal(depth, exp.depth_mm)  # lossless
        color = decode_color(msg.color)
        assert np.abs(color.astype(int) - exp.color_bgr).mean() < 4.0  # JPEG, close
        assert msg.gravity is not None and abs(np.linalg.norm(msg.gravity) - 1) < 1e-6
    indices = [t.frame_index for t in col.truth]
    assert indices == sorted(set(indices)) and set(indices) <= set(range(60))
    assert col.skeletons and len(col.skeletons[0].joints) == 20
    assert col.background[0].request_id == "bg1" and col.background[0].total == 3


@pytest.mark.slow
def test_session_source_lossless_reliable(router, settings_for, tmp_path):
    from services.sensor.generate import main as generate

    assert (
        generate(
            [str(tmp_path), "--sessions", "1", "--seed", "11", "--fps", "30", "--seconds", "2"]
        )
        == 0
    )
    session = next(p for p in tmp_path.iterdir() if p.is_dir())
    sensor = SensorService(
        settings_for(
            router,
            SensorSettings,
            source=f"session:{session}",
            loop=False,
            lossless=True,
            reliable=True,
            start_delay_s=0.5,
        )
    )
    col = Collector(settings_for(router))
    reader = SessionReader(session)
    n = len(reader)
    with ServiceThread(col), ServiceThread(sensor):
        assert wait_until(lambda: len(col.frames) >= n, 20)
    assert [f.frame_index for _, f in col.frames] == list(range(n))  # none dropped, in order
    assert [f.stream_time_s for _, f in col.frames] == pytest.approx(
        [r[1] for r in reader._rows], abs=1e-6
    )  # the session's own timestamps
    assert_paced(col.frames)
    for (_, msg), frame in zip(col.frames, reader, strict=False):
        assert msg.color_codec == "png"
        np.testing.assert_array_equal(
            decode_depth(msg.depth, msg.depth_codec, frame.depth_mm.shape), frame.depth_mm
        )
        np.testing.assert_array_equal(decode_color(msg.color), frame.color_bgr)


def test_bad_source_is_a_one_line_error(tmp_path, capsys):
    from services.sensor.service import main

    assert main(["--source", "webcam"]) == 2
    err = capsys.readouterr().err.strip()
    assert "source must be one of" in err and len(err.splitlines()) == 1
    assert main(["--source", f"session:{tmp_path / 'missing'}"]) == 2
    err = capsys.readouterr().err.strip()
    assert "missing" in err and len(err.splitlines()) == 1
