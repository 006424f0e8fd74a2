"""Inference at its edges: padded values, impossible hard formulas, shapes by predicate, seeds."""

import numpy as np
import pytest

from deskorg.errors import InputError
from deskorg.mln.ground import Compiled, ground
from deskorg.mln.infer import by_predicate, gibbs_marginals, map_state, marginals
from deskorg.mln.parse import parse_db, parse_mln

MLN_TEXT = """
color = {Red, Blue}
quad = {1, 2, 3}
side = {L, R}
color(obj, color)
quad(obj, quad!)
side(obj, side!)
0 color(?o,+?c) ^ quad(?o,+?q)
0 color(?o,+?c) ^ side(?o,+?s)
quad(?o, 3) => !color(?o, Blue).
"""


def _net(db_text, mln_text=MLN_TEXT, query=("quad", "side")):
    mln = parse_mln(mln_text, "i.mln")
    db = parse_db(db_text, mln, "i.db")[0]
    compiled = Compiled(mln, list(query), [db])
    w = np.random.default_rng(3).normal(0, 1.5, compiled.n_formulas)
    return ground(compiled, db), np.where(compiled.hard, 0.0, w)


def test_marginals_are_distributions_over_each_blocks_own_values():
    net, w = _net("color(A, Red)\ncolor(B, Blue)\n")
    p = marginals(net, w)
    assert p.shape == (4, 3) and np.allclose(p.sum(1), 1)
    side = net.preds["side"]
    assert (p[side.offset:side.offset + side.count, 2] == 0).all()  # two values, padded to three
    quad = net.preds["quad"]
    assert p[quad.offset + 1, 2] == 0 and p[quad.offset, 2] > 0  # the hard formula: blue B never in 3
    parts = by_predicate(net, p)
    assert parts["quad"].shape == (2, 3) and parts["side"].shape == (2, 2)
    assert by_predicate(net, map_state(net, w))["side"].shape == (2,)


def test_map_state_is_the_argmax_of_exact_marginals():
    net, w = _net("color(A, Red)\ncolor(B, Blue)\ncolor(C, Red)\n")
    assert np.array_equal(map_state(net, w), marginals(net, w).argmax(1))


def test_hard_formulas_no_world_can_meet_are_refused_naming_the_database():
    text = MLN_TEXT.replace("quad(?o, 3) => !color(?o, Blue).",
                            "quad(?o, 3) => !color(?o, Blue).\nquad(?o, 1) v quad(?o, 2) => !color(?o, Blue).")
    net, w = _net("color(A, Blue)\n", mln_text=text)
    with pytest.raises(InputError, match="i.db#1: a query block has no value allowed by the hard formulas"):
        map_state(net, w)


def test_gibbs_is_seeded_and_matches_the_exact_answer_where_nothing_couples():
    net, w = _net("color(A, Red)\ncolor(B, Blue)\n")
    exact = marginals(net, w)
    # no factor couples two blocks here: the sampler returns the exact softmax, whatever the seed
    assert np.array_equal(gibbs_marginals(net, w, random_state=0), exact)
    coupled_text = MLN_TEXT + "1.5 quad(?o, 1) ^ side(?o, L)\n"
    cnet, cw = _net("color(A, Red)\ncolor(B, Blue)\n", mln_text=coupled_text)
    assert not cnet.decomposable
    a = gibbs_marginals(cnet, cw, n_sweeps=300, burn_in=20, random_state=5)
    b = gibbs_marginals(cnet, cw, n_sweeps=300, burn_in=20, random_state=5)
    c = gibbs_marginals(cnet, cw, n_sweeps=300, burn_in=20, random_state=6)
    assert np.array_equal(a, b) and not np.array_equal(a, c) and np.allclose(a.sum(1), 1)


def test_huge_weights_give_certainty_not_nan():
    net, w = _net("color(A, Red)\n")
    p = marginals(net, w * 1e6)
    assert np.isfinite(p).all() and np.allclose(p.sum(1), 1) and set(np.round(p.max(1), 12)) == {1.0}
