"""Ellipsoid-model components on analytic persons: pitched camera, off-axis persons, turned,
leaning, facing away, axis order and sign of the fit arbitrary."""

import math

import numpy as np
import pytest
from nisa_person import Scene, ellipsoid_person

from services.nisa.components import (
    classify_arms,
    classify_lean,
    classify_trunk,
    pose_components,
    trunk_angle_deg,
)

SCENES = [
    Scene(pitch_deg=0.0, hip_w=(0.0, 0.35, 2.0)),
    Scene(pitch_deg=14.0, hip_w=(0.9, 0.45, 1.8)),  # pitched camera, person off-axis
    Scene(pitch_deg=-8.0, hip_w=(-1.1, 0.2, 2.4)),
]


@pytest.mark.parametrize("scene", SCENES)
@pytest.mark.parametrize(
    "lower_yaw,upper_yaw", [(0, 0), (2, -2.5), (-8, 12), (25, 40), (-60, 10), (14, 16)]
)
@pytest.mark.parametrize("shuffle", [0, 3])
def test_trunk_angles_are_the_yaw_from_the_line_of_sight(scene, lower_yaw, upper_yaw, shuffle):
    parts = ellipsoid_person(scene, lower_yaw=lower_yaw, upper_yaw=upper_yaw, shuffle=shuffle)
    c = pose_components(parts, gravity=scene.gravity)
    assert c.lower_trunk_angle_deg == pytest.approx(abs(lower_yaw), abs=1e-6)
    assert c.upper_trunk_angle_deg == pytest.approx(abs(upper_yaw), abs=1e-6)
    for got, yaw in ((c.lower_trunk, lower_yaw), (c.upper_trunk, upper_yaw)):
        assert got == ("T" if abs(yaw) < 3 else "N" if abs(yaw) <= 15 else "A")
    assert c.lean == "upright"
    assert abs(c.lean_toward_deg) < 1e-6 and abs(c.lean_side_deg) < 1e-6


def test_line_of_sight_not_optical_axis():
    # Facing straight down the optical axis but 0.6 m to the side at 2 m: 16.7 deg off the
    # line of sight (A), although parallel to the optical axis.
    scene = Scene(pitch_deg=10.0, hip_w=(0.6, 0.4, 2.0), facing_w=(0.0, 0.0, -1.0))
    c = pose_components(ellipsoid_person(scene), gravity=scene.gravity)
    expected = math.degrees(math.atan2(0.6, 2.0))
    assert c.upper_trunk_angle_deg == pytest.approx(expected, abs=1e-6)
    assert c.lower_trunk_angle_deg == pytest.approx(expected, abs=1e-6)
    assert (c.lower_trunk, c.upper_trunk) == ("A", "A")


def test_pitch_does_not_leak_into_trunk_angle():
    # With the camera's y axis taken as vertical, the 20 deg pitch would tilt the normal.
    scene = Scene(pitch_deg=20.0, hip_w=(0.5, 0.5, 1.6))
    parts = ellipsoid_person(scene, upper_yaw=10.0)
    good = pose_components(parts, gravity=scene.gravity)
    assert good.upper_trunk_angle_deg == pytest.approx(10.0, abs=1e-6)
    naive = pose_components(parts, gravity=(0.0, 1.0, 0.0))
    assert abs(naive.upper_trunk_angle_deg - 10.0) > 0.1


@pytest.mark.parametrize("yaw", [180.0, 170.0, -150.0, 100.0])
@pytest.mark.parametrize("shuffle", [0, 5])
def test_facing_away_is_resolved_by_the_upper_arms(yaw, shuffle):
    scene = Scene(pitch_deg=12.0, hip_w=(0.4, 0.4, 2.0))
    parts = ellipsoid_person(scene, lower_yaw=yaw, upper_yaw=yaw, shuffle=shuffle)
    c = pose_components(parts, gravity=scene.gravity)
    assert c.upper_trunk_angle_deg == pytest.approx(abs(yaw), abs=1e-6)
    assert c.lower_trunk_angle_deg == pytest.approx(abs(yaw), abs=1e-6)
    assert (c.lower_trunk, c.upper_trunk) == ("A", "A")


def test_without_upper_arms_the_trunk_is_assumed_to_face_the_camera_side():
    scene = Scene()
    parts = ellipsoid_person(scene, lower_yaw=180.0, upper_yaw=180.0)
    del parts["left_upper_arm"], parts["right_upper_arm"]
    c = pose_components(parts, gravity=scene.gravity)
    assert c.upper_trunk_angle_deg == pytest.approx(0.0, abs=1e-6)  # documented limitation


def test_round_trunk_takes_the_arms_forward():
    scene = Scene(pitch_deg=5.0, hip_w=(0.3, 0.4, 2.2))
    c = pose_components(
        ellipsoid_person(scene, upper_yaw=9.0, lower_yaw=9.0, round_trunks=True),
        gravity=scene.gravity,
    )
    assert c.upper_trunk_angle_deg == pytest.approx(9.0, abs=1e-6)
    assert c.lower_trunk_angle_deg == pytest.approx(9.0, abs=1e-6)


