"""Persons without an empty-scene model: the readings above the floor (floor_foreground.py), the
pipeline that reads a stream with no background frames through them, and the perception
service's setting for it."""

from __future__ import annotations

import time

import numpy as np
import pytest

from schemas import CameraIntrinsics, FrameParts, RgbdFrame, topics
from schemas.vocab import TRUTH_LABELS
from services.geometry.camera import Intrinsics
from services.geometry.floor import floor_distance
from services.perception.floor_foreground import FloorForeground
from services.perception.pipeline import PerceptionPipeline
from services.perception.service import PerceptionService, PerceptionSettings
from services.runtime import Service, ServiceThread, wait_until
from services.sensor.codecs import encode_color, encode_depth

world_mod = pytest.importorskip("services.sensor.world")
PERSON = [
    i for i, n in enumerate(TRUTH_LABELS) if n not in ("background", "other_person", "furniture")
]


@pytest.fixture(scope="module")
def world():
    return world_mod.SyntheticWorld(seed=1235, fps=30.0, seconds=3.0)


def _height_above_floor(depth_mm, intrinsics, down, floor_m):
    pts = Intrinsics.from_mapping(intrinsics).backproject(depth_mm, (0, 0, 640, 480))
    return floor_m - pts @ np.asarray(down, float)


def test_the_person_is_in_and_the_floor_is_out(world):
    fr = world.render(0)
    down = np.asarray(world.gravity, float)
    floor_m = floor_distance(fr.depth_mm, world.intrinsics, down)
    assert floor_m is not None  # the person stands on a visible floor
    fg = FloorForeground(Intrinsics.from_mapping(world.intrinsics))(fr.depth_mm, down, floor_m)
    person = np.isin(fr.labels, PERSON) & (fr.depth_mm > 0)
    height = _height_above_floor(fr.depth_mm, world.intrinsics, down, floor_m)
    floor = (fr.depth_mm > 0) & (np.abs(height) < 0.02)
    assert person.sum() > 5000 and floor.sum() > 5000
    # the feet's lowest few cm are the floor's by height: all but those are in
    assert fg[person].mean() > 0.97
    assert fg[floor].mean() < 0.01
    assert not fg[fr.depth_mm == 0].any()


def test_no_floor_in_view_gives_every_reading_and_bad_height_is_refused(world):
    fr = world.render(0)
    ff = FloorForeground(Intrinsics.from_mapping(world.intrinsics))
    assert np.array_equal(ff(fr.depth_mm, world.gravity, None), fr.depth_mm > 0)
    with pytest.raises(ValueError, match="min_height_m"):
        FloorForeground(Intrinsics.from_mapping(world.intrinsics), min_height_m=-0.1)


def test_the_height_is_measured_along_the_given_vertical(world):
    # The same reading is above the floor for one vertical and below it for another: the
    # per-pixel factors follow `down` and are not kept from the first call.
    fr = world.render(0)
    ff = FloorForeground(Intrinsics.from_mapping(world.intrinsics))
    down = np.asarray(world.gravity, float)
    floor_m = floor_distance(fr.depth_mm, world.intrinsics, down)
    level = ff(fr.depth_mm, down, floor_m)
    tilted = np.array([0.0, np.cos(0.3), np.sin(0.3)])
    other = ff(fr.depth_mm, tilted, floor_m)
    assert not np.array_equal(level, other)
    assert np.array_equal(ff(fr.depth_mm, down, floor_m), level)


def test_a_stream_without_background_frames_finds_the_user(world):
    fr = world.render(0)
    waiting = PerceptionPipeline(world.intrinsics, fps=30.0, gravity=world.gravity)
    assert waiting.process(fr.color_bgr, fr.depth_mm, frame_index=0, time_s=0.0).state == (
        "no_background"
    )
    pipe = PerceptionPipeline(
        world.intrinsics, fps=30.0, gravity=world.gravity, floor_foreground=True
    )
    res = pipe.process(fr.color_bgr, fr.depth_mm, frame_index=0, time_s=0.0)
    assert res.state in ("ok", "user_partial") and not pipe.has_background
    assert pipe.floor_m is not None
    person = np.isin(fr.labels, PERSON) & (fr.depth_mm > 0)
    mask = res.user_mask
    iou = (mask & person).sum() / (mask | person).sum()
    assert iou > 0.9
    # the same frame with the background model: the two masks agree
    with_bg = PerceptionPipeline(world.intrinsics, fps=30.0, gravity=world.gravity)
    with_bg.set_background(world.background_frames(4))
    ref = with_bg.process(fr.color_bgr, fr.depth_mm, frame_index=0, time_s=0.0).user_mask
    assert (mask & ref).sum() / (mask | ref).sum() > 0.95


def _rgbd(world, index: int) -> RgbdFrame:
    fr = world.render(index)
    k = world.intrinsics
    return RgbdFrame(
        frame_index=index,
        stream_time_s=index / 30.0,
        capture_time_s=time.time(),
        intrinsics=CameraIntrinsics(
            **{n: k[n] for n in ("width", "height", "fx", "fy", "cx", "cy")}, depth_scale=0.001
        ),
        color_codec="png",
        color=encode_color(fr.color_bgr, "png"),
        depth_codec="zstd",
        depth=encode_depth(fr.depth_mm, "zstd"),
        gravity=tuple(float(v) for v in world.gravity),
        fps=30.0,
    )


@pytest.mark.parametrize("floor", [False, True])
def test_the_service_setting_reads_frames_while_no_empty_scene_comes(
    world, router, settings_for, floor
):
    # Nobody answers the service's background requests (a source without background frames).
    svc = PerceptionService(
        settings_for(router, PerceptionSettings, reliable=True, floor_foreground=floor)
    )
    thread = ServiceThread(svc).start()
    client = Service(settings_for(router))
    client.name = "client"
    client.open()
    try:
        parts: list[FrameParts] = []
        client.bus.subscribe(topics.FRAME_PARTS, parts.append, latest=False)
        pub = client.bus.publisher(topics.RGBD_FRAME, reliable=True)
        assert client.bus.wait_for_subscribers(pub)
        for i in range(3):
            pub.put(_rgbd(world, i))
        assert wait_until(lambda: len(parts) == 3, 60.0), f"{len(parts)} of 3 frames' parts"
    finally:
        client.close()
        thread.stop()
    if floor:
        assert all(p.state in ("ok", "user_partial") and p.user is not None for p in parts)
    else:
        assert all(p.state == "no_background" and p.user is None for p in parts)
