"""`deskorg evaluate`: options, outputs, --json, errors."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

import deskorg
from deskorg.cli import main
from deskorg.core.scenefile import write_scenes


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    path = tmp_path_factory.mktemp("data") / "study.jsonl"
    write_scenes(deskorg.simulate_study(participants=2, scenes=6, objects=4, seed=5), path)
    return path


def test_evaluate_writes_results_and_prints_aggregates(data, tmp_path):
    out = tmp_path / "res"
    r = run("evaluate", data, "--models", "random", "--modalities", "V,hv", "--folds", "2", "--jobs", "1",
            "-o", out, "--json")
    assert r.exit_code == 0, r.output
    aggs = json.loads(r.stdout)
    assert {(a["model"], a["modalities"], a["person"]) for a in aggs} == {
        ("random", m, p) for m in ("V", "HV") for p in (None, "p01", "p02")}
    for name in ("results.json", "results.csv", "report.md", "report.html", "modalities-tailored.png"):
        assert (out / name).is_file()
    d = json.loads((out / "results.json").read_text())
    assert d["config"]["models"] == ["random"] and d["config"]["data"]["source"] == str(data)
    assert "random V: " not in r.stdout  # status lines go to stderr, stdout stays JSON


@pytest.mark.slow
def test_same_seed_same_results(data, tmp_path):
    for name in ("a", "b"):
        assert run("evaluate", data, "--models", "random", "--modalities", "HUV", "--folds", "3",
                   "--protocol", "generalized,lopo", "--seed", "7", "--jobs", "1", "-o", tmp_path / name).exit_code == 0
    a, b = (json.loads((tmp_path / n / "results.json").read_text()) for n in ("a", "b"))
    a.pop("run"), b.pop("run")
    assert a == b and {x["protocol"] for x in a["aggregates"]} == {"generalized", "lopo"}


def test_noise_protocol_needs_no_data(tmp_path):
    r = run("evaluate", "--protocol", "noise", "--models", "random", "--modalities", "V", "--folds", "2",
            "--noise-levels", "0,0.25", "--noise-scenes", "4", "--jobs", "1", "-o", tmp_path, "--json")
    assert r.exit_code == 0, r.output
    assert sorted(a["noise"] for a in json.loads(r.stdout)) == [0.0, 0.25]
    assert (tmp_path / "noise.png").is_file()


@pytest.mark.parametrize("args,message", [
    (("--models", "forest,nosuch"), "'nosuch' is not known; expected one of"),
    (("--modalities", "V,Q"), "'Q' is not a modality"),
    (("--protocol", "bogus"), "protocol 'bogus' is not known"),
    (("--folds", "7"), "6 scenes cannot be split into 7 folds"),
    (("--backend", "dask"), "needs --scheduler"),
    (("--noise-levels", "0,x", "--protocol", "noise"), "--noise-levels"),
    (("--compare", "random:V"), "expected two conditions"),
])
def test_bad_options_exit_2_and_write_nothing(data, tmp_path, args, message):
    out = tmp_path / "res"
    r = run("evaluate", data, "--models", "random", "-o", out, *args)
    assert r.exit_code == 2
    assert message in r.stderr
    assert not out.exists()


def test_bad_data_file_is_reported_with_its_line(tmp_path):
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"scene": "s1", "objects": [{"id": "o1", "color": "purple"}]}\n')
    r = run("evaluate", bad, "--models", "random", "-o", tmp_path / "res")
    assert r.exit_code == 2 and "bad.jsonl:1" in r.stderr and "purple" in r.stderr
    assert not (tmp_path / "res").exists()


def test_model_parameters_from_the_command_line(data, tmp_path):
    r = run("evaluate", data, "--models", "forest", "--modalities", "HV", "--folds", "2", "--jobs", "1",
            "--param", "forest.decode=study", "--param", "forest.n_estimators=4", "-o", tmp_path)
    assert r.exit_code == 0, r.output
    cfg = json.loads((tmp_path / "results.json").read_text())["config"]
    assert cfg["model_params"] == {"forest": {"decode": "study", "n_estimators": 4}}
    r = run("evaluate", data, "--models", "random", "--param", "random", "-o", tmp_path / "x")
    assert r.exit_code == 2 and "expected MODEL.NAME=VALUE" in r.stderr


def test_evaluate_annotates_placed_scenes_without_relations(tmp_path):
    from dataclasses import replace

    scenes = deskorg.simulate_study(participants=2, scenes=4, objects=4, seed=6)
    placed = tmp_path / "placed.jsonl"
    write_scenes([replace(s, relations=None) for s in scenes], placed)  # positions only
    r = run("evaluate", placed, "--models", "forest,random", "--modalities", "HV", "--folds", "2", "--jobs", "1",
            "--scoring", "independent", "-o", tmp_path / "res")
    assert r.exit_code == 0, r.output
    assert "annotated 8 placed scenes without relations" in r.stderr
    d = json.loads((tmp_path / "res" / "results.json").read_text())
    assert d["config"]["scoring"] == "independent" and all(t["scoring"] == "independent" for t in d["tests"])
    # the same scenes with their relations give the same figures: annotation is what train does
    full = tmp_path / "full.jsonl"
    write_scenes(scenes, full)
    assert run("evaluate", full, "--models", "forest,random", "--modalities", "HV", "--folds", "2", "--jobs", "1",
               "--scoring", "independent", "-o", tmp_path / "res2").exit_code == 0
    d2 = json.loads((tmp_path / "res2" / "results.json").read_text())
    assert d["aggregates"] == d2["aggregates"]
    md = (tmp_path / "res" / "report.md").read_text()
    assert "use the independent scoring" in md


def test_evaluate_names_scenes_with_neither_relations_nor_positions(tmp_path):
    bare = tmp_path / "bare.jsonl"
    scenes = deskorg.simulate_study(participants=1, scenes=2, objects=3, seed=6)
    write_scenes([s.unplaced() for s in scenes], bare)
    r = run("evaluate", bare, "--models", "random", "--protocol", "generalized", "--folds", "2",
            "-o", tmp_path / "res")
    assert r.exit_code == 2 and "no relations to score against" in r.stderr and "p01-s01" in r.stderr


@pytest.mark.parametrize("protocol, where", [("tailored", "person p01: "), ("generalized", "")])
def test_too_few_scenes_for_folds_names_the_file_and_the_person(tmp_path, protocol, where):
    one = tmp_path / "one.jsonl"
    write_scenes(deskorg.simulate_study(participants=1, scenes=1, objects=4, seed=5), one)
    r = run("evaluate", one, "--models", "random", "--protocol", protocol, "-o", tmp_path / "res")
    assert r.exit_code == 2
    assert f"error: {one}: {where}1 scene cannot be cross-validated: expected at least 2 scenes" in r.stderr
    assert "per person" not in r.stderr  # the generalized protocol pools everyone's scenes
    three = tmp_path / "three.jsonl"
    write_scenes(deskorg.simulate_study(participants=1, scenes=3, objects=4, seed=5), three)
    r = run("evaluate", three, "--models", "random", "--protocol", protocol, "--folds", "4", "-o", tmp_path / "res")
    assert r.exit_code == 2
    assert f"error: {three}: {where}3 scenes cannot be split into 4 folds; use --folds 3 or fewer" in r.stderr
    assert not (tmp_path / "res").exists()
