"""Who may use the web console: tokens, Host allow-list, websocket Origin, TLS, the token file.

Real aiohttp servers of real wizards on a real router; requests made with http.client (which
sends exactly the Host header it is given) and aiohttp's websocket client.
"""

from __future__ import annotations

import asyncio
import http.client
import json
import logging
import shutil
import ssl
import stat
import subprocess
from concurrent.futures import ThreadPoolExecutor
from types import MappingProxyType

import pytest

from services.runtime import wait_until
from services.wizard.web import auth

ROUTES = [
    "/",
    "/ws",
    "/api/snapshot",
    "/static/app.js",
    "/static/style.css",
    "/favicon.ico",
    "/no-such-page",
    "//evil.example/x",
]


@pytest.fixture(scope="module")
def cert(tmp_path_factory):
    """A self-signed serverAuth certificate for 127.0.0.1 / localhost (openssl)."""
    if shutil.which("openssl") is None:
        pytest.skip("openssl is not installed")
    d = tmp_path_factory.mktemp("tls")
    subprocess.run(
        [
            "openssl",
            "req",
            "-x509",
            "-newkey",
            "ec",
            "-pkeyopt",
            "ec_paramgen_curve:P-256",
            "-nodes",
            "-keyout",
            str(d / "console.key"),
            "-out",
            str(d / "console.pem"),
            "-days",
            "2",
            "-subj",
            "/CN=127.0.0.1",
            "-addext",
            "subjectAltName=IP:127.0.0.1,DNS:localhost",
            "-addext",
            "extendedKeyUsage=serverAuth",
        ],
        check=True,
        capture_output=True,
    )
    return d / "console.pem", d / "console.key"


def _request(wiz, path="/", *, host=None, headers=None, method="GET", tls_ca=None):
    """(status, headers, body) of one request; Host is ``127.0.0.1:port`` unless given."""
    port = wiz.web.port
    if tls_ca is not None:
        conn = http.client.HTTPSConnection(
            "127.0.0.1", port, timeout=5, context=ssl.create_default_context(cafile=str(tls_ca))
        )
    else:
        conn = http.client.HTTPConnection("127.0.0.1", port, timeout=5)
    try:
        h = {"Host": host if host is not None else f"127.0.0.1:{port}", **(headers or {})}
        conn.request(method, path, headers=h)
        resp = conn.getresponse()
        return resp.status, resp.headers, resp.read()
    finally:
        conn.close()


def _bearer(wiz, role="operator"):
    return {"Authorization": f"Bearer {wiz.web.policy.token_for(role)}"}


def _run(coro):
    with ThreadPoolExecutor(1) as pool:
        return pool.submit(asyncio.run, coro).result(20)


#: What the hub pushes to every page as it happens (services/wizard/web/app.py), never a reply.
PUSHED = {"level", "action", "state", "alive", "input", "checklist", "link", "transcript"}


async def _ws(url, headers, send=None, ssl_ctx=None):
    """Open the console's websocket: the HTTP status when refused, else the snapshot and the
    reply to each command sent (pushed events that arrive in between are passed over)."""
    import aiohttp

    async with aiohttp.ClientSession() as s:
        try:
            async with s.ws_connect(url, headers=headers, ssl=ssl_ctx or True) as ws:
                got = [await ws.receive_json(timeout=5)]
                for cmd in send or []:
                    await ws.send_json(cmd)
                    reply = await ws.receive_json(timeout=5)
                    while reply.get("type") in PUSHED:
                        reply = await ws.receive_json(timeout=5)
                    got.append(reply)
                return got
        except aiohttp.WSServerHandshakeError as exc:
            return exc.status


