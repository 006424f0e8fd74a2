"""Serving the study app: uvicorn with settings that no single client can exhaust.

uvicorn alone waits forever for a request head that never ends and accepts as
many connections as the operating system allows, so one client holding 1,100
half-sent requests makes the server unreachable (``Too many open files``).
Here, measured in ``benchmarks/bench_web.py``:

* :class:`GuardedH11` (uvicorn's h11 protocol, extended): a request head must
  arrive within ``header_timeout`` seconds of the connection opening (or of the
  previous answer), else the connection is answered 408 and closed; a client
  (peer address) holds at most ``per_client`` connections and the server at most
  ``max_connections``, of which a reserve is kept for new clients and the rest shared
  fairly among the addresses holding connections (see :func:`guarded_protocol`): one
  past a cap is answered 429 / 503 (``Retry-After``) before anything is read, so file
  descriptors stay bounded, and half-closed so that the client reads the answer rather
  than a reset.  A request head over 16 KiB (in pieces or in one write) and a request
  framed both by Transfer-Encoding and Content-Length answer 400 and are closed; every
  such answer, uvicorn's own 400 included, carries the security headers.  A trusted
  proxy's own connections are not capped per client (every participant arrives through
  it; cap them at the proxy).
* :class:`deskorg.web.app.Guard` (the app's middleware): a body must arrive
  within ``body_timeout`` seconds (408, closed), at most ``per_client``
  requests of one client (its forwarded address behind a trusted proxy) run at
  once (429), and every refusal (401, 403, 408,
  413, 429) carries ``Connection: close``, so an unread body is never drained.
* Proxy headers (``X-Forwarded-For``/``-Proto``) are read only from the
  addresses in ``trusted_proxies`` (none by default: uvicorn trusts loopback
  unless told otherwise, which lets any local client forge its address past the
  rate limit and into the log).

Only uvicorn and h11 are imported here (no web framework).
"""

from __future__ import annotations

import asyncio
import ipaddress
import logging
import time
from dataclasses import dataclass, field
from typing import Any

import h11
import uvicorn
from uvicorn.protocols.http.h11_impl import H11Protocol

from ..errors import InputError
from .headers import RETRY_AFTER, SECURITY_HEADERS

log = logging.getLogger("deskorg.web")


