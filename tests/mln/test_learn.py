"""Learning at its edges: bad settings, determinism, what the prior does, duplicated data, hard formulas."""

import math

import numpy as np
import pytest

from deskorg.errors import InputError
from deskorg.mln.learn import EXACT, learn
from deskorg.mln.parse import parse_db, parse_mln

MLN_TEXT = """
color = {Red, Blue}
quad = {1, 2, 3}
color(obj, color)
quad(obj, quad!)
0 color(?o,+?c) ^ quad(?o,+?q)
quad(?o, 3) => !color(?o, Blue).
"""
DB_TEXT = """color(A, Red)
quad(A, 1)
color(B, Red)
quad(B, 1)
color(C, Blue)
quad(C, 2)
---
color(D, Red)
quad(D, 3)
color(E, Blue)
quad(E, 1)
"""


def _data(n_copies=1):
    mln = parse_mln(MLN_TEXT, "q.mln")
    return mln, parse_db(DB_TEXT, mln, "q.db") * n_copies


def _weights(compiled, res):
    return dict(zip(compiled.texts(), res.weights))


@pytest.mark.parametrize("sigma", [0, -1.0, float("nan")])
def test_a_sigma_that_is_not_positive_is_refused(sigma):
    mln, dbs = _data()
    with pytest.raises(InputError, match="sigma: .* is not a positive number"):
        learn(mln, dbs, ["quad"], sigma=sigma)


def test_no_databases_is_refused():
    mln, _ = _data()
    with pytest.raises(InputError, match="at least one database"):
        learn(mln, [], ["quad"])
    with pytest.raises(InputError, match="at least one database"):
        learn(mln, iter([]), ["quad"])


def test_learning_is_deterministic_exact_and_leaves_hard_formulas_unweighted():
    mln, dbs = _data()
    c1, r1 = learn(mln, dbs, ["quad"])
    c2, r2 = learn(mln, list(dbs), ["quad"])
    assert np.array_equal(r1.weights, r2.weights) and r1.method == EXACT and r1.converged
    assert r1.n_blocks == 5 and (r1.weights[c1.hard] == 0).all()


def test_each_value_group_sums_to_zero_and_the_seen_value_leads():
    # the Gaussian prior picks, among weights giving the same probabilities, the one nearest zero
    mln, dbs = _data()
    compiled, res = learn(mln, dbs, ["quad"])
    w = _weights(compiled, res)
    for c in ("Red", "Blue"):
        group = [w[f"color(?o,{c}) ^ quad(?o,{q})"] for q in (1, 2, 3)]
        assert abs(sum(group)) < 1e-5, (c, group)
    # red objects sat in 1 (twice) and 3 (once), never in 2
    red = [w[f"color(?o,Red) ^ quad(?o,{q})"] for q in (1, 2, 3)]
    assert red[0] > red[2] > red[1]


def test_twice_the_data_is_the_data_under_a_prior_sqrt2_wider():
    # -2 LL + |w|^2 / (2 s^2) has the optimum of -LL + |w|^2 / (2 (s sqrt 2)^2)
    mln, dbs = _data()
    _, twice = learn(mln, dbs * 2, ["quad"], sigma=1.0, tol=1e-10)
    _, wider = learn(mln, dbs, ["quad"], sigma=math.sqrt(2), tol=1e-10)
    assert np.allclose(twice.weights, wider.weights, atol=1e-5)
    assert twice.log_likelihood == pytest.approx(2 * wider.log_likelihood, rel=1e-6)


def test_a_tighter_prior_gives_smaller_weights_and_max_iter_is_honoured():
    mln, dbs = _data()
    _, loose = learn(mln, dbs, ["quad"], sigma=10.0)
    _, tight = learn(mln, dbs, ["quad"], sigma=0.1)
    assert np.abs(tight.weights).max() < np.abs(loose.weights).max() / 5
    _, short = learn(mln, dbs, ["quad"], max_iter=1)
    assert short.n_iter <= 1 and not short.converged


def test_data_that_breaks_a_hard_formula_is_refused():
    mln = parse_mln(MLN_TEXT, "q.mln")
    dbs = parse_db("color(A, Blue)\nquad(A, 3)\n", mln, "bad.db")
    with pytest.raises(InputError, match="1 observed query value.* violate a hard formula"):
        learn(mln, dbs, ["quad"])
