"""Perception under hostile frames: PNG bombs, background floods, a stray resolution."""

from __future__ import annotations

import numpy as np
import pytest

from schemas import BackgroundFrame, topics
from services.perception.service import PerceptionService, PerceptionSettings
from services.runtime import Service, ServiceThread, wait_until
from services.sensor.codecs import encode_depth
from tests.fuzz.hostile import frame, intrinsics, png_bomb

RGBD = topics.RGBD_FRAME.suffix
BACKGROUND = topics.BACKGROUND_FRAME.suffix


def _client(settings):
    c = Service(settings)
    c.name = "client"
    c.open()
    return c


@pytest.fixture
def perception(router, settings_for):
    def start(**overrides):
        svc = PerceptionService(
            settings_for(router, PerceptionSettings, mask_rate_hz=0.0, **overrides)
        )
        thread = ServiceThread(svc).start()
        client = _client(settings_for(router))
        started.append((thread, client))
        return svc, client

    started: list = []
    yield start
    for thread, client in started:
        client.close()
        thread.stop()


def _bg(
    request_id: str,
    index: int,
    total: int,
    width: int = 64,
    height: int = 48,
    depth: bytes | None = None,
) -> BackgroundFrame:
    if depth is None:
        depth = encode_depth(np.full((height, width), 2000, np.uint16), "zstd")
    return BackgroundFrame(
        request_id=request_id,
        index=index,
        total=total,
        intrinsics=intrinsics(width, height),
        depth_codec="zstd",
        depth=depth,
    )


def test_a_png_bomb_frame_is_refused_and_counted(perception):
    svc, client = perception(learn_background_s=0.2, reliable=True)
    pub = client.bus.publisher(topics.RGBD_FRAME, reliable=True)
    assert client.bus.wait_for_subscribers(pub)
    bomb = png_bomb(10_000, 10_000)
    pub.put(frame(0, color=bomb))  # announces 64x48, carries 10000x10000
    pub.put(frame(1, color=bomb, intr=intrinsics(4096, 4096)))  # announces it too
    assert wait_until(lambda: svc.health.count("malformed", RGBD) == 2, 10.0)
    assert "exceeds the cap" in svc.health.snapshot().last_error
    pub.put(frame(2))
    assert wait_until(lambda: svc.health.snapshot().counters.get("frames") == 1, 10.0)


def test_background_frames_are_bounded_in_index_count_and_shape(perception):
    svc, client = perception(background_frames=4)
    requests: list = []
    client.bus.subscribe(topics.BACKGROUND_REQUEST, requests.append)
    assert wait_until(lambda: requests, 5.0)
    pub = client.bus.publisher(topics.BACKGROUND_FRAME)
    rid = lambda: svc._bg_request_id  # noqa: E731 - the id the attacker read on the bus
    hostile = [
        _bg(rid(), 10**12, 10**12 + 1),  # index and total far above what was asked
        _bg(rid(), 5, 3),  # index beyond its own total
        _bg(rid(), 0, 5),
    ]  # more than the 4 asked for
    hostile += [
        _bg(
            rid(),
            0,
            4,
            width=8192,
            height=8192,  # 134 MB from a tiny zstd stream
            depth=encode_depth(np.zeros((16, 16), np.uint16), "zstd"),
        )
    ]
    for msg in hostile:
        pub.put(msg)
    assert wait_until(lambda: svc.health.count("malformed", BACKGROUND) == len(hostile), 10.0)
    pub.put(_bg(rid(), 0, 4))
    pub.put(_bg(rid(), 1, 4, width=32, height=24))  # another shape than frame 0's
    pub.put(_bg(rid(), 1, 3))  # another total than frame 0's
    for _ in range(50):
        pub.put(_bg(rid(), 0, 4))  # a repeated index replaces, never accumulates
    assert wait_until(lambda: svc.health.count("malformed", BACKGROUND) == len(hostile) + 2, 10.0)
    assert wait_until(lambda: svc.health.count("received", BACKGROUND) == len(hostile) + 53, 10.0)
    assert len(svc._bg_frames) == 1
    assert svc.health.snapshot().counters["background_rejected"] == len(hostile) + 2
    for i in (1, 2, 3):  # the rest of a valid background completes the model
        pub.put(_bg(rid(), i, 4))
    assert wait_until(lambda: svc.health.snapshot().counters.get("backgrounds") == 1, 10.0)


def test_one_frame_at_another_resolution_does_not_rebuild_the_pipeline(perception):
    svc, client = perception(learn_background_s=0.2, resolution_confirm_frames=3, reliable=True)
    pub = client.bus.publisher(topics.RGBD_FRAME, reliable=True)
    assert client.bus.wait_for_subscribers(pub)
    for i in range(5):
        pub.put(frame(i))
    assert wait_until(lambda: svc.health.snapshot().counters.get("frames") == 5, 10.0)
    pipeline = svc.pipeline
    pub.put(frame(5, width=32, height=24))  # one stray frame
    for i in range(6, 9):
        pub.put(frame(i))
    assert wait_until(lambda: svc.health.snapshot().counters.get("frames") == 8, 10.0)
    assert svc.pipeline is pipeline
    assert svc.health.count("malformed", RGBD) == 1
    # two at the new size, one at the old: still not a switch (they must come in a row)
    for i, (w, h) in enumerate([(32, 24), (32, 24), (64, 48)], start=9):
        pub.put(frame(i, width=w, height=h))
    assert wait_until(lambda: svc.health.snapshot().counters.get("frames") == 9, 10.0)
    assert svc.pipeline is pipeline
    for i in range(12, 15):  # three in a row: the camera really changed mode
        pub.put(frame(i, width=32, height=24))
    assert wait_until(lambda: svc.health.snapshot().counters.get("frames") == 10, 10.0)
    assert svc.pipeline is not pipeline and svc._shape == (24, 32)
    counters = svc.health.snapshot().counters
    assert counters["frames_other_resolution"] == 5
    assert svc.health.count("malformed", RGBD) == 5
