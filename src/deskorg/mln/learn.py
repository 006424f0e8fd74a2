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
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Sequence

import numpy as np
import scipy.sparse as sp
from scipy.optimize import minimize
from threadpoolctl import threadpool_limits

from ..errors import InputError
from .ground import Compiled, GroundNetwork, ground
from .parse import MLN, Evidence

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
        return self.method == EXACT


@dataclass
class Stacked:
    """The observed blocks of many networks, stacked for learning."""

    U: sp.csr_matrix        # (N * vmax, F)
    allowed: np.ndarray     # (N, vmax)
    x: np.ndarray           # (N,)
    vmax: int
    exact: bool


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


def stack(nets: Sequence[GroundNetwork]) -> Stacked:
    """Observed blocks of all networks, one value count (the largest) for all."""
    vmax = max((n.vmax for n in nets), default=1)
    F = nets[0].U.shape[1] if nets else 0
    rows, cols, vals, allows, xs = [], [], [], [], []
    exact = all(n.decomposable for n in nets)
    offset = 0
    for n in nets:
        U, allowed = (n.U, n.allowed) if n.decomposable else _pll_unary(n)
        obs = np.flatnonzero(n.x >= 0)
        new = np.full(n.n_blocks, -1)
        new[obs] = offset + np.arange(len(obs))
        coo = U.tocoo()
        b, v = coo.row // n.vmax, coo.row % n.vmax
        keep = new[b] >= 0
        rows.append(new[b[keep]] * vmax + v[keep])
        cols.append(coo.col[keep])
        vals.append(coo.data[keep])
        al = np.zeros((len(obs), vmax), bool)
        al[:, :n.vmax] = allowed[obs]
        allows.append(al)
        xs.append(n.x[obs])
        offset += len(obs)
    cat = (lambda parts, dt: np.concatenate(parts) if parts else np.zeros(0, dt))
    U = sp.csr_matrix((cat(vals, float), (cat(rows, int), cat(cols, int))), shape=(offset * vmax, F))
    allowed = np.concatenate(allows) if allows else np.zeros((0, vmax), bool)
    x = cat(xs, int)
    bad = ~allowed[np.arange(len(x)), x]
    if bad.any():
        raise InputError(f"{int(bad.sum())} observed query value(s) violate a hard formula; "
                         "the data contradicts the MLN")
    return Stacked(U, allowed, x, vmax, exact)


def log_softmax(s: np.ndarray) -> np.ndarray:
    """Row-wise log-softmax, stable for any scores (-inf entries allowed, at least one finite per row)."""
    mx = s.max(axis=-1, keepdims=True)
    z = s - mx
    return z - np.log(np.exp(z).sum(axis=-1, keepdims=True))


def log_likelihood(data: Stacked, w: np.ndarray) -> tuple[float, np.ndarray]:
    """Sum over observed blocks of log P(observed value) and its gradient in ``w``."""
    N, V = len(data.x), data.vmax
    s = np.asarray(data.U @ w).reshape(N, V)
    s = np.where(data.allowed, s, -np.inf)
    logp = log_softmax(s)
    ll = float(logp[np.arange(N), data.x].sum())
    resid = -np.exp(logp)
    resid[np.arange(N), data.x] += 1.0
    grad = np.asarray(data.U.T @ resid.ravel()).ravel()
    return ll, grad


def learn(mln: MLN, dbs: Sequence[Evidence], query: Sequence[str], *, sigma: float = 1.0,
          max_iter: int = 1000, tol: float = 1e-6, compiled: Compiled | None = None) -> tuple[Compiled, LearnResult]:
    """Learn the weights of ``mln``'s soft formulas from training databases.

    ``query``: the predicates whose atoms are predicted (all others are
    evidence).  ``sigma``: standard deviation of the zero-mean Gaussian prior
    on every weight (a positive number; ``inf`` for none, which may diverge
    when the data separates).  Returns the compiled MLN (formula numbering)
    and a :class:`LearnResult`.
    """
    if not (sigma > 0):
        raise InputError(f"sigma: {sigma!r} is not a positive number (the prior's standard deviation)")
    if not dbs:
        raise InputError("learning needs at least one database")
    t0 = time.perf_counter()
    compiled = compiled or Compiled(mln, query, dbs)
    nets = [ground(compiled, db) for db in dbs]
    data = stack(nets)
    return compiled, fit_stacked(compiled, data, sigma, max_iter=max_iter, tol=tol, t0=t0)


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
                       str(res.message), time.perf_counter() - t0, len(data.x))
