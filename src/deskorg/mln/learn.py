"""Weight learning: maximum a-posteriori weights under a Gaussian prior, by L-BFGS.

The objective is the conditional log-likelihood of the query blocks given the
evidence, summed over databases, minus ``|w|^2 / (2 sigma^2)``.  When no ground
formula ties two query blocks together (:attr:`GroundNetwork.decomposable`)
it is exact: a sum of per-block log-softmaxes, computed with log-sum-exp, so
no weight and no modality set can overflow it.  Otherwise each block is
conditioned on the others' observed values (pseudo-log-likelihood, Besag) and
the result says so in ``method``.

Blocks the database gives no value for are left out: in the exact case a
block that is independent of the rest sums out of the likelihood to 1.

Observed blocks with the same scores and allowed values (two objects with the
same attributes, in any scene) add the same terms whatever the weights, so
they are kept once with a count per observed value (:class:`Stacker`): the
objective and its gradient are unchanged, and the work per L-BFGS step grows
with the number of distinct blocks, which levels off, not with the number of
databases (20,010 simulated study scenes: 980,490 observed blocks, 91,346 distinct).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Iterable, Sequence

import numpy as np
import scipy.sparse as sp
from scipy.optimize import minimize
from threadpoolctl import threadpool_limits

from ..errors import InputError
from .ground import Compiled, GroundNetwork, ground
from .syntax import MLN, Evidence

EXACT = "exact conditional log-likelihood"
PLL = "pseudo-log-likelihood (some formulas tie query blocks together)"


@dataclass(frozen=True)
class LearnResult:
    """Learned weights (one per expanded formula; hard formulas 0) and how they were found."""

    weights: np.ndarray
    method: str
    objective: float        # the maximised log-posterior (up to a constant)
    log_likelihood: float   # its data part
    n_iter: int
    converged: bool
    message: str
    seconds: float
    n_blocks: int

    @property
    def exact(self) -> bool:
        """Whether the weights maximise the exact likelihood (every block independent given the evidence) rather
        than the pseudo-likelihood."""
        return self.method == EXACT


@dataclass
class Stacked:
    """The observed blocks of many networks, stacked for learning, identical blocks collapsed.

    Two observed blocks are identical when their scores (rows of ``U``) and allowed values are: they add
    the same terms to the likelihood whatever the weights, so one copy is kept, with ``counts[t, v]``
    the number of observed blocks of type ``t`` that took value ``v``.  With ``collapse=False`` (see
    :func:`stack`) every observed block is its own type.
    """

    U: sp.csr_matrix        # (T * vmax, F)
    allowed: np.ndarray     # (T, vmax)
    counts: np.ndarray      # (T, vmax) observed blocks per type and value
    vmax: int
    exact: bool
    n_blocks: int           # observed blocks in all (counts.sum())
    seen: np.ndarray = field(init=False, repr=False)         # flat indices of the non-zero counts
    seen_counts: np.ndarray = field(init=False, repr=False)  # and those counts
    totals: np.ndarray = field(init=False, repr=False)       # (T,) observed blocks per type
    blocked: np.ndarray = field(init=False, repr=False)      # flat indices of the values not allowed

    def __post_init__(self):
        self.seen = np.flatnonzero(self.counts)
        self.seen_counts = self.counts.ravel()[self.seen]
        self.totals = self.counts.sum(axis=1)
        self.blocked = np.flatnonzero(~self.allowed)


def _pll_unary(net: GroundNetwork) -> tuple[sp.csr_matrix, np.ndarray]:
    """Factors turned into one-block terms with the other blocks at their observed values."""
    vmax = net.vmax
    rows, cols = [], []
    allowed = net.allowed.copy()
    for fac in net.factors:
        m = fac.blocks.shape[1]
        obs = net.x[fac.blocks]  # (G, m)
        for j in range(m):
            others = [i for i in range(m) if i != j]
            ok = (obs[:, others] >= 0).all(1)
            if not ok.any():
                continue
            g = np.flatnonzero(ok)
            base = sum(obs[g, i] * vmax ** i for i in others) if others else np.zeros(len(g), int)
            a = base[:, None] + np.arange(vmax)[None, :] * vmax ** j  # (G', vmax)
            t = np.take_along_axis(fac.truth[g], a, axis=1)
            blk = fac.blocks[g, j]
            if fac.hard:
                gi, v = np.nonzero(~t)
                allowed[blk[gi], v] = False
            else:
                gi, v = np.nonzero(t)
                rows.append(blk[gi] * vmax + v)
                cols.append(fac.formula[g][gi])
    r = np.concatenate(rows) if rows else np.zeros(0, int)
    c = np.concatenate(cols) if cols else np.zeros(0, int)
    extra = sp.csr_matrix((np.ones(len(r)), (r, c)), shape=net.U.shape)
    return net.U + extra, allowed


class Stacker:
    """Collapses the observed blocks of networks added one at a time (see :class:`Stacked`), so that
    no network has to be kept: memory grows with the number of distinct blocks, not of databases."""

    def __init__(self, *, collapse: bool = True):
        self.collapse = collapse
        self._types: dict[bytes, int] = {}
        self._sizes: list[int] = []          # values (rows of U) per type
        self._rows: list[np.ndarray] = []    # per type group added: U's rows as (type, value) ...
        self._cols: list[np.ndarray] = []
        self._vals: list[np.ndarray] = []
        self._allowed: list[np.ndarray] = []
        self._seen_t: list[np.ndarray] = []  # per network: the type and value of each observed block
        self._seen_v: list[np.ndarray] = []
        self.exact = True
        self.n_nets = 0

    def add(self, net: GroundNetwork) -> None:
        """Add the observed blocks of ``net`` (its one-block terms; coupled ones conditioned, Besag)."""
        U, allowed = (net.U, net.allowed) if net.decomposable else _pll_unary(net)
        self.exact &= net.decomposable
        self.n_nets += 1
        V = net.vmax
        obs = np.flatnonzero(net.x >= 0)
        ip, ind, dat = U.indptr, U.indices, U.data
        types = np.empty(len(obs), np.intp)
        fresh = []
        for i, b in enumerate(obs.tolist()):
            lo, hi = ip[b * V], ip[(b + 1) * V]
            if self.collapse:
                key = b"".join(((ip[b * V:(b + 1) * V + 1] - lo).tobytes(), ind[lo:hi].tobytes(),
                                dat[lo:hi].tobytes(), allowed[b].tobytes()))
                t = self._types.get(key)
                if t is None:
                    t = self._types[key] = len(self._sizes)
                    self._sizes.append(V)
                    fresh.append((t, b))
            else:
                t = len(self._sizes)
                self._sizes.append(V)
                fresh.append((t, b))
            types[i] = t
        if fresh:
            t_new = np.array([t for t, _ in fresh], np.intp)
            b_new = np.array([b for _, b in fresh], np.intp)
            # U's rows of the new types' blocks, renumbered (type, value); padded to vmax in result()
            sub = U[(b_new[:, None] * V + np.arange(V)).ravel()].tocoo()
            self._rows.append(np.stack([t_new[sub.row // V], sub.row % V]))
            self._cols.append(sub.col)
            self._vals.append(sub.data)
            self._allowed.append(allowed[b_new])
        self._seen_t.append(types)
        self._seen_v.append(net.x[obs])
        self._F = U.shape[1]

    def result(self) -> Stacked:
        """The stacked blocks of every network added; refuses observed values a hard formula forbids."""
        T = len(self._sizes)
        vmax = max(self._sizes, default=1)
        F = getattr(self, "_F", 0)
        cat = (lambda parts, dt: np.concatenate(parts) if parts else np.zeros(0, dt))
        rc = np.concatenate(self._rows, axis=1) if self._rows else np.zeros((2, 0), int)
        U = sp.csr_matrix((cat(self._vals, float), (rc[0] * vmax + rc[1], cat(self._cols, int))),
                          shape=(T * vmax, F))
        allowed = np.zeros((T, vmax), bool)
        if self._allowed:
            sizes = np.asarray(self._sizes)
            for V in np.unique(sizes).tolist():
                allowed[sizes == V, :V] = np.concatenate([a for a in self._allowed if a.shape[1] == V])
        counts = np.zeros((T, vmax))
        np.add.at(counts, (cat(self._seen_t, int), cat(self._seen_v, int)), 1.0)
        bad = (counts > 0) & ~allowed
        if bad.any():
            raise InputError(f"{int(counts[bad].sum())} observed query value(s) violate a hard formula; "
                             "the data contradicts the MLN")
        return Stacked(U, allowed, counts, vmax, self.exact, int(counts.sum()))


def stack(nets: Iterable[GroundNetwork], *, collapse: bool = True) -> Stacked:
    """Observed blocks of all networks, one value count (the largest) for all; identical blocks collapsed
    into counts unless ``collapse`` is false (the likelihood and its gradient are the same either way)."""
    acc = Stacker(collapse=collapse)
    for n in nets:
        acc.add(n)
    return acc.result()


def log_softmax(s: np.ndarray) -> np.ndarray:
    """Row-wise log-softmax, stable for any scores (-inf entries allowed, at least one finite per row)."""
    mx = s.max(axis=-1, keepdims=True)
    z = s - mx
    return z - np.log(np.exp(z).sum(axis=-1, keepdims=True))


def log_likelihood(data: Stacked, w: np.ndarray) -> tuple[float, np.ndarray]:
    """Sum over observed blocks of log P(observed value) and its gradient in ``w``."""
    T, V = data.counts.shape
    z = np.asarray(data.U @ w).reshape(T, V)
    z.ravel()[data.blocked] = -np.inf
    z -= z.max(axis=1, keepdims=True)  # log-sum-exp: every row has an allowed value
    e = np.exp(z)
    se = e.sum(axis=1)
    # sum of counts * log-softmax, taken where a count is (0 * -inf would be nan)
    ll = float(data.seen_counts @ z.ravel()[data.seen] - data.totals @ np.log(se))
    resid = data.counts - (data.totals / se)[:, None] * e
    grad = np.asarray(data.U.T @ resid.ravel()).ravel()
    return ll, grad


def learn(mln: MLN, dbs: Iterable[Evidence], query: Sequence[str], *, sigma: float = 1.0,
          max_iter: int = 1000, tol: float = 1e-6, compiled: Compiled | None = None,
          progress=None) -> tuple[Compiled, LearnResult]:
    """Learn the weights of ``mln``'s soft formulas from training databases.

    ``query``: the predicates whose atoms are predicted (all others are
    evidence).  ``sigma``: standard deviation of the zero-mean Gaussian prior
    on every weight (a positive number; ``inf`` for none, which may diverge
    when the data separates).  ``dbs`` is read once when ``compiled`` (the
    MLN compiled over the same databases) is given, so it may be a generator:
    each database is grounded and collapsed into counts (:class:`Stacker`) in
    turn, and none is kept.  Returns the compiled MLN (formula numbering) and
    a :class:`LearnResult`.  ``progress(items, description, total)``, when given, wraps the loop over the
    databases (grounding them is most of the time), e.g. a progress bar; nothing is printed here.
    """
    if not (sigma > 0):
        raise InputError(f"sigma: {sigma!r} is not a positive number (the prior's standard deviation)")
    t0 = time.perf_counter()
    if compiled is None:
        dbs = list(dbs)
        if not dbs:
            raise InputError("learning needs at least one database")
        compiled = Compiled(mln, query, dbs)
    acc = Stacker()
    if progress is not None:
        dbs = progress(dbs, "grounding the databases", total=len(dbs) if hasattr(dbs, "__len__") else None)
    for db in dbs:
        acc.add(ground(compiled, db))
    if not acc.n_nets:
        raise InputError("learning needs at least one database")
    return compiled, fit_stacked(compiled, acc.result(), sigma, max_iter=max_iter, tol=tol, t0=t0)


def fit_stacked(compiled: Compiled, data: Stacked, sigma: float, *, max_iter: int = 1000, tol: float = 1e-6,
                t0: float | None = None) -> LearnResult:
    """L-BFGS on stacked blocks (see :func:`learn`)."""
    t0 = time.perf_counter() if t0 is None else t0
    soft = ~compiled.hard
    prec = 0.0 if np.isinf(sigma) else 1.0 / sigma ** 2

    def neg(w):
        w = np.where(soft, w, 0.0)
        ll, g = log_likelihood(data, w)
        f = -ll + 0.5 * prec * float(w @ w)
        return f, np.where(soft, -g + prec * w, 0.0)

    w0 = np.where(soft, compiled.init_weights, 0.0)
    # The problem is small: multi-threaded BLAS inside L-BFGS-B only adds contention.
    with threadpool_limits(1):
        res = minimize(neg, w0, jac=True, method="L-BFGS-B",
                       options={"maxiter": max_iter, "gtol": tol, "ftol": 1e-12})
    w = np.where(soft, res.x, 0.0)
    ll, _ = log_likelihood(data, w)
    return LearnResult(w, EXACT if data.exact else PLL, float(-res.fun), ll, int(res.nit), bool(res.success),
                       str(res.message), time.perf_counter() - t0, data.n_blocks)
