from collections import Counter

import numpy as np
import pytest

from deskorg.core.annotation import is_in, relations
from deskorg.core.catalogue import load_catalogue
from deskorg.core.domain import DOMAINS
from deskorg.core.geometry import bounds, overlap_area, quadrant
from deskorg.core.packing import MARGIN
from deskorg.core.scenefile import dumps_scene
from deskorg.simulate import (
    corrupt,
    draw_preference,
    simulate_study,
    simulate_synthetic,
    synthetic_quadrant,
)


def assert_study_rules(scene):
    """No footprint spans a quadrant line or leaves the desk; no overlaps except IN."""
    hw, hd = scene.desk.width / 2, scene.desk.depth / 2
    for o in scene.objects:
        x0, y0, x1, y1 = bounds(o)
        assert -hw + MARGIN - 1e-9 <= x0 and x1 <= hw - MARGIN + 1e-9
        assert -hd + MARGIN - 1e-9 <= y0 and y1 <= hd - MARGIN + 1e-9
        assert (x0 >= 0) == (x1 > 0) and (y0 >= 0) == (y1 > 0), f"{o.id} spans a quadrant line"
    for a in scene.objects:
        for b in scene.objects:
            if a.id < b.id and overlap_area(a, b) > 0:
                assert is_in(a, b) or is_in(b, a), f"{a.id} rests on {b.id}"


def test_synthetic_follows_its_rules_and_is_reproducible():
    scenes = simulate_synthetic(30, noise=0.0, seed=3)
    assert len(scenes) == 30
    assert all(6 <= s.k <= 9 for s in scenes)
    for s in scenes:
        assert_study_rules(s)
        for o in s.objects:
            assert s.relations.quad[o.id] == synthetic_quadrant(o)
    again = simulate_synthetic(30, noise=0.0, seed=3)
    assert [dumps_scene(s) for s in scenes] == [dumps_scene(s) for s in again]
    other = simulate_synthetic(30, noise=0.0, seed=4)
    assert [dumps_scene(s) for s in scenes] != [dumps_scene(s) for s in other]


def test_synthetic_noise_changes_attributes_not_positions():
    clean = simulate_synthetic(40, noise=0.0, seed=5)
    noisy = simulate_synthetic(40, noise=0.25, seed=5)
    changed = total = 0
    for a, b in zip(clean, noisy):
        assert a.relations == b.relations
        assert [(o.x, o.y) for o in a.objects] == [(o.x, o.y) for o in b.objects]
        for oa, ob in zip(a.objects, b.objects):
            for attr in DOMAINS:
                total += 1
                changed += oa.attribute(attr) != ob.attribute(attr)
    assert 0.18 < changed / total < 0.32  # about p = 0.25


def test_corrupt_always_picks_a_different_value():
    o = load_catalogue()[0]
    c = corrupt(o, 1.0, np.random.default_rng(0))
    for attr, domain in DOMAINS.items():
        assert c.attribute(attr) != o.attribute(attr) and c.attribute(attr) in domain


def test_study_shape_rules_and_habits():
    scenes = simulate_study(participants=4, scenes=10, objects=7, seed=2)
    assert len(scenes) == 40
    assert Counter(s.person for s in scenes) == {"p01": 10, "p02": 10, "p03": 10, "p04": 10}
    for s in scenes:
        assert s.k == 7
        assert_study_rules(s)
        assert s.relations == relations(s)


def test_pen_cup_habit_puts_writing_tools_in():
    cat = load_catalogue()
    ins = Counter()
    for s in simulate_study(participants=11, scenes=30, objects=7, seed=0):
        for (a, b), r in s.relations.dir.items():
            if r == "IN":
                ins[(s.object(a).extra["item"], s.object(b).extra["item"])] += 1
    assert ins, "some participant should put writing tools in the pen cup"
    writing = {c.id for c in cat if c.extra.get("writing")}
    assert all(a in writing and b == "pen-cup" for a, b in ins)


def test_preference_quadrant_is_determined_by_two_attributes():
    cat = load_catalogue()
    pref = draw_preference("p", cat, np.random.default_rng(1))
    assert pref.side_attr != pref.row_attr
    for it in cat:
        q = pref.quadrant(it)
        assert (q in (1, 4)) == (it.attribute(pref.side_attr) in pref.right_values)
        assert (q in (1, 2)) == (it.attribute(pref.row_attr) in pref.far_values)


def test_bad_parameters_fail_early():
    with pytest.raises(ValueError, match="noise"):
        simulate_synthetic(3, noise=1.5)
    with pytest.raises(ValueError, match="at least 1"):
        simulate_study(participants=0)


def test_quadrant_of_every_object_matches_its_centre():
    for s in simulate_study(participants=2, scenes=5, seed=9):
        for o in s.objects:
            assert s.relations.quad[o.id] == quadrant(o.x, o.y)
