"""The researcher's pages under ``/admin/``: login, studies, participants, survey, export.

Handlers are plain functions run in FastAPI's thread pool (SQLite, the survey's
models and the export never block the event loop).
"""

from __future__ import annotations

import hmac
import io
import secrets
import tempfile
import zipfile
from dataclasses import replace
from pathlib import Path
from typing import Any

from fastapi import APIRouter, Depends, Request
from fastapi.responses import HTMLResponse, JSONResponse, Response
from starlette.concurrency import run_in_threadpool

from ..core.catalogue import load_catalogue
from ..core.packing import STUDY_DESK
from ..core.scenefile import SceneFileError
from ..errors import InputError, MissingExtraError
from .db import MAX_SEED, Study
from .deps import (
    MAX_ID,
    Refused,
    Researcher,
    admin,
    admin_enabled,
    admin_form,
    checked_form,
    client_key,
    is_bearer,
    message,
    page,
    see_other,
    site,
    study_or_404,
    text_field,
    whole_number,
)
from .export import export_study
from .rules import catalogue_problems
from .survey import prepare_survey

router = APIRouter(prefix="/admin")


@router.get("/login", response_class=HTMLResponse)
def login_page(request: Request):
    """The login form (403 when researcher pages are off, 429 while this client is rate-limited)."""
    admin_enabled(request)
    return page(request, "admin_login.html")


@router.post("/login")
async def login(request: Request):
    """Check the posted admin token; on success start a fresh server-side session and CSRF token (303 to /admin/),
    else 401 with the form (the failure counted).
    """
    s = admin_enabled(request)  # off, or this client rate-limited: answered before any body is read
    form = await checked_form(request)  # a session without a CSRF token is refused unread too
    sent = text_field(form, "token", 1000)
    if not hmac.compare_digest(sent.encode(), s.admin_token.encode()):
        s.limiter.fail(client_key(request))
        return page(request, "admin_login.html", status=401, errors=["That token is not right."])
    # a fresh random server-side session (revoked on logout) and a fresh CSRF token
    request.session["admin"] = await run_in_threadpool(s.db.create_admin_session, s.admin_mark, s.session_ttl)
    request.session["csrf"] = secrets.token_urlsafe(32)
    return see_other("/admin/")


@router.post("/logout")
async def logout(request: Request):
    """End the researcher's session (deleted on the server) after the CSRF check; 303 to the login form."""
    await checked_form(request)  # CSRF check (before reading, whether the session has one); no other fields
    sid = request.session.get("admin")
    if isinstance(sid, str):
        await run_in_threadpool(site(request).db.end_admin_session, sid)
    request.session.clear()
    return see_other("/admin/login")


def studies_page(request: Request, errors=(), status=200, values=None):
    """The studies list with the new-study form (``values`` refilled, ``errors`` shown)."""
    db = site(request).db
    studies = db.studies()
    counts = {s.id: len(db.participants(s.id)) for s in studies}
    return page(request, "admin_index.html", status=status, studies=studies, counts=counts, errors=list(errors),
                values=values or {})


@router.get("/", response_class=HTMLResponse)
def index(request: Request, who: Researcher = Depends(admin)):
    """The researcher's home: every study and its participant count."""
    return studies_page(request)


async def catalogue_upload(form) -> tuple[bytes, str] | None:
    """The uploaded catalogue file's (bytes, file name), or None when none was chosen."""
    upload = form.get("catalogue")
    if upload is None or isinstance(upload, str) or not upload.filename:
        return None
    return await upload.read(), upload.filename


async def create_form(request: Request, form=Depends(admin_form)):
    """The create-study form with its uploaded catalogue read (files are read on the event loop)."""
    return form, await catalogue_upload(form)


