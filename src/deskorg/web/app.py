"""The study app (FastAPI), server-rendered with Jinja2; the web package is the only one importing the framework.

Routes (see ``docs/study-app.md``):

* ``GET /healthz``: 200 when the database answers, takes a write and has room, else 503 with
  ``Retry-After`` and the reason.  A write on a full disk answers 507 with ``Retry-After``.
* ``/admin/...``: researcher pages (:mod:`.admin_pages`); ``Authorization: Bearer TOKEN``
  or the login form's session.  Without a configured token they answer 403,
  without valid credentials 401, after too many wrong tokens 429.
* ``/p/<token>/...``: one participant's pages (:mod:`.participant_pages`); an
  unknown token answers 404, an expired one 410.

The checks every route shares are FastAPI dependencies (:mod:`.deps`); the
body-size cap, the security headers and the last-resort 500 are :class:`Guard`,
a plain ASGI middleware around everything.  Handlers are plain functions, so
their SQLite work runs in the thread pool, never on the event loop.
"""

from __future__ import annotations

import asyncio
import logging
import re
from pathlib import Path
from typing import Callable

import jinja2
from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import HTMLResponse, JSONResponse, PlainTextResponse
from fastapi.staticfiles import StaticFiles
from starlette.datastructures import Headers, MutableHeaders
from starlette.middleware.sessions import SessionMiddleware

from ..errors import BodyTimeout, BodyTooLarge  # noqa: F401  (re-exported: defined in deskorg.errors)
from . import admin_pages, participant_pages
from .auth import FailureLimiter, check_admin_token, token_mark
from .db import Database, DatabaseBusy, DatabaseFull
from .deps import SESSION_COOKIE, Refused, Site, message
from .headers import RETRY_AFTER, SECURITY_HEADERS
from .health import SharedCheck
from .sqlite import MIN_FREE

HERE = Path(__file__).parent
#: largest request body accepted, counted as it streams (a catalogue upload or a scene is far smaller)
MAX_BODY = 1 << 20
#: seconds /healthz waits for the write lock before answering 503 (so it answers within 1 s)
HEALTH_WAIT = 0.4
#: seconds a client is asked to wait when the disk is full (someone has to make room)
FULL_RETRY_AFTER = 60

log = logging.getLogger("deskorg.web")



#: answers after which the connection is closed: the body (perhaps huge, perhaps never sent) is not read
CLOSE_AFTER = frozenset({400, 401, 403, 408, 413, 429})


