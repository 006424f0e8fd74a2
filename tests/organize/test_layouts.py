"""Layout: decoded relations -> positions; the round trip annotate(layout(r)) == r."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from deskorg import annotate, layout
from deskorg.core import annotate_relations, load_catalogue
from deskorg.core.catalogue import instance, is_container, is_writing_tool
from deskorg.core.domain import Desk, Relations, Scene
from deskorg.core.packing import STUDY_DESK, quadrant_region
from deskorg.errors import LayoutError
from deskorg.organize.constraints import ANGLE_MARGIN, IN_CLEARANCE, LAYOUT_GAP, in_footprint
from tests.helpers import box

CATALOGUE = load_catalogue()
MARGIN = 0.02


def _angle_ok(dx: float, dy: float) -> bool:
    """Whether the offset is clear of every sector boundary by the layout's angular margin (plus a hair)."""
    theta = math.degrees(math.atan2(dy, dx))
    off = (theta - 22.5) % 45.0
    return ANGLE_MARGIN + 0.05 < off < 45.0 - ANGLE_MARGIN - 0.05


def _separated(a, b) -> bool:
    return (abs(a.x - b.x) >= (a.w + b.w) / 2 + LAYOUT_GAP + 1e-6) or (abs(a.y - b.y) >= (a.d + b.d) / 2 + LAYOUT_GAP + 1e-6)


def random_scene(seed: int, k: int, desk: Desk = STUDY_DESK, cups: bool = True) -> tuple[Scene, Scene]:
    """A random placement that the layout's margins allow: (placed scene, its unplaced input).

    Objects go uniformly into random quadrants, rejected when they would crowd
    a neighbour (closer than LAYOUT_GAP) or sit within the angular margin of a sector
    boundary; with ``cups``, writing tools may stand upright in a container of
    their quadrant.  The placed scene is annotated, so its relations are a
    consistent set that fits.
    """
    rng = np.random.default_rng(seed)
    items = [CATALOGUE[i] for i in rng.integers(0, len(CATALOGUE), size=k)]
    inputs = [instance(it, f"o{i + 1}") for i, it in enumerate(items)]
    placed: list = []
    for obj in inputs:
        for _ in range(200):
            hosts = [p for p in placed if is_container(p) and not p.extra.get("_in")]
            if cups and is_writing_tool(obj) and hosts and rng.random() < 0.6:
                host = hosts[int(rng.integers(len(hosts)))]
                w, d = in_footprint(obj)
                hx, hy = (host.w - w) / 2 - IN_CLEARANCE, (host.d - d) / 2 - IN_CLEARANCE
                cand = replace(obj, w=w, d=d, x=host.x + rng.uniform(-hx, hx) * 0.95,
                               y=host.y + rng.uniform(-hy, hy) * 0.95, extra={**obj.extra, "_in": host.id})
            else:
                q = int(rng.integers(1, 5))
                x0, y0, x1, y1 = quadrant_region(desk, q, MARGIN)
                if obj.w > x1 - x0 or obj.d > y1 - y0:
                    continue
                cand = replace(obj, x=rng.uniform(x0 + obj.w / 2, x1 - obj.w / 2),
                               y=rng.uniform(y0 + obj.d / 2, y1 - obj.d / 2))
            ok = True
            for p in placed:
                same_host = cand.extra.get("_in") is not None and cand.extra.get("_in") == p.extra.get("_in")
                related = cand.extra.get("_in") == p.id
                one_in = (cand.extra.get("_in") is not None) != (p.extra.get("_in") is not None)
                if not related and (same_host or not one_in) and not _separated(cand, p):
                    ok = False
                elif not related and not _angle_ok(cand.x - p.x, cand.y - p.y):
                    ok = False
                if not ok:
                    break
            if ok:
                placed.append(cand)
                break
        else:
            break  # no room left: a smaller scene
    placed_objs = tuple(replace(p, extra={kk: v for kk, v in p.extra.items() if kk != "_in"}) for p in placed)
    scene = annotate(Scene(scene=f"rand-{seed}", objects=placed_objs, desk=desk, person="test"))
    unplaced = Scene(scene=scene.scene, objects=tuple(o.unplaced() for o in inputs[:len(placed)]), desk=desk)
    return scene, unplaced


