"""Haptic annotators: stiffness -> rigidity, mass or judgments -> weight, merged into scenes."""

from __future__ import annotations

import pytest

from deskorg.core.domain import DeskObject, Scene
from deskorg.core.scenefile import SceneFileError, dumps_scene, parse_scenes
from deskorg.perceive.haptics import (
    annotate_haptics,
    haptics_scene,
    merge_haptics,
    parse_measurements,
)

CSV = """id,name,force_n,displacement_mm,mass_kg,judgment,person
o1,,4.0,1.0,0.40,,
o2,,1.0,5.0,0.05,,
o3,,3.0,0.5,0.30,heavy,p01
o3,,,,,heavy,p02
o3,,,,,light,p03
o4,,0.5,4.0,0.02,,
,Mug,6.0,1.5,,light,p01
"""


def _scene():
    objs = [DeskObject(id=f"o{i}", name=f"object {i}", color="red", x=0.1 * i - 0.3, y=0.1, w=0.05, d=0.05,
                       extra={"confidence": {"color": 0.9, "shape": 0.6}, "low_confidence": ["shape"]})
            for i in range(1, 5)]
    objs.append(DeskObject(id="o5", name="mug", x=-0.5, y=-0.2, w=0.09, d=0.09))
    objs.append(DeskObject(id="o6", name="pencil", x=0.5, y=-0.2, w=0.1, d=0.01))
    return Scene(scene="photo", objects=tuple(objs))


def test_rigidity_splits_at_the_median_stiffness_and_weight_from_mass_or_votes():
    rows = parse_measurements(CSV, "m.csv")
    ann = annotate_haptics(rows)
    k = {key[1]: h.stiffness for key, h in ann.items()}
    assert k == {"o1": 4.0, "o2": 0.2, "o3": 6.0, "o4": 0.125, "name:mug": 4.0}
    # median of (4, 0.2, 6, 0.125, 4) = 4: objects at or above are hard
    rig = {key[1]: h.rigidity for key, h in ann.items()}
    assert rig == {"o1": "hard", "o2": "soft", "o3": "hard", "o4": "soft", "name:mug": "hard"}
    w = {key[1]: h.weight for key, h in ann.items()}
    # o3: 2 of 3 people say heavy (the votes win over the mass); the mug: its one vote
    assert w == {"o1": "heavy", "o2": "light", "o3": "heavy", "o4": "light", "name:mug": "light"}
    o3 = ann[(None, "o3")]
    assert o3.confidence["weight"] == pytest.approx(2 / 3, abs=1e-3) and o3.mass == 0.3
    # on the threshold: no confidence margin
    assert ann[(None, "o1")].confidence["rigidity"] == 0.5


def test_given_thresholds_override_median_and_default_mass():
    rows = parse_measurements(CSV, "m.csv")
    ann = annotate_haptics(rows, rigidity_threshold=0.15, mass_threshold=0.5)
    assert ann[(None, "o2")].rigidity == "hard" and ann[(None, "o4")].rigidity == "soft"
    assert ann[(None, "o1")].weight == "light"  # 0.4 kg < 0.5 kg
    with pytest.raises(ValueError, match="rigidity threshold -1"):
        annotate_haptics(rows, rigidity_threshold=-1)


def test_a_tied_vote_falls_back_to_mass_then_light():
    rows = parse_measurements("name,judgment,mass_kg\nbox,heavy,\nbox,light,0.5\ncan,heavy,\ncan,light,\n")
    ann = annotate_haptics(rows)
    assert ann[(None, "name:box")].weight == "heavy"
    assert ann[(None, "name:can")].weight == "light" and ann[(None, "name:can")].confidence["weight"] == 0.5


def test_merge_by_id_and_name_keeps_visual_annotation_and_round_trips():
    rows = parse_measurements(CSV, "m.csv")
    out = merge_haptics([_scene()], rows, "m.csv")[0]
    o1, o5, o6 = out.object("o1"), out.object("o5"), out.object("o6")
    assert (o1.rigidity, o1.weight, o1.mass, o1.color) == ("hard", "heavy", 0.4, "red")
    assert o1.extra["stiffness"] == 4.0
    assert o1.extra["confidence"]["color"] == 0.9 and "rigidity" in o1.extra["confidence"]
    assert "shape" in o1.extra["low_confidence"] and "rigidity" in o1.extra["low_confidence"]
    assert (o5.rigidity, o5.weight) == ("hard", "light")  # matched by name, case-insensitive
    assert o6.rigidity is None and o6.weight is None  # not measured: untouched
    again = parse_scenes([dumps_scene(out)], "full.jsonl")[0]
    assert again.object("o3").weight == "heavy" and again.object("o3").extra["stiffness"] == 6.0


def test_rows_that_match_nothing_are_errors_with_their_line():
    rows = parse_measurements("id,mass_kg\no1,0.1\no9,0.2\n", "m.csv")
    with pytest.raises(SceneFileError) as e:
        merge_haptics([_scene()], rows, "m.csv")
    assert [str(p) for p in e.value.problems] == ["m.csv:3: id 'o9' matches no object in any scene"]
    rows = parse_measurements("scene,id,mass_kg\nelsewhere,o1,0.1\n", "m.csv")
    with pytest.raises(SceneFileError, match="m.csv:2: scene 'elsewhere' is not in the scene file"):
        merge_haptics([_scene()], rows, "m.csv")
    twins = Scene(scene="s", objects=(DeskObject(id="a", name="can"), DeskObject(id="b", name="can")))
    with pytest.raises(SceneFileError, match="name 'can' matches objects a, b; use the id column"):
        merge_haptics([twins], parse_measurements("name,mass_kg\ncan,0.1\n"), "m.csv")


