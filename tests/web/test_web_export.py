"""Exporting a study: scenes in the scene format, ratings CSV and summary; `deskorg study export`."""

from __future__ import annotations

import csv
import io
import json
import zipfile

import pytest
from click.testing import CliRunner
from scipy import stats

from deskorg.cli import main
from deskorg.core.annotation import annotate
from deskorg.core.catalogue import load_catalogue
from deskorg.core.scenefile import read_scenes
from deskorg.web import create_app
from tests.web.test_web_support import (
    ADMIN,
    TOKEN,
    client,
    consent,
    create_study,
    double_organizer,
    invite,
    legal_positions,
    ratings_form,
    scene_data,
    submit,
)


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A study of 3 participants x 3 scenes x 5 objects, all done, survey (2 scenes) prepared and rated."""
    path = tmp_path_factory.mktemp("study") / "study.sqlite"
    app = create_app(path, TOKEN, organizer=double_organizer)
    adm = client(app)
    sid = create_study(adm, name="Export test", scenes="3", objects="5", survey_scenes="2", seed="11")
    toks = invite(adm, sid, 3)
    forms, submitted = {}, {}
    for i, tok in enumerate(toks):
        c = client(app)
        csrf = consent(c, tok)
        forms[f"p{i + 1:02d}"] = ratings_form(csrf, seed=100 + i)
        c.post(f"/p/{tok}/ratings", data=forms[f"p{i + 1:02d}"])
        for n in (1, 2, 3):
            pos = legal_positions(scene_data(c, tok, n), 10 * i + n)
            assert submit(c, tok, n, pos, csrf).status_code == 200
            submitted[f"p{i + 1:02d}-s{n:02d}"] = pos
    assert adm.post(f"/admin/studies/{sid}/survey", headers=ADMIN).status_code == 200
    given = {}
    for i, tok in enumerate(toks[:2]):  # the third participant has not answered the survey yet
        c = client(app)
        r = c.get(f"/p/{tok}/")
        k = 0
        while "/survey/" in str(r.url):
            csrf = r.text.split('name="csrf_token" value="', 1)[1].split('"', 1)[0]
            rating = 1 + (k * 7 + i) % 5
            given[(f"p{i + 1:02d}", int(str(r.url).rsplit("/", 1)[1]))] = rating
            r = c.post(str(r.url), data={"csrf_token": csrf, "rating": str(rating)})
            k += 1
    return {"path": path, "app": app, "sid": sid, "forms": forms, "submitted": submitted, "given": given}


@pytest.mark.slow
def test_cli_export_writes_scenes_ready_for_training(finished, tmp_path):
    out = tmp_path / "export"
    r = CliRunner().invoke(main, ["study", "export", "--db", str(finished["path"]), "-o", str(out)])
    assert r.exit_code == 0, r.output
    scenes = read_scenes(out / "scenes.jsonl")
    assert [s.scene for s in scenes] == sorted(finished["submitted"])
    forms = finished["forms"]
    for s in scenes:
        assert s.person == s.scene[:3] and s.desk.width == 1.6
        assert s.relations == annotate(s).relations
        pos = finished["submitted"][s.scene]
        for o in s.objects:
            item = o.extra["item"]
            assert (o.x, o.y) == (pos[o.id]["x"], pos[o.id]["y"])
            # own utility; weight and size: the majority of the three participants
            assert o.utility == int(forms[s.person][f"utility-{item}"])
            for attr in ("weight", "size"):
                votes = [f[f"{attr}-{item}"] for f in forms.values()]
                assert getattr(o, attr) == max(set(votes), key=votes.count)
            if pos[o.id]["in"]:
                assert s.relations.dir[(o.id, pos[o.id]["in"])] == "IN"
    rows = list(csv.DictReader(open(out / "object_ratings.csv")))
    assert len(rows) == 3 * len(load_catalogue())
    assert {(r["participant"], r["item"]): r["utility"] for r in rows} == {
        (p, it.id): f[f"utility-{it.id}"] for p, f in forms.items() for it in load_catalogue()}


@pytest.mark.slow
def test_ratings_csv_and_summary(finished, tmp_path):
    out = tmp_path / "export"
    CliRunner().invoke(main, ["study", "export", "--db", str(finished["path"]), "-o", str(out)])
    rows = list(csv.DictReader(open(out / "ratings.csv")))
    assert len(rows) == 3 * 2 * 3
    given = finished["given"]
    for r in rows:
        key = (r["participant"], int(r["position"]))
        assert r["rating"] == (str(given[key]) if key in given else "")
        assert r["condition"] in ("own", "model", "random")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["participants"] == 3 and summary["scenes"] == 9 and summary["survey_rated"] == len(given)
    by = {c: [int(r["rating"]) for r in rows if r["condition"] == c and r["rating"]] for c in ("own", "model", "random")}
    for c, vals in by.items():
        assert summary["ratings"]["conditions"][c]["n"] == len(vals)
        assert summary["ratings"]["conditions"][c]["mean"] == pytest.approx(sum(vals) / len(vals), abs=1e-4)
    w = summary["ratings"]["welch_model_vs_random"]
    ref = stats.ttest_ind(by["model"], by["random"], equal_var=False)
    assert w["t"] == pytest.approx(ref.statistic, abs=1e-3)
    assert w["p"] == pytest.approx(ref.pvalue, rel=1e-3)
    md = (out / "summary.md").read_text()
    assert "Export test" in md and "Welch" in md
    survey = read_scenes(out / "survey.jsonl")
    assert len(survey) == 18 and {s.extra["condition"] for s in survey} == {"own", "model", "random"}


@pytest.mark.slow
def test_admin_zip_holds_the_same_export(finished, tmp_path):
    c = client(finished["app"])
    r = c.get(f"/admin/studies/{finished['sid']}/export.zip", headers=ADMIN)
    assert r.status_code == 200 and r.headers["content-type"] == "application/zip"
    zf = zipfile.ZipFile(io.BytesIO(r.content))
    names = sorted(n.split("/", 1)[1] for n in zf.namelist())
    assert names == ["audit.csv", "object_ratings.csv", "ratings.csv", "scenes.jsonl", "summary.json",
                     "summary.md", "survey.jsonl"]
    out = tmp_path / "cli"
    CliRunner().invoke(main, ["study", "export", "--db", str(finished["path"]), "-o", str(out)])
    prefix = f"study-{finished['sid']}/"
    assert zf.read(prefix + "scenes.jsonl").decode() == (out / "scenes.jsonl").read_text()


def test_export_needs_a_study_choice_when_there_are_several(tmp_path):
    path = tmp_path / "s.sqlite"
    app = create_app(path, TOKEN)
    adm = client(app)
    create_study(adm, name="one")
    create_study(adm, name="two")
    r = CliRunner().invoke(main, ["study", "export", "--db", str(path), "-o", str(tmp_path / "o")])
    assert r.exit_code == 2 and "choose one with --study" in r.output and "1 (one)" in r.output
    r = CliRunner().invoke(main, ["study", "export", "--db", str(path), "--study", "9", "-o", str(tmp_path / "o")])
    assert r.exit_code == 2 and "no such study" in r.output
    r = CliRunner().invoke(main, ["study", "export", "--db", str(path), "--study", "2", "-o", str(tmp_path / "o")])
    assert r.exit_code == 0, r.output
    assert (tmp_path / "o" / "scenes.jsonl").read_text() == ""
    bad = tmp_path / "not-a-db.sqlite"
    bad.write_text("hello, I am not a database" * 100)
    r = CliRunner().invoke(main, ["study", "export", "--db", str(bad), "-o", str(tmp_path / "o2")])
    assert r.exit_code != 0 and "not a database" in r.output and not (tmp_path / "o2").exists()


@pytest.mark.slow
def test_exported_scenes_train_a_tailored_model(finished, tmp_path):
    pytest.importorskip("deskorg.models.forest")
    out = tmp_path / "export"
    CliRunner().invoke(main, ["study", "export", "--db", str(finished["path"]), "-o", str(out)])
    r = CliRunner().invoke(main, ["train", str(out / "scenes.jsonl"), "--person", "p02", "-o", str(tmp_path / "m")])
    assert r.exit_code == 0, r.output
    assert (tmp_path / "m").stat().st_size > 0
