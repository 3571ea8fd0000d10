"""Who may use a web console: per-start tokens with roles, a Host allow-list, websocket Origin.

Threats this answers (any process on the machine, a web page in the operator's browser, a page
that rebinds its own DNS name to 127.0.0.1): every request must carry a token made at start and
handed over out of band (a tokenised URL opened locally, or a file only the user can read); the
Host header must be one of the console's own names, so a rebound name gets 421 before any token
is looked at; a websocket must come from one of those origins (a missing Origin is refused too).

A token arrives as ``?token=`` (once: the server answers with an HttpOnly, SameSite=Strict cookie,
Secure under TLS, and redirects to the same path without it, so the token leaves the address bar
and history), as ``Authorization: Bearer``, or as the cookie. Tokens, queries and cookies are never
logged. Without a valid token every route answers 401 with a one-line text: no redirect, no login
page. The role of the token (``"operator"``, ``"observer"``, ...) is put into ``request["role"]``;
what a role may do is the handler's business.

No zenoh here, and nothing console-specific: any aiohttp app of the project can use it.
"""

from __future__ import annotations

import hmac
import ipaddress
import logging
import os
import secrets
import socket
import threading
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Callable, Iterable, Mapping
from urllib.parse import urlencode, urlsplit

from aiohttp import hdrs, web

log = logging.getLogger(__name__)
#: Longest token accepted for comparison (ours are 32 characters).
MAX_TOKEN_LEN = 200
#: Host values that name this machine's loopback (always allowed: the operator's own browser).
LOOPBACK_NAMES = ("localhost", "127.0.0.1", "[::1]")
_WILDCARD = ("", "0.0.0.0", "::", "[::]")


@dataclass(frozen=True)
class AccessPolicy:
    """Tokens and their roles, the Host values accepted, and how the cookie is set.

    ``tokens`` maps token -> role and is left out of ``repr`` so a logged policy leaks nothing.
    ``allowed_hosts`` holds lower-case Host header values, both ``host`` and ``host:port``.
    ``secure_cookie`` is True when the console is served over TLS (cookie ``Secure``; websocket
    origins must then be ``https://``).
    """

    tokens: Mapping[str, str] = field(repr=False)
    allowed_hosts: frozenset[str]
    secure_cookie: bool = False
    cookie_name: str = "accessibot_token"

    def role_of(self, token: str | None) -> str | None:
        """The role of ``token``, None when it is not one of ours (constant-time per token)."""
        if not token or len(token) > MAX_TOKEN_LEN:
            return None
        given = token.encode()
        role = None
        for known, r in self.tokens.items():
            if hmac.compare_digest(given, known.encode()):
                role = r
        return role

    def token_for(self, role: str) -> str:
        """The token of ``role``; KeyError when the policy has none."""
        for token, r in self.tokens.items():
            if r == role:
                return token
        raise KeyError(f"no token for role {role!r} (roles: {sorted(set(self.tokens.values()))})")

    @property
    def roles(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(self.tokens.values()))

    @property
    def scheme(self) -> str:
        return "https" if self.secure_cookie else "http"


def _host_names(host: str) -> set[str]:
    """Host header names of a console bound to ``host`` (IPv6 literals bracketed)."""
    h = host.strip().lower()
    names = set(LOOPBACK_NAMES)
    if h in _WILDCARD:
        # bound to every interface: the machine's own names; addresses come in extra_hosts
        names.update(n.lower() for n in (socket.gethostname(), socket.getfqdn()) if n)
        return names
    try:
        ip = ipaddress.ip_address(h.strip("[]"))
    except ValueError:
        names.add(h)
    else:
        names.add(f"[{ip}]" if ip.version == 6 else str(ip))
    return names


