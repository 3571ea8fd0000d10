"""The perception pipeline held to a golden file: three small generated sessions, every frame's
state and part boxes, every static-pose model's frames, level and finer scale.

Restructuring must not change what the pipeline reads. A change that is meant to change it
(a new default, a new model) rewrites the file on purpose and says why in its commit:
`ACCESSIBOT_WRITE_GOLDEN=1 python -m pytest tests/perception/test_pipeline_golden.py`.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from services.nisa.components import pose_components
from services.nisa.scale import nisa_level
from services.perception.pipeline import PerceptionPipeline
from services.sensor.generate import main as generate
from services.sensor.session_format import SessionReader

GOLDEN = Path(__file__).parent / "golden" / "pipeline_golden.json"
#: Small sessions: 3 worlds of 12 s at 10 fps, each with at least one hold.
GENERATE_ARGS = [
    "--sessions",
    "3",
    "--seed",
    "4242",
    "--seconds",
    "12",
    "--fps",
    "10",
    "--background",
    "5",
    "--label-margin",
]
#: A box corner may move this many pixels (floating-point order on another CPU or numpy build
#: can flip a boundary pixel); levels, states and pose frames must match exactly.
BOX_TOLERANCE_PX = 2
#: A flipped pixel of the first forest stage changes the context that the second stage reads
#: around it, so a few boxes move by more: 5 of 2393 boxes, by 4-8 px, between two numpy and
#: OpenCV builds. At most this share of the boxes may, each by at most BOX_OUTLIER_PX.
BOX_OUTLIER_SHARE = 0.01
BOX_OUTLIER_PX = 12
#: Rendering and running 360 frames takes ~40 s alone, minutes on a loaded machine.
pytestmark = pytest.mark.timeout(900)


def _run_session(path: Path) -> dict:
    reader = SessionReader(path)
    pipe = PerceptionPipeline(reader.intrinsics, fps=float(reader.meta.fps), gravity=reader.gravity)
    pipe.set_background(reader.background())
    frames, models = [], []
    for frame in reader:
        res = pipe.process(
            frame.color_bgr, frame.depth_mm, frame_index=frame.index, time_s=frame.timestamp_s
        )
        frames.append(
            {
                "index": res.frame_index,
                "state": res.state,
                "boxes": {
                    p: (None if b is None else [int(v) for v in b])
                    for p, b in sorted(res.part_boxes.items())
                },
            }
        )
        model = res.static_pose
        if model is not None:
            c = pose_components(model.ellipsoids, gravity=model.gravity)
            level, finer = nisa_level(c.lower_trunk, c.upper_trunk, c.lean, c.arms)
            models.append(
                {
                    "frame": res.frame_index,
                    "pose_id": model.pose_id,
                    "start_frame": model.start_frame,
                    "level": level,
                    "finer": finer,
                }
            )
    return {"frames": frames, "models": models}


@pytest.fixture(scope="module")
def outputs(tmp_path_factory) -> dict[str, dict]:
    root = tmp_path_factory.mktemp("golden_sessions")
    assert generate([str(root), *GENERATE_ARGS]) == 0
    return {p.name: _run_session(p) for p in sorted(root.glob("session_*"))}


@pytest.mark.slow
def test_pipeline_matches_golden_file(outputs):
    if os.environ.get("ACCESSIBOT_WRITE_GOLDEN") == "1":
        GOLDEN.write_text(
            json.dumps(
                {"generate": GENERATE_ARGS, "sessions": outputs}, indent=None, separators=(",", ":")
            )
            + "\n"
        )
    golden = json.loads(GOLDEN.read_text())
    assert golden["generate"] == GENERATE_ARGS, "the golden file was made from other sessions"
    assert sorted(outputs) == sorted(golden["sessions"])
    n_models = n_boxes = 0
    outliers = []
    for name, want in golden["sessions"].items():
        got = outputs[name]
        assert got["models"] == want["models"], f"{name}: static-pose models differ"
        n_models += len(want["models"])
        assert [f["index"] for f in got["frames"]] == [f["index"] for f in want["frames"]]
        for g, w in zip(got["frames"], want["frames"], strict=True):
            assert g["state"] == w["state"], f"{name} frame {w['index']}: state"
            for part, wb in w["boxes"].items():
                gb = g["boxes"][part]
                assert (gb is None) == (wb is None), f"{name} frame {w['index']} {part}: box"
                if wb is not None:
                    n_boxes += 1
                    diff = np.abs(np.subtract(gb, wb)).max()
                    where = f"{name} frame {w['index']} {part}: box {gb} against {wb}"
                    assert diff <= BOX_OUTLIER_PX, where
                    if diff > BOX_TOLERANCE_PX:
                        outliers.append(where)
    assert len(outliers) <= BOX_OUTLIER_SHARE * n_boxes, (
        f"{len(outliers)} of {n_boxes} boxes moved by more than {BOX_TOLERANCE_PX} px: {outliers}"
    )
    # The file is only worth holding to if it holds poses.
    assert n_models >= 3
