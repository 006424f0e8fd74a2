from collections import Counter
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from deskorg.core.annotation import annotate_relations, is_in
from deskorg.core.catalogue import load_catalogue
from deskorg.core.domain import DOMAINS, MODALITY_ATTRIBUTES
from deskorg.core.geometry import bounds, overlap_area, quadrant
from deskorg.core.packing import MARGIN
from deskorg.core.scenefile import dumps_scene
from deskorg.datasets.simulate import (
    POPULATIONS,
    Population,
    corrupt,
    draw_person,
    draw_preference,
    get_population,
    simulate_study,
    simulate_synthetic,
    study_order,
    synthetic_quadrant,
)
from deskorg.experiments.run import run_experiment
from deskorg.models.registry import make_model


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
        assert s.relations == annotate_relations(s)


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


# --- synthetic rule sets ------------------------------------------------------------------

def _mln_pair_errors(rules: str):
    """MLN (HUV) fit on 40 synthetic scenes at p = 0, scored on 15 more: (accuracy, wrong pairs by kind)."""
    scenes = simulate_synthetic(55, seed=0, rules=rules)
    model = make_model("mln", modalities="HUV", random_state=0).fit(scenes[:40])
    test = scenes[40:]
    right = total = 0
    wrong = Counter()
    for s, p in zip(test, model.predict([t.unplaced() for t in test])):
        for o in s.ids:
            right += p.quad[o] == s.relations.quad[o]
            total += 1
        for i, a in enumerate(s.ids):
            for b in s.ids[i + 1:]:
                total += 1
                if p.dir[(a, b)] == s.relations.dir[(a, b)]:
                    right += 1
                else:
                    same = s.object(a).extra["item"] == s.object(b).extra["item"]
                    wrong["identical" if same else "different"] += 1
    return right / total, wrong


def test_study_rules_are_fit_exactly_by_the_mln():
    accuracy, wrong = _mln_pair_errors("study")
    assert accuracy == 1.0, wrong


def test_lexicographic_rules_fail_the_mln_only_on_identical_objects():
    accuracy, wrong = _mln_pair_errors("lexicographic")
    assert accuracy < 1.0  # the harder case the docs describe (0.990 with the expected-score decoder)
    assert wrong["identical"] > 0 and wrong["different"] == 0


def test_study_rules_draw_different_items_and_order_by_attributes():
    for s in simulate_synthetic(30, seed=1, rules="study"):
        items = [o.extra["item"] for o in s.objects]
        assert len(set(items)) == len(items)
        for a in s.objects:
            for b in s.objects:
                if a.id != b.id and s.relations.quad[a.id] == s.relations.quad[b.id] and \
                        s.relations.dir[(a.id, b.id)] in ("E", "W"):
                    # one row, west to east in study_order
                    assert (s.relations.dir[(a.id, b.id)] == "E") == (study_order(a) > study_order(b))
    dup = [s for s in simulate_synthetic(30, seed=1, rules="lexicographic")
           if len({o.extra["item"] for o in s.objects}) < s.k]
    assert dup, "the lexicographic rules draw with replacement"


def test_unknown_rules_are_an_error():
    with pytest.raises(ValueError, match="rules 'other'.*study, lexicographic"):
        simulate_synthetic(2, rules="other")


@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 2**31), noise=st.sampled_from([0.0, 0.2]))
def test_study_rules_hold_for_any_seed(seed, noise):
    clean = simulate_synthetic(3, seed=seed, rules="study")
    noisy = simulate_synthetic(3, seed=seed, noise=noise, rules="study")
    for a, b in zip(clean, noisy):
        assert_study_rules(a)
        assert a.relations == b.relations  # noise changes annotations, never positions
        for o in a.objects:
            assert a.relations.quad[o.id] == synthetic_quadrant(o)


# --- populations ----------------------------------------------------------------------------

