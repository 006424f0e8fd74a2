"""The participant's pages under ``/p/<token>/``: consent, object ratings, desks, survey, done.

Handlers are plain functions, so FastAPI runs them (and their SQLite work) in
its thread pool, never on the event loop; only reading a posted body is async.
"""

from __future__ import annotations

import json
from typing import Any

from fastapi import APIRouter, Depends, Request
from fastapi.responses import HTMLResponse, JSONResponse, Response

from ..core.catalogue import is_container, is_writing_tool
from ..core.domain import SIZES, UTILITIES, WEIGHTS
from .db import Locked, Participant, Progress, Study
from .deps import (
    Refused,
    base,
    csrf_header,
    message,
    next_url,
    page,
    participant,
    participant_form,
    see_other,
    site,
    study_of,
    text_field,
    whole_number,
)
from .rules import PlacementRejected, check_placement
from .scenes import scene_objects

router = APIRouter(prefix="/p/{token}")
#: deepest JSON nesting a placement needs is 3; anything far deeper is refused before parsing
MAX_JSON_DEPTH = 20

LOCKED_TEXT = ("your desks and answers are saved and final, so they can no longer be changed; "
               "if you need to change something, ask the researcher to reopen them")


@router.get("/")
def home(request: Request, p: Participant = Depends(participant)):
    """Redirect the participant to their next step (consent, ratings, a desk, the survey, done)."""
    return see_other(next_url(request, p))


@router.get("/consent", response_class=HTMLResponse)
def consent_page(request: Request, p: Participant = Depends(participant)):
    """The consent form."""
    db = site(request).db
    return page(request, "consent.html", p=p, study=study_of(request, p), progress=db.progress(p.id))


@router.post("/consent")
def consent_post(request: Request, p: Participant = Depends(participant), form=Depends(participant_form)):
    """Record consent when the box is ticked (422 asking for it otherwise); 303 to the next step."""
    db = site(request).db
    if text_field(form, "agree") != "yes":
        return page(request, "consent.html", status=422, p=p, study=study_of(request, p), progress=db.progress(p.id),
                    errors=["Please tick the box to confirm that you agree to take part."])
    db.consent(p.id)
    return see_other(next_url(request, p))


def ratings_page(request: Request, p: Participant, values, errors, status=200):
    """The object-ratings form with ``values`` filled in and ``errors`` shown."""
    study = study_of(request, p)
    return page(request, "ratings.html", status=status, p=p, study=study, items=study.catalogue, values=values,
                progress=site(request).db.progress(p.id), utilities=UTILITIES, weights=WEIGHTS, sizes=SIZES,
                errors=errors)


@router.get("/ratings", response_class=HTMLResponse)
def ratings_get(request: Request, p: Participant = Depends(participant)):
    """The object-ratings form (after consent), with any ratings already stored."""
    db = site(request).db
    if not db.progress(p.id).consented:
        return see_other(base(p) + "consent")
    return ratings_page(request, p, db.ratings(p.id), [])


@router.post("/ratings")
def ratings_post(request: Request, p: Participant = Depends(participant), form=Depends(participant_form)):
    """Store the participant's ratings of every object (422 naming each missing or bad answer; 409 once locked and
    different); 303 to the next step.
    """
    db = site(request).db
    if not db.progress(p.id).consented:
        return see_other(base(p) + "consent")
    study = study_of(request, p)
    values: dict[str, dict[str, Any]] = {}
    errors = []
    low, high = min(UTILITIES), max(UTILITIES)
    for it in study.catalogue:
        got = {a: text_field(form, f"{a}-{it.id}", 100) for a in ("utility", "weight", "size")}
        values[it.id] = {k: v for k, v in got.items() if v}
        bad = []
        u = got["utility"]
        if not u:
            bad.append(f"choose a usefulness from {low} to {high}")
        elif whole_number(u, low, high) is None:
            bad.append(f"usefulness {u[:10]!r} is not a whole number from {low} to {high}")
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
    try:
        db.save_ratings(p.id, {k: {"utility": whole_number(v["utility"], low, high), "weight": v["weight"],
                                   "size": v["size"]} for k, v in values.items()})
    except Locked:
        return ratings_page(request, p, values, [f"Sorry: {LOCKED_TEXT}."], status=409)
    return see_other(next_url(request, p))


