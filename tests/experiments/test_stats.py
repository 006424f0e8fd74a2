"""Confidence intervals and Welch's t-test."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats as sst

from deskorg.experiments.stats import mean_ci, welch, welch_dof

samples = st.lists(st.floats(0, 1, allow_nan=False), min_size=2, max_size=40)


def test_mean_ci_matches_the_t_formula():
    x = [0.81, 0.84, 0.9, 0.79, 0.86]
    c = mean_ci(x)
    half = sst.t.ppf(0.975, 4) * np.std(x, ddof=1) / math.sqrt(5)
    assert c.mean == pytest.approx(np.mean(x))
    assert (c.low, c.high) == pytest.approx((np.mean(x) - half, np.mean(x) + half))
    assert c.n == 5 and c.std == pytest.approx(np.std(x, ddof=1))
    wider = mean_ci(x, 0.99)
    assert wider.low < c.low and wider.high > c.high


def test_mean_ci_edge_cases():
    one = mean_ci([0.5])
    assert one.mean == 0.5 and math.isnan(one.low) and math.isnan(one.high)
    flat = mean_ci([0.7, 0.7, 0.7])
    assert flat.low == pytest.approx(0.7) and flat.high == pytest.approx(0.7)
    with pytest.raises(ValueError, match="no values"):
        mean_ci([])
    with pytest.raises(ValueError, match="confidence"):
        mean_ci([1, 2], 1.5)


@settings(max_examples=60, deadline=None)
@given(samples)
def test_ci_contains_the_mean_and_shrinks_with_more_of_the_same(x):
    c = mean_ci(x)
    assert c.low <= c.mean + 1e-12 and c.mean <= c.high + 1e-12
    if c.std > 1e-9:
        c4 = mean_ci(x * 4)
        assert c4.high - c4.low < c.high - c.low


def test_welch_matches_scipy_and_the_satterthwaite_formula():
    a = [0.80, 0.83, 0.85, 0.79, 0.82, 0.84]
    b = [0.90, 0.93, 0.91, 0.95, 0.88, 0.97, 0.92]
    w = welch(a, b)
    ref = sst.ttest_ind(b, a, equal_var=False)
    assert w.t == pytest.approx(ref.statistic) and w.p == pytest.approx(ref.pvalue)
    va, vb = np.var(a, ddof=1) / 6, np.var(b, ddof=1) / 7
    assert w.dof == pytest.approx((va + vb) ** 2 / (va**2 / 5 + vb**2 / 6))
    assert w.dof == pytest.approx(float(ref.df))
    assert w.t > 0 and w.p < 0.001  # b is clearly more accurate
    assert (w.n_a, w.n_b) == (6, 7) and w.mean_b > w.mean_a


@settings(max_examples=60, deadline=None)
@given(samples, samples)
def test_welch_properties(a, b):
    w, r = welch(a, b), welch(b, a)
    if math.isnan(w.t):
        return
    assert w.t == pytest.approx(-r.t, abs=1e-9) and w.p == pytest.approx(r.p, abs=1e-9)
    assert 0 <= w.p <= 1
    # the Welch dof lies between the smaller sample's n-1 and the pooled n_a+n_b-2
    assert min(len(a), len(b)) - 1 - 1e-6 <= w.dof <= len(a) + len(b) - 2 + 1e-6


def test_welch_undefined_cases_are_nan():
    w = welch([0.5], [0.6, 0.7])
    assert math.isnan(w.t) and math.isnan(w.dof) and math.isnan(w.p) and w.mean_a == 0.5
    w = welch([0.5, 0.5], [0.5, 0.5])
    assert math.isnan(w.t)
    assert math.isnan(welch_dof([1.0], [1.0, 2.0]))
    with pytest.raises(ValueError):
        welch([], [1.0])
