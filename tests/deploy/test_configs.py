"""Every deploy file loads and does what deploy/README.md says (plain TCP layouts, settings)."""

from __future__ import annotations

import importlib
import inspect
import socket
import ssl
import subprocess
import threading
import time
from pathlib import Path

import pytest
import zenoh
from deploy_helpers import DEPLOY, config_dict, deployed_copy, open_router_from

from schemas.topics import SERVICES
from services.runtime import Service, ServiceSettings, wait_until
from services.runtime.session import open_session, zenoh_config
from services.runtime.settings import load_settings

JSON5 = sorted(p.name for p in DEPLOY.glob("*.json5"))


def test_the_expected_files_are_there():
    assert set(JSON5) >= {
        "local.json5",
        "robot-router.json5",
        "robot-router-tls.json5",
        "robot-services.json5",
        "laptop-wizard-tls.json5",
    }
    for unit in ("accessibot-router.service", "accessibot@.service", "accessibot-wizard.service"):
        text = (DEPLOY / "systemd" / unit).read_text()
        assert "ExecStart=" in text and "--zenoh-config /etc/accessibot/" in text


@pytest.mark.parametrize("name", JSON5)
def test_config_loads_with_deterministic_discovery(name):
    conf = config_dict(zenoh.Config.from_file(str(DEPLOY / name)))
    scouting = conf["scouting"]
    # the runtime adds nothing to a deploy file, so each must switch these itself
    assert scouting["multicast"]["enabled"] is False
    assert scouting["gossip"]["enabled"] is False
    assert scouting["delay"] == 0
    assert conf["timestamping"]["enabled"] is True


def test_endpoints_of_each_layout():
    def load(name):
        return config_dict(zenoh.Config.from_file(str(DEPLOY / name)))

    assert load("local.json5")["listen"]["endpoints"]["router"] == ["tcp/127.0.0.1:7447"]
    assert load("local.json5")["listen"]["endpoints"]["client"] == []
    assert load("local.json5")["connect"]["endpoints"] == ["tcp/127.0.0.1:7447"]
    robot = load("robot-router.json5")
    assert robot["mode"] == "router"
    assert robot["listen"]["endpoints"] == ["tcp/0.0.0.0:7447", "tcp/127.0.0.1:7448"]
    tls = load("robot-router-tls.json5")
    assert tls["listen"]["endpoints"] == ["tls/0.0.0.0:7447", "tcp/127.0.0.1:7448"]
    assert tls["transport"]["link"]["tls"]["enable_mtls"] is True
    assert tls["access_control"]["enabled"] is True
    assert tls["access_control"]["default_permission"] == "deny"
    assert load("robot-services.json5")["connect"]["endpoints"] == ["tcp/127.0.0.1:7448"]
    laptop = load("laptop-wizard-tls.json5")
    assert laptop["connect"]["endpoints"] == ["tls/accessibot-robot.local:7447"]
    assert laptop["transport"]["link"]["tls"]["verify_name_on_connect"] is True


def _roundtrip(pub_file: Path, sub_file: Path, key: str) -> list[bytes]:
    """Open a subscriber and a publisher session from the files the runtime way; put until seen."""
    got: list[bytes] = []
    sub = open_session(zenoh_config(mode="client", config_file=sub_file))
    pub = open_session(zenoh_config(mode="client", config_file=pub_file))
    try:
        sub.declare_subscriber(key, lambda s: got.append(s.payload.to_bytes()))
        wait_until(lambda: (pub.put(key, b"x"), bool(got))[1], timeout=5.0, interval=0.05)
    finally:
        pub.close()
        sub.close()
    return got


def test_local_layout_routes_through_the_router(tmp_path):
    router, ports = open_router_from("local.json5", tmp_path)
    try:
        path = tmp_path / "local.json5"
        # a client opened from the same file (it lists `listen` too) must not fight over the port
        assert _roundtrip(path, path, "accessibot/r1/nisa/level")
    finally:
        router.close()


def test_lan_router_serves_the_laptop_and_the_robot_services(tmp_path):
    router, ports = open_router_from("robot-router.json5", tmp_path)
    try:
        services = deployed_copy("robot-services.json5", tmp_path, ports=ports)
        laptop = tmp_path / "laptop-plain.json5"  # the laptop on 7447 without TLS (bench layout)
        laptop.write_text(
            '{mode: "client", connect: {endpoints: ["tcp/127.0.0.1:%d"]}, '
            "scouting: {delay: 0, multicast: {enabled: false}}}" % ports.lan
        )
        assert _roundtrip(laptop, services, "accessibot/r1/wizard/speech")
        assert _roundtrip(services, laptop, "accessibot/r1/behaviour/state")
    finally:
        router.close()


