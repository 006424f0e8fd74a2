"""Issue 16: the MLN reader and grounding are bounded; comments and weights that would mislead are errors."""

from __future__ import annotations

import time

import pytest

from deskorg.mln.ground import MAX_EXPANDED_FORMULAS, Compiled
from deskorg.mln.parse import MLNParseError, parse_mln, read_mln

DECL = "t = {" + ", ".join(f"C{i}" for i in range(10)) + "}\np(t)\nq(t, t!)\n"


def test_seven_plus_variables_over_ten_constants_are_refused_at_once():
    vs = " ^ ".join(f"p(+?v{i})" for i in range(7))
    mln = parse_mln(DECL + f"1.0 {vs}\n", "big.mln")
    t = time.perf_counter()
    with pytest.raises(ValueError, match=f"big.mln:4: formula expands to 10,000,000 formulas.*{MAX_EXPANDED_FORMULAS:,}"):
        Compiled(mln, ["q"])
    assert time.perf_counter() - t < 5


def test_unclosed_block_comment_is_located():
    with pytest.raises(MLNParseError, match=r"x.mln:4:5: comment '/\*' is never closed"):
        parse_mln(DECL + "1.0 /* p(?a)\n0.5 p(?b)\n", "x.mln")
    parse_mln(DECL + "/* fine */ 1.0 p(?a)\n", "x.mln")


@pytest.mark.parametrize("w", ["1e308", "-1e308", "1e5"])
def test_huge_weights_are_refused(w):
    with pytest.raises(MLNParseError, match=f"x.mln:4:1: weight {w} is too large"):
        parse_mln(DECL + f"{w} p(?a)\n", "x.mln")


def test_read_mln_accepts_a_bom_and_names_a_missing_file(tmp_path):
    p = tmp_path / "a.mln"
    p.write_bytes(b"\xef\xbb\xbf" + (DECL + "1.0 p(?a)\n").encode())
    assert len(read_mln(p).formulas) == 1
    with pytest.raises(MLNParseError, match=r"nope.mln: file not found"):
        read_mln(tmp_path / "nope.mln")