class Guard:
    """ASGI middleware: cap request bodies as they stream and give them a deadline, cap one client's
    requests in flight, add security headers to every answer (500s included), close the connection after
    a refusal, keep cookies off bearer-token answers, and answer 500 itself for an unexpected error.

    ``body_timeout``: seconds from the request's start within which its whole body must have arrived
    (else 408).  ``per_client``: requests of one client address (the real peer, or the address a trusted
    proxy forwarded) handled at once (else 429)."""

    def __init__(self, app, max_body: int = MAX_BODY, body_timeout: float = 30.0, per_client: int = 64):
        self.app = app
        self.max_body = max_body
        self.body_timeout = body_timeout
        self.per_client = per_client
        self.in_flight: dict[str, int] = {}  # one event loop: no lock needed

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        client = (scope.get("client") or ("?",))[0]
        if self.in_flight.get(client, 0) >= self.per_client:
            log.warning("refused a request: %d requests of one client in flight", self.per_client)
            return await _refuse(scope, receive, send, 429, "too many requests from this address at once; "
                                 f"retry in {RETRY_AFTER} seconds", {"Retry-After": str(RETRY_AFTER)})
        self.in_flight[client] = self.in_flight.get(client, 0) + 1
        try:
            await self._guarded(scope, receive, send)
        finally:
            left = self.in_flight[client] - 1
            if left:
                self.in_flight[client] = left
            else:
                del self.in_flight[client]

    async def _guarded(self, scope, receive, send):
        headers = Headers(scope=scope)
        path = scope.get("path", "")
        bearer = headers.get("authorization", "")[:7].lower() == "bearer "
        started = False

        async def send_guarded(msg):
            nonlocal started
            if msg["type"] == "http.response.start":
                started = True
                out = MutableHeaders(scope=msg)
                for k, v in SECURITY_HEADERS.items():
                    out.setdefault(k, v)
                if msg.get("status") in CLOSE_AFTER:
                    out["Connection"] = "close"
                if path.startswith(("/p/", "/admin")):
                    out.setdefault("Cache-Control", "no-store")
                if bearer:  # the docs promise bearer requests carry no cookie, in either direction
                    del out["set-cookie"]
            await send(msg)

        size = headers.get("content-length")
        if size is not None and (not (size.isascii() and size.isdigit()) or int(size) > self.max_body):
            return await _too_large(scope, receive, send_guarded, self.max_body)
        seen = 0
        body_done = False
        loop = asyncio.get_running_loop()
        deadline = loop.time() + self.body_timeout

        async def receive_capped():
            nonlocal seen, body_done
            if body_done:  # e.g. waiting for a disconnect: no deadline
                return await receive()
            try:
                msg = await asyncio.wait_for(receive(), max(0.0, deadline - loop.time()))
            except asyncio.TimeoutError:
                raise BodyTimeout(f"the request's body did not arrive within {self.body_timeout:g} seconds") from None
            if msg["type"] == "http.request":
                seen += len(msg.get("body", b""))
                if seen > self.max_body:
                    raise BodyTooLarge(f"request too large: expected a body of at most {self.max_body} bytes")
                body_done = not msg.get("more_body", False)
            return msg

        try:
            await self.app(scope, receive_capped, send_guarded)
        except BodyTooLarge as exc:
            if not started:  # the text it was raised with is the 413's
                await _refuse(scope, receive, send_guarded, 413, str(exc))
        except BodyTimeout:
            log.warning("closed %s %s: its body did not arrive within %g s", scope.get("method"), _redact(path),
                        self.body_timeout)
            if not started:
                await _refuse(scope, receive, send_guarded, 408, f"the request's body did not arrive within "
                              f"{self.body_timeout:g} seconds")
        except Exception:
            log.exception("unexpected error answering %s %s", scope.get("method"), _redact(path))
            if not started:
                await PlainTextResponse("Internal server error: the researcher can find the cause in the "
                                        "server's log.", status_code=500)(scope, receive, send_guarded)


async def _too_large(scope, receive, send, max_body: int):
    await _refuse(scope, receive, send, 413, f"request too large: expected a body of at most {max_body} bytes")


async def _refuse(scope, receive, send, status: int, text: str, headers: dict | None = None):
    """Answer ``{"error": text}`` and close: with the security headers itself, since the per-client 429 is
    sent before the guarded ``send`` (which adds them to every other answer) exists."""
    resp = JSONResponse({"error": text}, status_code=status,
                        headers={**SECURITY_HEADERS, "Cache-Control": "no-store", "Connection": "close",
                                 **(headers or {})})
    await resp(scope, receive, send)


_TOKEN_IN_PATH = re.compile(r"/p/[^/\s?]+")


def _redact(text: str) -> str:
    return _TOKEN_IN_PATH.sub("/p/<token>", text)


class RedactTokens(logging.Filter):
    """A log filter that replaces participant tokens in request paths by ``<token>`` (uvicorn's access log)."""

    def filter(self, record: logging.LogRecord) -> bool:
        """Replace participant tokens in the record's path arguments (or message) by ``<token>``; always keep the
        record.
        """
        if isinstance(record.args, tuple):
            record.args = tuple(_redact(a) if isinstance(a, str) else a for a in record.args)
        elif isinstance(record.msg, str):
            record.msg = _redact(record.msg)
        return True


