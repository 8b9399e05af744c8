"""Success-rate statistics against closed forms worked by hand and a simulation of the test itself."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lerobot_emma.success_stats import clopper_pearson, mcnemar_exact, two_proportion_power, two_proportion_z_test


def test_clopper_pearson_closed_forms() -> None:
    # 0/n: upper = 1 - (alpha/2)^(1/n); n/n: lower = (alpha/2)^(1/n).
    assert clopper_pearson(0, 10) == (0.0, pytest.approx(1 - 0.025 ** (1 / 10), abs=1e-9))
    assert clopper_pearson(10, 10) == (pytest.approx(0.025 ** (1 / 10), abs=1e-9), 1.0)
    lower, upper = clopper_pearson(1, 2)  # 1/2: symmetric, lower = 1 - sqrt(1 - 0.025)
    assert lower == pytest.approx(1 - math.sqrt(0.975), abs=1e-9)
    assert upper == pytest.approx(math.sqrt(0.975), abs=1e-9)


def test_z_test_worked_example() -> None:
    # 45/50 vs 30/50: pooled 0.75, se = sqrt(0.75 * 0.25 * 0.04), z = 0.3 / se.
    result = two_proportion_z_test(45, 50, 30, 50)
    assert result.z == pytest.approx(0.3 / math.sqrt(0.0075), rel=1e-9)
    assert result.p_value == pytest.approx(math.erfc(result.z / math.sqrt(2)), rel=1e-9)
    assert two_proportion_z_test(5, 5, 3, 3).p_value == 1.0


def test_mcnemar_exact_worked_example() -> None:
    # 1 vs 9 discordant seeds: p = 2 * P(X <= 1), X ~ Bin(10, 1/2) = 2 * 11 / 1024; concordant seeds do not count.
    a = [True] * 20 + [True] + [False] * 9 + [False] * 5
    b = [True] * 20 + [False] + [True] * 9 + [False] * 5
    result = mcnemar_exact(a, b)
    assert (result.only_a, result.only_b) == (1, 9)
    assert result.p_value == pytest.approx(22 / 1024, rel=1e-12)
    assert mcnemar_exact([True, False], [True, False]).p_value == 1.0
    with pytest.raises(ValueError, match="same seeds"):
        mcnemar_exact([True], [True, False])


def test_power_matches_a_simulation_of_the_z_test() -> None:
    rng = np.random.default_rng(0)
    for rate_a, rate_b, n in ((0.82, 0.52, 50), (0.6, 0.5, 50), (0.3, 0.3, 40)):
        a, b = rng.binomial(n, rate_a, 2000), rng.binomial(n, rate_b, 2000)
        rejected = np.mean(
            [two_proportion_z_test(int(x), n, int(y), n).p_value < 0.05 for x, y in zip(a, b, strict=True)]
        )
        assert two_proportion_power(rate_a, rate_b, n, n) == pytest.approx(rejected, abs=0.035)
    assert two_proportion_power(1.0, 0.0, 10, 10) == 1.0


def test_bad_counts_raise() -> None:
    with pytest.raises(ValueError, match="successes"):
        clopper_pearson(3, 2)
    with pytest.raises(ValueError, match="trials"):
        two_proportion_z_test(0, 0, 1, 2)
