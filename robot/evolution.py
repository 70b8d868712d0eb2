"""Evaluation and reproduction modules (paper, section 3.1.3).

Collision and capture evolution share one procedure: rank the antecedents by
similarity to the stimuli of the event (eq. 1 with CR = CA = 1), rank the
consequents by an event-specific error (eq. 2 or eq. 3, plus the Hamming
distance of RV to the slow-down pattern), breed antecedents and consequents
apart (roulette-wheel pairs, one-point crossover, mutation), pair the offspring
at random and let them replace their parents. Monotony replaces the worst rules
that acted during the monotonous stretch with random rules.
"""

from __future__ import annotations

import numpy as np

from .rules import RulePopulation

TURN_REFLEX = 15.0  # paper, eq. 2: the reflex alters the proposed direction by 15 degrees


def rank_weights(errors: np.ndarray, temperature: float = 0.0) -> np.ndarray:
    """Roulette weights from ranks (stable on ties): rank 0 is the smallest error.

    ``temperature`` 0 gives linear ranking (weights n..1); a positive value gives
    exponential ranking, weight exp(-rank / temperature), so that parents come
    mostly from the best ``temperature``-or-so ranks. Ranks rather than raw
    errors keep the pressure the same whatever the scale of the error.
    """
    n = len(errors)
    ranks = np.empty(n, dtype=np.float64)
    ranks[np.argsort(errors, kind="stable")] = np.arange(n)
    if temperature > 0:
        return np.exp(-ranks / temperature)
    return n - ranks


def roulette_pairs(weights: np.ndarray, pairs: int, rng: np.random.Generator) -> np.ndarray:
    """``pairs`` x 2 parent indices drawn by roulette wheel, proportional to ``weights``."""
    cumulative = np.cumsum(weights)
    draws = rng.random(pairs * 2) * cumulative[-1]
    return np.searchsorted(cumulative, draws, side="right").reshape(pairs, 2)


def one_point_crossover(genes: np.ndarray, parents: np.ndarray,
                        rng: np.random.Generator) -> np.ndarray:
    """Two children per parent pair, cut at one random point in 1..len-1."""
    length = genes.shape[1]
    cuts = rng.integers(1, length, size=len(parents))
    mask = np.arange(length)[None, :] < cuts[:, None]
    a, b = genes[parents[:, 0]], genes[parents[:, 1]]
    first = np.where(mask, a, b)
    second = np.where(mask, b, a)
    return np.stack([first, second], axis=1).reshape(-1, length)


def collision_direction_error(turn: np.ndarray, left_collision: bool,
                              acted_turn: float | None = None,
                              max_turn: float = TURN_REFLEX) -> np.ndarray:
    """T(r) of eq. 2: distance of each rule's turn from the reflex away from the obstacle.

    With ``acted_turn`` None, the reflex is the absolute +15 (left collision) or -15, as eq. 2
    prints it. With ``acted_turn`` the turn of the rule that acted at the collision, the reflex
    is that turn altered by 15 away from the obstacle ("the output proposed by the selected
    rule be altered by a fixed amount of 15"), clipped to the turn range.
    """
    if acted_turn is None:
        reflex = TURN_REFLEX if left_collision else -TURN_REFLEX
    else:
        shifted = acted_turn + (TURN_REFLEX if left_collision else -TURN_REFLEX)
        reflex = min(max_turn, max(-max_turn, shifted))
    return np.abs(turn - reflex)


def capture_direction_error(turn: np.ndarray, alpha: float) -> np.ndarray:
    """D(r) of eq. 3: distance of each rule's turn from the angle of the detecting sensor."""
    return np.abs(turn - alpha)


def slow_down_distance(rv: np.ndarray) -> np.ndarray:
    """Hamming distance of RV to the pattern that decodes as slowing down (all zeros).

    The paper's text says "all elements with value one" and names RD; with its
    own RV decoding the slow-down pattern is all zeros, and only RV has 5 bits
    (docs/CONFIG.md, "Contradictions and how we read them").
    """
    return rv.sum(axis=1).astype(np.float64)


def procreation_rate(consecutive_captures: int, table: tuple[int, ...]) -> int:
    """Table 1: rate in % after ``consecutive_captures`` captures in a row (0 means reset)."""
    if consecutive_captures <= 0:
        return table[0]
    return table[min(consecutive_captures, len(table)) - 1]


def offspring_count(rate_percent: int, population: int) -> int:
    return max(1, round(population * rate_percent / 100))


