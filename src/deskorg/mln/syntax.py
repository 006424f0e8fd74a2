"""The MLN's syntax tree and objects: formula nodes (:class:`Var`, :class:`Const`, :class:`Atom`, the
connectives), the functions over them (:func:`formula_text`, :func:`atoms`, :func:`variables`, ...), and the
parsed objects (:class:`Predicate`, :class:`Formula`, :class:`MLN`, :class:`Evidence`).  The text formats
that build them are :mod:`deskorg.mln.parse`'s.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Iterator, Sequence, Union

from ..errors import InputError

#: a constant or name written bare (anything else is quoted)
IDENT_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_'\-]*")
#: a number constant, in ASCII digits as the tokenizer reads one (``\d`` takes Arabic-Indic digits too)
NUM_RE = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")


# ---------------------------------------------------------------------------------------- formula AST
@dataclass(frozen=True)
class Var:
    """A variable ``?name``; ``plus`` for ``+?name`` (the formula is expanded once per value)."""

    name: str
    plus: bool = False

    def text(self) -> str:
        """The variable as written: ``?x`` or ``+?x``."""
        return ("+?" if self.plus else "?") + self.name


@dataclass(frozen=True)
class Const:
    """A constant, e.g. ``pen`` or ``"a pen"``."""

    value: str

    def text(self) -> str:
        """The constant as written: bare when it is an identifier or a number, else double-quoted."""
        return self.value if IDENT_RE.fullmatch(self.value) or NUM_RE.fullmatch(self.value) \
            else '"' + self.value.replace('"', '\\"') + '"'


Term = Union[Var, Const]


@dataclass(frozen=True)
class Atom:
    """``pred(args...)``: a predicate applied to terms."""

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
    """``!child``."""

    child: "Node"


@dataclass(frozen=True)
class And:
    """``a ^ b ^ ...``."""

    children: tuple["Node", ...]


@dataclass(frozen=True)
class Or:
    """``a v b v ...``."""

    children: tuple["Node", ...]


@dataclass(frozen=True)
class Implies:
    """``left => right``."""

    left: "Node"
    right: "Node"


@dataclass(frozen=True)
class Equiv:
    """``left <=> right``."""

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
        """The declaration as written, e.g. ``dir(obj, obj, dir!)``."""
        return f"{self.name}({', '.join(t + ('!' if i == self.functional else '') for i, t in enumerate(self.types))})"


@dataclass(frozen=True)
class Formula:
    """A formula template; ``weight`` None means hard.  ``line`` is its place in the source."""

    node: Node
    weight: float | None
    line: int = 0

    @property
    def hard(self) -> bool:
        """Whether the formula is hard (no weight: it must hold in every world)."""
        return self.weight is None

    def text(self) -> str:
        """The formula line as written: ``WEIGHT  FORMULA``, or ``FORMULA.`` when hard."""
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


class DomainSets:
    """Adds constants to a dict of domain lists (type -> constants in order) in time linear in what is added:
    each list has a set beside it for membership (a list changed behind its back is re-read)."""

    def __init__(self, domains: dict[str, list[str]]):
        self.domains = domains
        self._sets: dict[str, set[str]] = {}

    def add(self, typ: str, values) -> None:
        """Append each of ``values`` not yet in domain ``typ`` (created if new), keeping first-seen order."""
        dom = self.domains.setdefault(typ, [])
        seen = self._sets.get(typ)
        if seen is None or len(seen) != len(dom):
            seen = self._sets[typ] = set(dom)
        for v in values:
            if v not in seen:
                seen.add(v)
                dom.append(v)


@dataclass
class Evidence:
    """One evidence database: ground atoms ``(pred, args) -> truth`` and the constants it names per type.

    (It was called ``Database`` before 0.2, beside the study app's ``deskorg.web.db.Database``; the old name
    still works for one release.)
    """

    atoms: dict[tuple[str, tuple[str, ...]], bool] = field(default_factory=dict)
    domains: dict[str, list[str]] = field(default_factory=dict)
    name: str = "<db>"
    _sets: DomainSets | None = field(default=None, init=False, repr=False, compare=False)

    def add(self, pred: Predicate, args: Sequence[str], truth: bool = True) -> None:
        """Add a ground atom, registering its constants in the domains of the argument types."""
        args = tuple(str(a) for a in args)
        if len(args) != len(pred.types):
            raise InputError(f"{self.name}: {pred.name} takes {len(pred.types)} arguments, got {len(args)}")
        if self._sets is None or self._sets.domains is not self.domains:
            self._sets = DomainSets(self.domains)
        for t, a in zip(pred.types, args):
            self._sets.add(t, (a,))
        self.atoms[(pred.name, args)] = truth

    def domain_sets(self) -> DomainSets:
        """The :class:`DomainSets` that adds constants to :attr:`domains` (shared with :meth:`add`)."""
        if self._sets is None or self._sets.domains is not self.domains:
            self._sets = DomainSets(self.domains)
        return self._sets

    def text(self) -> str:
        """The database in .db syntax, one ground atom a line (``!`` before a false one), in insertion order."""
        return "".join(f"{'' if v else '!'}{p}({','.join(Const(a).text() for a in args)})\n"
                       for (p, args), v in self.atoms.items())