def test_every_route_needs_a_token(router, web_wizard):
    wiz = web_wizard()
    for path in ROUTES:
        for method in ("GET", "HEAD", "POST"):
            status, headers, body = _request(wiz, path, method=method)
            assert status == 401, (method, path, status)
            assert "Location" not in headers and "Set-Cookie" not in headers
        assert b"login" not in body.lower()
    bad = [
        {"Authorization": "Bearer wrong"},
        {"Authorization": "Basic b3A6cHc="},
        {"Cookie": "accessibot_token=wrong"},
        {"Authorization": "Bearer " + "x" * 5000},
    ]
    for headers in bad:
        assert _request(wiz, "/api/snapshot", headers=headers)[0] == 401, headers
    assert _request(wiz, "/api/snapshot?token=wrong")[0] == 401
    # the same token works by every way it can come
    token = wiz.web.policy.token_for("operator")
    for headers in (_bearer(wiz), {"Cookie": f"accessibot_token={token}"}):
        status, _, body = _request(wiz, "/api/snapshot", headers=headers)
        assert status == 200 and json.loads(body)["role"] == "operator"
    status, headers, _ = _request(wiz, f"/?token={token}")
    assert status == 302 and headers["Location"] == "/"  # the token leaves the address bar
    cookie = headers["Set-Cookie"]
    assert f"accessibot_token={token}" in cookie and "HttpOnly" in cookie
    assert "SameSite=Strict" in cookie and "Secure" not in cookie  # plain HTTP on loopback
    # the redirect stays on this console (a path like //host would leave it)
    status, headers, _ = _request(wiz, f"//evil.example/x?token={token}&a=1")
    assert status == 302 and headers["Location"] == "/evil.example/x?a=1"
    for path in ("/\\evil.example", "/%2F/evil.example", "///\\/evil.example"):
        status, headers, _ = _request(wiz, f"{path}?token={token}")
        assert status == 302 and not headers["Location"].startswith(("//", "/\\")), path
    assert wiz.health.snapshot().counters.get("console_refused_token", 0) >= 24


def test_host_allow_list_and_dns_rebinding(router, web_wizard):
    wiz = web_wizard(allowed_hosts=["robot-laptop.lan"])
    port = wiz.web.port
    token = wiz.web.policy.token_for("operator")
    # a page on attacker.example rebound to 127.0.0.1 sends Host: attacker.example; even
    # holding a token it gets nothing, and the Host check comes before the token check
    for host in (
        "attacker.example",
        f"attacker.example:{port}",
        "",
        f"127.0.0.1:{port + 1}",
        f"127.0.0.1.attacker.example:{port}",
        f"robot-laptop.lan.evil:{port}",
    ):
        for headers in ({}, _bearer(wiz)):
            status, _, _ = _request(wiz, "/api/snapshot", host=host, headers=headers)
            assert status == 421, (host, headers, status)
    assert _request(wiz, f"/?token={token}", host="attacker.example")[0] == 421
    for host in (f"127.0.0.1:{port}", f"localhost:{port}", "LOCALHOST", f"robot-laptop.lan:{port}"):
        assert _request(wiz, "/api/snapshot", host=host, headers=_bearer(wiz))[0] == 200, host
    assert wiz.health.snapshot().counters.get("console_refused_host", 0) >= 13


def test_websocket_needs_an_allowed_origin(router, web_wizard):
    wiz = web_wizard()
    url = wiz.url + "ws"
    origin = wiz.url.rstrip("/")
    port = wiz.web.port
    assert _run(_ws(url, {})) == 401
    assert _run(_ws(url, _bearer(wiz))) == 403  # no Origin: refused, not waved through
    for bad in (
        "http://evil.example",
        f"http://evil.example:{port}",
        "null",
        f"https://127.0.0.1:{port}",
        f"http://127.0.0.1:{port + 1}",
        f"http://127.0.0.1:{port}.evil.example",
    ):
        assert _run(_ws(url, {**_bearer(wiz), "Origin": bad})) == 403, bad
    # a rebound name that copies its Host into the Origin: the Host check refuses it first
    assert (
        _run(
            _ws(
                url,
                {**_bearer(wiz), "Origin": "http://attacker.example", "Host": "attacker.example"},
            )
        )
        == 421
    )
    got = _run(_ws(url, {**_bearer(wiz), "Origin": origin}))
    assert got[0]["type"] == "snapshot" and got[0]["role"] == "operator"
    got = _run(
        _ws(
            url, {**_bearer(wiz), "Origin": f"http://localhost:{port}", "Host": f"localhost:{port}"}
        )
    )
    assert got[0]["type"] == "snapshot"


