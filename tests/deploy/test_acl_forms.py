"""Forged input through wildcards: every form of every protected key, for every subject.

A subject (a loopback client, the operator's certificate, each robot service's certificate)
puts on every expression that names a key it does not own: the exact key, each chunk replaced by
``*`` or ``$*``, every ``**`` prefix and suffix, the same for another robot id. A watcher
subscribed to ``accessibot/**`` would receive any of them the router let through (proven on the
open bench router, which lets them all through); a sentinel put last on the subject's own key
proves that everything before it has been routed.
"""

from __future__ import annotations

import importlib.util
import json
import time

import pytest
import zenoh
from deploy_helpers import (
    DEPLOY,
    ROBOT,
    Watch,
    deliver,
    laptop_conf,
    open_router_from,
    robot_conf,
    tag,
)

from schemas.topics import ALL_TOPICS, SERVICES, health_topic
from services.runtime import wait_until
from services.runtime.settings import ServiceSettings, load_settings

_spec = importlib.util.spec_from_file_location("make_acl", DEPLOY / "make-acl.py")
make_acl = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(make_acl)

OTHER_ROBOT = "robot2"


def owned_keys(service: str, robot_id: str = ROBOT) -> list[str]:
    """The registry's keys of ``service`` (its topics and its health)."""
    return [t.key(robot_id) for t in ALL_TOPICS if t.service == service] + [
        health_topic(service).key(robot_id)
    ]


def wildcard_forms(key: str) -> set[str]:
    """Every expression that covers ``key``: the key, ``*``/``$*`` per chunk, ``**`` spans."""
    chunks = key.split("/")
    forms = {key, "**", f"{key}/**"}
    for i, chunk in enumerate(chunks):
        forms.add("/".join(chunks[:i] + ["*"] + chunks[i + 1 :]))
        forms.add("/".join(chunks[:i] + [chunk[:2] + "$*"] + chunks[i + 1 :]))
        for j in range(i, len(chunks) + 1):  # ** over chunks i..j-1 (none: ** is empty)
            forms.add("/".join(chunks[:i] + ["**"] + chunks[j:]))
    forms.add("/".join(["*"] * len(chunks)))
    return {str(zenoh.KeyExpr.autocanonize(f)) for f in forms}


def forged_forms(own: set[str]) -> set[str]:
    """Expressions a subject owning ``own`` must not be able to put on."""
    protected = [
        k for s in SERVICES for r in (ROBOT, OTHER_ROBOT) for k in owned_keys(s, r) if k not in own
    ]
    return {form for key in protected for form in wildcard_forms(key)} - own


SUBJECTS = ["loopback", "wizard", "sensor", "perception", "nisa", "behaviour"]


def subject_owns(subject: str) -> set[str]:
    if subject == "loopback":
        return {k for s in make_acl.ROBOT_SERVICES for k in owned_keys(s)}
    return set(owned_keys(subject))


def open_subject(subject: str, tmp_path, ports, certs) -> zenoh.Config:
    if subject == "loopback":
        return robot_conf(tmp_path, ports)
    return laptop_conf(tmp_path, ports, certs, cert=subject)


def put_all_then_sentinel(
    pub: zenoh.Session, forms: set[str], sentinel_key: str, watch: Watch
) -> dict[str, bytes]:
    """Put a fresh payload on each form, then the sentinel; wait until the sentinel arrives."""
    payloads = {form: tag() for form in sorted(forms)}
    # BLOCK: a put's default congestion control drops it when the queue is full, which a loaded
    # machine reaches with hundreds of puts (474 of 600 arrived on the open router once), and a
    # dropped form proves nothing either way
    block = zenoh.CongestionControl.BLOCK
    for form, payload in payloads.items():
        pub.put(form, payload, congestion_control=block)
        pub.delete(form, congestion_control=block)
    sentinel = tag()
    pub.put(sentinel_key, sentinel, congestion_control=block)
    assert wait_until(lambda: watch.seen(sentinel_key, sentinel), timeout=5.0), (
        f"the allowed sentinel on {sentinel_key} did not arrive"
    )
    time.sleep(0.2)
    return payloads


def leaked(watch: Watch, payloads: dict[str, bytes]) -> list[str]:
    got = watch.payloads()
    return [form for form, p in payloads.items() if p in got]


