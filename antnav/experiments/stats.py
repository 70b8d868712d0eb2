"""Spread and significance of on-versus-off differences (scipy does the statistics).

Every test names its method. scipy's default, ``method='auto'``, picks exact or asymptotic by
the sample's size, ties and zeros, by rules that changed between the versions this package
allows (scipy 1.15 added a permutation branch and renamed ``'approx'``): so each function here
writes down the choice scipy 1.17's ``'auto'`` makes for the same data, and no p value moves
with scipy's version (docs/EXPERIMENTS.md, "What is compared").
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

ALPHA = 0.05

# scipy 1.17's 'auto' thresholds (scipy/stats/_wilcoxon.py, _mannwhitneyu.py).
SIGNED_RANK_EXACT_MAX = 50  # up to this many pairs, no ties and no zeros: the exact null
SIGN_FLIPS_MAX = 13         # up to this many with ties or zeros: every sign flip (2**13 of them)
RANK_SUM_EXACT_MAX = 8      # one sample this small, no ties: the exact null of U

Numbers = Sequence[float] | np.ndarray


def signed_rank_method(differences: Numbers) -> str:
    """The method of :func:`signed_rank` for these differences: ``"exact"`` (at most
    :data:`SIGNED_RANK_EXACT_MAX` of them, none zero and no two the same size), ``"sign flips"``
    (ties or zeros among at most :data:`SIGN_FLIPS_MAX`) or ``"asymptotic"`` (any other)."""
    d = np.asarray(differences, dtype=float)
    if d.size > SIGNED_RANK_EXACT_MAX:
        return "asymptotic"
    nonzero = np.abs(d[d != 0])
    if nonzero.size == d.size and np.unique(nonzero).size == d.size:
        return "exact"
    return "sign flips" if d.size <= SIGN_FLIPS_MAX else "asymptotic"


def signed_rank(differences: Numbers) -> float:
    """Two-sided Wilcoxon signed-rank p of paired differences: zero differences dropped
    (``zero_method="wilcox"``, Wilcoxon's own), no continuity correction, by
    :func:`signed_rank_method`; 1.0 when no difference is non-zero (no difference at all)."""
    d = np.asarray(differences, dtype=float)
    if not np.any(d != 0):
        return 1.0
    method = signed_rank_method(d)
    if method == "sign flips":
        return _sign_flips(d)
    # The normal approximation is 'approx' in scipy 1.10 and 'asymptotic' since 1.15; 1.17
    # takes both (the old name as the new), so the new name from there, the old before.
    name = "exact" if method == "exact" else ("asymptotic" if _scipy_at_least(1, 17)
                                                else "approx")
    return float(stats.wilcoxon(d, zero_method="wilcox", correction=False,
                                alternative="two-sided", method=name).pvalue)


def _sign_flips(d: np.ndarray) -> float:
    """Two-sided p of the sum of the positive differences' ranks over every sign flip of the
    non-zero differences: with ties or zeros the exact table does not hold, and this is the
    test scipy 1.17 runs there (a permutation test, exhaustive at this size; scipy 1.10's
    wilcoxon has none). The sums are of half-integers, so exact: no tolerance is needed."""
    nonzero = d[d != 0]
    ranks = stats.rankdata(np.abs(nonzero))
    signs = (np.arange(2 ** nonzero.size)[:, None] >> np.arange(nonzero.size)) & 1
    null = signs @ ranks
    observed = float(ranks[nonzero > 0].sum())
    less = np.count_nonzero(null <= observed) / null.size
    greater = np.count_nonzero(null >= observed) / null.size
    return float(min(1.0, 2 * min(less, greater)))


def rank_sum(xs: Sequence[float], ys: Sequence[float]) -> tuple[float, float]:
    """Two-sided Mann-Whitney U test of two samples: (U of ``xs``, p). Exact when one sample
    has at most :data:`RANK_SUM_EXACT_MAX` values and no value repeats (the exact table holds
    only without ties), else the normal approximation with the tie and continuity corrections:
    the rule of scipy's 'auto' from 1.10 to 1.17, written down."""
    pooled = np.asarray([*xs, *ys], dtype=float)
    small = min(len(xs), len(ys)) <= RANK_SUM_EXACT_MAX
    exact = small and np.unique(pooled).size == pooled.size
    result = stats.mannwhitneyu(xs, ys, use_continuity=True, alternative="two-sided",
                                method="exact" if exact else "asymptotic")
    return float(result.statistic), float(result.pvalue)


def sign_test(more: int, fewer: int) -> float:
    """Two-sided sign test: the exact binomial p of ``more`` successes in ``more + fewer``
    at one half (ties left out before); 1.0 when there is no untied pair."""
    if more + fewer == 0:
        return 1.0
    return float(stats.binomtest(more, more + fewer, p=0.5, alternative="two-sided").pvalue)


def _scipy_at_least(major: int, minor: int) -> bool:
    import scipy

    version = tuple(int(part) for part in scipy.__version__.split(".")[:2])
    return version >= (major, minor)


@dataclass(frozen=True)
class Spread:
    n: int
    mean: float | None
    sd: float | None
    ci95: tuple[float, float] | None  # Student-t interval of the mean


def spread(values: Sequence[float | None]) -> Spread:
    x = np.asarray([v for v in values if v is not None], dtype=float)
    if x.size == 0:
        return Spread(0, None, None, None)
    mean = float(x.mean())
    if x.size == 1:
        return Spread(1, mean, None, None)
    sd = float(x.std(ddof=1))
    half = float(stats.t.ppf(0.975, x.size - 1)) * sd / math.sqrt(x.size)
    return Spread(int(x.size), mean, sd, (mean - half, mean + half))


@dataclass(frozen=True)
class Comparison:
    on: Spread
    off: Spread
    increment: float | None   # % change of the mean, on against off
    u: float | None
    p: float | None           # two-sided Mann-Whitney U (rank_sum)


def compare(on: Sequence[float | None], off: Sequence[float | None]) -> Comparison:
    a, b = spread(on), spread(off)
    increment = None
    if a.mean is not None and b.mean:
        increment = 100.0 * (a.mean - b.mean) / b.mean
    u = p = None
    xs = [v for v in on if v is not None]
    ys = [v for v in off if v is not None]
    if xs and ys and len(set(xs) | set(ys)) > 1:
        u, p = rank_sum(xs, ys)
    elif xs and ys:
        u, p = len(xs) * len(ys) / 2.0, 1.0  # all values equal: no difference at all
    return Comparison(a, b, increment, u, p)


@dataclass(frozen=True)
class Paired:
    """Paired values (learnt, its own baseline): the baseline's spread and a signed-rank test
    of the differences."""

    n: int
    mean: float | None          # of the first values
    baseline: Spread            # of the second values (mean, sd)
    low: float | None           # the baseline's range
    high: float | None
    median_difference: float | None
    p: float | None             # two-sided Wilcoxon signed-rank (signed_rank); 1.0 when every
    #                             pair ties


def paired(pairs: Sequence[tuple[float, float]]) -> Paired:
    """Each pair is (value, its own baseline), e.g. a robot's final rule base's test captures
    and those of the random rule base the same robot started from. The test ranks the
    differences (:func:`signed_rank`, zero differences dropped, as Wilcoxon's own method)."""
    if not pairs:
        return Paired(0, None, spread([]), None, None, None, None)
    first = [a for a, _ in pairs]
    base = [b for _, b in pairs]
    differences = np.asarray(first, dtype=float) - np.asarray(base, dtype=float)
    p = None
    if np.any(differences != 0):
        p = signed_rank(differences)
    elif len(pairs) > 1:
        p = 1.0  # every pair ties: no difference at all
    return Paired(len(pairs), float(np.mean(first)), spread(base), float(min(base)),
                  float(max(base)), float(np.median(differences)), p)


def verdict(ours: float | None, paper: float | None, p: float | None) -> str:
    """One line: does our effect go the paper's way, and is it significant?"""
    if ours is None or p is None:
        return "not enough data"
    significant = "significant" if p < ALPHA else "not significant"
    if paper is None:
        return f"paper reports no value; ours {ours:+.1f} % ({significant}, p = {p:.3g})"
    if paper == 0:
        direction = "paper: no change"
    elif ours == 0:
        direction = "no change, paper's went one way"
    else:
        direction = "same direction as the paper" if (ours > 0) == (paper > 0) \
            else "OPPOSITE direction to the paper"
    return f"{direction} ({ours:+.1f} % against {paper:+.1f} %); {significant}, p = {p:.3g}"


def holm(pvalues: Sequence[float | None], alpha: float = ALPHA) -> list[bool]:
    """Holm's step-down correction for several tests at once: which of ``pvalues`` stay
    significant at family-wise level ``alpha`` (a missing p is never significant). The k-th
    smallest p is compared with alpha / (m - k + 1), and the first that fails stops the rest."""
    order = sorted((p, i) for i, p in enumerate(pvalues) if p is not None)
    m = len(pvalues)
    held = [False] * m
    for k, (p, i) in enumerate(order):
        if p > alpha / (m - k):
            break
        held[i] = True
    return held
