"""An aiohttp application served from its own event-loop thread (``start()`` returns once bound).

Shared by the project's small local pages (the coder's, the questionnaire's), which run beside a
command-line process rather than inside a bus service.
"""

from __future__ import annotations

import asyncio
import threading
from typing import Callable

from aiohttp import web


class AppThread:
    """Serve ``make_app()`` on ``host:port`` until :meth:`stop`."""

    def __init__(self, make_app: Callable[[], web.Application], host: str, port: int,
                 name: str = "web") -> None:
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
