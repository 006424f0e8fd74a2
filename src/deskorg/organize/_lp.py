"""The realisability LPs' solver: ``scipy.optimize.linprog(method="highs")``'s answer, without its per-call Python.

A decode solves thousands of LPs of a few dozen rows.  HiGHS solves each in about half a millisecond, and
``linprog`` spent about six times that around it (input cleaning, a sparse matrix, one Python check per
option, the result's many fields; 12 of a tailored grid's 23 s of decoding, cProfile by CPU time).  :func:`solve`
hands HiGHS the same model with the same options as ``linprog`` does, through the HiGHS binding scipy ships,
and applies ``linprog``'s own final check (a solution outside the rows or bounds by more than its tolerance
is not one), so its status, solution and row duals are ``linprog``'s (tested on the LPs of real decodes).
Where that binding is not there (another scipy), it calls ``linprog``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: linprog's tolerance for its final check: sqrt(1e-9) * 10, as scipy.optimize._linprog_util._check_result
CHECK_TOL = float(np.sqrt(1e-9) * 10)


@dataclass(frozen=True)
class LPResult:
    """What the decoder reads of an LP: ``status`` (0: optimal, as linprog's), ``x``, the rows' ``marginals``."""

    status: int
    x: np.ndarray | None
    marginals: np.ndarray | None


def _binding():
    try:
        import scipy.optimize._highspy._core as core

        core.HighsLp, core._Highs, core.HighsOptions, core.MatrixFormat.kColwise  # noqa: B018 - all needed
        return core
    except (ImportError, AttributeError):
        return None


_CORE = _binding()


def _via_linprog(c, a_ub, b_ub, lb, ub) -> LPResult:
    from scipy.optimize import linprog

    bounds = [(None if np.isinf(lo) else lo, None if np.isinf(hi) else hi) for lo, hi in zip(lb, ub)]
    res = linprog(c, A_ub=a_ub, b_ub=b_ub, bounds=bounds, method="highs")
    ok = res.status == 0
    return LPResult(int(res.status), res.x if ok else None, np.asarray(res.ineqlin.marginals) if ok else None)


def solve(c: np.ndarray, a_ub: np.ndarray, b_ub: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> LPResult:
    """Minimise ``c . x`` subject to ``a_ub x <= b_ub`` (dense) and ``lb <= x <= ub`` (``-inf``/``inf`` for none)."""
    core = _CORE
    if core is None:
        return _via_linprog(c, a_ub, b_ub, lb, ub)
    c = np.ascontiguousarray(c, dtype=np.float64)
    a = np.asarray(a_ub, dtype=np.float64)
    rhs = np.ascontiguousarray(b_ub, dtype=np.float64)
    n_row, n_col = a.shape
    inf = float(core.kHighsInf)
    lo = np.where(np.isinf(lb), -inf, lb).astype(np.float64)
    hi = np.where(np.isinf(ub), inf, ub).astype(np.float64)
    # column-wise sparse storage, as scipy's csc_array of the dense matrix holds it (rows ascending per column)
    at = a.T
    mask = at != 0
    start = np.concatenate(([0], np.cumsum(mask.sum(axis=1)))).astype(np.int32)
    index = np.nonzero(mask)[1].astype(np.int32)
    value = at[mask]
    lp = core.HighsLp()
    lp.num_col_, lp.num_row_ = n_col, n_row
    lp.a_matrix_.num_col_, lp.a_matrix_.num_row_ = n_col, n_row
    lp.a_matrix_.format_ = core.MatrixFormat.kColwise
    lp.col_cost_, lp.col_lower_, lp.col_upper_ = c, lo, hi
    lp.row_lower_, lp.row_upper_ = np.full(n_row, -inf), rhs
    lp.a_matrix_.start_, lp.a_matrix_.index_, lp.a_matrix_.value_ = start, index, value
    highs = core._Highs()
    opts = core.HighsOptions()
    # linprog(method="highs")'s options with its defaults (the others it passes are None, which it skips)
    opts.presolve = "on"
    opts.highs_debug_level = 0
    opts.log_to_console = False
    opts.output_flag = False
    opts.simplex_strategy = 1  # dual simplex
    if highs.passOptions(opts) == core.HighsStatus.kError or highs.passModel(lp) == core.HighsStatus.kError:
        return _via_linprog(c, a_ub, b_ub, lb, ub)
    if highs.run() == core.HighsStatus.kError or highs.getModelStatus() != core.HighsModelStatus.kOptimal:
        return LPResult(2, None, None)  # not optimal: linprog's status is non-zero, all the decoder reads
    sol = highs.getSolution()
    x = np.array(sol.col_value)
    slack = rhs - np.array(sol.row_value)
    if (np.isnan(x).any() or np.isnan(slack).any() or (x < lo - CHECK_TOL).any() or (x > hi + CHECK_TOL).any()
            or (slack < -CHECK_TOL).any()):
        return LPResult(4, None, None)  # linprog's check: the solution does not satisfy the constraints
    return LPResult(0, x, np.array(sol.row_dual))
