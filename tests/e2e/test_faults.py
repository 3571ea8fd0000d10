"""Faults in a running system: malformed messages, kill -9 of each service, kill -9 of the router.

One system for the whole module (start-up is the expensive part on 2 cores): the launcher runs
the router and the five services as processes, in the demo's layout, with the synthetic sensor
at 10 Hz and an idle wizard (no script, no web console); the test's probe client is the operator
(it starts a session and types the participant's answers), which is easier to control than the
scripted participant (tests/e2e/test_scripted_wizard.py covers that one). Tests run in file
order; the router restart is last because it disturbs every client at once. Each test first
brings the interaction back to "running" and checks one speech input gets its robot action, so
one failure does not cascade silently.

Timings (restart and reconnect times) are printed with the prefix ``E2E``; run with ``-s``.
"""

from __future__ import annotations

import os
import signal
import time

import numpy as np
import pytest
import zenoh

from schemas import Health, SpeechInput, topics
from schemas.codec import encode, pack
from schemas.topics import ALL_TOPICS, SERVICES, health_topic
from services.behaviour.session_log import read_records
from services.runtime import wait_until
from tests.e2e.harness import System, instance_of, ready, start_system

ROBOT = "faults"
PARTICIPANT = "e2e01"


@pytest.fixture(scope="module")
def system(tmp_path_factory):
    log_dir = tmp_path_factory.mktemp("faults") / "logs"
    common = ["--health-period-s", "0.5"]
    extra = {
        "sensor": common
        + ["--source", "synthetic", "--fps", "10", "--seed", "3", "--seconds", "600"],
        "perception": common,
        "nisa": common,
        "behaviour": common
        + ["--log-dir", str(log_dir), "--no-tts", "--no-console", "--timeout-s", "120"],
        "wizard": common + ["--no-http", "--no-audio"],
    }
    sysm = start_system(list(SERVICES), robot_id=ROBOT, extra=extra, log_dir=log_dir)
    try:
        p, la = sysm.probe, sysm.launcher
        assert wait_until(lambda: all(ready(p, la, s) for s in SERVICES), 60, interval=0.2), (
            sysm.out.tail()
        )
        assert wait_until(lambda: any(f.state == "ok" for f in p.since(p.parts, 0)), 30), (
            sysm.out.tail()
        )
        yield sysm
    finally:
        sysm.close()


def ensure_interaction(sysm: System) -> None:
    """Session running (started again if it finished), one answer gets an action and the
    state published after it acknowledges it (so the state we hold is the current one)."""
    p = sysm.probe
    if not p.running():
        p.start_session(PARTICIPANT)
        assert wait_until(p.running, 15), sysm.out.tail()
    iid, action, _ = p.say_and_wait("yes, I am ready", timeout=10)
    assert action is not None, sysm.out.tail()
    assert wait_until(lambda: p.state().last_input_id == iid, 5), p.state()


def log_path(sysm: System):
    return sysm.log_dir / f"{PARTICIPANT}.jsonl"


# --- malformed messages ------------------------------------------------------------------------


def bad_payloads(topic, rng: np.random.Generator) -> list[bytes]:
    """Random bytes, another message's kind, an unknown version, missing fields, oversized."""
    other = (
        SpeechInput(input_id="x", sent_time_s=1.0)
        if topic.message is Health
        else Health(service="x", instance="x", pid=1, started_time_s=1.0, time_s=1.0)
    )
    v9 = topic.message.KIND.rsplit(".v", 1)[0] + ".v9"
    return [
        rng.integers(0, 256, 64, dtype=np.uint8).tobytes(),
        encode(other),
        pack({"kind": v9, "input_id": "x"}),
        pack({"kind": topic.message.KIND}),
        b"\x91" + b"\x00" * topic.max_bytes,
    ]


#: subscribing service -> (subscription label, its topic) of every reliable subscription
RELIABLE_SUBS = {
    "sensor": [topics.BACKGROUND_REQUEST],
    "perception": [topics.BACKGROUND_FRAME],
    "nisa": [topics.STATIC_POSE],
    "behaviour": [topics.SPEECH, topics.OPERATOR, topics.LEVEL],
    "wizard": [topics.LEVEL, topics.ROBOT_ACTION, topics.INTERACTION_STATE],
}
#: latest-only subscriptions: a real frame may supersede a bad one before it is decoded
LATEST_SUBS = {"perception": [topics.RGBD_FRAME], "wizard": [topics.FRAME_PARTS]}


