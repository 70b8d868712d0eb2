"""Configuration of the autonomous navigation system (paper, section 3).

**paper** marks a number the paper fixes (with its section); **chosen** marks
one where the paper is silent (docs/CONFIG.md gives the reason; docs/DESIGN.md how the
paper is read).
Each field's default is the value written beside it, which is the ``default`` profile's;
the comment above it says what it is and why.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from .world_config import BodyConfig

# The readings of the text that are named options (docs/CONFIG.md quotes each sentence).
REPLACEMENTS = ("least_similar", "parents", "worst")
SPEED_REWARDS = ("slow", "fast", "none")
_CHOICES: dict[str, tuple[str, ...]] = {
    "monotony_timer_reset": ("capture", "event"),
    "monotony_replace_scope": ("acted", "negative"),
    "replacement": REPLACEMENTS,
    "capture_replacement": ("", *REPLACEMENTS),
    "collision_replacement": ("", *REPLACEMENTS),
    "reflex": ("absolute", "relative"),
    "collision_speed": SPEED_REWARDS,
    "capture_speed": SPEED_REWARDS,
}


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
    # reading (paper 3.1.3.1.3): monotony is navigation "that do not produce collision or target
    # capture events". "capture": the timer restarts at captures and monotony only (our first
    # reading); "event": a collision restarts it too, as that sentence says.
    monotony_timer_reset: str = "capture"
    # chosen: monotony when abs(sum of the last `monotony_turn_window` turns) reaches the
    # threshold (paper 3.1.3: "the sum of direction adjustments of previous iterations exceeds a
    # predefined threshold"); a window of 0 turns this test off. The default profile turns it
    # off (calibrated on the pheromone-off arm, docs/EXPERIMENTS.md, reading 1); legacy and
    # literal use a window of 50 and 360 degrees.
    monotony_turn_window: int = 0
    monotony_turn_threshold: float = 360.0
    # reading (paper 3.1.3.2.2): "just those with worst evaluation are modified". Which rules:
    # "acted": the worst of the rules that acted in the stretch, up to the count below (in a
    # typical stretch only a couple acted, so all of them go); "negative": only those whose
    # strength (light gained while they acted) is negative. The default profile: "negative"
    # (calibrated, reading 2); legacy and literal: "acted".
    monotony_replace_scope: str = "negative"
    # chosen: at most this many rules replaced at a monotony event; 0 means the procreation
    # reset rate of the population (10 % of 100 = 10).
    monotony_replace_count: int = 0
    # reading (paper 3.1.3.2.1): offspring "replace their corresponding parents".
    # "least_similar": the rules least similar to the event (our first reading, docs/CONFIG.md);
    # "parents": each offspring replaces its antecedent parent (the literal reading);
    # "worst": the rules worst evaluated by the sum of their three ranks (antecedent
    # similarity, direction error, speed pattern). The default profile: "parents" (calibrated,
    # tied with others and preferred as the text's words); legacy: "least_similar".
    replacement: str = "parents"
    # reading: the same sentence read per event. "" takes `replacement`; a value
    # overrides it for capture (or collision) generations only. The Table 1 paragraph ("a
    # natural trend toward the predominance of rules associated with target capturing";
    # "rules associated with obstacle avoidance should not be discarded") presumes capture
    # offspring displace other rules, which "parents" never does. The default profile:
    # capture "least_similar", collision "" (parents; the second search, docs/EXPERIMENTS.md).
    capture_replacement: str = "least_similar"
    collision_replacement: str = ""
    # reading (paper 3.1.3.1.1, eq. 2): "the output proposed by the selected rule be altered by a
    # fixed amount of 15". "absolute": T(r) = |RD(r) -/+ 15| as eq. 2 prints it; "relative":
    # the reflex turn is the turn of the rule that acted at the collision, +/- 15, clipped to the
    # turn range, and T(r) is each rule's distance from it.
    reflex: str = "absolute"
    # reading (paper 3.1.3.1.1 and 3.1.3.1.2): what the speed (RV) evaluation rewards after a
    # collision and after a capture. "slow": the Hamming distance to the pattern that decodes
    # as slowing down (00000: our reading of "a pattern vector that represents speed
    # reduction"); "fast": to the pattern as printed, "all elements with value one", which
    # decodes as speeding up; "none": no speed evaluation, RV parents drawn uniformly. The
    # default "none" was chosen on the pheromone-off arm by the speed-and-arena stage
    # (docs/research/speed-arena-stage.md): with "slow" the robots crawl at the minimum speed
    # and rewriting rules at random captures more than learning does; the second-search
    # profile keeps "slow".
    collision_speed: str = "none"
    capture_speed: str = "none"
    # reading (paper 3.1.2, eq. 1): "MaxO and MaxA mean suitable values for normalization".
    # chosen: MaxO = ir_max * sqrt(6) * max_o_scale and MaxA = light_max * sqrt(8) *
    # max_a_scale; at 1 and 1 each term of S(r) lies in [0, 1]. A larger max_o_scale weighs
    # the obstacle term less against the light term.
    max_o_scale: float = 1.0
    max_a_scale: float = 1.0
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
        for name, allowed in _CHOICES.items():
            if getattr(self, name) not in allowed:
                raise ValueError(f"{name} must be one of {', '.join(allowed)}, "
                                 f"got {getattr(self, name)!r}")
        if self.monotony_turn_window < 0 or self.monotony_replace_count < 0:
            raise ValueError("monotony_turn_window and monotony_replace_count must be >= 0")
        if self.monotony_steps < 1:
            raise ValueError("monotony_steps must be at least 1")
        if not (self.max_o_scale > 0 and self.max_a_scale > 0):
            raise ValueError("max_o_scale and max_a_scale must be > 0")

    def replacement_for(self, event: str) -> str:
        """The replacement reading of a ``"capture"`` or ``"collision"`` generation."""
        own = self.capture_replacement if event == "capture" else self.collision_replacement
        return own or self.replacement

    def to_dict(self) -> dict:
        return asdict(self)


# The default body, as a world announces it (BodyConfig.announce).
_BODY = BodyConfig()


@dataclass(frozen=True)
class BodyInfo:
    """What the brain must know of its body; the world (or a hardware bridge) announces it.
    Its defaults are the default body's.

    ``light_directions`` are the light sensors' directions in degrees, + to the
    left of the heading; the brain needs them for alpha in eq. 3.
    """

    ir_max: int = _BODY.ir_max
    light_max: int = _BODY.light_max
    light_directions: tuple[float, ...] = _BODY.sensor_directions
    max_turn: float = _BODY.max_turn
    max_retrace: int = _BODY.max_retrace

    @classmethod
    def from_wire(cls, d: dict) -> BodyInfo:
        return cls(ir_max=int(d["ir_max"]), light_max=int(d["light_max"]),
                   light_directions=tuple(float(a) for a in d["light_directions"]),
                   max_turn=float(d["max_turn"]), max_retrace=int(d["max_retrace"]))

    def to_dict(self) -> dict:
        return asdict(self)
