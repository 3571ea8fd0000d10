"""Anthropometric body model, floor and vertical from the background."""

from __future__ import annotations

import numpy as np
import pytest

from services.perception.body_model import (
    DRILLIS_CONTINI,
    floor_distance,
    init_body_model,
    vertical,
)
from services.sensor.sources import estimate_gravity


def test_levels_follow_stature_along_the_vertical():
    down = np.array([0.0, 0.99, -0.14])
    b = init_body_model(
        np.array([0.0, -0.5, 2.0]), gravity=down, stature_m=1.80, levels=DRILLIS_CONTINI
    )
    assert b.drop_m["shoulder"] == pytest.approx(0.182 * 1.80)
    assert b.drop_m["hip"] == pytest.approx(0.470 * 1.80)
    p = b.level_point("hip")
    assert (p - b.head_top) @ b.down == pytest.approx(b.drop_m["hip"])


def test_stature_from_floor_then_shoulder_drop():
    top = np.array([0.0, -0.6, 2.0])
    assert init_body_model(top, floor_m=1.1).stature_m == pytest.approx(1.7)
    b = init_body_model(top, shoulder_drop_m=0.182 * 1.6)
    assert b.stature_m == pytest.approx(1.6)
    assert init_body_model(top).stature_m == pytest.approx(1.70)


def test_vertical_defaults_and_rejects_zero():
    assert np.allclose(vertical(None), [0, 1, 0])
    with pytest.raises(ValueError, match="gravity"):
        vertical([0, 0, 0])


def test_floor_and_vertical_from_a_rendered_background():
    world = pytest.importorskip("services.sensor.world")
    w = world.SyntheticWorld(seed=1501, fps=30.0, seconds=2.0)
    bg = w.background_frames(1)[0]
    est = estimate_gravity(bg, w.intrinsics)  # what the pipeline uses without a gravity vector
    assert est is not None
    assert np.degrees(np.arccos(np.clip(est @ w.gravity, -1, 1))) < 1.5
    assert floor_distance(bg, w.intrinsics, w.gravity) == pytest.approx(w.camera.height, abs=0.02)
