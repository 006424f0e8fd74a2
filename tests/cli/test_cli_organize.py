"""`deskorg train` and `deskorg organize`, in process (click's runner) and through a pipe."""

from __future__ import annotations

import json
import sys

import pytest
from click.testing import CliRunner

from deskorg.cli import main
from deskorg.core.annotation import annotate_relations
from deskorg.core.scenefile import dumps_scene, parse_scenes
from deskorg.datasets.study import study_path
from deskorg.models.persistence import read_meta


@pytest.fixture(scope="module")
def p01_model(tmp_path_factory):
    path = tmp_path_factory.mktemp("m") / "p01.model"
    r = CliRunner().invoke(main, ["train", str(study_path()), "--model", "forest", "--modalities", "HV",
                                  "--person", "p01", "--seed", "3", "-o", str(path)])
    assert r.exit_code == 0, r.output
    return path


@pytest.fixture(scope="module")
def new_desks(tmp_path_factory):
    scenes = parse_scenes(study_path().read_text().splitlines())
    path = tmp_path_factory.mktemp("d") / "new.jsonl"
    # p01's own desks, unplaced: realisable relations are known to exist for them.
    path.write_text("".join([dumps_scene(s.unplaced()) + "\n" for s in scenes if s.person == "p01"][:10]))
    return path


def test_train_tailored_records_what_it_learned_from(p01_model):
    meta = read_meta(p01_model)
    assert meta["model"] == "forest" and meta["modalities"] == "HV" and meta["k"] == 7
    assert meta["params"]["random_state"] == 3
    assert meta["state"]["n_scenes"] == 30


def test_train_unknown_person_lists_the_known_ones(tmp_path):
    r = CliRunner().invoke(main, ["train", str(study_path()), "--person", "p99", "-o", str(tmp_path / "m")])
    assert r.exit_code == 2
    assert "--person 'p99': no scenes of that person" in r.output and "p01, p02" in r.output
    assert not (tmp_path / "m").exists()


@pytest.mark.slow
def test_organize_writes_placed_scenes_with_relations_and_pictures(p01_model, new_desks, tmp_path):
    out, pics = tmp_path / "out.jsonl", tmp_path / "pics"
    r = CliRunner().invoke(main, ["organize", "--model-file", str(p01_model), str(new_desks), "-o", str(out),
                                  "--png", str(pics), "--decode", "study"])
    assert r.exit_code == 0, r.output
    assert "conflicts met" in r.output and "study decoding" in r.output
    got = parse_scenes(out.read_text().splitlines())
    src = parse_scenes(new_desks.read_text().splitlines())
    assert [s.scene for s in got] == [s.scene for s in src]
    for s in got:
        assert s.placed and s.relations is not None
        assert annotate_relations(s) == s.relations
    assert sorted(p.name for p in pics.glob("*.png")) == sorted(f"{s.scene}.png" for s in src)


def test_organize_in_a_pipe(p01_model, new_desks):
    first = new_desks.read_text().splitlines()[0]
    r = CliRunner().invoke(main, ["organize", "--model-file", str(p01_model), "-"], input=first + "\n")
    assert r.exit_code == 0, r.stderr
    (s,) = parse_scenes(r.stdout.splitlines())
    assert s.placed and json.loads(first)["scene"] == s.scene
    assert "conflicts met" in r.stderr and "conflicts" not in r.stdout


def test_organize_names_the_missing_attribute_and_objects(p01_model, tmp_path):
    line = json.loads(study_path().read_text().splitlines()[0])
    for o in line["objects"]:
        if o["id"] in ("o2", "o5"):
            del o["weight"]
    bad = tmp_path / "bad.jsonl"
    bad.write_text(json.dumps(line) + "\n")
    out = tmp_path / "out.jsonl"
    r = CliRunner().invoke(main, ["organize", "--model-file", str(p01_model), str(bad), "-o", str(out)])
    assert r.exit_code == 2
    assert "objects o2, o5 have no weight, which modalities HV need" in r.output
    assert not out.exists()


def test_organize_wrong_k_names_the_any_k_model(p01_model, tmp_path):
    line = json.loads(study_path().read_text().splitlines()[0])
    line["objects"] = line["objects"][:5]
    del line["relations"]
    f = tmp_path / "five.jsonl"
    f.write_text(json.dumps(line) + "\n")
    r = CliRunner().invoke(main, ["organize", "--model-file", str(p01_model), str(f)])
    assert r.exit_code == 2 and "accepts only 7" in r.output and "forest-anyk" in r.output


def test_random_and_anyk_models_through_the_cli(tmp_path, new_desks):
    for model in ("random", "forest-anyk"):
        path = tmp_path / f"{model}.model"
        r = CliRunner().invoke(main, ["train", str(study_path()), "--model", model, "--modalities", "HUV",
                                      "--person", "p01", "-o", str(path)])
        assert r.exit_code == 0, r.output
        assert "tailored to p01" in r.output
        r = CliRunner().invoke(main, ["organize", "--model-file", str(path), str(new_desks)])
        assert r.exit_code == 0, r.stderr
        assert len(parse_scenes(r.stdout.splitlines())) == 10


