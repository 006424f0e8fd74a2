"""The .mln/.db text formats: pracmln-style example files, round trips, and errors with file:line:col."""

from pathlib import Path

import pytest

from deskorg.mln.parse import (
    And,
    Atom,
    Const,
    Equiv,
    Implies,
    MLNParseError,
    Not,
    Or,
    Var,
    formula_text,
    parse_db,
    parse_mln,
    read_db,
    read_mln,
)

DATA = Path(__file__).parent / "data" / "mln"


def test_smokers_example_parses():
    mln = read_mln(DATA / "smokers.mln")
    assert mln.domains["person"] == ["Anna", "Bob", "Chris"]
    assert list(mln.predicates) == ["Smokes", "Cancer", "Friends"]
    assert mln.predicates["Friends"].types == ("person", "person")
    assert [f.weight for f in mln.formulas] == [1.5, 1.1]
    f2 = mln.formulas[1].node
    assert f2 == Implies(Atom("Friends", (Var("x"), Var("y"))),
                         Equiv(Atom("Smokes", (Var("x"),)), Atom("Smokes", (Var("y"),))))
    assert mln.formulas[1].line == 11
    dbs = read_db(DATA / "smokers.db", mln)
    assert len(dbs) == 2
    assert dbs[0].atoms[("Smokes", ("Anna",))] is True
    assert dbs[1].atoms[("Smokes", ("Chris",))] is False


def test_hard_formulas_and_functional_predicates():
    tweety = read_mln(DATA / "tweety.mln")
    assert [f.hard for f in tweety.formulas] == [False, True, True]
    objects = read_mln(DATA / "objects.mln")
    assert objects.predicates["is_a"].functional == 1
    assert objects.predicates["shape"].functional is None
    plus = objects.formulas[0].node
    assert plus == And((Atom("shape", (Var("o"), Var("s", plus=True))), Atom("is_a", (Var("o"), Var("c", plus=True)))))


def test_precedence_and_associativity():
    mln = parse_mln("t = {A}\np(t)\nq(t)\nr(t)\n1 p(?x) ^ q(?x) v r(?x)\n1 p(?x) => q(?x) => r(?x)\n"
                    "1 !p(?x) ^ q(?x)\n1 !(p(?x) v q(?x)) <=> r(A)\n")
    p, q, r = (Atom(n, (Var("x"),)) for n in "pqr")
    assert mln.formulas[0].node == Or((And((p, q)), r))
    assert mln.formulas[1].node == Implies(p, Implies(q, r))
    assert mln.formulas[2].node == And((Not(p), q))
    assert mln.formulas[3].node == Equiv(Not(Or((p, q))), Atom("r", (Const("A"),)))


@pytest.mark.parametrize("name", ["smokers", "tweety", "objects"])
def test_text_round_trip(name):
    mln = read_mln(DATA / f"{name}.mln")
    again = parse_mln(mln.text(), "again")
    assert again.domains == mln.domains
    assert again.predicates == mln.predicates
    assert [(f.node, f.weight) for f in again.formulas] == [(f.node, f.weight) for f in mln.formulas]
    dbs = read_db(DATA / f"{name}.db", mln)
    for db in dbs:
        assert parse_db(db.text(), mln)[0].atoms == db.atoms


def test_formula_text_keeps_meaning():
    mln = parse_mln("t = {A}\np(t)\nq(t)\n1 (p(?x) v q(?x)) ^ !(p(?x) => q(?x))\n1 (p(?x) <=> q(?x)) <=> p(A)\n")
    for f in mln.formulas:
        text = formula_text(f.node)
        assert parse_mln(f"t = {{A}}\np(t)\nq(t)\n1 {text}\n").formulas[0].node == f.node


BASE = "t = {A, B}\ns = {X, Y}\np(t)\nq(t, s!)\n"


