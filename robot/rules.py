"""The rule population of section 3.1.1 and the competition of section 3.1.2.

A rule is a chromosome of four vectors: RO (obstacle antecedent, one integer per
front proximity sensor), RA (target antecedent, one integer per light sensor),
RD (direction consequent, 9 bits) and RV (speed consequent, 5 bits). The whole
population is held as four numpy arrays so that matching is one vectorised
expression over all rules.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from antnav.base.settings.brain_config import BodyInfo, BrainConfig

SIGN_BITS = 5  # paper 3.1.1: the five most significant bits of RD vote the sign
_MAGNITUDE_WEIGHTS = np.array([8, 4, 2, 1], dtype=np.int64)


def decode_direction(rd: np.ndarray) -> np.ndarray:
    """Degrees of turn encoded by RD bit rows (paper 3.1.1), + clockwise.

    The sign is negative when most of the five sign bits are zero; the last four
    bits are the magnitude 0..15. Figure 3's ``110000011`` decodes to -3.
    """
    rd = np.asarray(rd)
    ones = rd[..., :SIGN_BITS].sum(axis=-1)
    sign = np.where(ones > SIGN_BITS // 2, 1, -1)
    magnitude = rd[..., SIGN_BITS:].astype(np.int64) @ _MAGNITUDE_WEIGHTS
    return (sign * magnitude).astype(np.float64)


def decode_speed(rv: np.ndarray) -> np.ndarray:
    """+1 (speed up one step) where most RV bits are one, else -1 (slow down). ``00111`` is +1."""
    rv = np.asarray(rv)
    return np.where(rv.sum(axis=-1) * 2 > rv.shape[-1], 1, -1)


class RulePopulation:
    """The knowledge base of one robot: ``size`` rules as parallel arrays."""

    def __init__(self, config: BrainConfig, body: BodyInfo, rng: np.random.Generator) -> None:
        self.config = config
        self.body = body
        self.size = config.population
        self.ro = np.zeros((self.size, config.ro_genes), dtype=np.float64)
        self.ra = np.zeros((self.size, config.ra_genes), dtype=np.float64)
        self.rd = np.zeros((self.size, config.rd_bits), dtype=np.int8)
        self.rv = np.zeros((self.size, config.rv_bits), dtype=np.int8)
        # Normalisers of eq. 1: at scale 1 each term lies in [0, 1] (docs/CONFIG.md, MaxO).
        self.max_o = body.ir_max * np.sqrt(config.ro_genes) * config.max_o_scale
        self.max_a = body.light_max * np.sqrt(config.ra_genes) * config.max_a_scale
        self._halves = np.zeros((config.ro_genes + config.ra_genes, 2))
        self._halves[:config.ro_genes, 0] = 1.0
        self._halves[config.ro_genes:, 1] = 1.0
        # The joint antecedents (ro, ra) the competition reads, made by refresh(): a view of
        # a JointCompetition's buffer once one binds this population.
        self._antecedents: np.ndarray
        self._bound = False
        self.randomise(np.arange(self.size), rng)

    # -- construction -------------------------------------------------------

    def randomise(self, slots: np.ndarray, rng: np.random.Generator) -> None:
        """Replace the rules in ``slots`` by totally random ones (paper 3.1.1, 3.1.3.2.2)."""
        n = len(slots)
        if n == 0:
            return
        self.ro[slots] = rng.integers(0, self.body.ir_max + 1, size=(n, self.config.ro_genes))
        self.ra[slots] = rng.integers(0, self.body.light_max + 1, size=(n, self.config.ra_genes))
        self.rd[slots] = rng.integers(0, 2, size=(n, self.config.rd_bits))
        self.rv[slots] = rng.integers(0, 2, size=(n, self.config.rv_bits))
        self.refresh(slots)

    def refresh(self, slots: np.ndarray | None = None) -> None:
        """Recompute what is derived from the genes (decoded consequents, the joint antecedent
        matrix the competition uses) after genes changed."""
        if slots is None or not hasattr(self, "turn"):
            self.turn = decode_direction(self.rd)
            self.speed = decode_speed(self.rv)
            joint = np.concatenate([self.ro, self.ra], axis=1)
            if self._bound:  # written into the shared buffer it is bound to
                self._antecedents[:] = joint
            else:
                self._antecedents = joint
        else:
            self.turn[slots] = decode_direction(self.rd[slots])
            self.speed[slots] = decode_speed(self.rv[slots])
            self._antecedents[slots] = np.concatenate([self.ro[slots], self.ra[slots]], axis=1)

    def set_rule(self, slot: int, ro, ra, rd, rv) -> None:
        self.ro[slot], self.ra[slot], self.rd[slot], self.rv[slot] = ro, ra, rd, rv
        self.refresh(np.array([slot]))

    def set_rules(self, ro: np.ndarray, ra: np.ndarray, rd: np.ndarray, rv: np.ndarray) -> None:
        """Every rule at once, from gene arrays of this population's shapes (a rule base kept
        from a run, say, to drive a frozen robot or put it through trials)."""
        genes = {"ro": ro, "ra": ra, "rd": rd, "rv": rv}
        for name, value in genes.items():
            shape = np.shape(value)
            if shape != getattr(self, name).shape:
                raise ValueError(f"{name} of shape {shape} for a population of "
                                 f"{getattr(self, name).shape}")
        # Written in place: a population bound to a joint competition keeps its buffers.
        self.ro[:], self.ra[:], self.rd[:], self.rv[:] = ro, ra, rd, rv
        self.refresh()

    # -- competition --------------------------------------------------------

    def similarity(self, eo: np.ndarray, ea: np.ndarray, cr: float = 1.0,
                   ca: float = 1.0) -> np.ndarray:
        """S(r) of eq. 1 for every rule: lower is a better match."""
        return self.joint_similarity(np.concatenate((eo, ea)), cr, ca)

    def joint_similarity(self, reading: np.ndarray, cr: float = 1.0,
                         ca: float = 1.0) -> np.ndarray:
        """:meth:`similarity` with the obstacle and light readings as one vector (eo, ea)."""
        d = self._antecedents - reading
        d *= d
        # Both squared norms in one product with a 0/1 matrix. Genes and readings are
        # integers, so every sum is exact and the result does not depend on summation order.
        norms = np.sqrt(d @ self._halves)
        s = norms[:, 0] * (cr / self.max_o)
        s += norms[:, 1] * (ca / self.max_a)
        return s

    def winner(self, eo: np.ndarray, ea: np.ndarray, cr: float = 1.0, ca: float = 1.0) -> int:
        """Winner-takes-all (paper 3.1.2): the best match; ties go to the lowest index."""
        return int(np.argmin(self.similarity(eo, ea, cr, ca)))

    def joint_winner(self, reading: np.ndarray, cr: float = 1.0, ca: float = 1.0) -> int:
        """:meth:`winner` with the readings as one vector (eo, ea)."""
        return int(self.joint_similarity(reading, cr, ca).argmin())

    def winners(self, readings: np.ndarray, cr: float = 1.0, ca: float = 1.0,
                chunk: int = 4096) -> np.ndarray:
        """:meth:`joint_winner` of each row of ``readings`` (N, ro + ra genes), at once: (N,)
        slots. ``ca = 0`` gives the winners of the obstacle term of eq. 1 alone, ``cr = 0``
        those of the light term alone. ``chunk`` rows at a time bound the memory."""
        rows = np.asarray(readings, dtype=np.float64).reshape(-1, self._antecedents.shape[1])
        out = np.zeros(len(rows), dtype=np.int64)
        for a in range(0, len(rows), chunk):
            d = self._antecedents[None, :, :] - rows[a:a + chunk, None, :]
            d *= d
            # As joint_similarity, row by row: exact integer sums, the same weights.
            norms = np.sqrt(d @ self._halves)
            s = norms[..., 0] * (cr / self.max_o)
            s += norms[..., 1] * (ca / self.max_a)
            out[a:a + chunk] = s.argmin(axis=1)
        return out

    # -- persistence --------------------------------------------------------

    def state(self) -> dict:
        return {"ro": self.ro.astype(np.int64).tolist(), "ra": self.ra.astype(np.int64).tolist(),
                "rd": self.rd.tolist(), "rv": self.rv.tolist()}

    def __getstate__(self) -> dict:
        # Copied and pickled without what refresh() derives: the joint antecedents may be a
        # view of a JointCompetition's buffer, and a copy of a view is an array of its own,
        # which the copied competition would never see again (it rebinds its copies itself).
        state = self.__dict__.copy()
        for derived in ("_antecedents", "_bound", "turn", "speed"):
            state.pop(derived, None)
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._bound = False
        self.refresh()

    def load_state(self, state: dict) -> None:
        ro = np.asarray(state["ro"], dtype=np.float64)
        ra = np.asarray(state["ra"], dtype=np.float64)
        rd, rv = np.asarray(state["rd"], dtype=np.int8), np.asarray(state["rv"], dtype=np.int8)
        if ro.shape != self.ro.shape or ra.shape != self.ra.shape \
                or rd.shape != self.rd.shape or rv.shape != self.rv.shape:
            raise ValueError("rule state does not match this population's shape")
        self.ro, self.ra, self.rd, self.rv = ro, ra, rd, rv
        self.refresh()


class JointCompetition:
    """The competitions of many same-shaped populations in one compiled call: their joint
    antecedents live in one (populations, rules, genes) buffer, which each population keeps
    up to date as its rules evolve (its ``_antecedents`` becomes a view of its row). The
    winners are each population's :meth:`RulePopulation.joint_winner`, bit for bit."""

    def __init__(self, populations: list[RulePopulation]) -> None:
        self.populations = populations
        self._bind()

    def _bind(self) -> None:
        """Stack the populations' joint antecedents into one buffer and make each population's
        ``_antecedents`` a view of its row."""
        populations = self.populations
        shapes = {p._antecedents.shape for p in populations}
        self.joint = len(shapes) == 1 and len({p.config.ro_genes for p in populations}) == 1
        if self.joint and populations:
            self._stack = np.stack([p._antecedents for p in populations])
            for i, p in enumerate(populations):
                p._antecedents = self._stack[i]
                p._bound = True
            self._genes = populations[0].config.ro_genes
            self._max_o = np.array([p.max_o for p in populations])
            self._max_a = np.array([p.max_a for p in populations])

    def __getstate__(self) -> dict:
        # The populations alone: copy.deepcopy and pickle copy the buffer and the views into
        # it as separate arrays, so a copied competition would read rules its populations no
        # longer write (each copy then evolves its rules unseen: another run). The copy binds
        # its own populations again (__setstate__), from their rules.
        return {"populations": self.populations}

    def __setstate__(self, state: dict) -> None:
        self.populations = state["populations"]
        self._bind()

    def winners(self, readings: Sequence, cr: Sequence[float], ca: Sequence[float],
                ) -> list[int]:
        """Row i of ``readings`` (eo, ea) and ``cr[i]``, ``ca[i]`` (eq. 4) are population i's."""
        if not self.joint:
            return joint_winners(self.populations, readings, cr, ca)
        from .compiled import winners

        rows = np.asarray(readings, dtype=np.float64)
        # The same weights as RulePopulation.joint_similarity: CR / MaxO, CA / MaxA.
        w_o = np.asarray(cr, dtype=np.float64) / self._max_o
        w_a = np.asarray(ca, dtype=np.float64) / self._max_a
        return winners(self._stack, rows, self._genes, w_o, w_a).tolist()

    def winners_of_readings(self, ir: np.ndarray, light: np.ndarray, cr: Sequence[float],
                            ca: Sequence[float]) -> list[int]:
        """:meth:`winners` with population i's readings as row i of the world's sensor arrays
        (int, (populations, sensors)): the first ``ro_genes`` of ``ir`` and the first
        ``ra_genes`` of ``light`` (:meth:`robot.brain.Brain.competition_inputs`'s reading),
        with no list in between."""
        if not self.joint:
            return [p.joint_winner(np.concatenate((ir[i, :p.config.ro_genes],
                                                   light[i, :p.config.ra_genes])).astype(float),
                                   c, a)
                    for i, (p, c, a) in enumerate(zip(self.populations, cr, ca))]
        from .compiled import winners_of_readings

        return winners_of_readings(self._stack, ir, light, self._genes,
                                   np.asarray(cr, dtype=np.float64),
                                   np.asarray(ca, dtype=np.float64),
                                   self._max_o, self._max_a).tolist()


def joint_winners(populations: list[RulePopulation], readings: Sequence, cr: Sequence[float],
                  ca: Sequence[float]) -> list[int]:
    """:meth:`RulePopulation.joint_winner` of many same-shaped populations: row i of
    ``readings`` (an array or lists), ``cr`` and ``ca`` belong to ``populations[i]``. Bit for
    bit the same winners, from a compiled loop (robot/compiled.py, imported here so that
    robot processes, which never call this, never load numba)."""
    from .compiled import winner

    rows = np.asarray(readings, dtype=np.float64)
    return [winner(p._antecedents, row, p.config.ro_genes, c / p.max_o, a / p.max_a)
            for p, row, c, a in zip(populations, rows, cr, ca)]
