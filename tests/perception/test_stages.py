"""The pipeline as a list of stages: the camera it takes, each stage's frozen config, the
timings it records and the frame check in front of them (development seed 1236)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from schemas.vocab import STAGES
from services.geometry.camera import Intrinsics
from services.perception.frame_input import checked_frame
from services.perception.pipeline import PerceptionPipeline
from services.perception.stage_config import (
    HoldConfig,
    PipelineConfig,
    SegmentationConfig,
    StaticPoseConfig,
)
from services.perception.stage_timing import stage_timer

world_mod = pytest.importorskip("services.sensor.world")


@pytest.fixture(scope="module")
def world():
    return world_mod.SyntheticWorld(seed=1236, fps=15.0, seconds=2.0)


def _run(pipe, world, n):
    pipe.set_background(world.background_frames(4))
    out = []
    for i in range(n):
        fr = world.render(i)
        out.append(pipe.process(fr.color_bgr, fr.depth_mm, frame_index=i, time_s=fr.time_s))
    return out


def test_an_intrinsics_or_a_mapping_give_the_same_frames(world):
    camera = Intrinsics.from_mapping(world.intrinsics)
    a = _run(PerceptionPipeline(camera, fps=15.0, gravity=world.gravity), world, 3)
    b = _run(PerceptionPipeline(dict(world.intrinsics), fps=15.0, gravity=world.gravity), world, 3)
    assert [r.state for r in a] == [r.state for r in b]
    assert any(r.state == "ok" for r in a)
    for ra, rb in zip(a, b, strict=True):
        assert ra.part_boxes == rb.part_boxes
        if ra.segmentation is not None:
            assert np.array_equal(ra.segmentation.labels, rb.segmentation.labels)


def test_points_are_the_cameras_back_projection(world):
    pipe = PerceptionPipeline(world.intrinsics, fps=15.0, gravity=world.gravity)
    depth = world.render(0).depth_mm
    box = (100, 50, 300, 400)
    pts = pipe.points(depth, box)
    k = world.intrinsics
    ys, xs = np.mgrid[box[1] : box[3], box[0] : box[2]]
    z = depth[box[1] : box[3], box[0] : box[2]] * 1e-3
    with np.errstate(invalid="ignore"):
        z = np.where(z > 0, z, np.nan)
    expect = np.stack([(xs - k["cx"]) / k["fx"] * z, (ys - k["cy"]) / k["fy"] * z, z], axis=2)
    assert pts.shape == (350, 200, 3) and pts.dtype == np.float32
    assert np.array_equal(np.isnan(pts), np.isnan(expect))
    assert np.allclose(pts, expect, atol=1e-6, equal_nan=True)


def test_the_keywords_build_one_frozen_config_per_stage():
    cfg = PipelineConfig.from_keywords(
        seg_scale=3, min_hold_s=2.5, declare_frames=2, bg_update_rows=0, track_max_s=10.0
    )
    assert cfg.segmentation == SegmentationConfig(scale=3)
    assert cfg.static_pose == StaticPoseConfig(min_hold_s=2.5)
    assert cfg.hold.declare_frames == 2 and cfg.hold.refit_frames == HoldConfig().refit_frames
    assert cfg.background.update_rows == 0 and cfg.persons.track_max_s == 10.0
    assert PipelineConfig.from_keywords() == PipelineConfig()
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.hold.refit_s = 2.0  # type: ignore[misc]
    pipe = PerceptionPipeline(
        {"width": 64, "height": 48, "fx": 50, "fy": 50, "cx": 32, "cy": 24},
        fps=10.0,
        seg_scale=3,
        min_hold_s=2.5,
    )
    assert pipe.config.segmentation.scale == 3 and pipe.stillness.min_hold_s == 2.5


@pytest.mark.parametrize(
    "kw, name",
    [
        ({"seg_scale": 5}, "seg_scale"),
        ({"declare_frames": 0}, "declare_frames"),
        ({"persons_scale": 0}, "persons_scale"),
        ({"learn_background_s": -1.0}, "learn_background_s"),
        ({"hold_keep_hz": 0.0}, "hold_keep_hz"),
        ({"track_max_s": 0.0}, "track_max_s"),
        ({"shoulder_weight": 1.5}, "shoulder_weight"),
    ],
)
def test_a_bad_stage_setting_names_its_keyword(kw, name):
    with pytest.raises(ValueError, match=name):
        PipelineConfig.from_keywords(**kw)


def test_every_recorded_timing_is_a_stage_of_the_vocabulary(world):
    res = _run(PerceptionPipeline(world.intrinsics, fps=15.0, gravity=world.gravity), world, 2)
    ok = [r for r in res if r.state == "ok"]
    assert ok
    for r in ok:
        assert set(r.timings_ms) <= set(STAGES)
        assert {"background", "persons", "segmentation", "static_pose", "ellipsoids"} <= set(
            r.timings_ms
        )
        assert all(v >= 0 for v in r.timings_ms.values())


def test_stage_timer_adds_up_the_pieces_of_a_stage():
    t: dict[str, float] = {}
    with stage_timer(t, "background"):
        pass
    first = t["background"]
    with stage_timer(t, "background"):
        sum(range(10_000))
    assert t["background"] > first >= 0.0
    with pytest.raises(RuntimeError), stage_timer(t, "persons"):
        raise RuntimeError("a failing stage is still timed")
    assert "persons" in t


def test_checked_frame_converts_or_names_the_state():
    color = np.full((4, 6, 3), 300.0)
    depth = np.full((4, 6), 1500.0)
    c, d = checked_frame(color, depth, (4, 6))
    assert c.dtype == np.uint8 and c.max() == 255 and d.dtype == np.uint16 and d[0, 0] == 1500
    assert checked_frame(color[:, :5], depth, (4, 6)) == "bad_resolution"
    assert checked_frame(color[..., 0], depth, (4, 6)) == "bad_resolution"
    assert checked_frame(color, np.zeros((4, 6)), (4, 6)) == "empty_depth"