def speed_error(rv: np.ndarray, reward: str) -> np.ndarray | None:
    """The RV evaluation of a generation (``BrainConfig.collision_speed`` / ``capture_speed``):
    ``"slow"`` the Hamming distance to the slow-down pattern, ``"fast"`` to the pattern as
    printed (all ones, which decodes as speeding up), ``"none"`` no evaluation (None)."""
    if reward == "slow":
        return slow_down_distance(rv)
    if reward == "fast":
        return (rv.shape[1] - rv.sum(axis=1)).astype(np.float64)
    return None


def evolve(pop: RulePopulation, eo: np.ndarray, ea: np.ndarray, direction_error: np.ndarray,
           count: int, rng: np.random.Generator, replacement: str | None = None,
           speed: str = "slow") -> np.ndarray:
    """One collision or capture generation; returns the slots that were replaced.

    ``direction_error`` is T(r) (eq. 2) or D(r) (eq. 3) for every rule. The
    three parts are evaluated independently (paper 3.1.3.1): antecedents by
    similarity to the event's stimuli, RD by the direction error, RV by
    :func:`speed_error`; each is bred from its own roulette wheel, so no evaluation
    drowns another. ``replacement`` (default: the config's) says which rules the
    offspring replace; ``speed`` what the RV evaluation rewards.
    """
    config = pop.config
    replacement = replacement or config.replacement
    temperature = config.selection_temperature
    similarity = pop.similarity(eo, ea)  # eq. 1 with CR = CA = 1
    pairs = (count + 1) // 2
    antecedent_parents = roulette_pairs(rank_weights(similarity, temperature), pairs, rng)
    rd_parents = roulette_pairs(rank_weights(direction_error, temperature), pairs, rng)
    rv_error = speed_error(pop.rv, speed)
    # No speed evaluation: every rule is as likely a parent (ranks of equal errors would
    # favour the lower slots).
    rv_weights = np.ones(pop.size) if rv_error is None else rank_weights(rv_error, temperature)
    rv_parents = roulette_pairs(rv_weights, pairs, rng)

    antecedents = np.concatenate([pop.ro, pop.ra], axis=1)
    new_antecedents = one_point_crossover(antecedents, antecedent_parents, rng)[:count]
    new_antecedents = _mutate_integers(new_antecedents, pop, rng)
    new_rd = _mutate_bits(one_point_crossover(pop.rd, rd_parents, rng)[:count],
                          config.mutation_rate, rng)
    new_rv = _mutate_bits(one_point_crossover(pop.rv, rv_parents, rng)[:count],
                          config.mutation_rate, rng)
    order = rng.permutation(count)  # new consequents are paired with new antecedents at random

    slots = _offspring_slots(replacement, count, antecedent_parents, similarity,
                             direction_error, rv_error)
    n_ro = config.ro_genes
    pop.ro[slots] = new_antecedents[:, :n_ro]
    pop.ra[slots] = new_antecedents[:, n_ro:]
    pop.rd[slots] = new_rd[order]
    pop.rv[slots] = new_rv[order]
    pop.refresh(slots)
    return slots


def _offspring_slots(replacement: str, count: int, antecedent_parents: np.ndarray | None,
                     similarity: np.ndarray, direction_error: np.ndarray,
                     rv_error: np.ndarray | None) -> np.ndarray:
    """The slots a generation's ``count`` offspring take, by the ``replacement`` reading."""
    if replacement == "parents":
        assert antecedent_parents is not None
        return _parent_slots(antecedent_parents.reshape(-1)[:count], similarity)
    if replacement == "worst":
        return _worst_slots(count, similarity, direction_error,
                            np.zeros(len(similarity)) if rv_error is None else rv_error)
    return _replacement_slots(count, similarity)


