"""Vectorised grounding: an MLN and one evidence database -> a network over query blocks.

The query atoms are grouped into **blocks**: each grounding of a functional
query predicate's non-functional arguments (``quad(o1, ?)``: one of 4 values,
``dir(o1, o2, ?)``: one of 10) or, for a non-functional query predicate, each
ground atom (false/true).  Every ground formula is evaluated, with numpy over
all its groundings at once, for every joint value of the blocks it touches:

* touching no block: constant given the evidence, dropped (a false hard one is an error);
* touching one block: a row of the sparse matrix ``U`` (block x value, formula)
  counting the formula's true groundings, or for a hard formula a forbidden value;
* touching several blocks: a :class:`Factor`; such a network does not decompose.

Given the evidence, blocks are independent exactly when there are no factors,
so the likelihood and the marginals are exact products of per-block softmaxes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
import scipy.sparse as sp

from ..errors import GroundingLimit, InputError, NotFoundError
from .syntax import (
    MLN,
    And,
    Atom,
    Const,
    Equal,
    Equiv,
    Evidence,
    Formula,
    Implies,
    Node,
    Not,
    Or,
    Var,
    atoms,
    formula_text,
    variables,
)

#: the most joint values one ground formula may range over (blocks it touches, multiplied)
MAX_JOINT = 10_000
#: the most formulas the +? expansion may make (the desk MLN with every modality makes 1,222)
MAX_EXPANDED_FORMULAS = 200_000
#: the most groundings (variable bindings) one formula may have in one database
MAX_GROUNDINGS = 5_000_000
#: the most ground atoms (every predicate over its argument domains, the query ones times their values)
#: one database may make: the truth arrays are allocated at once (a 1,000-object desk needs about 10,000,000)
MAX_GROUND_ATOMS = 20_000_000


@dataclass(frozen=True)
class Template:
    """One formula of the MLN with its ``+?`` variables expanded into ``count`` formulas from ``offset``."""

    index: int
    formula: Formula
    reg_vars: tuple[tuple[str, str], ...]              # (name, type)
    plus_vars: tuple[tuple[str, str, tuple[str, ...]], ...]  # (name, type, values)
    offset: int
    count: int


class Compiled:
    """An MLN with its formulas expanded and numbered: formula ``f`` has weight ``weights[f]``.

    ``query`` names the query predicates; every other predicate is evidence
    (closed world: an evidence atom not in the database is false).
    """

    def __init__(self, mln: MLN, query: Sequence[str], dbs: Sequence[Evidence] = ()):
        self.mln = mln
        self.query = tuple(query)
        if not self.query:
            raise InputError("query: expected at least one query predicate")
        for q in self.query:
            if q not in mln.predicates:
                raise InputError(f"query predicate {q!r} is not declared in {mln.source} "
                                 f"(declared: {', '.join(mln.predicates)})")
        # +? expands over the MLN's constants and those of the databases given (as pracmln does)
        self.plus_domains: dict[str, list[str]] = {t: list(v) for t, v in mln.domains.items()}
        for db in dbs:
            for t, cs in db.domains.items():
                dom = self.plus_domains.setdefault(t, [])
                dom.extend(c for c in cs if c not in dom)
        templates, offset = [], 0
        for i, f in enumerate(mln.formulas):
            vs = variables(f.node)
            types = _var_types(f.node, mln)
            reg = tuple((n, types[n]) for n, v in vs.items() if not v.plus)
            plus = tuple((n, types[n], tuple(self.plus_domains.get(types[n], ()))) for n, v in vs.items() if v.plus)
            count = math.prod(len(p[2]) for p in plus) if plus else 1
            if offset + count > MAX_EXPANDED_FORMULAS:
                raise InputError(f"{mln.source}:{f.line}: formula expands to {count:,} formulas over its +? "
                                 f"variables ({offset + count:,} in all), more than {MAX_EXPANDED_FORMULAS:,}; "
                                 "use fewer +? variables or smaller domains")
            templates.append(Template(i, f, reg, plus, offset, count))
            offset += count
        self.templates: tuple[Template, ...] = tuple(templates)
        self.n_formulas = offset
        self.hard = np.zeros(offset, bool)
        self.init_weights = np.zeros(offset)
        self.template_of = np.zeros(offset, int)
        for t in templates:
            sl = slice(t.offset, t.offset + t.count)
            self.hard[sl] = t.formula.hard
            self.init_weights[sl] = 0.0 if t.formula.hard else t.formula.weight
            self.template_of[sl] = t.index

    def expansion(self, f: int) -> tuple[Template, dict[str, str]]:
        """The template of expanded formula ``f`` and the constants its ``+?`` variables take."""
        t = self.templates[self.template_of[f]]
        sizes = [len(p[2]) for p in t.plus_vars]
        digits = np.unravel_index(f - t.offset, sizes) if sizes else ()
        return t, {p[0]: p[2][d] for p, d in zip(t.plus_vars, digits)}

    def formula_text(self, f: int) -> str:
        """Expanded formula ``f`` as text, its ``+?`` variables replaced by the constants of its expansion."""
        t, subst = self.expansion(f)
        return formula_text(t.formula.node, subst)

    def texts(self) -> list[str]:
        """Every expanded formula's text, in formula (weight) order."""
        return [self.formula_text(f) for f in range(self.n_formulas)]


