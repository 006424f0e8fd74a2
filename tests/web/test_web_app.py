"""The study app over HTTP: researcher and participant flows, rules, idempotent submits, survey."""

from __future__ import annotations

import json
import sqlite3

import pytest

from deskorg.core.catalogue import load_catalogue
from deskorg.errors import UnsupportedConditionError
from deskorg.web import create_app
from deskorg.web.db import SCHEMA_VERSION, Database, DatabaseError
from tests.web.test_web_support import (
    ADMIN,
    TOKEN,
    client,
    complete,
    consent,
    create_study,
    csrf_of,
    invite,
    legal_positions,
    rate,
    ratings_form,
    ready,
    scene_data,
    submit,
)


def stored(app, sql, args=()):
    with app.state.db.read() as conn:
        return conn.execute(sql, args).fetchall()


def test_healthz_answers_200_and_503_when_the_database_is_gone(tmp_path):
    path = tmp_path / "study.sqlite"
    app = create_app(path, TOKEN)
    c = client(app)
    assert c.get("/healthz").status_code == 200
    for f in tmp_path.iterdir():
        f.unlink()
    assert c.get("/healthz").status_code == 503


def test_schema_is_migrated_once_and_a_newer_schema_is_refused(tmp_path):
    path = tmp_path / "study.sqlite"
    db = Database(path)
    assert db.migrate() == SCHEMA_VERSION
    sid = db.create_study("kept")
    assert db.migrate() == SCHEMA_VERSION  # re-opening keeps the data
    assert [s.id for s in db.studies()] == [sid]
    with sqlite3.connect(path) as conn:
        conn.execute("UPDATE schema_version SET version = ?", (SCHEMA_VERSION + 1,))
    with pytest.raises(DatabaseError, match="newer"):
        Database(path).migrate()


def test_participant_completes_scenes_and_resumes_in_a_new_browser(app, admin):
    sid = create_study(admin, scenes="3", objects="5")
    (tok,) = invite(admin, sid)
    c = client(app)
    csrf = consent(c, tok)
    form = rate(c, tok, csrf, seed=1)
    first = scene_data(c, tok, 1)
    assert first["placement"] is None and len(first["objects"]) == 5
    pos1 = legal_positions(first, 1)
    r = submit(c, tok, 1, pos1, csrf)
    assert r.status_code == 200 and r.json()["next"].endswith("/scene/2")

    # A fresh browser (no cookies) with the same link resumes at scene 2, and scene 1 shows what was saved.
    c2 = client(app)
    r = c2.get(f"/p/{tok}/")
    assert str(r.url).endswith("/scene/2")
    again = scene_data(c2, tok, 1)
    assert again["placement"] == pos1
    # the old browser's CSRF token is not valid in the new session
    assert submit(c2, tok, 2, legal_positions(scene_data(c2, tok, 2)), csrf).status_code == 403
    csrf2 = csrf_of(c2.get(f"/p/{tok}/scene/2").text)
    for n in (2, 3):
        assert submit(c2, tok, n, legal_positions(scene_data(c2, tok, n), n), csrf2).status_code == 200
    r = c2.get(f"/p/{tok}/")
    assert str(r.url).endswith("/done") and "All 3 desks are saved" in r.text
    ratings = stored(app, "SELECT item, utility FROM object_ratings")
    assert {row[0]: str(row[1]) for row in ratings} == {it.id: form[f"utility-{it.id}"] for it in load_catalogue()}


def test_scene_submit_is_idempotent_and_a_change_replaces_it(app, admin):
    c, tok, csrf = ready(app, admin)
    data = scene_data(c, tok, 1)
    pos = legal_positions(data, 0)
    assert submit(c, tok, 1, pos, csrf).json()["changed"] is True
    assert submit(c, tok, 1, pos, csrf).json()["changed"] is False
    rows = stored(app, "SELECT positions_json, submitted_at FROM placements")
    assert len(rows) == 1 and json.loads(rows[0][0]) == pos
    other = legal_positions(data, 99)
    assert other != pos
    assert submit(c, tok, 1, other, csrf).json()["changed"] is True
    rows = stored(app, "SELECT positions_json FROM placements")
    assert len(rows) == 1 and json.loads(rows[0][0]) == other