def test_organize_refuses_a_file_that_is_not_a_model(tmp_path, new_desks):
    junk = tmp_path / "junk.model"
    junk.write_bytes(b"not a model")
    r = CliRunner().invoke(main, ["organize", "--model-file", str(junk), str(new_desks)])
    assert r.exit_code == 2 and "not a deskorg model file" in r.output


def test_train_without_person_is_generalized(tmp_path):
    path = tmp_path / "all.model"
    r = CliRunner().invoke(main, ["train", str(study_path()), "--model", "random", "-o", str(path)])
    assert r.exit_code == 0 and "generalized" in r.output
    assert read_meta(path)["state"]["n_scenes"] == 330


@pytest.mark.slow
def test_a_real_shell_pipe(p01_model, new_desks):
    import shutil
    import subprocess
    exe = shutil.which("deskorg") or str(__import__("pathlib").Path(sys.executable).with_name("deskorg"))
    text = "\n".join(new_desks.read_text().splitlines()[:2]) + "\n"
    done = subprocess.run(f"'{exe}' organize --model '{p01_model}' - | '{exe}' annotate -", shell=True,
                          input=text, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert [s.scene for s in parse_scenes(done.stdout.splitlines())] == ["p01-s01", "p01-s02"]


def _line(n=0):
    return json.loads(study_path().read_text().splitlines()[n])


def test_unplaceable_scene_stops_the_run_or_is_left_out_with_keep_going(p01_model, tmp_path):
    good, huge = _line(0), _line(1)
    for o in huge["objects"]:
        o["w"], o["d"] = 0.7, 0.4  # seven of these cannot share a 1.6 x 0.9 desk
    f = tmp_path / "in.jsonl"
    f.write_text(json.dumps(good) + "\n" + json.dumps(huge) + "\n")
    out = tmp_path / "out.jsonl"
    r = CliRunner().invoke(main, ["organize", "--model-file", str(p01_model), str(f), "-o", str(out)])
    assert r.exit_code == 2 and huge["scene"] in r.output and not out.exists()
    r = CliRunner().invoke(main, ["organize", "--model-file", str(p01_model), str(f), "-o", str(out), "--keep-going"])
    assert r.exit_code == 1 and f"1 scene left out (could not be laid out): {huge['scene']}" in r.output
    assert [s.scene for s in parse_scenes(out.read_text().splitlines())] == [good["scene"]]


def test_a_polygon_footprint_without_w_and_d_is_used(p01_model, tmp_path):
    line = _line(0)
    o = line["objects"][0]
    x, y, w, d = o.pop("x"), o.pop("y"), o.pop("w"), o.pop("d")
    o["x"], o["y"] = x, y
    o["polygon"] = [[x - w / 2, y - d / 2], [x + w / 2, y - d / 2], [x + w / 2, y + d / 2], [x - w / 2, y + d / 2]]
    f = tmp_path / "poly.jsonl"
    f.write_text(json.dumps(line) + "\n")
    r = CliRunner().invoke(main, ["organize", "--model-file", str(p01_model), str(f)])
    assert r.exit_code == 0, r.output
    (s,) = parse_scenes(r.stdout.splitlines())
    got = s.object(o["id"])
    assert got.polygon is None and abs(got.w - w) < 1e-9 and abs(got.d - d) < 1e-9


def test_a_bad_png_directory_fails_before_the_output_is_replaced(p01_model, new_desks, tmp_path):
    out = tmp_path / "organized.jsonl"
    out.write_text("keep me\n")
    blocker = tmp_path / "file"
    blocker.write_text("x")
    r = CliRunner().invoke(main, ["organize", "--model-file", str(p01_model), str(new_desks), "-o", str(out),
                                  "--png", str(blocker / "pics")])
    assert r.exit_code == 2 and "--png" in r.stderr and "Not a directory" in r.stderr
    assert out.read_text() == "keep me\n"


@pytest.mark.parametrize("how", ["foreign files", "empty name", "bad model", "fails while drawing"])
def test_organize_with_png_writes_both_outputs_or_neither(p01_model, new_desks, tmp_path, monkeypatch, how):
    # issue 24: -o was replaced before the --png folder was found unusable; a bad --model left an empty folder
    out, pics = tmp_path / "organized.jsonl", tmp_path / "pics"
    out.write_text("keep me\n")
    model = str(p01_model)
    if how == "foreign files":
        pics.mkdir()
        (pics / "holiday.jpg").write_text("mine")
    elif how == "bad model":
        model = str(tmp_path / "nosuch.model")
    elif how == "fails while drawing":
        import deskorg.render as render

        def full_disk(scene, path, title=None):
            raise OSError(28, "No space left on device", str(path))

        monkeypatch.setattr(render, "render_scene", full_disk)
    r = CliRunner().invoke(main, ["organize", "--model-file", model, str(new_desks), "-o", str(out),
                                  "--png", "" if how == "empty name" else str(pics)])
    assert r.exit_code == 2, r.output
    assert out.read_text() == "keep me\n"
    if how == "foreign files":
        assert "--png" in r.stderr and sorted(p.name for p in pics.iterdir()) == ["holiday.jpg"]
    else:
        assert not pics.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["organized.jsonl"] + (["pics"] if pics.exists()
                                                                                      else []))


