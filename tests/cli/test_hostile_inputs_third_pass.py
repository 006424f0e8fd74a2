"""Issue 32, readers: the last hostile inputs.  Each is refused with exit status 2, the file (and the bound)
named, and nothing written; the refusal comes before any large allocation or quadratic work."""

from __future__ import annotations

import json
import time
import zipfile

import pytest
from click.testing import CliRunner

from deskorg.cli import main
from deskorg.core.scenefile import dumps_scene, write_scenes
from deskorg.datasets.simulate import simulate_synthetic


def _run(*args, input=None):
    return CliRunner().invoke(main, [str(a) for a in args], input=input)


def _refused(r, *names):
    assert r.exit_code == 2, r.output
    assert "Traceback" not in r.output, r.output
    for n in names:
        assert str(n) in r.output, f"{n} not named in:\n{r.output}"


@pytest.fixture(scope="module")
def scenes(tmp_path_factory):
    p = tmp_path_factory.mktemp("s") / "scenes.jsonl"
    write_scenes(simulate_synthetic(3, seed=2), p)
    return p


# ------------------------------------------------------------------------------ the MLN grounding bound
def _with_declared_objects(model, out, n: int) -> None:
    with zipfile.ZipFile(model) as z:
        meta, arrays = json.loads(z.read("meta.json")), z.read("arrays.npz")
    meta["state"]["mln"] = f"obj = {{{', '.join(f'O{i}' for i in range(n))}}}\n" + meta["state"]["mln"]
    with zipfile.ZipFile(out, "w") as z:
        z.writestr("meta.json", json.dumps(meta))
        z.writestr("arrays.npz", arrays)


def test_an_mln_model_declaring_100000_objects_is_refused_before_grounding(scenes, tmp_path):
    model = tmp_path / "mln.model"
    assert _run("train", scenes, "--model", "mln", "--modalities", "V", "-o", model).exit_code == 0
    hostile = tmp_path / "hostile.model"
    _with_declared_objects(model, hostile, 100_000)  # 10^10 dir blocks: 74.5 GiB before the bound
    t0 = time.perf_counter()
    r = _run("organize", scenes, "--model-file", hostile, "-o", tmp_path / "out.jsonl")
    _refused(r, hostile, "100,000 constants of type obj", "expected none")
    assert time.perf_counter() - t0 < 60 and not (tmp_path / "out.jsonl").exists()


def test_a_world_past_the_ground_atom_bound_is_refused_naming_the_bound(tmp_path):
    from deskorg.mln.ground import MAX_GROUND_ATOMS

    mln = tmp_path / "big.mln"
    mln.write_text(f"obj = {{{', '.join(f'O{i}' for i in range(5000))}}}\nnear(obj, obj)\nred(obj)\n"
                   "1.0 red(?a) ^ red(?b) => near(?a, ?b)\n")
    db = tmp_path / "e.db"
    db.write_text("red(O1)\n")
    r = _run("mln", "query", mln, db, "--query", "near", "-o", tmp_path / "q.txt")
    _refused(r, mln, f"{MAX_GROUND_ATOMS:,}", "50,005,000 ground atoms")
    assert not (tmp_path / "q.txt").exists()


# ------------------------------------------------------------------------------ haptics
def test_a_100000_column_measurements_header_is_refused_at_once(tmp_path):
    csv = tmp_path / "wide.csv"
    csv.write_text("id,mass_kg," + ",".join(f"c{i}" for i in range(100_000)) + "\no1,0.4\n")
    t0 = time.perf_counter()
    r = _run("haptics", csv, "-o", tmp_path / "h.jsonl")
    _refused(r, f"{csv}:1", "100,002 columns, expected at most 100")
    assert time.perf_counter() - t0 < 20  # was 84 s of CPU (a quadratic duplicate check)
    assert len(r.output) < 2000 and not (tmp_path / "h.jsonl").exists()


def test_unknown_columns_are_listed_with_a_count_not_in_full(tmp_path):
    csv = tmp_path / "many.csv"
    csv.write_text("id,mass_kg," + ",".join(f"c{i}" for i in range(90)) + "\no1,0.4\n")
    r = _run("haptics", csv)
    _refused(r, f"{csv}:1", "'c9' ... and 80 more")


@pytest.mark.parametrize("mass", ["0_4", "1_000", "_4"])
def test_a_number_with_an_underscore_is_refused_not_read_as_digits(tmp_path, mass):
    csv = tmp_path / "m.csv"
    csv.write_text(f"id,mass_kg\no1,{mass}\n")
    r = _run("haptics", csv, "-o", tmp_path / "h.jsonl")
    _refused(r, f"{csv}:2", f"mass_kg '{mass}'", "underscore")
    assert not (tmp_path / "h.jsonl").exists()


