"""A live run recorded after the background was learnt, exported as a session folder, evaluated
offline: the same static poses and levels as the live run.

Live: perception (--reliable: every frame) and nisa as processes, the synthetic sensor (seed 18,
10 Hz, 125 frames) with a start delay, during which it answers perception's background request.
The recorder starts once perception has its background, i.e. too late to see that reply: its
own start (services.recorder.start_state) asks the sensor for a background and fetches the
latched interaction state, so the export has background/ and the participant id.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time

import pytest

from schemas import topics
from schemas.interaction import InteractionState
from services.nisa.evaluate import run_multimodal
from services.nisa.session_io import load_session
from services.recorder.export import export, read_live_levels
from services.recorder.record import Recorder
from services.runtime import wait_until
from tests.e2e.harness import start_sensor, start_system, synthetic_sensor_args
from tests.e2e.test_replay import backgrounds_learnt, frames_done, outputs

ROBOT = "export"
SEED, FPS, SECONDS, FRAMES = 18, 10.0, 30.0, 125


@pytest.mark.slow
def test_record_export_eval_gives_the_live_poses(tmp_path):
    rec_path, out = tmp_path / "live.mcap", tmp_path / "session"
    live = start_system(
        ["perception", "nisa"],
        robot_id=ROBOT,
        every_parts=True,
        extra={
            "perception": ["--health-period-s", "0.5", "--reliable"],
            "nisa": ["--health-period-s", "0.5"],
        },
    )
    sensor = recorder = None
    try:
        state_pub = live.probe.bus.publisher(topics.INTERACTION_STATE)
        state_pub.put(
            InteractionState(
                status="running",
                participant_id="P07",
                behaviour_type="aware",
                scenario="robot_tutor",
                time_s=time.time(),
            )
        )
        sensor = start_sensor(
            live.endpoint,
            ROBOT,
            [
                *synthetic_sensor_args(seed=SEED, fps=FPS, seconds=SECONDS, frames=FRAMES),
                "--reliable",
                "--start-delay-s",
                "12",
                "--health-period-s",
                "0.5",
            ],
        )
        assert wait_until(lambda: backgrounds_learnt(live) >= 1, 40), live.out.tail()
        assert not live.probe.parts, "frames began before the recorder: raise the start delay"
        recorder = Recorder(
            live.probe.bus.session, rec_path, topics.robot_keys(ROBOT), viewer=False
        )
        assert recorder.start_state.background_done.wait(15)
        outputs(live, FRAMES, 120)
        assert wait_until(lambda: frames_done(live) == FRAMES, 5)
        live_levels = {}
        for lv in live.probe.since(live.probe.levels, 0):
            live_levels[lv.pose_id] = lv  # a refit replaces
    finally:
        if recorder is not None:
            recorder.close()
        if sensor is not None:
            sensor.stop()
        live.close()
    assert backgrounds_learnt(live) == 1  # the recorder's request did not disturb perception
    assert len(live_levels) >= 2, live_levels

    res = export(rec_path, out)
    assert res["frames"] == FRAMES and res["background"] == 30
    meta = json.loads((out / "meta.json").read_text())
    assert meta["participant_id"] == "P07" and meta["behaviour_type"] == "aware"
    assert meta["format"] == "accessibot-rgbd/1" and len(meta["gravity"]) == 3
    exported = {
        (r["pose_id"], r["start_frame"], r["level"], r["finer"]) for r in read_live_levels(out)
    }
    assert exported == {
        (lv.pose_id, lv.start_frame, lv.level, lv.finer) for lv in live_levels.values()
    }
    offline = run_multimodal(load_session(out))
    got = [(p.start_frame, p.level, p.finer) for p in offline.detected]
    want = sorted((lv.start_frame, lv.level, lv.finer) for lv in live_levels.values())
    print(f"\nexport: live {want}, offline on the export {got}")
    assert got == want


def test_export_errors_are_one_line(tmp_path):
    bad = tmp_path / "x.mcap"
    bad.write_bytes(b"not an mcap file")
    for args, message in (
        ([str(bad), str(tmp_path / "o")], "not a readable MCAP"),
        ([str(tmp_path / "none.mcap"), str(tmp_path / "o")], "no such recording"),
        ([str(bad), str(tmp_path)], "not empty"),
    ):
        res = subprocess.run(
            [sys.executable, "-m", "services.cli", "export", *args],
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert res.returncode == 2 and message in res.stderr, res.stderr
        assert len(res.stderr.strip().splitlines()) == 1
