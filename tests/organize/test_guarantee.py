"""The default decoder's guarantee, on data shaped unlike deskorg's simulator (benchmarks/foreign_people.py).

The full table is ``python benchmarks/run.py guarantee``; here a small case of it.
"""

from __future__ import annotations

import sys
from collections import defaultdict
from pathlib import Path

import pytest

from deskorg import decode
from deskorg.core.metrics import score_scenes
from deskorg.models.registry import make_model
from deskorg.organize.decoding import QUAD_SLACK, argmax_relations, realisable
from tests.helpers import joint_objective

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
from foreign_people import POPULATIONS, foreign_people  # noqa: E402


def _expected(probs, rel) -> float:
    """E[correct groundings] of ``rel`` under ``probs`` (quadrants, pairs in id order)."""
    ids = probs.ids
    from deskorg.core.domain import REL_INDEX
    q = sum(probs.quad[i, rel.quad[o] - 1] for i, o in enumerate(ids))
    return float(q + sum(probs.dir[i, j, REL_INDEX[rel.dir[(ids[i], ids[j])]]]
                         for i in range(len(ids)) for j in range(i + 1, len(ids))))


@pytest.fixture(scope="module")
def people():
    return {pop: foreign_people(pop, people=2, scenes=14, seed=1) for pop in POPULATIONS}


def test_populations_differ_and_are_reproducible(people):
    assert foreign_people("seat", people=2, scenes=14, seed=1) == people["seat"]
    for pop, scenes in people.items():
        assert len(scenes) == 28 and all(s.relations is not None and s.k == 7 for s in scenes)
        assert not any(r == "IN" for s in scenes for r in s.relations.dir.values())  # never contained
    # the habits differ: the quadrant each catalogue item usually gets is not the same across populations
    usual = {}
    for pop, scenes in people.items():
        seen = defaultdict(list)
        for s in scenes:
            for o in s.objects:
                seen[o.extra["item"]].append(s.relations.quad[o.id])
        usual[pop] = {item: max(set(q), key=q.count) for item, q in seen.items()}
    common = set.intersection(*(set(u) for u in usual.values()))
    assert any(len({usual[p][item] for p in POPULATIONS}) > 1 for item in common)
    with pytest.raises(ValueError, match="population 'tidy': expected one of seat, weight, priority"):
        foreign_people("tidy")


def test_decoded_scene_is_the_best_realisable_in_expectation(people):
    # per scene: realisable; the argmax itself when it is realisable; else no worse in expectation
    # than the study's procedure (when that resolves); quadrants within the budget
    scenes = people["priority"]
    by = defaultdict(list)
    for s in scenes:
        by[s.person].append(s)
    checked = argmax_kept = 0
    for person, ss in sorted(by.items()):
        model = make_model("forest", modalities="HUV", random_state=0).fit(ss[:10])
        blind = [s.unplaced() for s in ss[10:]]
        for p, s in zip(model.predict_proba(blind), blind):
            res, study = decode(p, s), decode(p, s, "study")
            arg = argmax_relations(p)
            assert realisable(s, res.relations)
            if realisable(s, arg):
                assert res.relations == arg
                argmax_kept += 1
            if study.resolved == study.conflicts:
                assert joint_objective(p, res.relations) >= joint_objective(p, study.relations) - 1e-9
            assert res.expected == pytest.approx(_expected(p, res.relations))
            loss = sum(p.quad[i].max() - p.quad[i, res.relations.quad[o] - 1] for i, o in enumerate(s.ids))
            assert loss <= QUAD_SLACK * s.k + 1e-9
            checked += 1
    assert checked == 8


