"""The hold model fitted frame by frame: the same model as fitting at the declaration, its
spread and confidence, and the confidence carried from perception's static pose to nisa's level
through a real router. A short rendered session, development seed."""

from __future__ import annotations

import math
import time
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from schemas import AccessibilityLevel, topics
from services.nisa.service import NisaService, NisaSettings
from services.perception.ellipsoids import ReverseTreeModel
from services.perception.hold_model import FrameFits, HoldBuffer, combine_fits, fit_hold
from services.perception.hold_trunks import TRUNKS, refine_trunks, spine_axis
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

    def add(self, run_start, frame_index, time_s, points, labels, **kw) -> bool:
        kept = super().add(run_start, frame_index, time_s, points, labels, **kw)
        if kept:
            self.raw[frame_index] = (points.copy(), labels.copy())
        return kept


@pytest.fixture(scope="module")
def declared():
    """The first declared static pose of a rendered session, the kept frames it combined, the
    buffer after the next frame, and the frames of the first refit after it."""
    world = world_mod.SyntheticWorld(seed=SEED, fps=15.0, seconds=16.0)
    pipe = PerceptionPipeline(world.intrinsics, fps=15.0, gravity=world.gravity)
    pipe.hold = RecordingHoldBuffer(keep_hz=pipe.hold.keep_hz, down=pipe.down)
    pipe.set_background(world.background_frames(6))
    fit_ms, out = [], None
    for i in range(len(world)):
        fr = world.render(i)
        refit_t = pipe._refit_t
        res = pipe.process(fr.color_bgr, fr.depth_mm, frame_index=i, time_s=fr.time_s)
        fit_ms.append(pipe.hold.last_fit_ms)
        if out is None:
            if res.static_pose is not None:
                model = res.static_pose
                frames = pipe.hold.since(model.start_frame, max_frames=pipe.declare_frames)
                out = SimpleNamespace(
                    model=model,
                    frames=frames,
                    raw=[pipe.hold.raw[f.frame_index] for f in frames],
                    down=pipe.down,
                    fit_ms=fit_ms,
                    declaring_kept=i in pipe.hold.raw,
                    declaring_fit_ms=pipe.hold.last_fit_ms,
                    after=None,
                    refit=None,
                    all_raw=pipe.hold.raw,
                )
            continue
        if out.after is None:
            out.after = [f.frame_index for f in pipe.hold.frames]
            out.after_fit_ms = pipe.hold.last_fit_ms
        if pipe.active_model is not None and pipe._refit_t != refit_t:
            out.refit = pipe.hold.since(out.model.start_frame, max_frames=pipe.refit_frames)
            return out
    if out is None:
        pytest.fail("no static pose declared in the rendered session")
    return out


def _same(a, b) -> None:
    assert set(a) == set(b)
    for part in a:
        for attr in ("center", "axes", "rotation"):
            assert np.array_equal(
                np.asarray(getattr(a[part], attr)), np.asarray(getattr(b[part], attr))
            ), (part, attr)
        assert a[part].estimated == b[part].estimated


def _on_spine_of(frames: list[FrameFits], down) -> list[FrameFits]:
    """The frames with their trunks refined again, the slow way, on the spine of them all."""
    med = {
        p: np.median(np.stack([f.fits[p].center for f in frames if f.fits[p] is not None]), 0)
        for p in TRUNKS
    }
    spine = spine_axis(med["upper_trunk"], med["lower_trunk"], down)
    out = []
    for f in frames:
        trunks, yaws = refine_trunks(f.fits, f.points, down, spine)
        out.append(replace(f, trunks=trunks, trunk_yaw=yaws, trunk_axis=spine))
    return out


def test_the_declared_model_combines_only_frames_fitted_before_it(declared):
    frames, model = declared.frames, declared.model
    assert len(frames) >= 2 and all(isinstance(f, FrameFits) for f in frames)
    assert all(f.frame_index < model.declared_frame for f in frames)
    assert all(f.trunks and f.trunk_yaw for f in frames)  # refined when they arrived
    _same(model.ellipsoids, combine_fits(frames, declared.down, ReverseTreeModel()))
    # The declaring frame fitted nothing; its fit (when it was kept) came with the next frame.
    assert declared.declaring_fit_ms == 0.0
    if declared.declaring_kept:
        assert model.declared_frame in declared.after and declared.after_fit_ms > 0


def test_the_combination_is_the_slow_models_where_the_spines_agree(declared):
    slow = fit_hold(declared.raw, declared.down, ReverseTreeModel())
    fast = combine_fits(
        _on_spine_of(declared.frames, declared.down), declared.down, ReverseTreeModel()
    )
    _same(fast, slow)


def test_the_refit_only_combines_trunks_refined_on_arrival(declared):
    frames = declared.refit
    assert frames is not None and len(frames) > len(declared.frames)
    cands: dict = {}
    combine_fits(frames, declared.down, ReverseTreeModel(), trunk_candidates=cands)
    for part in TRUNKS:
        have = [f for f in frames if f.fits[part] is not None]
        assert len(cands[part]) == len(have)
        assert all(c is f.trunks[part] for c, f in zip(cands[part], have, strict=True))
    raw = [declared.all_raw[f.frame_index] for f in frames]
    _same(
        combine_fits(_on_spine_of(frames, declared.down), declared.down, ReverseTreeModel()),
        fit_hold(raw, declared.down, ReverseTreeModel()),
    )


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