def test_malformed_messages_on_every_key_are_counted_and_kill_nothing(system):
    p, la = system.probe, system.launcher
    ensure_interaction(system)
    pids = la.pids()
    before = {s: p.health_of(s) for s in SERVICES}
    rng = np.random.default_rng(0)
    targets = list(ALL_TOPICS) + [health_topic(s) for s in SERVICES]
    session = p.bus.session
    sent: dict[str, int] = {}
    for topic in targets:
        pub = session.declare_publisher(
            topic.key(ROBOT), congestion_control=zenoh.CongestionControl.BLOCK
        )
        payloads = bad_payloads(topic, rng)
        rounds = 3 if topic.delivery == "latest" else 1  # more tries against superseding frames
        for _ in range(rounds):
            for data in payloads:
                pub.put(data)
                if topic.delivery == "latest":
                    time.sleep(0.03)  # let the worker take it before the next real frame
        sent[topic.suffix] = rounds * len(payloads)
        pub.undeclare()

    def bad(service: str, label: str) -> int:
        h, h0 = p.health_of(service), before[service]
        return h.malformed.get(label, 0) - h0.malformed.get(label, 0)

    again = {t.suffix: bad_payloads(t, rng) for subs in LATEST_SUBS.values() for t in subs}

    def counted() -> bool:
        missing = [t for svc, subs in LATEST_SUBS.items() for t in subs if bad(svc, t.suffix) < 1]
        for t in missing:  # real frames superseded every bad one so far (a slow worker): again
            payloads = again[t.suffix]
            session.put(
                t.key(ROBOT),
                payloads[sent[t.suffix] % len(payloads)],
                congestion_control=zenoh.CongestionControl.BLOCK,
            )
            sent[t.suffix] += 1
        for svc, subs in RELIABLE_SUBS.items():
            if any(bad(svc, t.suffix) < sent[t.suffix] for t in subs):
                return False
        if bad("wizard", "behaviour/health") < len(SERVICES) * 5:
            return False
        return not missing

    ok = wait_until(counted, 15, interval=0.2)
    table = {
        svc: {k: v - before[svc].malformed.get(k, 0) for k, v in p.health_of(svc).malformed.items()}
        for svc in SERVICES
    }
    print(f"\nE2E malformed counted per service (sent {sent}): {table}")
    assert ok, table
    for svc, subs in RELIABLE_SUBS.items():
        for t in subs:  # reliable delivery: every bad message counted, exactly once
            assert bad(svc, t.suffix) == sent[t.suffix], (svc, t.suffix, table)
    assert la.pids() == pids and all(v == 0 for v in la.restarts().values()), system.out.tail()
    for svc in SERVICES:
        assert p.instances(svc) == {instance_of(pids[svc])}, svc
        assert p.health_of(svc).pid == pids[svc]
    assert p.health_of("behaviour").last_error  # the last bad payload is named in health
    ensure_interaction(system)  # the interaction still works


# --- kill -9 of each service ---------------------------------------------------------------------


