"""A session played through sensor -> perception -> nisa on a real router, in the sensor's
lossless reliable mode, gives the same levels as `accessibot eval` run offline on it.

Each service is its own process under the launcher. The sensor plays the session folder
(PNG colour, every frame, blocking delivery) after perception has the session's empty-scene
frames (it asks the sensor for them every 2 s until it has them, as live; the sensor's start
delay of 4 s leaves time for that exchange, so no frame is processed without a background, as
offline); perception runs with --reliable (every frame in
order). The offline run is services.nisa.evaluate.run_multimodal on the same folder: the same
pipeline code without the bus.
"""

from __future__ import annotations

import time

import pytest

from services.nisa.evaluate import run_multimodal
from services.nisa.session_io import load_session
from services.runtime import wait_until
from services.sensor.generate import main as generate
from tests.e2e.harness import start_sensor, start_system

ROBOT = "offline"


@pytest.mark.slow
def test_bus_run_gives_the_offline_levels(tmp_path):
    assert (
        generate(
            [
                str(tmp_path / "s"),
                "--sessions",
                "1",
                "--seed",
                "27",
                "--fps",
                "10",
                "--seconds",
                "16",
            ]
        )
        == 0
    )
    session_dir = next((tmp_path / "s").iterdir())
    offline = run_multimodal(load_session(session_dir))
    assert offline.detected, "the offline run should find a static pose in 16 s"
    n_frames = offline.frames
    sysm = start_system(
        ["perception", "nisa"],
        robot_id=ROBOT,
        extra={"perception": ["--reliable", "--mask-rate-hz", "0"]},
    )
    try:
        p = sysm.probe
        assert wait_until(lambda: p.health_of("perception") is not None, 30), sysm.out.tail()
        # the sensor as its own process too, once perception is listening
        sensor = start_sensor(
            sysm.endpoint,
            ROBOT,
            [
                "--source",
                f"session:{session_dir}",
                "--no-loop",
                "--lossless",
                "--reliable",
                "--start-delay-s",
                "4",
            ],
            out=sysm.out,
        )
        try:
            assert wait_until(
                lambda: int(p.health_of("perception").counters.get("frames", 0)) >= n_frames, 120
            ), sysm.out.tail()
            time.sleep(1.0)  # the last level, if any, is on its way
        finally:
            sensor.stop()
        assert int(p.health_of("perception").counters.get("backgrounds", 0)) == 1
        last: dict[int, tuple] = {}
        for seen in p.levels:
            lv = seen.msg
            last[lv.pose_id] = (lv.start_frame, lv.level, lv.finer)
        bus = sorted(last.values())
        expected = sorted((d.start_frame, d.level, d.finer) for d in offline.detected)
        assert bus == expected, (bus, expected)
        print(f"\nbus vs offline: {len(bus)} poses, identical levels {bus}")
    finally:
        sysm.close()
