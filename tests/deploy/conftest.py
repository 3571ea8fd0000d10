"""Fixtures of the deploy tests: certificates made by deploy/make-certs.sh, the TLS router."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest
import zenoh
from deploy_helpers import DEPLOY, open_router_from


@pytest.fixture(scope="session")
def certs(tmp_path_factory) -> Path:
    """Certificates made by deploy/make-certs.sh (once per test session)."""
    if shutil.which("openssl") is None:
        pytest.skip("openssl is not installed")
    out = tmp_path_factory.mktemp("certs")
    subprocess.run(
        ["bash", str(DEPLOY / "make-certs.sh"), str(out)],
        check=True,
        capture_output=True,
        text=True,
        timeout=60,
    )
    return out


@pytest.fixture
def tls_router(tmp_path, certs):
    """The robot's TLS + access-control router (deploy/robot-router-tls.json5), in-process."""
    session, ports = open_router_from("robot-router-tls.json5", tmp_path, certs=certs)
    yield ports
    session.close()


@pytest.fixture
def sessions():
    """Opened sessions, closed at teardown (in reverse order)."""
    opened: list[zenoh.Session] = []

    def open_(conf: zenoh.Config) -> zenoh.Session:
        s = zenoh.open(conf)
        opened.append(s)
        return s

    yield open_
    for s in reversed(opened):
        s.close()