def rewrite_randomly(pop: RulePopulation, eo: np.ndarray, ea: np.ndarray,
                     direction_error: np.ndarray, count: int, rng: np.random.Generator,
                     replacement: str | None = None, speed: str = "slow",
                     slots: str = "learner") -> np.ndarray:
    """The random-rewriting control of a collision or capture generation: the same event
    rewrites as many rules as :func:`evolve` would, with random content and no breeding, so
    no evaluation shapes what the new rules say (with "learner" slots, the evaluation still
    chooses which rules go). ``slots`` "learner": the rules :func:`evolve`
    would replace (its ``replacement`` reading, the parents drawn by its roulette when that
    reading needs them); "random": ``count`` rules drawn uniformly. Returns the slots."""
    if slots == "random":
        chosen = np.sort(rng.choice(pop.size, size=min(count, pop.size), replace=False))
    else:
        replacement = replacement or pop.config.replacement
        similarity = pop.similarity(eo, ea)
        parents = None
        if replacement == "parents":
            weights = rank_weights(similarity, pop.config.selection_temperature)
            parents = roulette_pairs(weights, (count + 1) // 2, rng)
        chosen = _offspring_slots(replacement, count, parents, similarity, direction_error,
                                  speed_error(pop.rv, speed))
    pop.randomise(chosen, rng)
    return chosen


def replace_monotonous(pop: RulePopulation, usage: np.ndarray, strength: np.ndarray,
                       count: int, rng: np.random.Generator,
                       negative_only: bool = False) -> np.ndarray:
    """Monotony (3.1.3.2.2): the rules that acted during the stretch are ranked, the worst
    replaced by random rules.

    A rule's evaluation is its strength over the stretch: the light it gained
    for the robot, summed over the steps it acted (``strength``). The paper's
    example of monotony is rules "moving the robot consistently away from the
    target"; those have the most negative strength. Ties go to the rule that
    acted more, then to the lower slot. At most ``count`` rules, and only rules
    that acted (``usage`` > 0), are replaced; with ``negative_only``, only those whose
    strength is below zero (the rules that took the robot away from the light).
    """
    acted = np.flatnonzero((usage > 0) & (strength < 0)) if negative_only \
        else np.flatnonzero(usage)
    order = acted[np.lexsort((-usage[acted], strength[acted]))]
    slots = np.sort(order[:count])
    pop.randomise(slots, rng)
    return slots


def replace_at_random(pop: RulePopulation, usage: np.ndarray, strength: np.ndarray,
                      count: int, rng: np.random.Generator, negative_only: bool = False,
                      ) -> np.ndarray:
    """Monotony's random-slots control: as many rules as :func:`replace_monotonous` would
    replace, drawn uniformly from the whole population, randomised."""
    acted = np.flatnonzero((usage > 0) & (strength < 0)) if negative_only \
        else np.flatnonzero(usage)
    n = min(count, len(acted))
    slots = np.sort(rng.choice(pop.size, size=n, replace=False)) if n else acted[:0]
    pop.randomise(slots, rng)
    return slots


def _replacement_slots(count: int, similarity: np.ndarray) -> np.ndarray:
    """The ``count`` rules least similar to the event's situation (ties: the higher slot).

    The paper's offspring "replace their corresponding parents"; taken literally,
    with parents chosen for their similarity, every generation swaps the rules
    near the situation for others just as near and the population never gains
    rules for situations it meets, so robots never learn to seek targets from
    afar (docs/CONFIG.md has the measurements). Replacing the rules least
    relevant to the situation lets the knowledge base grow where it is used.
    """
    return np.argsort(similarity, kind="stable")[::-1][:count].copy()


def _parent_slots(parents: np.ndarray, similarity: np.ndarray) -> np.ndarray:
    """The literal reading: each offspring replaces its antecedent parent. A parent drawn
    twice gives way to the most similar rule not yet replaced, so ``len(parents)`` distinct
    rules are replaced (the only reading before the others were added)."""
    taken: list[int] = []
    seen: set[int] = set()
    fallback = iter(np.argsort(similarity, kind="stable").tolist())
    for parent in parents.tolist():
        while parent in seen:
            parent = next(fallback)
        seen.add(parent)
        taken.append(parent)
    return np.array(taken, dtype=np.int64)


def _worst_slots(count: int, similarity: np.ndarray, direction_error: np.ndarray,
                 speed_error: np.ndarray) -> np.ndarray:
    """The ``count`` rules worst evaluated for this event: the highest sum of their ranks in
    the three evaluations (ties: the higher slot)."""
    n = len(similarity)
    total = np.zeros(n, dtype=np.float64)
    for errors in (similarity, direction_error, speed_error):
        ranks = np.empty(n, dtype=np.float64)
        ranks[np.argsort(errors, kind="stable")] = np.arange(n)
        total += ranks
    return np.argsort(total, kind="stable")[::-1][:count].copy()


def _mutate_integers(genes: np.ndarray, pop: RulePopulation,
                     rng: np.random.Generator) -> np.ndarray:
    config = pop.config
    upper = np.concatenate([np.full(config.ro_genes, pop.body.ir_max),
                            np.full(config.ra_genes, pop.body.light_max)]).astype(np.float64)
    mask = rng.random(genes.shape) < config.mutation_rate
    noise = rng.normal(0.0, 1.0, size=genes.shape) * (config.mutation_sigma * upper)
    mutated = np.where(mask, np.rint(genes + noise), genes)
    return np.clip(mutated, 0.0, upper)


def _mutate_bits(bits: np.ndarray, rate: float, rng: np.random.Generator) -> np.ndarray:
    flips = rng.random(bits.shape) < rate
    return np.where(flips, 1 - bits, bits).astype(np.int8)
