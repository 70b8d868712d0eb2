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


@njit_cached
def winners_of_readings(stack, ir, light, obstacle_genes, cr, ca, max_o, max_a):
    """:func:`winners` with each population's reading taken from the world's sensor arrays:
    row i of ``ir`` and ``light`` (populations, sensors) is population i's, its reading
    ``(ir[i, :obstacle_genes], light[i, :genes - obstacle_genes])`` as floats, and its weights
    ``cr[i] / max_o[i]`` and ``ca[i] / max_a[i]`` (the divisions numpy would do)."""
    n, genes = stack.shape[0], stack.shape[2]
    out = np.empty(n, dtype=np.int64)
    reading = np.empty(genes)
    for i in range(n):
        for g in range(obstacle_genes):
            reading[g] = ir[i, g]
        for g in range(obstacle_genes, genes):
            reading[g] = light[i, g - obstacle_genes]
        out[i] = winner(stack[i], reading, obstacle_genes, cr[i] / max_o[i], ca[i] / max_a[i])
    return out