@pytest.mark.parametrize("text, message", [
    ("", "empty file"),
    ("id,force,mass_kg\no1,3,0.1\n", "unknown column 'force'"),
    ("mass_kg\n0.1\n", "no 'id' or 'name' column"),
    ("id,force_n,displacement_mm\no1,3,\n", "m.csv:2 object o1: displacement_mm is missing"),
    ("id,force_n,displacement_mm\no1,3,0\n", "m.csv:2 object o1: displacement_mm '0' must be positive"),
    ("id,mass_kg\no1,heavy\n", "m.csv:2 object o1: mass_kg 'heavy' is not a number"),
    ("id,judgment\no1,massive\n", "judgment 'massive' is not one of light, heavy"),
    ("id,mass_kg,note\no1,,hello\n", "nothing measured"),
    ("id,name,mass_kg\n,,0.1\n", "neither id nor name"),
    ("id,stiffness_n_per_mm,force_n,displacement_mm\no1,2,3,1\n", "give one"),
])
def test_bad_measurements_are_reported_with_place_and_value(text, message):
    with pytest.raises(SceneFileError, match=message):
        parse_measurements(text, "m.csv")


def test_all_problems_reported_at_once():
    with pytest.raises(SceneFileError) as e:
        parse_measurements("id,mass_kg,judgment\no1,-1,\no2,0.1,maybe\no3,0.2,light\n", "m.csv")
    assert [p.line for p in e.value.problems] == [2, 3]


def test_haptics_scene_without_a_photo():
    s = haptics_scene(parse_measurements(CSV, "m.csv"), "measured")
    assert s.scene == "measured" and s.ids == ("o1", "o2", "o3", "o4", "o5")
    assert s.object("o5").name == "Mug" and not s.placed
    assert parse_scenes([dumps_scene(s)])[0].object("o3").weight == "heavy"


def test_bad_values_and_unknown_objects_are_reported_in_one_pass(tmp_path):
    # QA's badm2.csv: an unknown id on line 2, a zero displacement on line 3 -- both, at once
    text = ("id,name,scene,force_n,displacement_mm,mass_kg,colour\n"
            "o9,,,1,1,,\n"
            "o1,,,3,0,,\n"
            "o2,,,,,heavy,\n"
            ",Teapot,,,,0.2,\n"
            "o3,,elsewhere,,,0.1,\n"
            "o7,,,,,-1,\n")
    with pytest.raises(SceneFileError) as e:
        parse_measurements(text, "m.csv", scenes=[_scene()])
    assert [str(p) for p in e.value.problems] == [
        "m.csv:1: unknown column 'colour'; expected scene, id, name, force_n, displacement_mm, "
        "stiffness_n_per_mm, mass_kg, judgment, person, note",
        "m.csv:2: id 'o9' matches no object in any scene",
        "m.csv:3 object o1: displacement_mm '0' must be positive",
        "m.csv:4 object o2: mass_kg 'heavy' is not a number",
        "m.csv:5: name 'teapot' matches no object in any scene",
        "m.csv:6: scene 'elsewhere' is not in the scene file",
        "m.csv:7 object o7: mass_kg '-1' must be positive",
        "m.csv:7: id 'o7' matches no object in any scene",
    ]
    # without scenes only the values are checked; merge_haptics still matches the good rows
    rows = parse_measurements("id,mass_kg\no1,0.1\no9,0.2\n", "m.csv")
    with pytest.raises(SceneFileError, match="m.csv:3: id 'o9'"):
        merge_haptics([_scene()], rows, "m.csv")


def test_cli_reports_value_and_id_problems_of_the_csv_and_the_scene_file_together(tmp_path):
    from click.testing import CliRunner

    from deskorg.cli import main
    from deskorg.core.scenefile import write_scenes

    (tmp_path / "badm2.csv").write_text("id,force_n,displacement_mm\no9,1,1\no1,3,0\n")
    write_scenes([_scene()], tmp_path / "s.jsonl")
    out = tmp_path / "out.jsonl"
    r = CliRunner().invoke(main, ["haptics", str(tmp_path / "badm2.csv"), "--scene-file", str(tmp_path / "s.jsonl"),
                                  "-o", str(out)])
    assert r.exit_code == 2 and not out.exists()
    assert "badm2.csv:2: id 'o9' matches no object in any scene" in r.output
    assert "badm2.csv:3 object o1: displacement_mm '0' must be positive" in r.output
    assert "2 problems found" in r.output
    (tmp_path / "bad.jsonl").write_text("{broken\n")
    r = CliRunner().invoke(main, ["haptics", str(tmp_path / "badm2.csv"), "--scene-file", str(tmp_path / "bad.jsonl")])
    assert r.exit_code == 2 and "bad.jsonl:1" in r.output and "displacement_mm '0' must be positive" in r.output
