"""Issue 16, one test per row: what the scene reader and the shared input helpers refuse, warn about
and accept, through the Python API and through the CLI."""

from __future__ import annotations

import json
import os
import warnings

import pytest
from click.testing import CliRunner

from deskorg.cli import main
from deskorg.core.annotation import annotate, check_relations, relation_conflicts
from deskorg.core.files import atomic_dir, atomic_open, atomic_write_many
from deskorg.core.reading import InputWarning, load_json, read_text
from deskorg.core.scenefile import SceneFileError, dumps_scene, parse_scenes, read_scenes
from deskorg.datasets.simulate import simulate_synthetic


def _scene(**obj_changes):
    o = {"id": "cup", "color": "red", "shape": "cylinder", "size": "small", "weight": "light",
         "rigidity": "hard", "utility": 3, "x": 0.3, "y": 0.2, "w": 0.1, "d": 0.1}
    o.update(obj_changes)
    return {"scene": "s1", "desk": {"width": 1.6, "depth": 0.9},
            "objects": [o, {"id": "pen", "x": -0.3, "y": -0.2, "w": 0.02, "d": 0.15}]}


def _problems(raw) -> str:
    with pytest.raises(SceneFileError) as e:
        parse_scenes([json.dumps(raw) if not isinstance(raw, str) else raw], "f.jsonl")
    return str(e.value)


@pytest.mark.parametrize("value", ["Infinity", "-Infinity", "NaN", "1e400"])
def test_utility_infinity_or_nan_is_a_located_domain_error(value):
    line = json.dumps(_scene()).replace('"utility": 3', f'"utility": {value}')
    msg = _problems(line)
    assert msg.startswith("f.jsonl:1 scene s1 object cup: utility") and "integer from 1 to 7" in msg


def test_utf8_bom_is_accepted(tmp_path):
    p = tmp_path / "bom.jsonl"
    p.write_bytes(b"\xef\xbb\xbf" + json.dumps(_scene()).encode() + b"\n")
    [s] = read_scenes(p)
    assert s.object("cup").utility == 3


@pytest.mark.parametrize("poly, why", [
    ([[0, 0], [0.2, 0.2], [0.2, 0], [0, 0.2]], "self-intersection"),
    ([[0, 0], [0.1, 0.1], [0.2, 0.2]], "no area"),
    ([[0, 0], [0, 0], [0, 0]], "no area"),
])
def test_bow_tie_or_zero_area_polygon_is_refused(poly, why):
    raw = _scene()
    del raw["objects"][0]["w"], raw["objects"][0]["d"]
    raw["objects"][0]["polygon"] = poly
    msg = _problems(raw)
    assert "object cup: polygon is invalid" in msg and why in msg


def test_huge_footprint_does_not_fit_the_desk():
    msg = _problems(_scene(w=1e308, d=1e308))
    assert "object cup: footprint 1e+308 x 1e+308 does not fit the desk (1.6 x 0.9)" in msg
    # an unplaced object too: annotate/train/organize all read through here
    raw = _scene(w=2.0, d=0.1)
    del raw["objects"][0]["x"], raw["objects"][0]["y"]
    assert "does not fit the desk" in _problems(raw)
    # a long thin object fits when turned
    parse_scenes([json.dumps(_scene(w=0.1, d=1.2, x=0.0, y=0.0))])


def test_footprint_mostly_off_the_desk_warns_naming_the_object():
    with pytest.warns(InputWarning, match=r"object cup: footprint lies mostly off the desk \(\d+% outside\)"):
        [s] = parse_scenes([json.dumps(_scene(x=0.79, y=0.44, w=0.4, d=0.4))], "f.jsonl")
    assert s.object("cup").x == 0.79
    with warnings.catch_warnings():
        warnings.simplefilter("error", InputWarning)
        parse_scenes([json.dumps(_scene(x=0.7, y=0.0, w=0.2, d=0.1))])  # half on is on


def test_relations_naming_unknown_or_missing_objects_are_errors():
    s = simulate_synthetic(1, seed=3)[0]
    raw = json.loads(dumps_scene(s))
    first = raw["objects"][0]["id"]
    del raw["relations"]["quad"][first]
    assert f"relations.quad has no entry for {first!r}" in _problems(raw)
    raw = json.loads(dumps_scene(s))
    key = next(iter(raw["relations"]["dir"]))
    del raw["relations"]["dir"][key]
    assert f"relations.dir has no entry for {key!r} (1 of" in _problems(raw)
    raw = json.loads(dumps_scene(s))
    raw["relations"]["quad"]["ghost"] = 1
    assert "relations.quad names unknown object 'ghost'" in _problems(raw)


def _contradicting():
    s = simulate_synthetic(1, seed=3)[0]
    raw = json.loads(dumps_scene(s))
    a = raw["objects"][0]["id"]
    raw["relations"]["quad"][a] = raw["relations"]["quad"][a] % 4 + 1
    return s, raw, a


