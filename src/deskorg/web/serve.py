"""Serving the study app: uvicorn with settings that no single client can exhaust.

uvicorn alone waits forever for a request head that never ends and accepts as
many connections as the operating system allows, so one client holding 1,100
half-sent requests makes the server unreachable (``Too many open files``).
Here, measured in ``benchmarks/bench_web.py``:

* :class:`GuardedH11` (uvicorn's h11 protocol, extended): a request head must
  arrive within ``header_timeout`` seconds of the connection opening (or of the
  previous answer), else the connection is answered 408 and closed; a client
  (peer address) holds at most ``per_client`` connections and the server at most
  ``max_connections``: one past either cap is answered 429 / 503 and closed at once,
  before anything is read, so file descriptors stay bounded.  A trusted proxy's
  own connections are not capped per client (every participant arrives through it;
  cap them at the proxy).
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
from dataclasses import dataclass, field
from typing import Any

import h11
import uvicorn
from uvicorn.protocols.http.h11_impl import H11Protocol

from .headers import SECURITY_HEADERS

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
                raise ValueError(f"{name.replace('_', '-')} {v!r}: expected seconds in (0, 3600]")
        for name in ("keep_alive", "per_client", "max_connections"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= 100_000:
                raise ValueError(f"{name.replace('_', '-')} {v!r}: expected a whole number from 1 to 100000")
        if isinstance(self.trusted_proxies, str):  # one address given where a tuple of them belongs
            raise ValueError(f"trusted proxies {self.trusted_proxies[:60]!r}: expected a list of IP addresses "
                             "or networks, not one string")
        # stored normalised (" 10.0.0.1 " -> "10.0.0.1", "10.1.2.3/8" -> "10.0.0.0/8"), each once: uvicorn's
        # forwarded_allow_ips and the per-client cap compare against exactly these
        normal = tuple(dict.fromkeys(check_proxy(p) for p in self.trusted_proxies))
        object.__setattr__(self, "trusted_proxies", normal)
        object.__setattr__(self, "_networks", tuple(ipaddress.ip_network(p) for p in normal))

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
    ``ValueError`` naming the entry otherwise."""
    if not isinstance(text, str):
        raise ValueError(f"trusted proxy {text!r}: expected an IP address or network as text")
    try:
        net = ipaddress.ip_network(text.strip(), strict=False)
    except ValueError:
        raise ValueError(f"trusted proxy {text[:60]!r}: expected an IP address or network such as 10.0.0.5 "
                         "or 10.0.0.0/8") from None
    return str(net.network_address) if net.num_addresses == 1 else str(net)


def _answer(status: str, text: str, retry: bool = False) -> bytes:
    """A whole HTTP/1.1 answer that closes the connection (written before the app sees the request)."""
    body = text.encode()
    lines = [f"HTTP/1.1 {status}", "content-type: text/plain; charset=utf-8", "connection: close"]
    lines += [f"{k.lower()}: {v}" for k, v in SECURITY_HEADERS.items()]
    lines += ["retry-after: 5"] if retry else []
    lines += [f"content-length: {len(body)}", "", ""]
    return "\r\n".join(lines).encode() + body


_408 = _answer("408 Request Timeout", "the request's head did not arrive in time")
_429 = _answer("429 Too Many Requests", "too many open connections from this address; retry in 5 seconds", True)
_503 = _answer("503 Service Unavailable", "the server has too many open connections; retry in 5 seconds", True)


def guarded_protocol(limits: Limits) -> type:
    """uvicorn's h11 protocol with a request-head deadline and per-client / total connection caps."""
    per_peer: dict[str, int] = {}  # one event loop: no lock needed

    class GuardedH11(H11Protocol):
        _head_timer: asyncio.TimerHandle | None = None
        _peer: str | None = None

        def connection_made(self, transport) -> None:  # type: ignore[override]
            super().connection_made(transport)
            host = self.client[0] if self.client else None
            if len(self.connections) > limits.max_connections:
                return self._refuse(_503, "connections in all")
            if host is not None and not limits.is_trusted(host):
                if per_peer.get(host, 0) >= limits.per_client:
                    return self._refuse(_429, f"connections from {host}")
                per_peer[host] = per_peer.get(host, 0) + 1
                self._peer = host
            self._arm()

        def _refuse(self, answer: bytes, what: str) -> None:
            log.warning("refused a connection: over the cap of %s", what)
            self.transport.write(answer)
            self.transport.close()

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
                self.transport.write(_408)  # part of a request head: say why it is closed
            # else idle between requests, or the unread body of a request already answered: just close
            self.transport.close()

        def data_received(self, data: bytes) -> None:
            super().data_received(data)
            if self.conn.our_state is h11.SEND_RESPONSE:  # a whole head arrived: the app has it now
                self._disarm()

        def on_response_complete(self) -> None:
            super().on_response_complete()
            if not self.transport.is_closing() and self.conn.our_state is not h11.SEND_RESPONSE:
                self._arm()  # the next head (or the rest of an unread body) must come in time too

        def connection_lost(self, exc) -> None:
            self._disarm()
            if self._peer is not None:
                left = per_peer.get(self._peer, 1) - 1
                if left > 0:
                    per_peer[self._peer] = left
                else:
                    per_peer.pop(self._peer, None)
                self._peer = None
            super().connection_lost(exc)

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
        h11_max_incomplete_event_size=16 * 1024,  # request heads above 16 KiB: 400
        server_header=False,
    )