def _check_geometry(out: Scene, rel: Relations, margin: float = MARGIN) -> None:
    objs = {o.id: o for o in out.objects}
    for o in out.objects:
        x0, y0, x1, y1 = quadrant_region(out.desk, rel.quad[o.id], margin)
        assert x0 - 1e-9 <= o.x - o.w / 2 and o.x + o.w / 2 <= x1 + 1e-9, o.id
        assert y0 - 1e-9 <= o.y - o.d / 2 and o.y + o.d / 2 <= y1 + 1e-9, o.id
    inside = {a: b for (a, b), r in rel.dir.items() if r == "IN"}
    for a, b in inside.items():
        oa, ob = objs[a], objs[b]
        assert abs(oa.x - ob.x) + oa.w / 2 <= ob.w / 2 + 1e-9 and abs(oa.y - ob.y) + oa.d / 2 <= ob.d / 2 + 1e-9
    for a in objs:
        for b in objs:
            if a < b and inside.get(a) != b and inside.get(b) != a:
                if (a in inside) != (b in inside):
                    continue  # a content vs an outsider: cleared through the container
                assert _separated(objs[a], objs[b]), (a, b)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10**6), k=st.integers(1, 9))
def test_round_trip_random_placements(seed, k):
    truth, unplaced = random_scene(seed, k)
    r = truth.relations
    out = layout(unplaced, r)
    assert annotate_relations(out) == r
    assert out.relations == r
    _check_geometry(out, r)


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10**6))
def test_round_trip_large_desk(seed):
    truth, unplaced = random_scene(seed, 30, desk=Desk(2.4, 1.4))
    out = layout(unplaced, truth.relations)
    assert annotate_relations(out) == truth.relations


def test_study_scenes_round_trip():
    from deskorg import load_study
    for s in load_study()[::37]:
        out = layout(s.unplaced(), s.relations)
        assert annotate_relations(out) == s.relations


def test_upright_footprint_used_in_container():
    cup = instance(next(c for c in CATALOGUE if c.id == "pen-cup"), "cup")
    pencil = instance(next(c for c in CATALOGUE if c.id == "pencil"), "pencil")
    scene = Scene("s", (cup.unplaced(), pencil.unplaced()), STUDY_DESK)
    r = Relations(quad={"cup": 1, "pencil": 1}, dir={("pencil", "cup"): "IN", ("cup", "pencil"): "NONE"})
    out = layout(scene, r)
    p = out.object("pencil")
    assert (p.w, p.d) == tuple(pencil.extra["upright"])
    assert annotate_relations(out) == r


def test_an_object_filling_its_quadrant_gets_a_centre_range_not_a_reversed_one(monkeypatch):
    # On a 0.33 m wide desk quadrant 1 spans x in [0.02, 0.145]; a box exactly that wide gave the MILP the x
    # bounds (x0 + w/2, x1 - w/2), reversed by 1.4e-17, which scipy 1.11-1.14's HiGHS calls infeasible (the
    # twin of Geometry._centre_box's bug)
    desk = Desk(0.33, 0.6)
    x0, _, x1, _ = quadrant_region(desk, 1, MARGIN)
    assert x0 + (x1 - x0) / 2 > x1 - (x1 - x0) / 2  # the rounding this test is about
    scene = Scene("s", (box("a", 0, 0, w=x1 - x0, d=0.05).unplaced(), box("b", 0, 0, w=0.05, d=0.05).unplaced()), desk)
    r = Relations(quad={"a": 1, "b": 1}, dir={("a", "b"): "N", ("b", "a"): "S"})
    import deskorg.organize.layouts as layouts

    seen = []

    def spy(*args, bounds, **kwargs):
        seen.append(bounds)
        return milp(*args, bounds=bounds, **kwargs)

    milp = layouts.milp
    monkeypatch.setattr(layouts, "milp", spy)
    out = layout(scene, r)
    assert seen and all(np.all(b.lb <= b.ub) for b in seen)
    assert annotate_relations(out) == r
    _check_geometry(out, r)


