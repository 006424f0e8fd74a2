"""Issue 16: one CLI vocabulary: --jobs checked, --model/--models both spelled, -o everywhere, exit 2."""

from __future__ import annotations

import json
from pathlib import Path

from click.testing import CliRunner

from deskorg.cli import main
from deskorg.datasets.study import study_path

MLN_DATA = Path(__file__).parents[1] / "mln" / "data" / "mln"


def test_negative_jobs_is_a_usage_error():
    for cmd in (["evaluate", "--jobs", "-5"], ["demo", "--jobs", "0"]):
        r = CliRunner().invoke(main, cmd)
        assert r.exit_code == 2 and "is not -1 (all cores) or a positive number" in r.output


def test_evaluate_takes_model_as_well_as_models(tmp_path):
    r = CliRunner().invoke(main, ["evaluate", str(study_path()), "--model", "nosuch", "-o", str(tmp_path / "r")])
    assert r.exit_code == 2 and "nosuch" in r.output


def test_mln_query_writes_to_o(tmp_path):
    mln, db = MLN_DATA / "smokers.mln", MLN_DATA / "smokers.db"
    r = CliRunner().invoke(main, ["mln", "query", str(mln), str(db), "--query", "Cancer"])
    assert r.exit_code == 0, r.output
    out = tmp_path / "answers.txt"
    r2 = CliRunner().invoke(main, ["mln", "query", str(mln), str(db), "--query", "Cancer", "-o", str(out)])
    assert r2.exit_code == 0 and out.read_text() == r.stdout and "Cancer(" in r.stdout


def test_organize_200_objects_on_a_small_desk_is_refused_in_seconds(tmp_path):
    import time

    model = tmp_path / "anyk.model"
    r = CliRunner().invoke(main, ["train", str(study_path()), "--model", "forest-anyk", "--person", "p01",
                                  "-o", str(model)])
    assert r.exit_code == 0, r.output
    base = json.loads(study_path().read_text().splitlines()[0])
    objs = [{**base["objects"][i % len(base["objects"])], "id": f"o{i}"} for i in range(200)]
    for o in objs:
        o.pop("x", None), o.pop("y", None)
    f = tmp_path / "crowd.jsonl"
    f.write_text(json.dumps({"scene": "crowd", "desk": {"width": 1.6, "depth": 0.9}, "objects": objs}) + "\n")
    big = [{**o, "w": 0.17, "d": 0.17} for o in objs[:55]]  # 1.59 m2 of footprints on a 1.44 m2 desk
    g = tmp_path / "huge.jsonl"
    g.write_text(json.dumps({"scene": "huge", "desk": {"width": 1.6, "depth": 0.9}, "objects": big}) + "\n")
    t = time.perf_counter()
    r = CliRunner().invoke(main, ["organize", "--model-file", str(model), str(g), "-o", str(tmp_path / "o.jsonl")])
    assert r.exit_code == 2 and "scene huge: the 55 footprints cover" in r.output and "cannot all fit" in r.output
    r = CliRunner().invoke(main, ["organize", "--model-file", str(model), str(f), "-o", str(tmp_path / "o.jsonl")])
    assert r.exit_code == 2 and "scene crowd: 200 objects, but this 'forest-anyk' model accepts 1 to" in r.output
    assert time.perf_counter() - t < 20 and not (tmp_path / "o.jsonl").exists()


# --- issue 25: one vocabulary (a model name is --model, a model file --model-file), one --param, one error style


def _p01_model(tmp_path):
    model = tmp_path / "p01.model"
    r = CliRunner().invoke(main, ["train", str(study_path()), "--model", "random", "--person", "p01", "-o", str(model)])
    assert r.exit_code == 0, r.output
    one = tmp_path / "one.jsonl"
    one.write_text(study_path().read_text().splitlines()[0] + "\n")
    return model, one


def test_a_model_file_is_model_file_and_the_old_spelling_still_works_with_a_warning(tmp_path):
    model, one = _p01_model(tmp_path)
    new = CliRunner().invoke(main, ["organize", "--model-file", str(model), str(one), "-o", str(tmp_path / "a.jsonl")])
    assert new.exit_code == 0, new.output and "deprecated" not in new.output
    old = CliRunner().invoke(main, ["organize", "--model", str(model), str(one), "-o", str(tmp_path / "b.jsonl")])
    assert old.exit_code == 0, old.output
    assert f"warning: --model {model} is deprecated and goes in deskorg 0.3.0; use --model-file" \
        in old.output
    assert (tmp_path / "a.jsonl").read_text() == (tmp_path / "b.jsonl").read_text()
    both = CliRunner().invoke(main, ["organize", "--model", str(model), "--model-file", str(model), str(one)])
    assert both.exit_code == 2 and "give --model-file once" in both.output
    help_text = CliRunner().invoke(main, ["organize", "--help"]).output
    assert "--model-file" in help_text and "--model " not in help_text


