"""Kinect noise model (seeded, pose-consistent, worse for touching arms)."""

import numpy as np
import pytest
from nisa_person import Scene, skeleton_person

from schemas.vocab import KINECT_JOINTS
from services.nisa.joint_noise import KinectNoiseParams, add_kinect_noise, contact_mask

J = {n: i for i, n in enumerate(KINECT_JOINTS)}


def stream_of(joints: dict, frames: int) -> np.ndarray:
    one = np.array([joints[n] for n in KINECT_JOINTS])
    return np.repeat(one[None], frames, axis=0)


def test_seeded_and_consistent_within_a_hold():
    s = stream_of(skeleton_person(Scene()), 60)
    a = add_kinect_noise(s, seed=3)
    assert np.array_equal(a, add_kinect_noise(s, seed=3))
    assert not np.array_equal(a, add_kinect_noise(s, seed=4))
    err = a - s
    # one offset per joint for the whole hold, plus jitter of `jitter_m` per axis
    jitter = err - err.mean(axis=0)
    assert jitter.std() == pytest.approx(KinectNoiseParams().jitter_m, rel=0.15)
    assert np.linalg.norm(err.mean(axis=0), axis=1).mean() > 0.02


def test_untracked_frames_stay_nan():
    s = stream_of(skeleton_person(Scene()), 5)
    s[2] = np.nan
    out = add_kinect_noise(s, seed=0)
    assert np.all(np.isnan(out[2])) and np.all(np.isfinite(out[[0, 1, 3, 4]]))


def test_touching_arms_are_flagged_and_noisier():
    scene = Scene()
    free = skeleton_person(scene)
    # hands clasped in front of the belly
    clasped = dict(free)
    for side, x in (("Left", 0.03), ("Right", -0.03)):
        for joint, y in (("Wrist", 0.20), ("Hand", 0.18)):
            clasped[f"{joint}{side}"] = scene.to_camera(
                np.array([x, y, 0.18]), scene.body_to_world(0.0)
            )
    arr = lambda d: np.array([d[n] for n in KINECT_JOINTS])  # noqa: E731
    params = KinectNoiseParams()
    assert not contact_mask(arr(free), params=params, camera_origin=np.zeros(3)).any()
    mask = contact_mask(arr(clasped), params=params, camera_origin=np.zeros(3))
    assert mask[J["WristLeft"]] and mask[J["HandRight"]] and not mask[J["ShoulderLeft"]]
    err_free, err_clasped = [], []
    for seed in range(40):
        for src, out in ((free, err_free), (clasped, err_clasped)):
            s = stream_of(src, 1)
            out.append(
                np.linalg.norm(
                    add_kinect_noise(s, seed=seed)[0, J["WristLeft"]] - s[0, J["WristLeft"]]
                )
            )
    assert np.mean(err_clasped) > 1.8 * np.mean(err_free)