def test_observer_sees_and_cannot_send(behaviour, probe, web_wizard):
    wiz = web_wizard()
    assert wait_until(wiz.hub.behaviour_alive, 10)
    headers = {**_bearer(wiz, "observer"), "Origin": wiz.url.rstrip("/")}
    cmds = [
        {"type": "speech", "id": "obs-1", "transcript": "hello"},
        {"type": "operator", "id": "obs-2", "action": "emergency_stop"},
        {"type": "operator", "id": "obs-3", "action": "hold"},
        {"type": "resend", "target": "x"},
        {"type": "plan", "index": 1},
        {"type": "listen", "on": True},
    ]
    got = _run(_ws(wiz.url + "ws", headers, send=cmds))
    assert got[0]["type"] == "snapshot" and got[0]["role"] == "observer"
    for reply in got[1:6]:
        assert reply["type"] == "error" and "read-only" in reply["message"], reply
    assert got[6] == {"type": "listen", "on": True}  # listening is watching
    assert probe.speech == [] and probe.operator == [] and wiz.hub.tracker.records() == []
    assert wiz.health.snapshot().counters["console_refused_role"] == 5
    status, _, body = _request(wiz, "/api/snapshot", headers=_bearer(wiz, "observer"))
    assert status == 200 and json.loads(body)["role"] == "observer"
    assert wiz.web.policy.token_for("observer") != wiz.web.policy.token_for("operator")


def test_token_file_and_no_token_in_logs(router, make_wizard, tmp_path, caplog, capfd):
    caplog.set_level(logging.DEBUG)
    path = tmp_path / "state" / "wizard" / "robot1-console.tokens"
    wiz = make_wizard(http=True, http_port=0, token_file=path)  # 0: any free port
    assert wiz.web.port > 0
    policy = wiz.web.policy
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert stat.S_IMODE(path.parent.stat().st_mode) == 0o700
    lines = dict(line.split(" ", 1) for line in path.read_text().splitlines())
    assert set(lines) == {"operator", "observer"}
    for role, rest in lines.items():
        token, url = rest.split(" ")
        assert policy.role_of(token) == role and url == auth.token_url(policy, wiz.web.url, role)
    # the file's URL is the way in; a wrong one is refused and logged, without the token
    assert _request(wiz, "/" + lines["operator"].split(" ")[1].split("/", 3)[3])[0] == 302
    good = policy.token_for("operator")
    wrong = good[:-1] + ("y" if good.endswith("x") else "x")  # one in 64 tokens ends in "x"
    assert _request(wiz, "/?token=" + wrong)[0] == 401
    assert _request(
        wiz,
        "/ws?token=" + policy.token_for("observer"),
        headers={"Upgrade": "websocket", "Connection": "Upgrade"},
    )[0] in (400, 403)
    assert _request(wiz, "/", host="attacker.example", headers=_bearer(wiz))[0] == 421
    wiz.thread.stop()
    assert not path.exists()  # its tokens died with the process
    out = capfd.readouterr()
    text = caplog.text + out.out + out.err
    assert "no valid access token" in caplog.text and "attacker.example" in caplog.text
    assert str(path) in caplog.text  # where the tokens are is logged, the tokens are not
    for token in policy.tokens:
        assert token not in text
    assert token[:12] not in text and "token=" not in text
    # a fresh start: fresh tokens
    again = make_wizard(http=True, http_port=0, token_file=path)
    assert not set(again.web.policy.tokens) & set(policy.tokens)


