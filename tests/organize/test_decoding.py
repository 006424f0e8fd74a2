"""Decoding model probabilities into consistent, realisable relations (both decoders)."""

from __future__ import annotations

import itertools
import math
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from deskorg import decode, layout
from deskorg.core import annotate_relations
from deskorg.core.domain import (
    DIRECTIONS,
    QUAD_INDEX,
    REL_INDEX,
    RELATIONS,
    Desk,
    RelationProbs,
    Relations,
    Scene,
)
from deskorg.core.packing import STUDY_DESK
from deskorg.datasets.simulate import simulate_study
from deskorg.organize import DecodeResult
from deskorg.organize.constraints import Geometry, relation_problems
from deskorg.organize.decoding import DECODERS, realisable
from tests.helpers import box, joint_objective
from tests.organize.test_layouts import random_scene

_decode_module = sys.modules["deskorg.organize.decoding"]
# the decoders' parts (docs/decoding.md): the tests reach into them to check the searches' own invariants
from deskorg.organize import constraints as _constraints  # noqa: E402
from deskorg.organize.decoding import pairs as _pairs  # noqa: E402
from deskorg.organize.decoding import quadrants as _quadrants  # noqa: E402
from deskorg.organize.decoding import scores as _scores  # noqa: E402


def probs_from(scene: Scene, rng: np.random.Generator | None = None, noise: float = 0.0) -> RelationProbs:
    """One-hot probabilities of the scene's true relations, mixed with Dirichlet noise."""
    ids = scene.ids
    k = len(ids)
    one_hot = RelationProbs.from_relations(ids, scene.relations)
    q, d = one_hot.quad, one_hot.dir
    if noise:
        q = (1 - noise) * q + noise * rng.dirichlet(np.full(4, 0.3), size=k)
        d = (1 - noise) * d + noise * rng.dirichlet(np.full(len(RELATIONS), 0.3), size=(k, k))
    return RelationProbs(ids, q, d)


def assert_consistent(scene: Scene, rel: Relations) -> None:
    ids = scene.ids
    assert set(rel.quad) == set(ids)
    assert set(rel.dir) == {(a, b) for a in ids for b in ids if a != b}
    assert relation_problems(ids, rel, {o.id: o for o in scene.objects}) == []
    assert realisable(scene, rel)


def assert_study_result(scene: Scene, res: DecodeResult) -> None:
    """Consistent when everything was resolved; otherwise only the unresolved pairs are NONE/NONE in a quadrant."""
    if res.resolved == res.conflicts:
        assert_consistent(scene, res.relations)
        return
    rel = res.relations
    problems = relation_problems(scene.ids, rel, {o.id: o for o in scene.objects})
    assert problems and all("NONE/NONE in one quadrant" in p for p in problems)
    assert len(problems) == res.conflicts - res.resolved


@pytest.mark.parametrize("method", DECODERS)
def test_true_probabilities_give_the_truth(method):
    for seed in range(5):
        truth, unplaced = random_scene(seed, 8)
        res = decode(probs_from(truth), unplaced, method)
        assert isinstance(res, DecodeResult) and res.method == method
        assert res.relations == truth.relations
        assert (res.conflicts, res.resolved) == (0, 0)


@settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10**6), k=st.integers(2, 7), noise=st.floats(0.3, 0.7))
def test_noisy_probabilities_decode_consistently(seed, k, noise):
    truth, unplaced = random_scene(seed, k)
    probs = probs_from(truth, np.random.default_rng(seed), noise)
    study = decode(probs, unplaced, "study")
    joint = decode(probs, unplaced, "joint")
    free = decode(probs, unplaced, "joint", quad_slack=math.inf)
    logprob = decode(probs, unplaced, "joint-logprob")
    for res in (study, joint, logprob, free):
        assert 0 <= res.resolved <= res.conflicts <= unplaced.k + unplaced.k * (unplaced.k - 1) // 2
    for res in (joint, logprob, free):
        assert_consistent(unplaced, res.relations)
        assert res.resolved == res.conflicts
    # the default gives away at most QUAD_SLACK expected quadrant score per object
    assert _quad_loss(probs, joint.relations) <= _decode_module.QUAD_SLACK * unplaced.k + 1e-9
    assert_study_result(unplaced, study)
    # each joint decoder maximises its objective, which the study's procedure only approximates
    if free.optimal:
        assert joint_objective(probs, free.relations) >= joint_objective(probs, logprob.relations) - 1e-9
        assert joint_objective(probs, free.relations) >= joint_objective(probs, joint.relations) - 1e-9
    if study.resolved == study.conflicts and joint.optimal:  # the study's scene is then a candidate of all
        assert joint_objective(probs, joint.relations) >= joint_objective(probs, study.relations) - 1e-9
        assert logprob.score >= study.score - 1e-6


