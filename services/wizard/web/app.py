"""aiohttp app of the web console, run on its own event loop thread next to the bus threads.

HTTP serves the static page; one websocket per page carries JSON events from the hub to the page
(snapshot on connect, then level/action/state/alive/input/checklist events), JSON commands from
the page to the hub, and binary frames: ``0x01`` + JPEG preview, ``0x02`` + ``<IB`` (sample rate,
channels) + pcm_s16le audio.

Access (:mod:`.auth`): a fresh token per role at every start, a Host allow-list and, on the
websocket, an allowed Origin; TLS when an ``ssl_context`` is given. The role of the page's token
decides what it may do: an ``operator`` sends inputs, an ``observer`` sees everything and any
command of its page except ``listen`` is refused by the server.
"""

from __future__ import annotations

import asyncio
import json
import logging
import socket
import ssl
import struct
import threading
from pathlib import Path
from typing import Callable, Iterable

from aiohttp import WSMsgType, web

from ..counterbalance import plan
from ..hub import OperatorHub
from ..inputs import InputError
from .auth import AccessPolicy, access_middleware, check_ws_origin, new_policy, token_url

log = logging.getLogger(__name__)
STATIC_DIR = Path(__file__).with_name("static")
#: Roles of the console's tokens: who drives the robot, who only watches.
ROLES = ("operator", "observer")
#: Commands an observer's page may send (what it hears is its own business).
OBSERVER_COMMANDS = ("listen",)
PREVIEW, AUDIO = 1, 2
#: Largest command the page may send (a 2000-character text is well below it).
MAX_WS_MESSAGE = 64 * 1024
_CSP = (
    "default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' blob: data:; "
    "connect-src 'self'; media-src 'self' blob:; object-src 'none'; base-uri 'none'; "
    "frame-ancestors 'none'; form-action 'none'"
)


class _Client:
    def __init__(self, ws: web.WebSocketResponse, role: str) -> None:
        self.ws = ws
        self.role = role
        self.queue: asyncio.Queue = asyncio.Queue(maxsize=1024)
        self.listen = False


