"""Anthropometric body model: levels along the vertical, stature from what is measured."""

from __future__ import annotations

import numpy as np
import pytest

from services.perception.body_model import DRILLIS_CONTINI, init_body_model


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
