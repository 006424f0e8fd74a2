"""What the study app's routes share: the site's state, page rendering and the FastAPI dependencies.

Dependencies (``fastapi.Depends``) check a request before its handler runs and
raise :class:`Refused` with the answer when it may not go on:

* :func:`participant`: the participant of ``/p/<token>/`` (404 unknown, 410 expired);
* :func:`participant_form`: their posted form, after the CSRF check;
* :func:`csrf_header`: the ``X-CSRF-Token`` header of a JSON post;
* :func:`admin`: a researcher (bearer token or login session; 403 off, 401, 429 after
  too many wrong tokens);
* :func:`admin_form`: a researcher's posted form (CSRF checked unless a bearer token was used).

Forms are read only after the checks that need no body have passed, and the
body is capped by :class:`deskorg.web.app.Guard` as it streams in.
"""

from __future__ import annotations

import hmac
import secrets
from dataclasses import dataclass
from typing import Callable

import jinja2
from fastapi import Depends, Request
from fastapi.responses import HTMLResponse, JSONResponse, RedirectResponse, Response

from ..errors import Refused  # noqa: F401  (re-exported: defined in deskorg.errors)
from .auth import FailureLimiter
from .db import Database, Participant, Progress, Study

SESSION_COOKIE = "deskorg_session"
#: largest id accepted in a path (SQLite integers are 64-bit; larger ones are simply not found)
MAX_ID = 2**62


@dataclass
class Site:
    """One app's configuration and state (``app.state.site``)."""

    db: Database
    env: jinja2.Environment
    admin_token: str | None
    admin_mark: str | None
    organizer: Callable | None
    public_url: str | None
    limiter: FailureLimiter
    session_ttl: float = 12 * 3600.0


def site(request: Request) -> Site:
    """The app's :class:`Site` (configuration and state) for ``request``."""
    return request.app.state.site


def is_bearer(request: Request) -> bool:
    """Whether the request authenticates with ``Authorization: Bearer``."""
    return request.headers.get("authorization", "")[:7].lower() == "bearer "


def wants_json(request: Request) -> bool:
    """Whether the answer should be JSON: a bearer request or a JSON body."""
    return is_bearer(request) or request.headers.get("content-type", "").startswith("application/json")


def csrf_token(request: Request) -> str:
    """The session's CSRF token (made on first use); empty for bearer requests, which carry no cookie."""
    if is_bearer(request):
        return ""
    tok = request.session.get("csrf")
    if not tok:
        tok = request.session["csrf"] = secrets.token_urlsafe(32)
    return tok


def page(request: Request, name: str, status: int = 200, **ctx) -> HTMLResponse:
    """Render template ``name`` with ``ctx`` (and the session's CSRF token) as an HTML answer."""
    ctx.setdefault("errors", [])
    html = site(request).env.get_template(name).render(csrf_token=csrf_token(request), **ctx)
    return HTMLResponse(html, status_code=status)


def message(request: Request, title: str, text: str, status: int, headers: dict | None = None) -> Response:
    """A short message page, or ``{"error": text}`` for a JSON or bearer request."""
    if wants_json(request):
        return JSONResponse({"error": text}, status_code=status, headers=headers)
    resp = page(request, "message.html", status=status, title=title, text=text)
    resp.headers.update(headers or {})
    return resp


def see_other(url: str) -> RedirectResponse:
    """A 303 redirect to ``url`` (after a POST: the browser GETs it)."""
    return RedirectResponse(url, status_code=303)


def text_field(form, name: str, limit: int = 10_000) -> str:
    """Form field ``name`` as text ("" when absent); a file or an over-long value is refused with 422."""
    v = form.get(name)
    if v is None:
        return ""
    if not isinstance(v, str):
        raise Refused(JSONResponse({"error": f"form field {name!r}: expected text, got a file"}, status_code=422))
    if len(v) > limit:
        raise Refused(JSONResponse({"error": f"form field {name!r}: expected at most {limit} characters, "
                                             f"got {len(v)}"}, status_code=422))
    return v


def whole_number(text: str, low: int, high: int) -> int | None:
    """``text`` as an integer in [low, high] when it is ASCII digits, else None (so '²' or 5000 digits are not)."""
    text = text.strip()
    if not text or len(text) > len(str(high)) or not (text.isascii() and text.isdigit()):
        return None
    v = int(text)
    return v if low <= v <= high else None


# --- CSRF -------------------------------------------------------------------------------


def check_csrf(request: Request, sent: str | None) -> None:
    """Raise :class:`Refused` (403, reload the page) unless ``sent`` matches the session's CSRF token (compared in
    constant time).
    """
    expected = request.session.get("csrf")
    if not expected or not sent or not hmac.compare_digest(str(sent).encode(), str(expected).encode()):
        raise Refused(message(request, "Please reload the page",
                              "the page's security token is missing or out of date (this protects you from forged "
                              "requests); reload the page and try again", 403))


def require_csrf_session(request: Request) -> None:
    """Refuse before reading any body when the session has no CSRF token at all (nothing can match)."""
    if not request.session.get("csrf"):
        check_csrf(request, None)


