"""Shared fixtures: an in-process Zenoh router on a free port, settings pointing at it, shared/."""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from services.runtime import ServiceSettings, free_tcp_port  # noqa: E402
from services.runtime.router import open_router  # noqa: E402

SHARED = (ROOT / ".." / "shared").resolve()


@dataclass
class RouterHandle:
    session: object
    port: int

    @property
    def endpoint(self) -> str:
        return f"tcp/127.0.0.1:{self.port}"


def _start_router() -> RouterHandle:
    last: Exception | None = None
    for _ in range(5):  # a free port can be taken between probe and bind
        port = free_tcp_port()
        try:
            return RouterHandle(open_router([f"tcp/127.0.0.1:{port}"]), port)
        except Exception as exc:  # pragma: no cover - rare race
            last = exc
    raise RuntimeError(f"could not start a test router: {last}")


@pytest.fixture
def router():
    """A real Zenoh router in this process, on a free loopback port; closed after the test."""
    handle = _start_router()
    yield handle
    handle.session.close()


def settings_for(router: RouterHandle, cls: type[ServiceSettings] = ServiceSettings, **overrides):
    """Settings of ``cls`` connected to ``router`` as a client."""
    return cls(
        connect=[router.endpoint],
        health_period_s=overrides.pop("health_period_s", 0.5),
        **overrides,
    )


@pytest.fixture(name="settings_for")
def settings_for_fixture():
    return settings_for


@pytest.fixture
def shared_dir() -> Path:
    """The read-only ../shared folder beside the project (skips when absent)."""
    if not SHARED.is_dir():
        pytest.skip("../shared is not present")
    return SHARED


def pytest_collection_modifyitems(config, items):
    """The files that hold a test marked `slow` first, each file's tests kept together and in
    their order. With pyproject's `--dist loadfile` each worker then starts on long files while
    the short ones fill in around them; a long file collected last ran alone at the end, and a
    module fixture split across the workers was built on both."""
    slow_files = {item.path for item in items if item.get_closest_marker("slow")}
    items.sort(key=lambda item: item.path not in slow_files)