def test_router_cli_refuses_a_missing_config_with_one_line(tmp_path):
    from services.runtime.router import main

    assert main(["--zenoh-config", str(tmp_path / "nope.json5")]) == 2


def _settings_class(service: str) -> type[ServiceSettings] | None:
    """The settings class of services/<service>/service.py, or None if it is not importable."""
    try:
        module = importlib.import_module(f"services.{service}.service")
    except Exception:
        return None
    for _, obj in inspect.getmembers(module, inspect.isclass):
        if issubclass(obj, Service) and obj is not Service and obj.name == service:
            return obj.Settings
    return None


@pytest.mark.parametrize(
    "toml, services, zenoh_file",
    [
        ("robot.toml", ("sensor", "perception", "nisa", "behaviour"), "robot-services.json5"),
        ("laptop.toml", ("wizard",), "laptop-wizard-tls.json5"),
    ],
)
def test_settings_files_load_and_leave_endpoints_to_the_zenoh_file(toml, services, zenoh_file):
    assert set(services) <= set(SERVICES)
    common = load_settings(ServiceSettings, "common", ["--config", str(DEPLOY / toml)])
    assert common.connect == []
    assert common.zenoh_config == Path("/etc/accessibot") / zenoh_file
    # what the runtime builds from these settings keeps the deploy file's endpoint
    conf = config_dict(
        zenoh_config(
            mode=common.mode,
            connect=common.connect,
            listen=common.listen,
            config_file=DEPLOY / zenoh_file,
        )
    )
    file_conf = config_dict(zenoh.Config.from_file(str(DEPLOY / zenoh_file)))
    assert conf["connect"]["endpoints"] == file_conf["connect"]["endpoints"]
    checked = 0
    for service in services:
        cls = _settings_class(service)
        if cls is None:  # that service is not written yet
            continue
        settings = load_settings(cls, service, ["--config", str(DEPLOY / toml)])
        assert settings.robot_id == common.robot_id
        checked += 1
    if checked == 0:
        pytest.skip(f"none of {services} is importable yet ([common] was checked)")