def _var_types(node: Node, mln: MLN) -> dict[str, str]:
    out: dict[str, str] = {}
    for a in atoms(node):
        for t, typ in zip(a.args, mln.predicates[a.pred].types):
            if isinstance(t, Var):
                out.setdefault(t.name, typ)
    return out


@dataclass
class Factor:
    """Ground formulas touching ``m >= 2`` blocks: ``truth[g, a]`` for joint value ``a``.

    Digit j of ``a`` in base ``vmax`` is the value of block ``blocks[g, j]``.
    """

    formula: np.ndarray  # (G,)
    blocks: np.ndarray   # (G, m)
    truth: np.ndarray    # (G, vmax**m) bool
    hard: bool


@dataclass
class QueryPred:
    """Where one query predicate's blocks live: ``offset`` + row-major index over ``shape``."""

    name: str
    offset: int
    shape: tuple[int, ...]          # the non-functional arguments' domain sizes
    arg_domains: tuple[list[str], ...]
    values: tuple[str, ...]          # the functional argument's domain, or ("false", "true")
    functional: bool

    @property
    def count(self) -> int:
        """How many blocks (ground atoms, or functional groups of them) the predicate has."""
        return int(np.prod(self.shape)) if self.shape else 1


@dataclass
class GroundNetwork:
    """One database's query blocks and the ground formulas over them (see the module docstring)."""

    n_blocks: int
    vmax: int
    sizes: np.ndarray              # (B,) values per block
    x: np.ndarray                  # (B,) value in the database, -1 where not given
    allowed: np.ndarray            # (B, vmax) value exists and violates no hard formula touching only it
    U: sp.csr_matrix               # (B * vmax, F) true soft groundings touching one block, per value
    factors: list[Factor] = field(default_factory=list)
    preds: dict[str, QueryPred] = field(default_factory=dict)
    domains: dict[str, list[str]] = field(default_factory=dict)
    name: str = "<db>"

    @property
    def decomposable(self) -> bool:
        """Whether the blocks are independent given the evidence (no formula couples two blocks)."""
        return not self.factors

    def unary_scores(self, weights: np.ndarray) -> np.ndarray:
        """(B, vmax) sum of weights of the true one-block groundings per value; -inf where not allowed."""
        s = np.asarray(self.U @ weights).reshape(self.n_blocks, self.vmax)
        return np.where(self.allowed, s, -np.inf)

    def block_label(self, b: int) -> str:
        """Block ``b`` as its query atom, the functional argument as ``?`` (e.g. ``quad(pen, ?)``)."""
        for q in self.preds.values():
            if q.offset <= b < q.offset + q.count:
                idx = np.unravel_index(b - q.offset, q.shape) if q.shape else ()
                args = [q.arg_domains[i][j] for i, j in enumerate(idx)]
                return f"{q.name}({', '.join(args + (['?'] if q.functional else []))})"
        raise NotFoundError(f"block {b}: the network has blocks 0 to {self.n_blocks - 1}")


