"""Scenarios in the TidyBot schema: reading with located problems, `tidy`, and `deskorg tidy`."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from deskorg.cli import main
from deskorg.errors import SceneFileError
from deskorg.semantic.encoder import encoder_name
from deskorg.semantic.tidybot import benchmark_scenarios, parse_scenarios, tidy

GOOD = """\
- annotator_notes: Put fruit in the bowl and toys in the box.
  receptacles: [bowl, box]
  seen_placements:
  - [banana, bowl]
  - [apple, bowl]
  - [toy car, box]
  - [teddy bear, box]
  tags: [category]
  unseen_placements:
  - [pear, bowl]
  - [doll, box]
- receptacles: [bowl, box]
  seen_placements: [[banana, bowl], [toy car, box]]
  unseen_objects: [orange]
"""


def test_the_vendored_benchmark_has_its_672_placements():
    s = benchmark_scenarios()
    assert len(s) == 96 and sum(len(x.unseen_objects) for x in s) == 672
    assert all(x.answers is not None and len(x.answers) == len(x.unseen_objects) for x in s)


@pytest.mark.parametrize("text, where", [
    ("- receptacles: [a, b]\n  seen_placements: [[x, c]]\n  unseen_objects: [y]\n",
     "t.yml:2: scenario 1: seen_placements: receptacle 'c' is not one of the receptacles (a, b)"),
    ("- receptacles: [a]\n  unseen_objects: [y]\n", "t.yml:1: scenario 1: seen_placements: missing"),
    ("- receptacles: [a]\n  seen_placements: [[x, a]]\n  unseen_objects: [y]\n- 7\n",
     "t.yml:4: scenario 2: expected a mapping"),
    ("- receptacles: [a\n", "t.yml:2: not valid YAML"),
    ("- receptacles: [a, a]\n  seen_placements: [[x, a]]\n  unseen_objects: [y]\n",
     "t.yml:1: scenario 1: receptacles: a name is repeated"),
])
def test_bad_scenarios_are_located(text, where):
    with pytest.raises(SceneFileError) as e:
        parse_scenarios(text, "t.yml")
    assert any(str(p).startswith(where) for p in e.value.problems), e.value.problems


def test_tidy_scores_answers_and_never_reads_the_notes(encoder):
    scenarios = parse_scenarios(GOOD, "good.yml")
    r = tidy(scenarios, method="prototype", encoder=encoder)
    assert (r["correct"], r["total"], r["accuracy"]) == (2, 2, 1.0)
    first, second = r["scenarios"]
    assert [p["receptacle"] for p in first["predictions"]] == ["bowl", "box"]
    assert set(first["rules"]) == {"bowl", "box"} and "correct" not in second
    assert 0.5 < second["predictions"][0]["confidence"] <= 1
    # the notes say the opposite rule; the predictions do not change
    lying = parse_scenarios(GOOD.replace("fruit in the bowl and toys in the box", "fruit in the box"), "x.yml")
    assert tidy(lying, method="prototype", encoder=encoder)["scenarios"] == r["scenarios"]


def test_the_command_writes_predictions_and_refuses_bad_input(tmp_path, monkeypatch):
    monkeypatch.setenv("DESKORG_CACHE_DIR", str(tmp_path / "cache"))
    src = tmp_path / "s.yml"
    src.write_text(GOOD)
    out = tmp_path / "p.json"
    r = CliRunner().invoke(main, ["tidy", str(src), "-o", str(out), "--method", "nearest", "--rules"])
    assert r.exit_code == 0, r.output
    data = json.loads(out.read_text())
    assert data["method"] == "nearest" and data["total"] == 2 and len(data["scenarios"]) == 2
    assert data["encoder"]["name"] == encoder_name() and len(data["encoder"]["weights_sha256"]) == 64
    assert "scenario 1: bowl:" in r.output
    src.write_text("- receptacles: [a]\n  seen_placements: [[x, b]]\n  unseen_objects: [y]\n")
    r = CliRunner().invoke(main, ["tidy", str(src), "-o", str(out)])
    assert r.exit_code == 2 and "s.yml:2: scenario 1: seen_placements: receptacle 'b'" in r.output
    assert json.loads(out.read_text()) == data  # the earlier output is untouched
    src.write_text(GOOD)
    r = CliRunner().invoke(main, ["tidy", str(src), "--method", "nearest"])  # no -o: one stream, stdout
    assert r.exit_code == 0, r.stderr
    assert json.loads(r.stdout)["scenarios"] == data["scenarios"]


def test_balanced_assignment_respects_the_examples_shares():
    import numpy as np

    from deskorg.semantic.tidybot import balanced_assignment

    # three objects all likelier in "a", but the examples are 1 "a" : 2 "b", so "a" takes at most one (the surest)
    proba = np.array([[0.9, 0.1], [0.6, 0.4], [0.7, 0.3]])
    assert list(balanced_assignment(proba, ["a", "b"], ["a", "b", "b"])) == [0, 1, 1]
    assert list(proba.argmax(1)) == [0, 0, 0]


def test_combined_uses_the_shipped_weights_unless_told_to_choose_on_the_examples(encoder):
    from deskorg.errors import InvalidParameterError
    from deskorg.semantic.places import DEFAULT_WEIGHTS, MEMBERS, loo_weights

    scenarios = parse_scenarios(GOOD, "good.yml")
    r = tidy(scenarios, method="combined", encoder=encoder)
    assert r["method"] == "combined" and tuple(r["weights"].values()) == DEFAULT_WEIGHTS
    assert list(r["weights"]) == list(MEMBERS) and r["weights_from"] == "the TidyBot benchmark's seen placements"
    own = tidy(scenarios, method="combined", encoder=encoder, weights="examples")
    chosen, _ = loo_weights([([o for o, _ in s.seen], [p for _, p in s.seen], s.unseen_objects) for s in scenarios],
                            encoder=encoder)
    assert tuple(own["weights"].values()) == chosen and own["weights_from"] == "these scenarios' seen placements"
    # all the weight on one member is that member
    only_rule = tidy(scenarios, method="combined", encoder=encoder, weights=(0, 0, 0, 1))
    rule = tidy(scenarios, method="rule", encoder=encoder)
    assert [[p["receptacle"] for p in s["predictions"]] for s in only_rule["scenarios"]] == \
        [[p["receptacle"] for p in s["predictions"]] for s in rule["scenarios"]]
    with pytest.raises(InvalidParameterError, match="one per member"):
        tidy(scenarios, encoder=encoder, weights=(1, 0))
    with pytest.raises(InvalidParameterError, match="'examples' or None"):
        tidy(scenarios, encoder=encoder, weights="loo")


@pytest.mark.parametrize("text, where", [
    ("- recepticles: [a]\n  seen_placements: [[x, a]]\n  unseen_objects: [y]\n",
     "t.yml:1: scenario 1: recepticles: not a scenario key; did you mean 'receptacles'?"),
    ("- receptacles: [a]\n  seen_placements: [[x, a]]\n  unseen_objects: [y]\n  tagz: [colour]\n",
     "t.yml:4: scenario 1: tagz: not a scenario key; did you mean 'tags'?"),
    ("[]\n", "t.yml:1: expected a list of scenarios, found an empty list"),
    ("- receptacles: [a]\n  seen_placements: [[x, a]]\n  unseen_objects: []\n",
     "t.yml:3: scenario 1: unseen_objects: expected at least one object to place"),
    ("- receptacles: [a, b]\n  seen_placements: [[x, a], [x, b]]\n  unseen_objects: [y]\n",
     "t.yml:2: scenario 1: seen_placements: 'x' is placed in 'a' and again in 'b'"),
    ("- receptacles: [a, b]\n  seen_placements: [[x, a]]\n  unseen_placements: [[y, a], [y, b]]\n",
     "t.yml:3: scenario 1: unseen_placements: 'y' is placed in 'a' and again in 'b'"),
    ("- receptacles: [box, tray]\n  seen_placements: [[x, boxes]]\n  unseen_objects: [y]\n",
     "t.yml:2: scenario 1: seen_placements: receptacle 'boxes' is not one of the receptacles (box, tray); "
     "did you mean 'box'?"),
    ("- receptacles: [a]\n  receptacles: [b]\n  seen_placements: [[x, a]]\n  unseen_objects: [y]\n",
     "t.yml:2: scenario 1: receptacles: given twice (first at line 1)"),
])
def test_every_input_problem_is_refused_with_its_line_and_a_did_you_mean(text, where):
    with pytest.raises(SceneFileError) as e:
        parse_scenarios(text, "t.yml")
    assert any(str(p).startswith(where) for p in e.value.problems), [str(p) for p in e.value.problems]


def test_the_command_refuses_outputs_that_would_lose_work_and_writes_stdout(tmp_path, monkeypatch):
    monkeypatch.setenv("DESKORG_CACHE_DIR", str(tmp_path / "cache"))
    src = tmp_path / "s.yml"
    src.write_text(GOOD)
    # -o naming the input: refused, the input unchanged
    r = CliRunner().invoke(main, ["tidy", str(src), "-o", str(src)])
    assert r.exit_code != 0 and "is the input" in r.output and src.read_text() == GOOD
    # -o under a folder that does not exist: refused, no folder made
    r = CliRunner().invoke(main, ["tidy", str(src), "-o", str(tmp_path / "no" / "such" / "p.json")])
    assert r.exit_code != 0 and "does not exist" in r.output and not (tmp_path / "no").exists()
    # -o -: the predictions on standard output
    r = CliRunner().invoke(main, ["tidy", str(src), "-o", "-", "--method", "prototype", "-q"])
    assert r.exit_code == 0, r.output
    data = json.loads(r.stdout)
    assert data["method"] == "prototype" and data["total"] == 2
    # the default says per scenario what the examples support
    r = CliRunner().invoke(main, ["tidy", str(src), "-o", str(tmp_path / "e.json"), "--rules"])
    assert r.exit_code == 0, r.output
    first = json.loads((tmp_path / "e.json").read_text())["scenarios"][0]
    assert first["explanation"].startswith("sorts by") and "things like banana and apple" in first["rules"]["bowl"]
    assert "scenario 1: sorts by" in r.output


def test_alone_places_each_object_without_the_others_names(encoder):
    scenarios = parse_scenarios(GOOD, "good.yml")
    together = tidy(scenarios, encoder=encoder)
    alone = tidy(scenarios, encoder=encoder, alone=True)
    assert alone["alone"] is True and together["alone"] is False
    # alone, an object's prediction does not depend on which other objects are placed beside it
    one = parse_scenarios(GOOD.replace("  - [doll, box]\n", ""), "one.yml")
    a = tidy(one, encoder=encoder, alone=True)["scenarios"][0]["predictions"][0]
    assert a == alone["scenarios"][0]["predictions"][0]
    seen = []
    tidy(scenarios, encoder=encoder, progress=lambda items: (seen.append(len(items)), items)[1])
    assert seen == [2]


_LOADED_INSIDE = """
import os, sys
import numpy  # the BLAS numpy links is loaded before the limit
from threadpoolctl import threadpool_info
from deskorg.cli.tidy import _one_blas_thread
assert "scipy" not in sys.modules
before = os.environ.get("OPENBLAS_NUM_THREADS")
with _one_blas_thread():
    import scipy.linalg  # scipy's own OpenBLAS, first loaded inside (as scikit-learn loads it for --method forest)
    inside = sorted((i["filepath"], i["num_threads"]) for i in threadpool_info() if i["user_api"] == "blas")
print(len(inside), *(n for _, n in inside), before == os.environ.get("OPENBLAS_NUM_THREADS"))
"""


@pytest.mark.skipif((__import__("os").cpu_count() or 1) < 2, reason="one core: every library's default is one thread")
def test_the_cli_limit_holds_for_a_blas_library_first_loaded_inside_it(tmp_path):
    # threadpoolctl limits only the libraries already loaded: scipy's OpenBLAS, loaded inside, ran on every core
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if not k.endswith("_NUM_THREADS") and k != "DESKORG_THREADS"}
    r = subprocess.run([sys.executable, "-c", _LOADED_INSIDE], env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    count, *threads, restored = r.stdout.split()
    if int(count) < 2:
        pytest.skip("scipy shares numpy's BLAS here: nothing is loaded inside")
    assert threads == ["1"] * int(count)
    assert restored == "True"  # the variables are put back as they were