def scene_allowed(request: Request, p: Participant, n: int, prog: Progress | None = None) -> str | None:
    """None when participant p may open/submit scene n, else where to send them ("missing": nowhere).

    ``prog``: their progress (read now when not given)."""
    prog = prog or site(request).db.progress(p.id)
    if not prog.consented or not prog.rated:
        return next_url(request, p, prog)
    if not 1 <= n <= prog.scenes_total:
        return "missing"
    if prog.next_scene is not None and n > prog.next_scene:
        return base(p) + f"scene/{prog.next_scene}"
    return None


def scene_data(request: Request, p: Participant, study: Study, n: int) -> dict[str, Any]:
    """What the desk page's script needs for scene ``n``: the desk, the objects (sizes, flags), the stored
    placement, where to submit, whether it is locked.
    """
    db = site(request).db
    objs = scene_objects(study, db.scene_items(p.id, n))
    return {
        "n": n, "total": study.scenes_per_participant,
        "desk": {"width": study.desk.width, "depth": study.desk.depth},
        "objects": [{"id": o.id, "name": o.label, "color": o.color, "shape": o.shape, "w": o.w, "d": o.d,
                     "container": is_container(o), "writing": is_writing_tool(o),
                     "upright": list(o.extra.get("upright") or [min(o.w, o.d)] * 2)} for o in objs],
        "placement": db.placement(p.id, n),
        "submit": base(p) + f"scene/{n}",
        "locked": db.progress(p.id).locked,
    }


@router.get("/scene/{n}", response_class=HTMLResponse)
def scene_page(request: Request, n: int, p: Participant = Depends(participant)):
    """Desk ``n``'s page (404 for no such desk; a redirect when an earlier step is not done)."""
    where = scene_allowed(request, p, n)
    if where == "missing":
        return message(request, "No such scene", f"There is no scene {n}.", 404)
    if where:
        return see_other(where)
    study = study_of(request, p)
    return page(request, "scene.html", p=p, study=study, n=n, progress=site(request).db.progress(p.id),
                data=scene_data(request, p, study, n))


def json_depth_ok(raw: bytes, limit: int = MAX_JSON_DEPTH) -> bool:
    """Whether brackets in ``raw`` nest at most ``limit`` deep (a cheap bound; strings may hold brackets,
    which only makes this stricter).  Python's JSON parser recurses, and a deep body would overflow it."""
    if raw.count(b"[") + raw.count(b"{") <= limit:  # it cannot nest deeper than its brackets (every submit)
        return True
    depth = 0
    for b in raw:
        if b in (0x5B, 0x7B):  # [ {
            depth += 1
            if depth > limit:
                return False
        elif b in (0x5D, 0x7D):
            depth -= 1
    return True


async def scene_body(request: Request, p: Participant = Depends(participant), _=Depends(csrf_header)) -> Any:
    """The posted JSON of a scene submit, after the link and CSRF checks (400 when it is not JSON)."""
    raw = await request.body()
    if not json_depth_ok(raw):
        raise Refused(JSONResponse({"error": f"the request's JSON nests deeper than {MAX_JSON_DEPTH} levels"},
                                   status_code=400))
    try:
        return json.loads(raw)
    except (ValueError, RecursionError):  # JSONDecodeError, UnicodeDecodeError, an int past 4,300 digits
        raise Refused(JSONResponse({"error": "the request is not valid JSON"}, status_code=400)) from None


