"""Connection hygiene of `deskorg study serve`'s server (deskorg.web.serve): a real uvicorn on loopback.

Each test starts the study app under :func:`deskorg.web.serve.server_config` with short timeouts, attacks
it from 127.0.0.2 (one client) and checks the server from 127.0.0.1 (another).
"""

from __future__ import annotations

import asyncio
import socket
import threading
import time

import pytest

from tests.web.test_web_support import ADMIN, TOKEN

pytest.importorskip("fastapi")
import httpx  # noqa: E402
import uvicorn  # noqa: E402

from deskorg.web import create_app  # noqa: E402
from deskorg.web.serve import Limits, server_config  # noqa: E402

ATTACKER = "127.0.0.2"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Running:
    def __init__(self, app, limits: Limits):
        self.port = _free_port()
        self.server = uvicorn.Server(server_config(app, port=self.port, limits=limits, log_level="warning"))
        self.thread = threading.Thread(target=lambda: asyncio.run(self.server.serve()), daemon=True)
        self.url = f"http://127.0.0.1:{self.port}"

    def __enter__(self):
        self.thread.start()
        deadline = time.monotonic() + 20
        while not self.server.started:
            assert time.monotonic() < deadline, "server did not start"
            time.sleep(0.02)
        return self

    def __exit__(self, *exc):
        self.server.should_exit = True
        self.thread.join(10)


def _attacker_socket(port: int) -> socket.socket:
    s = socket.socket()
    s.bind((ATTACKER, 0))
    s.settimeout(10)
    s.connect(("127.0.0.1", port))
    return s


def _closed_within(s: socket.socket, seconds: float) -> tuple[bool, bytes]:
    """Whether the server closed ``s`` within ``seconds``, and what it sent before."""
    s.settimeout(0.2)
    got = b""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        try:
            chunk = s.recv(4096)
        except socket.timeout:
            continue
        except ConnectionResetError:
            return True, got
        if not chunk:
            return True, got
        got += chunk
    return False, got


def _healthz_seconds(url: str) -> float:
    t = time.monotonic()
    r = httpx.get(url + "/healthz", timeout=5)
    assert r.status_code == 200, r.text
    return time.monotonic() - t


@pytest.fixture
def app(tmp_path):
    return create_app(tmp_path / "s.sqlite", TOKEN, body_timeout=1.5)


def test_slowloris_heads_are_closed_in_time_and_healthz_answers_meanwhile(app):
    with Running(app, Limits(header_timeout=1.0, body_timeout=1.5, per_client=20)) as srv:
        socks = [_attacker_socket(srv.port) for _ in range(40)]  # 20 past the cap: refused at once
        for s in socks:
            try:
                s.sendall(b"GET /healthz HTTP/1.1\r\nHost: x\r\nX-Slow: ")  # a head that never ends
            except OSError:
                pass
        assert _healthz_seconds(srv.url) < 1.0
        t = time.monotonic()
        closed = [_closed_within(s, 4.0) for s in socks]
        assert all(c for c, _ in closed), "a half-sent request head was held open"
        assert time.monotonic() - t < 4.0
        assert sum(b"408" in got.split(b"\r\n", 1)[0] for _, got in closed) >= 20
        assert sum(b"429" in got.split(b"\r\n", 1)[0] for _, got in closed) >= 19
        for s in socks:
            s.close()
        assert _healthz_seconds(srv.url) < 1.0


def test_a_body_that_never_arrives_gets_408_and_a_refused_one_is_not_read(app):
    with Running(app, Limits(header_timeout=1.0, body_timeout=1.5)) as srv:
        # a researcher's form announcing 1000 bytes and sending 1: closed after the body deadline
        s = _attacker_socket(srv.port)
        s.sendall(b"POST /admin/studies HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer " + TOKEN.encode() +
                  b"\r\nContent-Type: application/x-www-form-urlencoded\r\nContent-Length: 1000\r\n\r\nn")
        t = time.monotonic()
        closed, got = _closed_within(s, 5.0)
        assert closed and got.startswith(b"HTTP/1.1 408") and 1.0 < time.monotonic() - t < 4.0
        s.close()
        # a wrong token with a 1,000,000-byte body announced and none sent: answered 401 and closed at once
        s = _attacker_socket(srv.port)
        s.sendall(b"POST /admin/studies HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer wrong\r\n"
                  b"Content-Type: application/x-www-form-urlencoded\r\nContent-Length: 1000000\r\n\r\n")
        closed, got = _closed_within(s, 1.0)
        assert closed and got.startswith(b"HTTP/1.1 401") and b"connection: close" in got.lower()
        s.close()
        assert _healthz_seconds(srv.url) < 1.0


def test_forged_forwarded_for_does_not_escape_the_rate_limit(app):
    with Running(app, Limits()) as srv:
        codes = [httpx.get(srv.url + "/admin/", headers={"Authorization": "Bearer wrong",
                                                          "X-Forwarded-For": f"10.0.{i // 250}.{i % 250 + 1}"},
                           timeout=5).status_code for i in range(60)]
        assert codes[:10] == [401] * 10 and set(codes[10:]) == {429}
        # the rate limit is per client: the right token from 127.0.0.1 is held back too, but not from elsewhere
        assert httpx.get(srv.url + "/admin/", headers=ADMIN, timeout=5).status_code == 429


