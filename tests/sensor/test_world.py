import dataclasses
import json

import numpy as np
import pytest

from schemas.vocab import KINECT_JOINTS, LEANS, LEVELS, TRUTH_LABELS
from services.nisa.scale import nisa_level
from services.sensor.world import SyntheticWorld, sample_script
from services.sensor.world.script import truth_of_state
from services.sensor.world.script_file import load_script
from services.sensor.world.truth import margins

# which truth labels count as "this joint's own part" when its pixel is visible
JOINT_PARTS = {
    "Head": {"head", "hair"},
    "ElbowLeft": {"left_upper_arm", "left_lower_arm"},
    "ElbowRight": {"right_upper_arm", "right_lower_arm"},
    "WristLeft": {"left_lower_arm", "left_hand"},
    "WristRight": {"right_lower_arm", "right_hand"},
    "HandLeft": {"left_hand"},
    "HandRight": {"right_hand"},
    "Spine": {"lower_trunk", "upper_trunk"},
    "ShoulderCenter": {"upper_trunk", "neck"},
}
PERSON = {
    i for i, n in enumerate(TRUTH_LABELS) if n not in ("background", "furniture", "other_person")
}


@pytest.fixture(scope="module")
def world():
    return SyntheticWorld(seed=11, fps=10.0, seconds=20.0)


def test_frame_types_and_sensor_effects(world):
    f = world.render(5)
    assert f.color_bgr.shape == (480, 640, 3) and f.color_bgr.dtype == np.uint8
    assert f.depth_mm.dtype == np.uint16 and f.labels.dtype == np.uint8
    assert int(f.labels.max()) < len(TRUTH_LABELS)
    assert set(f.joints) == set(KINECT_JOINTS)
    person = np.isin(f.labels, list(PERSON))
    assert person.sum() > 5000
    d = f.depth_mm[person]
    assert 0.0 < (d == 0).mean() < 0.5  # holes on the person, but mostly readings
    valid = f.depth_mm[f.depth_mm > 0]
    assert valid.min() >= 500 and valid.max() <= 4500
    assert (f.depth_mm[:, :8] == 0).all()
    # projector shadow: background pixels just left of the person have no reading
    rows = np.flatnonzero(person.any(axis=1))
    holes_left = 0
    for r in rows[::10]:
        c = np.flatnonzero(person[r])[0]
        if c > 20:
            holes_left += (f.depth_mm[r, c - 6 : c - 1] == 0).any()
    assert holes_left >= 0.5 * len(rows[::10])


def test_truth_consistent_with_labels_joints_and_rules(world):
    f = world.render(12)
    t = f.truth.pose
    assert nisa_level(t.lower_trunk, t.upper_trunk, t.lean, t.arms) == (t.level, t.finer)
    h, w = f.labels.shape
    seen = 0
    for name, parts in JOINT_PARTS.items():
        x, y, z = f.joints[name]
        u, v = int(round(525 * x / z + 319.5)), int(round(525 * y / z + 239.5))
        if not (0 <= u < w and 0 <= v < h):
            continue
        lab = TRUTH_LABELS[f.labels[v, u]]
        assert f.labels[v, u] in PERSON, name  # every joint lies on the person's silhouette
        if lab in parts:
            seen += 1
    assert seen >= 4
    # the lean rule on the joints agrees with the truth's lean
    from services.sensor.world.truth import lean_angles, lean_class

    j = f.joints
    facing = np.cross(j["HipLeft"] - j["HipRight"], -f.gravity)
    assert (
        lean_class(*lean_angles(j["HipCenter"], j["ShoulderCenter"], f.gravity, facing)) == t.lean
    )
    # forearm pixels are nearer than upper trunk pixels iff the arms are toward (when clear)
    if abs(t.arms_offset_m) > 0.12:
        fa = np.isin(
            f.labels, [TRUTH_LABELS.index("left_lower_arm"), TRUTH_LABELS.index("right_lower_arm")]
        )
        ut = f.labels == TRUTH_LABELS.index("upper_trunk")
        zf = f.depth_mm[fa]
        zt = f.depth_mm[ut]
        if (zf > 0).sum() > 50 and (zt > 0).sum() > 50:
            assert (np.median(zf[zf > 0]) < np.median(zt[zt > 0])) == (t.arms == "T")