@router.post("/scene/{n}")
def scene_post(request: Request, n: int, p: Participant = Depends(participant), body=Depends(scene_body)):
    """Check and store a submitted placement of desk ``n`` (JSON: 422 with every broken rule, 409 when locked and
    different); answers where to go next.
    """
    db = site(request).db
    prog = db.progress(p.id)
    where = scene_allowed(request, p, n, prog)
    if where == "missing":
        return JSONResponse({"error": f"there is no scene {n}"}, status_code=404)
    if where:
        return JSONResponse({"error": "finish the earlier steps first", "next": where}, status_code=409)
    if not isinstance(body, dict) or set(body) != {"positions"}:
        return JSONResponse({"error": "expected {\"positions\": {object id: {x, y, in}}}"}, status_code=422)
    study = study_of(request, p)
    objs = scene_objects(study, db.scene_items(p.id, n))
    try:
        clean = check_placement(objs, body["positions"], study.desk)[0]
    except PlacementRejected as e:
        return JSONResponse({"error": "This desk breaks the study's rules: " + "; ".join(e.problems),
                             "problems": e.problems}, status_code=422)
    try:
        changed = db.submit_scene(p.id, n, clean)
    except Locked:
        return JSONResponse({"error": LOCKED_TEXT, "locked": True}, status_code=409)
    # unchanged: the progress read above still holds; changed: read it again (after the commit)
    return JSONResponse({"ok": True, "changed": changed, "next": next_url(request, p, None if changed else prog)})


def survey_row(request: Request, p: Participant, i: int):
    """The participant's survey desk ``i`` (its row), or None."""
    return site(request).db.survey_item(p.id, i) if 1 <= i <= 10_000 else None


@router.get("/survey/{i}", response_class=HTMLResponse)
def survey_page(request: Request, i: int, p: Participant = Depends(participant)):
    """Survey desk ``i``'s page: the picture and the 1-5 rating."""
    item = survey_row(request, p, i)
    if item is None:
        return message(request, "No such desk", f"There is no survey desk {i}.", 404)
    return page(request, "survey.html", p=p, study=study_of(request, p), item=item,
                progress=site(request).db.progress(p.id), next=next_url(request, p))


@router.get("/survey/{i}/picture.png")
def survey_png(request: Request, i: int, p: Participant = Depends(participant)):
    """Survey desk ``i``'s picture (PNG; 404 for no such desk)."""
    item = survey_row(request, p, i)
    if item is None:
        return Response(status_code=404)
    return Response(bytes(item["png"]), media_type="image/png")


@router.post("/survey/{i}")
def survey_post(request: Request, i: int, p: Participant = Depends(participant), form=Depends(participant_form)):
    """Store the rating of survey desk ``i`` (422 for a missing or bad rating, 409 once final and different); 303
    to the next step.
    """
    item = survey_row(request, p, i)
    if item is None:
        return message(request, "No such desk", f"There is no survey desk {i}.", 404)
    r = whole_number(text_field(form, "rating", 100), 1, 5)
    if r is None:
        return page(request, "survey.html", status=422, p=p, study=study_of(request, p), item=item,
                    progress=site(request).db.progress(p.id), next=next_url(request, p),
                    errors=["Please choose a rating from 1 (not at all satisfied) to 5 (very satisfied)."])
    try:
        site(request).db.rate_survey(p.id, i, r)
    except Locked:
        return page(request, "survey.html", status=409, p=p, study=study_of(request, p), item=item,
                    progress=site(request).db.progress(p.id), next=next_url(request, p),
                    errors=[f"Sorry: {LOCKED_TEXT}."])
    return see_other(next_url(request, p))


@router.get("/done", response_class=HTMLResponse)
def done(request: Request, p: Participant = Depends(participant)):
    """The thank-you page (a redirect back while desks or ratings are still to do)."""
    prog = site(request).db.progress(p.id)
    if prog.next_scene is not None or not prog.rated:
        return see_other(next_url(request, p))
    return page(request, "done.html", p=p, study=study_of(request, p), progress=prog, next=next_url(request, p))
