"""The MLN and evidence-database text formats (the pracmln/Alchemy subset in ``docs/mln-format.md``).

``parse_mln`` reads domain declarations (``color = {red, blue}``), predicate
declarations (``quad(obj, quad!)``, ``!`` marking the functionally determined
argument), weighted formulas (``1.5 color(?o,+?c) ^ quad(?o,+?q)``) and hard
formulas (``formula.``).  ``parse_db`` reads evidence databases: one ground
atom a line, ``!`` for false, ``---`` between databases.  Every error names
file, line and column (:class:`MLNParseError`).  The syntax tree and the parsed objects are
:mod:`deskorg.mln.syntax`'s (importable from here too).  Domains grow in linear time
(:class:`~deskorg.mln.syntax.DomainSets`): a .db file naming n constants costs O(n), not O(n^2).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

from ..core.reading import read_text
from ..errors import (
    MLNParseError,  # noqa: F401  (re-exported: defined in deskorg.errors)
)
from .syntax import (
    MLN,
    And,
    Atom,
    Const,
    DomainSets,
    Equal,
    Equiv,
    Evidence,
    Formula,
    Implies,
    Node,
    Not,
    Or,
    Predicate,
    Term,
    Var,
    atoms,
    formula_text,
    map_terms,
    substitute,
    variables,
)

#: the largest formula weight accepted: exp(weight) must stay finite in learning and inference
MAX_WEIGHT = 1e4


#: the syntax names this module re-exports (they lived here before mln/syntax.py)
__all__ = ["MAX_WEIGHT", "MAX_NESTING", "MLN", "And", "Atom", "Const", "DomainSets", "Equal", "Equiv", "Evidence",
           "Formula", "Implies", "MLNParseError", "Node", "Not", "Or", "Predicate", "Tok", "Var", "atoms",
           "formula_text", "map_terms", "parse_db", "parse_mln", "read_db", "read_error", "read_mln", "substitute",
           "variables"]


def __getattr__(name: str):
    if name == "Database":  # renamed: beside deskorg.web.db.Database the old name misled
        import warnings

        from .._deprecated import REMOVED_IN

        warnings.warn(f"deskorg.mln.parse.Database is now deskorg.mln.Evidence; the old name goes in deskorg {REMOVED_IN}",
                      DeprecationWarning, stacklevel=2)
        return Evidence
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


# ---------------------------------------------------------------------------------------- tokenizer
_TOKEN_RE = re.compile(r"""
    (?P<ws>[ \t\r]+)
  | (?P<equiv><=>) | (?P<implies>=>) | (?P<neq>=/=) | (?P<eq>=)
  | (?P<plusvar>\+\?[A-Za-z_][A-Za-z0-9_]*) | (?P<var>\?[A-Za-z_][A-Za-z0-9_]*)
  | (?P<num>[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?(?![A-Za-z_]))  # ASCII digits: \d takes Arabic-Indic ones too
  | (?P<ident>[A-Za-z_0-9][A-Za-z0-9_'\-]*)
  | (?P<str>"(?:[^"\\]|\\.)*")
  | (?P<sym>[()\{\},!^.*])
""", re.VERBOSE)


@dataclass(frozen=True)
class Tok:
    """One token of a formula line: its kind (a group name of the tokenizer), its text and its 1-based column."""

    kind: str
    text: str
    col: int  # 1-based


def _strip_comments(text: str, file: str = "<mln>") -> str:
    """Blank out // and /* */ comments, keeping every other character's line and column."""
    out, i, n = [], 0, len(text)
    in_str = False
    while i < n:
        c = text[i]
        if in_str:
            out.append(c)
            if c == "\\" and i + 1 < n:
                out.append(text[i + 1])
                i += 1
            elif c == '"':
                in_str = False
        elif c == '"':
            in_str = True
            out.append(c)
        elif text.startswith("//", i):
            j = text.find("\n", i)
            j = n if j < 0 else j
            out.append(" " * (j - i))
            i = j
            continue
        elif text.startswith("/*", i):
            j = text.find("*/", i + 2)
            if j < 0:  # silently dropping the rest of the file would hide every formula after it
                line = text.count("\n", 0, i) + 1
                col = i - (text.rfind("\n", 0, i) + 1) + 1
                raise MLNParseError(file, line, col, "comment '/*' is never closed, expected '*/'")
            j += 2
            out.append("".join(ch if ch == "\n" else " " for ch in text[i:j]))
            i = j
            continue
        else:
            out.append(c)
        i += 1
    return "".join(out)


def _tokens(line: str, file: str, lineno: int) -> list[Tok]:
    toks, pos = [], 0
    while pos < len(line):
        m = _TOKEN_RE.match(line, pos)
        if not m:
            raise MLNParseError(file, lineno, pos + 1, f"unexpected character {line[pos]!r}")
        kind = m.lastgroup
        if kind != "ws":
            text = m.group()
            if kind == "str":
                text = re.sub(r"\\(.)", r"\1", text[1:-1])
            elif kind == "sym":
                kind = text
            toks.append(Tok(kind, text, pos + 1))
        pos = m.end()
    return toks


#: the deepest a formula may nest (parentheses and negations); real formulas nest a few levels
MAX_NESTING = 100


class _Parser:
    """Recursive descent over one line's tokens: <=> < => < v < ^ < ! < atom."""

    def __init__(self, toks: list[Tok], file: str, line: int, endcol: int):
        self.toks, self.i, self.file, self.line, self.endcol = toks, 0, file, line, endcol
        self.depth = 0

    def peek(self, k: int = 0) -> Tok | None:
        j = self.i + k
        return self.toks[j] if j < len(self.toks) else None

    def error(self, msg: str, tok: Tok | None = None) -> MLNParseError:
        tok = tok if tok is not None else self.peek()
        return MLNParseError(self.file, self.line, tok.col if tok else self.endcol, msg)

    def expect(self, kind: str, what: str) -> Tok:
        t = self.peek()
        if t is None or t.kind != kind:
            got = f"{t.text!r}" if t else "end of line"
            raise self.error(f"expected {what}, got {got}")
        self.i += 1
        return t

    def is_or(self, t: Tok | None) -> bool:
        return t is not None and t.kind == "ident" and t.text == "v"

    def formula(self) -> Node:
        left = self.implication()
        t = self.peek()
        if t is not None and t.kind == "equiv":
            self.i += 1
            return Equiv(left, self.implication())
        return left

    def implication(self) -> Node:
        left = self.disjunction()
        t = self.peek()
        if t is not None and t.kind == "implies":
            self.i += 1
            return Implies(left, self.implication())
        return left

    def disjunction(self) -> Node:
        parts = [self.conjunction()]
        while self.is_or(self.peek()):
            self.i += 1
            parts.append(self.conjunction())
        return parts[0] if len(parts) == 1 else Or(tuple(parts))

    def conjunction(self) -> Node:
        parts = [self.unary()]
        while (t := self.peek()) is not None and t.kind == "^":
            self.i += 1
            parts.append(self.unary())
        return parts[0] if len(parts) == 1 else And(tuple(parts))

    def unary(self) -> Node:
        t = self.peek()
        if t is None:
            raise self.error("expected a formula, got end of line")
        if t.kind in ("!", "(") and self.depth >= MAX_NESTING:  # every later pass recurses over the tree too
            raise self.error(f"formula nested more than {MAX_NESTING} levels deep (parentheses and '!'), "
                             "expected a flatter formula")
        self.depth += 1
        try:
            return self._unary(t)
        finally:
            self.depth -= 1

    def _unary(self, t: Tok) -> Node:
        if t.kind == "!":
            self.i += 1
            return Not(self.unary())
        if t.kind == "(":
            self.i += 1
            node = self.formula()
            self.expect(")", "')'")
            return node
        if t.kind == "*":
            raise self.error("the '*' (exclusive) operator is not supported")
        if t.kind == "ident" and t.text.upper() in ("EXIST", "FORALL"):
            raise self.error(f"quantifier {t.text} is not supported (free variables are universally quantified)")
        nxt = self.peek(1)
        if t.kind in ("var", "plusvar", "ident", "num", "str") and nxt is not None and nxt.kind in ("eq", "neq"):
            left = self.term()
            neg = self.peek().kind == "neq"
            self.i += 1
            return Equal(left, self.term(), neg)
        if t.kind == "ident":
            self.i += 1
            pred = t.text
            self.expect("(", f"'(' after predicate {pred}")
            args = [self.term()]
            while (c := self.peek()) is not None and c.kind == ",":
                self.i += 1
                args.append(self.term())
            self.expect(")", "',' or ')'")
            return _PosAtom(pred, tuple(args), t.col, tuple(a.col for a in self._argtoks(len(args))))
        raise self.error(f"expected a formula, got {t.text!r}")

    def _argtoks(self, n: int) -> list[Tok]:
        # the argument tokens just consumed: every other token back from the ')'
        j = self.i - 2
        out = []
        for _ in range(n):
            out.append(self.toks[j])
            j -= 2
        return out[::-1]

    def term(self) -> Term:
        t = self.peek()
        if t is None:
            raise self.error("expected a variable or constant, got end of line")
        self.i += 1
        if t.kind == "var":
            return Var(t.text[1:])
        if t.kind == "plusvar":
            return Var(t.text[2:], plus=True)
        if t.kind in ("ident", "num", "str"):
            return Const(t.text)
        raise self.error(f"expected a variable or constant, got {t.text!r}", t)


@dataclass(frozen=True)
class _PosAtom(Atom):
    """An atom that remembers where it was written (for type errors); compares like Atom."""

    col: int = field(default=0, compare=False)
    argcols: tuple[int, ...] = field(default=(), compare=False)


def _strip_pos(node: Node) -> Node:
    if isinstance(node, Atom):
        return Atom(node.pred, node.args)
    if isinstance(node, Not):
        return Not(_strip_pos(node.child))
    if isinstance(node, And):
        return And(tuple(_strip_pos(c) for c in node.children))
    if isinstance(node, Or):
        return Or(tuple(_strip_pos(c) for c in node.children))
    if isinstance(node, Implies):
        return Implies(_strip_pos(node.left), _strip_pos(node.right))
    if isinstance(node, Equiv):
        return Equiv(_strip_pos(node.left), _strip_pos(node.right))
    return node


# ---------------------------------------------------------------------------------------- .mln
def _lines(text: str, file: str = "<mln>") -> Iterator[tuple[int, str]]:
    for i, line in enumerate(_strip_comments(text, file).split("\n"), 1):
        if line.strip():
            yield i, line.rstrip()


def _is_decl(toks: list[Tok]) -> bool:
    """``name(type, type!)``: identifiers separated by commas, optional '!' after each, nothing else."""
    if len(toks) < 3 or toks[0].kind != "ident" or toks[1].kind != "(" or toks[-1].kind != ")":
        return False
    expect_name = True
    for t in toks[2:-1]:
        if expect_name:
            if t.kind != "ident":
                return False
            expect_name = False
        elif t.kind == "!":
            continue
        elif t.kind == ",":
            expect_name = True
        else:
            return False
    return not expect_name


def parse_mln(text: str, file: str = "<mln>") -> MLN:
    """Parse an MLN text; raises :class:`MLNParseError` at the first problem (file, line, column)."""
    mln = MLN(source=file)
    domains = DomainSets(mln.domains)
    pending: list[tuple[int, int, Node, float | None]] = []
    for lineno, line in _lines(text, file):
        stripped = line.lstrip()
        col0 = len(line) - len(stripped) + 1
        if stripped.startswith("#"):
            word = stripped.split()[0]
            raise MLNParseError(file, lineno, col0, f"directive {word} is not supported")
        toks = _tokens(line, file, lineno)
        if len(toks) >= 2 and toks[0].kind == "ident" and toks[1].kind == "eq" and toks[0].text != "v":
            _domain_decl(toks, domains, file, lineno, len(line) + 1)
            continue
        if _is_decl(toks):
            _pred_decl(toks, mln, domains, file, lineno)
            continue
        weight: float | None
        if toks and toks[0].kind == "num":
            weight = float(toks[0].text)
            if not abs(weight) <= MAX_WEIGHT:
                raise MLNParseError(file, lineno, toks[0].col, f"weight {toks[0].text} is too large, expected "
                                    f"|weight| <= {MAX_WEIGHT:g} (write a hard formula as 'formula.')")
            body = toks[1:]
            if not body:
                raise MLNParseError(file, lineno, len(line) + 1, "expected a formula after the weight")
        elif toks and toks[0].kind == "ident" and toks[0].text.lower() in ("inf", "-inf", "nan"):
            raise MLNParseError(file, lineno, toks[0].col, f"weight {toks[0].text!r} is not a finite number; "
                                "write a hard formula as 'formula.'")
        elif toks and toks[-1].kind == ".":
            weight, body = None, toks[:-1]
        else:
            raise MLNParseError(file, lineno, col0, "formula has no weight: expected a number before it, "
                                "or '.' after it for a hard formula")
        if weight is not None and body and body[-1].kind == ".":
            raise MLNParseError(file, lineno, body[-1].col,
                                "a formula has either a weight or a final '.' (hard), not both")
        p = _Parser(body, file, lineno, len(line) + 1)
        node = p.formula()
        if p.peek() is not None:
            t = p.peek()
            raise MLNParseError(file, lineno, t.col,
                                f"expected an operator (^ v => <=>) or end of formula, got {t.text!r}")
        pending.append((lineno, col0, node, weight))
    for lineno, col0, node, weight in pending:
        _typecheck(node, mln, domains, file, lineno, col0)
        mln.formulas.append(Formula(_strip_pos(node), weight, lineno))
    return mln


def _domain_decl(toks: list[Tok], domains: DomainSets, file: str, lineno: int, endcol: int) -> None:
    p = _Parser(toks, file, lineno, endcol)
    name = p.expect("ident", "a domain name").text
    p.expect("eq", "'='")
    p.expect("{", "'{'")
    vals: list[str] = []
    while True:
        t = p.peek()
        if t is None or t.kind not in ("ident", "num", "str"):
            raise p.error("expected a constant")
        p.i += 1
        vals.append(t.text)
        t = p.peek()
        if t is not None and t.kind == ",":
            p.i += 1
            continue
        p.expect("}", "',' or '}'")
        break
    if p.peek() is not None:
        raise p.error(f"unexpected {p.peek().text!r} after the domain declaration")
    domains.add(name, vals)


def _pred_decl(toks: list[Tok], mln: MLN, domains: DomainSets, file: str, lineno: int) -> None:
    name = toks[0].text
    types, functional = [], None
    for t in toks[2:-1]:
        if t.kind == "ident":
            types.append(t.text)
        elif t.kind == "!":
            if functional is not None:
                raise MLNParseError(file, lineno, t.col, f"predicate {name}: only one argument may be functional (!)")
            functional = len(types) - 1
    if name in mln.predicates:
        raise MLNParseError(file, lineno, toks[0].col, f"predicate {name} is declared twice")
    mln.predicates[name] = Predicate(name, tuple(types), functional)
    for t in types:
        domains.add(t, ())


def _typecheck(node: Node, mln: MLN, domains: DomainSets, file: str, lineno: int, col0: int) -> None:
    """Predicates declared, arities right, every variable of one type; adds formula constants to domains."""
    vtypes: dict[str, str] = {}
    consts: list[tuple[str, str]] = []
    for a in atoms(node):
        col = getattr(a, "col", col0)
        pred = mln.predicates.get(a.pred)
        if pred is None:
            known = ", ".join(mln.predicates) or "none declared"
            raise MLNParseError(file, lineno, col, f"predicate {a.pred!r} is not declared (declared: {known})")
        if len(a.args) != len(pred.types):
            raise MLNParseError(file, lineno, col, f"{a.pred} takes {len(pred.types)} arguments "
                                f"({', '.join(pred.types)}), got {len(a.args)}")
        argcols = getattr(a, "argcols", ()) or (col,) * len(a.args)
        for t, typ, c in zip(a.args, pred.types, argcols):
            if isinstance(t, Var):
                prev = vtypes.setdefault(t.name, typ)
                if prev != typ:
                    raise MLNParseError(file, lineno, c, f"variable ?{t.name} is used as {prev} and as {typ}")
            else:
                consts.append((typ, t.value))
    for typ, v in consts:
        domains.add(typ, (v,))
    _check_equalities(node, vtypes, file, lineno, col0)


def _check_equalities(node: Node, vtypes: dict[str, str], file: str, lineno: int, col0: int) -> None:
    if isinstance(node, Equal):
        for t in (node.left, node.right):
            if isinstance(t, Var) and t.name not in vtypes:
                raise MLNParseError(file, lineno, col0, f"variable ?{t.name} in an equality appears in no atom")
        if isinstance(node.left, Const) and isinstance(node.right, Const):
            raise MLNParseError(file, lineno, col0, "an equality needs at least one variable")
    elif isinstance(node, Not):
        _check_equalities(node.child, vtypes, file, lineno, col0)
    elif isinstance(node, (And, Or)):
        for c in node.children:
            _check_equalities(c, vtypes, file, lineno, col0)
    elif isinstance(node, (Implies, Equiv)):
        _check_equalities(node.left, vtypes, file, lineno, col0)
        _check_equalities(node.right, vtypes, file, lineno, col0)


def read_error(problems) -> MLNParseError:
    """The :class:`MLNParseError` for the first of ``problems`` (what :func:`read_text` found), for MLN readers."""
    p = problems[0]
    return MLNParseError(p.file, p.line, None, p.message)  # no column: the message places it, if anything


def read_mln(path: str | Path) -> MLN:
    """Read and parse an .mln file (errors name the file)."""
    text, name = read_text(path, "an .mln text file", read_error)
    return parse_mln(text, name)


# ---------------------------------------------------------------------------------------- .db
def parse_db(text: str, mln: MLN, file: str = "<db>") -> list[Evidence]:
    """Parse evidence databases (separated by ``---``) against ``mln``'s predicates.

    Each line is a ground atom (``pred(C1, C2)``), ``!atom`` for false, or a
    domain declaration.  Raises :class:`MLNParseError` naming file, line, column.
    """
    dbs = [Evidence(name=f"{file}#1")]
    for lineno, line in _lines(text, file):
        stripped = line.strip()
        col0 = len(line) - len(line.lstrip()) + 1
        if re.fullmatch(r"-{3,}", stripped):
            dbs.append(Evidence(name=f"{file}#{len(dbs) + 1}"))
            continue
        toks = _tokens(line, file, lineno)
        if len(toks) >= 2 and toks[0].kind == "ident" and toks[1].kind == "eq":
            _domain_decl(toks, dbs[-1].domain_sets(), file, lineno, len(line) + 1)
            continue
        truth = True
        if toks[0].kind == "num":
            raise MLNParseError(file, lineno, toks[0].col, "soft evidence (a weight before an atom) is not supported")
        if toks[0].kind == "!":
            truth, toks = False, toks[1:]
        p = _Parser(toks, file, lineno, len(line) + 1)
        node = p.unary()
        if p.peek() is not None:
            raise p.error(f"expected one ground atom a line, got {p.peek().text!r}")
        if not isinstance(node, Atom):
            raise MLNParseError(file, lineno, col0, "expected a ground atom such as smokes(Anna)")
        pred = mln.predicates.get(node.pred)
        if pred is None:
            raise MLNParseError(file, lineno, getattr(node, "col", col0),
                                f"predicate {node.pred!r} is not declared in {mln.source}")
        if len(node.args) != len(pred.types):
            raise MLNParseError(file, lineno, getattr(node, "col", col0),
                                f"{node.pred} takes {len(pred.types)} arguments, got {len(node.args)}")
        for a, c in zip(node.args, getattr(node, "argcols", ()) or (col0,) * len(node.args)):
            if isinstance(a, Var):
                raise MLNParseError(file, lineno, c, f"evidence must be ground; got variable {a.text()}")
        dbs[-1].add(pred, [a.value for a in node.args], truth)
    return [d for d in dbs if d.atoms] or dbs[:1]


def read_db(path: str | Path, mln: MLN) -> list[Evidence]:
    """Read and parse a .db evidence file against ``mln`` (errors name the file)."""
    text, name = read_text(path, "a .db evidence file", read_error)
    return parse_db(text, mln, name)