def db_domains(compiled: Compiled, db: Evidence) -> dict[str, list[str]]:
    """The constants of each type in ``db``'s world: the MLN's, the +? expansion values, then the database's."""
    doms = {t: list(v) for t, v in compiled.mln.domains.items()}
    for t in compiled.templates:
        for _, typ, vals in t.plus_vars:
            d = doms.setdefault(typ, [])
            d.extend(v for v in vals if v not in d)
    for t, cs in db.domains.items():
        d = doms.setdefault(t, [])
        d.extend(c for c in cs if c not in d)
    return doms


def ground(compiled: Compiled, db: Evidence) -> GroundNetwork:
    """Ground ``compiled`` on ``db``.  Raises :class:`~deskorg.errors.InputError` naming the database for
    inconsistent data (two true values of a functional block) and for a grounding past the bounds."""
    mln = compiled.mln
    doms = db_domains(compiled, db)
    index = {t: {c: i for i, c in enumerate(cs)} for t, cs in doms.items()}
    shapes = {p.name: tuple(len(doms[t]) for t in p.types) for p in mln.predicates.values()}
    _check_ground_size(mln, db, doms, shapes, compiled.query)

    evidence: dict[str, np.ndarray] = {}
    preds: dict[str, QueryPred] = {}
    offset = 0
    sizes_parts = []
    for name, p in mln.predicates.items():
        if name in compiled.query:
            shape = shapes[name]
            if p.functional is not None:
                bshape = tuple(s for i, s in enumerate(shape) if i != p.functional)
                values = tuple(doms[p.types[p.functional]])
                argd = tuple(doms[t] for i, t in enumerate(p.types) if i != p.functional)
            else:
                bshape, values, argd = shape, ("false", "true"), tuple(doms[t] for t in p.types)
            q = QueryPred(name, offset, bshape, argd, values, p.functional is not None)
            preds[name] = q
            sizes_parts.append(np.full(q.count, len(values)))
            offset += q.count
        else:
            evidence[name] = np.zeros(shapes[name], bool)
    n_blocks = offset
    sizes = np.concatenate(sizes_parts) if sizes_parts else np.zeros(0, int)
    vmax = int(sizes.max()) if n_blocks else 1
    x = np.full(n_blocks, -1)
    for q in preds.values():
        if not q.functional:
            x[q.offset:q.offset + q.count] = 0  # closed world for a binary query predicate's training truth
    for (pname, args), truth in db.atoms.items():
        p = mln.predicates[pname]
        idx = tuple(index[t][a] for t, a in zip(p.types, args))
        if pname in evidence:
            evidence[pname][idx] = truth
            continue
        q = preds[pname]
        if q.functional:
            if not truth:
                continue
            rest = tuple(i for j, i in enumerate(idx) if j != p.functional)
            b = q.offset + (int(np.ravel_multi_index(rest, q.shape)) if q.shape else 0)
            v = idx[p.functional]
            if x[b] >= 0 and x[b] != v:
                raise InputError(f"{db.name}: {pname} is functional but {_atom(pname, args)} and "
                                 f"{pname}(... {q.values[x[b]]}) are both true")
            x[b] = v
        else:
            b = q.offset + int(np.ravel_multi_index(idx, q.shape))
            x[b] = int(truth)

    allowed = np.arange(vmax)[None, :] < sizes[:, None]
    rows, cols = [], []
    factors: list[Factor] = []
    for t in compiled.templates:
        _ground_template(t, compiled, doms, index, evidence, preds, vmax, sizes, allowed, rows, cols, factors, db)
    r = np.concatenate(rows) if rows else np.zeros(0, int)
    c = np.concatenate(cols) if cols else np.zeros(0, int)
    U = sp.csr_matrix((np.ones(len(r)), (r, c)), shape=(n_blocks * vmax, compiled.n_formulas))
    U.sum_duplicates()
    return GroundNetwork(n_blocks, vmax, sizes, x, allowed, U, factors, preds, doms, db.name)


