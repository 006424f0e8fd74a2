"""Inference on a grounded network: exact block marginals, MAP by integer programming, Gibbs sampling.

* :func:`marginals`: exact per-block softmax when the network decomposes (no
  formula ties two query blocks together given the evidence); otherwise
  :func:`gibbs_marginals`, whose blocks outside every factor are still exact.
* :func:`map_state`: the most probable joint value of all blocks, by
  ``scipy.optimize.milp`` (HiGHS).  Each factor gets one 0/1 variable per joint
  value, tied to its blocks' value indicators by marginalisation equalities
  (a tight formulation; hard formulas forbid joint values outright).
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np
import scipy.sparse as sp
from scipy.optimize import Bounds, LinearConstraint, milp

from ..errors import InputError
from .ground import GroundNetwork


def _softmax(s: np.ndarray) -> np.ndarray:
    z = np.exp(s - s.max(axis=-1, keepdims=True))
    return z / z.sum(axis=-1, keepdims=True)


def marginals(net: GroundNetwork, weights: np.ndarray, *, n_sweeps: int = 2000, burn_in: int = 200,
              random_state=None) -> np.ndarray:
    """(B, vmax) P(block b takes value v | evidence); exact when ``net.decomposable``, else by Gibbs sampling."""
    if net.decomposable:
        return _softmax(net.unary_scores(weights))
    return gibbs_marginals(net, weights, n_sweeps=n_sweeps, burn_in=burn_in, random_state=random_state)


def by_predicate(net: GroundNetwork, block_values: np.ndarray) -> dict[str, np.ndarray]:
    """Split per-block results ((B, vmax) marginals or (B,) values) by query predicate, shaped by its arguments."""
    out = {}
    for name, q in net.preds.items():
        part = block_values[q.offset:q.offset + q.count]
        if part.ndim == 2:
            part = part[:, :len(q.values)].reshape(q.shape + (len(q.values),))
        else:
            part = part.reshape(q.shape)
        out[name] = part
    return out


def _tables(net: GroundNetwork, weights: np.ndarray):
    """Factors with equal block tuples merged: {m: (blocks (T, m), score (T, A), forbidden (T, A))}."""
    groups: dict[int, list] = defaultdict(list)
    for f in net.factors:
        groups[f.blocks.shape[1]].append(f)
    out = {}
    for m, fs in groups.items():
        blocks = np.concatenate([f.blocks for f in fs])
        A = net.vmax ** m
        score = np.concatenate([np.zeros((len(f.formula), A)) if f.hard else f.truth * weights[f.formula][:, None]
                                for f in fs])
        forbid = np.concatenate([~f.truth if f.hard else np.zeros((len(f.formula), A), bool) for f in fs])
        uniq, inv = np.unique(blocks, axis=0, return_inverse=True)
        inv = inv.ravel()
        S = np.zeros((len(uniq), A))
        Fb = np.zeros((len(uniq), A), bool)
        np.add.at(S, inv, score)
        np.logical_or.at(Fb, inv, forbid)
        D = (np.arange(A)[None, :] // (net.vmax ** np.arange(m))[:, None]) % net.vmax
        valid = np.ones((len(uniq), A), bool)
        for j in range(m):
            valid &= D[j][None, :] < net.sizes[uniq[:, j]][:, None]
        out[m] = (uniq, S, Fb | ~valid, D)
    return out


def map_state(net: GroundNetwork, weights: np.ndarray, time_limit: float | None = None) -> np.ndarray:
    """The MAP value index of every block (``(B,)``); :class:`~deskorg.errors.InputError` if the hard formulas
    cannot all hold."""
    unary = net.unary_scores(weights)
    if net.decomposable:
        if not net.allowed.any(1).all():
            raise InputError(f"{net.name}: a query block has no value allowed by the hard formulas")
        return np.argmax(unary, axis=1)
    B, V = net.n_blocks, net.vmax
    nx = B * V
    c = [np.where(net.allowed, -unary, 0.0).ravel()]
    ub = [net.allowed.ravel().astype(float)]
    rows, cols, vals, lo, hi = [], [], [], [], []
    # one value per block
    r0 = 0
    rows.append(np.repeat(np.arange(B), V)); cols.append(np.arange(nx)); vals.append(np.ones(nx))
    lo.append(np.ones(B)); hi.append(np.ones(B))
    r0 += B
    col0 = nx
    for m, (blocks, S, forbid, D) in _tables(net, weights).items():
        T, A = S.shape
        z = col0 + np.arange(T * A).reshape(T, A)
        c.append(-S.ravel())
        ub.append((~forbid).ravel().astype(float))
        # marginalisation: for each table t, block position j, value v: sum_{a: D[j,a]=v} z[t,a] - x[b_j, v] = 0
        for j in range(m):
            rid = r0 + np.arange(T)[:, None] * V + D[j][None, :]  # (T, A) row of each z entry
            rows.append(rid.ravel()); cols.append(z.ravel()); vals.append(np.ones(T * A))
            xr = r0 + np.arange(T * V)
            rows.append(xr); cols.append((blocks[:, j][:, None] * V + np.arange(V)[None, :]).ravel())
            vals.append(-np.ones(T * V))
            lo.append(np.zeros(T * V)); hi.append(np.zeros(T * V))
            r0 += T * V
        col0 += T * A
    Acon = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(r0, col0))
    res = milp(np.concatenate(c), constraints=LinearConstraint(Acon, np.concatenate(lo), np.concatenate(hi)),
               integrality=np.ones(col0), bounds=Bounds(0, np.concatenate(ub)),
               options={"time_limit": time_limit} if time_limit else None)
    if res.x is None:
        raise InputError(f"{net.name}: no world satisfies the hard formulas ({res.message})")
    return np.round(res.x[:nx]).reshape(B, V).argmax(1)


def gibbs_marginals(net: GroundNetwork, weights: np.ndarray, *, n_sweeps: int = 2000, burn_in: int = 200,
                    random_state=None) -> np.ndarray:
    """Block Gibbs sampling from the MAP state; Rao-Blackwellised (averages each block's conditional).

    Blocks that no factor touches get their exact softmax.  Seeded by ``random_state``.
    """
    rng = np.random.default_rng(random_state)
    unary = net.unary_scores(weights)
    probs = _softmax(unary)
    tables = _tables(net, weights)
    if not tables:
        return probs
    state = map_state(net, weights)
    V = net.vmax
    inc: dict[int, list] = defaultdict(list)  # block -> [(m, table row, position)]
    for m, (blocks, S, forbid, D) in tables.items():
        for t in range(len(blocks)):
            for j in range(m):
                inc[int(blocks[t, j])].append((m, t, j))
    coupled = sorted(inc)
    acc = np.zeros((len(coupled), V))
    for sweep in range(n_sweeps + burn_in):
        for k, b in enumerate(coupled):
            s = unary[b].copy()
            for m, t, j in inc[b]:
                blocks, S, forbid, _ = tables[m]
                base = sum(int(state[blocks[t, i]]) * V ** i for i in range(m) if i != j)
                a = base + np.arange(V) * V ** j
                s = s + np.where(forbid[t, a], -np.inf, S[t, a])
            p = _softmax(s)
            state[b] = rng.choice(V, p=p)
            if sweep >= burn_in:
                acc[k] += p
    probs[coupled] = acc / n_sweeps
    return probs
