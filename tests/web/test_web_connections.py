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


def _eventually(check, seconds: float = 10.0) -> bool:
    """Whether ``check()`` comes true within ``seconds`` (polled): a deadline, not a sleep before asserting."""
    deadline = time.monotonic() + seconds
    while not check():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.02)
    return True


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
        closed, got = _closed_within(s, 5.0)  # the body deadline (1.5 s), not the head's: it says so
        assert closed and got.startswith(b"HTTP/1.1 408") and b"body did not arrive within 1.5 seconds" in got, got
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
        assert _eventually(lambda: httpx.get(srv.url + "/healthz", timeout=5).status_code == 200)  # slots free again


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
            assert _eventually(lambda: any("/healthz" in line for line in keep.lines)), keep.lines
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
        for _ in range(1000):  # until the first request is in flight (a bound, not a guess of how long)
            if guard.in_flight:
                break
            await asyncio.sleep(0)
        assert guard.in_flight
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


def _spread_sockets(port: int, addresses: int, each: int) -> list[socket.socket]:
    """``addresses`` x ``each`` half-sent request heads, from 127.0.0.10 on (each address under the per-client
    cap), opened address by address."""
    socks = []
    for a in range(addresses):
        for _ in range(each):
            s = socket.socket()
            s.bind((f"127.0.0.{10 + a}", 0))
            s.settimeout(5)
            s.connect(("127.0.0.1", port))
            try:
                s.sendall(b"GET /healthz HTTP/1.1\r\nHost: x\r\nX-Slow: ")
            except OSError:
                pass
            socks.append(s)
    return socks


def test_a_spread_attack_leaves_healthz_answering_and_refuses_with_503_not_resets(app):
    # 10 addresses x 8 half-open connections (under the per-client cap of 10) against a total of 40
    with Running(app, Limits(header_timeout=30.0, per_client=10, max_connections=40)) as srv:
        socks = _spread_sockets(srv.port, 10, 8)
        try:
            times = []
            for _ in range(10):  # another client (127.0.0.1), a new connection each time
                t = time.monotonic()
                r = httpx.get(srv.url + "/healthz", timeout=2.0)
                times.append(time.monotonic() - t)
                assert r.status_code == 200, r.text
            assert max(times) < 2.0, times
            # the 80 - 40 refused (or evicted) connections were answered 503 with Retry-After, then closed
            closed = [_closed_within(s, 0.02) for s in socks]
            refused = [got for c, got in closed if c]
            assert len(refused) >= 40, len(refused)
            assert all(got.startswith(b"HTTP/1.1 503") and b"retry-after: 5" in got for got in refused), \
                [got[:60] for got in refused if not got.startswith(b"HTTP/1.1 503")][:3]
            # a fair share: no address holds more than the pool divided among them (35 / 10, at least 2)
            held = [sum(1 for (c, _), s in zip(closed, socks) if not c and s.getsockname()[0] == f"127.0.0.{10 + a}")
                    for a in range(10)]
            assert max(held) <= 4, held
        finally:
            for s in socks:
                s.close()


def _raw(port: int, data: bytes, seconds: float = 3.0) -> tuple[bool, bytes]:
    s = socket.create_connection(("127.0.0.1", port), timeout=5)
    try:
        s.sendall(data)
        return _closed_within(s, seconds)
    finally:
        s.close()


@pytest.mark.parametrize("size", [17_000, 60_000])
def test_a_head_over_16_kib_written_at_once_is_refused(app, size):
    with Running(app, Limits()) as srv:
        head = b"GET /healthz HTTP/1.1\r\nHost: x\r\nX-Big: " + b"a" * size + b"\r\n\r\n"
        closed, got = _raw(srv.port, head)
        assert closed and got.startswith(b"HTTP/1.1 400") and b"over 16 KiB" in got, got[:200]
        closed, got = _raw(srv.port, b"GET /healthz HTTP/1.1\r\nHost: x\r\nX-Ok: " + b"a" * 8000 + b"\r\n\r\n", 0.5)
        assert got.startswith(b"HTTP/1.1 200"), got[:100]  # under the cap: answered (and kept alive)


def test_uvicorns_own_400_carries_the_security_headers_and_closes(app):
    from deskorg.web.headers import SECURITY_HEADERS

    with Running(app, Limits()) as srv:
        closed, got = _raw(srv.port, b"GET /healthz HTTP/1.1\r\nHost: x\r\nBad Header\r\n\r\n")
        head = got.split(b"\r\n\r\n", 1)[0].decode().lower()
        assert closed and head.startswith("http/1.1 400"), got[:200]
        assert all(f"{k.lower()}: {v.lower()}" in head for k, v in SECURITY_HEADERS.items()), head


def test_transfer_encoding_with_content_length_is_refused_and_the_connection_closed(app):
    with Running(app, Limits()) as srv:
        req = (b"POST /p/xxxxxxxxxxxxxxxxxxxx/consent HTTP/1.1\r\nHost: x\r\nContent-Length: 4\r\n"
               b"Transfer-Encoding: chunked\r\n\r\n0\r\n\r\nGET /healthz HTTP/1.1\r\nHost: x\r\n\r\n")
        closed, got = _raw(srv.port, req)
        assert closed and got.startswith(b"HTTP/1.1 400") and b"Transfer-Encoding and Content-Length" in got
        assert got.count(b"HTTP/1.1") == 1  # the smuggled second request was never answered


def test_concurrent_health_probes_share_one_check(app):
    from concurrent.futures import ThreadPoolExecutor

    db, health = app.state.db, app.state.health
    health.deadline = 30.0  # what is shared is under test here, not how fast a loaded machine answers
    calls = []
    real = db.health

    def counted(*a, **k):
        calls.append(1)
        end = time.monotonic() + 20
        while health.waiting < 30 and time.monotonic() < end:  # a slow disk: held until every probe waits
            time.sleep(0.01)
        return real(*a, **k)

    db.health = counted
    with Running(app, Limits()) as srv:
        with ThreadPoolExecutor(30) as pool:
            codes = list(pool.map(lambda _: httpx.get(srv.url + "/healthz", timeout=40).status_code, range(30)))
    assert codes == [200] * 30
    assert len(calls) == 1  # one heartbeat write for 30 probes


def test_a_probe_while_an_overrunning_check_still_runs_waits_for_it_not_a_second_check(app):
    db, health = app.state.db, app.state.health
    calls, release = [], threading.Event()
    real = db.health

    def stuck(*a, **k):
        calls.append(1)
        release.wait(20)  # a disk stalled in fsync
        return real(*a, **k)

    db.health = stuck
    with Running(app, Limits()) as srv:
        first = httpx.get(srv.url + "/healthz", timeout=10)
        assert first.status_code == 503 and "did not finish within" in first.json()["error"]
        assert "Retry-After" in first.headers
        second = httpx.get(srv.url + "/healthz", timeout=10)
        # the old check was abandoned at its deadline and the next probe started another behind it
        assert second.status_code == 503 and len(calls) == 1 and health.running
        release.set()
        assert _eventually(lambda: not health.running)
        assert httpx.get(srv.url + "/healthz", timeout=10).status_code == 200 and len(calls) == 2
