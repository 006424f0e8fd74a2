import json
import subprocess
import sys

import pytest
from click.testing import CliRunner

from deskorg.cli import main
from deskorg.core.scenefile import read_scenes


def run(*args, input=None):
    return CliRunner().invoke(main, list(args), input=input, catch_exceptions=False)


def test_help_lists_subcommands():
    r = run("--help")
    assert r.exit_code == 0
    for cmd in ("annotate", "simulate", "render", "demo"):
        assert cmd in r.output


@pytest.mark.slow
def test_simulate_annotate_render_round_trip(tmp_path):
    data = tmp_path / "syn.jsonl"
    assert run("simulate", "synthetic", "--scenes", "4", "--seed", "2", "-o", str(data)).exit_code == 0
    scenes = read_scenes(data)
    assert len(scenes) == 4
    # strip relations, re-annotate, and get them back
    raw = [json.loads(line) for line in data.read_text().splitlines()]
    for r in raw:
        del r["relations"]
    bare = tmp_path / "bare.jsonl"
    bare.write_text("\n".join(json.dumps(r) for r in raw) + "\n")
    out = tmp_path / "ann.jsonl"
    assert run("annotate", str(bare), "-o", str(out)).exit_code == 0
    assert [s.relations for s in read_scenes(out)] == [s.relations for s in scenes]
    pics = tmp_path / "pics"
    assert run("render", str(out), "-o", str(pics)).exit_code == 0
    assert sorted(p.name for p in pics.iterdir() if not p.name.startswith(".")) == [f"syn-s0{i}.png" for i in range(1, 5)]
    r = run("render", "-o", str(pics), "--compare", str(data), str(out), "--title", "A", "--title", "B")
    assert r.exit_code == 0 and (pics / "compare.png").exists()


def test_annotate_reads_stdin_and_writes_stdout():
    line = json.dumps({"scene": "s", "objects": [{"id": "a", "x": 0.2, "y": 0.2, "w": 0.1, "d": 0.1},
                                                 {"id": "b", "x": -0.2, "y": 0.2, "w": 0.1, "d": 0.1}]})
    r = run("annotate", "-", input=line + "\n")
    assert r.exit_code == 0
    out = json.loads(r.stdout)
    assert out["relations"]["quad"] == {"a": 1, "b": 2}


def test_bad_lines_give_one_message_each_and_nothing_is_written(tmp_path):
    good = {"scene": "p03-s11", "objects": [{"id": "o1", "x": 0.1, "y": 0.1, "w": 0.1, "d": 0.1}]}
    bad1 = {"scene": "p03-s12", "objects": [{"id": "o4", "color": "purple", "x": 0.1, "y": 0.1, "w": 0.1,
                                             "d": 0.1}]}
    bad2 = {"scene": "p03-s13", "objects": [{"id": "o2", "weight": 3}]}
    src = tmp_path / "scenes.jsonl"
    src.write_text("\n".join([json.dumps(good), json.dumps(bad1), "oops", json.dumps(bad2)]) + "\n")
    out = tmp_path / "out.jsonl"
    out.write_text("keep me\n")
    r = subprocess.run([sys.executable, "-m", "deskorg", "annotate", str(src), "-o", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert f"error: {src}:2 scene p03-s12 object o4: color 'purple' is not one of red, blue, black, green, " \
           "yellow, other" in lines
    assert any(line.startswith(f"error: {src}:3: not valid JSON") for line in lines)
    assert f"error: {src}:4 scene p03-s13 object o2: weight 3 is not one of light, heavy" in lines
    assert lines[-1] == "3 problems found; nothing was written."
    assert out.read_text() == "keep me\n"


def test_value_errors_are_reported_not_raised(tmp_path):
    r = CliRunner().invoke(main, ["render", "-o", str(tmp_path), "--compare", "a.jsonl", "--title", "x",
                                  "--title", "y", "--title", "z"])
    assert r.exit_code == 2 and "--title given 3 times" in r.stderr


def test_annotate_unplaced_names_the_file_and_every_scene(tmp_path):
    obj = {"id": "a", "w": 0.1, "d": 0.1}
    src = tmp_path / "new.jsonl"
    src.write_text("\n".join(json.dumps({"scene": f"s{i}", "objects": [obj]}) for i in (1, 2)) + "\n")
    out = tmp_path / "out.jsonl"
    r = CliRunner().invoke(main, ["annotate", str(src), "-o", str(out)])
    assert r.exit_code == 2 and not out.exists()
    assert f"{src} scene s1: object a not placed" in r.stderr and f"{src} scene s2: object a" in r.stderr


def test_render_says_when_objects_are_not_drawn(tmp_path):
    src = tmp_path / "new.jsonl"
    src.write_text(json.dumps({"scene": "s1", "objects": [{"id": "a", "w": 0.1, "d": 0.1}]}) + "\n")
    r = CliRunner().invoke(main, ["render", str(src), "-o", str(tmp_path / "pics")])
    assert r.exit_code == 0 and "unplaced objects" in r.stderr


def test_an_unwritable_output_is_a_clear_error_not_a_traceback(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    r = CliRunner().invoke(main, ["simulate", "synthetic", "--scenes", "1", "-o", str(blocker / "out.jsonl")])
    assert r.exit_code == 2 and isinstance(r.exception, SystemExit)  # exit 2, no traceback
    assert f"error: {blocker / 'out.jsonl'}: " in r.stderr and ".tmp" not in r.stderr


def test_a_negative_seed_is_refused_naming_the_option():
    r = CliRunner().invoke(main, ["simulate", "synthetic", "--scenes", "1", "--seed", "-5"])
    assert r.exit_code == 2 and "--seed" in r.output and "-5" in r.output