def test_train_bad_modalities_fail_before_training(tmp_path):
    r = CliRunner().invoke(main, ["train", str(study_path()), "--modalities", "HXZ", "-o", str(tmp_path / "m")])
    assert r.exit_code == 2 and "'X', 'Z' is not a modality" in r.stderr and "training" not in r.stderr


def test_an_unresolved_scene_is_reported_with_its_cause(p01_model, new_desks, tmp_path, monkeypatch):
    # a decoder out of budget leaves pairs NONE/NONE in one quadrant; the error must say so, not only list pairs
    from dataclasses import replace

    import deskorg.organize.decoding as decoding
    from deskorg.core.domain import Relations

    real = decoding.decode

    def stuck(probs, scene, method, **kw):
        r = real(probs, scene, method, **kw)
        ids = scene.ids
        quad = {i: 1 for i in ids}
        rel = {(a, b): "NONE" for a in ids for b in ids if a != b}
        return replace(r, relations=Relations(quad=quad, dir=rel), conflicts=3, resolved=1)

    monkeypatch.setattr(decoding, "decode", stuck)
    out = tmp_path / "o.jsonl"
    r = CliRunner().invoke(main, ["organize", "--model-file", str(p01_model), str(new_desks), "-o", str(out)])
    assert r.exit_code == 2 and not out.exists()
    assert "could not resolve 2 of its 3 conflicts, so the scene cannot be laid out" in r.stderr
    assert r.stderr.startswith(f"error: {new_desks}: ")  # the file, as well as the scene


def test_train_stores_the_quadrant_budget(tmp_path):
    path = tmp_path / "m"
    r = CliRunner().invoke(main, ["train", str(study_path()), "--modalities", "V", "--person", "p01",
                                  "--quad-slack", "0.05", "-o", str(path)])
    assert r.exit_code == 0, r.output
    assert read_meta(path)["params"]["quad_slack"] == 0.05
    r = CliRunner().invoke(main, ["train", str(study_path()), "--person", "p01", "-o", str(tmp_path / "d")])
    assert r.exit_code == 0 and read_meta(tmp_path / "d")["params"]["quad_slack"] == 0.0
    r = CliRunner().invoke(main, ["train", str(study_path()), "--quad-slack", "2", "-o", str(tmp_path / "bad")])
    assert r.exit_code == 2 and "quad_slack 2.0: expected a number from 0 to 1" in r.stderr
    assert not (tmp_path / "bad").exists()


@pytest.fixture(scope="module")
def three_desks(tmp_path_factory):
    scenes = [s for s in parse_scenes(study_path().read_text().splitlines()) if s.person == "p01"][:3]
    path = tmp_path_factory.mktemp("t") / "three.jsonl"
    path.write_text("".join(dumps_scene(s) + "\n" for s in scenes))
    return path


def test_train_mln_warns_when_learning_stops_at_its_iteration_limit(three_desks, tmp_path):
    out = tmp_path / "m.model"
    r = CliRunner().invoke(main, ["train", str(three_desks), "--model", "mln", "--param", "max_iter=1",
                                  "-o", str(out)])
    assert r.exit_code == 0, r.output  # a warning, not a failure: the model is written
    assert read_meta(out)["state"]["converged"] is False
    warning = [line for line in r.stderr.splitlines() if line.startswith("warning:")]
    assert len(warning) == 1, r.stderr
    assert "without converging" in warning[0] and "--param max_iter=N (now 1)" in warning[0]
    assert str(out) in warning[0]
    assert "warning" not in r.stdout


def test_train_mln_that_converges_gives_no_warning(three_desks, tmp_path):
    out = tmp_path / "m.model"
    r = CliRunner().invoke(main, ["train", str(three_desks), "--model", "mln", "-o", str(out)])
    assert r.exit_code == 0, r.output
    assert read_meta(out)["state"]["converged"] is True
    assert "warning" not in r.output and "without converging" not in r.output


@pytest.mark.parametrize("spec, message", [
    ("nosuch=1", "no parameter nosuch"),
    ("modalities=H", "use --modalities instead"),
    ("max_iter", "expected MODEL.NAME=VALUE"),
    ("max_iter=0", "max_iter 0: expected an integer from 1"),
])
def test_train_param_refusals_write_nothing(three_desks, tmp_path, spec, message):
    out = tmp_path / "m.model"
    r = CliRunner().invoke(main, ["train", str(three_desks), "--model", "mln", "--param", spec, "-o", str(out)])
    assert r.exit_code == 2 and message in r.stderr, r.output
    assert not out.exists()
