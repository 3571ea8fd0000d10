"""A recording of a live run, replayed into fresh perception and nisa, gives the same levels.

Live: perception (--reliable: every frame, in order) and nisa run as processes under the
launcher; the synthetic sensor (--lossless --reliable, seed 18, 10 Hz, --max-frames 125: its
holds span 0-5.7 s, 7.6-13.4 s, ...; perception, run offline on the same frames, declares poses
at frames 54 and 110 and ends them at 62 and 138) is
started once perception has its background model, while the test records ``sensor/**``
(services.recorder.record.Recorder) and collects the levels and part boxes.

Background frames: the synthetic stream starts with the person already in view, so
``--learn-background-s`` cannot be used (it would learn the person). Perception asks for empty-scene
frames (perception/background_request -> sensor/background) and only takes replies carrying its
own request id, a new one per process; replaying the recorded replies blindly would be ignored.
So the live run's background comes from the synthetic world's own empty-scene frames (what the
sensor answers), published by the test on sensor/background, which the recording keeps; in the
replay the test answers the new perception's request with the *recorded* frames, the request id
re-stamped. The sensor starts only after perception has learnt the background, so no frame of
either run is processed without it or while it changes (the
sensor then gets no request at all).

Replay: fresh perception + nisa on a fresh router, only the sensor keys
(``accessibot/*/sensor/**``), as fast as possible (speed 0, reliable and blocking).
"""

from __future__ import annotations

import time

import pytest

from schemas import BackgroundFrame, BackgroundRequest, topics
from schemas.codec import decode
from services.recorder.mcap_io import read_bus_records
from services.recorder.record import Recorder
from services.recorder.replay import replay
from services.runtime import wait_until
from services.sensor.codecs import DEFAULT_DEPTH_CODEC, encode_depth
from services.sensor.service import intrinsics_model
from services.sensor.sources import open_source
from tests.e2e.harness import (
    System,
    levels_key,
    start_sensor,
    start_system,
    synthetic_sensor_args,
)

ROBOT = "replay"
SEED, FPS, SECONDS, FRAMES = 18, 10.0, 30.0, 125


def synthetic_background(count: int) -> list[BackgroundFrame]:
    """The empty-scene frames the sensor would send for this synthetic world (request id "")."""
    src = open_source("synthetic", seed=SEED, fps=FPS, seconds=SECONDS, loop=False, script=None)
    try:
        intr = intrinsics_model(src.intrinsics)
        g = getattr(src, "gravity", None)
        frames = src.background_frames(count)
        return [
            BackgroundFrame(
                request_id="-",
                index=i,
                total=len(frames),
                intrinsics=intr,
                depth_codec=DEFAULT_DEPTH_CODEC,
                depth=encode_depth(d, DEFAULT_DEPTH_CODEC),
                gravity=None if g is None else tuple(float(v) for v in g),
            )
            for i, d in enumerate(frames)
        ]
    finally:
        src.close()


def answer_background(sysm: System, frames_for) -> None:
    """Answer perception's background requests with ``frames_for(count)``, re-stamped."""
    pub = sysm.probe.bus.publisher(topics.BACKGROUND_FRAME)

    def on_request(req: BackgroundRequest) -> None:
        for f in frames_for(req.count):
            pub.put(f.model_copy(update={"request_id": req.request_id}))

    sysm.probe.bus.subscribe(topics.BACKGROUND_REQUEST, on_request)


def backgrounds_learnt(sysm: System) -> int:
    h = sysm.probe.health_of("perception")
    return int(h.counters.get("backgrounds", 0)) if h is not None else 0


def wait_background(sysm: System) -> None:
    """Perception has its background model (it asks once; a second model would be a bug)."""
    assert wait_until(lambda: backgrounds_learnt(sysm) >= 1, 30), sysm.out.tail()
    time.sleep(1.0)
    assert backgrounds_learnt(sysm) == 1, sysm.out.tail()


def frames_done(sysm: System) -> int:
    return int(sysm.probe.health_of("perception").counters.get("frames", 0))


def perception_nisa() -> System:
    common = ["--health-period-s", "0.5"]
    return start_system(
        ["perception", "nisa"],
        robot_id=ROBOT,
        every_parts=True,
        extra={"perception": common + ["--reliable"], "nisa": common},
    )


def outputs(sysm: System, n_frames: int, timeout: float) -> tuple[list, list]:
    """Wait for the parts of ``n_frames`` frames and one level per static pose; return both."""
    p = sysm.probe
    assert wait_until(lambda: len(p.since(p.parts, 0)) >= n_frames, timeout), (
        len(p.since(p.parts, 0)),
        sysm.out.tail(),
    )
    assert wait_until(lambda: len(p.since(p.levels, 0)) >= len(p.since(p.poses, 0)), 10)
    time.sleep(0.3)  # nothing more may come: every input is processed (checked below)
    seen = p.since(p.parts, 0)
    sysm.timings["in_pose"] = [f.frame_index for f in seen if f.in_static_pose]
    sysm.timings["states"] = sorted({(f.state) for f in seen})
    parts = [
        (f.frame_index, f.state, {k: tuple(b.model_dump().values()) for k, b in f.parts.items()})
        for f in seen
    ]
    return parts, [levels_key(lv) for lv in p.since(p.levels, 0)]


@pytest.mark.slow
def test_replay_of_a_recording_gives_the_live_levels(tmp_path):
    rec_path = tmp_path / "live.mcap"
    live = perception_nisa()
    sensor = None
    try:
        recorder = Recorder(live.probe.bus.session, rec_path, f"accessibot/{ROBOT}/sensor/**")
        try:
            bg = synthetic_background(30)
            answer_background(live, lambda n: bg[:n])
            wait_background(live)
            sensor = start_sensor(
                live.endpoint,
                ROBOT,
                [
                    *synthetic_sensor_args(seed=SEED, fps=FPS, seconds=SECONDS, frames=FRAMES),
                    "--lossless",
                    "--reliable",
                    "--health-period-s",
                    "0.5",
                ],
            )
            live_parts, live_levels = outputs(live, FRAMES, 90)
        finally:
            recorder.close()
        assert wait_until(lambda: frames_done(live) == FRAMES, 5)
    finally:
        if sensor is not None:
            sensor.stop()
        live.close()
    assert [f[0] for f in live_parts] == list(range(FRAMES))  # every frame, in order
    assert all(state != "no_background" for _, state, _ in live_parts)
    assert len(live_levels) >= 2, (live_levels, live.timings)

    replies: dict[str, list[BackgroundFrame]] = {}  # perception may have asked more than once
    for r in read_bus_records(rec_path):
        if r.key.endswith("/" + topics.BACKGROUND_FRAME.suffix):
            f = decode(r.payload, BackgroundFrame)
            replies.setdefault(f.request_id, []).append(f)
    recorded_bg = next(iter(replies.values()))  # the first reply, as recorded
    assert [f.index for f in recorded_bg] == list(range(30))
    again = perception_nisa()
    try:
        answer_background(again, lambda n: recorded_bg[:n])
        wait_background(again)
        n = replay(again.probe.bus.session, rec_path, speed=0, keys="accessibot/*/sensor/**")
        assert n > FRAMES
        replay_parts, replay_levels = outputs(again, FRAMES, 90)
        assert wait_until(lambda: frames_done(again) == FRAMES, 5)
    finally:
        again.close()
    print(f"\nE2E replay: live levels {live_levels}, replayed {replay_levels}")
    assert replay_levels == live_levels
    assert replay_parts == live_parts  # the same boxes on every frame, too
