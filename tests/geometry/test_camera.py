"""Intrinsics: validation, the plain form, back-projection against a per-pixel reference and the
round trip through projection."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from services.geometry.camera import INTRINSICS_KEYS, Intrinsics

K = {"width": 64, "height": 48, "fx": 57.5, "fy": 58.25, "cx": 31.5, "cy": 23.75}


def test_from_mapping_ignores_extra_keys_and_round_trips():
    k = Intrinsics.from_mapping({**K, "depth_scale": 0.0001, "model": "xtion"})
    assert k.as_dict() == K
    assert isinstance(k.width, int) and isinstance(k.fx, float)
    assert Intrinsics.from_mapping(k) is k
    assert Intrinsics.from_mapping(k.as_dict()) == k
    assert Intrinsics.from_mapping({**K, "width": 64.0}).width == 64  # JSON may give floats
    assert k.shape == (48, 64)


def test_frozen_and_hashable():
    k = Intrinsics(**K)
    with pytest.raises(dataclasses.FrozenInstanceError):
        k.fx = 1.0
    assert len({k, Intrinsics(**K)}) == 1


@pytest.mark.parametrize("key", INTRINSICS_KEYS)
def test_missing_key_named(key):
    m = {k: v for k, v in K.items() if k != key}
    with pytest.raises(ValueError, match=f"missing '{key}'"):
        Intrinsics.from_mapping(m)


@pytest.mark.parametrize(
    "key,value",
    [
        ("width", 0),
        ("height", -4),
        ("width", 64.5),
        ("height", "48"),
        ("fx", 0.0),
        ("fy", -1.0),
        ("cx", float("nan")),
        ("cy", float("inf")),
        ("fx", "525"),
        ("cx", None),
        ("width", True),
    ],
)
def test_bad_value_named_on_one_line(key, value):
    with pytest.raises(ValueError) as exc:
        Intrinsics.from_mapping({**K, key: value})
    msg = str(exc.value)
    assert key in msg and "\n" not in msg


def test_not_a_mapping():
    with pytest.raises(ValueError, match="mapping"):
        Intrinsics.from_mapping([1, 2, 3])


def _reference_point(k, u, v, d_mm):
    z = d_mm / 1000.0
    return np.array([(u - k.cx) / k.fx * z, (v - k.cy) / k.fy * z, z])


def test_backproject_matches_per_pixel_reference():
    k = Intrinsics(**K)
    rng = np.random.default_rng(4)
    depth = rng.integers(500, 4000, (48, 64)).astype(np.uint16)
    depth[rng.random((48, 64)) < 0.1] = 0
    pts = k.backproject(depth)
    assert pts.shape == (48, 64, 3) and pts.dtype == np.float32
    for v, u in [(0, 0), (47, 63), (23, 31), (10, 50), (40, 5)]:
        if depth[v, u]:
            ref = _reference_point(k, u, v, float(depth[v, u]))
            assert np.allclose(pts[v, u], ref, rtol=1e-6, atol=1e-7)
    holes = depth == 0
    assert holes.any()
    assert np.isnan(pts[holes]).all() and np.isfinite(pts[~holes]).all()


def test_backproject_box_is_the_crop_of_the_whole():
    k = Intrinsics(**K)
    depth = np.random.default_rng(1).integers(1, 5000, (48, 64)).astype(np.uint16)
    whole = k.backproject(depth)
    box = (7, 3, 40, 30)
    part = k.backproject(depth, box)
    assert part.shape == (27, 33, 3)
    assert np.array_equal(part, whole[3:30, 7:40])
    # a box reaching past the image is clipped to it
    assert np.array_equal(k.backproject(depth, (-5, -5, 100, 100)), whole)
    assert k.backproject(depth, (10, 10, 5, 5)).shape == (0, 0, 3)


def test_backproject_checks_the_image_shape():
    k = Intrinsics(**K)
    with pytest.raises(ValueError, match="shape"):
        k.backproject(np.zeros((64, 48), np.uint16))


def test_project_inverts_backproject():
    k = Intrinsics(**K)
    depth = np.random.default_rng(2).integers(300, 6000, (48, 64)).astype(np.uint16)
    pts = k.backproject(depth).reshape(-1, 3)
    uv = k.project(pts)
    assert uv.shape == (48 * 64, 2)
    v, u = np.mgrid[0:48, 0:64]
    assert np.allclose(uv[:, 0], u.ravel(), atol=1e-3)
    assert np.allclose(uv[:, 1], v.ravel(), atol=1e-3)


def test_project_known_point_and_behind_camera():
    k = Intrinsics(**K)
    uv = k.project(np.array([[0.1, -0.2, 2.0], [0.0, 0.0, -1.0], [0.0, 0.0, 0.0]]))
    assert uv[0] == pytest.approx([57.5 * 0.05 + 31.5, 58.25 * -0.1 + 23.75])
    assert np.isnan(uv[1:]).all()
    assert k.project(np.zeros((2, 5, 3)) + [0, 0, 1]).shape == (2, 5, 2)
    with pytest.raises(ValueError, match="points_m"):
        k.project(np.zeros((4, 2)))


def test_ray_factors_per_column_and_row():
    k = Intrinsics(**K)
    assert k.ray_x.shape == (64,) and k.ray_y.shape == (48,)
    assert k.ray_x[0] == pytest.approx(-31.5 / 57.5) and k.ray_y[-1] == pytest.approx(
        (47 - 23.75) / 58.25
    )
    with pytest.raises(ValueError):
        k.ray_x[0] = 0.0  # shared, so read-only