def test_missing_footprint_named():
    scene = Scene("s", (box("a", 0, 0).unplaced(), replace(box("b", 0, 0), w=None).unplaced()), STUDY_DESK)
    r = Relations(quad={"a": 1, "b": 3}, dir={("a", "b"): "NONE", ("b", "a"): "NONE"})
    with pytest.raises(LayoutError, match=r"objects b have no footprint"):
        layout(scene, r)


def test_inconsistent_relations_rejected():
    scene = Scene("s", (box("a", 0, 0).unplaced(), box("b", 0, 0).unplaced()), STUDY_DESK)
    r = Relations(quad={"a": 1, "b": 1}, dir={("a", "b"): "N", ("b", "a"): "N"})
    with pytest.raises(LayoutError, match=r"\(a, b\): N and N are not opposite"):
        layout(scene, r)
    r = Relations(quad={"a": 1, "b": 2}, dir={("a", "b"): "E", ("b", "a"): "W"})
    with pytest.raises(ValueError, match="across quadrants"):
        layout(scene, r)


def test_too_many_objects_named():
    objs = tuple(box(f"o{i}", 0, 0, w=0.3, d=0.3).unplaced() for i in range(6))
    scene = Scene("s", objs, STUDY_DESK)
    # all in quadrant 1, each east of the previous one: six 0.3 m boxes in a 0.76 m wide quadrant
    ids = [o.id for o in objs]
    dirs = {}
    for i, a in enumerate(ids):
        for j, b in enumerate(ids):
            if i != j:
                dirs[(a, b)] = "E" if i > j else "W"
    r = Relations(quad={i: 1 for i in ids}, dir=dirs)
    with pytest.raises(LayoutError, match="o0, o1, o2, o3, o4, o5 do not fit in quadrant 1"):
        layout(scene, r)


def test_unrealisable_directions_are_a_layout_error():
    # a E of b, b E of c, but a N of c: no positions can do that
    objs = tuple(box(i, 0, 0, w=0.02, d=0.02).unplaced() for i in "abc")
    scene = Scene("s", objs, STUDY_DESK)
    d = {("a", "b"): "E", ("b", "a"): "W", ("b", "c"): "E", ("c", "b"): "W", ("a", "c"): "N", ("c", "a"): "S"}
    with pytest.raises(LayoutError):
        layout(scene, Relations(quad={"a": 1, "b": 1, "c": 1}, dir=d))


def test_margin_respected_and_checked():
    truth, unplaced = random_scene(3, 5)
    out = layout(unplaced, truth.relations, margin=0.05)
    _check_geometry(out, truth.relations, margin=0.05)
    with pytest.raises(ValueError, match="margin"):
        layout(unplaced, truth.relations, margin=-1)


def test_staircase_needs_the_exact_program():
    # five lying pencils, each E of the previous: side by side they need 0.98 m, more than a
    # quadrant, so only a staircase (separated along y) realises them
    pencil = next(c for c in CATALOGUE if c.id == "pencil")
    objs = tuple(instance(pencil, f"p{i}").unplaced() for i in range(5))
    ids = [o.id for o in objs]
    dirs = {(a, b): ("E" if i > j else "W") for i, a in enumerate(ids) for j, b in enumerate(ids) if i != j}
    r = Relations(quad={i: 4 for i in ids}, dir=dirs)
    out = layout(Scene("s", objs, STUDY_DESK), r)
    assert annotate_relations(out) == r
    _check_geometry(out, r)
