"""The study app's routes (FastAPI), server-rendered with Jinja2; the only module importing the framework.

Routes (see ``docs/study-app.md``):

* ``GET /healthz``: 200 when the database answers, else 503.
* ``/admin/...``: researcher pages; ``Authorization: Bearer TOKEN`` or the
  login form's session cookie.  Without a configured token they answer 403,
  without valid credentials 401.
* ``/p/<token>/...``: one participant's pages; an unknown token answers 404.

Every POST made with the session cookie carries the session's CSRF token (a
form field ``csrf_token`` or the ``X-CSRF-Token`` header), checked here;
requests authenticated by a bearer token carry no cookie and need none.

Writes (each one durable transaction, fsync'd) and the heavy work (the
survey's models and pictures, the export) run in the thread pool, so that
reads keep being served while a commit waits for the disk.
"""

from __future__ import annotations

import functools
import hashlib
import hmac
import io
import json
import secrets
import tempfile
import zipfile
from dataclasses import replace
from pathlib import Path
from typing import Any, Callable

import jinja2
from fastapi import FastAPI, Request
from fastapi.responses import HTMLResponse, JSONResponse, RedirectResponse, Response
from fastapi.staticfiles import StaticFiles
from starlette.concurrency import run_in_threadpool
from starlette.middleware.sessions import SessionMiddleware

from ..core.catalogue import is_container, is_writing_tool, load_catalogue
from ..core.domain import SIZES, UTILITIES, WEIGHTS
from ..core.scenefile import SceneFileError
from .db import Database, Participant, Study
from .export import export_study
from .rules import PlacementRejected, check_placement
from .scenes import scene_objects
from .survey import prepare_survey

HERE = Path(__file__).parent
SESSION_COOKIE = "deskorg_session"
#: largest request body accepted (a catalogue upload or a scene is far smaller)
MAX_BODY = 1 << 20

_SECURITY_HEADERS = {
    "X-Content-Type-Options": "nosniff",
    "X-Frame-Options": "DENY",
    # Participant links carry their token in the URL: never leak it in a Referer.
    "Referrer-Policy": "no-referrer",
    "Content-Security-Policy": "default-src 'self'; img-src 'self'; style-src 'self'; script-src 'self'; "
                               "frame-ancestors 'none'; form-action 'self'; base-uri 'none'",
}


class _Refused(Exception):
    """Stop handling a request and answer ``response`` (raised by the checks, answered by ``handle``)."""

    def __init__(self, response: Response):
        self.response = response


