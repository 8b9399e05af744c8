"""Statistics for evaluation reports: success-rate intervals, the paper's comparison test and its paired twin.

The paper reports success rates over N trials and compares methods with a two-proportion z-test; the demo's
report adds exact (Clopper-Pearson) 95% intervals, which stay honest at the small N of a quick run. Variants
evaluated on the same seeds are paired samples: McNemar's exact test uses that pairing (the z-test ignores it),
and the z-test's power at the trials run says how large a difference the comparison could have detected.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from scipy import stats


def _check_counts(successes: int, trials: int) -> None:
    if trials < 1 or not 0 <= successes <= trials:
        raise ValueError(f"need 0 <= successes <= trials and trials >= 1, got {successes}/{trials}")


def clopper_pearson(successes: int, trials: int, confidence: float = 0.95) -> tuple[float, float]:
    """Exact binomial confidence interval (lower, upper) for a success rate."""
    _check_counts(successes, trials)
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    alpha = 1.0 - confidence
    lower = 0.0 if successes == 0 else float(stats.beta.ppf(alpha / 2, successes, trials - successes + 1))
    upper = 1.0 if successes == trials else float(stats.beta.ppf(1 - alpha / 2, successes + 1, trials - successes))
    return lower, upper


@dataclass(frozen=True)
class ZTest:
    """Result of a two-sided two-proportion z-test (pooled variance)."""

    z: float
    p_value: float


def two_proportion_z_test(successes_a: int, trials_a: int, successes_b: int, trials_b: int) -> ZTest:
    """Two-sided z-test of H0: rate_a == rate_b, with the pooled proportion (as in the paper's comparisons)."""
    _check_counts(successes_a, trials_a)
    _check_counts(successes_b, trials_b)
    pooled = (successes_a + successes_b) / (trials_a + trials_b)
    se = math.sqrt(pooled * (1 - pooled) * (1 / trials_a + 1 / trials_b))
    diff = successes_a / trials_a - successes_b / trials_b
    if se == 0.0:  # both all-success or all-failure: no evidence of a difference
        return ZTest(z=0.0, p_value=1.0)
    z = diff / se
    return ZTest(z=z, p_value=float(2 * stats.norm.sf(abs(z))))


def two_proportion_power(rate_a: float, rate_b: float, trials_a: int, trials_b: int, alpha: float = 0.05) -> float:
    """Power of :func:`two_proportion_z_test` at level ``alpha`` when the true rates are ``rate_a`` and ``rate_b``
    (normal approximation: the pooled standard error under H0, the unpooled one under the alternative)."""
    if trials_a < 1 or trials_b < 1:
        raise ValueError(f"trials must be >= 1, got {trials_a} and {trials_b}")
    if not (0.0 <= rate_a <= 1.0 and 0.0 <= rate_b <= 1.0 and 0.0 < alpha < 1.0):
        raise ValueError(f"rates must be in [0, 1] and alpha in (0, 1), got {rate_a}, {rate_b}, {alpha}")
    pooled = (rate_a * trials_a + rate_b * trials_b) / (trials_a + trials_b)
    se_null = math.sqrt(pooled * (1 - pooled) * (1 / trials_a + 1 / trials_b))
    se_alt = math.sqrt(rate_a * (1 - rate_a) / trials_a + rate_b * (1 - rate_b) / trials_b)
    diff = abs(rate_a - rate_b)
    if se_alt == 0.0:  # both rates 0 or 1: the test's outcome is certain
        return float(diff > 0.0)
    z = float(stats.norm.ppf(1 - alpha / 2))
    return float(stats.norm.sf((z * se_null - diff) / se_alt) + stats.norm.cdf((-z * se_null - diff) / se_alt))


@dataclass(frozen=True)
class McNemar:
    """Exact McNemar test on paired trials: ``only_a`` / ``only_b`` = seeds only that variant succeeded on."""

    only_a: int
    only_b: int
    p_value: float


def mcnemar_exact(successes_a: Sequence[bool], successes_b: Sequence[bool]) -> McNemar:
    """Two-sided exact McNemar test of H0: both variants succeed equally often, from their outcomes on the same
    seeds (index i = seed i for both): a binomial test of the discordant pairs against 1/2."""
    if len(successes_a) != len(successes_b) or not successes_a:
        raise ValueError(f"need outcomes on the same seeds, got {len(successes_a)} and {len(successes_b)}")
    only_a = sum(bool(a) and not bool(b) for a, b in zip(successes_a, successes_b, strict=True))
    only_b = sum(bool(b) and not bool(a) for a, b in zip(successes_a, successes_b, strict=True))
    if only_a + only_b == 0:
        return McNemar(0, 0, 1.0)
    return McNemar(only_a, only_b, float(stats.binomtest(only_a, only_a + only_b, 0.5).pvalue))
