"""The session log keeps one pose record per static pose: a refit replaces, never adds."""

from __future__ import annotations

import time

from schemas.interaction import OperatorAction
from schemas.nisa import AccessibilityLevel, PoseComponents
from services.behaviour.controller import BehaviourController
from services.behaviour.events import FakeClock
from services.behaviour.session_log import read_records, session_poses

COMPONENTS = PoseComponents(
    lower_trunk="T",
    upper_trunk="T",
    lean="upright",
    arms="N",
    lower_trunk_angle_deg=1.0,
    upper_trunk_angle_deg=2.0,
    lean_toward_deg=0.0,
    lean_side_deg=0.0,
    arms_offset_m=0.0,
)


def _level(pose_id, level, finer, method="multimodal", confidence=None):
    return AccessibilityLevel(
        confidence=confidence,
        level=level,
        finer=finer,
        components=COMPONENTS,
        method=method,
        pose_id=pose_id,
        start_frame=0,
        stream_time_s=1.0,
        capture_time_s=time.time(),
    )


def test_pose_records(tmp_path):
    clock = FakeClock()
    c = BehaviourController(tmp_path, clock=clock)
    c.on_level(_level(7, "II", 5))  # before the session: no pose record
    c.on_operator(
        OperatorAction(
            action_id="go",
            action="session_start",
            participant_id="P1",
            behaviour_type="aware",
            scenario_order=["robot_tutor"],
            sent_time_s=1.0,
        )
    )
    clock.advance(2)
    c.on_level(_level(0, "II", 4))
    clock.advance(2)
    c.on_level(_level(0, "IV", 12))  # the refit of pose 0
    c.on_level(_level(1, "I", 2, confidence=0.83))
    c.on_level(_level(2, "IV", 10, method="skeleton"))  # a method the session does not use
    c.close()
    records, _ = read_records(tmp_path / "P1.jsonl")
    poses = session_poses(records)
    assert [(p["pose_id"], p["level"], p["finer"]) for p in poses] == [(0, "IV", 12), (1, "I", 2)]
    assert [p["confidence"] for p in poses] == [None, 0.83]  # as the level message says
    assert all(p["method"] == "multimodal" for p in poses)
    assert poses[0]["scenario"] == "robot_tutor" and poses[0]["stage"] == "greeting"
    # the level inputs keep their pose id and finer, so a replay sees them too
    inputs = [r["event"] for r in records if r["type"] == "input" and r["event"]["kind"] == "level"]
    assert [(e["pose_id"], e["finer"]) for e in inputs] == [(0, 4), (0, 12), (1, 2), (2, 10)]
