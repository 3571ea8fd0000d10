"""Fixtures of the coder tests: a small exported-like session."""

from __future__ import annotations

import numpy as np
import pytest

from services.sensor.session_format import SessionWriter

#: pose_id, start_frame, end_frame as live/levels.csv lists them
LIVE_POSES = ((0, 2, 5), (1, 7, None))


def make_session(path, *, participant="P04", behaviour_type="aware"):
    meta = {
        "format": "accessibot-rgbd/1",
        "fps": 10.0,
        "width": 64,
        "height": 48,
        "fx": 50.0,
        "fy": 50.0,
        "cx": 31.5,
        "cy": 23.5,
        "depth_scale": 0.001,
        "participant_id": participant,
        "behaviour_type": behaviour_type,
    }
    rng = np.random.default_rng(0)
    with SessionWriter(path, meta) as w:
        for i in range(10):
            color = np.full((48, 64, 3), 20 * i, np.uint8)
            depth = (1500 + rng.integers(0, 500, (48, 64))).astype(np.uint16)
            w.write_frame(color, depth, timestamp_s=i / 10, index=i)
    (path / "live").mkdir()
    lines = [
        "pose_id,method,start_frame,end_frame,lower_trunk,upper_trunk,lean,arms,level,"
        "finer,stream_time_s"
    ]
    lines += [
        f"{p},multimodal,{s},{'' if e is None else e},T,T,upright,N,IV,11,{s / 10}"
        for p, s, e in LIVE_POSES
    ]
    (path / "live" / "levels.csv").write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture
def session(tmp_path):
    return make_session(tmp_path / "S1")
