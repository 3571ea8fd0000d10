#!/usr/bin/env python3
"""The access-control block of robot-router-tls.json5, derived from schemas/topics.py.

    python deploy/make-acl.py [ROBOT_ID]        # prints the JSON for `access_control: ...`

Each service may put, delete, reply and declare queryables / liveliness tokens only on the keys
the registry gives it (its topics, its health, their publication caches ``<key>/@adv/**``) and
on its own liveliness token ``alive/<service>/*``, all under one robot id. Everything under
``accessibot/**`` may be subscribed to, queried and received by every subject. Exact keys, never a
wildcard: a put
on ``accessibot/robot1/**`` is refused because no rule includes that expression (a deny rule on
exact keys would not: Zenoh checks whether a rule *includes* the expression put on).

tests/deploy/test_acl_forms.py checks that the committed file equals this output.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

if __package__ in (None, ""):  # run as a script from a checkout
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from schemas.topics import ALL_TOPICS, ROOT, check_robot_id, health_topic, liveliness_key

#: services that run on the robot computer (the wizard runs on the operator's laptop)
ROBOT_SERVICES = ("sensor", "perception", "nisa", "behaviour")
OPERATOR_SERVICE = "wizard"
#: certificate common names (deploy/make-certs.sh)
SERVICE_CN = {s: f"robot.{s}" for s in ROBOT_SERVICES}
OPERATOR_CN = "wizard.operator"

OBSERVE = ["declare_subscriber", "query", "declare_liveliness_subscriber", "liveliness_query"]
PUBLISH = ["put", "delete", "declare_queryable", "reply", "liveliness_token"]
ALL_MESSAGES = PUBLISH + OBSERVE


def service_keys(robot_id: str, service: str) -> list[str]:
    """Every key expression ``service`` may publish on (topics, health, caches, liveliness)."""
    topics = [t for t in ALL_TOPICS if t.service == service] + [health_topic(service)]
    keys: list[str] = []
    for topic in topics:
        key = topic.key(robot_id)
        keys.append(key)
        if topic.latched:
            keys.append(f"{key}/@adv/**")
    keys.append(liveliness_key(robot_id, service) + "/*")
    return keys


def access_control(robot_id: str) -> dict:
    """The ``access_control`` section for a robot router serving ``robot_id`` only."""
    check_robot_id(robot_id)
    # subscribing and querying stay wide (a console may watch several robots)
    everything = [f"{ROOT}/**", f"{ROOT}/**/@adv/**"]
    rules = [
        {
            "id": "observe",
            "permission": "allow",
            "flows": ["ingress"],
            "messages": OBSERVE,
            "key_exprs": everything,
        },
        {
            "id": "receive",
            "permission": "allow",
            "flows": ["egress"],
            "messages": ALL_MESSAGES,
            "key_exprs": everything,
        },
    ]
    for service in ROBOT_SERVICES + (OPERATOR_SERVICE,):
        rules.append(
            {
                "id": f"publish-{service}",
                "permission": "allow",
                "flows": ["ingress"],
                "messages": PUBLISH,
                "key_exprs": service_keys(robot_id, service),
            }
        )
    subjects = [{"id": "robot-loopback", "interfaces": ["lo"], "link_protocols": ["tcp"]}]
    subjects += [{"id": f"cert-{s}", "cert_common_names": [cn]} for s, cn in SERVICE_CN.items()]
    subjects.append({"id": "operator", "cert_common_names": [OPERATOR_CN]})
    base = ["observe", "receive"]
    policies = [
        # loopback clients cannot be told apart (same user, no credential): the union of the
        # robot services' keys, never the operator's
        {
            "id": "robot-loopback",
            "rules": base + [f"publish-{s}" for s in ROBOT_SERVICES],
            "subjects": ["robot-loopback"],
        },
    ]
    policies += [
        {"id": f"robot-{s}", "rules": base + [f"publish-{s}"], "subjects": [f"cert-{s}"]}
        for s in ROBOT_SERVICES
    ]
    policies.append(
        {
            "id": "operator",
            "rules": base + [f"publish-{OPERATOR_SERVICE}"],
            "subjects": ["operator"],
        }
    )
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    }


def render(value, indent: int = 0, width: int = 100) -> str:
    """JSON (valid JSON5): objects one field a line, short lists on one line."""
    pad = "  " * indent
    if isinstance(value, dict):
        fields = [
            f'{pad}  "{k}": {render(v, indent + 1, width).lstrip()}' for k, v in value.items()
        ]
        return pad + "{\n" + ",\n".join(fields) + "\n" + pad + "}"
    if isinstance(value, list) and all(isinstance(v, str) for v in value):
        flat = json.dumps(value)
        if len(pad) + len(flat) < width - 16:
            return pad + flat
        return pad + "[\n" + ",\n".join(f"{pad}  {json.dumps(v)}" for v in value) + "\n" + pad + "]"
    if isinstance(value, list):
        return (
            pad + "[\n" + ",\n".join(render(v, indent + 1, width) for v in value) + "\n" + pad + "]"
        )
    return pad + json.dumps(value)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) > 1:
        print("usage: make-acl.py [ROBOT_ID]", file=sys.stderr)
        return 2
    try:
        block = access_control(argv[0] if argv else "robot1")
    except ValueError as exc:
        print(f"make-acl.py: error: {exc}", file=sys.stderr)
        return 2
    print(render(block))
    return 0


if __name__ == "__main__":
    sys.exit(main())
