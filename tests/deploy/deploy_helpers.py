"""Helpers of the deploy tests: deploy-file copies for this machine, routers on free ports.

A deploy file is used as shipped except for what a test machine must change, done by text
substitution in a copy (:func:`deployed_copy`): the certificate folder, the ports 7447/7448, the
LAN address 0.0.0.0 and the robot's placeholder host name.
"""

from __future__ import annotations

import json
import threading
import time
import uuid
from dataclasses import dataclass
from pathlib import Path

import zenoh

from services.runtime import free_tcp_port, wait_until
from services.runtime.session import zenoh_config

DEPLOY = Path(__file__).resolve().parents[2] / "deploy"
ROBOT_HOST = "accessibot-robot.local"  # placeholder in the deploy files and make-certs.sh default


@dataclass(frozen=True)
class Ports:
    """The test's stand-ins for 7447 (LAN / TLS) and 7448 (robot loopback)."""

    lan: int
    local: int


def deployed_copy(
    name: str, out_dir: Path, *, ports: Ports, certs: Path | None = None, host: str = "localhost"
) -> Path:
    """A copy of deploy/``name`` rewritten for this machine; returns its path."""
    text = (DEPLOY / name).read_text()
    if certs is not None:
        text = text.replace("/etc/accessibot/certs", str(certs))
    text = text.replace("0.0.0.0", "127.0.0.1").replace(ROBOT_HOST, host)
    text = text.replace(":7447", f":{ports.lan}").replace(":7448", f":{ports.local}")
    out = out_dir / name
    out.write_text(text)
    return out


def config_dict(conf: zenoh.Config) -> dict:
    """The full effective configuration as plain data."""
    return json.loads(str(conf))


def open_router_from(name: str, tmp_path: Path, *, certs: Path | None = None):
    """Open the router of deploy/``name`` on free ports: (session, ports)."""
    from services.runtime.router import open_router

    last: Exception | None = None
    for _ in range(5):  # a free port can be taken between probe and bind
        ports = Ports(free_tcp_port(), free_tcp_port())
        path = deployed_copy(name, tmp_path, ports=ports, certs=certs)
        try:
            return open_router(config_file=path), ports
        except Exception as exc:  # pragma: no cover - rare race
            last = exc
    raise RuntimeError(f"could not open the router of {name}: {last}")


ROBOT = "robot1"
FAIL_OPEN_MS = 1500  # connect timeout of the clients that must be refused


class Watch:
    """Everything a session receives under ``key_expr``: (key, payload) pairs."""

    def __init__(self, session: zenoh.Session, key_expr: str = f"accessibot/{ROBOT}/**") -> None:
        self._lock = threading.Lock()
        self._got: list[tuple[str, bytes]] = []
        self._sub = session.declare_subscriber(key_expr, self._on)

    def _on(self, sample: zenoh.Sample) -> None:
        with self._lock:
            self._got.append((str(sample.key_expr), sample.payload.to_bytes()))

    def seen(self, key: str, payload: bytes | None = None) -> bool:
        with self._lock:
            return any(k == key and (payload is None or p == payload) for k, p in self._got)

    def payloads(self) -> set[bytes]:
        with self._lock:
            return {p for _, p in self._got}

    def count(self, key: str) -> int:
        with self._lock:
            return sum(k == key for k, _ in self._got)


def tag() -> bytes:
    return uuid.uuid4().hex.encode()


def deliver(
    pub: zenoh.Session, key: str, watch: Watch, payload: bytes | None = None, timeout: float = 5.0
) -> bool:
    """Put on ``key`` (again and again, while routes settle) until ``watch`` sees it."""
    payload = tag() if payload is None else payload
    return wait_until(
        lambda: (pub.put(key, payload), watch.seen(key, payload))[1], timeout=timeout, interval=0.05
    )


def dropped(pub: zenoh.Session, key: str, watch: Watch, *, sentinel_key: str) -> bool:
    """True if a put on ``key`` never reaches ``watch`` while a later allowed put does."""
    denied, sentinel = tag(), tag()
    pub.put(key, denied)
    pub.put(sentinel_key, sentinel)
    assert wait_until(lambda: watch.seen(sentinel_key, sentinel), timeout=5.0), (
        f"the allowed sentinel on {sentinel_key} did not arrive"
    )
    time.sleep(0.2)
    return not watch.seen(key, denied)


def robot_conf(tmp_path: Path, ports: Ports) -> zenoh.Config:
    """A robot service's config: robot-services.json5 (loopback TCP), the runtime's way."""
    return zenoh_config(
        mode="client", config_file=deployed_copy("robot-services.json5", tmp_path, ports=ports)
    )


def laptop_conf(
    tmp_path: Path,
    ports: Ports,
    certs: Path,
    *,
    cert: str | None = "wizard",
    timeout_ms: int | None = None,
) -> zenoh.Config:
    """laptop-wizard-tls.json5 with the certificate ``cert`` (None: no client certificate)."""
    path = deployed_copy("laptop-wizard-tls.json5", tmp_path, ports=ports, certs=certs)
    conf = zenoh_config(mode="client", config_file=path)
    tls = "transport/link/tls"
    if cert is None:
        conf.insert_json5(f"{tls}/connect_certificate", "null")
        conf.insert_json5(f"{tls}/connect_private_key", "null")
        conf.insert_json5(f"{tls}/enable_mtls", "false")
    elif cert != "wizard":
        conf.insert_json5(f"{tls}/connect_certificate", json.dumps(str(certs / f"{cert}.pem")))
        conf.insert_json5(f"{tls}/connect_private_key", json.dumps(str(certs / f"{cert}.key")))
    if timeout_ms is not None:
        conf.insert_json5("connect/timeout_ms", str(timeout_ms))
    return conf
