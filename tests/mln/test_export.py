"""Export at its edges: pracmln's constant rules, collisions, the expanded MLN and the round trip back."""

import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from deskorg.errors import InputError
from deskorg.mln.export import (
    canonical_constants,
    expanded_mln,
    pracmln_constant,
    pracmln_db_text,
    pracmln_mln_text,
    write_pracmln,
)
from deskorg.mln.ground import Compiled
from deskorg.mln.parse import parse_db, parse_mln

PRACMLN_CONSTANT = re.compile(r"-?\d+|[A-Z][A-Za-z0-9_\-']*")
MLN_TEXT = """
color = {red, blue}
quad = {1, 2}
color(obj, color)
quad(obj, quad!)
0 color(?o,+?c) ^ quad(?o,+?q)
quad(?o, 2) => !color(?o, blue).
"""


@given(st.text(min_size=1, max_size=12))
@settings(max_examples=200, deadline=None)
def test_every_constant_becomes_one_pracmln_accepts(c):
    assert PRACMLN_CONSTANT.fullmatch(pracmln_constant(c)), (c, pracmln_constant(c))


@given(st.lists(st.text(min_size=1, max_size=6), min_size=2, max_size=8, unique=True))
@settings(max_examples=200, deadline=None)
def test_two_constants_meet_only_when_they_differ_in_their_first_letters_case(cs):
    written = {}
    for c in cs:
        p = pracmln_constant(c)
        if p in written:
            other = written[p]
            assert other[1:] == c[1:] and other[0].lower() == c[0].lower(), (other, c, p)
        written[p] = c


def test_plain_names_stay_readable():
    assert [pracmln_constant(c) for c in ("12", "-3", "red", "Blue", "o'clock")] == ["12", "-3", "Red", "Blue",
                                                                                   "O'clock"]
    odd = pracmln_constant("o.x")
    assert odd.startswith("O_x--") and odd != pracmln_constant("o_x")


def test_constants_that_would_meet_are_refused_naming_both():
    mln = parse_mln("thing = {o1, O1}\nis(thing)\n1 is(o1)\n", "m.mln")
    with pytest.raises(InputError, match="constants 'o1' and 'O1' would both be written as 'O1' for pracmln"):
        pracmln_mln_text(mln)
    db = parse_db("is(o1)\n!is(O1)\n", mln, "d.db")
    with pytest.raises(InputError, match="'o1' and 'O1'"):
        pracmln_db_text(db)


def test_the_expanded_mln_has_one_weighted_formula_per_weight_and_reads_back():
    mln = parse_mln(MLN_TEXT, "e.mln")
    compiled = Compiled(mln, ["quad"])
    w = np.where(compiled.hard, 0.0, np.arange(compiled.n_formulas, dtype=float) - 1.5)
    out = expanded_mln(compiled, w)
    assert len(out.formulas) == compiled.n_formulas
    assert [f.hard for f in out.formulas] == list(compiled.hard)
    assert [f.weight for f in out.formulas if not f.hard] == list(w[~compiled.hard])
    assert "+?" not in "".join(f.text() for f in out.formulas)
    # written for pracmln (constants capitalised), read back and renamed to ours: the same formulas
    back = parse_mln(pracmln_mln_text(out), "pracmln.mln")
    canon = canonical_constants(back, {"color": ["red", "blue"], "quad": ["1", "2"]})
    assert [f.text() for f in canon.formulas] == [f.text() for f in out.formulas]


def test_databases_are_separated_and_false_atoms_kept():
    mln = parse_mln(MLN_TEXT, "e.mln")
    dbs = parse_db("color(a, red)\n!quad(a, 2)\n---\ncolor(b, blue)\n", mln, "d.db")
    assert pracmln_db_text(dbs) == "color(A, Red)\n!quad(A, 2)\n---\ncolor(B, Blue)\n"


def test_writing_replaces_a_file_whole_and_leaves_no_temporary(tmp_path):
    mln = parse_mln(MLN_TEXT, "e.mln")
    path = tmp_path / "out.mln"
    path.write_text("old contents that are much longer than nothing\n" * 100)
    write_pracmln(mln, path)
    assert path.read_text() == pracmln_mln_text(mln) and sorted(p.name for p in tmp_path.iterdir()) == ["out.mln"]