def test_the_study_example_conflict():
    # the study's example: both objects in quadrant 3 and each predicted N of the other
    scene = Scene("s", (box("o1", 0, 0), box("o2", 0, 0)), STUDY_DESK)
    q = np.zeros((2, 4))
    q[:, QUAD_INDEX[3]] = 1.0
    d = np.full((2, 2, len(RELATIONS)), 0.01)
    d[0, 1, REL_INDEX["N"]] = 0.9
    d[1, 0, REL_INDEX["N"]] = 0.6
    d[1, 0, REL_INDEX["S"]] = 0.3
    probs = RelationProbs(scene.ids, q, d / d.sum(axis=2, keepdims=True))
    for method in DECODERS:
        res = decode(probs, scene, method)
        assert res.relations.dir[("o1", "o2")] == "N" and res.relations.dir[("o2", "o1")] == "S"
        assert (res.conflicts, res.resolved) == (1, 1)


def test_joint_fixes_a_quadrant_the_study_keeps():
    # o2 leans to quadrant 2 but every relation says it shares quadrant 1 with o1, east of it
    scene = Scene("s", (box("o1", 0, 0), box("o2", 0, 0)), STUDY_DESK)
    q = np.array([[0.9, 0.04, 0.03, 0.03], [0.49, 0.51, 0.0, 0.0]])  # moving o2 costs 0.02 < QUAD_SLACK x 2
    d = np.full((2, 2, len(RELATIONS)), 0.001)
    d[0, 1, REL_INDEX["W"]] = 0.99
    d[1, 0, REL_INDEX["E"]] = 0.99
    probs = RelationProbs(scene.ids, q, d)
    study, joint = decode(probs, scene, "study"), decode(probs, scene, "joint", quad_slack=0.02)
    assert study.relations.quad == {"o1": 1, "o2": 2} and study.relations.dir[("o2", "o1")] == "NONE"
    assert joint.relations.quad == {"o1": 1, "o2": 1} and joint.relations.dir[("o2", "o1")] == "E"
    assert joint.score > study.score and joint.expected > study.expected
    # budget 0 (the default of decode) keeps the argmax quadrants, the study decoder's
    assert decode(probs, scene, "joint").relations.quad == study.relations.quad


def _tied_pair() -> tuple[Scene, RelationProbs]:
    """o2's quadrants 1 and 2 are tied (argmax: 1, the first); every relation says o2 sits with o1 in 2."""
    scene = Scene("s", (box("o1", 0, 0), box("o2", 0, 0)), STUDY_DESK)
    q = np.array([[0.02, 0.94, 0.02, 0.02], [0.5, 0.5, 0.0, 0.0]])
    d = np.full((2, 2, len(RELATIONS)), 0.001)
    d[0, 1, REL_INDEX["W"]] = 0.99
    d[1, 0, REL_INDEX["E"]] = 0.99
    return scene, RelationProbs(scene.ids, q, d)