def _check_ground_size(mln, db: Evidence, doms, shapes, query) -> None:
    """Refuse, before anything is allocated, a world of more than :data:`MAX_GROUND_ATOMS` ground atoms
    (e.g. a declared domain of 100,000 constants), naming the largest predicate and domain."""
    sizes = {name: math.prod(shape) * (2 if name in query and mln.predicates[name].functional is None else 1)
             for name, shape in shapes.items()}
    total = sum(sizes.values())
    if total <= MAX_GROUND_ATOMS:
        return
    big = max(sizes, key=sizes.get)
    typ = max(set(mln.predicates[big].types), key=lambda t: len(doms[t]))
    raise InputError(f"{mln.source}: grounding on database {db.name} makes {total:,} ground atoms, more than the "
                     f"bound {MAX_GROUND_ATOMS:,} ({big} over {len(doms[typ]):,} constants of {typ}); declare fewer "
                     "constants or use smaller databases")


def _atom(p: str, args) -> str:
    return f"{p}({', '.join(args)})"


def _ground_template(t: Template, compiled: Compiled, doms, index, evidence, preds, vmax, sizes, allowed,
                     rows, cols, factors, db) -> None:
    mln = compiled.mln
    node = t.formula.node
    try:
        G, var_idx, fid = _bindings(t, mln, doms, index, evidence)
    except GroundingLimit as e:
        raise InputError(f"{mln.source}:{t.formula.line}: formula grounds to {e.n:,} bindings in database "
                         f"{db.name}, more than {MAX_GROUNDINGS:,}; use fewer variables or constants") from None
    if G == 0:
        return

    def arg_index(term, typ):
        if isinstance(term, Var):
            return var_idx[term.name]
        return np.full(G, index[typ][term.value], dtype=np.intp)

    # per atom occurrence (in atoms() order): evidence truth (G,) or (block (G,), value (G,))
    slots: list[tuple] = []
    for a in atoms(node):
        p = mln.predicates[a.pred]
        idx = [arg_index(term, typ) for term, typ in zip(a.args, p.types)]
        if a.pred in evidence:
            slots.append(("e", evidence[a.pred][tuple(idx)]))
        else:
            q = preds[a.pred]
            if q.functional:
                rest = tuple(i for j, i in enumerate(idx) if j != p.functional)
                b = q.offset + (np.ravel_multi_index(rest, q.shape) if q.shape else 0)
                slots.append(("q", np.asarray(b + np.zeros(G, np.intp)), idx[p.functional]))
            else:
                b = q.offset + np.ravel_multi_index(tuple(idx), q.shape)
                slots.append(("q", b, np.ones(G, np.intp)))
    qslots = [i for i, s in enumerate(slots) if s[0] == "q"]
    hard = t.formula.hard
    has_eq = _has_equal(node)
    eqdoms = {"__vtypes__": {n: index[typ] for n, typ in t.reg_vars + tuple((n, ty) for n, ty, _ in t.plus_vars)}}

    if not qslots:
        truth = _evaluate(node, [s[1] for s in slots], var_idx, eqdoms)
        if hard and not truth.all():
            g = int(np.argmin(truth))
            raise InputError(f"{db.name}: the evidence violates hard formula {formula_text(node)} "
                             f"(line {t.formula.line}) for {_binding(t, var_idx, g, doms)}")
        return

    B = np.stack([slots[i][1] for i in qslots], axis=1)  # (G, Sq)
    K = np.stack([slots[i][2] for i in qslots], axis=1)
    if B.shape[1] == 1:  # one query atom: every grounding touches exactly one block (the common case)
        groups = [(1, np.arange(G), B, np.zeros((G, 1), np.intp))]
    else:
        Bs = np.sort(B, axis=1)
        distinct = np.ones_like(Bs, dtype=bool)
        distinct[:, 1:] = Bs[:, 1:] != Bs[:, :-1]
        m_of = distinct.sum(1)
        groups = []
        for m in np.unique(m_of):
            r = np.flatnonzero(m_of == m)
            ub = Bs[r][distinct[r]].reshape(len(r), m)
            groups.append((int(m), r, ub, (B[r][:, :, None] == ub[:, None, :]).argmax(2)))
    for m, r, ub, pos in groups:  # pos: (Gm, Sq) which of the m blocks each query slot is in
        A = vmax ** m
        if A > MAX_JOINT:
            raise InputError(f"formula {formula_text(node)} (line {t.formula.line}) ties {m} query blocks together "
                             f"in one grounding ({A} joint values); at most {MAX_JOINT} are supported")
        D = (np.arange(A)[None, :] // (vmax ** np.arange(m))[:, None]) % vmax  # (m, A)
        vals = []
        qi = 0
        for s in slots:
            if s[0] == "e":
                vals.append(s[1][r][:, None])
            else:
                vals.append(D[pos[:, qi]] == K[r, qi][:, None])
                qi += 1
        sub_idx = {k: v[r][:, None] for k, v in var_idx.items()} if has_eq else {}
        truth = np.broadcast_to(_evaluate(node, vals, sub_idx, eqdoms), (len(r), A))
        valid = np.ones((len(r), A), bool)
        for j in range(m):
            valid &= D[j][None, :] < sizes[ub[:, j]][:, None]
        lo = np.where(valid, truth, True).all(1)
        hi = np.where(valid, truth, False).any(1)
        if hard:
            bad = ~hi
            if bad.any():
                g = int(r[np.argmax(bad)])
                raise InputError(f"{db.name}: hard formula {formula_text(node)} (line {t.formula.line}) "
                                 f"cannot be satisfied for {_binding(t, var_idx, g, doms)}")
            keep = ~lo
        else:
            keep = lo != hi
        if not keep.any():
            continue
        rk, ubk, tk = r[keep], ub[keep], truth[keep] & valid[keep]
        if m == 1:
            if hard:
                gi, v = np.nonzero(~truth[keep] & valid[keep])
                allowed[ubk[gi, 0], v] = False
            else:
                gi, v = np.nonzero(tk)
                rows.append(ubk[gi, 0] * vmax + v)
                cols.append(fid[rk][gi])
        else:
            factors.append(Factor(fid[rk], ubk, np.ascontiguousarray(truth[keep] | ~valid[keep]) if hard else tk,
                                  hard))


def _binding(t: Template, var_idx, g: int, doms) -> str:
    names = [(n, typ) for n, typ in t.reg_vars] + [(n, typ) for n, typ, _ in t.plus_vars]
    return ", ".join(f"?{n}={doms[typ][int(var_idx[n][g])]}" for n, typ in names) or "its only grounding"


def _required(node: Node, hard: bool, evidence) -> list[Atom]:
    """Positive evidence atoms that, when false, make the formula constant (false for a soft conjunction,
    true for an implication), so only bindings making them all true need grounding."""

    def conj(n):
        if isinstance(n, Atom):
            return [n] if n.pred in evidence else []
        if isinstance(n, And):
            return [a for c in n.children for a in conj(c)]
        return []

    if isinstance(node, Implies):
        return conj(node.left)
    return [] if hard else conj(node)


def _join(table: dict, n: int, right: dict, m: int) -> tuple[dict, int]:
    """Natural join of two binding tables (dicts var -> index array) on their shared variables.

    Raises :class:`GroundingLimit` rather than build more than :data:`MAX_GROUNDINGS` rows.
    """
    shared = [v for v in right if v in table]
    if not shared and n * m > MAX_GROUNDINGS:
        raise GroundingLimit(n * m, MAX_GROUNDINGS)
    if not shared:
        li = np.repeat(np.arange(n), m)
        ri = np.tile(np.arange(m), n)
    else:
        big = [int(max(table[v].max(initial=0), right[v].max(initial=0))) + 1 for v in shared]
        kl = np.ravel_multi_index(tuple(table[v] for v in shared), big)
        kr = np.ravel_multi_index(tuple(right[v] for v in shared), big)
        order = np.argsort(kr, kind="stable")
        krs = kr[order]
        lo = np.searchsorted(krs, kl, "left")
        cnt = np.searchsorted(krs, kl, "right") - lo
        total = int(cnt.sum())
        if total > MAX_GROUNDINGS:
            raise GroundingLimit(total, MAX_GROUNDINGS)
        li = np.repeat(np.arange(n), cnt)
        offs = np.arange(total) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        ri = order[np.repeat(lo, cnt) + offs]
    out = {v: a[li] for v, a in table.items()}
    out.update({v: a[ri] for v, a in right.items() if v not in table})
    return out, len(li)


def _bindings(t: Template, mln: MLN, doms, index, evidence) -> tuple[int, dict[str, np.ndarray], np.ndarray]:
    """The variable bindings worth grounding: (count, var -> domain index array, expanded formula id array).

    Bindings are joined from the true tuples of the required evidence atoms
    (:func:`_required`), then crossed with the full domains of the other variables.
    """
    node = t.formula.node
    vtype = {n: typ for n, typ in t.reg_vars}
    plus_pos = {}
    for name, typ, vals in t.plus_vars:
        vtype[name] = typ
        pos = np.full(len(doms[typ]), -1)
        pos[[index[typ][v] for v in vals]] = np.arange(len(vals))
        plus_pos[name] = pos
    table: dict[str, np.ndarray] = {}
    n = 1
    for a in _required(node, t.formula.hard, evidence):
        true = np.nonzero(evidence[a.pred])
        keep = np.ones(len(true[0]), bool)
        cols: dict[str, np.ndarray] = {}
        for i, term in enumerate(a.args):
            if isinstance(term, Const):
                ci = index[mln.predicates[a.pred].types[i]].get(term.value, -1)
                keep &= true[i] == ci
            elif term.name in cols:
                keep &= true[i] == cols[term.name]
            else:
                cols[term.name] = true[i]
                if term.name in plus_pos:
                    keep &= plus_pos[term.name][true[i]] >= 0
        right = {v: c[keep] for v, c in cols.items()}
        table, n = _join(table, n, right, int(keep.sum()))
        if n == 0:
            return 0, {}, np.zeros(0, np.intp)
    for name, typ in list(vtype.items()):
        if name in table:
            continue
        rng = np.flatnonzero(plus_pos[name] >= 0) if name in plus_pos else np.arange(len(doms[typ]))
        table, n = _join(table, n, {name: rng}, len(rng))
    if t.plus_vars:
        pdims = [len(vals) for _, _, vals in t.plus_vars]
        fid = t.offset + np.ravel_multi_index(tuple(plus_pos[nm][table[nm]] for nm, _, _ in t.plus_vars), pdims)
    else:
        fid = np.full(n, t.offset, np.intp)
    return n, table, fid


def _has_equal(n: Node) -> bool:
    if isinstance(n, Equal):
        return True
    if isinstance(n, Not):
        return _has_equal(n.child)
    if isinstance(n, (And, Or)):
        return any(_has_equal(c) for c in n.children)
    if isinstance(n, (Implies, Equiv)):
        return _has_equal(n.left) or _has_equal(n.right)
    return False


def _evaluate(node: Node, slot_vals: list, var_idx: dict, doms) -> np.ndarray:
    """Truth of ``node`` with atom occurrences taking ``slot_vals`` in :func:`atoms` order (numpy broadcasting)."""
    it = iter(slot_vals)

    def go(n):
        if isinstance(n, Atom):
            return next(it)
        if isinstance(n, Equal):
            l, r = (_term_index(t, var_idx, n, doms) for t in (n.left, n.right))
            eq = l == r
            return ~eq if n.negated else eq
        if isinstance(n, Not):
            return ~go(n.child)
        if isinstance(n, And):
            out = go(n.children[0])
            for c in n.children[1:]:
                out = out & go(c)
            return out
        if isinstance(n, Or):
            out = go(n.children[0])
            for c in n.children[1:]:
                out = out | go(c)
            return out
        if isinstance(n, Implies):
            a = go(n.left)
            return ~a | go(n.right)
        a = go(n.left)
        return a == go(n.right)

    return np.asarray(go(node))


def _term_index(t, var_idx, eq: Equal, doms):
    if isinstance(t, Var):
        return var_idx[t.name]
    # a constant compared with a variable: look it up in the variable's type (absent: never equal)
    other = eq.right if t is eq.left else eq.left
    return doms["__vtypes__"][other.name].get(t.value, -1)
