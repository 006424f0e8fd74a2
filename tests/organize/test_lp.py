"""The realisability LPs' solver gives linprog(method="highs")'s answers (status, solution, row duals)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linprog

import deskorg.organize._lp as lp
from deskorg.datasets.study import load_study
from deskorg.organize.constraints import Geometry


def _linprog(c, a, b, lb, ub):
    bounds = [(None if np.isinf(x) else x, None if np.isinf(y) else y) for x, y in zip(lb, ub)]
    return linprog(c, A_ub=a, b_ub=b, bounds=bounds, method="highs")


def _random_lps(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        k = int(rng.integers(2, 8))
        m = int(rng.integers(1, 12))
        a = rng.normal(size=(m, k)) * (rng.random((m, k)) < 0.6)  # some exact zeros, as the decoder's rows
        b = rng.normal(size=m)
        lb = np.where(rng.random(k) < 0.2, -np.inf, -rng.random(k))
        ub = np.where(rng.random(k) < 0.2, np.inf, rng.random(k))
        yield rng.normal(size=k), a, b, lb, ub


@pytest.mark.parametrize("seed", [0, 1])
def test_solve_is_linprogs_answer(seed):
    statuses = set()
    for c, a, b, lb, ub in _random_lps(150, seed):
        got, want = lp.solve(c, a, b, lb, ub), _linprog(c, a, b, lb, ub)
        statuses.add(want.status)
        assert (got.status == 0) == (want.status == 0)  # the decoder reads 0 (optimal) or not
        if want.status == 0:
            np.testing.assert_array_equal(got.x, want.x)
            np.testing.assert_array_equal(got.marginals, want.ineqlin.marginals)
        else:
            assert got.x is None
    assert 0 in statuses and statuses - {0}  # both optimal and failing LPs were compared


def test_without_the_binding_it_asks_linprog(monkeypatch):
    c, a, b, lb, ub = next(_random_lps(1, 3))
    want = lp.solve(c, a, b, lb, ub)
    monkeypatch.setattr(lp, "_CORE", None)
    got = lp.solve(c, a, b, lb, ub)
    assert (got.status == 0) == (want.status == 0)  # the decoder reads 0 (optimal) or not
    if want.status == 0:
        np.testing.assert_array_equal(got.x, want.x)


def test_geometry_witness_and_conflict_read_the_solver():
    s = load_study()[0]
    geo = Geometry(s)
    a, b, c = s.ids[:3]
    quad = {i: 1 for i in s.ids}
    assert geo.witness(quad, {(a, b): ("E", "W")}, [a, b]) is not None
    cycle = {(a, b): ("E", "W"), (b, c): ("E", "W"), (a, c): ("W", "E")}  # a east of b east of c west of a
    assert geo.witness(quad, cycle, [a, b, c]) is None
    assert geo.conflict(quad, cycle, [a, b, c]) == sorted(cycle)
