"""The hold model fitted frame by frame: the same model as fitting at the declaration, its
spread and confidence, and the confidence carried from perception's static pose to nisa's level
through a real router. A short rendered session, development seed."""

from __future__ import annotations

import math
import time
from types import SimpleNamespace

import numpy as np
import pytest

from schemas import AccessibilityLevel, topics
from services.nisa.service import NisaService, NisaSettings
from services.perception.ellipsoids import ReverseTreeModel
from services.perception.hold_model import FrameFits, HoldBuffer, combine_fits, fit_hold
from services.perception.pipeline import PerceptionPipeline
from services.perception.service import to_static_pose
from services.runtime import Service, ServiceThread, wait_until

world_mod = pytest.importorskip("services.sensor.world")

SEED = 1234


class RecordingHoldBuffer(HoldBuffer):
    """A HoldBuffer that also keeps each kept frame's raw (points, labels), to fit them again."""

    def __init__(self, **kw) -> None:
        super().__init__(**kw)
        self.raw: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def add(self, run_start, frame_index, time_s, points, labels) -> bool:
        kept = super().add(run_start, frame_index, time_s, points, labels)
        if kept:
            self.raw[frame_index] = (points.copy(), labels.copy())
        return kept


@pytest.fixture(scope="module")
def declared():
    """The first declared static pose of a rendered session, with the kept frames it combined."""
    world = world_mod.SyntheticWorld(seed=SEED, fps=15.0, seconds=16.0)
    pipe = PerceptionPipeline(world.intrinsics, fps=15.0, gravity=world.gravity)
    pipe.hold = RecordingHoldBuffer(keep_hz=pipe.hold.keep_hz)
    pipe.set_background(world.background_frames(6))
    fit_ms = []
    for i in range(len(world)):
        fr = world.render(i)
        res = pipe.process(fr.color_bgr, fr.depth_mm, frame_index=i, time_s=fr.time_s)
        fit_ms.append(pipe.hold.last_fit_ms)
        if res.static_pose is not None:
            model = res.static_pose
            frames = pipe.hold.since(model.start_frame, max_frames=pipe.declare_frames)
            raw = [pipe.hold.raw[f.frame_index] for f in frames]
            return SimpleNamespace(
                model=model, frames=frames, raw=raw, down=pipe.down, fit_ms=fit_ms
            )
    pytest.fail("no static pose declared in the rendered session")


def _same(a, b) -> None:
    assert set(a) == set(b)
    for part in a:
        for attr in ("center", "axes", "rotation"):
            assert np.array_equal(
                np.asarray(getattr(a[part], attr)), np.asarray(getattr(b[part], attr))
            ), (part, attr)
        assert a[part].estimated == b[part].estimated


def test_precomputed_fits_give_the_model_of_fitting_at_the_declaration(declared):
    assert len(declared.frames) >= 2 and all(isinstance(f, FrameFits) for f in declared.frames)
    # The frames were fitted when they arrived: the declaration combined those fits.
    kept = [ms for ms in declared.fit_ms if ms > 0]
    assert len(kept) >= len(declared.frames)
    at_declaration = fit_hold(declared.raw, declared.down, ReverseTreeModel())
    _same(combine_fits(declared.frames, declared.down, ReverseTreeModel()), at_declaration)
    _same(declared.model.ellipsoids, at_declaration)


def test_the_declared_model_carries_its_spread_and_confidence(declared):
    sp = declared.model.spread
    assert sp.n_frames == len(declared.frames)
    values = [
        sp.lower_trunk_deg,
        sp.upper_trunk_deg,
        sp.lean_toward_deg,
        sp.lean_side_deg,
        sp.arms_m,
    ]
    assert all(math.isfinite(v) and v >= 0 for v in values)
    assert sp.lower_trunk_deg > 0 and sp.upper_trunk_deg > 0  # rendered frames do jitter
    assert 0.0 <= declared.model.confidence <= 1.0


def _client(settings):
    c = Service(settings)
    c.name = "client"
    c.open()
    return c


def test_static_pose_confidence_reaches_the_level(declared, router, settings_for):
    frame = SimpleNamespace(capture_time_s=time.time())  # all to_static_pose reads of it
    pose = to_static_pose(frame, declared.model)
    assert pose.confidence == pytest.approx(declared.model.confidence)
    got: list[AccessibilityLevel] = []
    with ServiceThread(NisaService(settings_for(router, NisaSettings))):
        c = _client(settings_for(router))
        try:
            c.bus.subscribe(topics.LEVEL, got.append)
            pub = c.bus.publisher(topics.STATIC_POSE)
            assert c.bus.wait_for_subscribers(pub)
            pub.put(pose)
            assert wait_until(lambda: len(got) == 1)
        finally:
            c.close()
    level = got[0]
    # nisa reads the same level from the ellipsoids and the same probability from the spread.
    assert level.confidence == pytest.approx(pose.confidence, abs=1e-9)
    assert level.components.spread == pose.spread
    assert level.components.lower_trunk_margin_deg == pytest.approx(
        min(
            abs(level.components.lower_trunk_angle_deg - 3.0),
            abs(level.components.lower_trunk_angle_deg - 15.0),
        )
    )
    assert level.components.arms_margin_m is not None and level.components.lean_margin_deg >= 0
