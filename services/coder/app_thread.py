"""An aiohttp application served from its own event-loop thread (``start()`` returns once bound).

Shared by the project's small local pages (the coder's, the questionnaire's), which run beside a
command-line process rather than inside a bus service.
"""

from __future__ import annotations

import asyncio
import threading
from pathlib import Path
from typing import Callable

from aiohttp import web

from services.runtime import free_tcp_port
from services.wizard.web.auth import (
    AccessPolicy,
    access_middleware,
    new_policy,
    token_url,
)


class AppThread:
    """Serve ``make_app()`` on ``host:port`` until :meth:`stop`."""

    def __init__(
        self, make_app: Callable[[], web.Application], host: str, port: int, name: str = "web"
    ) -> None:
        self._make_app, self.host, self.port, self.name = make_app, host, port, name
        self._ready = threading.Event()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._stopped: asyncio.Event | None = None
        self._thread: threading.Thread | None = None
        self._error: BaseException | None = None

    def start(self, timeout: float = 10.0) -> "AppThread":
        self._thread = threading.Thread(target=self._main, name=self.name, daemon=True)
        self._thread.start()
        if not self._ready.wait(timeout):
            raise TimeoutError(f"{self.name} did not start")
        if self._error is not None:
            raise self._error
        return self

    def _main(self) -> None:
        loop = asyncio.new_event_loop()
        self._loop = loop
        try:
            loop.run_until_complete(self._serve())
        except BaseException as exc:  # reported by start(), in the caller's thread
            self._error = exc
            self._ready.set()
        finally:
            loop.close()

    async def _serve(self) -> None:
        self._stopped = asyncio.Event()
        runner = web.AppRunner(self._make_app(), access_log=None, handle_signals=False)
        await runner.setup()
        await web.TCPSite(runner, self.host, self.port).start()
        self._ready.set()
        await self._stopped.wait()
        await runner.cleanup()

    def stop(self) -> None:
        if self._loop is not None and self._stopped is not None:
            try:
                self._loop.call_soon_threadsafe(self._stopped.set)
            except RuntimeError:  # the loop already ended
                pass
        if self._thread is not None:
            self._thread.join(timeout=5.0)


def security_headers(csp: str):
    """aiohttp middleware adding the pages' security headers (CSP, no sniffing, no referrer)."""

    @web.middleware
    async def headers(request: web.Request, handler):
        resp = await handler(request)
        resp.headers.setdefault("Content-Security-Policy", csp)
        resp.headers.setdefault("X-Content-Type-Options", "nosniff")
        resp.headers.setdefault("Referrer-Policy", "no-referrer")
        return resp

    return headers


class LocalPage:
    """A small local page: the console's access policy for one role, the security headers, an
    index and a fixed set of static files, served by an :class:`AppThread`.

    Subclasses set ``role``, ``csp``, ``static_dir``, ``index_file`` and ``static_files`` and
    add their own routes in :meth:`add_routes`.
    """

    role = "operator"
    csp = "default-src 'self'"
    static_dir: Path
    index_file = "index.html"
    static_files: tuple[str, ...] = ()

    def __init__(
        self,
        *,
        host: str = "127.0.0.1",
        port: int = 0,
        policy: AccessPolicy | None = None,
        name: str = "web",
    ) -> None:
        self.host, self.port = host, port or free_tcp_port()
        self.policy = policy or new_policy(host, self.port, roles=(self.role,))
        self._app = AppThread(self.make_app, self.host, self.port, name=name)

    @property
    def url(self) -> str:
        return f"{self.policy.scheme}://{self.host}:{self.port}/"

    def token_url(self) -> str:
        return token_url(self.policy, self.url, self.role)

    async def index(self, request: web.Request) -> web.Response:
        return web.FileResponse(self.static_dir / self.index_file)

    async def static(self, request: web.Request) -> web.StreamResponse:
        name = request.match_info["name"]
        if name not in self.static_files:
            raise web.HTTPNotFound()
        return web.FileResponse(self.static_dir / name)

    def add_routes(self, app: web.Application) -> None:
        """The page's own routes (besides ``/`` and ``/static/{name}``)."""

    def make_app(self) -> web.Application:
        app = web.Application(
            middlewares=[security_headers(self.csp), access_middleware(self.policy)]
        )
        app.router.add_get("/", self.index)
        app.router.add_get("/static/{name}", self.static)
        self.add_routes(app)
        return app

    def start(self, timeout: float = 10.0):
        self._app.start(timeout)
        return self

    def stop(self) -> None:
        self._app.stop()