def _split_extra(extra: str) -> tuple[str, bool]:
    """``(host value, has its own port)`` of one extra host; ValueError when it is not one."""
    e = str(extra).strip().lower()
    bad = ValueError(f"extra host {extra!r} must be a host name or address, optionally :port")
    if not e or any(c in e for c in "/@?# "):
        raise bad
    if e.startswith("["):
        addr, _, rest = e[1:].partition("]")
        port = rest[1:] if rest.startswith(":") else None
        if rest and not (port and port.isdigit()):
            raise bad
        try:
            ipaddress.IPv6Address(addr)
        except ValueError:
            raise bad from None
        return e, port is not None
    if e.count(":") >= 2:  # a bare IPv6 address
        try:
            return f"[{ipaddress.IPv6Address(e)}]", False
        except ValueError:
            raise bad from None
    name, sep, port = e.partition(":")
    if not name or (sep and not port.isdigit()):
        raise bad
    return e, bool(sep)


def new_policy(
    host: str,
    port: int,
    *,
    roles: Iterable[str] = ("operator",),
    extra_hosts: Iterable[str] = (),
    tls: bool = False,
) -> AccessPolicy:
    """A fresh policy for a console bound to ``host:port``: one random token per role.

    The allow-list holds the loopback names, ``host`` itself (or, for a wildcard bind, the
    machine's host name and FQDN) and ``extra_hosts`` (names or addresses the operator's browser
    uses, ``name`` or ``name:port``), each bare and with ``:port``. ValueError for a bad port,
    a repeated or empty role, or an extra host with a path or scheme.
    """
    if not 0 < int(port) < 65536:
        raise ValueError(f"port must be 1-65535 (the bound port), got {port}")
    roles = tuple(roles)
    if not roles or len(set(roles)) != len(roles) or not all(roles):
        raise ValueError(f"roles must be distinct non-empty names, got {roles}")
    names = _host_names(host)
    hosts: set[str] = set()
    for extra in extra_hosts:
        name, with_port = _split_extra(extra)
        (hosts.add if with_port else names.add)(name)
    for n in names:
        hosts.update((n, f"{n}:{port}"))
    tokens = {secrets.token_urlsafe(24): role for role in roles}
    return AccessPolicy(
        tokens=MappingProxyType(tokens), allowed_hosts=frozenset(hosts), secure_cookie=bool(tls)
    )


class _BurstLog:
    """Log the first refusal of a kind, then at most one summary line per ``window_s``."""

    def __init__(self, window_s: float = 10.0) -> None:
        self.window_s = window_s
        self._lock = threading.Lock()
        self._state: dict[str, tuple[float, int]] = {}

    def __call__(self, kind: str, text: str) -> None:
        now = time.monotonic()
        with self._lock:
            last, quiet = self._state.get(kind, (-1e9, 0))
            if now - last < self.window_s:
                self._state[kind] = (last, quiet + 1)
                return
            self._state[kind] = (now, 0)
        more = f" ({quiet} more refused since the last line)" if quiet else ""
        log.warning("%s%s", text, more)


_ws_burst = _BurstLog()


def _supplied_token(request: web.Request, policy: AccessPolicy) -> str | None:
    token = request.query.get("token")
    if token is None:
        auth = request.headers.get(hdrs.AUTHORIZATION, "")
        if auth[:7].lower() == "bearer ":
            token = auth[7:].strip()
    if token is None:
        token = request.cookies.get(policy.cookie_name)
    return token


def _clean_location(request: web.Request) -> str:
    """Same path and query without ``token``; always a local path.

    Browsers read ``//host`` and ``/\\host`` as another site, so leading slashes and
    backslashes go; the path stays percent-encoded as it came.
    """
    path = "/" + request.rel_url.raw_path.lstrip("/\\")
    rest = [(k, v) for k, v in request.query.items() if k != "token"]
    return path + (f"?{urlencode(rest)}" if rest else "")


def _shown(value: str) -> str:
    """A header value an attacker chose, safe to put in one log line."""
    return repr(value[:80])