def test_param_is_model_dot_name_and_plain_name_where_one_model_runs(tmp_path):
    r = CliRunner().invoke(main, ["evaluate", "--models", "forest,random", "--param", "n_estimators=3",
                                  "-o", str(tmp_path / "r")])
    assert r.exit_code == 2 and "several models (forest, random); say which one, e.g. forest.n_estimators=3" in r.output
    r = CliRunner().invoke(main, ["evaluate", "--models", "random", "--param", "forest.n_estimators=3",
                                  "-o", str(tmp_path / "r")])
    assert r.exit_code == 2 and "model 'forest' is not one of the models run (random)" in r.output
    assert not (tmp_path / "r").exists()
    for spec in ("forest.n_estimators=4", "n_estimators=4"):
        out = tmp_path / spec.replace("=", "_")
        r = CliRunner().invoke(main, ["power", "--participants", "2", "--scenes", "4", "--objects", "4", "--compare",
                                      "V:HV", "--simulations", "1", "--jobs", "1", "--param", spec, "-o", str(out)])
        assert r.exit_code == 0, r.output
        assert json.loads((out / "power.json").read_text())["config"]["model_params"]["n_estimators"] == 4


def test_errors_have_one_style_with_suggestions():
    r = CliRunner().invoke(main, ["evalute"])
    assert r.exit_code == 2
    assert r.output.startswith("error: No such command 'evalute'. Did you mean 'evaluate'?")
    r = CliRunner().invoke(main, ["power", "--particpants", "3"], prog_name="deskorg")
    assert r.exit_code == 2 and r.output.startswith("error: No such option '--particpants'")
    assert "'--participants'" in r.output and "see 'deskorg power --help'" in r.output and "Usage:" not in r.output


def test_counts_are_pluralised(tmp_path):
    r = CliRunner().invoke(main, ["simulate", "study", "--participants", "1", "--scenes", "2", "-o",
                                  str(tmp_path / "s.jsonl")])
    assert "wrote 2 scenes for 1 study participant " in r.output
    r = CliRunner().invoke(main, ["annotate", str(tmp_path / "s.jsonl"), "-o", str(tmp_path / "a.jsonl")])
    assert "annotated 2 scenes" in r.output
    lines = (tmp_path / "s.jsonl").read_text().splitlines()
    (tmp_path / "one.jsonl").write_text(lines[0] + "\n")
    r = CliRunner().invoke(main, ["annotate", str(tmp_path / "one.jsonl"), "-o", str(tmp_path / "b.jsonl")])
    assert "annotated 1 scene ->" in r.output


# --- issue 32: one vocabulary, third pass (docs/format.md, "The command line")
def _leaf_commands():
    import click

    from deskorg.cli import LazyGroup, load_all

    load_all()
    ctx = click.Context(main)

    def walk(cmd, path):
        if isinstance(cmd, click.Group):
            for name in (cmd.list_commands(ctx) if isinstance(cmd, LazyGroup) else sorted(cmd.commands)):
                yield from walk(cmd.get_command(ctx, name), path + [name])
        else:
            yield " ".join(path), cmd

    return list(walk(main, []))


def test_every_option_of_every_command_has_help_and_takes_q():
    import click

    leaves = _leaf_commands()
    assert len(leaves) > 20
    for path, cmd in leaves:
        opts = [p for p in cmd.params if isinstance(p, click.Option) and not p.hidden]
        assert not [p.opts for p in opts if not p.help], f"deskorg {path}: options without help"
        assert any("-q" in p.opts for p in opts), f"deskorg {path} does not take -q"


def test_help_is_spelled_as_the_commands_are():
    import re

    for path, cmd in [("", main)] + _leaf_commands():
        text = CliRunner().invoke(main, [*path.split(), "--help"]).output
        assert not re.search(r"organis|generalis", text, re.I), f"deskorg {path} --help: {text}"


