"""The varied worlds' wardrobe and furniture: each piece renders where it should and is labelled
as the part it covers (furniture as furniture, which the learned segmenters read as
background); the default body is untouched by it; every draw is seeded."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from schemas.vocab import TRUTH_LABELS
from services.perception.learned_data import _TO_CLASS, CLASSES
from services.sensor.world import Intrinsics, PoseSpec, SyntheticWorld, sample_script
from services.sensor.world.arms import arm_states
from services.sensor.world.body import WARDROBE_FIELDS, BodyShape
from services.sensor.world.pose import SURFACES, PoseState, pose_body
from services.sensor.world.script import Hold
from services.sensor.world.variety import dress, furniture_near
from services.sensor.world.wardrobe import dressed

L = {name: i for i, name in enumerate(TRUTH_LABELS)}
SMALL = Intrinsics(320, 240, 262.5, 262.5, 159.5, 119.5)  # a quarter of the pixels: faster


def _frame(seed: int, **wardrobe):
    """One frame of a person facing the camera 1.6 m away, arms at the sides, in `wardrobe`."""
    s = sample_script(seed, 4.0, n_holds=1)
    pose = PoseSpec(arms="sides", arm_params={"abd": 8.0, "abd_r": 8.0})
    s = replace(s, body=replace(s.body, **wardrobe), z=1.6, x=0.0, holds=[Hold(pose, 4.0)])
    s = replace(s, walker=None)
    return SyntheticWorld(seed=seed, fps=5.0, script=s, intrinsics=SMALL).render(3)


def test_the_default_body_wears_nothing_of_the_wardrobe():
    b = BodyShape()
    assert not dressed(b)
    assert not set(WARDROBE_FIELDS) & set(b.as_dict())  # scripts of default worlds unchanged
    worn = replace(b, skirt_length=0.4, jacket_length=0.1, hair_length=0.2, loose=0.3)
    assert dressed(worn) and BodyShape.from_dict(worn.as_dict()) == worn


def test_skirt_is_lower_trunk_at_the_hips_and_legs_below():
    plain, skirt = _frame(1401), _frame(1401, skirt_length=0.45, trousers=(0.5, 0.6, 0.8))
    changed = plain.labels != skirt.labels
    new = skirt.labels[changed]
    assert set(np.unique(new)) <= {L["legs"], L["lower_trunk"]}
    assert (skirt.labels == L["legs"]).sum() > (plain.labels == L["legs"]).sum()
    rows_legs = np.nonzero(changed & (skirt.labels == L["legs"]))[0]
    rows_lt = np.nonzero(changed & (skirt.labels == L["lower_trunk"]))[0]
    # the band at the hips is lower trunk, the hem below it legs
    assert len(rows_lt) and np.median(rows_lt) < np.median(rows_legs)


def test_open_jacket_is_trunk_and_shows_the_shirt_between_its_flaps():
    jacket = (0.1, 0.6, 0.1)
    plain = _frame(1402, shirt=(0.6, 0.2, 0.1))
    worn = _frame(1402, shirt=(0.6, 0.2, 0.1), jacket_length=0.2, jacket=jacket)
    changed = plain.labels != worn.labels
    allowed = {L[p] for p in ("upper_trunk", "lower_trunk", "left_upper_arm", "right_upper_arm")}
    assert set(np.unique(worn.labels[changed])) <= allowed
    ut = worn.labels == L["upper_trunk"]
    c = worn.color_bgr[ut].astype(float)
    green = (c[:, 1] > c[:, 0] + 20) & (c[:, 1] > c[:, 2] + 20)
    blue = c[:, 0] > c[:, 2] + 20
    # both the jacket's colour and the shirt's show on the upper trunk
    assert 0.3 < green.mean() < 0.95 and blue.mean() > 0.03


def test_jacket_flap_follows_its_arm():
    b = replace(BodyShape(), jacket_length=0.2)
    mats = {k: i + 1 for i, k in enumerate(SURFACES)}
    cam = np.array([0.0, -1.15, 0.0])

    def flap(params):
        st = PoseState(z=1.6, arms=arm_states(b, "sides", params))
        pb = pose_body(b, st, cam, mats)
        return {p.name: p for p in pb.primitives}["jacket_left"].axis_end_points[0]

    down = flap({"abd": 5.0, "abd_r": 5.0})
    raised = flap({"abd": 14.0, "abd_r": 5.0, "flex": 20.0})
    assert np.linalg.norm(raised - down) > 0.01


def test_long_hair_falls_over_the_shoulders_and_is_hair():
    plain, hair = _frame(1403), _frame(1403, hair_length=0.25)
    v = SMALL.fy * hair.joints["ShoulderCenter"][1] / hair.joints["ShoulderCenter"][2] + SMALL.cy
    below = np.arange(hair.labels.shape[0])[:, None] > v + 3
    assert ((hair.labels == L["hair"]) & below).sum() > 20
    assert ((plain.labels == L["hair"]) & below).sum() == 0


def test_loose_clothes_widen_the_trunk_and_sleeves():
    tight, loose = _frame(1404), _frame(1404, loose=0.4, sleeve_fraction=0.7)
    ut = L["upper_trunk"]
    assert (loose.labels == ut).sum() > 1.1 * (tight.labels == ut).sum()
    b = replace(BodyShape(), loose=0.4, sleeve_fraction=0.7)
    st = PoseState(z=1.6, arms=arm_states(b, "sides", {}))
    pb = pose_body(b, st, np.array([0.0, -1.15, 0.0]), {k: i + 1 for i, k in enumerate(SURFACES)})
    sleeve = {p.name: p for p in pb.primitives}["left_sleeve"]
    assert sleeve.scale[0] > 1.4 * b.upper_arm_radius
    # the sleeve covers the upper arm only: its end cap stops short of the elbow
    end = sleeve.axis_end_points[1]
    to_elbow = np.linalg.norm(pb.joints["ElbowLeft"] - end)
    assert to_elbow >= sleeve.scale[0] - 1e-6


def test_wardrobe_draws_are_seeded_and_each_piece_is_common():
    base = BodyShape()
    a = [dress(np.random.default_rng([7, k]), base) for k in range(200)]
    b = [dress(np.random.default_rng([7, k]), base) for k in range(200)]
    assert a == b
    for field in ("skirt_length", "jacket_length", "hair_length", "loose"):
        share = np.mean([getattr(x, field) > 0 for x in a])
        assert 0.15 < share < 0.5, field
    jackets = [x for x in a if x.jacket_length > 0]
    assert all(np.linalg.norm(np.subtract(x.jacket, x.shirt)) >= 0.2 for x in jackets)


def test_furniture_stands_near_and_in_front_of_the_user():
    x, z = 0.1, 2.2
    draws = [furniture_near(np.random.default_rng([9, k]), x, z) for k in range(100)]
    assert sum(len(d) == 0 for d in draws) < 40
    in_front = [
        bx for d in draws for bx in d if bx.hi[2] < z and abs(0.5 * (bx.lo[0] + bx.hi[0]) - x) < 1
    ]
    assert in_front and all(bx.lo[2] >= 0.6 for bx in in_front)  # never nearer than it reads
    near = [bx for d in draws for bx in d if abs(0.5 * (bx.lo[0] + bx.hi[0]) - x) < 1.2]
    assert len(near) > 50


@pytest.mark.parametrize("seed", [1405])
def test_furniture_is_furniture_and_background_to_the_learned_segmenter(seed):
    w = SyntheticWorld(seed=seed, seconds=4.0, variety=True, intrinsics=SMALL)
    assert len(w.script.room.boxes) >= 5
    assert (w.scene.label == L["furniture"]).any()
    assert _TO_CLASS[L["furniture"]] == 0 and _TO_CLASS[L["other_person"]] == 0
    assert CLASSES[-1] == "legs"
