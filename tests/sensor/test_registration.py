"""Depth-to-colour registration on planar scenes whose answer is known in closed form."""

from __future__ import annotations

import numpy as np
import pytest

from services.sensor.registration import register_depth, translation_m

K = np.array([[100.0, 0.0, 39.5], [0.0, 100.0, 29.5], [0.0, 0.0, 1.0]])


def test_identity_keeps_every_reading():
    d = np.random.default_rng(5).integers(400, 5000, (60, 80)).astype(np.uint16)
    d[::7, ::5] = 0
    out = register_depth(d, K, K, np.eye(3), np.zeros(3), (60, 80), fill_cracks=False)
    np.testing.assert_array_equal(out, d)


def test_a_baseline_shifts_a_wall_by_the_disparity():
    z_mm = 2000
    d = np.full((60, 80), z_mm, np.uint16)
    # colour camera 0.1 m to the left of the depth camera: the wall moves right by fx * 0.1 / z
    out = register_depth(d, K, K, np.eye(3), [0.1, 0.0, 0.0], (60, 80), fill_cracks=False)
    shift = int(round(100.0 * 0.1 / 2.0))
    assert (out[:, :shift] == 0).all() and (out[:, shift:] == z_mm).all()


def test_translation_units_and_bad_matrices():
    assert np.allclose(translation_m([26.0, 0, 0]), [0.026, 0, 0])  # mm
    assert np.allclose(translation_m([0.026, 0, 0]), [0.026, 0, 0])  # m
    with pytest.raises(ValueError, match="k_color"):
        register_depth(np.zeros((4, 4), np.uint16), K, np.eye(3) * 0, np.eye(3), [0, 0, 0], (4, 4))
    with pytest.raises(ValueError, match="uint16"):
        register_depth(np.zeros((4, 4), np.float32), K, K, np.eye(3), [0, 0, 0], (4, 4))
