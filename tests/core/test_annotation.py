from dataclasses import replace

from hypothesis import assume, given, settings
from hypothesis import strategies as st

from deskorg.core.annotation import annotate, annotate_relations, is_in
from deskorg.core.domain import DIRECTIONS, Desk, DeskObject, Scene, opposite
from tests.helpers import box


def test_three_object_scene(three_scene):
    r = annotate_relations(three_scene)
    assert r.quad == {"a": 1, "b": 1, "c": 3}
    assert r.dir[("a", "b")] == "E"
    assert r.dir[("b", "a")] == "W"
    assert r.dir[("a", "c")] == "NONE"  # different quadrants
    assert r.dir[("c", "b")] == "NONE"
    assert len(r.dir) == 6  # every ordered pair


def test_in_requires_smaller_and_half_overlap():
    cup = box("cup", 0.3, 0.2, 0.09, 0.09)
    pen = box("pen", 0.31, 0.2, 0.02, 0.02)
    s = Scene(scene="s", desk=Desk(1.6, 0.9), objects=(cup, pen))
    r = annotate_relations(s)
    assert r.dir[("pen", "cup")] == "IN"
    assert r.dir[("cup", "pen")] == "NONE"
    # less than half of the pen on the cup: a direction instead
    off = replace(pen, x=0.3 + 0.045 + 0.006)  # only 0.004 of 0.02 overlaps
    r2 = annotate_relations(Scene(scene="s", desk=Desk(1.6, 0.9), objects=(cup, off)))
    assert r2.dir[("pen", "cup")] == "E"
    # equal footprints are never IN each other, even fully overlapping
    twin = replace(cup, id="twin", x=0.301)
    assert not is_in(twin, cup) and not is_in(cup, twin)


def test_polygon_footprints_are_annotated_like_boxes():
    cup = DeskObject(id="cup", polygon=((0.2, 0.2), (0.3, 0.2), (0.3, 0.3), (0.2, 0.3)))
    pen = DeskObject(id="pen", polygon=((0.24, 0.24), (0.26, 0.24), (0.26, 0.26), (0.24, 0.26)))
    far = DeskObject(id="far", polygon=((0.5, 0.24), (0.6, 0.24), (0.55, 0.3)))
    r = annotate_relations(Scene(scene="s", objects=(cup, pen, far), desk=Desk(1.6, 0.9)))
    assert r.dir[("pen", "cup")] == "IN"
    assert r.dir[("far", "cup")] == "E"
    assert r.quad == {"cup": 1, "pen": 1, "far": 1}


def test_unplaced_object_is_an_error_naming_it(three_scene):
    s = three_scene.with_objects([three_scene.objects[0].unplaced(), *three_scene.objects[1:]])
    try:
        annotate_relations(s)
    except ValueError as e:
        assert "object a" in str(e) and "s1" in str(e)
    else:
        raise AssertionError("expected ValueError")


# Dyadic coordinates (multiples of 1/1024) keep translations exact in floating point,
# so the property tests the annotator rather than rounding.
def dyadic(lo, hi):
    return st.integers(int(lo * 1024), int(hi * 1024)).map(lambda i: i / 1024)


pos, posy, ext = dyadic(-0.7, 0.7), dyadic(-0.4, 0.4), dyadic(0.01, 0.2)


@st.composite
def scenes(draw, n_min=2, n_max=6):
    n = draw(st.integers(n_min, n_max))
    objs = tuple(DeskObject(id=f"o{i}", x=draw(pos), y=draw(posy), w=draw(ext), d=draw(ext)) for i in range(n))
    return Scene(scene="h", objects=objs, desk=Desk(1.6, 0.9))


@given(scenes())
@settings(max_examples=200)
def test_converse_relations_are_opposite_or_in_none(scene):
    r = annotate_relations(scene)
    for (a, b), v in r.dir.items():
        w = r.dir[(b, a)]
        if v in DIRECTIONS:
            assert w == opposite(v)
        elif v == "IN":
            assert w == "NONE"
        else:
            assert w in ("NONE", "IN")


@given(scenes(), dyadic(-0.2, 0.2), dyadic(-0.2, 0.2))
@settings(max_examples=200)
def test_translating_a_quadrant_keeps_its_relations(scene, dx, dy):
    r = annotate_relations(scene)
    q = r.quad[scene.objects[0].id]
    members = [o for o in scene.objects if r.quad[o.id] == q]
    moved = {o.id: o.moved(o.x + dx, o.y + dy) for o in members}
    # stay inside the quadrant so the quadrants themselves do not change
    from deskorg.core.geometry import quadrant
    assume(all(quadrant(o.x, o.y) == q for o in moved.values()))
    # and the translated objects must not start overlapping objects of other quadrants
    from deskorg.core.geometry import overlap_area
    others = [o for o in scene.objects if r.quad[o.id] != q]
    assume(all(overlap_area(m, o) == 0 for m in moved.values() for o in others))
    assume(all(overlap_area(m, o) == 0 for m in members for o in others))
    r2 = annotate_relations(scene.with_objects([moved.get(o.id, o) for o in scene.objects]))
    ids = [o.id for o in members]
    for a in ids:
        for b in ids:
            if a != b:
                assert r2.dir[(a, b)] == r.dir[(a, b)]


def test_annotate_sets_relations(three_scene):
    s = annotate(three_scene)
    assert s.relations is not None and s.relations.quad["c"] == 3