@router.post("/studies")
def create(request: Request, got=Depends(create_form)):
    """Create a study from the posted form (and catalogue); 303 to its page, or 422 with every problem named."""
    form, upload = got
    db = site(request).db
    values = {k: text_field(form, k, 1000) for k in ("name", "scenes", "objects", "survey_scenes", "seed")}
    errors = []
    nums = {}
    for key, default, high in (("scenes", 30, 1000), ("objects", 7, 50), ("survey_scenes", 5, 1000),
                               ("seed", 0, MAX_SEED)):
        raw = values[key].strip() or str(default)
        v = whole_number(raw, 0, high)
        if v is None:
            errors.append(f"{key.replace('_', ' ')} {raw[:20]!r} is not a whole number from 0 to {high}")
        else:
            nums[key] = v
    catalogue = None
    if upload is not None:
        data, filename = upload
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "catalogue.json"
            path.write_bytes(data)
            try:
                catalogue = load_catalogue(path)
            except SceneFileError as e:
                errors += [str(replace(pr, file=filename)) for pr in e.problems]
            except (ValueError, OverflowError, RecursionError, UnicodeError) as e:  # e.g. a 5,000-digit number
                # (load_catalogue is core's: whatever it lets escape is reported, not answered 500)
                errors.append(f"{filename}: not a catalogue this app can read ({type(e).__name__}: {str(e)[:200]})")
        if catalogue is not None:
            try:
                errors += [f"{filename}: {m}" for m in catalogue_problems(catalogue, STUDY_DESK)]
            except (ValueError, OverflowError, TypeError) as e:
                errors.append(f"{filename}: an object's size is not a usable number ({str(e)[:200]})")
    if not errors:
        try:
            sid = db.create_study(values["name"], catalogue, nums["scenes"], nums["objects"], nums["survey_scenes"],
                                  nums["seed"], desk=STUDY_DESK)
        except InputError as e:
            errors.append(f"{upload[1]}: {e}" if upload is not None and str(e).startswith("catalogue:") else str(e))
    if errors:
        return studies_page(request, errors, 422, values)
    return see_other(f"/admin/studies/{sid}")


def progress_rows(request: Request, study: Study) -> list[dict[str, Any]]:
    """One row per participant of ``study``: label, link, and how far they are (consent, ratings, desks, survey,
    locked, done, expired).
    """
    db = site(request).db
    rows = []
    for p in db.participants(study.id):
        prog = db.progress(p.id)
        rows.append({"id": p.id, "label": p.label, "token": p.token, "link": f"/p/{p.token}/",
                     "consented": prog.consented, "rated": prog.rated, "scenes_done": prog.scenes_done,
                     "scenes_total": prog.scenes_total, "survey_done": prog.survey_done,
                     "survey_total": prog.survey_total, "locked": prog.locked, "done": prog.done,
                     "expired": p.expired_at is not None})
    return rows


def study_page(request: Request, study: Study, errors=(), notes=(), status=200):
    """A study's page: its participants' progress and links, with ``errors`` and ``notes`` shown."""
    return page(request, "admin_study.html", status=status, study=study, rows=progress_rows(request, study),
                base_url=site(request).public_url or "", errors=list(errors), notes=list(notes))


@router.get("/studies/{sid}", response_class=HTMLResponse)
def study_view(request: Request, sid: int, who: Researcher = Depends(admin)):
    """GET a study's page (404 for an unknown study)."""
    return study_page(request, study_or_404(request, sid))


@router.get("/studies/{sid}/progress.json")
def progress(request: Request, sid: int, who: Researcher = Depends(admin)):
    """A study's progress per participant as JSON, links absolute when ``--public-url`` is known."""
    study = study_or_404(request, sid)
    root = site(request).public_url or ""
    rows = [{**r, "link": root + r["link"]} for r in progress_rows(request, study)]
    return JSONResponse({"study": {"id": study.id, "name": study.name}, "participants": rows})