def test_holds_are_still_and_keep_their_class(world):
    s = world.script
    start, end = s.hold_spans()[0]
    truths = [world.truth(i) for i in range(int(start * 10), int(end * 10))]
    assert all(t.in_hold and t.pose_id == 0 for t in truths)
    assert len({(t.pose.level, t.pose.arms, t.pose.lean) for t in truths}) == 1
    hips = np.array([world.render(i).joints["HipCenter"] for i in (0, 10, 20)])
    assert np.ptp(hips, axis=0).max() < 0.02  # sway of a few millimetres
    ang = [t.pose.lower_trunk_angle_deg for t in truths]
    assert np.ptp(ang) < 1.0


def test_sampled_scripts_cover_all_levels_arms_and_leans():
    seen = set()
    for seed in range(4):
        s = sample_script(seed, 60.0)
        for h in s.holds:
            t = truth_of_state(s.body, s.camera, s._resolve(h.pose))
            seen.add((t.level, t.arms, t.lean))
            m = margins(t)
            assert min(m["lower"], m["upper"], m["lean"]) >= 0.99 and m["arms"] >= 0.0119
    assert {x[0] for x in seen} == set(LEVELS)
    assert {x[1] for x in seen} == {"A", "N", "T"}
    assert {x[2] for x in seen} == set(LEANS)


def test_script_json_round_trip(tmp_path):
    s = sample_script(3, 15.0)
    s.save(tmp_path / "s.json")
    s2 = load_script(tmp_path / "s.json")
    assert json.dumps(s2.to_dict(), sort_keys=True) == json.dumps(s.to_dict(), sort_keys=True)
    a = SyntheticWorld(0, 5.0, script=s).render(7)
    b = SyntheticWorld(0, 5.0, script=tmp_path / "s.json").render(7)
    assert np.array_equal(a.depth_mm, b.depth_mm) and a.truth == b.truth


def test_hand_written_script_and_errors(tmp_path):
    p = tmp_path / "demo.json"
    p.write_text(
        json.dumps(
            {
                "seed": 1,
                "holds": [
                    {"pose": {"arms": "crossed"}, "hold_s": 5},
                    {
                        "pose": {"arms": "behind_back", "lower_yaw_deg": 40, "twist_deg": 0},
                        "hold_s": 5,
                    },
                ],
            }
        )
    )
    w = SyntheticWorld(0, 5.0, script=p)
    assert w.truth(0).pose.lower_trunk == "T" and w.truth(len(w) - 1).pose.lower_trunk == "A"
    assert w.truth(len(w) - 1).pose.level == "I"
    p.write_text(json.dumps({"holds": [{"pose": {"arms": "juggling"}}]}))
    with pytest.raises(ValueError, match="arms"):
        SyntheticWorld(0, 5.0, script=p)


def test_pitched_camera_changes_gravity_not_truth():
    s = sample_script(2, 6.0)
    from services.sensor.world.scene import Camera

    s2 = dataclasses.replace(s, camera=Camera(s.camera.height, s.camera.pitch_deg + 5, 0.0))
    t1 = truth_of_state(s.body, s.camera, s._resolve(s.holds[0].pose))
    t2 = truth_of_state(s2.body, s2.camera, s2._resolve(s2.holds[0].pose))
    assert t1.lean_toward_deg == pytest.approx(t2.lean_toward_deg, abs=0.05)
    assert t1.lower_trunk_angle_deg == pytest.approx(t2.lower_trunk_angle_deg, abs=0.05)
    assert not np.allclose(s.camera.gravity, s2.camera.gravity)
