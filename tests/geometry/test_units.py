"""depth_to_mm: millimetres from any stored depth unit, rounded and clipped."""

from __future__ import annotations

import numpy as np
import pytest

from services.geometry.units import MAX_DEPTH_MM, depth_to_mm


def test_millimetres_pass_through_without_copy():
    d = np.array([[0, 1, 4500, 65535]], np.uint16)
    out = depth_to_mm(d, 0.001)
    assert out is d


@pytest.mark.parametrize("scale,factor", [(0.0001, 10), (0.00025, 4), (0.0005, 2)])
def test_finer_units_give_back_the_millimetres(scale, factor):
    mm = np.random.default_rng(3).integers(0, 6500, (24, 32)).astype(np.uint16)
    raw = (mm.astype(np.int64) * factor).astype(np.uint16)
    out = depth_to_mm(raw, scale)
    assert out.dtype == np.uint16 and np.array_equal(out, mm)


def test_rounding_clipping_and_no_reading():
    raw = np.array([[0, 4, 5, 6, 14, 15, 65535]], np.uint16)
    # 0.1 mm per unit: 0.4 -> 0 (no reading), 0.6 -> 1, 1.4 -> 1, 6553.5 -> 6554
    assert depth_to_mm(raw, 0.0001).tolist() == [[0, 0, 0, 1, 1, 2, 6554]]
    # 1 cm per unit: 65535 cm does not fit, it clips
    assert depth_to_mm(np.array([[300, 65535]], np.uint16), 0.01).tolist() == [[3000, MAX_DEPTH_MM]]
    f = np.array([[1.2344, np.nan, -0.5, np.inf]], np.float32)
    assert depth_to_mm(f, 1.0).tolist() == [[1234, 0, 0, 0]]  # metres in a float image


@pytest.mark.parametrize("scale", [0, -0.001, float("nan"), float("inf"), "0.001", None, True])
def test_bad_scale_named(scale):
    with pytest.raises(ValueError, match="depth_scale") as exc:
        depth_to_mm(np.zeros((2, 2), np.uint16), scale)
    assert "\n" not in str(exc.value)


def test_bad_image_type():
    with pytest.raises(ValueError, match="depth"):
        depth_to_mm(np.zeros((2, 2), bool), 0.001)
