"""A forearm hidden over the whole hold is placed at the seen one's mirror image about the upper
trunk; a forearm that is only small (end-on) is left where its pixels are.

Synthetic point clouds of a body turned 30 deg with both hands behind the back (arms A): the
model's hidden forearm against the mirror computed here, and the arms class read from it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from schemas.rules import classify_arms
from services.geometry.measures import pose_components
from services.perception.ellipsoids import Ellipsoid, ReverseTreeModel
from services.perception.hidden_forearm import (
    FOREARMS,
    hidden_forearm,
    place_hidden_forearm,
    sagittal_mirror,
)
from services.perception.hold_model import HoldBuffer, combine_fits
from services.perception.segmentation import LABEL

DOWN = np.array([0.0, 1.0, 0.0])
TURN_DEG = 30.0
TRUNK_CENTRE = np.array([0.0, -0.3, 2.0])
#: Part centres in the person's own frame (x: the person's left as seen facing the camera,
#: y: down, z: away from the camera), before the turn; the forearms 0.3 m behind the trunk.
BODY = {
    "head": ([0.0, -0.32, 0.0], (0.08, 0.1, 0.03)),
    "upper_trunk": ([0.0, 0.0, 0.0], (0.17, 0.15, 0.04)),
    "lower_trunk": ([0.0, 0.32, 0.02], (0.16, 0.12, 0.04)),
    "left_upper_arm": ([0.24, 0.0, 0.03], (0.04, 0.12, 0.03)),
    "right_upper_arm": ([-0.24, 0.0, 0.03], (0.04, 0.12, 0.03)),
    "left_lower_arm": ([0.2, 0.26, 0.3], (0.04, 0.1, 0.03)),
    "right_lower_arm": ([-0.2, 0.26, 0.3], (0.04, 0.1, 0.03)),
}


def _turned(v: np.ndarray, turn_deg: float = TURN_DEG) -> np.ndarray:
    """v (..., 3) in the person's frame, turned about the vertical through the trunk centre."""
    t = math.radians(turn_deg)
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    return np.stack([np.cos(t) * x - np.sin(t) * z, y, np.sin(t) * x + np.cos(t) * z], -1)


def _frame(seed: int, keep: dict[str, float]) -> tuple[np.ndarray, np.ndarray]:
    """(points (N, 1, 3) float32, labels (N, 1) uint8) of one frame: each part's camera-facing
    surface (trunks turned with the body), `keep[part]` of its pixels kept (default all)."""
    rng = np.random.default_rng(seed)
    pts, labs = [], []
    for part, (c, s) in BODY.items():
        u = rng.uniform(-1, 1, (900, 2))
        u = u[np.hypot(u[:, 0], u[:, 1]) <= 1]
        u = u[: int(round(keep.get(part, 1.0) * len(u)))]
        local = np.stack(
            [u[:, 0] * s[0], u[:, 1] * s[1], -s[2] * np.sqrt(np.clip(1 - u[:, 0] ** 2, 0, 1))], 1
        )
        if part in ("upper_trunk", "lower_trunk"):
            p = _turned(local + c)
        else:  # limbs: a camera-facing patch around the turned centre
            p = _turned(np.asarray(c, float)) + local
        p = p + TRUNK_CENTRE + rng.normal(0, 0.003, p.shape)
        pts.append(p)
        labs.append(np.full(len(p), LABEL[part], np.uint8))
    return np.concatenate(pts).astype(np.float32)[:, None, :], np.concatenate(labs)[:, None]


def _hold(keep: dict[str, float]) -> dict[str, Ellipsoid]:
    buf = HoldBuffer(keep_hz=5.0, down=DOWN)
    for i in range(6):
        assert buf.add(0, 3 * i, 0.2 * i, *_frame(200 + i, keep))
    # The arms' line pulls without bound here: these trunks are shallow patches, whose surface
    # reads the 30 deg turn at ~49 deg; halfway to the upper arms' line (~30 deg) the model's
    # trunk is as near the turn as a body's chest reads, and the mirror about it is the subject.
    return combine_fits(buf.frames, DOWN, ReverseTreeModel(), shoulder_max_pull_deg=90.0)


def _arms_offset(parts: dict[str, Ellipsoid]) -> float:
    return pose_components(parts, gravity=DOWN).arms_offset_m


def test_the_forearm_with_fewer_pixels_than_a_fifth_of_the_others_is_hidden():
    assert hidden_forearm({FOREARMS[0]: 300.0, FOREARMS[1]: 0.0}) == FOREARMS[1]
    assert hidden_forearm({FOREARMS[0]: 40.0, FOREARMS[1]: 300.0}) == FOREARMS[0]
    # End-on (about a quarter of a side view), both seen, or neither: none is hidden.
    assert hidden_forearm({FOREARMS[0]: 75.0, FOREARMS[1]: 300.0}) is None
    assert hidden_forearm({FOREARMS[0]: 300.0, FOREARMS[1]: 280.0}) is None
    assert hidden_forearm({FOREARMS[0]: 0.0, FOREARMS[1]: 0.0}) is None


def test_the_mirror_keeps_height_and_depth_along_the_trunk_and_flips_the_side():
    rot = _turned(np.eye(3)).T  # columns: the turned x, y, z axes
    # frontal_normal takes the smallest semi-axis: z, pointing to the camera.
    trunk = Ellipsoid("upper_trunk", TRUNK_CENTRE, np.array([0.17, 0.15, 0.04]), rot, 0)
    p = TRUNK_CENTRE + _turned(np.array([0.2, 0.26, 0.3]))
    m = sagittal_mirror(p, trunk, DOWN)
    np.testing.assert_allclose(m, TRUNK_CENTRE + _turned(np.array([-0.2, 0.26, 0.3])), atol=1e-9)
    np.testing.assert_allclose(sagittal_mirror(m, trunk, DOWN), p, atol=1e-9)


def test_a_forearm_hidden_behind_a_turned_trunk_mirrors_the_seen_one():
    hidden = _hold({"right_lower_arm": 0.0})
    full = _hold({})
    seen, right = hidden["left_lower_arm"], hidden["right_lower_arm"]
    assert right.estimated
    np.testing.assert_allclose(
        right.center, sagittal_mirror(seen.center, hidden["upper_trunk"], DOWN), atol=1e-9
    )
    # The mirror's distance to the camera is within 6 cm (the trunk's measured turn) of the
    # fully seen right forearm's, and the arms read A as with both forearms seen (the default
    # forearm hangs in the trunk's plane: it reads N, 0.055 m).
    far = float(np.linalg.norm(full["right_lower_arm"].center))
    assert float(np.linalg.norm(right.center)) == pytest.approx(far, abs=0.06)
    assert _arms_offset(hidden) == pytest.approx(_arms_offset(full), abs=0.03)
    assert classify_arms(_arms_offset(hidden)) == classify_arms(_arms_offset(full)) == "A"


def test_stray_pixels_of_a_hidden_forearm_do_not_place_it():
    stray = _hold({"right_lower_arm": 0.05})
    assert stray["right_lower_arm"].estimated
    assert classify_arms(_arms_offset(stray)) == "A"


def test_a_small_end_on_forearm_keeps_its_own_position():
    small = _hold({"right_lower_arm": 0.4})
    assert not small["right_lower_arm"].estimated
    parts = dict(small)
    assert place_hidden_forearm(parts, {FOREARMS[0]: 300.0, FOREARMS[1]: 120.0}, DOWN) == parts
