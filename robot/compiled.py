"""The competition of section 3.1.2 as a compiled loop, for the in-process runner.

:func:`robot.rules.joint_winners` imports this on first use; a distributed robot process
never calls it, so it never loads numba (robot processes stay small). The winner is
:meth:`robot.rules.RulePopulation.joint_winner`'s bit for bit: the squared differences of
integer genes and readings are integers, so their sums are exact in any order, and the
rest (sqrt, the two products, their sum, the first minimum) are the same operations in the
same order, exactly rounded (no fastmath, so no FMA contraction).
"""

from __future__ import annotations

import math

import numpy as np

from antnav.base.jit import njit_cached


@njit_cached
def winner(antecedents, reading, obstacle_genes, obstacle_weight, light_weight):
    """Index of the lowest S(r) (eq. 1), the first on ties: ``antecedents`` (rules, genes) is
    (RO | RA), ``reading`` (eo | ea), the weights CR / max_o and CA / max_a."""
    best = math.inf
    arg = 0
    for r in range(antecedents.shape[0]):
        so = 0.0
        for g in range(obstacle_genes):
            d = antecedents[r, g] - reading[g]
            so += d * d
        sa = 0.0
        for g in range(obstacle_genes, antecedents.shape[1]):
            d = antecedents[r, g] - reading[g]
            sa += d * d
        s = math.sqrt(so) * obstacle_weight
        s += math.sqrt(sa) * light_weight
        if s < best or r == 0:
            best = s
            arg = r
    return arg


@njit_cached
def winners(stack, readings, obstacle_genes, obstacle_weights, light_weights):
    """:func:`winner` of every population at once: ``stack`` (populations, rules, genes),
    ``readings`` (populations, genes), the weights (populations,)."""
    n = stack.shape[0]
    out = np.empty(n, dtype=np.int64)
    for i in range(n):
        out[i] = winner(stack[i], readings[i], obstacle_genes, obstacle_weights[i],
                        light_weights[i])
    return out