@pytest.mark.parametrize("scene", SCENES)
@pytest.mark.parametrize(
    "forward,left,lean",
    [
        (15.0, 0.0, "forward"),
        (-12.0, 0.0, "back"),
        (0.0, 14.0, "left"),
        (0.0, -11.0, "right"),
        (12.0, -20.0, "right"),
        (8.0, 6.0, "upright"),
        (-19.0, 18.0, "back"),
    ],
)
def test_lean_toward_camera_and_to_the_persons_side(scene, forward, left, lean):
    c = pose_components(
        ellipsoid_person(scene, lean_forward=forward, lean_left=left, shuffle=2),
        gravity=scene.gravity,
    )
    # hip->shoulder = rot_x(f) rot_z(-s) up = (sin s, cos s cos f, cos s sin f) in the body frame,
    # whose forward is the horizontal line of sight: toward tilt f, side tilt atan(tan s / cos f)
    f, s = math.radians(forward), math.radians(left)
    assert c.lean_toward_deg == pytest.approx(forward, abs=1e-6)
    assert c.lean_side_deg == pytest.approx(
        math.degrees(math.atan2(math.tan(s), math.cos(f))), abs=1e-6
    )
    assert c.lean == lean


def test_side_lean_is_the_persons_own_left_when_facing_away():
    scene = Scene(pitch_deg=10.0, hip_w=(0.2, 0.4, 2.0))
    parts = ellipsoid_person(scene, lower_yaw=180.0, upper_yaw=180.0, lean_left=15.0)
    c = pose_components(parts, gravity=scene.gravity)
    assert c.lean_side_deg == pytest.approx(15.0, abs=1e-6)
    assert c.lean == "left"


@pytest.mark.parametrize("scene", SCENES)
@pytest.mark.parametrize("forward,arms", [(0.0, "N"), (0.2, "T"), (-0.2, "A"), (0.05, "N")])
def test_arms_from_forearm_distance(scene, forward, arms):
    parts = ellipsoid_person(scene, forearms_forward=forward)
    c = pose_components(parts, gravity=scene.gravity)
    dist = [np.linalg.norm(parts[p].center) for p in ("left_lower_arm", "right_lower_arm")]
    assert c.arms_offset_m == pytest.approx(
        np.mean(dist) - np.linalg.norm(parts["upper_trunk"].center)
    )
    assert c.arms == arms


def test_camera_origin_moves_the_reference():
    scene = Scene(hip_w=(0.0, 0.35, 2.0))
    parts = ellipsoid_person(scene)
    c = pose_components(parts, gravity=scene.gravity, camera_origin=(1.0, 0.0, 0.0))
    assert c.upper_trunk_angle_deg == pytest.approx(math.degrees(math.atan2(1.0, 2.0)), abs=1e-6)


def test_classifier_boundaries():
    assert [classify_trunk(a) for a in (0, 2.99, 3.0, 15.0, 15.01, -20)] == [
        "T",
        "T",
        "N",
        "N",
        "A",
        "A",
    ]
    assert classify_lean(10.0, -10.0) == "upright"
    assert classify_lean(10.01, 0) == "forward"
    assert classify_lean(-11, 12) == "left"
    assert classify_lean(11, 11) == "forward"
    assert [classify_arms(x) for x in (-0.081, -0.08, 0.0, 0.08, 0.081)] == [
        "T",
        "N",
        "N",
        "N",
        "A",
    ]
    with pytest.raises(ValueError, match="angle_deg must be finite"):
        classify_trunk(float("nan"))


def test_bad_inputs_name_the_problem():
    scene = Scene()
    parts = ellipsoid_person(scene)
    with pytest.raises(ValueError, match="gravity must be a non-zero vector"):
        pose_components(parts, gravity=(0, 0, 0))
    del parts["left_lower_arm"]
    with pytest.raises(ValueError, match="'left_lower_arm'"):
        pose_components(parts, gravity=scene.gravity)
    parts = ellipsoid_person(scene)
    parts["upper_trunk"].axes = np.array([0.2, -0.1, 0.1])
    with pytest.raises(ValueError, match="upper_trunk.axes"):
        pose_components(parts, gravity=scene.gravity)
    with pytest.raises(ValueError, match="camera straight above"):
        trunk_angle_deg((0, 0, -1), (0, 1, 0), gravity=(0, 1, 0))


def test_accepts_mappings_as_ellipsoids():
    scene = Scene(pitch_deg=6.0, hip_w=(0.3, 0.4, 2.0))
    parts = ellipsoid_person(scene, upper_yaw=7.0)
    as_dicts = {
        k: {"center": v.center.tolist(), "axes": v.axes.tolist(), "rotation": v.rotation.tolist()}
        for k, v in parts.items()
    }
    assert pose_components(as_dicts, gravity=scene.gravity) == pose_components(
        parts, gravity=scene.gravity
    )