def test_relations_contradicting_positions_are_found_and_refused_or_recomputed():
    s, raw, a = _contradicting()
    [bad] = parse_scenes([json.dumps(raw)])
    conflicts = relation_conflicts(bad)
    assert conflicts == [f"quad of {a!r} is {raw['relations']['quad'][a]}, its centre is in quadrant "
                         f"{s.relations.quad[a]}"]
    assert relation_conflicts(s) == []
    with pytest.raises(SceneFileError, match=f"f.jsonl scene {s.scene}: relations contradict the positions"):
        check_relations([bad], "f.jsonl")
    fixed, n = check_relations([bad], "f.jsonl", recompute=True)
    assert n == 1 and fixed[0].relations == s.relations


def test_train_and_evaluate_refuse_contradicting_relations_annotate_replaces_them(tmp_path):
    s, raw, a = _contradicting()
    others = [{**json.loads(dumps_scene(x)), "scene": f"other{i}"} for i, x in enumerate(simulate_synthetic(6, seed=4))]
    f = tmp_path / "bad.jsonl"
    f.write_text("\n".join(json.dumps(r) for r in [raw] + others) + "\n")
    model = tmp_path / "m.model"
    r = CliRunner().invoke(main, ["train", str(f), "--model", "random", "-o", str(model)])
    assert r.exit_code == 2 and "relations contradict the positions" in r.output and not model.exists()
    r = CliRunner().invoke(main, ["train", str(f), "--model", "random", "-o", str(model), "--recompute-relations"])
    assert r.exit_code == 0 and "recomputed 1 relation labels" in r.output and model.exists()
    out = tmp_path / "res"
    r = CliRunner().invoke(main, ["evaluate", str(f), "--models", "random", "--modalities", "V", "-o", str(out)])
    assert r.exit_code == 2 and "relations contradict the positions" in r.output
    ann = tmp_path / "ann.jsonl"
    r = CliRunner().invoke(main, ["annotate", str(f), "-o", str(ann)])
    assert r.exit_code == 0 and "replaced 1 given relation labels" in r.output
    assert read_scenes(ann)[0].relations == s.relations


def test_near_miss_key_is_kept_with_a_did_you_mean_warning(tmp_path):
    raw = _scene()
    raw["objects"][0]["colour"] = raw["objects"][0].pop("color")
    raw["objects"][0]["utlity"] = 2
    raw["sceen"] = "typo"
    with pytest.warns(InputWarning) as rec:
        [s] = parse_scenes([json.dumps(raw)], "f.jsonl")
    msgs = [str(w.message) for w in rec]
    assert any("object cup: key 'colour'" in m and "did you mean 'color'?" in m for m in msgs)
    assert any("key 'utlity'" in m and "did you mean 'utility'?" in m for m in msgs)
    assert any("scene s1: key 'sceen'" in m and "did you mean 'scene'?" in m for m in msgs)
    assert s.object("cup").extra["colour"] == "red" and s.object("cup").color is None
    f = tmp_path / "t.jsonl"
    f.write_text(json.dumps(raw) + "\n")
    r = CliRunner().invoke(main, ["annotate", str(f), "-o", str(tmp_path / "o.jsonl")])
    assert r.exit_code == 0 and "warning: " in r.output and "did you mean 'color'?" in r.output


def test_an_id_with_a_space_is_refused_so_relation_keys_stay_readable():
    msg = _problems(_scene(id="my cup"))
    assert "id 'my cup' contains whitespace" in msg


def test_nan_utility_does_not_stop_the_whole_file_check():
    lines = [json.dumps(_scene()).replace('"utility": 3', '"utility": NaN'),
             json.dumps({**_scene(), "scene": "s2", "desk": {"width": -1, "depth": 1}})]
    with pytest.raises(SceneFileError) as e:
        parse_scenes(lines, "f.jsonl")
    assert [p.line for p in e.value.problems] == [1, 2]


def test_deep_nesting_is_a_located_error():
    msg = _problems('{"scene": "a", "objects": ' + "[" * 100_000 + "]" * 100_000 + "}")
    assert msg.startswith("f.jsonl:1: ") and "nested too deeply" in msg


def test_read_text_names_every_failure(tmp_path):
    with pytest.raises(SceneFileError, match="no file name given"):
        read_text("", "a scene file")
    with pytest.raises(SceneFileError, match="is a directory, expected a scene file"):
        read_text(tmp_path, "a scene file")
    with pytest.raises(SceneFileError, match="file not found"):
        read_text(tmp_path / "nope", "a scene file")
    p = tmp_path / "latin1.txt"
    p.write_bytes(b"ok\n\xe9t\xe9\n")
    with pytest.raises(SceneFileError, match=r"latin1.txt:2: not UTF-8 text"):
        read_text(p, "a scene file")
    p.write_bytes(b"x" * 100)
    with pytest.raises(SceneFileError, match="larger than 10 bytes"):
        read_text(p, "a scene file", max_bytes=10)
    with pytest.raises(SceneFileError, match=r"f:3: not valid JSON"):
        load_json("{\n\n  oops", "f")


