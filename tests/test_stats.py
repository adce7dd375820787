"""Wilson intervals and the exact McNemar test against scipy and closed forms."""

from __future__ import annotations

import pytest
from scipy.stats import binomtest

from sdp_drake.stats import mcnemar_exact_p, rate_with_interval, wilson_interval


@pytest.mark.parametrize("k, n", [(0, 10), (3, 10), (10, 10), (104, 189), (158, 189), (1, 1000)])
def test_wilson_interval_matches_scipy(k: int, n: int) -> None:
    ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    assert wilson_interval(k, n) == pytest.approx((ci.low, ci.high), abs=2e-4)  # scipy uses z to more digits


def test_wilson_interval_closed_forms() -> None:
    z2 = 1.96**2
    assert wilson_interval(0, 10) == pytest.approx((0.0, z2 / (10 + z2)))  # all failures: upper = z^2 / (n + z^2)
    lo, hi = wilson_interval(7, 20)
    lo2, hi2 = wilson_interval(13, 20)
    assert (lo, hi) == pytest.approx((1 - hi2, 1 - lo2))  # symmetric under success <-> failure
    assert wilson_interval(0, 0) == (0.0, 1.0)
    with pytest.raises(ValueError):
        wilson_interval(5, 4)


def test_rate_with_interval_text() -> None:
    assert rate_with_interval(158, 189).startswith("158/189 = 83.6% [")


def test_mcnemar_is_the_binomial_tail() -> None:
    assert mcnemar_exact_p(0, 5) == pytest.approx(2 / 32)
    assert mcnemar_exact_p(25, 29) == pytest.approx(min(1, 2 * binomtest(25, 54, 0.5, alternative="less").pvalue))