async def csrf_header(request: Request) -> None:
    """Check the ``X-CSRF-Token`` header (async: no I/O, so FastAPI need not send it to a thread)."""
    check_csrf(request, request.headers.get("x-csrf-token"))


async def checked_form(request: Request):
    """The posted form, once its CSRF token has been checked."""
    require_csrf_session(request)
    form = await request.form()
    check_csrf(request, text_field(form, "csrf_token"))
    return form


# --- participants -----------------------------------------------------------------------


def participant(token: str, request: Request) -> Participant:
    """The participant of ``/p/<token>/``; :class:`Refused` with 404 for an unknown token, 410 for an expired link."""
    s = site(request)
    p = s.db.participant_by_token(token) if 16 <= len(token) <= 64 else None
    if p is None:
        raise Refused(HTMLResponse(s.env.get_template("message.html").render(
            title="Link not found", text="This study link is not valid. Please check the link you were sent.",
            csrf_token="", errors=[]), status_code=404))
    if p.expired_at is not None:
        raise Refused(HTMLResponse(s.env.get_template("message.html").render(
            title="Link expired", text="This study link has been closed by the researcher. Thank you for taking part.",
            csrf_token="", errors=[]), status_code=410))
    return p


async def participant_form(request: Request, p: Participant = Depends(participant)):
    """The participant's posted form (their link checked first, then the CSRF token)."""
    return await checked_form(request)


def study_of(request: Request, p: Participant) -> Study:
    """The study participant ``p`` takes part in."""
    return site(request).db.study(p.study_id)


def base(p: Participant) -> str:
    """The root of participant ``p``'s pages, ``/p/<token>/``."""
    return f"/p/{p.token}/"


def next_url(request: Request, p: Participant, prog: Progress | None = None) -> str:
    """Where participant ``p`` goes next, from ``prog`` (their progress; read now when not given)."""
    prog = prog or site(request).db.progress(p.id)
    if not prog.consented:
        return base(p) + "consent"
    if not prog.rated:
        return base(p) + "ratings"
    if prog.next_scene is not None:
        return base(p) + f"scene/{prog.next_scene}"
    if prog.next_survey is not None:
        return base(p) + f"survey/{prog.next_survey}"
    return base(p) + "done"


# --- researchers ------------------------------------------------------------------------


@dataclass(frozen=True)
class Researcher:
    """A request authenticated as the researcher."""

    bearer: bool  # authenticated by a bearer token (answers may be JSON; no cookie, no CSRF)


def client_key(request: Request) -> str:
    """The client's address (the real peer, or the one a trusted proxy forwarded): the rate limit's key."""
    return request.client.host if request.client else "?"


def admin_off(request: Request) -> Response:
    """The 403 answer of researcher pages when no admin token is configured."""
    return message(request, "Researcher pages are off",
                   "start the server with DESKORG_ADMIN_TOKEN (or --admin-token) to use the researcher pages", 403)


def too_many(request: Request, wait: float) -> Response:
    """The 429 answer (``Retry-After`` in whole seconds) for a client past its wrong-token limit."""
    secs = max(1, int(wait + 0.999))
    return message(request, "Too many attempts", f"too many wrong admin tokens from this address; "
                   f"try again in {secs} s", 429, headers={"Retry-After": str(secs)})


def admin_enabled(request: Request) -> Site:
    """The site, when researcher pages are on and this client is not rate-limited."""
    s = site(request)
    if s.admin_token is None:
        raise Refused(admin_off(request))
    wait = s.limiter.wait(client_key(request))
    if wait > 0:
        raise Refused(too_many(request, wait))
    return s


def admin(request: Request) -> Researcher:
    """The researcher of this request (bearer token or login session); :class:`Refused` with 403 (off), 429 (rate-
    limited) or 401 (the login form) otherwise.
    """
    s = admin_enabled(request)
    auth = request.headers.get("authorization", "")
    if is_bearer(request):
        sent = auth[7:].strip()
        if hmac.compare_digest(sent.encode(), s.admin_token.encode()):
            return Researcher(bearer=True)
        s.limiter.fail(client_key(request))
        raise Refused(JSONResponse({"error": "wrong token"}, status_code=401, headers={"WWW-Authenticate": "Bearer"}))
    sid = request.session.get("admin")
    if isinstance(sid, str) and s.db.admin_session_valid(sid, s.admin_mark):
        return Researcher(bearer=False)
    request.session.pop("admin", None)
    resp = page(request, "admin_login.html", status=401)
    resp.headers["WWW-Authenticate"] = "Bearer"
    raise Refused(resp)


async def admin_form(request: Request, who: Researcher = Depends(admin)):
    """A researcher's posted form (CSRF checked for login sessions)."""
    if who.bearer:
        return await request.form()
    return await checked_form(request)


def study_or_404(request: Request, sid: int) -> Study:
    """Study ``sid``; :class:`Refused` with a 404 page when there is none (or the id is out of range)."""
    study = site(request).db.study(sid) if 1 <= sid <= MAX_ID else None
    if study is None:
        raise Refused(message(request, "No such study", f"there is no study {sid}", 404))
    return study
