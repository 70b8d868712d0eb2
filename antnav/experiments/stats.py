"""Spread and significance of on-versus-off differences (scipy does the statistics)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

ALPHA = 0.05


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
    p: float | None           # two-sided Mann-Whitney U


def compare(on: Sequence[float | None], off: Sequence[float | None]) -> Comparison:
    a, b = spread(on), spread(off)
    increment = None
    if a.mean is not None and b.mean:
        increment = 100.0 * (a.mean - b.mean) / b.mean
    u = p = None
    xs = [v for v in on if v is not None]
    ys = [v for v in off if v is not None]
    if xs and ys and len(set(xs) | set(ys)) > 1:
        result = stats.mannwhitneyu(xs, ys, alternative="two-sided")
        u, p = float(result.statistic), float(result.pvalue)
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
    p: float | None             # two-sided Wilcoxon signed-rank; 1.0 when every pair ties


def paired(pairs: Sequence[tuple[float, float]]) -> Paired:
    """Each pair is (value, its own baseline), e.g. a robot's final rule base's test captures
    and those of the random rule base the same robot started from. The test ranks the
    differences (scipy.stats.wilcoxon, zero differences dropped, as Wilcoxon's own method)."""
    if not pairs:
        return Paired(0, None, spread([]), None, None, None, None)
    first = [a for a, _ in pairs]
    base = [b for _, b in pairs]
    differences = np.asarray(first, dtype=float) - np.asarray(base, dtype=float)
    p = None
    if np.any(differences != 0):
        p = float(stats.wilcoxon(differences, alternative="two-sided").pvalue)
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