def test_a_trusted_proxy_s_forwarded_address_is_believed(tmp_path):
    app = create_app(tmp_path / "s.sqlite", TOKEN)
    with Running(app, Limits(trusted_proxies=("127.0.0.1",))) as srv:
        codes = [httpx.get(srv.url + "/admin/", headers={"Authorization": "Bearer wrong",
                                                          "X-Forwarded-For": f"10.0.0.{i + 1}"},
                           timeout=5).status_code for i in range(30)]
        assert set(codes) == {401}  # thirty clients behind the proxy, one try each
        # one forwarded client past its limit is refused; the researcher behind the same proxy is not
        same = [httpx.get(srv.url + "/admin/", headers={"Authorization": "Bearer wrong", "X-Forwarded-For": "10.9.9.9"},
                          timeout=5).status_code for _ in range(11)]
        assert same[-1] == 429
        ok = httpx.get(srv.url + "/admin/", headers={**ADMIN, "X-Forwarded-For": "10.1.1.1"}, timeout=5)
        assert ok.status_code == 200


def test_serve_trusts_no_proxy_by_default():
    cfg = server_config(object(), limits=Limits())
    assert cfg.proxy_headers is False and cfg.forwarded_allow_ips == ""
    cfg = server_config(object(), limits=Limits(trusted_proxies=("10.0.0.5", "192.168.0.0/16")))
    assert cfg.proxy_headers is True and cfg.forwarded_allow_ips == "10.0.0.5,192.168.0.0/16"
    with pytest.raises(ValueError, match="trusted proxy 'localhost'"):
        Limits(trusted_proxies=("localhost",))


def test_connections_past_the_total_cap_are_answered_503_and_closed(app):
    with Running(app, Limits(header_timeout=5.0, per_client=100, max_connections=6)) as srv:
        socks = [_attacker_socket(srv.port) for _ in range(10)]
        closed = [_closed_within(s, 0.5) for s in socks]
        refused = [got for c, got in closed if c]
        assert len(refused) >= 4 and all(got.startswith(b"HTTP/1.1 503") for got in refused), closed
        for s in socks:
            s.close()
        time.sleep(0.3)
        assert _healthz_seconds(srv.url) < 1.0  # the slots are free again


def test_the_access_log_records_the_real_peer_not_a_forged_one(app):
    import logging

    class Keep(logging.Handler):
        def __init__(self):
            super().__init__()
            self.lines = []

        def emit(self, record):
            self.lines.append(record.getMessage())

    with Running(app, Limits()) as srv:
        keep = Keep()
        access = logging.getLogger("uvicorn.access")
        access.addHandler(keep)
        access.setLevel(logging.INFO)
        try:
            r = httpx.get(srv.url + "/healthz", headers={"X-Forwarded-For": "6.6.6.6"}, timeout=5)
            assert r.status_code == 200
            time.sleep(0.2)
        finally:
            access.removeHandler(keep)
    assert any("127.0.0.1" in line and "/healthz" in line for line in keep.lines), keep.lines
    assert not any("6.6.6.6" in line for line in keep.lines)


def test_the_guards_per_client_429_carries_the_security_headers():
    from deskorg.web.app import Guard
    from deskorg.web.headers import SECURITY_HEADERS

    release = asyncio.Event()

    async def slow_app(scope, receive, send):  # a request still being answered
        await release.wait()
        await send({"type": "http.response.start", "status": 200, "headers": []})
        await send({"type": "http.response.body", "body": b"ok"})

    guard = Guard(slow_app, per_client=1)
    scope = {"type": "http", "method": "GET", "path": "/p/x/", "headers": [], "client": ("10.0.0.9", 5000)}
    sent = []

    async def receive():
        return {"type": "http.request", "body": b"", "more_body": False}

    async def send(msg):
        sent.append(msg)

    async def both():
        first = asyncio.create_task(guard(scope, receive, lambda m: asyncio.sleep(0)))
        await asyncio.sleep(0.01)
        await guard(scope, receive, send)  # the second request of this client while the first is in flight
        release.set()
        await first

    asyncio.run(both())
    start = sent[0]
    headers = {k.decode().lower(): v.decode() for k, v in start["headers"]}
    assert start["status"] == 429 and headers["retry-after"] == "5" and headers["connection"] == "close"
    for k, v in SECURITY_HEADERS.items():
        assert headers[k.lower()] == v, k


def test_connection_refusals_carry_the_security_headers():
    from deskorg.web.headers import SECURITY_HEADERS
    from deskorg.web.serve import _429

    head = _429.split(b"\r\n\r\n", 1)[0].decode().lower()
    assert all(f"{k.lower()}: {v.lower()}" in head for k, v in SECURITY_HEADERS.items())


@pytest.mark.parametrize("given, stored", [
    ((" 10.0.0.1", "10.0.0.1 ", "\t192.168.1.7/16 "), ("10.0.0.1", "192.168.0.0/16")),
    (("::1", "10.0.0.5/32", "2001:db8::/32"), ("::1", "10.0.0.5", "2001:db8::/32")),
])
def test_trusted_proxies_are_stored_normalised(given, stored):
    limits = Limits(trusted_proxies=given)
    assert limits.trusted_proxies == stored
    assert server_config(object(), limits=limits).forwarded_allow_ips == ",".join(stored)
    assert limits.is_trusted(stored[0].split("/")[0]) and not limits.is_trusted("8.8.8.8")


@pytest.mark.parametrize("bad, named", [
    (("10.0.0.1", "10.0.0.300"), "'10.0.0.300'"), (("",), "''"), (("10.0.0.0/33",), "'10.0.0.0/33'"),
    ((" proxy.lan ",), "' proxy.lan '"), ((5,), "5"), ("10.0.0.1", "not one string"),
])
def test_a_bad_trusted_proxy_is_refused_naming_it(bad, named):
    with pytest.raises(ValueError, match="trusted prox") as e:
        Limits(trusted_proxies=bad)
    assert named in str(e.value)