@pytest.mark.parametrize("pop", POPULATIONS)
def test_tailored_forest_decoded_keeps_the_guarantee(pop):
    # the guarantee as decided in issue 20 (bench_guarantee.py) on one small, fixed case of the
    # benchmark's protocol (tailored forest HUV, 3 people, 25 scenes -> 5): decoded >= the study
    # decoder - 0.5 point, quadrants >= independent - 1 point (the default keeps the argmax quadrants, so
    # they are equal).  The combined part is a regression check, not a proof.
    by = defaultdict(list)
    for s in foreign_people(pop, people=3, scenes=30, seed=2):
        by[s.person].append(s)
    truth, dec, study, ind = [], [], [], []
    for person, ss in sorted(by.items()):
        model = make_model("forest", modalities="HUV", random_state=0).fit(ss[:25])
        blind = [s.unplaced() for s in ss[25:]]
        probs = model.predict_proba(blind)
        truth += ss[25:]
        dec += [r.relations for r in model.decode_probs(probs, blind)]
        study += [decode(p, s, "study").relations for p, s in zip(probs, blind)]
        ind += [argmax_relations(p) for p in probs]
    d, st, i = score_scenes(truth, dec), score_scenes(truth, study), score_scenes(truth, ind)
    assert d.accuracy >= st.accuracy - 0.005, (d.accuracy, st.accuracy)
    assert d.quad_accuracy == i.quad_accuracy


def test_no_consistent_desk_keeps_the_independent_score_when_quadrants_are_unknowable():
    # Why "decoded >= independent - 0.5 point" cannot hold everywhere (docs/decoding.md, "A bound no
    # consistent desk can beat"): a calibrated model that knows nothing of quadrants says 1/4 per
    # quadrant and NONE = 3/4 per pair (the chance two uniform objects differ in quadrant).  Its
    # independent argmax calls all 21 pairs NONE, which no desk of 7 objects in 4 quadrants can do:
    # at least 3 pairs share a quadrant (2+2+2+1), and each costs 3/4 - 1/4 expected correct.
    import numpy as np

    from deskorg import simulate_study
    from deskorg.core.domain import DIRECTIONS, REL_INDEX, RELATIONS, RelationProbs

    scene = simulate_study(participants=1, scenes=1, objects=7, seed=4)[0].unplaced()
    k = scene.k
    q = np.full((k, 4), 0.25)
    d = np.zeros((k, k, len(RELATIONS)))
    d[..., REL_INDEX["NONE"]] = 0.75
    for r in DIRECTIONS:
        d[..., REL_INDEX[r]] = 0.25 / len(DIRECTIONS)
    probs = RelationProbs(scene.ids, q, d)
    independent = _expected(probs, argmax_relations(probs))
    assert independent == pytest.approx(k / 4 + 21 * 0.75)
    rng = np.random.default_rng(0)
    truth_quads = rng.integers(1, 5, size=(4000, k))  # the model's own world: quadrants uniform, i.i.d.
    # the default keeps the argmax quadrants (ties to the first: every object in quadrant 1, as the study
    # decoder); with any budget at all the expected-score decoder may spread them over the tied quadrants
    for method, slack in (("joint", None), ("joint", 0.01), ("study", None), ("joint-logprob", None)):
        res = decode(probs, scene, method, quad_slack=slack)
        assert realisable(scene, res.relations)
        sizes = sorted(list(res.relations.quad.values()).count(g) for g in range(1, 5))
        shared = sum(n * (n - 1) // 2 for n in sizes)
        assert shared >= 3
        if method == "joint" and slack is None:
            assert sizes == [0, 0, 0, 7]
        if slack:  # the best consistent desk spreads the objects as evenly as it can
            assert sizes == [1, 2, 2, 2]
            assert res.expected == pytest.approx(independent - 3 * (0.75 - 0.25 / 8), abs=1e-9)
        # realised, against truths drawn from the model's world: every pair the desk puts in one quadrant
        # is right at most when the truth shares it too (1/4), every NONE when the truth does not (3/4)
        placed = np.array([res.relations.quad[o] for o in scene.ids])
        same_truth = truth_quads[:, :, None] == truth_quads[:, None, :]
        same_desk = placed[:, None] == placed[None, :]
        iu = np.triu_indices(k, 1)
        none_right = (~same_truth & ~same_desk)[:, iu[0], iu[1]].sum(axis=1)
        best_dir_right = (same_truth & same_desk)[:, iu[0], iu[1]].sum(axis=1)  # an upper bound
        decoded_acc = ((truth_quads == placed).sum(axis=1) + none_right + best_dir_right).mean() / 28
        indep_acc = ((truth_quads == 1).sum(axis=1) + (~same_truth)[:, iu[0], iu[1]].sum(axis=1)).mean() / 28
        assert indep_acc - decoded_acc > 0.04, (method, slack, indep_acc, decoded_acc)