def test_budget_zero_keeps_exactly_the_argmax_quadrants_even_when_they_tie():
    # before: a tie cost nothing against the budget, so at budget 0 the relation terms still picked among
    # tied quadrants and the decoded quadrants differed from the argmax's (bench_guarantee: forest-anyk V
    # at p = 0.15 lost 1.3 points of quadrants at budget 0)
    scene, probs = _tied_pair()
    argmax = _decode_module.argmax_relations(probs).quad
    assert argmax == {"o1": 2, "o2": 1}
    for res in (decode(probs, scene, "joint", quad_slack=0.0), decode(probs, scene, "joint"),
                decode(probs, scene, "study")):
        assert res.relations.quad == argmax
    # any positive budget may still take the tied quadrant the relations favour, at no expected cost
    moved = decode(probs, scene, "joint", quad_slack=0.01)
    assert moved.relations.quad == {"o1": 2, "o2": 2} and moved.relations.dir[("o2", "o1")] == "E"
    assert _decode_module.quad_cost(probs, moved.relations) == pytest.approx(_decode_module.TIE_COST)
    assert _decode_module.quad_cost(probs, _decode_module.argmax_relations(probs)) == 0.0


def test_cycle_is_broken_at_its_weakest_link():
    # a E b, b E c, c E a around a cycle: the least probable link gives way
    scene = Scene("s", tuple(box(i, 0, 0, w=0.05, d=0.05) for i in "abc"), STUDY_DESK)
    q = np.zeros((3, 4))
    q[:, 0] = 1.0
    d = np.full((3, 3, len(RELATIONS)), 0.005)
    idx = {"a": 0, "b": 1, "c": 2}
    for (x, y), p in {("a", "b"): 0.9, ("b", "c"): 0.8, ("c", "a"): 0.6}.items():
        d[idx[x], idx[y], REL_INDEX["E"]] = p
        d[idx[y], idx[x], REL_INDEX["W"]] = p
        d[idx[x], idx[y], REL_INDEX["W"]] = 1 - p
        d[idx[y], idx[x], REL_INDEX["E"]] = 1 - p
    probs = RelationProbs(scene.ids, q, d)
    for method in DECODERS:
        res = decode(probs, scene, method)
        assert_consistent(scene, res.relations)
        assert res.relations.dir[("a", "b")] == "E" and res.relations.dir[("b", "c")] == "E"
        assert res.relations.dir[("c", "a")] != "E"


def _quad_loss(probs: RelationProbs, rel: Relations) -> float:
    """Expected quadrant score given away against the argmax quadrants."""
    q = probs.quad
    return float(sum(q[i].max() - q[i, rel.quad[o] - 1] for i, o in enumerate(probs.ids)))


@pytest.mark.parametrize("method,slack", [("joint", math.inf), ("joint", 0.1), ("joint", 0.0),
                                          ("joint-logprob", None)])
@pytest.mark.parametrize("seed", [1, 2])
def test_joint_matches_brute_force_on_three_objects(seed, method, slack):
    rng = np.random.default_rng(seed)
    scene = Scene("s", (box("a", 0, 0, w=0.2, d=0.2), box("b", 0, 0, w=0.05, d=0.05), box("c", 0, 0, w=0.1, d=0.1)),
                  STUDY_DESK)
    # probability mass on few values, so that the brute force stays small but conflicts are likely
    q = rng.dirichlet(np.full(4, 0.4), size=3)
    q[:, 2:] = 0.0
    q /= q.sum(axis=1, keepdims=True)
    d = np.zeros((3, 3, len(RELATIONS)))
    for i in range(3):
        for j in range(3):
            if i != j:
                support = rng.choice([0, 2, 4, 8, 9], size=2, replace=False)  # E, N, W, IN, NONE
                d[i, j, support] = rng.dirichlet(np.ones(2))
    probs = RelationProbs(scene.ids, q, d)
    joint = decode(probs, scene, method, quad_slack=slack)
    assert_consistent(scene, joint.relations)
    if method == "joint":
        assert joint_objective(probs, joint.relations) == pytest.approx(
            _brute_force_support(probs, scene, method, 3 * slack), abs=1e-6)
    else:
        assert joint.score == pytest.approx(_brute_force_support(probs, scene, method), abs=1e-6)


