"""Named places in the scene format, derived by annotate, predicted and laid out by `deskorg place`."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from deskorg.cli import main
from deskorg.core.annotation import annotate
from deskorg.core.scenefile import SceneFileError, dumps_scene, parse_scenes
from deskorg.semantic.desk import DeskPlacer, lay_out

PLACES = [{"name": "pen cup", "kind": "container", "footprint": {"x": 0.6, "y": 0.25, "w": 0.1, "d": 0.1}},
          {"name": "left", "kind": "region", "footprint": {"x": -0.5, "y": 0.0, "w": 0.5, "d": 0.6}},
          {"name": "drawer", "kind": "off-desk"}]


def _scene(sid, objects, places=PLACES):
    return json.dumps({"scene": sid, "desk": {"width": 1.6, "depth": 0.8}, "places": places, "objects": objects})


TRAIN = [
    _scene("a", [{"id": "o1", "name": "ballpoint pen", "x": 0.6, "y": 0.25, "w": 0.01, "d": 0.14},
                 {"id": "o2", "name": "granola bar", "place": "drawer"},
                 {"id": "o3", "name": "coffee mug", "x": -0.5, "y": 0.1, "w": 0.08, "d": 0.08}]),
    _scene("b", [{"id": "o1", "name": "pencil", "x": 0.61, "y": 0.24, "w": 0.01, "d": 0.17},
                 {"id": "o2", "name": "chocolate bar", "place": "drawer"},
                 {"id": "o3", "name": "water bottle", "x": -0.4, "y": -0.1, "w": 0.07, "d": 0.07}]),
]
NEW = _scene("new", [{"id": "n1", "name": "fountain pen", "w": 0.012, "d": 0.14},
                     {"id": "n2", "name": "crackers", "w": 0.1, "d": 0.15},
                     {"id": "n3", "name": "tea cup", "w": 0.08, "d": 0.08},
                     {"id": "n4", "name": "potato chips", "w": 0.06, "d": 0.04}])


def test_places_round_trip_and_annotate_derives_them():
    s = annotate(parse_scenes([TRAIN[0]], "t.jsonl")[0])
    assert [o.place for o in s.objects] == ["pen cup", "drawer", "left"]
    assert set(s.relations.quad) == {"o1", "o3"}  # the drawer's granola bar has no position, so no quadrant
    again = parse_scenes([dumps_scene(s)], "again.jsonl")[0]
    assert again.places == s.places and again.objects == s.objects and again.relations == s.relations


@pytest.mark.parametrize("places, objects, message", [
    (PLACES, [{"id": "o1", "place": "shelf"}], "object o1: place 'shelf' is not one of the scene's places"),
    (PLACES, [{"id": "o1", "place": "drawer", "x": 0, "y": 0, "w": 0.1, "d": 0.1}], "place 'drawer' is off the desk"),
    ([{"name": "shelf", "kind": "cupboard"}], [{"id": "o1"}], "kind 'cupboard' is not one of region, container"),
    ([{"name": "x", "kind": "off-desk", "footprint": {"x": 0, "y": 0, "w": 1, "d": 1}}], [{"id": "o1"}],
     "an off-desk place has no footprint"),
    ([{"name": "x", "footprint": {"x": 5, "y": 0, "w": 1, "d": 1}}], [{"id": "o1"}], "is off the desk"),
    ([{"name": "x"}, {"name": "x"}], [{"id": "o1"}], "'x' appears twice"),
    (None, [{"id": "o1", "place": "drawer"}], "none: the scene has no places"),
])
def test_bad_places_are_located(places, objects, message):
    line = {"scene": "s", "desk": {"width": 1.6, "depth": 0.8}, "objects": objects}
    if places is not None:
        line["places"] = places
    with pytest.raises(SceneFileError) as e:
        parse_scenes([json.dumps(line)], "p.jsonl")
    assert any(str(p).startswith("p.jsonl:1 scene s") and message in str(p) for p in e.value.problems), \
        e.value.problems


def test_new_objects_go_where_similar_things_went_and_inside_their_place(tmp_path, monkeypatch):
    monkeypatch.setenv("DESKORG_CACHE_DIR", str(tmp_path))
    train = parse_scenes(TRAIN, "train.jsonl")
    new = parse_scenes([NEW], "new.jsonl")[0]
    placer = DeskPlacer().fit(train)
    assert placer.predict(new) == ["pen cup", "drawer", "left", "drawer"]
    out = lay_out(new, placer.predict(new))
    pen, crackers, cup, _ = out.objects
    assert (pen.x, pen.y) == (0.6, 0.25) and crackers.x is None and crackers.place == "drawer"
    left = out.places[1]
    assert left.contains(cup.x, cup.y)
    assert set(out.relations.quad) == {"n1", "n3"} and out.relations.quad["n3"] == 2


def test_the_place_command(tmp_path, monkeypatch):
    monkeypatch.setenv("DESKORG_CACHE_DIR", str(tmp_path / "cache"))
    (tmp_path / "train.jsonl").write_text("\n".join(TRAIN) + "\n")
    (tmp_path / "new.jsonl").write_text(NEW + "\n")
    out = tmp_path / "out.jsonl"
    r = CliRunner().invoke(main, ["place", str(tmp_path / "train.jsonl"), str(tmp_path / "new.jsonl"), "-o", str(out)])
    assert r.exit_code == 0, r.output
    assert "fountain pen -> pen cup" in r.output
    assert "the examples: sorts by" in r.output and "drawer: " in r.output
    placed = parse_scenes(out.read_text().splitlines(), "out.jsonl")[0]
    assert [o.place for o in placed.objects] == ["pen cup", "drawer", "left", "drawer"]
    bare = json.dumps({"scene": "s", "objects": [{"id": "o1", "name": "pen"}]})
    (tmp_path / "bare.jsonl").write_text(bare + "\n")
    r = CliRunner().invoke(main, ["place", str(tmp_path / "train.jsonl"), str(tmp_path / "bare.jsonl"), "-o",
                                  str(tmp_path / "x.jsonl")])
    assert r.exit_code == 2 and "scene s: has no places" in r.output and not (tmp_path / "x.jsonl").exists()
    assert f"{tmp_path / 'bare.jsonl'}: scene s" in r.output  # the file the scene came from
    # training scenes with no named place: the refusal names the training file
    r = CliRunner().invoke(main, ["place", str(tmp_path / "bare.jsonl"), str(tmp_path / "new.jsonl"), "-o",
                                  str(tmp_path / "x.jsonl")])
    assert r.exit_code == 2 and f"{tmp_path / 'bare.jsonl'}: no object of the training scenes" in r.output
    assert not (tmp_path / "x.jsonl").exists()


def test_the_docs_example_runs_as_written(tmp_path, monkeypatch):
    """docs/semantic.md's desk example: its files and commands, in order (the shell blocks, run here)."""
    import re
    import shlex
    from pathlib import Path

    monkeypatch.setenv("DESKORG_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.chdir(tmp_path)
    doc = (Path(__file__).resolve().parents[2] / "docs" / "semantic.md").read_text()
    section = doc[doc.index("## Named places on a desk"):doc.index("## Place learners")]
    outputs = []
    for block in re.findall(r"```bash\n(.*?)```", section, re.S):
        for name, body in re.findall(r"cat > (\S+) <<'EOF'\n(.*?)\nEOF\n", block, re.S):
            Path(name).write_text(body + "\n")
        for line in block.splitlines():
            if line.startswith("deskorg "):
                r = CliRunner().invoke(main, shlex.split(line)[1:])
                assert r.exit_code == 0, (line, r.output)
                outputs.append(r.output)
    assert "scene thursday: pen cup -> pen cup, fountain pen -> pen cup, crackers -> drawer" in outputs[1]
    assert "`scene thursday: pen cup -> pen cup, fountain pen -> pen cup, crackers -> drawer`" in section
    assert "learned from the 12 examples in ana.model" in " ".join(outputs[4].split()) and "drawer: " in outputs[5]
    # deskorg place, organize --places-from, then organize with the places the model file holds
    for out in ("ana-organised.jsonl", "ana-organised-2.jsonl", "ana-organised-3.jsonl"):
        organised = parse_scenes(Path(out).read_text().splitlines(), out)[0]
        assert organised.relations.dir[("n1", "cup")] == "IN" and organised.objects[2].x is None, out
        assert [o.place for o in organised.objects] == ["pen cup", "pen cup", "drawer"], out


def test_a_model_file_keeps_the_places_learned_and_explain_says_their_rules(tmp_path, monkeypatch):
    import zipfile

    monkeypatch.setenv("DESKORG_CACHE_DIR", str(tmp_path / "cache"))
    (tmp_path / "train.jsonl").write_text("\n".join(TRAIN) + "\n")
    (tmp_path / "new.jsonl").write_text(NEW + "\n")
    model = tmp_path / "m.model"
    r = CliRunner().invoke(main, ["train", str(tmp_path / "train.jsonl"), "--model", "forest-anyk", "--modalities",
                                  "S", "-o", str(model)])
    assert r.exit_code == 0, r.output
    with zipfile.ZipFile(model) as z:
        stored = json.loads(z.read("meta.json"))["places"]
    assert stored["names"] == ["ballpoint pen", "granola bar", "coffee mug", "pencil", "chocolate bar",
                               "water bottle"]
    assert stored["places"] == ["pen cup", "drawer", "left", "pen cup", "drawer", "left"]
    assert set(stored["rules"]) == {"pen cup", "drawer", "left"}
    r = CliRunner().invoke(main, ["explain", str(model), "--top", "2"])
    assert r.exit_code == 0, r.output
    said = r.output[r.output.index("places, each with its rule"):].splitlines()[1:]
    assert sorted(line.split(":")[0].strip() for line in said) == ["drawer", "left", "pen cup"]
    assert all(line.split(": ", 1)[1] == stored["rules"][line.split(":")[0].strip()] for line in said)
    # organize uses the model's places without --places-from: the new pen goes in the pen cup, the crackers
    # in the drawer (no coordinates), as the place learner fitted on the same examples says
    out = tmp_path / "out.jsonl"
    r = CliRunner().invoke(main, ["organize", str(tmp_path / "new.jsonl"), "--model-file", str(model), "-o", str(out)])
    assert r.exit_code == 0, r.output
    assert "named places (learned from the 6 examples in" in r.output
    placed = parse_scenes(out.read_text().splitlines(), "out.jsonl")[0]
    expected = DeskPlacer().fit(parse_scenes(TRAIN, "t.jsonl")).predict(parse_scenes([NEW], "n.jsonl")[0])
    assert [o.place for o in placed.objects] == expected == ["pen cup", "drawer", "left", "drawer"]
    assert placed.objects[1].x is None and (placed.objects[0].x, placed.objects[0].y) == (0.6, 0.25)


@pytest.mark.parametrize("damage, message", [
    (lambda p: p.update(names=p["names"][:-1]), "5 names but 6 places"),
    (lambda p: p.update(places="drawer"), "places is not a non-empty list of strings"),
    (lambda p: p.update(rules={"drawer": "snack"}), "rules is not one string per place"),
    (lambda p: p.update(learner="llm"), "learner 'llm' is not known"),
])
def test_a_damaged_place_learner_in_a_model_file_is_named(tmp_path, monkeypatch, damage, message):
    import zipfile

    from deskorg import load_model, make_model, save_model

    monkeypatch.setenv("DESKORG_CACHE_DIR", str(tmp_path / "cache"))
    m = make_model("forest-anyk", modalities="S").fit(parse_scenes(TRAIN, "t.jsonl"))
    assert m.places_ is not None and m.places_.rules_ is not None
    path = tmp_path / "m.model"
    save_model(m, path)
    assert load_model(path).places_.describe() == m.places_.describe()
    with zipfile.ZipFile(path) as z:
        meta, arrays = json.loads(z.read("meta.json")), z.read("arrays.npz")
    damage(meta["places"])
    bad = tmp_path / "bad.model"
    with zipfile.ZipFile(bad, "w") as z:
        z.writestr("meta.json", json.dumps(meta))
        z.writestr("arrays.npz", arrays)
    with pytest.raises(ValueError, match=f"damaged model file \\(places: {message}"):
        load_model(bad)


def test_the_desk_placer_uses_the_study_attributes_beside_the_names(encoder):
    # issue 30: named objects that carry the study's colour: the colour decides, not the name
    places = [{"name": "red tray", "kind": "off-desk"}, {"name": "blue tray", "kind": "off-desk"}]
    objs = [{"id": f"o{i}", "name": n, "color": c, "place": p}
            for i, (n, c, p) in enumerate([("mug", "red", "red tray"), ("stapler", "red", "red tray"),
                                           ("mug", "blue", "blue tray"), ("stapler", "blue", "blue tray"),
                                           ("notebook", "red", "red tray"), ("notebook", "blue", "blue tray")])]
    train = parse_scenes([_scene("t", objs, places)], "t.jsonl")
    new = parse_scenes([_scene("n", [{"id": "a", "name": "pen", "color": "blue"},
                                     {"id": "b", "name": "pen", "color": "red"}], places)], "n.jsonl")[0]
    placer = DeskPlacer(encoder=encoder).fit(train)
    assert placer.predict(new) == ["blue tray", "red tray"]
    assert placer.explanation() == "sorts by colour" and placer.describe()["blue tray"].startswith("blue things")
    # the attributes travel with the learner in a model file
    again = DeskPlacer.from_state(json.loads(json.dumps(placer.to_state())), encoder=encoder)
    assert again.predict(new) == ["blue tray", "red tray"]


def test_the_place_command_refuses_to_write_over_its_input(tmp_path, monkeypatch):
    monkeypatch.setenv("DESKORG_CACHE_DIR", str(tmp_path / "cache"))
    train = tmp_path / "train.jsonl"
    train.write_text("\n".join(TRAIN) + "\n")
    (tmp_path / "new.jsonl").write_text(NEW + "\n")
    r = CliRunner().invoke(main, ["place", str(train), str(tmp_path / "new.jsonl"), "-o", str(train)])
    assert r.exit_code != 0 and "is the input" in r.output
    assert train.read_text() == "\n".join(TRAIN) + "\n"
