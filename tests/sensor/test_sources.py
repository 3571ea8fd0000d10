import dataclasses

import numpy as np
import pytest

from services.geometry.vertical import estimate_gravity
from services.sensor.generate import main as generate
from services.sensor.sources import DeviceUnavailable, FrameSource, open_source
from services.sensor.world import SyntheticWorld, sample_script
from services.sensor.world.scene import Camera
from services.sensor.world.truth import CODER_MARGINS, clears


@pytest.mark.parametrize(
    "seed,height,pitch,roll",
    [(0, 1.2, 5.0, 0.5), (1, 1.1, -4.0, -1.0), (2, 1.3, 0.0, 0.0), (3, 1.0, 8.0, 1.5)],
)
def test_gravity_from_floor_of_pitched_camera(seed, height, pitch, roll):
    s = dataclasses.replace(sample_script(seed, 2.0, n_holds=1), camera=Camera(height, pitch, roll))
    w = SyntheticWorld(seed, 5.0, script=s)
    g = estimate_gravity(w.background_frames(1)[0], w.intrinsics)
    err = np.degrees(np.arccos(np.clip(g @ w.gravity, -1, 1)))
    print(f"pitch {pitch:+.1f} roll {roll:+.1f}: gravity error {err:.3f} deg")
    assert err < 2.0
    assert estimate_gravity(np.zeros((48, 64), np.uint16), w.intrinsics) is None


def test_synthetic_and_session_sources(tmp_path):
    src = open_source("synthetic", seed=4, fps=5.0, seconds=1.0, loop=True)
    assert isinstance(src, FrameSource)
    frames = [f for _, f in zip(range(7), src, strict=False)]
    assert [f.index for f in frames] == list(range(7))
    assert frames[6].time_s == pytest.approx(1.2) and frames[0].truth.labels.shape == (480, 640)
    assert np.array_equal(frames[5].depth_mm, frames[0].depth_mm)  # looped
    assert len(src.background_frames(2)) == 2
    assert generate([str(tmp_path), "--fps", "5", "--seconds", "1", "--background", "1"]) == 0
    s = open_source(f"session:{tmp_path / 'session_000'}", loop=False)
    got = list(s)
    assert len(got) == 5 and got[0].gravity is not None and got[0].truth.labels is not None
    assert got[0].intrinsics["fx"] == 525.0 and len(s.background_frames(5)) == 1


def _hold_truths(src) -> list:
    w = src.world
    truths = [w.truth(i) for i in range(len(w))]
    return [t.pose for t in truths if t.in_hold]


def test_the_synthetic_participant_can_hold_only_poses_a_coder_could_label(tmp_path):
    # seed 7 (the demo's participant): without the margin one hold's upper trunk is 1.5 deg
    # past 15, closer than a coder tells apart
    plain = open_source("synthetic", seed=7, fps=3.0, seconds=60.0)
    assert not all(clears(t, CODER_MARGINS) for t in _hold_truths(plain))
    coded = open_source("synthetic", seed=7, fps=3.0, seconds=60.0, label_margin=True)
    truths = _hold_truths(coded)
    assert len(truths) > 20 and all(clears(t, CODER_MARGINS) for t in truths)
    script = tmp_path / "script.json"
    plain.world.script.save(script)
    with pytest.raises(ValueError, match="label_margin applies to sampled scripts"):
        open_source("synthetic", script=str(script), label_margin=True)


def test_unknown_source_and_missing_devices():
    with pytest.raises(ValueError, match="source must be one of"):
        open_source("webcam")
    with pytest.raises(ValueError, match="bad option"):
        open_source("synthetic", colour=True)
    for kind in ("realsense", "k4a", "openni2"):
        try:
            open_source(kind)
        except DeviceUnavailable as exc:
            assert kind in str(exc) and "\n" not in str(exc) and "depth is required" in str(exc)