def _brute_force_support(probs: RelationProbs, scene: Scene, method: str, budget: float = math.inf) -> float:
    """The best objective over every consistent, realisable scene with quadrants 1 and 2 (the others
    have probability 0 here) that gives away at most ``budget`` expected quadrant score, trying every
    option of every pair."""
    ids = scene.ids
    objects = {o.id: o for o in scene.objects}
    lq = np.log(np.maximum(probs.quad, _decode_module.PROB_FLOOR))
    ld = np.log(np.maximum(probs.dir, _decode_module.PROB_FLOOR))
    options = list(_constraints.DIR_OPTIONS) + [("IN", "NONE"), ("NONE", "IN"), ("NONE", "NONE")]
    pairs = [(0, 1), (0, 2), (1, 2)]

    def objective(quads, choice, rel) -> float:
        if method == "joint":
            return joint_objective(probs, rel)
        return float(sum(lq[i, quads[i] - 1] for i in range(3))
                     + sum(ld[i, j, REL_INDEX[rab]] + ld[j, i, REL_INDEX[rba]] for (i, j), (rab, rba) in zip(pairs, choice)))

    best = -np.inf
    for quads in itertools.product((1, 2), repeat=3):
        if sum(probs.quad[i].max() - probs.quad[i, quads[i] - 1] for i in range(3)) > budget + 1e-12:
            continue
        for choice in itertools.product(options, repeat=3):
            dirs = {}
            for (i, j), (rab, rba) in zip(pairs, choice):
                dirs[(ids[i], ids[j])], dirs[(ids[j], ids[i])] = rab, rba
            rel = Relations(quad=dict(zip(ids, quads)), dir=dirs)
            s = objective(quads, choice, rel)
            if s > best + 1e-12 and not relation_problems(ids, rel, objects) and realisable(scene, rel):
                best = s
    return best


def test_decoded_scene_lays_out():
    for seed in range(4):
        truth, unplaced = random_scene(seed, 7)
        res = decode(probs_from(truth, np.random.default_rng(seed), 0.5), unplaced)
        out = layout(unplaced, res.relations)
        assert annotate_relations(out) == res.relations


def test_errors_are_clear():
    truth, unplaced = random_scene(0, 3)
    probs = probs_from(truth)
    with pytest.raises(ValueError, match=r"'greedy' is not known; expected one of joint, study, joint-logprob"):
        decode(probs, unplaced, "greedy")
    other = RelationProbs(tuple(reversed(probs.ids)), probs.quad, probs.dir)
    with pytest.raises(ValueError, match="rows must follow scene.ids"):
        decode(other, unplaced)
    bad = RelationProbs(probs.ids, probs.quad * np.nan, probs.dir)
    with pytest.raises(ValueError, match="finite"):
        decode(bad, unplaced)


def test_single_object():
    scene = Scene("s", (box("a", 0, 0),), STUDY_DESK)
    probs = RelationProbs(("a",), np.array([[0.1, 0.2, 0.6, 0.1]]), np.zeros((1, 1, len(RELATIONS))))
    for method in DECODERS:
        res = decode(probs, scene, method)
        assert res.relations.quad == {"a": 3} and dict(res.relations.dir) == {}


def test_triangle_table_agrees_with_the_lp():
    geo = Geometry(Scene("s", tuple(box(i, 0, 0, w=0.0001, d=0.0001) for i in "abc"), STUDY_DESK))
    dirs = DIRECTIONS
    rng = np.random.default_rng(0)
    for d1, d2, d3 in rng.integers(0, 8, size=(80, 3)):
        pairs = {("a", "b"): (dirs[d1], dirs[(d1 + 4) % 8]), ("b", "c"): (dirs[d2], dirs[(d2 + 4) % 8]),
                 ("a", "c"): (dirs[d3], dirs[(d3 + 4) % 8])}
        lp = geo.witness({"a": 1, "b": 1, "c": 1}, pairs) is not None
        assert lp == bool(_pairs.TRIANGLES[d1, d2, d3]), (d1, d2, d3)


def test_noisy_scenes_meet_and_resolve_conflicts():
    met = 0
    for seed in range(6):
        truth, unplaced = random_scene(seed, 7)
        probs = probs_from(truth, np.random.default_rng(seed), 0.6)
        joint, study = decode(probs, unplaced, "joint"), decode(probs, unplaced, "study")
        met += joint.conflicts
        assert joint.optimal and not study.optimal
        if study.resolved == study.conflicts:
            assert joint_objective(probs, joint.relations) >= joint_objective(probs, study.relations) - 1e-9
        assert_consistent(unplaced, joint.relations)
    assert met > 0