def _broken(data, kind):
    pos = legal_positions(data, 0)
    ids = list(pos)
    objs = {o["id"]: o for o in data["objects"]}
    a = ids[0]
    if kind == "off desk":
        pos[a] = {"x": data["desk"]["width"] / 2, "y": 0.2, "in": None}
    elif kind == "spans a line":
        pos[a] = {"x": 0.0, "y": 0.2, "in": None}
    elif kind == "on another":
        pos[ids[1]] = dict(pos[a], **{"in": None})
    elif kind == "unknown id":
        pos["o99"] = {"x": 0.2, "y": 0.2, "in": None}
    elif kind == "missing":
        del pos[a]
    elif kind == "not a number":
        pos[a] = {"x": "left", "y": 0.2}
    elif kind == "infinite":
        pos[a] = {"x": 1e400, "y": 0.2}
    elif kind == "in a non-container":
        b = next(i for i in ids[1:] if not objs[i]["container"])
        pos[a] = dict(pos[b], **{"in": b})
    return pos


@pytest.mark.parametrize("kind, says", [
    ("off desk", "off the desk"), ("spans a line", "quadrant line"), ("on another", "rests on"),
    ("unknown id", "unknown object id"), ("missing", "not placed"), ("not a number", "not finite numbers"),
    ("infinite", "not finite numbers"), ("in a non-container", "not a container"),
])
def test_rule_breaking_scenes_are_refused_and_nothing_saved_is_lost(app, admin, kind, says):
    c, tok, csrf = ready(app, admin, objects="6")
    data = scene_data(c, tok, 1)
    good = legal_positions(data, 0)
    assert submit(c, tok, 1, good, csrf).status_code == 200
    bad = _broken(data, kind)
    r = c.post(f"/p/{tok}/scene/1", content=json.dumps({"positions": bad}, allow_nan=True),
               headers={"X-CSRF-Token": csrf, "Content-Type": "application/json"})
    assert r.status_code == 422, r.text
    assert says in r.json()["error"]
    rows = stored(app, "SELECT positions_json FROM placements")
    assert len(rows) == 1 and json.loads(rows[0][0]) == good


def test_malformed_scene_requests_are_refused(app, admin):
    c, tok, csrf = ready(app, admin)
    h = {"X-CSRF-Token": csrf, "Content-Type": "application/json"}
    assert c.post(f"/p/{tok}/scene/1", content=b"{not json", headers=h).status_code == 400
    assert c.post(f"/p/{tok}/scene/1", json={"pos": {}}, headers={"X-CSRF-Token": csrf}).status_code == 422
    assert c.post(f"/p/{tok}/scene/1", json={"positions": []}, headers={"X-CSRF-Token": csrf}).status_code == 422
    # scenes come in order, and only existing ones
    data = scene_data(c, tok, 1)
    assert submit(c, tok, 2, legal_positions(data), csrf).status_code == 409
    assert submit(c, tok, 7, legal_positions(data), csrf).status_code == 404
    assert stored(app, "SELECT COUNT(*) FROM placements")[0][0] == 0


def test_scenes_need_consent_and_ratings_first(app, admin):
    sid = create_study(admin)
    (tok,) = invite(admin, sid)
    c = client(app)
    r = c.get(f"/p/{tok}/scene/1")
    assert str(r.url).endswith("/consent")
    csrf = csrf_of(r.text)
    r = c.post(f"/p/{tok}/consent", data={"csrf_token": csrf})  # box not ticked
    assert r.status_code == 422 and "tick the box" in r.text
    assert str(c.get(f"/p/{tok}/ratings").url).endswith("/consent")
    c.post(f"/p/{tok}/consent", data={"csrf_token": csrf, "agree": "yes"})
    assert str(c.get(f"/p/{tok}/scene/1").url).endswith("/ratings")
    r = submit(c, tok, 1, {}, csrf)
    assert r.status_code == 409


