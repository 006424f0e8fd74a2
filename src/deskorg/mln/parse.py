"""The MLN and evidence-database text formats (the pracmln/Alchemy subset in ``docs/mln-format.md``).

``parse_mln`` reads domain declarations (``color = {red, blue}``), predicate
declarations (``quad(obj, quad!)``, ``!`` marking the functionally determined
argument), weighted formulas (``1.5 color(?o,+?c) ^ quad(?o,+?q)``) and hard
formulas (``formula.``).  ``parse_db`` reads evidence databases: one ground
atom a line, ``!`` for false, ``---`` between databases.  Every error names
file, line and column (:class:`MLNParseError`).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator, Sequence, Union

from ..core.reading import read_text
from ..errors import (
    InputError,
    MLNParseError,  # noqa: F401  (re-exported: defined in deskorg.errors)
)

#: the largest formula weight accepted: exp(weight) must stay finite in learning and inference
MAX_WEIGHT = 1e4


# ---------------------------------------------------------------------------------------- formula AST
@dataclass(frozen=True)
class Var:
    """A variable ``?name``; ``plus`` for ``+?name`` (the formula is expanded once per value)."""

    name: str
    plus: bool = False

    def text(self) -> str:
        return ("+?" if self.plus else "?") + self.name


@dataclass(frozen=True)
class Const:
    value: str

    def text(self) -> str:
        return self.value if _IDENT_RE.fullmatch(self.value) or _NUM_RE.fullmatch(self.value) \
            else '"' + self.value.replace('"', '\\"') + '"'


Term = Union[Var, Const]


@dataclass(frozen=True)
class Atom:
    pred: str
    args: tuple[Term, ...]


@dataclass(frozen=True)
class Equal:
    """``a = b`` (``negated``: ``a =/= b``) between terms of one type."""

    left: Term
    right: Term
    negated: bool = False


@dataclass(frozen=True)
class Not:
    child: "Node"


@dataclass(frozen=True)
class And:
    children: tuple["Node", ...]


@dataclass(frozen=True)
class Or:
    children: tuple["Node", ...]


@dataclass(frozen=True)
class Implies:
    left: "Node"
    right: "Node"


@dataclass(frozen=True)
class Equiv:
    left: "Node"
    right: "Node"


Node = Union[Atom, Equal, Not, And, Or, Implies, Equiv]
_PREC = {Equiv: 1, Implies: 2, Or: 3, And: 4, Not: 5, Atom: 6, Equal: 6}


def formula_text(node: Node, subst: dict[str, str] | None = None) -> str:
    """Formula syntax for ``node``; ``subst`` replaces (plus-)variables by constants."""

    def term(t: Term) -> str:
        if isinstance(t, Var) and subst and t.name in subst:
            return Const(subst[t.name]).text()
        return t.text()

    def go(n: Node, minp: int) -> str:
        # wrap a child whose operator binds more loosely than its place needs
        if isinstance(n, Atom):
            s = f"{n.pred}({','.join(term(a) for a in n.args)})"
        elif isinstance(n, Equal):
            s = f"{term(n.left)} {'=/=' if n.negated else '='} {term(n.right)}"
        elif isinstance(n, Not):
            s = "!" + go(n.child, 5)
        elif isinstance(n, And):
            s = " ^ ".join(go(c, 4) for c in n.children)
        elif isinstance(n, Or):
            s = " v ".join(go(c, 3) for c in n.children)
        elif isinstance(n, Implies):
            s = f"{go(n.left, 3)} => {go(n.right, 2)}"
        else:
            s = f"{go(n.left, 2)} <=> {go(n.right, 2)}"
        return f"({s})" if _PREC.get(type(n), 6) < minp else s

    return go(node, 0)


def map_terms(node: Node, fn) -> Node:
    """``node`` with every argument term ``t`` of its atoms and equalities replaced by ``fn(t)``."""
    if isinstance(node, Atom):
        return Atom(node.pred, tuple(fn(a) for a in node.args))
    if isinstance(node, Equal):
        return Equal(fn(node.left), fn(node.right), node.negated)
    if isinstance(node, Not):
        return Not(map_terms(node.child, fn))
    if isinstance(node, (And, Or)):
        return type(node)(tuple(map_terms(c, fn) for c in node.children))
    return type(node)(map_terms(node.left, fn), map_terms(node.right, fn))  # Implies, Equiv


def substitute(node: Node, subst: dict[str, str]) -> Node:
    """``node`` with the variables named in ``subst`` replaced by constants."""
    return map_terms(node, lambda t: Const(subst[t.name]) if isinstance(t, Var) and t.name in subst else t)


def atoms(node: Node) -> Iterator[Atom]:
    """The atoms of a formula, left to right."""
    if isinstance(node, Atom):
        yield node
    elif isinstance(node, Not):
        yield from atoms(node.child)
    elif isinstance(node, (And, Or)):
        for c in node.children:
            yield from atoms(c)
    elif isinstance(node, (Implies, Equiv)):
        yield from atoms(node.left)
        yield from atoms(node.right)


def variables(node: Node) -> dict[str, Var]:
    """Variables in order of first appearance (atoms and equalities)."""
    out: dict[str, Var] = {}

    def visit(n):
        if isinstance(n, Atom):
            ts = n.args
        elif isinstance(n, Equal):
            ts = (n.left, n.right)
        else:
            for c in (n.children if isinstance(n, (And, Or)) else
                      (n.child,) if isinstance(n, Not) else (n.left, n.right)):
                visit(c)
            return
        for t in ts:
            if isinstance(t, Var):
                prev = out.get(t.name)
                out[t.name] = Var(t.name, t.plus or (prev.plus if prev else False))

    visit(node)
    return out


# ---------------------------------------------------------------------------------------- MLN objects
@dataclass(frozen=True)
class Predicate:
    """``name(types...)``; ``functional`` is the index of the ``!`` argument, or None."""

    name: str
    types: tuple[str, ...]
    functional: int | None = None

    def text(self) -> str:
        return f"{self.name}({', '.join(t + ('!' if i == self.functional else '') for i, t in enumerate(self.types))})"


@dataclass(frozen=True)
class Formula:
    """A formula template; ``weight`` None means hard.  ``line`` is its place in the source."""

    node: Node
    weight: float | None
    line: int = 0

    @property
    def hard(self) -> bool:
        return self.weight is None

    def text(self) -> str:
        body = formula_text(self.node)
        return f"{body}." if self.hard else f"{_fmt_weight(self.weight)}  {body}"


def _fmt_weight(w: float) -> str:
    return repr(float(w)) if math.isfinite(w) else str(w)


@dataclass
class MLN:
    """Domains (type -> constants in order), predicates, and formula templates."""

    domains: dict[str, list[str]] = field(default_factory=dict)
    predicates: dict[str, Predicate] = field(default_factory=dict)
    formulas: list[Formula] = field(default_factory=list)
    source: str = "<mln>"

    def text(self) -> str:
        """The MLN in the text format (parses back to an equal MLN)."""
        out = ["// domains"]
        out += [f"{t} = {{{', '.join(Const(c).text() for c in cs)}}}" for t, cs in self.domains.items() if cs]
        out += ["", "// predicates"] + [p.text() for p in self.predicates.values()]
        out += ["", "// formulas"] + [f.text() for f in self.formulas]
        return "\n".join(out) + "\n"


@dataclass
class Database:
    """One evidence database: ground atoms ``(pred, args) -> truth`` and the constants it names per type."""

    atoms: dict[tuple[str, tuple[str, ...]], bool] = field(default_factory=dict)
    domains: dict[str, list[str]] = field(default_factory=dict)
    name: str = "<db>"

    def add(self, pred: Predicate, args: Sequence[str], truth: bool = True) -> None:
        """Add a ground atom, registering its constants in the domains of the argument types."""
        args = tuple(str(a) for a in args)
        if len(args) != len(pred.types):
            raise InputError(f"{self.name}: {pred.name} takes {len(pred.types)} arguments, got {len(args)}")
        for t, a in zip(pred.types, args):
            dom = self.domains.setdefault(t, [])
            if a not in dom:
                dom.append(a)
        self.atoms[(pred.name, args)] = truth

    def text(self) -> str:
        return "".join(f"{'' if v else '!'}{p}({','.join(Const(a).text() for a in args)})\n"
                       for (p, args), v in self.atoms.items())


# ---------------------------------------------------------------------------------------- tokenizer
_IDENT_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_'\-]*")
_NUM_RE = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
_TOKEN_RE = re.compile(r"""
    (?P<ws>[ \t\r]+)
  | (?P<equiv><=>) | (?P<implies>=>) | (?P<neq>=/=) | (?P<eq>=)
  | (?P<plusvar>\+\?[A-Za-z_][A-Za-z0-9_]*) | (?P<var>\?[A-Za-z_][A-Za-z0-9_]*)
  | (?P<num>[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?(?![A-Za-z_]))
  | (?P<ident>[A-Za-z_0-9][A-Za-z0-9_'\-]*)
  | (?P<str>"(?:[^"\\]|\\.)*")
  | (?P<sym>[()\{\},!^.*])
""", re.VERBOSE)


@dataclass(frozen=True)
class Tok:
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
    pending: list[tuple[int, int, Node, float | None]] = []
    for lineno, line in _lines(text, file):
        stripped = line.lstrip()
        col0 = len(line) - len(stripped) + 1
        if stripped.startswith("#"):
            word = stripped.split()[0]
            raise MLNParseError(file, lineno, col0, f"directive {word} is not supported")
        toks = _tokens(line, file, lineno)
        if len(toks) >= 2 and toks[0].kind == "ident" and toks[1].kind == "eq" and toks[0].text != "v":
            _domain_decl(toks, mln.domains, file, lineno, len(line) + 1)
            continue
        if _is_decl(toks):
            _pred_decl(toks, mln, file, lineno)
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
        _typecheck(node, mln, file, lineno, col0)
        mln.formulas.append(Formula(_strip_pos(node), weight, lineno))
    return mln


def _domain_decl(toks: list[Tok], domains: dict[str, list[str]], file: str, lineno: int, endcol: int) -> None:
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
    dom = domains.setdefault(name, [])
    dom.extend(v for v in vals if v not in dom)


def _pred_decl(toks: list[Tok], mln: MLN, file: str, lineno: int) -> None:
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
        mln.domains.setdefault(t, [])


def _typecheck(node: Node, mln: MLN, file: str, lineno: int, col0: int) -> None:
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
        dom = mln.domains.setdefault(typ, [])
        if v not in dom:
            dom.append(v)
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
    return MLNParseError(p.file, p.line or 1, 1, p.message)


def read_mln(path: str | Path) -> MLN:
    """Read and parse an .mln file (errors name the file)."""
    text, name = read_text(path, "an .mln text file", read_error)
    return parse_mln(text, name)


# ---------------------------------------------------------------------------------------- .db
def parse_db(text: str, mln: MLN, file: str = "<db>") -> list[Database]:
    """Parse evidence databases (separated by ``---``) against ``mln``'s predicates.

    Each line is a ground atom (``pred(C1, C2)``), ``!atom`` for false, or a
    domain declaration.  Raises :class:`MLNParseError` naming file, line, column.
    """
    dbs = [Database(name=f"{file}#1")]
    for lineno, line in _lines(text, file):
        stripped = line.strip()
        col0 = len(line) - len(line.lstrip()) + 1
        if re.fullmatch(r"-{3,}", stripped):
            dbs.append(Database(name=f"{file}#{len(dbs) + 1}"))
            continue
        toks = _tokens(line, file, lineno)
        if len(toks) >= 2 and toks[0].kind == "ident" and toks[1].kind == "eq":
            _domain_decl(toks, dbs[-1].domains, file, lineno, len(line) + 1)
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


def read_db(path: str | Path, mln: MLN) -> list[Database]:
    """Read and parse a .db evidence file against ``mln`` (errors name the file)."""
    text, name = read_text(path, "a .db evidence file", read_error)
    return parse_db(text, mln, name)