@pytest.mark.parametrize("budget", ["JOINT_TIME_LIMIT", "MAX_CUT_ROUNDS"])
def test_joint_out_of_budget_still_answers(monkeypatch, budget):
    monkeypatch.setattr({"JOINT_TIME_LIMIT": _quadrants, "MAX_CUT_ROUNDS": _pairs}[budget], budget, 0)
    truth, unplaced = random_scene(4, 7)
    probs = probs_from(truth, np.random.default_rng(4), 0.65)
    res = decode(probs, unplaced, "joint")
    study = decode(probs, unplaced, "study")
    assert res.conflicts, "the scene should need the search (the consistent fast path needs no budget)"
    # with no budget: the argmax quadrants, each decided by the greedy (or packing) fallback: still a
    # consistent scene, no longer proven optimal, and its quadrants are the study decoder's
    assert not res.optimal and res.resolved == res.conflicts
    assert_consistent(unplaced, res.relations)
    assert res.relations.quad == study.relations.quad
    assert set(res.relations.dir) == set(study.relations.dir)


_OPTIONS = tuple(_constraints.DIR_OPTIONS) + (_constraints.OPT_IN_AB, _constraints.OPT_IN_BA)
_size = st.floats(0.002, 0.5)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(wa=_size, da=_size, wb=_size, db=_size, upright=st.booleans(), option=st.sampled_from(_OPTIONS),
       desk_w=st.floats(0.3, 2.0), desk_d=st.floats(0.3, 1.2))
@pytest.mark.slow
def test_two_object_fast_path_agrees_with_the_lp(wa, da, wb, db, upright, option, desk_w, desk_d):
    """Two objects alone: the polygon-clip verdict, when it gives one, is the LP's; the cuts are the same."""
    extra = {"upright": [min(wa, da) / 2, min(wa, da) / 2]} if upright else {}
    scene = Scene("s", (box("a", 0, 0, w=wa, d=da, extra=extra), box("b", 0, 0, w=wb, d=db)),
                  Desk(desk_w, desk_d))
    geo = Geometry(scene)
    quad, members, local = {"a": 1, "b": 1}, ("a", "b"), {("a", "b"): option}
    verdict = geo.pair_realisable(quad, "a", "b", option)
    lp = geo.conflict(quad, local, members) is None
    assert geo.feasible(quad, local, members) == (geo.witness(quad, local, members) is not None)
    if verdict is not None:
        assert verdict == lp
    fast = _pairs.geometry_cuts(geo, quad, local, members=members)
    geo.pair_realisable = lambda *args: None  # force the general (LP) path
    assert _pairs.geometry_cuts(geo, quad, local, members=members) == fast


def test_an_object_filling_its_quadrant_has_a_centre_range_not_an_empty_one():
    # 0.09375 + 0.25 / 2 exceeds 0.21875 - 0.25 / 2 by a rounding: the LP's bounds were lb > ub, which scipy
    # 1.11-1.14's HiGHS called infeasible (hypothesis found it at the declared minimum scipy 1.11.1)
    scene = Scene("s", (box("a", 0, 0, w=0.5, d=0.25), box("b", 0, 0, w=0.25, d=0.5)), Desk(1.0, 0.375))
    geo = Geometry(scene)
    for i in ("a", "b"):
        for lo, hi in geo._centre_box({"a": 1, "b": 1}, i, {}):
            assert lo <= hi, (i, lo, hi)
    assert geo.conflict({"a": 1, "b": 1}, {("a", "b"): ("IN", "NONE")}, ("a", "b")) is None


def test_two_object_fast_path_decides_clear_cases():
    scene = Scene("s", (box("a", 0, 0, w=0.06, d=0.11), box("b", 0, 0, w=0.06, d=0.11)), STUDY_DESK)
    geo = Geometry(scene)
    quad = {"a": 1, "b": 1}
    assert all(geo.pair_realisable(quad, "a", "b", o) for o in _constraints.DIR_OPTIONS)
    big = Scene("s", (box("a", 0, 0, w=0.7, d=0.3), box("b", 0, 0, w=0.7, d=0.3)), STUDY_DESK)
    geo = Geometry(big)  # side by side or stacked they overflow the quadrant
    assert geo.pair_realisable(quad, "a", "b", ("E", "W")) is False
    assert geo.pair_realisable(quad, "a", "b", ("N", "S")) is False
    assert geo.pair_realisable(quad, "a", "b", _constraints.OPT_IN_AB) is True  # same box: centres coincide


