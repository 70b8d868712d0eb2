"""The tests' methods are named, not scipy's 'auto': each p value here is worked out by hand
(or by the formula), so a scipy whose 'auto' chooses otherwise cannot move it."""

import math

import pytest

from antnav.experiments.stats import (
    compare,
    rank_sum,
    sign_test,
    signed_rank,
    signed_rank_method,
)


def test_the_signed_rank_method_follows_size_ties_and_zeros():
    assert signed_rank_method(range(1, 51)) == "exact"          # 50, distinct, none zero
    assert signed_rank_method(range(1, 52)) == "asymptotic"     # more than 50
    assert signed_rank_method([*range(1, 13), 12]) == "sign flips"  # 13, a tie
    assert signed_rank_method([0, *range(1, 13)]) == "sign flips"   # 13, a zero
    assert signed_rank_method([*range(1, 14), 13]) == "asymptotic"  # 14, a tie
    assert signed_rank_method([-1, 1, 2]) == "sign flips"       # |-1| ties with 1


def test_exact_signed_rank_p():
    # Ten distinct positive differences: the largest rank sum of 2**10, both tails.
    assert signed_rank(range(1, 11)) == 2 / 2**10


def test_signed_rank_p_over_every_sign_flip_with_ties_and_zeros():
    # Three tied differences: ranks 2, 2, 2, rank sum 6; of the 8 sign flips one reaches 6.
    assert signed_rank([1, 1, 1]) == 2 / 8
    assert signed_rank([0, 1, 1, 1]) == 2 / 8       # a zero difference is dropped
    # Ranks 3, 1.5, 1.5, 4 (|-1| ties with 1), positive sum 8.5: 3 of 16 flips reach it.
    assert signed_rank([2, -1, 1, 3]) == 2 * 3 / 16


def test_asymptotic_signed_rank_p_is_the_normal_approximation_uncorrected():
    # 60 distinct positive differences: z = (T - n(n+1)/4) / sqrt(n(n+1)(2n+1)/24).
    n = 60
    z = (n * (n + 1) / 2 - n * (n + 1) / 4) / math.sqrt(n * (n + 1) * (2 * n + 1) / 24)
    assert signed_rank(range(1, n + 1)) == pytest.approx(math.erfc(z / math.sqrt(2)),
                                                         rel=1e-9)


def test_no_difference_is_p_one():
    assert signed_rank([0, 0, 0]) == 1.0


def test_rank_sum_exact_and_asymptotic():
    # Five against five, no ties, every x above every y: U = 25, exact p = 2 / C(10, 5).
    assert rank_sum([10, 11, 12, 13, 14], [1, 2, 3, 4, 5]) == (25.0, 2 / math.comb(10, 5))
    assert compare([10, 11, 12, 13, 14], [1, 2, 3, 4, 5]).p == 2 / math.comb(10, 5)
    # Nine against nine, no ties: the normal approximation with the continuity correction.
    u, p = rank_sum(range(10, 19), range(1, 10))
    z = (81 - 81 / 2 - 0.5) / math.sqrt(9 * 9 * 19 / 12)
    assert u == 81.0 and p == pytest.approx(math.erfc(z / math.sqrt(2)), rel=1e-9)


def test_sign_test_is_the_exact_binomial():
    # 10 of 12 (docs/EXPERIMENTS.md, "What the learning test shows"): 2 (1 + 12 + 66) / 2**12.
    assert sign_test(10, 2) == pytest.approx(2 * (1 + 12 + 66) / 2**12, rel=1e-12)
    assert sign_test(0, 0) == 1.0