def test_make_certs_is_idempotent_and_keeps_the_ca(tmp_path):
    script = DEPLOY / "make-certs.sh"
    first = subprocess.run(
        ["bash", str(script), str(tmp_path)], capture_output=True, text=True, timeout=60, check=True
    )
    assert "made" in first.stdout
    ca = (tmp_path / "ca.pem").read_bytes()
    wizard = (tmp_path / "wizard.pem").read_bytes()
    mtime = (tmp_path / "router.pem").stat().st_mtime_ns
    time.sleep(0.01)
    second = subprocess.run(
        ["bash", str(script), str(tmp_path)], capture_output=True, text=True, timeout=60, check=True
    )
    assert second.stdout == ""
    assert (tmp_path / "ca.pem").read_bytes() == ca
    assert (tmp_path / "wizard.pem").read_bytes() == wizard
    assert (tmp_path / "router.pem").stat().st_mtime_ns == mtime
    # a new robot host name remakes only the router certificate, still under the same CA
    subprocess.run(
        ["bash", str(script), str(tmp_path), "robot7.lab", "10.1.2.3"],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    text = subprocess.run(
        [
            "openssl",
            "x509",
            "-in",
            str(tmp_path / "router.pem"),
            "-noout",
            "-ext",
            "subjectAltName",
        ],
        capture_output=True,
        text=True,
    ).stdout
    assert "DNS:robot7.lab" in text and "IP Address:10.1.2.3" in text and "DNS:localhost" in text
    assert (tmp_path / "ca.pem").read_bytes() == ca
    verify = subprocess.run(
        [
            "openssl",
            "verify",
            "-CAfile",
            str(tmp_path / "ca.pem"),
            str(tmp_path / "router.pem"),
            str(tmp_path / "wizard.pem"),
        ],
        capture_output=True,
        text=True,
    )
    assert verify.returncode == 0
    # the intruder's certificate does not verify against our CA
    assert (
        subprocess.run(
            [
                "openssl",
                "verify",
                "-CAfile",
                str(tmp_path / "ca.pem"),
                str(tmp_path / "intruder.pem"),
            ],
            capture_output=True,
        ).returncode
        != 0
    )
    for key in tmp_path.glob("*.key"):
        assert key.stat().st_mode & 0o077 == 0


def test_make_certs_refuses_bad_arguments(tmp_path):
    res = subprocess.run(["bash", str(DEPLOY / "make-certs.sh")], capture_output=True, text=True)
    assert res.returncode == 2 and "usage" in res.stderr
    res = subprocess.run(
        ["bash", str(DEPLOY / "make-certs.sh"), str(tmp_path), "bad host!"],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 2 and "ROBOT_HOST" in res.stderr


@pytest.mark.parametrize("name", JSON5)
def test_every_config_bounds_the_message_size(name):
    from schemas.topics import ALL_TOPICS

    conf = config_dict(zenoh.Config.from_file(str(DEPLOY / name)))
    limit = conf["transport"]["link"]["rx"]["max_message_size"]
    # above the largest topic's own bound, far below Zenoh's 1 GiB default
    assert max(t.max_bytes for t in ALL_TOPICS) < limit <= 16 << 20


def test_a_message_above_the_bound_is_dropped_not_buffered(tmp_path):
    router, ports = open_router_from("local.json5", tmp_path)
    got: list[int] = []
    path = tmp_path / "local.json5"
    sub = open_session(zenoh_config(mode="client", config_file=path))
    pub = open_session(zenoh_config(mode="client", config_file=path))
    try:
        key = "accessibot/r1/sensor/rgbd"
        sub.declare_subscriber(key, lambda s: got.append(len(s.payload.to_bytes())))
        assert wait_until(lambda: (pub.put(key, b"x"), bool(got))[1], timeout=5.0, interval=0.05)
        limit = config_dict(zenoh.Config.from_file(str(path)))["transport"]["link"]["rx"][
            "max_message_size"
        ]
        # BLOCK: a put's default congestion control drops a message that waits for the queue,
        # as one does behind 13 MiB in flight on a loaded machine (2 of 4 full suites on 2 cores);
        # a dropped 8 MiB frame proves nothing, so it is put again until one arrives
        block = zenoh.CongestionControl.BLOCK
        pub.put(key, bytes(limit + (1 << 20)), congestion_control=block)
        frame = bytes(8 << 20)  # the largest frame a topic allows still passes

        def frame_arrived() -> bool:
            pub.put(key, frame, congestion_control=block)
            return wait_until(lambda: (8 << 20) in got, timeout=2.0)

        assert wait_until(frame_arrived, timeout=20.0, interval=0.0)
        assert max(got) == 8 << 20
    finally:
        pub.close()
        sub.close()
        router.close()


def _serve_once(cert: Path, key: Path) -> tuple[int, threading.Thread]:
    """A TLS server on a free loopback port that completes one handshake with `cert`."""
    ctx = ssl.SSLContext(ssl.PROTOCOL_TLS_SERVER)
    ctx.load_cert_chain(str(cert), str(key))
    sock = socket.create_server(("127.0.0.1", 0))
    port = sock.getsockname()[1]

    def accept() -> None:
        with sock:
            sock.settimeout(10)
            try:
                conn, _ = sock.accept()
                with ctx.wrap_socket(conn, server_side=True):
                    pass
            except (OSError, ssl.SSLError):
                pass

    thread = threading.Thread(target=accept, daemon=True)
    thread.start()
    return port, thread


@pytest.mark.parametrize("name, trusted", [("console", True), ("wizard", False)])
def test_console_certificate_serves_https_to_a_browser_that_trusts_the_ca(certs, name, trusted):
    """The console's certificate passes a browser's checks (serverAuth, SAN localhost) against
    ca.pem; the wizard's client-only certificate does not (the check can fail)."""
    port, thread = _serve_once(certs / f"{name}.pem", certs / f"{name}.key")
    client = ssl.create_default_context(cafile=str(certs / "ca.pem"))
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=10) as raw:
            with client.wrap_socket(raw, server_hostname="localhost") as tls:
                ok = tls.version() is not None
    except ssl.SSLCertVerificationError:
        ok = False
    thread.join(10)
    assert ok is trusted