@pytest.mark.parametrize("mass", ["\u0660.4", "0.\uff14"])
def test_a_number_with_non_ascii_digits_is_refused_not_read_as_digits(tmp_path, mass):
    csv = tmp_path / "m.csv"  # float() reads Arabic-Indic and full-width digits as ASCII ones
    csv.write_text(f"id,mass_kg\no1,{mass}\n", encoding="utf-8")
    r = _run("haptics", csv, "-o", tmp_path / "h.jsonl")
    _refused(r, f"{csv}:2", f"mass_kg '{mass}'", "non-ASCII character")
    assert not (tmp_path / "h.jsonl").exists()


# ------------------------------------------------------------------------------ -o naming an input
def _model(scenes, tmp_path):
    m = tmp_path / "m.model"
    assert _run("train", scenes, "--model", "random", "-o", m).exit_code == 0
    return m


@pytest.mark.parametrize("make", [
    lambda s, t, m: (["annotate", "{in}", "-o", "{in}"], s),
    lambda s, t, m: (["haptics", "{in}", "-o", "{in}"], t / "m.csv"),
    lambda s, t, m: (["haptics", "{csv}", "--scene-file", "{in}", "-o", "{in}"], s),
    lambda s, t, m: (["train", "{in}", "--model", "random", "-o", "{in}"], s),
    lambda s, t, m: (["organize", "{in}", "--model-file", "{model}", "-o", "{in}"], s),
    lambda s, t, m: (["organize", "{scenes}", "--model-file", "{in}", "-o", "{in}"], m),
    lambda s, t, m: (["mln", "import", "{in}", "-o", "{in}"], t / "x.mln"),
    lambda s, t, m: (["mln", "learn", "{in}", "{db}", "--query", "q", "-o", "{in}"], t / "x.mln"),
    lambda s, t, m: (["mln", "query", "{mln}", "{in}", "--query", "q", "-o", "{in}"], t / "x.db"),
    lambda s, t, m: (["mln", "export", "--scenes", "{in}", "--db-out", "{in}"], s),
    lambda s, t, m: (["mln", "desk", "--formulas", "{in}", "-o", "{in}"], t / "x.mln"),
    lambda s, t, m: (["render", "{in}", "-o", "{dir}"], t / "pics" / "s.jsonl"),
], ids=["annotate", "haptics", "haptics --scene-file", "train", "organize", "organize --model-file", "mln import",
        "mln learn", "mln query", "mln export", "mln desk", "render -o DIR holding the input"])
def test_an_output_naming_an_input_is_refused_and_the_input_kept(make, scenes, tmp_path):
    model = _model(scenes, tmp_path)
    (tmp_path / "m.csv").write_text("id,mass_kg\no1,0.4\n")
    (tmp_path / "x.mln").write_text("q(obj)\n1.0 q(?x)\n")
    (tmp_path / "x.db").write_text("q(A)\n")
    (tmp_path / "pics").mkdir()
    (tmp_path / "pics" / "s.jsonl").write_bytes(scenes.read_bytes())
    argv, path = make(scenes, tmp_path, model)
    # the same file under another name: ./NAME, as a user types it
    alias = str(path.parent / "." / path.name)
    before = path.read_bytes()
    args = [a.format(**{"in": path if i == argv.index("{in}") else alias, "model": model, "scenes": scenes,
                        "csv": tmp_path / "m.csv", "db": tmp_path / "x.db", "mln": tmp_path / "x.mln",
                        "dir": path.parent}) for i, a in enumerate(argv)]
    r = _run(*args)
    _refused(r, path.name, "is the input" if "render" not in argv else "holds the input")
    assert path.read_bytes() == before


def test_two_outputs_naming_one_file_are_refused(scenes, tmp_path):
    r = _run("mln", "export", "--model-file", _model(scenes, tmp_path), "--scenes", scenes,
             "--mln-out", tmp_path / "x", "--db-out", tmp_path / "x")
    _refused(r, "also given as --mln-out")
    assert not (tmp_path / "x").exists()