def test_tls_console_marks_the_cookie_secure(router, web_wizard, cert):
    pem, key = cert
    wiz = web_wizard(tls_cert=pem, tls_key=key)
    assert wiz.url.startswith("https://127.0.0.1:")
    token = wiz.web.policy.token_for("operator")
    status, headers, _ = _request(wiz, f"/?token={token}", tls_ca=pem)
    assert status == 302 and "Secure" in headers["Set-Cookie"]
    assert "HttpOnly" in headers["Set-Cookie"]
    assert _request(wiz, "/api/snapshot", tls_ca=pem)[0] == 401
    assert _request(wiz, "/", host="attacker.example", tls_ca=pem)[0] == 421
    with pytest.raises((ssl.SSLError, ConnectionError, http.client.HTTPException)):
        _request(wiz, "/")  # plain HTTP to the TLS port gets no page
    ctx = ssl.create_default_context(cafile=str(pem))
    origin = wiz.url.rstrip("/")
    got = _run(
        _ws(wiz.url.replace("https", "wss") + "ws", {**_bearer(wiz), "Origin": origin}, ssl_ctx=ctx)
    )
    assert got[0]["type"] == "snapshot"
    insecure = origin.replace("https", "http")
    assert (
        _run(
            _ws(
                wiz.url.replace("https", "wss") + "ws",
                {**_bearer(wiz), "Origin": insecure},
                ssl_ctx=ctx,
            )
        )
        == 403
    )


def test_tls_settings_errors(tmp_path, cert, capsys):
    from services.wizard.service import main

    pem, key = cert
    assert main(["--http-host", "0.0.0.0", "--tls-cert", str(pem)]) == 2
    assert "go together" in capsys.readouterr().err
    garbage = tmp_path / "garbage.pem"
    garbage.write_text("not a certificate\n")
    assert (
        main(["--tls-cert", str(garbage), "--tls-key", str(key), "--connect", "tcp/127.0.0.1:1"])
        == 2
    )
    err = capsys.readouterr().err
    assert "garbage.pem" in err and "do not load" in err and "Traceback" not in err
    assert main(["--allowed-hosts", "laptop.lan", "http://evil.example/"]) == 2
    err = capsys.readouterr().err
    assert "http://evil.example/" in err and "Traceback" not in err


def test_policy_units():
    p = auth.new_policy(
        "127.0.0.1",
        8088,
        roles=("operator", "observer"),
        extra_hosts=["Laptop.lan", "10.0.0.5:9000", "::1", "[fe80::1]:8088"],
    )
    assert {
        "127.0.0.1",
        "127.0.0.1:8088",
        "localhost:8088",
        "[::1]:8088",
        "laptop.lan",
        "laptop.lan:8088",
        "10.0.0.5:9000",
        "[fe80::1]:8088",
    } <= p.allowed_hosts
    assert "10.0.0.5:8088" not in p.allowed_hosts and "10.0.0.5" not in p.allowed_hosts
    assert isinstance(p.tokens, MappingProxyType) and len(set(p.tokens)) == 2
    assert all(len(t) >= 32 for t in p.tokens)
    assert not any(t in repr(p) for t in p.tokens)  # a logged policy leaks nothing
    assert p.role_of(p.token_for("observer")) == "observer" and p.role_of("") is None
    assert p.role_of(None) is None and p.role_of(p.token_for("operator") + "x") is None
    wild = auth.new_policy("0.0.0.0", 443, tls=True)
    assert wild.secure_cookie and wild.scheme == "https" and "localhost:443" in wild.allowed_hosts
    v6 = auth.new_policy("::1", 9000)
    assert "[::1]:9000" in v6.allowed_hosts
    for bad in ("http://x", "a/b", "x:port", "user@host", "[zz]:1", ""):
        with pytest.raises(ValueError):
            auth.new_policy("127.0.0.1", 8088, extra_hosts=[bad])
    for kwargs in ({"roles": ()}, {"roles": ("a", "a")}):
        with pytest.raises(ValueError):
            auth.new_policy("127.0.0.1", 8088, **kwargs)
    with pytest.raises(ValueError):
        auth.new_policy("127.0.0.1", 0)
    with pytest.raises(KeyError):
        p.token_for("admin")
    assert (
        auth.token_url(p, "http://127.0.0.1:8088/", "observer")
        == f"http://127.0.0.1:8088/?token={p.token_for('observer')}"
    )
