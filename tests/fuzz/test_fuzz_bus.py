"""A bounded bus fuzz run against running services: they stay alive and count what they refuse.

sensor (a tiny session), perception, nisa and behaviour run in this process on a real router.
On every key of the registry a client puts random bytes, a wrong version, an oversize payload,
a valid message with every number NaN, a truncated encoding and a non-map. Afterwards every
service still publishes its health, nisa still scores a valid pose, and every subscription
accounts for every payload: on reliable topics each one the decoder refuses is counted as
malformed and each other one as received (the services' own messages, such as perception's
background requests, only add to the counts); on latest-only topics none is lost from the counts
(received, malformed or dropped as stale). Rounds: ACCESSIBOT_FUZZ=long runs 10x more.
"""

from __future__ import annotations

import os
import time

import numpy as np
import pytest
import zenoh

from schemas import codec, topics
from schemas.codec import DecodeError
from services.behaviour.service import BehaviourService, BehaviourSettings
from services.nisa.service import NisaService, NisaSettings
from services.perception.service import PerceptionService, PerceptionSettings
from services.runtime import Service, ServiceThread, wait_until
from services.sensor.service import SensorService, SensorSettings
from tests.foundation.test_schemas import EXAMPLES
from tests.fuzz.cases import count_case
from tests.fuzz.test_session_inputs import make_session

ROUNDS = 30 if os.environ.get("ACCESSIBOT_FUZZ") == "long" else 3
TOPICS = list(topics.ALL_TOPICS) + [topics.health_topic(s) for s in topics.SERVICES]


def _nan_everywhere(obj):
    if isinstance(obj, float):
        return float("nan")
    if isinstance(obj, dict):
        return {k: _nan_everywhere(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_nan_everywhere(v) for v in obj]
    return obj


def hostile_payloads(topic, rng: np.random.Generator) -> list[bytes]:
    good = next(m for m in EXAMPLES if isinstance(m, topic.message))
    encoded = codec.encode(good)
    plain = codec.unpack(encoded)
    wrong_version = dict(plain, kind=plain["kind"][:-1] + "9")
    out = [rng.bytes(int(rng.integers(1, 300))) for _ in range(3)]
    out += [
        codec.pack(wrong_version),
        bytes(topic.max_bytes + 1),
        codec.pack(_nan_everywhere(plain)),
        encoded[: len(encoded) // 2],
        codec.pack([1, 2]),
    ]
    return out


def undecodable(topic, payload: bytes) -> bool:
    try:
        codec.decode(payload, topic.message, max_bytes=topic.max_bytes)
        return False
    except DecodeError:
        return True


def counts(svc: Service) -> dict[str, tuple[int, int, int]]:
    h = svc.health.snapshot()
    return {
        label: (h.received.get(label, 0), h.malformed.get(label, 0), h.dropped_stale.get(label, 0))
        for label in subscribed(svc)
    }


def subscribed(svc: Service) -> dict[str, tuple]:
    """label -> (topic, latest-only) of each subscription of a running service."""
    return {sub._label: (sub.topic, sub._latest) for sub in svc.bus._subs}


@pytest.fixture
def system(router, settings_for, tmp_path):
    session = make_session(tmp_path / "session", n=3)
    services = [
        SensorService(
            settings_for(
                router, SensorSettings, source=f"session:{session}", max_frames=1, loop=False
            )
        ),
        PerceptionService(settings_for(router, PerceptionSettings, mask_rate_hz=0.0)),
        NisaService(settings_for(router, NisaSettings)),
        BehaviourService(
            settings_for(
                router, BehaviourSettings, log_dir=tmp_path / "logs", tts=False, console=False
            )
        ),
    ]
    threads = [ServiceThread(s).start(timeout=30) for s in services]
    client = Service(settings_for(router))
    client.name = "client"
    client.open()
    yield services, threads, client
    client.close()
    for t in threads:
        t.stop()


def test_services_survive_and_count_every_hostile_message(system):
    services, threads, client = system
    sensor = services[0]
    assert wait_until(lambda: sensor.health.snapshot().counters.get("frames") == 1, 20.0)
    time.sleep(0.5)  # the sensor's one frame has been handled: counts below are ours alone
    before = {s.name: counts(s) for s in services}
    rng = np.random.default_rng(1234)
    sent: dict[str, list[bytes]] = {}
    for _ in range(ROUNDS):
        for topic in TOPICS:
            for payload in hostile_payloads(topic, rng):
                # blocking: a put dropped under congestion would never reach a count
                client.bus.session.put(
                    topic.key("robot1"), payload, congestion_control=zenoh.CongestionControl.BLOCK
                )
                sent.setdefault(topic.suffix, []).append(payload)
                count_case("bus")

    def accounted(svc: Service) -> bool:
        now = counts(svc)
        for label, (topic, latest) in subscribed(svc).items():
            payloads = sent.get(topic.suffix, [])
            bad = sum(undecodable(topic, p) for p in payloads)
            rec, mal, stale = (
                a - b for a, b in zip(now[label], before[svc.name][label], strict=False)
            )
            if latest:
                if rec + mal + stale < len(payloads) or (bad and mal < 1):
                    return False
            elif rec < len(payloads) - bad or mal < bad:  # the services' own traffic adds
                return False
        return True

    for svc in services:
        assert wait_until(lambda: accounted(svc), 30.0), (svc.name, counts(svc))
    for svc, thread in zip(services, threads, strict=False):
        assert thread._thread.is_alive() and thread._error is None, svc.name
    # still working: health keeps coming and nisa scores a valid pose
    healths: dict[str, float] = {}
    t_end = time.time()
    client.bus.subscribe(
        topics.health_topic("nisa"),
        lambda h: healths.__setitem__(h.service, h.time_s),
        key=topics.health_key_all("robot1"),
    )
    assert wait_until(lambda: all(healths.get(s.name, 0) > t_end for s in services), 10.0), healths
    levels: list = []
    client.bus.subscribe(topics.LEVEL, levels.append)
    pose = next(m for m in EXAMPLES if isinstance(m, topics.STATIC_POSE.message))
    pose_pub = client.bus.publisher(topics.STATIC_POSE)
    assert wait_until(
        lambda: (
            pose_pub.put(pose.model_copy(update={"pose_id": 777})),
            any(lv.pose_id == 777 for lv in levels),
        )[1],
        10.0,
        0.5,
    )
    total = {s.name: sum(v[1] for v in counts(s).values()) for s in services}
    print(
        f"\nbus fuzz: {sum(len(v) for v in sent.values())} messages sent, malformed counted {total}"
    )