def test_table_triangle_only_names_triangles():
    tt = _pairs.table_triangle
    assert tt([(("a", "b"), ("E", "W")), (("b", "c"), ("E", "W")), (("a", "c"), ("W", "E"))])
    assert not tt([(("a", "b"), ("E", "W")), (("b", "c"), ("E", "W")), (("a", "c"), ("E", "W"))])
    # a chain of three pairs over four objects is no triangle, whatever its directions
    assert not tt([(("a", "b"), ("N", "S")), (("b", "c"), ("N", "S")), (("c", "d"), ("E", "W"))])


def test_joint_breaks_a_chain_too_long_for_its_quadrant():
    """Four 0.11-deep mice wanted in a north-south chain do not fit one 0.41-deep quadrant; the LP's core
    is three chain pairs, not a triangle, and the decoder must still cut it off (it once looped until its
    budget ran out) and prove its answer optimal."""
    ids = ("o1", "o2", "o3", "o4")
    scene = Scene("s", tuple(box(i, 0, 0, w=0.06, d=0.11) for i in ids), STUDY_DESK)
    k = len(ids)
    q = np.tile([0.97, 0.01, 0.01, 0.01], (k, 1))
    d = np.full((k, k, len(RELATIONS)), 0.02)
    for i in range(k):
        for j in range(k):
            if i != j:
                d[i, j, REL_INDEX["N" if i < j else "S"]] = 0.6
                d[i, j, REL_INDEX["NE" if i < j else "SW"]] = 0.2
    res = decode(RelationProbs(ids, q, d), scene, "joint")
    assert res.optimal and res.conflicts > 0
    assert_consistent(scene, res.relations)


@pytest.mark.slow
def test_shortcuts_leave_joint_results_unchanged(monkeypatch):
    """The same DecodeResult with the two-object shortcut and the core cache switched off (LPs only)."""
    cases = []
    for seed in range(8):
        truth, unplaced = random_scene(100 + seed, 7)
        cases.append((probs_from(truth, np.random.default_rng(seed), 0.65), unplaced))
    fast = [decode(p, x, "joint") for p, x in cases]
    geometry = Geometry
    monkeypatch.setattr(geometry, "pair_realisable", lambda self, *args: None)
    monkeypatch.setattr(geometry, "feasible", lambda self, quad, pairs, members:
                        self.witness(quad, pairs, members) is not None)
    slow = [decode(p, x, "joint") for p, x in cases]
    assert fast == slow
    assert sum(r.conflicts for r in fast) > 0


def test_packed_fallback_gives_a_realisable_crowded_quadrant():
    """The last resort for crowded quadrants: a row packing's relations, which layout can build."""
    truth = simulate_study(participants=1, scenes=1, objects=14, seed=11)[0]
    crowded = truth.with_objects([o.moved(0.3, 0.2) for o in truth.objects]).unplaced()
    probs = RelationProbs(crowded.ids, np.tile([1.0, 0, 0, 0], (crowded.k, 1)),
                          np.full((crowded.k, crowded.k, len(RELATIONS)), 0.1))
    geo = Geometry(crowded)
    sc = _scores.Scores(probs, crowded)
    opts = _pairs.packed_options(geo, sc, crowded.ids)
    assert opts is not None and len(opts) == crowded.k * (crowded.k - 1) // 2
    quad = {m: 1 for m in crowded.ids}
    assert not _pairs.geometry_cuts(geo, quad, opts, members=crowded.ids)


