"""Success-rate statistics against closed forms worked by hand."""

from __future__ import annotations

import math

import pytest

from lerobot_emma.success_stats import clopper_pearson, two_proportion_z_test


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


def test_bad_counts_raise() -> None:
    with pytest.raises(ValueError, match="successes"):
        clopper_pearson(3, 2)
    with pytest.raises(ValueError, match="trials"):
        two_proportion_z_test(0, 0, 1, 2)