def test_named_populations_and_errors():
    assert {"study", "vision-only", "utility-first", "uniform"} <= set(POPULATIONS)
    assert get_population("study") is POPULATIONS["study"]
    with pytest.raises(ValueError, match="population 'nobody': expected one of study"):
        simulate_study(1, 1, population="nobody")
    with pytest.raises(ValueError, match="quadrant_weights"):
        replace(POPULATIONS["study"], quadrant_weights={"smell": 1.0})
    with pytest.raises(ValueError, match="haptic_variation"):
        replace(POPULATIONS["study"], haptic_variation=1.5)


def test_people_use_only_the_attributes_their_population_weighs():
    cat = load_catalogue()
    rng = np.random.default_rng(0)
    vision = set(MODALITY_ATTRIBUTES["V"])
    for i in range(40):
        p = draw_person(f"v{i}", POPULATIONS["vision-only"], cat, rng=rng)
        assert {p.side_attr, p.row_attr, p.order_attr} <= vision
    first = [draw_person(f"u{i}", POPULATIONS["utility-first"], cat, rng=rng) for i in range(40)]
    assert sum("utility" in (p.side_attr, p.row_attr) for p in first) >= 35
    assert all(p.order_attr == "utility" for p in first)


def test_utility_and_feel_vary_between_desks_in_the_study_population():
    scenes = simulate_study(participants=2, scenes=30, objects=7, seed=4)
    for person in ("p01", "p02"):
        ratings, weights = {}, {}
        for s in scenes:
            if s.person == person:
                for o in s.objects:
                    ratings.setdefault(o.extra["item"], set()).add(o.utility)
                    weights.setdefault(o.extra["item"], set()).add(o.weight)
        assert sum(len(v) > 1 for v in ratings.values()) > len(ratings) / 2  # not fixed by the item
        assert sum(len(v) > 1 for v in weights.values()) > len(weights) / 2  # a mug full or empty
    for s in scenes:
        items = [o.extra["item"] for o in s.objects]
        assert len(set(items)) == len(items)
    fixed = simulate_study(participants=1, scenes=30, objects=7, seed=4, population="uniform")
    per_item = {}
    for s in fixed:
        for o in s.objects:
            per_item.setdefault(o.extra["item"], set()).add(o.utility)
    assert all(len(v) == 1 for v in per_item.values())  # the earlier generator: one rating per item


def _forest(scenes, mods):
    r = run_experiment(scenes, "tailored", ["forest"], modalities=mods, folds=3, n_jobs=1, seed=0,
                       model_params={"forest": {"n_estimators": 8}}, comparisons=[])
    # the classifiers' own (independent) scoring: what each modality set lets the forest learn, not
    # what the decoder makes of it (decoding moved V and HV within 0.5 point of each other here)
    return {m: r.aggregate("tailored", "forest", m)["independent_accuracy"] for m in mods}


# the study population's run took 26.6 s alone (load 8.7 on 2 cores), 62 s in its package's run: slow tier
@pytest.mark.parametrize("population", [pytest.param("study", marks=pytest.mark.slow), "vision-only", "utility-first"])
def test_each_population_shows_its_documented_effect(population):
    acc = _forest(simulate_study(participants=4, scenes=18, objects=7, seed=1, population=population),
                  ("U", "V", "HV", "HUV"))
    if population == "study":  # haptics and utility add to vision; utility alone is not enough
        assert acc["V"] < acc["HV"] < acc["HUV"] and acc["U"] < acc["HUV"]
    elif population == "vision-only":  # nothing to gain beyond vision
        assert acc["HUV"] < acc["V"] + 0.02 and acc["U"] < acc["V"]
    else:  # utility alone nearly as good as everything; vision alone far behind
        assert acc["U"] > acc["HUV"] - 0.03 and acc["U"] > acc["V"] + 0.05


def test_a_custom_population_is_reproducible():
    pop = Population("mine", "weight and colour", quadrant_weights={"weight": 1, "color": 1},
                     order_weights={"size": 1}, haptic_variation=0.1)
    a = simulate_study(2, 4, 5, seed=3, population=pop)
    assert [dumps_scene(s) for s in a] == [dumps_scene(s) for s in simulate_study(2, 4, 5, seed=3, population=pop)]
    assert [dumps_scene(s) for s in a] != [dumps_scene(s) for s in simulate_study(2, 4, 5, seed=4, population=pop)]