@pytest.mark.parametrize("service", SERVICES)
def test_kill_9_restarts_the_service_and_the_interaction_goes_on(system, service):
    p, la = system.probe, system.launcher
    ensure_interaction(system)
    if service == "nisa":
        # a static pose of the running perception must be latched, so that the restarted nisa
        # shows it re-derives the level from perception's cache (a new pose takes 5-15 s)
        since = p.health_of("perception").started_time_s
        assert wait_until(lambda: p.since(p.poses, since) and p.since(p.levels, since), 40), (
            "no static pose and level within 40 s"
        )
    pids = la.pids()
    old = pids[service]
    state_before = p.state()
    records_before, _ = read_records(log_path(system))
    assert records_before, "the session log is empty"

    t_kill = time.time()
    os.kill(old, signal.SIGKILL)
    assert wait_until(lambda: la.pids()[service] not in (None, old), 10), system.out.tail()
    t_pid = time.time()
    new = la.pids()[service]
    assert wait_until(
        lambda: (
            instance_of(new) in p.instances(service)
            and instance_of(old) not in p.instances(service)
        ),
        30,
    ), (p.instances(service), system.out.tail())
    t_alive = time.time()
    assert wait_until(lambda: ready(p, la, service), 30), system.out.tail()
    t_ready = time.time()
    assert f"{service} exited with code -9; restarting" in system.out.text()
    assert all(la.pids()[s] == pids[s] for s in SERVICES if s != service)

    if service in ("sensor", "perception"):  # the frame stream resumes with part boxes
        assert wait_until(
            lambda: any(
                f.capture_time_s > t_ready and f.state == "ok" for f in p.since(p.parts, t_ready)
            ),
            40,
        ), system.out.tail()
    if service == "nisa":
        # the new nisa reads the latched static pose and publishes its level, often before its
        # first health reaches us: count from the new pid (the old process was dead by then)
        assert wait_until(lambda: p.since(p.levels, t_pid), 20), (
            p.health_of("nisa").received,
            p.health_of("nisa").published,
            p.health_of("perception").published,
            system.out.tail(),
        )
    if service == "behaviour":
        # the resumed session: same participant, scenario and stage. The new process may first
        # publish an "idle" state: nisa's latched level reaches its fresh engine before the
        # session is resumed (subscriptions are declared before resume_latest; reported)
        assert wait_until(
            lambda: any(st.status != "idle" for st in p.since(p.states, t_kill)), 10
        ), p.since(p.states, t_kill)
        early = [st.status for st in p.since(p.states, t_kill)]
        resumed = next(st for st in p.since(p.states, t_kill) if st.status != "idle")
        print(f"\nE2E behaviour restart: states published by the new process: {early}")
        assert (resumed.participant_id, resumed.scenario, resumed.stage, resumed.status) == (
            state_before.participant_id,
            state_before.scenario,
            state_before.stage,
            "running",
        ), (resumed, state_before)
    iid, action, took = p.say_and_wait("grass and lawn", timeout=10)
    assert action is not None, system.out.tail()
    t_first = time.time()
    if service == "behaviour":
        after, _ = read_records(log_path(system))
        assert after[: len(records_before)] == records_before  # nothing written was lost
        new_records = after[len(records_before) :]
        assert any(
            r.get("type") == "input" and r["event"].get("kind") == "restart" for r in new_records
        )
        assert any(
            r.get("type") == "input" and r["event"].get("input_id") == iid for r in new_records
        )
        assert not any(r.get("type") in ("session", "session_end") for r in new_records)
    print(
        f"\nE2E kill -9 {service}: new pid after {t_pid - t_kill:.2f} s, liveliness back "
        f"after {t_alive - t_kill:.2f} s, health (set up) after {t_ready - t_kill:.2f} s, "
        f"speech answered {t_first - t_kill:.2f} s after the kill ({took * 1e3:.0f} ms)"
    )


# --- the router --------------------------------------------------------------------------------


def test_router_kill_9_clients_reconnect_and_the_stream_resumes(system):
    p, la = system.probe, system.launcher
    ensure_interaction(system)
    pids = la.pids()
    t_kill = time.time()
    os.kill(pids["router"], signal.SIGKILL)
    assert wait_until(lambda: la.pids()["router"] not in (None, pids["router"]), 10), (
        system.out.tail()
    )
    t_router = time.time()
    # every client reconnects by itself: frames with part boxes arrive again ...
    parts_back = wait_until(
        lambda: any(f.capture_time_s > t_router for f in p.since(p.parts, t_router)), 40
    )
    t_parts = time.time()
    # ... and every service's liveliness token is back (same processes, nothing restarted)
    tokens_back = wait_until(
        lambda: all(p.instances(s) == {instance_of(pids[s])} for s in SERVICES), 30
    )
    t_tokens = time.time()
    print(
        f"\nE2E router kill -9: restarted after {t_router - t_kill:.2f} s; parts again after "
        f"{t_parts - t_kill:.2f} s ({parts_back}); all tokens after {t_tokens - t_kill:.2f} s "
        f"({tokens_back}); alive: { {s: sorted(p.instances(s)) for s in SERVICES} }"
    )
    assert parts_back, system.out.tail(60)
    assert tokens_back, ({s: p.instances(s) for s in SERVICES}, system.out.tail(60))
    assert all(la.pids()[s] == pids[s] for s in SERVICES)
    deadline = time.monotonic() + 20
    action = None
    while action is None and time.monotonic() < deadline:  # the probe's own routes may lag
        _, action, _ = p.say_and_wait("fifteen degrees", timeout=3)
    t_speech = time.time()
    print(f"E2E router kill -9: speech answered {t_speech - t_kill:.2f} s after the kill")
    assert action is not None, system.out.tail(60)