@dataclass(frozen=True)
class Limits:
    """How long and how much one client may hold of the server (``deskorg study serve`` options)."""

    header_timeout: float = 10.0  # seconds for a request head (slowloris)
    body_timeout: float = 30.0  # seconds for a whole request body (1 MiB at most, see app.MAX_BODY)
    keep_alive: int = 5  # seconds an idle keep-alive connection stays open
    per_client: int = 64  # open connections per peer address (a browser opens about 6)
    max_connections: int = 512  # open connections in all (below the usual 1024 file descriptors)
    trusted_proxies: tuple[str, ...] = field(default_factory=tuple)

    def __post_init__(self):
        for name in ("header_timeout", "body_timeout"):
            v = getattr(self, name)
            if not 0 < v <= 3600:
                raise InputError(f"{name.replace('_', '-')} {v!r}: expected seconds in (0, 3600]")
        for name in ("keep_alive", "per_client", "max_connections"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= 100_000:
                raise InputError(f"{name.replace('_', '-')} {v!r}: expected a whole number from 1 to 100000")
        if isinstance(self.trusted_proxies, str):  # one address given where a tuple of them belongs
            raise InputError(f"trusted proxies {self.trusted_proxies[:60]!r}: expected a list of IP addresses "
                             "or networks, not one string")
        # stored normalised (" 10.0.0.1 " -> "10.0.0.1", "10.1.2.3/8" -> "10.0.0.0/8"), each once: uvicorn's
        # forwarded_allow_ips and the per-client cap compare against exactly these
        normal = tuple(dict.fromkeys(check_proxy(p) for p in self.trusted_proxies))
        object.__setattr__(self, "trusted_proxies", normal)
        object.__setattr__(self, "_networks", tuple(ipaddress.ip_network(p) for p in normal))

    @property
    def reserve(self) -> int:
        """Connections of ``max_connections`` kept for clients holding fewer than :data:`NEW_CLIENT` (new
        clients, the health probe): an eighth, at least 2; the rest is the pool shared fairly."""
        return max(2, self.max_connections // 8) if self.max_connections >= 4 else 0

    def is_trusted(self, host: str | None) -> bool:
        """Whether ``host`` (a peer address) is one of the trusted proxies."""
        if not host or not self._networks:
            return False
        try:
            addr = ipaddress.ip_address(host)
        except ValueError:
            return False
        return any(addr in net for net in self._networks)


def check_proxy(text: object) -> str:
    """``text`` normalised when it names an IP address or network (``10.0.0.5``, ``10.0.0.0/8``, ``::1``):
    stripped, a network as its network address and prefix, one address without a prefix.  Raises
    :class:`~deskorg.errors.InputError` naming the entry otherwise."""
    if not isinstance(text, str):
        raise InputError(f"trusted proxy {text!r}: expected an IP address or network as text")
    try:
        net = ipaddress.ip_network(text.strip(), strict=False)
    except ValueError:
        raise InputError(f"trusted proxy {text[:60]!r}: expected an IP address or network such as 10.0.0.5 "
                         "or 10.0.0.0/8") from None
    return str(net.network_address) if net.num_addresses == 1 else str(net)


def _answer(status: str, text: str, retry: bool = False) -> bytes:
    """A whole HTTP/1.1 answer that closes the connection (written before the app sees the request)."""
    body = text.encode()
    lines = [f"HTTP/1.1 {status}", "content-type: text/plain; charset=utf-8", "connection: close"]
    lines += [f"{k.lower()}: {v}" for k, v in SECURITY_HEADERS.items()]
    lines += [f"retry-after: {RETRY_AFTER}"] if retry else []
    lines += [f"content-length: {len(body)}", "", ""]
    return "\r\n".join(lines).encode() + body


#: largest request head accepted, whether it arrives in pieces (h11's own bound) or in one write (ours)
MAX_HEAD = 16 * 1024
#: a client holding fewer connections than this may use the reserve (new clients, the health probe)
NEW_CLIENT = 2
#: seconds a refused connection stays half-closed, its input read and dropped, so that the client reads the
#: answer: closing a socket with unread input makes the kernel send a reset, which loses the answer
LINGER = 1.0

_408 = _answer("408 Request Timeout", "the request's head did not arrive in time")
_429 = _answer("429 Too Many Requests",
               f"too many open connections from this address; retry in {RETRY_AFTER} seconds", True)
_503 = _answer("503 Service Unavailable",
               f"the server has too many open connections; retry in {RETRY_AFTER} seconds", True)
_503_SHARE = _answer("503 Service Unavailable", "the server is full and this address holds more than its fair "
                     f"share of connections; retry in {RETRY_AFTER} seconds", True)


_refusals = {"next": 0.0, "count": 0}


def _log_refusal(what: str) -> None:
    """Log refused connections at most once a second (a line for each would let an attack fill the log)."""
    _refusals["count"] += 1
    now = time.monotonic()
    if now >= _refusals["next"]:
        log.warning("refused %d connection(s) in the last second; the latest over the cap of %s",
                    _refusals["count"], what)
        _refusals.update(next=now + 1.0, count=0)


def _linger_budget(max_connections: int) -> int:
    """How many refused connections may linger at once: the file descriptors left beside ``max_connections``
    admitted ones and a margin of 128 (past the process's limit, accept() fails and asyncio stops accepting
    for a second, which would lock out the very clients the reserve is for)."""
    try:
        import resource

        soft = resource.getrlimit(resource.RLIMIT_NOFILE)[0]
        # inside the try: where the import fails (not POSIX), ``resource`` is unbound after it
        if soft == getattr(resource, "RLIM_INFINITY", -1):
            soft = 1 << 16
    except (ImportError, OSError, ValueError):
        soft = 1024
    if soft <= 0:
        soft = 1 << 16
    return max(0, min(max_connections, soft - max_connections - 128))


def _head_size(event: h11.Request) -> int:
    """The size of a parsed request head as sent (request line and header lines, give or take white space)."""
    return (len(event.method) + len(event.target) + 12
            + sum(len(k) + len(v) + 4 for k, v in event.headers.raw_items()))


def guarded_protocol(limits: Limits) -> type:
    """uvicorn's h11 protocol with a request-head deadline, a head-size cap, per-client / total connection
    caps with a fair share per client and a reserve for new clients, and refusals that are read, not reset.

    Admission, when a connection opens from address A holding ``n`` connections (see :class:`Limits`):
    ``n`` at ``per_client``: 429.  Otherwise, while fewer than ``max_connections - reserve`` are open, it is
    admitted.  Past that (the shared pool is full) a client below its fair share (the pool divided among the
    addresses holding connections) takes the place of the oldest idle connection (a head not yet complete,
    or keep-alive between requests) of the address holding the most, past its share, which is answered 503;
    failing that, a client holding fewer than :data:`NEW_CLIENT` connections gets one of the reserve; any
    other is answered 503 with ``Retry-After``.  So 20 addresses of 55 half-open connections each cannot keep
    a new client (a participant, the health probe) out.
    """
    per_peer: dict[str, list[GuardedH11]] = {}  # address -> its admitted connections, oldest first
    counts = {"admitted": 0, "lingering": 0}  # one event loop: no lock needed
    pool = limits.max_connections - limits.reserve
    linger_cap = _linger_budget(limits.max_connections)

    class GuardedH11(H11Protocol):
        _head_timer: asyncio.TimerHandle | None = None
        _peer: str | None = None
        _admitted = False
        _refused = False
        _bad_head: str | None = None

        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            parse = self.conn.next_event

            def next_event():
                # h11 bounds a head only while it is incomplete: one written whole is checked here, as is
                # a request framed two ways (Transfer-Encoding and Content-Length: request smuggling)
                event = parse()
                if isinstance(event, h11.Request):
                    names = {k for k, _ in event.headers}
                    if _head_size(event) > MAX_HEAD:
                        self._bad_head = f"request head over {MAX_HEAD // 1024} KiB"
                    elif b"transfer-encoding" in names and b"content-length" in names:
                        self._bad_head = "a request with both Transfer-Encoding and Content-Length"
                    if self._bad_head:
                        raise h11.RemoteProtocolError(self._bad_head)
                return event

            self.conn.next_event = next_event

        def connection_made(self, transport) -> None:  # type: ignore[override]
            super().connection_made(transport)
            host = self.client[0] if self.client else None
            trusted = host is None or limits.is_trusted(host)
            mine = [] if trusted else per_peer.get(host, [])
            if len(mine) >= limits.per_client:
                return self._refuse(_429, f"connections from {host}")
            total = counts["admitted"]
            if total >= pool:
                active = len(per_peer) + (0 if mine else 1)
                share = max(NEW_CLIENT, pool // active)
                if trusted:
                    if total >= limits.max_connections:
                        return self._refuse(_503, "connections in all")
                elif not (len(mine) < share and _evict(share)) and \
                        not (len(mine) < NEW_CLIENT and total < limits.max_connections):
                    return self._refuse(_503_SHARE, f"a fair share ({share}) while the server is full")
            self._admitted = True
            counts["admitted"] += 1
            if not trusted:
                per_peer.setdefault(host, []).append(self)
                self._peer = host
            self._arm()

        def _leave(self) -> None:
            """Give back this connection's place (admitted connections only, once)."""
            if not self._admitted:
                return
            self._admitted = False
            counts["admitted"] -= 1
            if self._peer is not None:
                mine = per_peer.get(self._peer, [])
                if self in mine:
                    mine.remove(self)
                if not mine:
                    per_peer.pop(self._peer, None)
                self._peer = None

        def idle(self) -> bool:
            """Whether no request is being answered: a head not yet complete, or keep-alive between requests."""
            return (not self._refused and self.conn.our_state is h11.IDLE
                    and (self.cycle is None or self.cycle.response_complete))

        def _refuse(self, answer: bytes, what: str | None = None) -> None:
            """Answer ``answer`` and close, without a reset: stop writing, read and drop what the client still
            sends, close after :data:`LINGER` seconds (or when the client closes)."""
            if what:
                _log_refusal(what)
            self._leave()
            self._disarm()
            self._unset_keepalive_if_required()
            self._refused = True
            self.connections.discard(self)  # no longer one of uvicorn's (its caps and shutdown)
            transport = self.transport
            if transport.is_closing():
                return
            transport.write(answer)
            if counts["lingering"] >= linger_cap or not transport.can_write_eof():
                transport.close()
                return
            transport.write_eof()
            counts["lingering"] += 1

            def close():
                counts["lingering"] -= 1
                transport.close()

            self.loop.call_later(LINGER, close)

        def send_400_response(self, msg: str) -> None:
            """uvicorn's answer to a malformed request, with the security headers and a close that is read."""
            text = self._bad_head or "the request is not valid HTTP/1.1"
            log.warning("refused a request: %s", text)
            self._refuse(_answer("400 Bad Request", text))

        def _arm(self) -> None:
            self._disarm()
            self._head_timer = self.loop.call_later(limits.header_timeout, self._head_late)

        def _disarm(self) -> None:
            if self._head_timer is not None:
                self._head_timer.cancel()
                self._head_timer = None

        def _head_late(self) -> None:
            self._head_timer = None
            if self.transport.is_closing() or self.conn.our_state is h11.SEND_RESPONSE:
                return  # a request is being answered: the body deadline is the app's (Guard)
            if self.conn.their_state is h11.IDLE and self.conn.trailing_data[0]:
                return self._refuse(_408)  # part of a request head: say why it is closed
            # else idle between requests, or the unread body of a request already answered: just close
            self._leave()
            self.transport.close()

        def data_received(self, data: bytes) -> None:
            if self._refused:
                return  # answered and closing: what it still sends is dropped
            super().data_received(data)
            if self.conn.our_state is h11.SEND_RESPONSE:  # a whole head arrived: the app has it now
                self._disarm()

        def eof_received(self) -> bool | None:
            if self._refused:
                self.transport.close()
            return super().eof_received()

        def on_response_complete(self) -> None:
            super().on_response_complete()
            if not self.transport.is_closing() and self.conn.our_state is not h11.SEND_RESPONSE:
                self._arm()  # the next head (or the rest of an unread body) must come in time too

        def connection_lost(self, exc) -> None:
            self._disarm()
            self._leave()
            super().connection_lost(exc)

    def _evict(share: int) -> bool:
        """Refuse (503) the oldest idle connection of the address holding the most, when it holds more than
        ``share``; returns whether one was."""
        if not per_peer:
            return False
        heaviest = max(per_peer.values(), key=len)
        if len(heaviest) <= share:
            return False
        for c in heaviest:
            if c.idle():
                c._refuse(_503_SHARE)
                return True
        return False

    return GuardedH11


def server_config(app: Any, *, host: str = "127.0.0.1", port: int = 8000, limits: Limits | None = None,
                  log_level: str = "info") -> uvicorn.Config:
    """The uvicorn configuration ``deskorg study serve`` runs ``app`` with (see the module docstring)."""
    limits = limits or Limits()
    trusted = list(limits.trusted_proxies)
    return uvicorn.Config(
        app, host=host, port=port, log_level=log_level,
        http=guarded_protocol(limits),
        proxy_headers=bool(trusted),
        # uvicorn's default trusts 127.0.0.1 (or $FORWARDED_ALLOW_IPS): never, unless named
        forwarded_allow_ips=",".join(trusted) if trusted else "",
        timeout_keep_alive=limits.keep_alive,
        limit_concurrency=limits.max_connections + 16,  # uvicorn's own 503 past this many tasks
        h11_max_incomplete_event_size=MAX_HEAD,  # request heads above 16 KiB: 400
        server_header=False,
    )
