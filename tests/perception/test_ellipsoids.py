"""Ellipsoid fits: known ellipsoids recovered from visible surface and solid samples."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from schemas.vocab import PARTS
from services.perception.ellipsoids import (
    ReverseTreeModel,
    fit_ellipsoid,
    sample_ellipsoid_surface,
    trimmed_moments,
)
from services.perception.trunk import fit_cross_section, frontal_normal, refine_trunk_orientation


def _axis_err_deg(a, b):
    return float(np.degrees(np.arccos(min(1.0, abs(float(a @ b))))))


def test_front_facing_surface_fit_recovers_ellipsoid():
    c = np.array([0.1, -0.2, 2.0])
    ax = np.array([0.30, 0.15, 0.10])
    rot = Rotation.from_euler("z", 20, degrees=True).as_matrix()
    pts = sample_ellipsoid_surface(c, ax, rot, n=6000, rng=np.random.default_rng(3))
    e = fit_ellipsoid(pts)
    assert np.linalg.norm(e.center - c) < 0.015
    assert np.allclose(e.axes, ax, atol=0.02)
    assert _axis_err_deg(e.rotation[:, 0], rot[:, 0]) < 3


def test_solid_fit_and_outlier_trimming():
    rng = np.random.default_rng(0)
    ax = np.array([0.2, 0.1, 0.05])
    g = rng.normal(size=(20000, 3))
    g /= np.linalg.norm(g, axis=1, keepdims=True)
    r = rng.random(20000) ** (1 / 3)
    pts = g * r[:, None] * ax + np.array([0, 0, 2.0])
    pts = np.vstack([pts, rng.normal([1.0, 1.0, 3.0], 0.01, (300, 3))])  # outliers
    e = fit_ellipsoid(pts, surface=False, k_sigma=3.0)
    assert np.linalg.norm(e.center - [0, 0, 2.0]) < 0.02
    assert np.allclose(e.axes, ax, rtol=0.15)
    assert np.linalg.det(e.rotation) == pytest.approx(1.0)


def test_too_few_points():
    assert trimmed_moments(np.zeros((3, 3))) is None
    assert fit_ellipsoid(np.zeros((3, 3))) is None


@pytest.mark.parametrize("yaw", [0.0, 2.0, 8.0, 25.0])
def test_cross_section_fit_reads_yaw(yaw):
    rng = np.random.default_rng(1)
    a, b = 0.18, 0.11
    t = np.linspace(0, 2 * np.pi, 4000)
    u, v = a * np.cos(t), b * np.sin(t)
    y = np.radians(yaw)
    p = np.cos(y) * u - np.sin(y) * v
    q = np.sin(y) * u + np.cos(y) * v
    # visible: the camera looks along +q from far away: keep the near half (tangent points)
    n_q = np.sin(y) * (-np.sin(t) * b) * 0 + (
        np.sin(y) * (-a * np.sin(t)) + np.cos(y) * (b * np.cos(t))
    )
    vis = np.zeros_like(t, bool)
    # outward normal's q component < 0 means the point faces the camera
    nu, nv = np.cos(t) / a, np.sin(t) / b
    nq = np.sin(y) * nu + np.cos(y) * nv
    vis = nq < 0
    del n_q
    p, q = p[vis] + rng.normal(0, 0.003, vis.sum()), q[vis] + rng.normal(0, 0.003, vis.sum())
    pc, qc, fa, fb, fy = fit_cross_section(p, q, aspect=None, yaw0=np.radians(yaw) * 0.6)
    assert abs(np.degrees(fy) - yaw) < 1.5
    assert abs(fa - a) < 0.02 and abs(fb - b) < 0.03


def test_tree_completes_all_parts_and_estimates_from_last_fit():
    down = np.array([0.0, 1.0, 0.0])
    ut = fit_ellipsoid(
        sample_ellipsoid_surface([0, 0, 2.0], [0.22, 0.18, 0.1], np.eye(3)[:, [1, 0, 2]], n=3000),
        part="upper_trunk",
    )
    arm = fit_ellipsoid(
        sample_ellipsoid_surface(
            [0.2, 0.28, 1.95], [0.14, 0.045, 0.045], np.eye(3)[:, [1, 0, 2]], n=1500
        ),
        part="left_upper_arm",
    )
    tree = ReverseTreeModel()
    parts = tree.complete(tree.build({"upper_trunk": ut, "left_upper_arm": arm}, down), down)
    assert set(parts) == set(PARTS)
    assert not parts["upper_trunk"].estimated and not parts["left_upper_arm"].estimated
    assert parts["head"].estimated and parts["head"].center[1] < ut.center[1]
    # Next pose: the arm is occluded; it is placed from its last fit relative to the trunk.
    again = tree.build({"upper_trunk": ut, "left_upper_arm": None}, down)
    assert again["left_upper_arm"].estimated
    assert np.linalg.norm(again["left_upper_arm"].center - parts["left_upper_arm"].center) < 0.11


def test_refined_trunk_normal_faces_camera():
    rot = Rotation.from_euler("y", 10, degrees=True).as_matrix()[:, [1, 0, 2]]
    c = np.array([0.0, 0.0, 2.0])
    pts = sample_ellipsoid_surface(c, [0.25, 0.18, 0.11], rot, n=5000)
    e = fit_ellipsoid(pts, part="upper_trunk")
    r = refine_trunk_orientation(e, pts, np.array([0.0, 1.0, 0.0]))
    n = frontal_normal(r)
    assert n[2] < 0
    truth = -rot[:, 2] if rot[2, 2] > 0 else rot[:, 2]
    assert _axis_err_deg(n, truth) < 3.0