@pytest.mark.slow
def test_any_k_forest_organises_thirty_objects():
    """A generalised any-K forest trained on 7-object desks organises a 30-object desk end to end."""
    from deskorg.datasets.study import load_study
    from deskorg.models.registry import make_model
    model = make_model("forest-anyk", modalities="HV", random_state=0).fit(load_study()[:120])
    big = simulate_study(participants=1, scenes=1, objects=30, seed=4)[0].unplaced()
    [placed] = model.organize([big])
    assert placed.k == 30 and placed.placed
    assert annotate_relations(placed) == placed.relations


def test_no_decoder_puts_an_object_in_a_container_the_model_gave_no_in():
    # o1 and o2 surely share quadrant 1 and the relation forests say NONE (they were trained on desks where
    # such objects are usually apart).  "o2 IN o1" reads NONE for the counted pair (o1, o2), so scoring it
    # by P(o1, o2, NONE) = 0.9 sent o2 into o1 although P(o2, o1, IN) = 0; a direction is what the model
    # allows.
    scene = Scene("s", (box("o1", 0, 0, w=0.3, d=0.3), box("o2", 0, 0, w=0.05, d=0.05)), STUDY_DESK)
    q = np.array([[1.0, 0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]])
    d = np.zeros((2, 2, len(RELATIONS)))
    d[0, 1, REL_INDEX["NONE"]], d[0, 1, REL_INDEX["E"]] = 0.9, 0.1
    d[1, 0, REL_INDEX["NONE"]], d[1, 0, REL_INDEX["W"]] = 0.9, 0.1
    probs = RelationProbs(scene.ids, q, d)
    for method in DECODERS:
        res = decode(probs, scene, method)
        assert_consistent(scene, res.relations)
        assert res.relations.dir[("o1", "o2")] == "E" and res.relations.dir[("o2", "o1")] == "W", method
    d[1, 0, REL_INDEX["NONE"]], d[1, 0, REL_INDEX["IN"]] = 0.6, 0.3  # now the model does see containment
    assert decode(RelationProbs(scene.ids, q, d), scene).relations.dir[("o2", "o1")] == "IN"


def test_enumeration_and_milp_agree(monkeypatch):
    """The exact enumeration of a quadrant's options finds the MILP's optimum: with the enumeration
    switched off (every quadrant goes to the MILP), every scene both prove optimal scores the same."""
    cases = []
    for seed in range(10):
        truth, unplaced = random_scene(200 + seed, 7)
        cases.append((probs_from(truth, np.random.default_rng(seed), 0.65), unplaced))
    enum = [decode(p, x, "joint") for p, x in cases]
    monkeypatch.setattr(_pairs, "ENUM_MAX_COMBOS", 0)
    milp = [decode(p, x, "joint") for p, x in cases]
    both = [(a, b, p) for a, b, (p, _) in zip(enum, milp, cases) if a.optimal and b.optimal]
    assert len(both) >= 5 and sum(a.conflicts for a, _, _ in both) > 0
    for a, b, p in both:
        assert joint_objective(p, a.relations) == pytest.approx(joint_objective(p, b.relations), abs=1e-7)


@settings(max_examples=100, deadline=None)
@given(gaps=st.lists(st.lists(st.floats(0.0, 1.0), min_size=1, max_size=4), min_size=1, max_size=4),
       t=st.floats(0.01, 3.0), forbid=st.integers(0, 3))
def test_combinations_are_exactly_those_below_the_gap(gaps, t, forbid):
    """_combinations holds every choice (one option per column) whose gaps sum below t and that the
    rules allow, in lexicographic order, and nothing else."""
    cols = [np.array([0.0] + sorted(g)) for g in gaps]  # ascending, the best option's gap 0

    def rule(idx):  # forbid option ``forbid`` of the last column
        return idx[:, -1] != forbid
    rules = [[] for _ in cols]
    rules[-1].append(rule)
    combos, total = _pairs.option_combinations(cols, t, rules)
    want = [c for c in itertools.product(*(range(len(g)) for g in cols))
            if sum(g[i] for g, i in zip(cols, c)) < t and c[-1] != forbid]
    assert [tuple(int(v) for v in row) for row in combos] == want
    assert np.allclose(total, [sum(g[i] for g, i in zip(cols, c)) for c in want])