def test_bad_ratings_are_refused_with_messages_and_the_answers_kept(app, admin):
    sid = create_study(admin)
    (tok,) = invite(admin, sid)
    c = client(app)
    csrf = consent(c, tok)
    form = ratings_form(csrf)
    form["utility-mouse"] = "9"
    del form["weight-stapler"]
    form["size-mug"] = "huge"
    r = c.post(f"/p/{tok}/ratings", data=form)
    assert r.status_code == 422
    assert "mouse: usefulness &#39;9&#39; is not a whole number from 1 to 7" in r.text
    assert "stapler: choose a weight (light or heavy)" in r.text
    assert "coffee mug: size &#39;huge&#39; is not small or large" in r.text
    # the valid answers stay selected
    notebook = form["utility-notebook"]
    assert f'name="utility-notebook" value="{notebook}" checked' in r.text
    assert stored(app, "SELECT COUNT(*) FROM object_ratings")[0][0] == 0
    assert stored(app, "SELECT rated_at FROM participants")[0][0] is None


def test_researcher_flow_with_the_login_form(app):
    c = client(app)
    r = c.get("/admin/")
    assert r.status_code == 401 and "Researcher login" in r.text
    csrf = csrf_of(r.text)
    r = c.post("/admin/login", data={"csrf_token": csrf, "token": "wrong"})
    assert r.status_code == 401 and "not right" in r.text
    r = c.post("/admin/login", data={"csrf_token": csrf, "token": TOKEN})
    assert r.status_code == 200 and "New study" in r.text
    csrf = csrf_of(r.text)  # a fresh token after logging in
    r = c.post("/admin/studies", data={"csrf_token": csrf, "name": "Desk study", "scenes": "2", "objects": "3",
                                       "survey_scenes": "1", "seed": "4"})
    assert r.status_code == 200 and "Desk study" in r.text and "No participants yet" in r.text
    sid = int(str(r.url).rsplit("/", 1)[1])
    r = c.post(f"/admin/studies/{sid}/invite", data={"csrf_token": csrf, "labels": "anna\nben"})
    assert r.status_code == 200
    for label in ("anna", "ben"):
        assert f"<td>{label}</td>" in r.text
    prog = c.get(f"/admin/studies/{sid}/progress.json").json()
    assert [p["label"] for p in prog["participants"]] == ["anna", "ben"]
    assert prog["participants"][0]["scenes_total"] == 2
    # bad settings are refused with a message, nothing created
    r = c.post("/admin/studies", data={"csrf_token": csrf, "name": "x", "scenes": "2", "survey_scenes": "5"})
    assert r.status_code == 422 and "at most the scenes per participant" in r.text
    r = c.post("/admin/studies", data={"csrf_token": csrf, "name": "x", "scenes": "two"})
    assert r.status_code == 422 and "not a whole number" in r.text
    r = c.post(f"/admin/studies/{sid}/invite", data={"csrf_token": csrf, "labels": "anna"})
    assert r.status_code == 422 and "already used" in r.text
    assert len(app.state.db.studies()) == 1
    r = c.post("/admin/logout", data={"csrf_token": csrf})
    assert c.get("/admin/").status_code == 401


def test_custom_catalogue_upload_is_checked(app):
    c = client(app)
    good = {"objects": [{"id": "cup", "name": "cup", "color": "red", "shape": "cylinder", "size": "small",
                         "weight": "light", "rigidity": "hard", "utility": 3, "w": 0.08, "d": 0.08}]}
    bad = {"objects": [dict(good["objects"][0], color="purple")]}
    r = c.post("/admin/studies", data={"name": "custom", "scenes": "1", "objects": "2", "survey_scenes": "0"},
               files={"catalogue": ("mine.json", json.dumps(bad).encode(), "application/json")}, headers=ADMIN)
    assert r.status_code == 422 and "mine.json" in r.text and "purple" in r.text
    r = c.post("/admin/studies", data={"name": "custom", "scenes": "1", "objects": "2", "survey_scenes": "0"},
               files={"catalogue": ("mine.json", json.dumps(good).encode(), "application/json")}, headers=ADMIN)
    assert r.status_code == 200
    (study,) = app.state.db.studies()
    assert [it.id for it in study.catalogue] == ["cup"]


