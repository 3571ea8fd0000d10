"""Every malformed or rejected message is counted; the log gets one line per burst."""

from __future__ import annotations

import logging
import math
import os

from schemas import topics
from services.nisa.service import NisaService, NisaSettings
from services.runtime import Service, ServiceThread, wait_until
from services.runtime.burst_log import MAX_KEYS, BurstLog
from tests.foundation.test_schemas import EXAMPLES


class FakeClock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def test_one_line_per_burst_then_the_count_of_those_left_out(caplog):
    clock = FakeClock()
    log = BurstLog(logging.getLogger("test.burst"), period_s=10.0, clock=clock)
    with caplog.at_level(logging.WARNING, logger="test.burst"):
        assert log.warning("a", "bad %s", 1)
        assert not any(log.warning("a", "bad %s", i) for i in range(500))
        assert log.held("a") == 500
        assert log.warning("b", "other")  # another key is not held back
        clock.t += 10.0
        assert log.warning("a", "bad %s", 2)
        assert log.held("a") == 0
    lines = [r.getMessage() for r in caplog.records]
    assert lines == ["bad 1", "other", "bad 2 (and 500 more like it in the last 10 s)"]


def test_distinct_keys_do_not_grow_without_bound():
    log = BurstLog(logging.getLogger("test.burst2"), clock=FakeClock())
    for i in range(MAX_KEYS * 4):
        log.warning(f"k{i}", "x")
    assert len(log._last) <= MAX_KEYS


def _client(settings):
    c = Service(settings)
    c.name = "client"
    c.open()
    return c


def test_a_flood_of_garbage_is_counted_whole_and_logged_once(router, settings_for, caplog):
    svc = NisaService(settings_for(router, NisaSettings))
    with ServiceThread(svc), caplog.at_level(logging.WARNING, logger="services.runtime.bus"):
        c = _client(settings_for(router))
        try:
            pub = c.bus.publisher(topics.STATIC_POSE)
            assert c.bus.wait_for_subscribers(pub)
            key = topics.STATIC_POSE.key("robot1")
            for _ in range(300):
                c.bus.session.put(key, os.urandom(40))
            label = topics.STATIC_POSE.suffix
            assert wait_until(lambda: svc.health.count("malformed", label) == 300, 10.0)
        finally:
            c.close()
    lines = [r for r in caplog.records if "static_pose" in r.getMessage()]
    assert 1 <= len(lines) <= 2, [r.getMessage() for r in lines]


def test_a_nan_static_pose_is_counted_as_malformed(router, settings_for):
    good = next(m for m in EXAMPLES if isinstance(m, topics.STATIC_POSE.message))
    ellipsoids = [
        e.model_copy(update={"center": (math.nan, 0.0, 2.0)}) if e.part == "upper_trunk" else e
        for e in good.ellipsoids
    ]
    nan_pose = good.model_copy(update={"ellipsoids": ellipsoids})
    svc = NisaService(settings_for(router, NisaSettings))
    with ServiceThread(svc):
        c = _client(settings_for(router))
        try:
            levels: list = []
            c.bus.subscribe(topics.LEVEL, levels.append)
            pub = c.bus.publisher(topics.STATIC_POSE)
            assert c.bus.wait_for_subscribers(pub)
            pub.put(nan_pose)
            label = topics.STATIC_POSE.suffix
            assert wait_until(lambda: svc.health.count("malformed", label) == 1, 5.0)
            assert "static pose" in svc.health.snapshot().last_error
            pub.put(good)  # and the service still scores a good one
            assert wait_until(lambda: len(levels) == 1, 5.0)
        finally:
            c.close()