def access_middleware(policy: AccessPolicy, *, on_refused: Callable[[str], None] | None = None):
    """aiohttp middleware: Host allow-list (421), token (401), then ``request["role"]``.

    ``on_refused(kind)`` is called for every refusal (``"host"`` or ``"token"``), e.g. to count
    it in the service's health. Refusals are logged once per burst, without any token.
    """
    burst = _BurstLog()

    def refused(kind: str, text: str) -> None:
        burst(kind, text)
        if on_refused is not None:
            on_refused(kind)

    @web.middleware
    async def check_access(request: web.Request, handler):
        host = request.headers.get(hdrs.HOST, "").strip().lower()
        if host not in policy.allowed_hosts:
            refused(
                "host",
                f"refused {request.method} {request.path[:80]!r} from "
                f"{request.remote}: Host {_shown(host)} is not one of this console's "
                "names (add it to the allowed hosts if it is)",
            )
            return web.Response(
                status=421, text="accessibot: this console does not answer to that host name\n"
            )
        role = policy.role_of(_supplied_token(request, policy))
        if role is None:
            refused(
                "token",
                f"refused {request.method} {request.path[:80]!r} from "
                f"{request.remote}: no valid access token",
            )
            return web.Response(
                status=401,
                text="accessibot: access token required: open the "
                "console's URL from its token file\n",
            )
        with warnings.catch_warnings():
            # a plain "role" key on purpose: every handler reads it without importing a key
            warnings.simplefilter("ignore", web.NotAppKeyWarning)
            request["role"] = role
        if (
            "token" in request.query
            and request.method == "GET"
            and request.headers.get(hdrs.UPGRADE, "").lower() != "websocket"
        ):
            # keep the token out of the address bar, history and Referer: cookie + clean URL
            found = web.HTTPFound(_clean_location(request))
            set_cookie(found, policy, request.query["token"])
            raise found
        return await handler(request)

    return check_access


def set_cookie(resp: web.StreamResponse, policy: AccessPolicy, token: str) -> None:
    """Put ``token`` into the policy's cookie on ``resp`` (HttpOnly, SameSite=Strict)."""
    resp.set_cookie(
        policy.cookie_name,
        token,
        httponly=True,
        samesite="Strict",
        path="/",
        secure=policy.secure_cookie or None,
    )


def check_ws_origin(request: web.Request, policy: AccessPolicy) -> None:
    """Refuse (HTTPForbidden) a websocket whose Origin is missing or not this console's."""
    origin = request.headers.get(hdrs.ORIGIN)
    reason = None
    if not origin:
        reason = "no Origin header"
    else:
        parts = urlsplit(origin.strip().lower())
        if (
            parts.scheme != policy.scheme
            or parts.netloc not in policy.allowed_hosts
            or parts.path not in ("", "/")
        ):
            reason = f"Origin {_shown(origin)} is not this console"
    if reason is not None:
        _ws_burst("origin", f"refused websocket from {request.remote}: {reason}")
        raise web.HTTPForbidden(text=f"accessibot: websocket refused: {reason}\n")


def token_url(policy: AccessPolicy, base_url: str, role: str = "operator") -> str:
    """``base_url`` with the token of ``role`` (``http://host:port/?token=...``)."""
    sep = "&" if "?" in base_url else "?"
    return f"{base_url}{sep}{urlencode({'token': policy.token_for(role)})}"


def write_token_file(policy: AccessPolicy, path: Path, *, base_url: str | None = None) -> Path:
    """Write one line per role, ``ROLE TOKEN [URL]``, to ``path`` with mode 0600.

    The folder is made (mode 0700) if missing; the file is written beside and renamed into place,
    so a reader never sees half a file and no moment exists where it is readable by others.
    With ``base_url`` each line ends with the tokenised URL of that role.
    """
    path = Path(path)
    path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
    lines = []
    for role in policy.roles:
        line = f"{role} {policy.token_for(role)}"
        if base_url is not None:
            line += f" {token_url(policy, base_url, role)}"
        lines.append(line + "\n")
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    try:
        os.fchmod(fd, 0o600)  # O_CREAT's mode is masked by umask; an old tmp keeps its own
        os.write(fd, "".join(lines).encode())
        os.fsync(fd)
    finally:
        os.close(fd)
    os.replace(tmp, path)
    return path
