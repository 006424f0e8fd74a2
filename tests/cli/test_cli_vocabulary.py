"""Issue 16: one CLI vocabulary: --jobs checked, --model/--models both spelled, -o everywhere, exit 2."""

from __future__ import annotations

import json
from pathlib import Path

from click.testing import CliRunner

from deskorg.cli import main
from deskorg.core.datasets import study_path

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
    r = CliRunner().invoke(main, ["organize", "--model", str(model), str(g), "-o", str(tmp_path / "o.jsonl")])
    assert r.exit_code == 2 and "scene huge: the 55 footprints cover" in r.output and "cannot all fit" in r.output
    r = CliRunner().invoke(main, ["organize", "--model", str(model), str(f), "-o", str(tmp_path / "o.jsonl")])
    assert r.exit_code == 2 and "scene crowd: 200 objects, but this 'forest-anyk' model accepts 1 to" in r.output
    assert time.perf_counter() - t < 20 and not (tmp_path / "o.jsonl").exists()