def test_an_empty_output_name_is_refused(scenes, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for args in (["render", scenes, "-o", ""], ["annotate", scenes, "-o", ""], ["evaluate", scenes, "-o", ""]):
        r = _run(*args)
        assert r.exit_code == 2 and "empty name" in r.output, r.output
    assert sorted(p.name for p in tmp_path.iterdir()) == []


# ------------------------------------------------------------------------------ JSON and ids
def _line(**top) -> str:
    return json.dumps(json.loads(dumps_scene(simulate_synthetic(1, seed=5)[0])) | top)


def test_a_key_given_twice_is_refused_with_the_key_and_line(tmp_path):
    p = tmp_path / "dup.jsonl"
    second = _line().replace('"person"', '"scene": "other", "person"', 1)
    p.write_text(_line() + "\n" + second + "\n")
    r = _run("annotate", p, "-o", tmp_path / "a.jsonl")
    _refused(r, f"{p}:2", "key 'scene' is given twice")
    assert not (tmp_path / "a.jsonl").exists()


def test_a_key_given_twice_in_a_multi_line_json_file_names_its_line(tmp_path):
    from deskorg.core.reading import load_json
    from deskorg.errors import SceneFileError

    with pytest.raises(SceneFileError, match=r"^c.json:4: key 'id' is given twice"):
        load_json('[\n {"id": 1,\n  "name": "cup",\n  "id": 2}\n]\n', "c.json")


@pytest.mark.parametrize("bad", ["o\u0000x", "o\u001bx", "o\u202ex"])
def test_an_object_id_with_a_control_character_is_refused(tmp_path, bad):
    raw = json.loads(_line())
    raw["objects"][0]["id"] = bad
    raw.pop("relations")
    p = tmp_path / "ctl.jsonl"
    p.write_text(json.dumps(raw) + "\n")
    r = _run("mln", "export", "--scenes", p, "--no-truth", "--db-out", tmp_path / "x.db")
    _refused(r, f"{p}:1", f"U+{ord(bad[1]):04X}")
    assert not (tmp_path / "x.db").exists()


def test_mln_export_writes_distinct_constants_for_ids_pracmln_cannot_take(tmp_path):
    raw = json.loads(_line())
    raw.pop("relations")
    raw["objects"][0]["id"], raw["objects"][1]["id"] = "o.x", "o_x"  # both were written O_x
    p = tmp_path / "s.jsonl"
    p.write_text(json.dumps(raw) + "\n")
    r = _run("mln", "export", "--scenes", p, "--no-truth", "--db-out", tmp_path / "x.db")
    assert r.exit_code == 0, r.output
    consts = {line.split("(")[1].split(",")[0] for line in (tmp_path / "x.db").read_text().splitlines()}
    assert "O_x" in consts and any(c.startswith("O_x--") for c in consts)


# ------------------------------------------------------------------------------ long refusals
def test_a_model_file_of_10000_members_is_refused_in_one_short_line(tmp_path):
    p = tmp_path / "many.model"
    with zipfile.ZipFile(p, "w") as z:
        for i in range(10_000):
            z.writestr(f"member-{i:05d}-" + "x" * 90, b"")
    r = _run("explain", p)
    _refused(r, p, "... and 9,990 more")
    assert max(len(line) for line in r.output.splitlines()) < 2000  # was 1.09 MB


@pytest.mark.parametrize("args, named", [
    (["power", "--participants", "1_0", "-o", "{tmp}/p"], "--participants '1_0'"),
    (["power", "--participants", ",".join(["3"] * 100_000), "-o", "{tmp}/p"], "3 given more than once"),
    (["evaluate", "--protocol", "noise", "--noise-levels", "0_5", "-o", "{tmp}/e"], "--noise-levels '0_5'"),
    (["perceive", "x.png", "--desk-size", "1_6x0.9", "-o", "{tmp}/s.jsonl"], "--desk-size '1_6x0.9'"),
    (["simulate-robot", "{tmp}/plan.json", "--size", "480x3_20", "--frames", "{tmp}/f"], "--size '480x3_20'"),
    (["simulate-robot", "{tmp}/plan.json", "--size", "0x320", "--frames", "{tmp}/f"], "--size '0x320'"),
    # a WxH with an empty part is not two numbers (6793b7c refused these; skipping blank parts took them)
    (["simulate-robot", "{tmp}/plan.json", "--size", "480xx320", "--frames", "{tmp}/f"], "--size '480xx320'"),
    (["perceive", "x.png", "--desk-size", "1.6xx0.9", "-o", "{tmp}/s.jsonl"], "--desk-size '1.6xx0.9'"),
    # click's own integer and float options read 1_0 as 10 too (cli._common.plain_number_options)
    (["simulate", "synthetic", "--scenes", "1_0", "-o", "{tmp}/s.jsonl"], "'--scenes': '1_0'"),
    (["simulate", "study", "--participants", "1_1", "-o", "{tmp}/s.jsonl"], "'--participants': '1_1'"),
    (["simulate", "synthetic", "--noise", "0_05", "-o", "{tmp}/s.jsonl"], "'--noise': '0_05'"),
    (["power", "--alpha", "0_05", "-o", "{tmp}/p"], "'--alpha': '0_05'"),
    # and Arabic-Indic or full-width digits as ASCII ones
    (["simulate", "synthetic", "--scenes", "\u0661\u0660", "-o", "{tmp}/s.jsonl"], "non-ASCII character"),
    (["power", "--participants", "3,\uff16", "-o", "{tmp}/p"], "U+FF16"),
])
def test_options_with_underscored_or_repeated_numbers_are_refused_at_once(tmp_path, args, named):
    t0 = time.perf_counter()
    r = _run(*[a.format(tmp=tmp_path) for a in args])
    _refused(r, named)
    assert time.perf_counter() - t0 < 20 and sorted(tmp_path.iterdir()) == []


def test_plan_and_simulate_robot_refuse_an_output_naming_an_input(scenes, tmp_path):
    one = tmp_path / "one.jsonl"
    one.write_text(scenes.read_text().splitlines()[0] + "\n")
    before = one.read_bytes()
    _refused(_run("plan", "--current", one, "--goal", one, "-o", one), "is the input")
    plan = tmp_path / "plan.json"
    plan.write_text("{}\n")
    _refused(_run("simulate-robot", plan, "--report", plan), "is the input")
    assert one.read_bytes() == before and plan.read_text() == "{}\n"


def test_train_and_evaluate_name_the_file_of_scenes_they_cannot_learn_from(tmp_path):
    raw = json.loads(_line())
    raw.pop("relations")
    for o in raw["objects"]:
        o.pop("x"), o.pop("y")
    p = tmp_path / "unplaced.jsonl"
    p.write_text(json.dumps(raw) + "\n" + json.dumps({**raw, "scene": "other"}) + "\n")
    _refused(_run("train", p, "-o", tmp_path / "m.model"), f"{p}: ", "neither relations nor positions")
    _refused(_run("evaluate", p, "-o", tmp_path / "ev"), f"{p}: ", "no relations to score against")
    assert not (tmp_path / "m.model").exists() and not (tmp_path / "ev").exists()


def test_plain_number_options_keep_ranges_and_help():
    import click

    from deskorg.cli._common import plain_number_options

    cmd = click.Command("c", params=[click.Option(["--n"], type=click.IntRange(1, 5)),
                                     click.Option(["--p"], type=click.FloatRange(0, 1, max_open=True)),
                                     click.Option(["--i"], type=int), click.Option(["--f"], type=float)],
                        callback=lambda **kw: click.echo(repr(sorted(kw.items()))))
    before = CliRunner().invoke(cmd, ["--help"]).output
    plain_number_options(plain_number_options(cmd))  # twice: the second changes nothing
    assert CliRunner().invoke(cmd, ["--help"]).output == before  # ranges and metavars as click shows them
    r = CliRunner().invoke(cmd, ["--n", "5", "--p", "0.5", "--i", "-3", "--f", "1e3"])
    assert r.exit_code == 0 and "('f', 1000.0), ('i', -3), ('n', 5), ('p', 0.5)" in r.output
    assert CliRunner().invoke(cmd, ["--n", "6"]).exit_code == 2  # the range still holds
    for opt in ("--n", "--p", "--i", "--f"):
        r = CliRunner().invoke(cmd, [opt, "1_0"])
        assert r.exit_code == 2 and "underscore" in r.output, (opt, r.output)
        r = CliRunner().invoke(cmd, [opt, "\u0661"])  # int() and float() read it as 1
        assert r.exit_code == 2 and "U+0661" in r.output, (opt, r.output)


def test_plain_number_options_reach_each_part_of_a_tuple_option():
    import click

    from deskorg.cli._common import plain_number_options

    cmd = click.Command("c", params=[click.Option(["--at"], type=(float, int, str))],
                        callback=lambda at: click.echo(repr(at)))
    before = CliRunner().invoke(cmd, ["--help"]).output
    plain_number_options(plain_number_options(cmd))
    assert CliRunner().invoke(cmd, ["--help"]).output == before
    r = CliRunner().invoke(cmd, ["--at", "0.5", "3", "a_b"])  # a text part may hold an underscore
    assert r.exit_code == 0 and "(0.5, 3, 'a_b')" in r.output, r.output
    for bad in (["0_5", "3", "x"], ["0.5", "1_0", "x"], ["0.5", "\u0663", "x"]):
        r = CliRunner().invoke(cmd, ["--at", *bad])
        assert r.exit_code == 2 and "not a plain number" in r.output, (bad, r.output)


def test_evaluate_people_of_other_digits_names_them_not_a_traceback(tmp_path):
    # '\u00b2'.isdigit() is true and int() raised a bare ValueError: a count is ASCII digits, else people's ids
    r = _run("evaluate", "--people", "\u00b2", "-o", tmp_path / "ev")
    _refused(r, "\u00b2 not in the data")
    assert not (tmp_path / "ev").exists()
