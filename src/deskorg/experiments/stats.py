"""Statistics for experiments: t-based confidence intervals and Welch's t-test.

Both work on per-fold figures (one accuracy per person x fold), as the study
did.  Undefined results (fewer than two values, zero variance) are ``nan``,
never an exception, so that a report can show them as "n/a".
"""

from __future__ import annotations

import math
import warnings
from dataclasses import asdict, dataclass
from typing import Sequence

import numpy as np
from scipy import stats as _st

from ..errors import InputError


@dataclass(frozen=True)
class MeanCI:
    """A sample mean with its two-sided confidence interval (t distribution, n - 1 dof)."""

    mean: float
    low: float
    high: float
    n: int
    std: float  # sample standard deviation (ddof=1); nan when n < 2


def mean_ci(values: Sequence[float], confidence: float = 0.95) -> MeanCI:
    """Mean of ``values`` and its t-based confidence interval.

    The half-width is ``t_{(1+confidence)/2, n-1} * s / sqrt(n)``.  With one
    value the interval is ``nan``; with zero spread it collapses to the mean.
    Raises ``ValueError`` for an empty sample or a confidence outside (0, 1).
    """
    if not 0.0 < confidence < 1.0:
        raise InputError(f"confidence {confidence!r}: expected a number strictly between 0 and 1")
    x = np.asarray(values, dtype=float)
    if x.size == 0:
        raise InputError("mean_ci: no values")
    m = float(x.mean())
    if x.size < 2:
        return MeanCI(m, math.nan, math.nan, 1, math.nan)
    s = float(x.std(ddof=1))
    half = float(_st.t.ppf((1 + confidence) / 2, x.size - 1)) * s / math.sqrt(x.size)
    return MeanCI(m, m - half, m + half, int(x.size), s)


@dataclass(frozen=True)
class WelchResult:
    """Welch's unequal-variance t-test of sample ``b`` against sample ``a``.

    ``t > 0`` means ``b`` has the larger mean; ``dof`` is the
    Welch-Satterthwaite degrees of freedom; ``p`` is two-sided.
    """

    t: float
    dof: float
    p: float
    mean_a: float
    mean_b: float
    n_a: int
    n_b: int

    def as_dict(self) -> dict:
        return asdict(self)


def welch_dof(a: Sequence[float], b: Sequence[float]) -> float:
    """Welch-Satterthwaite degrees of freedom of two samples (``nan`` when undefined)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.size < 2 or b.size < 2:
        return math.nan
    va, vb = a.var(ddof=1) / a.size, b.var(ddof=1) / b.size
    den = va**2 / (a.size - 1) + vb**2 / (b.size - 1)
    return float((va + vb) ** 2 / den) if den > 0 else math.nan


def welch(a: Sequence[float], b: Sequence[float]) -> WelchResult:
    """Welch's t-test of ``b`` against ``a`` (two-sided), via :func:`scipy.stats.ttest_ind`.

    Needs at least two values on each side for ``t``/``dof``/``p``; they are
    ``nan`` otherwise and when both samples have zero variance.
    """
    xa, xb = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if xa.size == 0 or xb.size == 0:
        raise InputError("welch: both samples need at least one value")
    ma, mb = float(xa.mean()), float(xb.mean())
    dof = welch_dof(xa, xb)
    if math.isnan(dof):  # too few values or no spread at all: the test is undefined
        return WelchResult(math.nan, math.nan, math.nan, ma, mb, int(xa.size), int(xb.size))
    with warnings.catch_warnings():  # nearly identical samples: scipy warns, the figures are still its best
        warnings.simplefilter("ignore", RuntimeWarning)
        res = _st.ttest_ind(xb, xa, equal_var=False)
    return WelchResult(float(res.statistic), dof, float(res.pvalue), ma, mb, int(xa.size), int(xb.size))
