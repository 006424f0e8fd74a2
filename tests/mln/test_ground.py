"""Grounding at its edges: bounds, inconsistent evidence, empty worlds, block names, partial observations."""

import importlib

import numpy as np
import pytest

from deskorg.errors import DeskorgError, GroundingLimit, InputError, NotFoundError
from deskorg.mln.ground import Compiled, ground
from deskorg.mln.parse import parse_db, parse_mln

DESK = """
color = {Red, Blue}
quad = {1, 2}
dir = {E, W}
color(obj, color)
quad(obj, quad!)
dir(obj, obj, dir!)
0 color(?o,+?c) ^ quad(?o,+?q)
0 color(?o1,+?c1) ^ color(?o2,+?c2) ^ dir(?o1,?o2,+?d)
"""


def _net(db_text, mln_text=DESK, query=("quad", "dir")):
    mln = parse_mln(mln_text, "desk.mln")
    db = parse_db(db_text, mln, "d.db")[0]
    return ground(Compiled(mln, list(query), [db]), db)


def test_blocks_are_named_by_their_atoms_and_an_unknown_block_is_not_found():
    net = _net("color(A, Red)\ncolor(B, Blue)\nquad(A, 1)\n")
    labels = [net.block_label(b) for b in range(net.n_blocks)]
    assert labels[:2] == ["quad(A, ?)", "quad(B, ?)"] and "dir(A, B, ?)" in labels and len(set(labels)) == len(labels)
    with pytest.raises(NotFoundError, match=f"block {net.n_blocks}: the network has blocks 0 to {net.n_blocks - 1}"):
        net.block_label(net.n_blocks)


def test_unobserved_blocks_stay_unknown_and_observed_ones_carry_their_value():
    net = _net("color(A, Red)\ncolor(B, Blue)\nquad(A, 2)\ndir(A, B, W)\n")
    q, d = net.preds["quad"], net.preds["dir"]
    assert net.x[q.offset] == 1 and net.x[q.offset + 1] == -1  # quad(A) = 2 (index 1); quad(B) unknown
    ab = d.offset + int(np.ravel_multi_index((0, 1), d.shape))
    assert net.x[ab] == d.values.index("W") and (net.x[d.offset:d.offset + d.count] >= 0).sum() == 1


def test_two_true_values_of_a_functional_block_are_refused_naming_both():
    with pytest.raises(InputError, match=r"d.db#1: quad is functional but quad\(A, 2\) and quad\(... 1\) are both true"):
        _net("color(A, Red)\nquad(A, 1)\nquad(A, 2)\n")


def test_a_world_without_objects_grounds_to_no_blocks():
    net = _net("color(A, Red)\n", mln_text=DESK.replace("color(obj, color)", "color(obj, color)\nlonely(thing)"),
               query=("lonely",))
    assert net.n_blocks == 0 and net.decomposable and net.unary_scores(np.zeros(net.U.shape[1])).shape == (0, 1)


def test_a_formula_with_too_many_bindings_is_refused_with_its_line(monkeypatch):
    # (deskorg.mln.ground the attribute is the function: the package exports it lazily)
    monkeypatch.setattr(importlib.import_module("deskorg.mln.ground"), "MAX_GROUNDINGS", 10)
    objs = "".join(f"color(O{i}, Red)\n" for i in range(4))  # 4 x 4 ordered pairs = 16 bindings > 10
    with pytest.raises(DeskorgError, match=r"desk.mln:9: formula grounds to 16 bindings in database d.db#1, "
                                           r"more than 10; use fewer variables or constants") as e:
        _net(objs)
    assert isinstance(e.value, InputError)
    err = GroundingLimit(16, 10)
    assert (err.n, err.limit, str(err)) == (16, 10, "16 groundings, more than 10") and isinstance(err, ValueError)


def test_one_block_formulas_over_objects_alike_give_them_the_same_scores():
    # the collapse in learning and the ties in decoding rest on this: equal evidence, equal rows of U
    net = _net("color(A, Red)\ncolor(B, Red)\ncolor(C, Blue)\n")
    w = np.random.default_rng(0).normal(size=net.U.shape[1])
    s = net.unary_scores(w)
    q = net.preds["quad"]
    assert np.array_equal(s[q.offset], s[q.offset + 1]) and not np.array_equal(s[q.offset], s[q.offset + 2])