def create_app(db_path: str | Path, admin_token: str | None = None, *, organizer: Callable | None = None,
               https_only: bool = False, public_url: str | None = None, db_timeout: float = 5.0,
               admin_attempts: tuple[int, float] = (10, 60.0), body_timeout: float = 30.0,
               per_client_requests: int = 64, db_max_bytes: int | None = None,
               min_free: int = MIN_FREE) -> FastAPI:
    """The study app over the SQLite database ``db_path`` (created and migrated now).

    ``admin_token`` enables the researcher pages (``None`` or empty: they
    answer 403); a blank token or one shorter than 16 characters raises
    :class:`deskorg.web.auth.WeakTokenError`.  ``organizer(study)`` makes the
    survey's generalised model (default: the random forest).  ``https_only``
    marks the session cookie Secure, as does a ``public_url`` starting with
    ``https://``.  ``public_url`` (e.g. ``https://study.example.org``) prefixes
    the participant links shown to the researcher (default: the bare path;
    never the request's Host header).
    ``db_timeout``: seconds a request waits for a locked database before
    answering 503.  ``admin_attempts``: (wrong admin tokens, seconds) allowed
    per client before it is answered 429.  ``body_timeout`` and
    ``per_client_requests``: see :class:`Guard`.  ``db_max_bytes``: a size
    limit for the database (None: the disk's); a write past it, or on a full
    disk, answers 507 with ``Retry-After``.  ``min_free``: bytes of room (on
    the disk and under the limit) below which ``/healthz`` answers 503.
    """
    admin_token = check_admin_token(admin_token)
    https_only = https_only or bool(public_url and public_url.lower().startswith("https://"))
    db = Database(db_path, timeout=db_timeout, max_bytes=db_max_bytes)
    db.migrate()
    secret = db.meta("session_secret")
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(HERE / "templates"), autoescape=True,
                             undefined=jinja2.StrictUndefined)
    site = Site(db=db, env=env, admin_token=admin_token,
                admin_mark=token_mark(secret, admin_token) if admin_token else None, organizer=organizer,
                public_url=public_url.rstrip("/") if public_url else None, limiter=FailureLimiter(*admin_attempts))

    app = FastAPI(title="deskorg study", docs_url=None, redoc_url=None, openapi_url=None)
    app.state.db = db
    app.state.site = site
    app.add_middleware(SessionMiddleware, secret_key=secret, session_cookie=SESSION_COOKIE, same_site="lax",
                       https_only=https_only, max_age=60 * 60 * 24 * 60)
    app.add_middleware(Guard, body_timeout=body_timeout, per_client=per_client_requests)
    app.mount("/static", StaticFiles(directory=HERE / "static"), name="static")

    @app.exception_handler(Refused)
    async def refused(request: Request, exc: Refused):
        return exc.response

    @app.exception_handler(DatabaseBusy)
    async def busy(request: Request, exc: DatabaseBusy):
        log.warning("%s", exc)
        return message(request, "Busy, please retry", f"the study's database is busy; nothing was saved by this "
                       f"request. Try again in {RETRY_AFTER} seconds", 503, headers={"Retry-After": str(RETRY_AFTER)})

    @app.exception_handler(DatabaseFull)
    async def full(request: Request, exc: DatabaseFull):
        log.error("%s", exc)
        return message(request, "Not saved: the server's disk is full",
                       "the study's disk is full, so nothing was saved by this request (what you did is kept on "
                       f"this page); the researcher has been told. Try again in {FULL_RETRY_AFTER} seconds", 507,
                       headers={"Retry-After": str(FULL_RETRY_AFTER)})

    @app.exception_handler(RequestValidationError)
    async def invalid(request: Request, exc: RequestValidationError):
        where = "; ".join(f"{'.'.join(str(p) for p in e.get('loc', ()))}: {e.get('msg', 'invalid')}"
                          for e in exc.errors())
        return JSONResponse({"error": f"the request is not valid ({where[:300]})"}, status_code=422)

    # one check in flight, shared by the probes arriving meanwhile; each waits at most 2 * HEALTH_WAIT
    health = app.state.health = SharedCheck(lambda: db.health(HEALTH_WAIT, min_free), 2 * HEALTH_WAIT)

    @app.get("/healthz")
    async def healthz():
        """200 when the database answers, takes a write (committed) and has room; else 503 saying why.

        Probes that arrive while a check runs share its answer (one heartbeat write, however many
        monitors poll at once), each waiting at most 2 * HEALTH_WAIT from its arrival; one arriving after
        it starts the next (see :class:`deskorg.web.health.SharedCheck`)."""
        why = await health.probe()
        if why is None:
            return JSONResponse({"status": "ok"})
        return JSONResponse({"status": "unavailable", "error": why}, status_code=503,
                            headers={"Retry-After": str(RETRY_AFTER)})

    @app.get("/", response_class=HTMLResponse)
    def index(request: Request):
        return message(request, "deskorg study", "Participants: please open the personal link you were sent. "
                       "Researchers: go to /admin/.", 200)

    app.include_router(participant_pages.router)
    app.include_router(admin_pages.router)
    return app