class WebConsole:
    """The web console of ``hub`` served on ``host:port`` (``start()`` returns once bound)."""

    def __init__(
        self,
        hub: OperatorHub,
        *,
        host: str = "127.0.0.1",
        port: int = 8088,
        extra_hosts: Iterable[str] = (),
        ssl_context: ssl.SSLContext | None = None,
        on_refused: Callable[[str], None] | None = None,
        static_dir: Path = STATIC_DIR,
    ) -> None:
        self.hub, self.host, self.port = hub, host, port
        self.extra_hosts = tuple(extra_hosts)
        self.ssl_context = ssl_context
        self.on_refused = on_refused
        self.static_dir = Path(static_dir)
        #: Tokens and allowed hosts; made by ``start()`` once the port is bound.
        self.policy: AccessPolicy | None = None
        self._sock: socket.socket | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._runner: web.AppRunner | None = None
        self._thread: threading.Thread | None = None
        self._clients: set[_Client] = set()
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self._stopped: asyncio.Event | None = None

    # --- public, any thread ----------------------------------------------------------------
    @property
    def url(self) -> str:
        """The console's address, without a token (safe to log)."""
        host = self.host if self.host not in ("", "0.0.0.0", "::") else "127.0.0.1"
        host = f"[{host}]" if ":" in host else host
        return f"{'https' if self.ssl_context else 'http'}://{host}:{self.port}/"

    def token_url(self, role: str = "operator") -> str:
        """The URL that lets ``role`` in (never log it)."""
        return token_url(self.policy, self.url, role)

    @property
    def client_count(self) -> int:
        return len(self._clients)

    @property
    def listening(self) -> bool:
        return any(c.listen for c in list(self._clients))

    def start(self, timeout: float = 10.0) -> "WebConsole":
        """Bind (OSError when the address is taken), make the tokens, serve on a thread."""
        self._sock = self._bind()
        self.port = self._sock.getsockname()[1]
        self.policy = new_policy(
            self.host,
            self.port,
            roles=ROLES,
            extra_hosts=self.extra_hosts,
            tls=self.ssl_context is not None,
        )
        self._thread = threading.Thread(target=self._main, name="wizard:web", daemon=True)
        self._thread.start()
        if not self._ready.wait(timeout):
            raise TimeoutError("web console did not start")
        if self._error is not None:
            raise self._error
        self.hub.add_listener(self.broadcast_event)
        return self

    def stop(self) -> None:
        self.hub.remove_listener(self.broadcast_event)
        if self._loop is not None and self._stopped is not None:
            try:
                self._loop.call_soon_threadsafe(self._stopped.set)
            except RuntimeError:  # loop already gone (the server failed or stopped)
                pass
        if self._thread is not None:
            self._thread.join(timeout=5.0)

    def broadcast_event(self, event: dict) -> None:
        """Send a hub event (JSON-ready dict) to every page."""
        self._post(json.dumps(event, separators=(",", ":")), audio=False)

    def broadcast_preview(self, jpeg: bytes) -> None:
        self._post(bytes([PREVIEW]) + jpeg, audio=False)

    def broadcast_audio(self, pcm: bytes, sample_rate: int, channels: int) -> None:
        self._post(bytes([AUDIO]) + struct.pack("<IB", sample_rate, channels) + pcm, audio=True)

    # --- loop thread -------------------------------------------------------------------------
    def _post(self, payload: str | bytes, *, audio: bool) -> None:
        loop = self._loop
        if loop is None or not self._clients:
            return
        try:
            loop.call_soon_threadsafe(self._fanout, payload, audio)
        except RuntimeError:  # loop closed during shutdown
            pass

    def _fanout(self, payload: str | bytes, audio: bool) -> None:
        for client in list(self._clients):
            if audio and not client.listen:
                continue
            q = client.queue
            if isinstance(payload, bytes) and q.qsize() > (256 if audio else 4):
                continue  # media is latest-first: a slow page skips frames, never lags
            try:
                q.put_nowait(payload)
            except asyncio.QueueFull:
                # events must not be lost silently: drop the page, it reconnects and resyncs
                asyncio.ensure_future(client.ws.close(message=b"too slow"))

    def _main(self) -> None:
        loop = asyncio.new_event_loop()
        asyncio.set_event_loop(loop)
        self._loop = loop
        try:
            loop.run_until_complete(self._serve())
        except BaseException as exc:
            self._error = exc
            self._ready.set()
        finally:
            loop.close()
            if self._sock is not None:  # the server closes it on a clean stop; not on a failure
                self._sock.close()

    def _bind(self) -> socket.socket:
        # bound here, before the tokens are made, so that port 0 gives the policy a real port
        family, _, _, _, addr = socket.getaddrinfo(
            self.host or None, self.port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE
        )[0]
        sock = socket.socket(family, socket.SOCK_STREAM)
        try:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            sock.bind(addr)
            sock.listen(128)
            sock.setblocking(False)
        except OSError:
            sock.close()
            raise
        return sock

    async def _serve(self) -> None:
        self._stopped = asyncio.Event()
        app = self.make_app()
        # no access log: it would write every ?token= query into the log
        self._runner = web.AppRunner(app, access_log=None, handle_signals=False)
        await self._runner.setup()
        site = web.SockSite(self._runner, self._sock, ssl_context=self.ssl_context)
        await site.start()
        self._ready.set()
        await self._stopped.wait()
        for client in list(self._clients):
            await client.ws.close()
        await self._runner.cleanup()

    # --- app ---------------------------------------------------------------------------------
    def make_app(self) -> web.Application:
        app = web.Application(
            middlewares=[self._headers, access_middleware(self.policy, on_refused=self.on_refused)],
            client_max_size=MAX_WS_MESSAGE,
        )
        app.router.add_get("/", self._index)
        app.router.add_get("/ws", self._websocket)
        app.router.add_get("/api/snapshot", self._snapshot)
        app.router.add_get("/favicon.ico", self._no_content)
        app.router.add_static("/static", self.static_dir, show_index=False)
        return app

    @web.middleware
    async def _headers(self, request: web.Request, handler):
        try:
            resp = await handler(request)
        except web.HTTPException as exc:
            self._secure(exc)
            raise
        return self._secure(resp)

    @staticmethod
    def _secure(resp: web.StreamResponse) -> web.StreamResponse:
        if resp.prepared:  # websocket: headers already sent
            return resp
        resp.headers.setdefault("Content-Security-Policy", _CSP)
        resp.headers.setdefault("X-Content-Type-Options", "nosniff")
        resp.headers.setdefault("Referrer-Policy", "no-referrer")
        resp.headers.setdefault("X-Frame-Options", "DENY")
        resp.headers.setdefault("Cache-Control", "no-store")
        return resp

    async def _no_content(self, request: web.Request) -> web.Response:
        return web.Response(status=204)

    async def _index(self, request: web.Request) -> web.StreamResponse:
        return web.FileResponse(self.static_dir / "index.html")

    async def _snapshot(self, request: web.Request) -> web.Response:
        snap = await asyncio.get_running_loop().run_in_executor(None, self.hub.snapshot)
        snap["role"] = request["role"]
        return web.json_response(snap)

    async def _websocket(self, request: web.Request) -> web.StreamResponse:
        check_ws_origin(request, self.policy)
        ws = web.WebSocketResponse(heartbeat=10.0, max_msg_size=MAX_WS_MESSAGE)
        await ws.prepare(request)
        client = _Client(ws, request["role"])
        loop = asyncio.get_running_loop()
        # register first, so no event falls between the snapshot and the live stream
        self._clients.add(client)
        try:
            snap = await loop.run_in_executor(None, self.hub.snapshot)
            snap["role"] = client.role
            await ws.send_str(json.dumps(snap, separators=(",", ":")))
        except BaseException:
            self._clients.discard(client)
            raise
        sender = asyncio.ensure_future(self._sender(client))
        try:
            async for msg in ws:
                if msg.type == WSMsgType.TEXT:
                    reply = await self._command(client, msg.data)
                    if reply is not None:
                        await client.queue.put(json.dumps(reply, separators=(",", ":")))
                elif msg.type == WSMsgType.ERROR:
                    break
        finally:
            self._clients.discard(client)
            sender.cancel()
        return ws

    async def _sender(self, client: _Client) -> None:
        try:
            while True:
                payload = await client.queue.get()
                if isinstance(payload, bytes):
                    await client.ws.send_bytes(payload)
                else:
                    await client.ws.send_str(payload)
        except (ConnectionError, RuntimeError, asyncio.CancelledError):
            pass

    async def _command(self, client: _Client, text: str) -> dict | None:
        """Run one command of a page; the reply for that page only (errors, plans)."""
        try:
            cmd = json.loads(text)
            if not isinstance(cmd, dict):
                raise InputError("command must be a JSON object")
        except (ValueError, InputError) as exc:
            return {"type": "error", "ref": None, "message": f"bad command: {exc}"[:200]}
        kind, ref = cmd.get("type"), cmd.get("id")
        if client.role != "operator" and kind not in OBSERVER_COMMANDS:
            if self.on_refused is not None:
                self.on_refused("role")
            return {
                "type": "error",
                "ref": ref if isinstance(ref, str) else None,
                "message": f"refused: this page is {client.role}, read-only",
            }
        if kind == "listen":
            client.listen = bool(cmd.get("on"))
            return {"type": "listen", "on": client.listen}
        loop = asyncio.get_running_loop()
        try:
            if kind == "plan":
                p = plan(int(cmd.get("index", -1)), int(cmd.get("session", 1)))
                return {
                    "type": "plan",
                    "behaviour_type": p.behaviour_type,
                    "scenario_order": list(p.scenario_order),
                    "session": p.session,
                }
            fn = self._dispatch(kind, cmd)
            await loop.run_in_executor(None, fn)
        except (InputError, ValueError, TypeError) as exc:
            return {"type": "error", "ref": ref, "message": str(exc).splitlines()[0][:300]}
        return None

    def _dispatch(self, kind: str, cmd: dict):
        hub = self.hub
        ref = cmd.get("id")
        if ref is not None and not isinstance(ref, str):
            raise InputError("id must be a string")
        if kind == "speech":
            return lambda: hub.speech(cmd.get("transcript"), cmd.get("category"), input_id=ref)
        if kind == "operator":
            fields = {
                k: cmd[k]
                for k in (
                    "text",
                    "participant_id",
                    "participant_name",
                    "behaviour_type",
                    "scenario_order",
                )
                if k in cmd
            }
            action = str(cmd.get("action", ""))
            return lambda: hub.operator(action, input_id=ref, **fields)
        if kind == "undo":
            return lambda: hub.operator("undo", input_id=ref)
        if kind == "resend":
            return lambda: hub.resend(str(cmd.get("target", "")))
        if kind == "voice_test":
            return hub.voice_test_start
        raise InputError(f"unknown command type {str(kind)[:40]!r}")