def test_a_quadrant_too_big_to_search_is_decided_by_the_greedy():
    """More pair options in one quadrant than MILP_MAX_OPTIONS: the greedy decides it, the scene is still
    consistent and realisable (so it lays out), and the result says it is not proven optimal."""
    truth = simulate_study(participants=1, scenes=1, objects=9, seed=5)[0]
    scene = truth.unplaced()
    k = scene.k
    rng = np.random.default_rng(0)
    q = np.tile([0.97, 0.01, 0.01, 0.01], (k, 1))  # every object wants quadrant 1
    d = rng.dirichlet(np.full(len(RELATIONS), 0.3), size=(k, k))  # relations that contradict each other
    probs = RelationProbs(scene.ids, q, d)
    inner = _pairs.PairSearch(_scores.Scores(probs, scene), Geometry(scene), math.inf)
    assert sum(len(inner.opts[p]) for p in itertools.combinations(scene.ids, 2)) > _decode_module.MILP_MAX_OPTIONS
    res = decode(probs, scene, "joint")
    assert not res.optimal and res.conflicts > 0 and res.resolved == res.conflicts
    assert set(res.relations.quad.values()) == {1}
    assert_consistent(scene, res.relations)
    placed = layout(scene, res.relations)
    assert annotate_relations(placed) == res.relations


def test_optimal_only_when_every_quadrant_value_was_proven(monkeypatch):
    """With no exact search left (no enumeration, no MILP), every quadrant that needs a search goes to
    the greedy, and a greedy value may have pruned a better assignment: a decode that met one must not
    claim optimality, even when the quadrants of its answer came out proven."""
    monkeypatch.setattr(_pairs, "ENUM_MAX_COMBOS", 0)
    monkeypatch.setattr(_pairs, "MILP_MAX_OPTIONS", 0)
    unproven = []
    solve = _pairs.PairSearch._solve

    def recording(self, members):
        got = solve(self, members)
        unproven[-1] |= not got[2]
        return got
    monkeypatch.setattr(_pairs.PairSearch, "_solve", recording)
    met = 0
    for k, seed in [(7, s) for s in range(12, 22)] + [(8, 64), (6, 69)]:  # 7/20, 8/64, 6/69 once claimed it
        truth, unplaced = random_scene(300 + seed, k)
        probs = probs_from(truth, np.random.default_rng(seed), 0.65)
        unproven.append(False)
        res = decode(probs, unplaced, "joint")
        assert_consistent(unplaced, res.relations)
        met += unproven[-1]
        assert not (res.optimal and unproven[-1])
    assert met >= 3


def test_the_study_order_counts_near_equal_confidences_as_tied():
    from deskorg.organize.decoding.study import TIE_RTOL, tie_order

    near = 0.5 * (1 - TIE_RTOL / 10)
    cands = [(0.2, 0, 1), (near, 3, 4), (0.5, 2, 3), (0.5, 1, 2), (0.9, 5, 6)]
    # 0.5 and a hair below it are one run, ordered by the keys; 0.2 and 0.9 are their own
    assert [c[1:] for c in tie_order(cands)] == [(5, 6), (1, 2), (2, 3), (3, 4), (0, 1)]
    # a gap larger than the tolerance is a real order, whatever the keys say
    far = 0.5 * (1 - 10 * TIE_RTOL)
    assert [c[1:] for c in tie_order([(far, 0, 1), (0.5, 9, 9)])] == [(9, 9), (0, 1)]


@given(st.lists(st.floats(0.0, 1.0), min_size=1, max_size=10), st.integers(0, 2**32 - 1))
@settings(max_examples=60, deadline=None)
def test_the_study_order_does_not_move_when_confidences_move_within_the_fit_s_precision(confs, seed):
    from deskorg.organize.decoding.study import tie_order

    # confidences that are far apart or equal, then each nudged by far less than the tolerance
    values = sorted({round(c, 1) for c in confs})
    rng = np.random.default_rng(seed)
    base = [(values[i % len(values)], i) for i in range(len(confs))]
    nudged = [(v * (1 + rng.uniform(-1e-7, 1e-7)), i) for v, i in base]
    assert [c[1] for c in tie_order(nudged)] == [c[1] for c in tie_order(base)]
