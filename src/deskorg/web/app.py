"""The study app (FastAPI), server-rendered with Jinja2; the web package is the only one importing the framework.

Routes (see ``docs/study-app.md``):

* ``GET /healthz``: 200 when the database answers and its write lock can be had, else 503.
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

from . import admin_pages, participant_pages
from .auth import FailureLimiter, check_admin_token, token_mark
from .db import Database, DatabaseBusy
from .deps import SESSION_COOKIE, Refused, Site, message

HERE = Path(__file__).parent
#: largest request body accepted, counted as it streams (a catalogue upload or a scene is far smaller)
MAX_BODY = 1 << 20
#: seconds a client is asked to wait when the database is locked
RETRY_AFTER = 5

log = logging.getLogger("deskorg.web")

SECURITY_HEADERS = {
    "X-Content-Type-Options": "nosniff",
    "X-Frame-Options": "DENY",
    # Participant links carry their token in the URL: never leak it in a Referer.
    "Referrer-Policy": "no-referrer",
    "Content-Security-Policy": "default-src 'self'; img-src 'self'; style-src 'self'; script-src 'self'; "
                               "frame-ancestors 'none'; form-action 'self'; base-uri 'none'",
}


class BodyTooLarge(Exception):
    """The request body passed :data:`MAX_BODY` while streaming in."""


class Guard:
    """ASGI middleware: cap request bodies as they stream, add security headers to every answer (500s
    included), keep cookies off bearer-token answers, and answer 500 itself for an unexpected error."""

    def __init__(self, app, max_body: int = MAX_BODY):
        self.app = app
        self.max_body = max_body

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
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
                if path.startswith(("/p/", "/admin")):
                    out.setdefault("Cache-Control", "no-store")
                if bearer:  # the docs promise bearer requests carry no cookie, in either direction
                    del out["set-cookie"]
            await send(msg)

        size = headers.get("content-length")
        if size is not None and (not size.isdigit() or int(size) > self.max_body):
            return await _too_large(scope, receive, send_guarded)
        seen = 0

        async def receive_capped():
            nonlocal seen
            msg = await receive()
            if msg["type"] == "http.request":
                seen += len(msg.get("body", b""))
                if seen > self.max_body:
                    raise BodyTooLarge()
            return msg

        try:
            await self.app(scope, receive_capped, send_guarded)
        except BodyTooLarge:
            if not started:
                await _too_large(scope, receive, send_guarded)
        except Exception:
            log.exception("unexpected error answering %s %s", scope.get("method"), _redact(path))
            if not started:
                await PlainTextResponse("Internal server error: the researcher can find the cause in the "
                                        "server's log.", status_code=500)(scope, receive, send_guarded)


async def _too_large(scope, receive, send):
    resp = JSONResponse({"error": f"request too large: expected a body of at most {MAX_BODY} bytes"},
                        status_code=413, headers={"Connection": "close"})
    await resp(scope, receive, send)


_TOKEN_IN_PATH = re.compile(r"/p/[^/\s?]+")


def _redact(text: str) -> str:
    return _TOKEN_IN_PATH.sub("/p/<token>", text)


class RedactTokens(logging.Filter):
    """A log filter that replaces participant tokens in request paths by ``<token>`` (uvicorn's access log)."""

    def filter(self, record: logging.LogRecord) -> bool:
        if isinstance(record.args, tuple):
            record.args = tuple(_redact(a) if isinstance(a, str) else a for a in record.args)
        elif isinstance(record.msg, str):
            record.msg = _redact(record.msg)
        return True


def create_app(db_path: str | Path, admin_token: str | None = None, *, organizer: Callable | None = None,
               https_only: bool = False, public_url: str | None = None, db_timeout: float = 5.0,
               admin_attempts: tuple[int, float] = (10, 60.0)) -> FastAPI:
    """The study app over the SQLite database ``db_path`` (created and migrated now).

    ``admin_token`` enables the researcher pages (``None`` or empty: they
    answer 403); a blank token or one shorter than 16 characters raises
    :class:`deskorg.web.auth.WeakTokenError`.  ``organizer(study)`` makes the
    survey's generalised model (default: the random forest).  ``https_only``
    marks the session cookie Secure.  ``public_url`` (e.g.
    ``https://study.example.org``) prefixes the participant links shown to the
    researcher (default: the bare path; never the request's Host header).
    ``db_timeout``: seconds a request waits for a locked database before
    answering 503.  ``admin_attempts``: (wrong admin tokens, seconds) allowed
    per client before it is answered 429.
    """
    admin_token = check_admin_token(admin_token)
    db = Database(db_path, timeout=db_timeout)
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
    app.add_middleware(Guard)
    app.mount("/static", StaticFiles(directory=HERE / "static"), name="static")

    @app.exception_handler(Refused)
    async def refused(request: Request, exc: Refused):
        return exc.response

    @app.exception_handler(DatabaseBusy)
    async def busy(request: Request, exc: DatabaseBusy):
        log.warning("%s", exc)
        return message(request, "Busy, please retry", f"the study's database is busy; nothing was saved by this "
                       f"request. Try again in {RETRY_AFTER} seconds", 503, headers={"Retry-After": str(RETRY_AFTER)})

    @app.exception_handler(RequestValidationError)
    async def invalid(request: Request, exc: RequestValidationError):
        where = "; ".join(f"{'.'.join(str(p) for p in e.get('loc', ()))}: {e.get('msg', 'invalid')}"
                          for e in exc.errors())
        return JSONResponse({"error": f"the request is not valid ({where[:300]})"}, status_code=422)

    @app.get("/healthz")
    def healthz():
        ok = db.ping() and db.writable()
        return JSONResponse({"status": "ok" if ok else "database unreachable or locked"},
                            status_code=200 if ok else 503, headers=None if ok else {"Retry-After": str(RETRY_AFTER)})

    @app.get("/", response_class=HTMLResponse)
    def index(request: Request):
        return message(request, "deskorg study", "Participants: please open the personal link you were sent. "
                       "Researchers: go to /admin/.", 200)

    app.include_router(participant_pages.router)
    app.include_router(admin_pages.router)
    return app