def create_app(db_path: str | Path, admin_token: str | None = None, *, organizer: Callable | None = None,
               https_only: bool = False) -> FastAPI:
    """The study app over the SQLite database ``db_path`` (created and migrated now).

    ``admin_token`` enables the researcher pages (``None`` or empty: they
    answer 403).  ``organizer(study)`` makes the survey's generalised model
    (default: the random forest).  ``https_only`` marks the session cookie
    Secure (set it when serving behind HTTPS).
    """
    db = Database(db_path)
    db.migrate()
    admin_token = admin_token or None
    admin_mark = hashlib.sha256(admin_token.encode()).hexdigest() if admin_token else None

    env = jinja2.Environment(loader=jinja2.FileSystemLoader(HERE / "templates"), autoescape=True,
                             undefined=jinja2.StrictUndefined)

    app = FastAPI(title="deskorg study", docs_url=None, redoc_url=None, openapi_url=None)
    app.state.db = db
    app.add_middleware(SessionMiddleware, secret_key=db.meta("session_secret"), session_cookie=SESSION_COOKIE,
                       same_site="lax", https_only=https_only, max_age=60 * 60 * 24 * 60)
    app.mount("/static", StaticFiles(directory=HERE / "static"), name="static")

    @app.middleware("http")
    async def guard(request: Request, call_next):
        size = request.headers.get("content-length")
        if size is not None and (not size.isdigit() or int(size) > MAX_BODY):
            return JSONResponse({"error": "request too large"}, status_code=413)
        response = await call_next(request)
        for k, v in _SECURITY_HEADERS.items():
            response.headers.setdefault(k, v)
        if request.url.path.startswith(("/p/", "/admin")):
            response.headers.setdefault("Cache-Control", "no-store")
        return response

    # --- helpers ------------------------------------------------------------------------

    def csrf_token(request: Request) -> str:
        tok = request.session.get("csrf")
        if not tok:
            tok = request.session["csrf"] = secrets.token_urlsafe(32)
        return tok

    def page(request: Request, name: str, status: int = 200, **ctx) -> HTMLResponse:
        ctx.setdefault("errors", [])
        html = env.get_template(name).render(csrf_token=csrf_token(request), **ctx)
        return HTMLResponse(html, status_code=status)

    def message(request: Request, title: str, text: str, status: int) -> HTMLResponse:
        return page(request, "message.html", status=status, title=title, text=text)

    def check_csrf(request: Request, sent: str | None) -> None:
        expected = request.session.get("csrf")
        if not expected or not sent or not hmac.compare_digest(str(sent).encode(), str(expected).encode()):
            if request.headers.get("content-type", "").startswith("application/json"):
                raise _Refused(JSONResponse({"error": "the page's security token is missing or out of date; "
                                                      "reload the page and try again"}, status_code=403))
            raise _Refused(message(request, "Please reload the page",
                                   "The page's security token is missing or out of date (this protects you from "
                                   "forged requests). Go back, reload the page and try again.", 403))

    async def checked_form(request: Request):
        """The posted form, once its CSRF token has been checked."""
        form = await request.form()
        check_csrf(request, form.get("csrf_token"))
        return form

    def admin_off(request: Request) -> HTMLResponse:
        return message(request, "Researcher pages are off",
                       "Start the server with --admin-token or DESKORG_ADMIN_TOKEN to use them.", 403)

    def bearer(request: Request) -> str | None:
        auth = request.headers.get("authorization", "")
        return auth[7:].strip() if auth[:7].lower() == "bearer " else None

    def require_admin(request: Request) -> bool:
        """Raise the refusal unless the request is a researcher's; returns whether it used a bearer token."""
        if admin_token is None:
            raise _Refused(admin_off(request))
        sent = bearer(request)
        if sent is not None:
            if hmac.compare_digest(sent.encode(), admin_token.encode()):
                return True
            raise _Refused(JSONResponse({"error": "wrong token"}, status_code=401,
                                        headers={"WWW-Authenticate": "Bearer"}))
        mark = request.session.get("admin")
        if mark and hmac.compare_digest(str(mark).encode(), admin_mark.encode()):
            return False
        resp = page(request, "admin_login.html", status=401, errors=[])
        resp.headers["WWW-Authenticate"] = "Bearer"
        raise _Refused(resp)

    async def admin_post(request: Request) -> Any:
        """The form of an authorised researcher POST (CSRF checked unless a bearer token was used)."""
        used_bearer = require_admin(request)
        form = await request.form()
        if not used_bearer:
            check_csrf(request, form.get("csrf_token"))
        return form

    def participant(token: str) -> Participant:
        p = db.participant_by_token(token) if 16 <= len(token) <= 64 else None
        if p is None:
            raise _Refused(HTMLResponse(env.get_template("message.html").render(
                title="Link not found", text="This study link is not valid. Please check the link you were sent.",
                csrf_token="", errors=[]), status_code=404))
        return p

    def study_of(p: Participant) -> Study:
        return db.study(p.study_id)

    def base(p: Participant) -> str:
        return f"/p/{p.token}/"

    def next_url(p: Participant) -> str:
        prog = db.progress(p.id)
        if not prog.consented:
            return base(p) + "consent"
        if not prog.rated:
            return base(p) + "ratings"
        if prog.next_scene is not None:
            return base(p) + f"scene/{prog.next_scene}"
        if prog.next_survey is not None:
            return base(p) + f"survey/{prog.next_survey}"
        return base(p) + "done"

    def see_other(url: str) -> RedirectResponse:
        return RedirectResponse(url, status_code=303)

    def handle(fn):
        """Answer a refusal raised inside a handler with its response."""

        @functools.wraps(fn)
        async def wrapper(*args, **kwargs):
            try:
                return await fn(*args, **kwargs)
            except _Refused as r:
                return r.response

        return wrapper

    # --- public -------------------------------------------------------------------------

    @app.get("/healthz")
    async def healthz():
        ok = db.ping()
        return JSONResponse({"status": "ok" if ok else "database unreachable"}, status_code=200 if ok else 503)

    @app.get("/", response_class=HTMLResponse)
    async def index(request: Request):
        return message(request, "deskorg study", "Participants: please open the personal link you were sent. "
                       "Researchers: go to /admin/.", 200)

    # --- participant --------------------------------------------------------------------

    @app.get("/p/{token}/")
    @handle
    async def p_home(request: Request, token: str):
        return see_other(next_url(participant(token)))

    @app.get("/p/{token}/consent", response_class=HTMLResponse)
    @handle
    async def p_consent(request: Request, token: str):
        p = participant(token)
        return page(request, "consent.html", p=p, study=study_of(p), progress=db.progress(p.id))

    @app.post("/p/{token}/consent")
    @handle
    async def p_consent_post(request: Request, token: str):
        p = participant(token)
        form = await checked_form(request)
        if form.get("agree") != "yes":
            return page(request, "consent.html", status=422, p=p, study=study_of(p), progress=db.progress(p.id),
                        errors=["Please tick the box to confirm that you agree to take part."])
        await run_in_threadpool(db.consent, p.id)
        return see_other(next_url(p))

    def ratings_page(request, p, values, errors, status=200):
        study = study_of(p)
        return page(request, "ratings.html", status=status, p=p, study=study, items=study.catalogue, values=values,
                    progress=db.progress(p.id),
                    utilities=UTILITIES, weights=WEIGHTS, sizes=SIZES, errors=errors)

    @app.get("/p/{token}/ratings", response_class=HTMLResponse)
    @handle
    async def p_ratings(request: Request, token: str):
        p = participant(token)
        if not db.progress(p.id).consented:
            return see_other(base(p) + "consent")
        return ratings_page(request, p, db.ratings(p.id), [])

    @app.post("/p/{token}/ratings")
    @handle
    async def p_ratings_post(request: Request, token: str):
        p = participant(token)
        form = await checked_form(request)
        if not db.progress(p.id).consented:
            return see_other(base(p) + "consent")
        study = study_of(p)
        values: dict[str, dict[str, Any]] = {}
        errors = []
        for it in study.catalogue:
            got = {a: form.get(f"{a}-{it.id}") for a in ("utility", "weight", "size")}
            values[it.id] = {k: v for k, v in got.items() if v}
            bad = []
            u = got["utility"]
            if not u:
                bad.append("choose a usefulness from 1 to 7")
            elif not (u.isdigit() and int(u) in UTILITIES):
                bad.append(f"usefulness {u[:10]!r} is not a whole number from 1 to 7")
            for attr, domain in (("weight", WEIGHTS), ("size", SIZES)):
                v = got[attr]
                if not v:
                    bad.append(f"choose a {attr} ({' or '.join(domain)})")
                elif v not in domain:
                    bad.append(f"{attr} {v[:10]!r} is not {' or '.join(domain)}")
            if bad:
                errors.append(f"{it.label}: {'; '.join(bad)}")
        if errors:
            return ratings_page(request, p, values, errors, status=422)
        await run_in_threadpool(db.save_ratings, p.id, {
            k: {"utility": int(v["utility"]), "weight": v["weight"], "size": v["size"]} for k, v in values.items()})
        return see_other(next_url(p))

    def scene_allowed(p: Participant, n: int) -> str | None:
        """None when participant p may open/submit scene n, else where to send them."""
        prog = db.progress(p.id)
        if not prog.consented or not prog.rated:
            return next_url(p)
        if not 1 <= n <= prog.scenes_total:
            return "missing"
        if prog.next_scene is not None and n > prog.next_scene:
            return base(p) + f"scene/{prog.next_scene}"
        return None

    def scene_data(p: Participant, study: Study, n: int) -> dict[str, Any]:
        objs = scene_objects(study, db.scene_items(p.id, n))
        return {
            "n": n, "total": study.scenes_per_participant,
            "desk": {"width": study.desk.width, "depth": study.desk.depth},
            "objects": [{"id": o.id, "name": o.label, "color": o.color, "shape": o.shape, "w": o.w, "d": o.d,
                         "container": is_container(o), "writing": is_writing_tool(o),
                         "upright": list(o.extra.get("upright") or [min(o.w, o.d)] * 2)} for o in objs],
            "placement": db.placement(p.id, n),
            "submit": base(p) + f"scene/{n}",
        }

    @app.get("/p/{token}/scene/{n}", response_class=HTMLResponse)
    @handle
    async def p_scene(request: Request, token: str, n: int):
        p = participant(token)
        where = scene_allowed(p, n)
        if where == "missing":
            return message(request, "No such scene", f"There is no scene {n}.", 404)
        if where:
            return see_other(where)
        study = study_of(p)
        return page(request, "scene.html", p=p, study=study, n=n, progress=db.progress(p.id),
                    data=scene_data(p, study, n))

    @app.post("/p/{token}/scene/{n}")
    @handle
    async def p_scene_post(request: Request, token: str, n: int):
        p = participant(token)
        check_csrf(request, request.headers.get("x-csrf-token"))
        where = scene_allowed(p, n)
        if where == "missing":
            return JSONResponse({"error": f"there is no scene {n}"}, status_code=404)
        if where:
            return JSONResponse({"error": "finish the earlier steps first", "next": where}, status_code=409)
        try:
            body = json.loads(await request.body())
        except (json.JSONDecodeError, UnicodeDecodeError):
            return JSONResponse({"error": "the request is not valid JSON"}, status_code=400)
        if not isinstance(body, dict) or set(body) != {"positions"}:
            return JSONResponse({"error": "expected {\"positions\": {object id: {x, y, in}}}"}, status_code=422)
        study = study_of(p)
        objs = scene_objects(study, db.scene_items(p.id, n))
        try:
            clean, _ = check_placement(objs, body["positions"], study.desk)
        except PlacementRejected as e:
            return JSONResponse({"error": "This desk breaks the study's rules: " + "; ".join(e.problems),
                                 "problems": e.problems}, status_code=422)
        changed = await run_in_threadpool(db.submit_scene, p.id, n, clean)
        return JSONResponse({"ok": True, "changed": changed, "next": next_url(p)})

    @app.get("/p/{token}/survey/{i}", response_class=HTMLResponse)
    @handle
    async def p_survey(request: Request, token: str, i: int):
        p = participant(token)
        item = db.survey_item(p.id, i)
        if item is None:
            return message(request, "No such desk", f"There is no survey desk {i}.", 404)
        return page(request, "survey.html", p=p, study=study_of(p), item=item, progress=db.progress(p.id))

    @app.get("/p/{token}/survey/{i}/picture.png")
    @handle
    async def p_survey_png(request: Request, token: str, i: int):
        p = participant(token)
        item = db.survey_item(p.id, i)
        if item is None:
            return Response(status_code=404)
        return Response(bytes(item["png"]), media_type="image/png")

    @app.post("/p/{token}/survey/{i}")
    @handle
    async def p_survey_post(request: Request, token: str, i: int):
        p = participant(token)
        form = await checked_form(request)
        item = db.survey_item(p.id, i)
        if item is None:
            return message(request, "No such desk", f"There is no survey desk {i}.", 404)
        r = form.get("rating") or ""
        if not (r.isdigit() and 1 <= int(r) <= 5):
            return page(request, "survey.html", status=422, p=p, study=study_of(p), item=item,
                        progress=db.progress(p.id),
                        errors=["Please choose a rating from 1 (not at all satisfied) to 5 (very satisfied)."])
        await run_in_threadpool(db.rate_survey, p.id, i, int(r))
        return see_other(next_url(p))

    @app.get("/p/{token}/done", response_class=HTMLResponse)
    @handle
    async def p_done(request: Request, token: str):
        p = participant(token)
        prog = db.progress(p.id)
        if prog.next_scene is not None or not prog.rated:
            return see_other(next_url(p))
        return page(request, "done.html", p=p, study=study_of(p), progress=prog, next=next_url(p))

    # --- researcher ---------------------------------------------------------------------

    @app.get("/admin/login", response_class=HTMLResponse)
    async def admin_login(request: Request):
        if admin_token is None:
            return admin_off(request)
        return page(request, "admin_login.html")

    @app.post("/admin/login")
    @handle
    async def admin_login_post(request: Request):
        if admin_token is None:
            return admin_off(request)
        form = await checked_form(request)
        sent = str(form.get("token") or "")
        if not hmac.compare_digest(sent.encode(), admin_token.encode()):
            return page(request, "admin_login.html", status=401, errors=["That token is not right."])
        request.session["admin"] = admin_mark
        request.session["csrf"] = secrets.token_urlsafe(32)  # a fresh token after logging in
        return see_other("/admin/")

    @app.post("/admin/logout")
    @handle
    async def admin_logout(request: Request):
        await checked_form(request)  # CSRF check; the form has no fields
        request.session.clear()
        return see_other("/admin/login")

    def studies_page(request, errors=(), status=200, values=None):
        studies = db.studies()
        counts = {s.id: len(db.participants(s.id)) for s in studies}
        return page(request, "admin_index.html", status=status, studies=studies, counts=counts,
                    errors=list(errors), values=values or {})

    @app.get("/admin/", response_class=HTMLResponse)
    @handle
    async def admin_index(request: Request):
        require_admin(request)
        return studies_page(request)

    @app.post("/admin/studies")
    @handle
    async def admin_create(request: Request):
        form = await admin_post(request)
        values = {k: str(form.get(k) or "") for k in ("name", "scenes", "objects", "survey_scenes", "seed")}
        errors = []
        nums = {}
        for key, default in (("scenes", 30), ("objects", 7), ("survey_scenes", 5), ("seed", 0)):
            raw = values[key].strip() or str(default)
            if not raw.isdigit():
                errors.append(f"{key.replace('_', ' ')} {raw[:20]!r} is not a whole number")
            else:
                nums[key] = int(raw)
        catalogue = None
        upload = form.get("catalogue")
        if upload is not None and not isinstance(upload, str) and upload.filename:
            data = await upload.read()
            with tempfile.TemporaryDirectory() as tmp:
                path = Path(tmp) / "catalogue.json"
                path.write_bytes(data)
                try:
                    catalogue = load_catalogue(path)
                except SceneFileError as e:
                    errors += [str(replace(pr, file=upload.filename)) for pr in e.problems]
        if not errors:
            try:
                sid = await run_in_threadpool(db.create_study, values["name"], catalogue, nums["scenes"],
                                              nums["objects"], nums["survey_scenes"], nums["seed"])
            except ValueError as e:
                errors.append(str(e))
        if errors:
            return studies_page(request, errors, 422, values)
        return see_other(f"/admin/studies/{sid}")

    def study_or_404(request, sid: int) -> Study:
        study = db.study(sid)
        if study is None:
            raise _Refused(message(request, "No such study", f"There is no study {sid}.", 404))
        return study

    def progress_rows(study: Study) -> list[dict[str, Any]]:
        rows = []
        for p in db.participants(study.id):
            prog = db.progress(p.id)
            rows.append({"label": p.label, "token": p.token, "link": f"/p/{p.token}/",
                         "consented": prog.consented, "rated": prog.rated, "scenes_done": prog.scenes_done,
                         "scenes_total": prog.scenes_total, "survey_done": prog.survey_done,
                         "survey_total": prog.survey_total})
        return rows

    def study_page(request, study, errors=(), notes=(), status=200):
        base_url = str(request.base_url).rstrip("/")
        return page(request, "admin_study.html", status=status, study=study, rows=progress_rows(study),
                    base_url=base_url, errors=list(errors), notes=list(notes))

    @app.get("/admin/studies/{sid}", response_class=HTMLResponse)
    @handle
    async def admin_study(request: Request, sid: int):
        require_admin(request)
        return study_page(request, study_or_404(request, sid))

    @app.get("/admin/studies/{sid}/progress.json")
    @handle
    async def admin_progress(request: Request, sid: int):
        require_admin(request)
        study = study_or_404(request, sid)
        return JSONResponse({"study": {"id": study.id, "name": study.name}, "participants": progress_rows(study)})

    @app.post("/admin/studies/{sid}/invite")
    @handle
    async def admin_invite(request: Request, sid: int):
        form = await admin_post(request)
        study = study_or_404(request, sid)
        labels = [ln for ln in str(form.get("labels") or "").splitlines() if ln.strip()]
        raw = str(form.get("count") or "").strip() or "1"
        try:
            if not labels and not raw.isdigit():
                raise ValueError(f"number of participants {raw[:20]!r} is not a whole number")
            made = await run_in_threadpool(db.invite, sid, int(raw) if not labels else 0, labels or None)
        except ValueError as e:
            return study_page(request, study, [str(e)], status=422)
        if bearer(request) is not None:
            return JSONResponse({"participants": [{"label": p.label, "token": p.token, "link": f"/p/{p.token}/"}
                                                  for p in made]})
        return see_other(f"/admin/studies/{sid}")

    @app.post("/admin/studies/{sid}/survey")
    @handle
    async def admin_survey(request: Request, sid: int):
        await admin_post(request)
        study = study_or_404(request, sid)
        try:
            made = await run_in_threadpool(prepare_survey, db, study, organizer)
        except (ValueError, ImportError) as e:
            return study_page(request, study, [f"The survey could not be prepared: {e}"], status=422)
        note = (f"Survey prepared for {', '.join(made)}." if made else
                "No participant is waiting for a survey (it is prepared for those who finished all scenes).")
        if bearer(request) is not None:
            return JSONResponse({"prepared": made})
        return study_page(request, study, notes=[note])

    @app.get("/admin/studies/{sid}/export.zip")
    @handle
    async def admin_export(request: Request, sid: int):
        require_admin(request)
        study = study_or_404(request, sid)

        def build() -> bytes:
            with tempfile.TemporaryDirectory() as tmp:
                export_study(db, study, tmp)
                buf = io.BytesIO()
                with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
                    for f in sorted(Path(tmp).iterdir()):
                        zf.write(f, f"study-{study.id}/{f.name}")
                return buf.getvalue()

        data = await run_in_threadpool(build)
        return Response(data, media_type="application/zip",
                        headers={"Content-Disposition": f'attachment; filename="study-{study.id}.zip"'})

    return app