@router.post("/studies/{sid}/invite")
def invite(request: Request, sid: int, form=Depends(admin_form)):
    """Invite participants (``labels`` one per line, or ``count``); JSON links for a bearer request, else 303 to
    the study; 422 naming a bad value.
    """
    study = study_or_404(request, sid)
    labels = [ln for ln in text_field(form, "labels", 200_000).splitlines() if ln.strip()]
    raw = text_field(form, "count", 100).strip() or "1"
    try:
        count = whole_number(raw, 1, 1000)
        if not labels and count is None:
            raise InputError(f"number of participants {raw[:20]!r} is not a whole number from 1 to 1000")
        made = site(request).db.invite(sid, count if not labels else 0, labels or None)
    except InputError as e:
        return study_page(request, study, [str(e)], status=422)
    if is_bearer(request):
        root = site(request).public_url or ""  # absolute links when --public-url is known
        return JSONResponse({"participants": [{"label": p.label, "token": p.token, "link": f"{root}/p/{p.token}/"}
                                              for p in made]})
    return see_other(f"/admin/studies/{sid}")


def participant_of(request: Request, study: Study, pid: int):
    """Participant ``pid`` of ``study``; a 404 page (Refused) when the study has no such participant."""
    found = [p for p in site(request).db.participants(study.id) if p.id == pid] if 1 <= pid <= MAX_ID else []
    if not found:
        raise Refused(message(request, "No such participant", f"study {study.id} has no participant {pid}", 404))
    return found[0]


@router.post("/studies/{sid}/participants/{pid}/reopen")
def reopen(request: Request, sid: int, pid: int, form=Depends(admin_form)):
    """The researcher's logged reopen of a participant (see :meth:`deskorg.web.db.Database.reopen`); 409 when there
    is nothing to reopen.
    """
    study = study_or_404(request, sid)
    p = participant_of(request, study, pid)
    try:
        what = site(request).db.reopen(p.id, who=f"researcher at {client_key(request)}")
    except InputError as e:
        return study_page(request, study, [f"{p.label}: {e}"], status=409)
    if is_bearer(request):
        return JSONResponse({"reopened": p.label, "what": what})
    return study_page(request, study, notes=[f"{p.label} can change their {what} again (logged)."])


@router.post("/studies/{sid}/participants/{pid}/expire")
def expire(request: Request, sid: int, pid: int, form=Depends(admin_form)):
    """Stop a participant's link from opening (410 from now on; their data is kept); logged."""
    study = study_or_404(request, sid)
    p = participant_of(request, study, pid)
    site(request).db.expire(p.id)
    if is_bearer(request):
        return JSONResponse({"expired": p.label})
    return study_page(request, study, notes=[f"The link of {p.label} no longer opens; their data is kept."])


@router.post("/studies/{sid}/survey")
def survey(request: Request, sid: int, form=Depends(admin_form)):
    """Prepare the follow-up survey of every participant waiting for one; 422 naming the participant when it cannot
    be.
    """
    s = site(request)
    study = study_or_404(request, sid)
    try:
        made = prepare_survey(s.db, study, s.organizer)
    except (InputError, MissingExtraError) as e:
        return study_page(request, study, [f"The survey could not be prepared: {e}"], status=422)
    if is_bearer(request):
        return JSONResponse({"prepared": made})
    note = (f"Survey prepared for {', '.join(made)}." if made else
            "No participant is waiting for a survey (it is prepared for those who finished all desks).")
    return study_page(request, study, notes=[note])


@router.get("/studies/{sid}/export.zip")
def export(request: Request, sid: int, who: Researcher = Depends(admin)):
    """The study's export (see :func:`deskorg.web.export.export_study`) as a zip download."""
    study = study_or_404(request, sid)
    with tempfile.TemporaryDirectory() as tmp:
        export_study(site(request).db, study, tmp)
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
            for f in sorted(Path(tmp).iterdir()):
                zf.write(f, f"study-{study.id}/{f.name}")
    return Response(buf.getvalue(), media_type="application/zip",
                    headers={"Content-Disposition": f'attachment; filename="study-{study.id}.zip"'})
