"""The server-side placement rules (deskorg.web.rules)."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from deskorg.core.annotation import annotate_relations as relations
from deskorg.core.catalogue import instance, load_catalogue
from deskorg.core.domain import Scene
from deskorg.core.geometry import overlap_area
from deskorg.core.packing import STUDY_DESK
from deskorg.web.rules import PlacementRejected, check_placement

CAT = {it.id: it for it in load_catalogue()}


def objs(*items):
    return [instance(CAT[it], f"o{i + 1}") for i, it in enumerate(items)]


def test_a_pencil_in_the_pen_cup_stands_upright_and_is_in_it():
    os_ = objs("pen-cup", "pencil", "mouse")
    clean, placed = check_placement(os_, {"o1": {"x": 0.3, "y": 0.2}, "o2": {"x": 0.31, "y": 0.21, "in": "o1"},
                                          "o3": {"x": -0.3, "y": -0.2, "in": None}}, STUDY_DESK)
    assert clean["o2"]["in"] == "o1" and clean["o1"]["in"] is None
    pencil = placed[1]
    assert (pencil.w, pencil.d) == tuple(CAT["pencil"].extra["upright"])
    rel = relations(Scene("s", tuple(placed), STUDY_DESK))
    assert rel.dir[("o2", "o1")] == "IN" and rel.dir[("o1", "o2")] == "NONE"


@pytest.mark.parametrize("pos, says", [
    ({"o1": {"x": 0.3, "y": 0.2}, "o2": {"x": 0.31, "y": 0.21}}, "rests on"),            # lying across the cup
    ({"o1": {"x": 0.3, "y": 0.2}, "o2": {"x": 0.5, "y": 0.2, "in": "o1"}}, "is not IN"),  # declared in, but away
    ({"o1": {"x": 0.3, "y": 0.2, "in": "o2"}, "o2": {"x": 0.3, "y": 0.2}}, "not a container"),
    ({"o1": {"x": 0.3, "y": 0.2}, "o2": {"x": 0.3, "y": 0.2, "in": "o2"}}, "not another object"),
])
def test_in_rules(pos, says):
    with pytest.raises(PlacementRejected, match=says):
        check_placement(objs("pen-cup", "pencil"), pos, STUDY_DESK)


def test_only_writing_tools_go_in_a_container_and_two_tools_may_not_share_a_spot():
    with pytest.raises(PlacementRejected, match="only writing tools"):
        check_placement(objs("pen-cup", "mouse"), {"o1": {"x": 0.3, "y": 0.2}, "o2": {"x": 0.3, "y": 0.2, "in": "o1"}},
                        STUDY_DESK)
    with pytest.raises(PlacementRejected, match="rests on"):
        check_placement(objs("pen-cup", "pencil", "marker-red"),
                        {"o1": {"x": 0.3, "y": 0.2}, "o2": {"x": 0.3, "y": 0.2, "in": "o1"},
                         "o3": {"x": 0.3, "y": 0.2, "in": "o1"}}, STUDY_DESK)


def test_every_problem_is_reported_at_once():
    with pytest.raises(PlacementRejected) as e:
        check_placement(objs("mouse", "stapler", "mug"), {"o1": {"x": 0.0, "y": 0.2}, "o2": {"x": 0.79, "y": -0.2},
                                                          "o3": {"x": -0.3, "y": 0.0}}, STUDY_DESK)
    text = " | ".join(e.value.problems)
    assert "mouse (o1) spans the quadrant line x = 0" in text
    assert "stapler (o2) is partly off the desk" in text
    assert "coffee mug (o3) spans the quadrant line y = 0" in text


def test_touching_a_line_or_a_neighbour_is_allowed():
    a, b = objs("eraser-cube", "rubiks-cube")
    _, placed = check_placement([a, b], {"o1": {"x": 0.025, "y": 0.025}, "o2": {"x": 0.025 + 0.05 / 2 + 0.057 / 2,
                                                                                  "y": 0.2}}, STUDY_DESK)
    assert placed[0].x - placed[0].w / 2 == 0.0


items = st.sampled_from(sorted(CAT))
# Centres drawn per quadrant and tools aimed at a container, so that many draws are accepted
# (and some are refused on a line, an edge or an overlap).
spots = st.tuples(st.sampled_from([(1, 1), (-1, 1), (-1, -1), (1, -1)]), st.floats(0.09, 0.72), st.floats(0.09, 0.38),
                  st.booleans(), st.floats(-0.03, 0.03), st.floats(-0.03, 0.03))


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(items, spots), min_size=1, max_size=5))
def test_whatever_is_accepted_obeys_the_study_rules(draws):
    os_ = objs(*(d[0] for d in draws))
    cups = [o.id for o in os_ if o.extra.get("container")]
    raw = {o.id: {"x": sx * fx, "y": sy * fy, "in": None} for o, (_, ((sx, sy), fx, fy, _i, _x, _y)) in zip(os_, draws)}
    for o, (_, (_q, _fx, _fy, into, dx, dy)) in zip(os_, draws):
        if into and cups and o.extra.get("writing"):
            raw[o.id] = {"x": raw[cups[0]]["x"] + dx, "y": raw[cups[0]]["y"] + dy, "in": cups[0]}
    try:
        clean, placed = check_placement(os_, raw, STUDY_DESK)
    except PlacementRejected as e:
        assert e.problems
        return
    by = {o.id: o for o in placed}
    for o in placed:
        assert STUDY_DESK.contains(o.x, o.y, o.w, o.d)
        assert o.x - o.w / 2 >= -1e-9 or o.x + o.w / 2 <= 1e-9
        assert o.y - o.d / 2 >= -1e-9 or o.y + o.d / 2 <= 1e-9
    rel = relations(Scene("s", tuple(placed), STUDY_DESK))
    for a in by:
        for b in by:
            if a < b and overlap_area(by[a], by[b]) > 0:
                assert clean[a]["in"] == b or clean[b]["in"] == a
    for a, pos in clean.items():
        if pos["in"]:
            assert rel.dir[(a, pos["in"])] == "IN"


def test_a_turned_object_has_its_footprint_swapped():
    (nb,) = objs("notebook")  # 0.15 wide, 0.2 deep
    at = {"x": 0.09, "y": 0.3}  # flat it clears x = 0 (0.09 - 0.075 > 0); turned it does not (0.09 - 0.1 < 0)
    _, (flat,) = check_placement([nb], {"o1": at}, STUDY_DESK)
    assert (flat.w, flat.d) == (0.15, 0.2)
    with pytest.raises(PlacementRejected, match="spans the quadrant line x = 0"):
        check_placement([nb], {"o1": dict(at, rot=90)}, STUDY_DESK)
    clean, (turned,) = check_placement([nb], {"o1": {"x": 0.2, "y": 0.3, "rot": 90}}, STUDY_DESK)
    assert (turned.w, turned.d) == (0.2, 0.15) and clean["o1"]["rot"] == 90
    assert "rot" not in check_placement([nb], {"o1": {"x": 0.2, "y": 0.3, "rot": 0}}, STUDY_DESK)[0]["o1"]
    for bad in (45, "90", True, None):
        with pytest.raises(PlacementRejected, match="is not 0 or 90"):
            check_placement([nb], {"o1": {"x": 0.2, "y": 0.3, "rot": bad}}, STUDY_DESK)


def test_json_depth_bound_counts_nesting_not_brackets():
    from deskorg.web.participant_pages import MAX_JSON_DEPTH, json_depth_ok

    deep = b"[" * (MAX_JSON_DEPTH + 1) + b"]" * (MAX_JSON_DEPTH + 1)
    wide = b"[" + b"[]," * (10 * MAX_JSON_DEPTH) + b"[]]"  # many brackets, two levels
    assert not json_depth_ok(deep) and json_depth_ok(deep[1:-1])
    assert json_depth_ok(wide) and json_depth_ok(b'{"positions": {}}')
