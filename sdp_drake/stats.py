"""Success rates with 95% Wilson intervals, and the exact McNemar test for paired policies.

Evaluations here are a few dozen to a few hundred episodes, where the normal approximation's
interval leaves [0, 1] and undercovers near 0 and 1; Wilson's does neither.
"""

from __future__ import annotations

import math

from scipy.stats import binomtest


def wilson_interval(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """The Wilson score interval of ``k`` successes in ``n`` trials (95% for z = 1.96)."""
    if not 0 <= k <= n:
        raise ValueError(f"need 0 <= k <= n, got k={k}, n={n}")
    if n == 0:
        return (0.0, 1.0)
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (max(0.0, centre - half), min(1.0, centre + half))


def rate_with_interval(k: int, n: int) -> str:
    """``"k/n = 83.6% [77.7, 88.2]"``: the rate and its 95% Wilson interval, in percent."""
    lo, hi = wilson_interval(k, n)
    rate = f"{100 * k / n:.1f}%" if n else "-"
    return f"{k}/{n} = {rate} [{100 * lo:.1f}, {100 * hi:.1f}]"


def mcnemar_exact_p(only_a: int, only_b: int) -> float:
    """Two-sided exact McNemar test: under equal policies each episode that only one of them
    solves is that one's with probability 1/2 (scipy's exact binomial test)."""
    n = only_a + only_b
    return float(binomtest(min(only_a, only_b), n, 0.5).pvalue) if n else 1.0
