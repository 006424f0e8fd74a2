import json

import pytest

from deskorg.core.domain import Desk, DeskObject, Relations, Scene
from deskorg.core.scenefile import (
    SceneFileError,
    dumps_scene,
    parse_scenes,
    read_scenes,
    write_scenes,
)

GOOD = {"scene": "p03-s12", "person": "p03", "desk": {"width": 1.6, "depth": 0.9},
        "objects": [{"id": "o1", "name": "mouse", "color": "black", "shape": "other", "size": "small",
                     "weight": "light", "rigidity": "hard", "utility": 6,
                     "x": 0.42, "y": -0.21, "w": 0.06, "d": 0.11, "sensor": {"cam": 2}}],
        "session": 7}


def test_round_trip_keeps_everything_including_unknown_keys(tmp_path):
    p = tmp_path / "s.jsonl"
    p.write_text(json.dumps(GOOD) + "\n\n")
    [s] = read_scenes(p)
    assert s.scene == "p03-s12" and s.person == "p03" and s.desk == Desk(1.6, 0.9)
    o = s.objects[0]
    assert (o.x, o.y, o.w, o.d, o.utility, o.color) == (0.42, -0.21, 0.06, 0.11, 6, "black")
    assert o.extra == {"sensor": {"cam": 2}}
    out = tmp_path / "out.jsonl"
    write_scenes([s], out)
    assert json.loads(out.read_text()) == {**GOOD, "objects": [GOOD["objects"][0]]}


def test_defaults_desk_and_optional_person_and_attributes():
    [s] = parse_scenes(['{"scene": "a", "objects": [{"id": "o1"}]}'])
    assert s.desk == Desk(1.0, 1.0) and s.person is None
    assert s.objects[0].color is None and not s.objects[0].placed


def test_relations_round_trip():
    s = Scene(scene="s", objects=(DeskObject(id="a", x=0.1, y=0.1, w=0.1, d=0.1),
                                  DeskObject(id="b", x=0.3, y=0.1, w=0.1, d=0.1)),
              relations=Relations(quad={"a": 1, "b": 1}, dir={("a", "b"): "W", ("b", "a"): "E"}))
    [back] = parse_scenes([dumps_scene(s)])
    assert back.relations == s.relations


def problems(lines):
    with pytest.raises(SceneFileError) as e:
        parse_scenes(lines, "scenes.jsonl")
    return [str(p) for p in e.value.problems]


def test_every_problem_is_reported_with_file_line_scene_object_field():
    bad_color = dict(GOOD, objects=[dict(GOOD["objects"][0], id="o4", color="purple")])
    bad_util = dict(GOOD, scene="p03-s13", objects=[dict(GOOD["objects"][0], utility=9)])
    msgs = problems([json.dumps(GOOD), json.dumps(bad_color), "{not json", json.dumps(bad_util)])
    assert msgs[0] == ("scenes.jsonl:2 scene p03-s12 object o4: color 'purple' is not one of "
                       "red, blue, black, green, yellow, other")
    assert msgs[1].startswith("scenes.jsonl:3: not valid JSON")
    assert msgs[2] == "scenes.jsonl:4 scene p03-s13 object o1: utility 9 is not an integer from 1 to 7"
    assert len(msgs) == 3


@pytest.mark.parametrize("obj, expected", [
    ({"id": "o1", "x": 0.1}, "y is missing: x and y come together"),
    ({"id": "o1", "x": 0.1, "y": 0.1}, "placed (has x, y) but has no footprint"),
    ({"id": "o1", "w": -1, "d": 0.1}, "w -1 must be positive"),
    ({"id": "o1", "x": "left", "y": 0}, "x 'left' is not a finite number"),
    ({"id": "o1", "x": 5, "y": 0, "w": 0.1, "d": 0.1}, "is off the desk"),
    ({"id": "o1", "utility": True}, "utility true is not an integer"),
    ({"id": "o1", "polygon": [[0, 0], [1]]}, "polygon is not a list of at least 3"),
    ({"name": "x"}, "id is missing"),
])
def test_object_field_problems(obj, expected):
    msgs = problems([json.dumps({"scene": "s", "objects": [obj]})])
    assert len(msgs) == 1 and expected in msgs[0] and msgs[0].startswith("scenes.jsonl:1 scene s")


def test_scene_level_problems():
    msgs = problems(['{"objects": [{"id": "a"}]}', '{"scene": "s", "objects": []}', '[1, 2]',
                     '{"scene": "t", "objects": [{"id": "a"}, {"id": "a"}]}',
                     '{"scene": "u", "desk": {"width": 0}, "objects": [{"id": "a"}]}',
                     '{"scene": "v", "objects": [{"id": "a"}]}', '{"scene": "v", "objects": [{"id": "a"}]}'])
    assert "scene is missing" in msgs[0]
    assert "objects [] is not a non-empty list" in msgs[1]
    assert "expected a JSON object" in msgs[2]
    assert "id 'a' appears twice" in msgs[3]
    assert "desk.width 0 is not a positive number" in msgs[4]
    assert "scene id 'v' already used on line 6" in msgs[5]


def test_bad_relations_are_reported():
    s = {"scene": "s", "objects": [{"id": "a"}, {"id": "b"}],
         "relations": {"quad": {"a": 5, "zz": 1}, "dir": {"a b": "UP", "a a": "E"}}}
    msgs = problems([json.dumps(s)])
    assert any("relations.quad 5 is not one of 1, 2, 3, 4" in m for m in msgs)
    assert any("unknown object 'zz'" in m for m in msgs)
    assert any("relations.dir['a b'] 'UP'" in m for m in msgs)
    assert any("'a a' is not 'A B'" in m for m in msgs)


def test_one_bad_object_field_is_one_problem_even_with_relations():
    # the relations that mention a bad (or off-desk) object must not each add a problem of their own
    s = {"scene": "s", "objects": [{"id": "a", "color": "purple"}, {"id": "b", "x": 9, "y": 0, "w": 1, "d": 1},
                                   {"id": "c"}],
         "relations": {"quad": {"a": 1, "b": 1, "c": 1},
                       "dir": {"a b": "E", "b a": "W", "a c": "E", "c a": "W", "b c": "E", "c b": "W"}}}
    msgs = problems([json.dumps(s)])
    assert len(msgs) == 2, msgs
    assert "color 'purple'" in msgs[0] and "off the desk" in msgs[1]


def test_read_errors_for_missing_and_non_utf8_files(tmp_path):
    with pytest.raises(SceneFileError, match="file not found"):
        read_scenes(tmp_path / "nope.jsonl")
    p = tmp_path / "latin1.jsonl"
    p.write_bytes(b'{"scene": "caf\xe9", "objects": [{"id": "a"}]}\n')
    with pytest.raises(SceneFileError, match="not UTF-8"):
        read_scenes(p)
    (tmp_path / "empty.jsonl").write_text("\n")
    with pytest.raises(SceneFileError, match="no scenes found"):
        read_scenes(tmp_path / "empty.jsonl")


def test_failed_write_leaves_previous_file_intact(tmp_path):
    p = tmp_path / "out.jsonl"
    p.write_text("previous\n")

    def scenes():
        yield Scene(scene="a", objects=(DeskObject(id="o"),))
        raise RuntimeError("boom")

    with pytest.raises(RuntimeError):
        write_scenes(scenes(), p)
    assert p.read_text() == "previous\n"
    assert [f.name for f in tmp_path.iterdir()] == ["out.jsonl"]  # no temp file left
