"""The runtime on a real in-process router: typed pub/sub, bad payloads, latest-only, latching."""

from __future__ import annotations

import os
import time

import msgpack
import pytest
import zenoh

from schemas import Health, OperatorAction, RgbdFrame, SpeechInput, codec, topics
from schemas.topics import health_topic
from services.runtime import Service, ServiceThread, wait_until
from tests.foundation.test_schemas import EXAMPLES

NOW = time.time()


class Recorder(Service):
    """A test service that records what arrives on every topic it is told to watch."""

    name = "wizard"
    watch: tuple = ()

    def setup(self) -> None:
        self.got: dict[str, list] = {t.suffix: [] for t in self.watch}
        for t in self.watch:
            self.bus.subscribe(t, self.got[t.suffix].append)


def client(settings):
    c = Service(settings)
    c.name = "client"
    c.open()
    return c


def bad_payloads(topic) -> list[bytes]:
    good = next(m for m in EXAMPLES if isinstance(m, topic.message))
    wrong_version = codec.unpack(codec.encode(good))
    wrong_version["kind"] = wrong_version["kind"][:-1] + "9"
    return [os.urandom(64), codec.pack(wrong_version), b"\x00" * (topic.max_bytes + 1)]


def test_typed_publish_subscribe(router, settings_for):
    Recorder.watch = (topics.SPEECH, topics.OPERATOR)
    svc = Recorder(settings_for(router))
    with ServiceThread(svc):
        c = client(settings_for(router))
        try:
            pub = c.bus.publisher(topics.SPEECH)
            assert c.bus.wait_for_subscribers(pub)
            msg = SpeechInput(input_id="1", transcript="apples and oranges", sent_time_s=NOW)
            pub.put(msg)
            assert wait_until(lambda: svc.got["wizard/speech"] == [msg])
            with pytest.raises(TypeError):
                pub.put(OperatorAction(action_id="x", action="pause", sent_time_s=NOW))
        finally:
            c.close()


@pytest.mark.parametrize("topic", topics.ALL_TOPICS, ids=lambda t: t.suffix)
def test_bad_payloads_are_counted_and_dropped(router, settings_for, topic):
    """Random bytes, a wrong version and an oversized payload: counted, dropped, still serving."""
    Recorder.watch = (topic,)
    svc = Recorder(settings_for(router))
    with ServiceThread(svc):
        c = client(settings_for(router))
        try:
            key = topic.key("robot1")
            good = next(m for m in EXAMPLES if isinstance(m, topic.message))
            pub = c.bus.publisher(topic, reliable=True)
            assert c.bus.wait_for_subscribers(pub)
            for payload in bad_payloads(topic):
                c.bus.session.put(key, payload, congestion_control=zenoh.CongestionControl.BLOCK)
                # latest-only topics keep one sample at a time: wait for each to be handled
                if topic.delivery == "latest":
                    n = svc.health.count("malformed", topic.suffix)
                    wait_until(lambda: svc.health.count("malformed", topic.suffix) > n, 3)
            assert wait_until(lambda: svc.health.count("malformed", topic.suffix) == 3, 5), (
                svc.health.snapshot().malformed
            )
            pub.put(good)
            assert wait_until(lambda: svc.got[topic.suffix] == [good], 5)
            health = svc.health.snapshot()
            assert health.malformed[topic.suffix] == 3 and health.last_error
        finally:
            c.close()


def test_latest_only_drops_old_frames(router, settings_for):
    """A slow consumer of frames sees the newest ones, never a backlog."""
    seen: list[int] = []

    class Slow(Service):
        name = "perception"

        def setup(self):
            self.bus.subscribe(topics.RGBD_FRAME, self.on_frame)

        def on_frame(self, f: RgbdFrame):
            seen.append(f.frame_index)
            time.sleep(0.05)

    svc = Slow(settings_for(router))
    base = next(m for m in EXAMPLES if isinstance(m, RgbdFrame))
    with ServiceThread(svc):
        c = client(settings_for(router))
        try:
            pub = c.bus.publisher(topics.RGBD_FRAME)
            assert c.bus.wait_for_subscribers(pub)
            for i in range(60):
                pub.put(base.model_copy(update={"frame_index": i}))
                time.sleep(0.005)
            assert wait_until(lambda: seen and seen[-1] == 59, 5)
        finally:
            c.close()
    assert len(seen) < 40, f"consumer processed {len(seen)} of 60: a backlog was built"
    assert svc.health.count("stale", "sensor/rgbd") > 0
    assert seen == sorted(seen)


def test_latched_topic_reaches_late_joiner(router, settings_for):
    c = client(settings_for(router))
    try:
        level = next(m for m in EXAMPLES if m.KIND == "nisa.level.v2")
        pub = c.bus.publisher(topics.LEVEL)
        pub.put(level.model_copy(update={"pose_id": 1}))
        pub.put(level.model_copy(update={"pose_id": 2}))
        time.sleep(0.2)
        Recorder.watch = (topics.LEVEL,)
        late = Recorder(settings_for(router))
        with ServiceThread(late):
            assert wait_until(lambda: [m.pose_id for m in late.got["nisa/level"]] == [2], 5)
    finally:
        c.close()


def test_health_is_published(router, settings_for):
    got: list[Health] = []
    Recorder.watch = ()
    svc = Recorder(settings_for(router, health_period_s=0.2))
    with ServiceThread(svc):
        c = client(settings_for(router))
        try:
            c.bus.subscribe(health_topic("wizard"), got.append)
            assert wait_until(lambda: len(got) >= 2, 5)
        finally:
            c.close()
    assert got[-1].service == "wizard" and got[-1].pid == os.getpid()


def test_handler_exception_does_not_kill_the_service(router, settings_for):
    calls: list[str] = []

    class Fragile(Service):
        name = "behaviour"

        def setup(self):
            self.bus.subscribe(topics.SPEECH, self.on_speech)

        def on_speech(self, s: SpeechInput):
            calls.append(s.transcript)
            if s.transcript == "boom":
                raise RuntimeError("bug in handler")

    svc = Fragile(settings_for(router))
    with ServiceThread(svc):
        c = client(settings_for(router))
        try:
            pub = c.bus.publisher(topics.SPEECH)
            assert c.bus.wait_for_subscribers(pub)
            pub.put(SpeechInput(input_id="1", transcript="boom", sent_time_s=NOW))
            pub.put(SpeechInput(input_id="2", transcript="still here", sent_time_s=NOW))
            assert wait_until(lambda: calls == ["boom", "still here"])
            assert "bug in handler" in svc.health.snapshot().last_error
        finally:
            c.close()


def test_raw_msgpack_without_kind_is_malformed(router, settings_for):
    Recorder.watch = (topics.OPERATOR,)
    svc = Recorder(settings_for(router))
    with ServiceThread(svc):
        c = client(settings_for(router))
        try:
            pub = c.bus.publisher(topics.OPERATOR)
            assert c.bus.wait_for_subscribers(pub)
            c.bus.session.put(topics.OPERATOR.key("robot1"), msgpack.packb({"action": "stop"}))
            assert wait_until(lambda: svc.health.count("malformed", "wizard/operator") == 1)
        finally:
            c.close()
