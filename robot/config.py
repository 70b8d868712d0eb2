"""Configuration of the autonomous navigation system (paper, section 3).

**paper** marks a number the paper fixes (with its section); **chosen** marks
one where the paper is silent (SPEC-NOTES and docs/CONFIG.md give the reason).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass


@dataclass(frozen=True)
class BrainConfig:
    # chosen: 100 rules, all random at the start (paper 3.1.1: "totally random values").
    population: int = 100
    # paper 3.1.1: RO has one integer per front proximity sensor, RA one per light sensor,
    # RD 9 bits (5 sign, 4 magnitude), RV 5 bits.
    ro_genes: int = 6
    ra_genes: int = 8
    rd_bits: int = 9
    rv_bits: int = 5
    # paper, Table 1: procreation rate (%) after 1, 2, ..., 8 and more than 8 consecutive captures.
    procreation_table: tuple[int, ...] = (10, 8, 7, 6, 5, 4, 3, 2, 1)
    # paper 3.1.3.2.1: 10 % on collision or monotony, never below 1 %.
    procreation_reset: int = 10
    # chosen: roulette weights exp(-rank / T) over the evaluation ranks (0 = linear ranking).
    selection_temperature: float = 5.0
    # chosen: per-gene mutation probability ("small probability rate").
    mutation_rate: float = 0.02
    # chosen: integer genes get Gaussian noise of this fraction of their range, then are clipped.
    mutation_sigma: float = 0.1
    # chosen: monotony after this many steps without a capture ("a long time").
    monotony_steps: int = 1500
    # chosen: monotony when abs(sum of the last `monotony_turn_window` turns) reaches the threshold.
    monotony_turn_window: int = 50
    monotony_turn_threshold: float = 360.0
    # paper 3.2: the robot retraces its last 10 movements after a collision, marking them.
    retrace_steps: int = 10
    # paper 3.2: the 10 points before a capture are marked attractive.
    capture_points: int = 10
    # paper, eq. 4: CR or CA = 1 + concentration / 10.
    pheromone_divisor: float = 10.0

    def __post_init__(self) -> None:
        if self.population < 2:
            raise ValueError("population must hold at least 2 rules")
        if not self.procreation_table or min(self.procreation_table) < 1:
            raise ValueError("procreation rates must be at least 1 %")
        if not 0.0 <= self.mutation_rate <= 1.0:
            raise ValueError("mutation_rate must lie in [0, 1]")

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class BodyInfo:
    """What the brain must know of its body; the world (or a hardware bridge) announces it.

    ``light_directions`` are the light sensors' directions in degrees, + to the
    left of the heading; the brain needs them for alpha in eq. 3.
    """

    ir_max: int = 1023
    light_max: int = 500
    light_directions: tuple[float, ...] = (90.0, 45.0, 10.0, -10.0, -45.0, -90.0, 180.0, 180.0)
    max_turn: float = 15.0
    max_retrace: int = 10

    @classmethod
    def from_wire(cls, d: dict) -> BodyInfo:
        return cls(ir_max=int(d["ir_max"]), light_max=int(d["light_max"]),
                   light_directions=tuple(float(a) for a in d["light_directions"]),
                   max_turn=float(d["max_turn"]), max_retrace=int(d["max_retrace"]))

    def to_dict(self) -> dict:
        return asdict(self)