@pytest.mark.slow
def test_follow_up_survey_three_conditions_in_random_order(app, admin):
    sid = create_study(admin, scenes="3", objects="4", survey_scenes="2")
    toks = invite(admin, sid, 3)
    clients = [client(app) for _ in toks]
    # the survey is only prepared for those who finished; the model needs someone else's scenes
    csrf0 = complete(clients[0], toks[0], seed=0)
    r = admin.post(f"/admin/studies/{sid}/survey", headers=ADMIN)
    assert r.status_code == 422 and "no other participant" in r.text
    complete(clients[1], toks[1], seed=10)
    r = admin.post(f"/admin/studies/{sid}/survey", headers=ADMIN)
    assert r.status_code == 200 and sorted(r.json()["prepared"]) == ["p01", "p02"]
    assert admin.post(f"/admin/studies/{sid}/survey", headers=ADMIN).json()["prepared"] == []

    c = clients[0]
    r = c.get(f"/p/{toks[0]}/")
    assert str(r.url).endswith("/survey/1")
    items = stored(app, "SELECT position, n, condition FROM survey_items WHERE participant_id = 1 ORDER BY position")
    assert len(items) == 6
    scenes = {it[1] for it in items}
    assert len(scenes) == 2 and all(1 <= n <= 3 for n in scenes)
    for n in scenes:
        assert sorted(it[2] for it in items if it[1] == n) == ["model", "own", "random"]
    png = c.get(f"/p/{toks[0]}/survey/1/picture.png")
    assert png.status_code == 200 and png.headers["content-type"] == "image/png" and png.content[:4] == b"\x89PNG"
    r = c.post(f"/p/{toks[0]}/survey/1", data={"csrf_token": csrf0, "rating": "6"})
    assert r.status_code == 422 and "from 1" in r.text
    for pos, _, cond in items:
        rating = {"own": 5, "model": 4, "random": 1}[cond]
        r = c.post(f"/p/{toks[0]}/survey/{pos}", data={"csrf_token": csrf0, "rating": str(rating)})
        assert r.status_code == 200
    assert str(r.url).endswith("/done") and "including the follow-up survey" in r.text
    got = stored(app, "SELECT condition, rating FROM survey_items WHERE participant_id = 1")
    assert all(rt == {"own": 5, "model": 4, "random": 1}[cd] for cd, rt in got)
    # the model's desk was learned from p02's scenes only: it differs from a uniform random one
    row = stored(app, "SELECT scene_json FROM survey_items WHERE participant_id = 1 AND condition = 'model'")[0]
    assert json.loads(row[0])["relations"]["quad"]


@pytest.mark.slow
def test_survey_with_the_default_generalised_model(tmp_path):
    app = create_app(tmp_path / "study.sqlite", TOKEN)  # the random forest organiser
    adm = client(app)
    sid = create_study(adm, scenes="4", objects="5", survey_scenes="2")
    toks = invite(adm, sid, 3)
    for i, tok in enumerate(toks):
        complete(client(app), tok, seed=i)
    r = adm.post(f"/admin/studies/{sid}/survey", headers=ADMIN)
    assert r.status_code == 200, r.text
    assert sorted(r.json()["prepared"]) == ["p01", "p02", "p03"]
    rows = stored(app, "SELECT condition, method, scene_json FROM survey_items WHERE condition = 'model'")
    assert len(rows) == 6 and {m for _, m, _ in rows} == {"ForestOrganizer"}
    for _, _, js in rows:
        objs = json.loads(js)["objects"]
        assert len(objs) == 5 and all("x" in o and "y" in o for o in objs)


@pytest.mark.parametrize("error, status", [(UnsupportedConditionError, 422), (RuntimeError, 500)])
def test_a_failing_model_is_reported_and_nothing_half_made(tmp_path, error, status):
    # a model refusing the scenes (a deskorg error) is reported naming the participant; anything else is a
    # bug (500, the cause in the server's log), not dressed up as bad input; either way nothing is half made
    class Broken:
        def fit(self, scenes, y=None):
            return self

        def organize(self, scenes):
            raise error("no layout today")

    app = create_app(tmp_path / "study.sqlite", TOKEN, organizer=lambda study: Broken())
    adm = client(app)
    sid = create_study(adm)
    for i, tok in enumerate(invite(adm, sid, 2)):
        complete(client(app), tok, seed=i)
    from fastapi.testclient import TestClient

    r = TestClient(app, raise_server_exceptions=False).post(f"/admin/studies/{sid}/survey", headers=ADMIN)
    assert r.status_code == status, r.text
    if status == 422:
        assert "participant p01: the model could not organise" in r.text and "no layout today" in r.text
    assert stored(app, "SELECT COUNT(*) FROM survey_items")[0][0] == 0