def test_explain_takes_model_file_and_the_positional_model_warns(tmp_path):
    model, _ = _p01_model(tmp_path)
    new = CliRunner().invoke(main, ["explain", "--model-file", str(model)])
    old = CliRunner().invoke(main, ["explain", str(model)])
    assert new.exit_code == 2 and old.exit_code == 2  # a random model has nothing to explain: same refusal
    assert "deprecated" not in new.output
    assert f"warning: explain {model} (a positional MODEL) is deprecated and goes in deskorg 0.3.0; " \
           f"use explain --model-file {model}" in old.output
    assert "Missing option '--model-file'" in CliRunner().invoke(main, ["explain"]).output


def test_mln_export_writes_stem_mln_and_db_and_the_old_options_warn(tmp_path):
    scenes = tmp_path / "s.jsonl"
    assert CliRunner().invoke(main, ["simulate", "synthetic", "--scenes", "3", "-o", str(scenes)]).exit_code == 0
    model = tmp_path / "m.model"
    assert CliRunner().invoke(main, ["train", str(scenes), "--model", "mln", "--modalities", "V",
                                     "-o", str(model)]).exit_code == 0
    r = CliRunner().invoke(main, ["mln", "export", "--model-file", str(model), "--scenes", str(scenes),
                                  "-o", str(tmp_path / "p01")])
    assert r.exit_code == 0, r.output
    assert "color(" in (tmp_path / "p01.db").read_text() and "dir(obj, obj, dir!)" in (tmp_path / "p01.mln").read_text()
    r = CliRunner().invoke(main, ["mln", "export", "--scenes", str(scenes), "-o", str(tmp_path / "only.db")])
    assert r.exit_code == 0 and (tmp_path / "only.db").exists() and not (tmp_path / "only.mln").exists()
    old = CliRunner().invoke(main, ["mln", "export", "--scenes", str(scenes), "--db-out", str(tmp_path / "old.db")])
    assert old.exit_code == 0 and "--db-out" in old.output and "goes in deskorg 0.3.0" in old.output
    assert (tmp_path / "old.db").read_text() == (tmp_path / "only.db").read_text()


def test_a_folder_output_left_out_warns_that_it_will_be_required(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = CliRunner().invoke(main, ["evaluate", "--models", "nosuch"])
    assert "leaving out -o (writing to results/) is deprecated and goes in deskorg 0.3.0" in r.output


def test_status_lines_are_not_wrapped_into_a_pipe_and_folders_have_one_slash(tmp_path):
    long = tmp_path / ("a-rather-long-folder-name-" * 4) / "scenes.jsonl"
    long.parent.mkdir()
    r = CliRunner().invoke(main, ["simulate", "synthetic", "--scenes", "2", "-o", str(long)])
    assert r.exit_code == 0 and f"-> {long}\n" in r.output  # one line however long
    model = tmp_path / "m.model"
    assert CliRunner().invoke(main, ["train", str(long), "--model", "random", "-o", str(model)]).exit_code == 0
    r = CliRunner().invoke(main, ["organize", str(long), "--model-file", str(model), "-o", str(tmp_path / "o.jsonl"),
                                  "--png", str(tmp_path / "pics") + "/"])
    assert r.exit_code == 0 and f"-> {tmp_path / 'pics'}/\n" in r.output and "//" not in r.output.replace("://", "")


def test_mln_learn_and_query_show_progress_through_the_cli(monkeypatch, tmp_path):
    # the engine prints nothing: it hands its loop over the databases to the CLI's progress wrapper
    import deskorg.cli.mln as cli_mln

    seen = []

    def recording(items, description, total=None):
        seen.append((description, total))
        yield from items

    monkeypatch.setattr(cli_mln, "progress", recording)
    mln, db = MLN_DATA / "smokers.mln", MLN_DATA / "smokers.db"
    r = CliRunner().invoke(main, ["mln", "learn", str(mln), str(db), "--query", "Cancer", "-o", str(tmp_path / "l")])
    assert r.exit_code == 0, r.output
    r = CliRunner().invoke(main, ["mln", "query", str(tmp_path / "l"), str(db), "--query", "Cancer"])
    assert r.exit_code == 0, r.output
    n = sum(1 for line in db.read_text().splitlines() if line.startswith("---")) + 1
    assert seen == [("grounding the databases", n), ("answering the databases", None)]
