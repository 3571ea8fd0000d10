"""Depth leaves every source in millimetres: a session stored at 0.1 mm per unit reads, streams
and evaluates exactly as the same session stored in millimetres.

The twin is the generated session with every depth PNG (frames and background/) rewritten at
depth_scale 0.0001 (values x 10) and meta.json saying so. Generated with --no-gravity, so the
vertical comes from the background: a background read in the wrong unit changes the poses.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from schemas import BackgroundFrame, BackgroundRequest, RgbdFrame, topics
from services.geometry.vertical import estimate_gravity
from services.nisa.evaluate import main as eval_main
from services.runtime import Service, ServiceThread, wait_until
from services.sensor.codecs import decode_depth
from services.sensor.generate import main as generate
from services.sensor.service import SensorService, SensorSettings
from services.sensor.session_format import SessionReader
from services.sensor.sources import open_source

FACTOR = 10  # 0.1 mm per stored unit


class Collector(Service):
    """Stands where perception does: every frame and background reply, and the request key."""

    name = "perception"

    def setup(self):
        self.frames: list[RgbdFrame] = []
        self.background: list[BackgroundFrame] = []
        self.bus.subscribe(topics.RGBD_FRAME, self.frames.append, latest=False)
        self.bus.subscribe(topics.BACKGROUND_FRAME, self.background.append)
        self.req = self.bus.publisher(topics.BACKGROUND_REQUEST)


def rescale_session(src: Path, dst: Path, factor: int) -> None:
    """Copy a millimetre session to `dst` with its depth stored at 1/factor mm per unit."""
    shutil.copytree(src, dst)
    meta = json.loads((dst / "meta.json").read_text())
    assert meta["depth_scale"] == 0.001
    meta["depth_scale"] = 0.001 / factor
    (dst / "meta.json").write_text(json.dumps(meta))
    pngs = sorted((dst / "depth").glob("*.png")) + sorted((dst / "background").glob("*.png"))
    assert pngs
    for p in pngs:
        mm = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
        assert mm.dtype == np.uint16 and int(mm.max()) * factor <= 65535, "depth would overflow"
        assert cv2.imwrite(str(p), (mm.astype(np.uint32) * factor).astype(np.uint16))


@pytest.fixture(scope="module")
def twins(tmp_path_factory) -> tuple[Path, Path]:
    root = tmp_path_factory.mktemp("depth_units")
    args = ["--seed", "4243", "--seconds", "10", "--fps", "6", "--background", "3"]
    assert generate([str(root / "mm"), *args, "--no-gravity"]) == 0
    mm = next((root / "mm").iterdir())
    tenth = root / "tenth_mm" / mm.name
    tenth.parent.mkdir()
    rescale_session(mm, tenth, FACTOR)
    return mm, tenth


def test_reader_converts_frames_and_background(twins):
    mm, tenth = (SessionReader(p) for p in twins)
    assert tenth.meta.depth_scale == pytest.approx(0.0001)
    raw = cv2.imread(str(twins[1] / "depth" / "000000.png"), cv2.IMREAD_UNCHANGED)
    assert not np.array_equal(raw, mm[0].depth_mm)  # the files really differ
    assert tenth.camera == mm.camera and tenth.intrinsics == mm.intrinsics
    assert "depth_scale" not in tenth.intrinsics  # what the reader yields is always mm
    for a, b in zip(mm, tenth, strict=True):
        assert b.depth_mm.dtype == np.uint16
        np.testing.assert_array_equal(a.depth_mm, b.depth_mm)
    bg_mm, bg_tenth = mm.background(), tenth.background()
    assert len(bg_mm) == len(bg_tenth) == 3
    for a, b in zip(bg_mm, bg_tenth, strict=True):
        np.testing.assert_array_equal(a, b)


def test_session_source_gives_the_same_frames_and_background(twins):
    a, b = (open_source(f"session:{p}", loop=False) for p in twins)
    fa, fb = list(a), list(b)
    assert len(fa) == len(fb) == 60
    for x, y in zip(fa, fb, strict=True):
        assert (x.index, x.time_s) == (y.index, y.time_s)
        np.testing.assert_array_equal(x.depth_mm, y.depth_mm)
        np.testing.assert_array_equal(x.color_bgr, y.color_bgr)
    for x, y in zip(a.background_frames(3), b.background_frames(3), strict=True):
        np.testing.assert_array_equal(x, y)
    assert a.gravity is None and b.gravity is None


@pytest.mark.slow
def test_sensor_announces_millimetres_and_finds_the_same_vertical(router, settings_for, twins):
    mm = SessionReader(twins[0])
    expected_g = estimate_gravity(mm.background()[0], mm.camera)
    assert expected_g is not None
    sensor = SensorService(
        settings_for(
            router,
            SensorSettings,
            source=f"session:{twins[1]}",
            loop=False,
            lossless=True,
            reliable=True,
            start_delay_s=0.5,
        )
    )
    col = Collector(settings_for(router))
    with ServiceThread(col), ServiceThread(sensor):
        assert wait_until(lambda: len(col.frames) >= len(mm), 30)
        col.req.put(BackgroundRequest(request_id="bg", count=3))
        assert wait_until(lambda: len(col.background) == 3, 20)
    assert sensor.gravity_source == "floor_plane"
    np.testing.assert_allclose(sensor.gravity, expected_g, atol=1e-9)
    assert [m.frame_index for m in col.frames] == mm.frame_indices()  # reliable: all, in order
    for msg, frame in zip(col.frames, mm, strict=True):
        assert msg.intrinsics.depth_scale == 0.001
        depth = decode_depth(msg.depth, msg.depth_codec, frame.depth_mm.shape)
        np.testing.assert_array_equal(depth, frame.depth_mm)
        np.testing.assert_allclose(msg.gravity, expected_g, atol=1e-9)
    bg_mm = mm.background()
    for msg in sorted(col.background, key=lambda m: m.index):
        assert msg.intrinsics.depth_scale == 0.001
        depth = decode_depth(msg.depth, msg.depth_codec, bg_mm[0].shape)
        np.testing.assert_array_equal(depth, bg_mm[msg.index])


def test_eval_gives_the_same_poses_and_levels(twins, tmp_path):
    reports = []
    for p in twins:
        out = tmp_path / f"{p.parent.name}.json"
        assert eval_main([str(p), "--method", "multimodal", "--json", str(out)]) == 0
        reports.append(json.loads(out.read_text()))
    (a,), (b,) = (r["per_session"] for r in reports)
    assert a["detected"], "the session should hold at least one detected static pose"
    assert a["detected"] == b["detected"]
    assert a["labelled"] == b["labelled"]
    assert reports[0]["confusion_level"] == reports[1]["confusion_level"]