def test_every_registered_key_is_in_the_generated_acl():
    """Every topic belongs to a service with a publish rule; the laptop sees sensor/audio."""
    block = make_acl.access_control(ROBOT)
    rules = {r["id"]: r for r in block["rules"]}
    for topic in ALL_TOPICS:
        assert topic.key(ROBOT) in rules[f"publish-{topic.service}"]["key_exprs"], topic
    assert "accessibot/robot1/sensor/audio" in rules["publish-sensor"]["key_exprs"]
    receive = rules["receive"]
    assert "put" in receive["messages"] and "accessibot/**" in receive["key_exprs"]
    for rule in block["rules"]:
        if rule["id"].startswith("publish-"):
            # no wildcard but the caches' own @adv subtree
            assert all(
                "*" not in k
                or k.endswith("/@adv/**")
                or k.endswith("/alive/" + rule["id"][8:] + "/*")
                for k in rule["key_exprs"]
            ), rule["id"]


def test_the_committed_acl_is_the_generated_one():
    shipped = json.loads(str(zenoh.Config.from_file(str(DEPLOY / "robot-router-tls.json5"))))
    generated = zenoh.Config.from_json5(
        json.dumps({"access_control": make_acl.access_control(ROBOT)})
    )
    assert shipped["access_control"] == json.loads(str(generated))["access_control"], (
        "robot-router-tls.json5 is stale: paste `python deploy/make-acl.py` into it"
    )
    robot = load_settings(ServiceSettings, "common", ["--config", str(DEPLOY / "robot.toml")])
    laptop = load_settings(ServiceSettings, "common", ["--config", str(DEPLOY / "laptop.toml")])
    assert robot.robot_id == laptop.robot_id == ROBOT


def test_make_acl_refuses_a_bad_robot_id(capsys):
    assert make_acl.main(["no/slash"]) == 2
    assert "robot_id" in capsys.readouterr().err


def test_forms_cover_the_attacks_seen():
    forms = wildcard_forms("accessibot/robot1/wizard/speech")
    for form in (
        "accessibot/robot1/**",
        "accessibot/robot1/wizard/*",
        "accessibot/robot1/*/speech",
        "accessibot/robot1/wizard/**",
        "**",
        "accessibot/*/wizard/speech",
        "accessibot/**/speech",
        "accessibot/robot1/wizard/sp$*",
    ):
        assert form in forms


def test_the_watch_sees_wildcard_puts_on_an_open_router(tmp_path, sessions):
    """Control: without access control every forged form is delivered, so the watch works."""
    router, ports = open_router_from("robot-router.json5", tmp_path)
    try:
        watch = Watch(sessions(robot_conf(tmp_path, ports)), "accessibot/**")
        pub = sessions(robot_conf(tmp_path, ports))
        assert deliver(pub, "accessibot/robot1/nisa/level", watch)
        forms = forged_forms(subject_owns("wizard"))
        payloads = put_all_then_sentinel(pub, forms, "accessibot/robot1/nisa/level", watch)
        assert len(leaked(watch, payloads)) == len(forms)
    finally:
        router.close()


@pytest.mark.parametrize("subject", SUBJECTS)
def test_no_form_of_a_foreign_key_gets_through(subject, tmp_path, tls_router, certs, sessions):
    watch = Watch(sessions(robot_conf(tmp_path, tls_router)), "accessibot/**")
    laptop_watch = Watch(sessions(laptop_conf(tmp_path, tls_router, certs)), "accessibot/**")
    pub = sessions(open_subject(subject, tmp_path, tls_router, certs))
    own = subject_owns(subject)
    # the legitimate flows: every key the subject owns reaches the robot and the laptop
    for key in sorted(own):
        assert deliver(pub, key, watch), f"{subject} could not publish its own {key}"
    sentinel = sorted(own)[0]
    assert deliver(pub, sentinel, laptop_watch)
    forms = forged_forms(own)
    payloads = put_all_then_sentinel(pub, forms, sentinel, watch)
    assert leaked(watch, payloads) == [] and leaked(laptop_watch, payloads) == []
    print(f"{subject}: {len(forms)} forged forms refused")
