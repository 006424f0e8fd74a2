"""The joint decoder's outer search: a branch and bound over quadrant assignments
(:class:`QuadrantSearch`), bounded by the geometry-free optimum, whose leaves are :class:`~.pairs.PairSearch`
problems; :func:`decode_joint` runs it."""

from __future__ import annotations

import math
import time
from typing import Sequence

import numpy as np

from ...core.domain import (
    QUADRANTS,
)
from ..constraints import OPT_NONE as _NONE
from ..constraints import Geometry
from .pairs import PairSearch
from .scores import (
    JOINT_TIME_LIMIT,
    MAX_NODES,
    TIE_COST,
    DecodeResult,
    Scores,
    consistent,
    make_result,
)
from .study import decode_study


class QuadrantSearch:
    """The outer branch and bound over quadrant assignments (the inner problems are :class:`PairSearch`'s).

    State of one search: the incumbent (``best_val``, ``best_pairs``, ``best_assign``, ``proven``),
    the node count and whether a budget cut the search short.
    """

    def __init__(self, sc: Scores, geo: Geometry, quad_slack: float):
        self.sc, self.geo = sc, geo
        self.ids = sc.ids
        k = self.k = len(sc.ids)
        self.inner = PairSearch(sc, geo, time.monotonic() + JOINT_TIME_LIMIT)
        self.idx = {oid: n for n, oid in enumerate(self.ids)}
        none = np.zeros((k, k))
        same = np.zeros((k, k))
        for (a, b), opts in sc.options.items():
            d = dict(opts)
            ia, ib = self.idx[a], self.idx[b]
            none[ia, ib] = none[ib, ia] = d[_NONE]
            same[ia, ib] = same[ib, ia] = max(s for o, s in opts if o != _NONE)
        self.same = same
        self.W = same - none  # the bonus of sharing a quadrant, before geometry
        self.const = float(np.triu(none, 1).sum())
        self.best_sum: dict[tuple[str, ...], float] = {}
        uq = sc.quad_terms
        # most confident objects first; the first leaf is then the argmax quadrants
        self.order = sorted(range(k), key=lambda i: -(np.sort(uq[i])[-1] - np.sort(uq[i])[-2]))
        pos_w = np.maximum(self.W, 0.0)
        # the free objects at each depth are fixed (``order[depth:]``), so their pairs' bonus is too:
        # computed once here rather than at every node (the same numbers, in the same order)
        self.free_bonus = [np.triu(pos_w[np.ix_(self.order[d:], self.order[d:])], 1).sum() for d in range(k)]
        self.assign = [-1] * k
        self.gain = uq.copy()  # gain[i, q]: u(i, q) + bonuses from assigned objects sharing q
        # what each quadrant choice costs in expected quadrant score, against the budget
        self.qcost = sc.pq.max(axis=1, keepdims=True) - sc.pq
        # a quadrant tied with the argmax costs TIE_COST, so that budget 0 keeps exactly the argmax quadrants
        # (ties to the first label, as argmax_relations and the study decoder break them) instead of letting
        # relation terms pick among tied quadrants; any positive budget still allows ties
        argmax = sc.pq.argmax(axis=1)
        self.qcost[(self.qcost <= 0.0) & (np.arange(sc.pq.shape[1]) != argmax[:, None])] = TIE_COST
        self.qbudget = quad_slack * k + 1e-12
        self.best_val, self.best_pairs, self.best_assign, self.proven = -math.inf, None, None, False
        self.nodes = 0
        self.budget_hit = False

    def groups(self, assign: Sequence[int]) -> list[tuple[str, ...]]:
        """Each quadrant's assigned members, in id order."""
        out: list[list[str]] = [[] for _ in QUADRANTS]
        for i in range(self.k):
            if assign[i] >= 0:
                out[assign[i]].append(self.ids[i])
        return [tuple(g) for g in out]

    def loss(self, members: tuple[str, ...], solve: bool) -> float | None:
        """What geometry costs the members of one quadrant against their pairs' best options.

        A superset of members loses at least as much (restricting a realisable
        scene to fewer objects keeps it realisable), so cached losses of the
        objects assigned so far bound every completion.  ``None`` when not cached and not ``solve``.
        """
        if len(members) < 2:
            return 0.0
        if not solve and members not in self.inner.cache:
            return None
        g = self.inner.best(members)[0]
        top = self.best_sum.get(members)
        if top is None:  # the members' pairs' best options, summed once per member set
            rows = [self.idx[m] for m in members]
            top = self.best_sum[members] = float(np.triu(self.same[np.ix_(rows, rows)], 1).sum())
        return top - g

    def cached_losses(self, assign: Sequence[int]) -> float:
        return sum(v for m in self.groups(assign) if len(m) >= 2 and (v := self.loss(m, False)) is not None)

    def leaf(self, r_value: float) -> None:
        """Evaluate J(Q) = R(Q) - sum of losses, solving uncached quadrants only while Q can still win."""
        members = [m for m in self.groups(self.assign) if len(m) >= 2]
        known = {m: self.loss(m, False) for m in members}
        bound = r_value - sum(v for v in known.values() if v is not None)
        if bound <= self.best_val + 1e-9:
            return
        late = self.best_pairs is not None and self.inner.exhausted
        for m in members:
            if known[m] is None:
                if late:  # out of budget: only leaves already evaluated cheaply compete
                    return
                known[m] = self.loss(m, True)
                bound -= known[m]
                if bound <= self.best_val + 1e-9:
                    return
        pairs: dict[tuple[str, str], tuple[str, str]] = {p: _NONE for p in self.sc.options}
        ok = True
        for m in members:
            _, local, good = self.inner.best(m)
            pairs.update(local)
            ok &= good
        self.best_val, self.best_pairs, self.best_assign, self.proven = bound, pairs, list(self.assign), ok

    def rest_bound(self, depth: int) -> float:
        un = self.order[depth:]
        if not un:
            return 0.0
        return float(self.gain[un].max(axis=1).sum() + self.free_bonus[depth])

    def search(self, depth: int = 0, fixed: float = 0.0, qspent: float = 0.0) -> None:
        self.nodes += 1
        if depth == self.k:
            self.leaf(self.const + fixed)
            return
        if self.nodes > MAX_NODES or self.inner.exhausted:
            self.budget_hit = True
            return
        i = self.order[depth]
        gain, assign = self.gain, self.assign
        for q in np.argsort(-gain[i], kind="stable"):
            q = int(q)
            if qspent + self.qcost[i, q] > self.qbudget:
                continue  # would give away more expected quadrant score than allowed
            assign[i] = q
            col = self.W[:, i]
            step = gain[i, q]
            gain[:, q] += col
            bound = self.const + fixed + step + self.rest_bound(depth + 1)
            if bound > self.best_val + 1e-9 and (depth + 1 == self.k
                                                 or bound - self.cached_losses(assign) > self.best_val + 1e-9):
                self.search(depth + 1, fixed + step, qspent + self.qcost[i, q])
            gain[:, q] -= col
            assign[i] = -1

    def fallback(self, method: str) -> DecodeResult:
        """Nothing realisable within the budget: keep the argmax quadrants and let each quadrant's own
        fallbacks (greedy, then a row packing) decide its pairs; only if one of them fails, the study's
        procedure as it is."""
        sc = self.sc
        pairs = {p: _NONE for p in sc.options}
        quad0 = dict(sc.raw_quad)
        argmax = [QUADRANTS.index(quad0[oid]) for oid in self.ids]
        for m in self.groups(argmax):
            if len(m) < 2:
                continue
            score, local, _ = self.inner.best(m)
            if score == -math.inf:
                break
            pairs.update(local)
        else:
            return make_result(sc, quad0, pairs, unresolved=0, exact=False, method=method)
        study = decode_study(sc, self.geo)
        return DecodeResult(study.relations, study.conflicts, study.resolved, method, study.score, False,
                            study.expected)


def decode_joint(sc: Scores, geo: Geometry, method: str, *, quad_slack: float) -> DecodeResult:
    quad0 = dict(sc.raw_quad)
    best_opts = {p: max(opts, key=lambda t: t[1])[0] for p, opts in sc.options.items()}
    # the unconstrained optimum: if it is realisable it is the answer
    if consistent(geo, quad0, best_opts):
        return make_result(sc, quad0, best_opts, unresolved=0, exact=True, method=method)
    js = QuadrantSearch(sc, geo, quad_slack)
    js.search()
    if js.best_pairs is None:
        return js.fallback(method)
    quad = {sc.ids[i]: QUADRANTS[js.best_assign[i]] for i in range(js.k)}
    # every quadrant value the search met bounded or pruned some assignment: one that is not proven
    # (a greedy's, past a cap or the rounds) may have pruned a better one
    exact = js.proven and not js.budget_hit and all(proven for _, _, proven in js.inner.cache.values())
    return make_result(sc, quad, js.best_pairs, unresolved=0, exact=exact, method=method)