@pytest.mark.parametrize("body, line, col, words", [
    ("1 r(?x)\n", 5, 3, "predicate 'r' is not declared"),
    ("1 p(?x, ?y)\n", 5, 3, "p takes 1 arguments"),
    ("1 p(?x) ^ q(?y, ?x)\n", 5, 17, "variable ?x is used as t and as s"),
    ("p(?x) ^ q(?x, A)\n", 5, 1, "formula has no weight"),
    ("1 p(?x) ^\n", 5, 10, "expected a formula, got end of line"),
    ("1 p(?x) q(?x, A)\n", 5, 9, "expected an operator"),
    ("1 p(?x) & q(?x, A)\n", 5, 9, "unexpected character '&'"),
    ("  #include other.mln\n", 5, 3, "directive #include is not supported"),
    ("1 p(?x).\n", 5, 8, "either a weight or a final '.'"),
    ("1 EXIST ?y (q(?x, ?y))\n", 5, 3, "quantifier EXIST is not supported"),
    # a weight in Arabic-Indic digits was read as 1.5 (the tokenizer's \d took any decimal digit)
    ("\u0661.5 p(?x)\n", 5, 1, "unexpected character"),
])
def test_mln_errors_name_file_line_column(body, line, col, words):
    with pytest.raises(MLNParseError) as e:
        parse_mln(BASE + body, "my.mln")
    assert str(e.value).startswith(f"my.mln:{line}:{col}: ")
    assert words in str(e.value)
    assert (e.value.line, e.value.col) == (line, col)


def test_domain_declaration_error():
    with pytest.raises(MLNParseError, match=r"^d.mln:2:10: expected ',' or '}'"):
        parse_mln("// c\nt = {A, B\np(t)\n", "d.mln")


@pytest.mark.parametrize("text, line, col, words", [
    ("p(A)\nr(A)\n", 2, 1, "predicate 'r' is not declared in base.mln"),
    ("p(A)\n---\np(?x)\n", 3, 3, "evidence must be ground"),
    ("0.5 p(A)\n", 1, 1, "soft evidence"),
    ("q(A)\n", 1, 1, "q takes 2 arguments"),
    ("p(A) ^ p(B)\n", 1, 6, "one ground atom a line"),
])
def test_db_errors_name_file_line_column(text, line, col, words):
    mln = parse_mln(BASE, "base.mln")
    with pytest.raises(MLNParseError) as e:
        parse_db(text, mln, "ev.db")
    assert str(e.value).startswith(f"ev.db:{line}:{col}: ")
    assert words in str(e.value)


def test_db_adds_constants_and_separates_worlds():
    mln = parse_mln(BASE)
    dbs = parse_db("p(A)\nq(C, B)\n---\n// second\np(D)\n", mln)
    assert dbs[0].domains == {"t": ["A", "C"], "s": ["B"]}
    assert dbs[1].domains["t"] == ["D"]


def test_domains_grow_in_linear_time_without_scanning_their_lists():
    # a .db naming n constants used to test each against the whole list (O(n^2)); membership is a set now
    from deskorg.mln import Evidence
    from deskorg.mln.syntax import DomainSets, Predicate

    class NoScan(list):
        def __contains__(self, item):
            raise AssertionError("a domain list was scanned for membership")

    db = Evidence(domains={"obj": NoScan()})
    pred = Predicate("holds", ("obj", "obj"))
    for i in range(2000):
        db.add(pred, (f"o{i}", f"o{(i * 7) % 2000}"))
    assert db.domains["obj"][:3] == ["o0", "o1", "o7"] and len(db.domains["obj"]) == 2000
    sets = DomainSets({"t": NoScan(["a"])})
    sets.add("t", ["b", "a", "c", "b"])
    assert sets.domains["t"] == ["a", "b", "c"]
    text = "obj = {" + ", ".join(f"O{i}" for i in range(3000)) + "}\nobj = {O5, X}\np(obj)\n"
    assert parse_mln(text).domains["obj"][-2:] == ["O2999", "X"]


def test_the_old_database_name_still_works_with_a_warning():
    import deskorg.mln
    from deskorg.mln import Evidence

    with pytest.warns(DeprecationWarning, match="deskorg.mln.Database is now deskorg.mln.Evidence"):
        assert deskorg.mln.Database is Evidence


def test_a_constant_in_other_digits_is_quoted_and_reads_back():
    from deskorg.mln.export import pracmln_constant
    from deskorg.mln.syntax import Const

    assert Const("12").text() == "12" and Const("-3.5").text() == "-3.5"
    assert Const("\u0661\u0662").text() == '"\u0661\u0662"'  # bare, the tokenizer no longer takes it as a number
    mln = parse_mln(BASE.replace("{X, Y}", "{X, " + Const("\u0661\u0662").text() + "}") + "1 q(?x, X)\n", "c.mln")
    assert "\u0661\u0662" in mln.domains["s"]
    assert pracmln_constant("12") == "12" and pracmln_constant("\u0661\u0662") != "\u0661\u0662"
