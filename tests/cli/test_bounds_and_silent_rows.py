"""Issue 24: every count an input or option sets is bounded before work starts (with the bound in the
message), and the rows that used to pass silently are refused or answered correctly."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from deskorg.cli import main
from deskorg.core.scenefile import MAX_OBJECTS, SceneFileError, dumps_scene, parse_scenes, write_scenes
from deskorg.datasets.simulate import simulate_synthetic
from deskorg.errors import DeskorgError

SMOKES = "person = {Anna, Bob}\nSmokes(person)\nCancer(person)\n1.5 Smokes(?x) => Cancer(?x)\n"


def _run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


# ------------------------------------------------------------------------------ bounds
@pytest.mark.parametrize("args, bound", [
    (["simulate", "synthetic", "--scenes", "1000000000"], "1<=x<=1000000"),
    (["simulate", "study", "--objects", "1000000"], "1<=x<=1000"),
    (["simulate", "study", "--participants", "2000", "--scenes", "1000"], "expected at most 1,000,000"),
    (["evaluate", "--param", "forest.n_estimators=1000000000", "--quick", "-o", "{tmp}/ev"], "from 1 to 10,000"),
    (["train", "{study}", "--seed", "9" * 30, "-o", "{tmp}/m"], "from 0 to 4,294,967,295"),
])
def test_counts_options_set_are_bounded_before_work(tmp_path, args, bound):
    from deskorg.datasets.study import study_path

    args = [a.format(tmp=tmp_path, study=study_path()) for a in args]
    r = _run(*args)
    assert r.exit_code == 2, r.output
    assert bound in r.output and "Traceback" not in r.output
    assert not (tmp_path / "ev").exists() and not (tmp_path / "m").exists()


def test_a_scene_with_more_objects_than_the_bound_is_refused_naming_it():
    s = json.loads(dumps_scene(simulate_synthetic(1, seed=1)[0]))
    o = s["objects"][0]
    s["objects"] = [{**o, "id": f"o{i}"} for i in range(MAX_OBJECTS + 1)]
    del s["relations"]
    with pytest.raises(SceneFileError, match=r"^big.jsonl:1 scene .*: objects has 1,001 objects, expected at most "
                                             "1,000 per scene"):
        parse_scenes([json.dumps(s)], "big.jsonl")


def test_a_line_too_long_to_be_a_scene_is_refused_before_parsing(monkeypatch):
    import deskorg.core.scenefile as sf

    monkeypatch.setattr(sf, "MAX_LINE_CHARS", 1000)
    with pytest.raises(SceneFileError, match=r"^l.jsonl:2: line is 5,000 characters long"):
        parse_scenes(["", "[" + " " * 4998 + "]"], "l.jsonl")


def test_coco_with_more_detections_than_the_bound_is_refused_before_decoding(tmp_path):
    pytest.importorskip("cv2")
    from deskorg.perceive.coco import MAX_DETECTIONS, DetectionError, load_detections

    det = {"image_id": 1, "category_id": 1, "score": 0.9, "segmentation": [[1, 1, 9, 1, 9, 9]]}
    p = tmp_path / "d.json"
    p.write_text(json.dumps([det] * (MAX_DETECTIONS + 1)))
    with pytest.raises(DetectionError, match=rf"{p}: 1,001 detections for one photo, expected at most 1,000"):
        load_detections(p, (20, 20))
    p.write_text(json.dumps([det] * 3))
    assert len(load_detections(p, (20, 20))) == 3


def test_mln_formulas_nested_200_deep_are_a_located_error():
    from deskorg.mln.parse import MLNParseError, parse_mln

    text = SMOKES + "1 " + "(" * 200 + "Smokes(?x)" + ")" * 200 + "\n"
    with pytest.raises(MLNParseError, match=r"^n.mln:5:\d+: formula nested more than 100 levels deep"):
        parse_mln(text, "n.mln")
    with pytest.raises(MLNParseError, match="nested more than 100"):
        parse_mln(SMOKES + "1 " + "!" * 500 + "Smokes(?x)\n", "n.mln")
    assert len(parse_mln(SMOKES + "1 " + "(" * 30 + "Smokes(?x)" + ")" * 30 + "\n", "n.mln").formulas) == 2


def test_mln_query_bounds_the_databases(tmp_path, monkeypatch):
    import deskorg.cli.mln as cli_mln

    monkeypatch.setattr(cli_mln, "MAX_QUERY_DATABASES", 3)
    (tmp_path / "s.mln").write_text(SMOKES)
    (tmp_path / "e.db").write_text("\n---\n".join(["Smokes(Anna)"] * 4) + "\n")
    r = _run("mln", "query", tmp_path / "s.mln", tmp_path / "e.db", "--query", "Cancer")
    assert r.exit_code == 2 and "4 databases, expected at most 3 per query" in r.output


# ------------------------------------------------------------------------------ silent rows
def test_mln_learn_on_an_empty_db_refuses(tmp_path):
    (tmp_path / "s.mln").write_text(SMOKES)
    (tmp_path / "e.db").write_text("// nothing yet\n")
    r = _run("mln", "learn", tmp_path / "s.mln", tmp_path / "e.db", "--query", "Cancer",
             "-o", tmp_path / "out.mln")
    assert r.exit_code == 2 and f"{tmp_path / 'e.db'}: no ground atoms" in r.output
    assert not (tmp_path / "out.mln").exists()


def test_mln_export_refuses_contradicting_relations_as_train_does(tmp_path):
    s = simulate_synthetic(1, seed=3)[0]
    raw = json.loads(dumps_scene(s))
    a, b = raw["objects"][0]["id"], raw["objects"][1]["id"]
    raw["relations"]["dir"][f"{a} {b}"] = raw["relations"]["dir"][f"{b} {a}"]  # both "left of" each other
    p = tmp_path / "bad.jsonl"
    p.write_text(json.dumps(raw) + "\n")
    train = _run("train", p, "-o", tmp_path / "m")
    export = _run("mln", "export", "--scenes", p, "--db-out", tmp_path / "x.db")
    assert train.exit_code == 2 and export.exit_code == 2, export.output
    assert "relations contradict" in export.output and str(p) in export.output
    assert not (tmp_path / "x.db").exists()
    ok = _run("mln", "export", "--scenes", p, "--no-truth", "--db-out", tmp_path / "x.db")
    assert ok.exit_code == 0 and (tmp_path / "x.db").exists()  # without relations nothing contradicts


@pytest.mark.parametrize("args", [
    ["perceive", "{photo}", "--desk-size", "1.6x0.9", "--overlay", ""],
    ["simulate-robot", "{tmp}/plan.json", "--report", ""],
    ["simulate-robot", "{tmp}/plan.json", "--frames", ""],
    ["power", "-o", ""],
])
def test_empty_output_names_are_refused(tmp_path, args):
    (tmp_path / "photo.png").write_bytes(b"")
    r = _run(*[a.format(tmp=tmp_path, photo=tmp_path / "photo.png") for a in args])
    assert r.exit_code == 2, r.output
    assert "empty name" in r.output or "no output folder name given" in r.output


def test_power_refuses_a_folder_it_did_not_create_and_repeated_counts_and_unknown_models(tmp_path):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("keep")
    r = _run("power", "-o", mine)
    assert r.exit_code == 2 and "did not write" in r.output and "simulating" not in r.output
    r = _run("power", "--participants", "1,1,1", "-o", tmp_path / "p")
    assert r.exit_code == 2 and "1 given more than once" in r.output
    r = _run("power", "--model", "nosuch", "-o", tmp_path / "p")
    assert r.exit_code == 2 and "--model 'nosuch' is not known" in r.output and "folds" not in r.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine"]


def test_one_scene_evaluate_says_why_no_folds_can_help(tmp_path):
    p = tmp_path / "one.jsonl"
    write_scenes(simulate_synthetic(1, seed=0), p)
    r = _run("evaluate", p, "--folds", "2", "-o", tmp_path / "ev")
    assert r.exit_code == 2
    assert "1 scene cannot be cross-validated: expected at least 2 scenes" in r.output
    assert "use --folds 2 or fewer" not in r.output


def test_category_ids_that_are_lists_are_a_located_error_in_the_cli(tmp_path):
    pytest.importorskip("cv2")
    import cv2

    from deskorg.perceive.synth import synth_photo

    p = synth_photo(3, seed=1)
    photo, cats = tmp_path / "photo.png", tmp_path / "cats.json"
    cv2.imwrite(str(photo), p.image)
    cats.write_text(json.dumps({"categories": [{"id": [1], "name": "cup"}]}))
    r = _run("perceive", photo, "--desk-size", "1.6x0.9", "--categories", cats,
             "--detections", cats)
    assert r.exit_code == 2 and f"{cats}: categories[0] has id [1]" in r.output


# ------------------------------------------------------------------------------ scale
def test_a_200_object_desk_is_refused_for_mln_before_any_work_naming_the_bound():
    from deskorg.core.domain import Desk
    from deskorg.datasets.simulate import simulate_study
    from deskorg.models.registry import ORGANIZE_K, make_model, unorganizable

    desk = simulate_study(1, 1, 200, seed=4, desk=Desk(8.0, 6.0))[0].unplaced()
    (p,) = unorganizable([desk], make_model("mln"), "big.jsonl")
    assert str(p).startswith("big.jsonl scene ") and "200 objects" in str(p)
    assert f"accepts 1 to {ORGANIZE_K['mln']} objects per scene" in str(p)


def test_forest_leaves_grow_with_the_data_only_past_the_study_sizes():
    from deskorg.models.forest import LEAF_ROWS, leaf_rows, max_nodes

    assert leaf_rows(13_860) == 1 and leaf_rows(LEAF_ROWS - 1) == 1  # the study's pair rows: unchanged trees
    assert leaf_rows(840_420) == 9  # 20,010 scenes x 42 ordered pairs
    assert max_nodes(840_420) < 2 * 840_420 // 9


def test_a_forest_too_large_to_save_is_refused_before_it_is_trained(monkeypatch):
    import deskorg.models.persistence as persistence
    from deskorg.datasets.study import load_study
    from deskorg.models.registry import make_model

    calls = []
    import sklearn.ensemble

    import deskorg.models.forest as forest

    monkeypatch.setattr(sklearn.ensemble.RandomForestClassifier, "fit",
                        lambda self, *a, **k: calls.append(1) or self)
    monkeypatch.setattr(forest, "grow_forest", lambda *a, **k: calls.append(1))  # the trees are grown here
    monkeypatch.setattr(persistence, "MAX_MODEL_BYTES", 10_000_000)
    with pytest.raises(DeskorgError, match=r"forest: 200 trees on 330 scenes could make a model of up to "
                                           r"[\d,]+ MB, more than the 10 MB a model file may hold; use at most "
                                           r"n_estimators=\d+"):
        make_model("forest", n_estimators=200).fit(load_study())
    assert calls == []
