"""The greedy's difference-constraint prefilter changes no verdict: the same pairs as the LP-only greedy."""

from __future__ import annotations

import itertools

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from deskorg.datasets.simulate import simulate_study
from deskorg.organize import constraints as _constraints
from deskorg.organize.constraints import DIR_OPTIONS, OPT_IN_AB, OPT_IN_BA, Geometry
from deskorg.organize.decoding.study import greedy


def _random_case(objects: int, seed: int, quadrants: int):
    """A simulated desk (real footprints), random quadrants among the first ``quadrants``, and a queue
    of its same-quadrant pairs in random order, each with its options in random order."""
    scene = simulate_study(participants=1, scenes=1, objects=objects, seed=seed)[0].unplaced()
    rng = np.random.default_rng(seed)
    quad = {i: int(rng.integers(1, quadrants + 1)) for i in scene.ids}
    options = list(DIR_OPTIONS) + [OPT_IN_AB, OPT_IN_BA]
    pairs = [p for p in itertools.combinations(scene.ids, 2) if quad[p[0]] == quad[p[1]]]
    rng.shuffle(pairs)
    queue = [(tuple(p), [options[int(j)] for j in rng.permutation(len(options))]) for p in pairs]
    return scene, quad, queue


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(objects=st.integers(3, 9), seed=st.integers(0, 10_000), quadrants=st.integers(1, 2))
def test_prefiltered_greedy_accepts_exactly_the_lp_only_greedys_pairs(objects, seed, quadrants):
    scene, quad, queue = _random_case(objects, seed, quadrants)
    geo = Geometry(scene)
    for q in set(quad.values()):
        members = [i for i in scene.ids if quad[i] == q]
        if len(members) < 2:
            continue
        sub = [(p, o) for p, o in queue if quad[p[0]] == q]
        fast = greedy(geo, quad, sub, members=members)
        slow = greedy(geo, quad, sub, members=members, prefilter=False)
        assert fast == slow


def test_the_prefilter_does_reject_options_and_only_unrealisable_ones(monkeypatch):
    """On crowded one-quadrant desks the prefilter proves some options infeasible (so it saves LPs),
    and every option it rejects is one the LP finds unrealisable too."""
    rejected = 0
    real = Geometry.surely_infeasible

    def checked(self, quad, pairs, members):
        nonlocal rejected
        got = real(self, quad, pairs, members)
        if got:
            rejected += 1
            assert self.witness(quad, pairs, members) is None
        return got

    monkeypatch.setattr(_constraints.Geometry, "surely_infeasible", checked)
    for seed in range(4):
        scene, quad, queue = _random_case(8, seed, 1)
        greedy(Geometry(scene), quad, queue, members=list(scene.ids))
    assert rejected > 0