# ---------------------------------------------------------------------------------------- outputs
def test_non_regular_output_targets_are_refused(tmp_path):
    target = tmp_path / "real.jsonl"
    target.write_text("keep\n")
    link = tmp_path / "link.jsonl"
    link.symlink_to(target)
    with pytest.raises(OSError, match="symbolic link"):
        with atomic_open(link) as fh:
            fh.write("x")
    assert link.is_symlink() and target.read_text() == "keep\n"
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    with pytest.raises(OSError, match="device, pipe or socket"):
        with atomic_open(fifo) as fh:
            fh.write("x")
    with pytest.raises(OSError, match="no output file name"):
        with atomic_open("") as fh:
            fh.write("x")
    f = tmp_path / "s.jsonl"
    f.write_text(dumps_scene(simulate_synthetic(1, seed=1)[0]) + "\n")
    r = CliRunner().invoke(main, ["annotate", str(f), "-o", str(link)])
    assert r.exit_code == 2 and "symbolic link" in r.output and target.read_text() == "keep\n"
    r = CliRunner().invoke(main, ["annotate", str(f), "-o", ""])
    assert r.exit_code == 2 and "Device or resource busy" not in r.output


def test_atomic_dir_swaps_in_whole_and_keeps_the_old_folder_on_failure(tmp_path):
    out = tmp_path / "pics"
    with atomic_dir(out) as d:
        (d / "a.png").write_bytes(b"1")
        (d / "b.png").write_bytes(b"1")
    assert sorted(p.name for p in out.glob("*.png")) == ["a.png", "b.png"]
    with pytest.raises(RuntimeError):
        with atomic_dir(out) as d:
            (d / "c.png").write_bytes(b"2")
            raise RuntimeError("half-way")
    assert sorted(p.name for p in out.glob("*.png")) == ["a.png", "b.png"]
    with atomic_dir(out) as d:  # a rerun replaces, never mixes
        (d / "c.png").write_bytes(b"3")
    assert sorted(p.name for p in out.glob("*.png")) == ["c.png"]
    assert [p.name for p in tmp_path.iterdir()] == ["pics"]  # no temporary left behind
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.docx").write_text("precious")
    with pytest.raises(OSError, match="holds 1 file deskorg did not write; refusing to replace it"):
        with atomic_dir(mine):
            pass
    assert (mine / "thesis.docx").read_text() == "precious"


def test_atomic_write_many_writes_all_or_none(tmp_path):
    a, b = tmp_path / "a.mln", tmp_path / "b.db"
    a.write_text("old a")
    blocker = tmp_path / "dir"
    blocker.mkdir()
    with pytest.raises(OSError):
        atomic_write_many([(a, "new a"), (blocker, "x")])
    assert a.read_text() == "old a" and sorted(p.name for p in tmp_path.iterdir()) == ["a.mln", "dir"]
    atomic_write_many([(a, "new a"), (b, b"new b")])
    assert a.read_text() == "new a" and b.read_bytes() == b"new b"


def test_render_failure_half_way_leaves_the_old_pictures(tmp_path, monkeypatch):
    scenes = [annotate(s) for s in simulate_synthetic(3, seed=2)]
    f = tmp_path / "s.jsonl"
    f.write_text("".join(dumps_scene(s) + "\n" for s in scenes))
    pics = tmp_path / "pics"
    assert CliRunner().invoke(main, ["render", str(f), "-o", str(pics)]).exit_code == 0
    before = {p.name: p.read_bytes() for p in pics.glob("*.png")}
    assert len(before) == 3
    import deskorg.cli.foundation as foundation

    calls = []

    def flaky(scene, path, title=None):
        calls.append(scene.scene)
        if len(calls) == 2:
            raise OSError(28, "No space left on device", str(path))  # a full disk: exit 2, not a bug
        path.write_bytes(b"new")

    monkeypatch.setattr(foundation, "render_scene", flaky)
    r = CliRunner().invoke(main, ["render", str(f), "-o", str(pics)])
    assert r.exit_code == 2 and {p.name: p.read_bytes() for p in pics.glob("*.png")} == before


def test_evaluate_refuses_a_folder_of_other_files_before_running(tmp_path):
    out = tmp_path / "results"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    r = CliRunner().invoke(main, ["evaluate", "--models", "random", "--modalities", "V", "-o", str(out)])
    assert r.exit_code == 2 and "holds 1 file deskorg did not write" in r.output and "fits in" not in r.output
    assert [p.name for p in out.iterdir()] == ["notes.txt"]


def test_the_readers_old_name_for_their_default_error_warns():
    import deskorg.core.reading as reading

    with pytest.warns(DeprecationWarning, match="SceneFileError"):
        assert reading.InputError is SceneFileError
    with pytest.raises(AttributeError):
        reading.NoSuchName  # noqa: B018
