"""The autonomous navigation system of one robot: competition, evolution, pheromone trails.

The brain sees only :class:`~antnav.base.protocol.Sense` messages and pheromone
readings, and emits only :class:`~antnav.base.protocol.Act` commands and
:class:`~antnav.base.protocol.Deposit` batches. It knows nothing of the world or the
store, so the same brain drives a simulated body or a bridge to real hardware.

One tick is two calls: :meth:`Brain.observe` (events, evolution, monotony,
deposits) and :meth:`Brain.decide` (the winning rule, given the pheromone
under the robot). Everything random comes from the robot's own generator,
seeded from the run seed and the robot id, so a run is reproducible.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import asdict, dataclass
from typing import Literal

import numpy as np

from antnav.base.protocol import (
    ATTRACTIVE,
    CAPTURE,
    COLLISION,
    MONOTONY,
    REPULSIVE,
    Act,
    BrainEvent,
    Deposit,
    DepositKind,
    Event,
    MonotonyCause,
    PheromoneReading,
    Sense,
    SenseReading,
)
from antnav.base.settings.brain_config import BodyInfo, BrainConfig

from . import evolution
from .rules import RulePopulation

FRONT_LEFT, FRONT_RIGHT = slice(0, 3), slice(3, 6)

#: How a brain's rules change on its events. "learn": the paper's evaluation and reproduction
#: (section 3.1.3). "frozen": never (the random rules a robot starts with). The two controls
#: that tell learning from rewriting: on each of its own collisions, captures and monotony
#: events a control rewrites as many rules as the learner would on such an event, with random
#: content and no breeding: "random", the very rules the learner would replace (so monotony,
#: whose own operator already writes random rules, keeps its choice of the worst rules that
#: acted: one selection step remains); "random-slots", rules drawn uniformly, none remains.
Learning = Literal["learn", "frozen", "random", "random-slots"]
LEARNING_MODES: tuple[Learning, ...] = ("learn", "frozen", "random", "random-slots")

#: One part of the pheromone mechanism switched off, to measure what carries its effect (not a
#: reading of the paper): "repulsive-deposits" (no retrace marking after a collision),
#: "attractive-deposits" (no marking before a capture nor along an intact trail), "cr" (a
#: repulsive cell leaves CR at 1), "ca" (an attractive cell leaves CA at 1). "" is the whole
#: mechanism.
Ablation = Literal["", "repulsive-deposits", "attractive-deposits", "cr", "ca"]
ABLATIONS: tuple[Ablation, ...] = ("", "repulsive-deposits", "attractive-deposits", "cr", "ca")


def learning_mode(value: object, name: str = "learning") -> Learning:
    """A learning mode from what a caller gives: True ("learn"), False ("frozen"), or one of
    :data:`LEARNING_MODES` by name (a NumPy bool counts as a bool)."""
    if isinstance(value, bool | np.bool_):
        return "learn" if value else "frozen"
    if isinstance(value, str):
        for mode in LEARNING_MODES:
            if value == mode:
                return mode
        raise ValueError(f"{name} must be True, False or one of "
                         f"{', '.join(repr(m) for m in LEARNING_MODES)}, got {value!r}")
    raise TypeError(f"{name} must be True, False or one of "
                    f"{', '.join(repr(m) for m in LEARNING_MODES)}, "
                    f"got {value!r} ({type(value).__name__})")


@dataclass
class BrainStats:
    """What the brain itself counts (the world keeps the ground truth of events)."""

    collisions: int = 0
    captures: int = 0
    monotony: int = 0
    monotony_timeout: int = 0  # monotony by cause: no capture for monotony_steps ...
    monotony_circling: int = 0  # ... or the turn sum over the window reached the threshold
    intact_trails: int = 0
    trail_length_sum: float = 0.0
    deposits: int = 0
    evolutions: int = 0

    def to_dict(self) -> dict:
        return asdict(self)


def ablation(value: object, name: str = "ablate") -> Ablation:
    """One of :data:`ABLATIONS` by name (None and "" are the whole mechanism)."""
    if value is None:
        return ""
    if not isinstance(value, str):
        raise TypeError(f"{name} must be one of {', '.join(repr(a) for a in ABLATIONS)}, "
                        f"got {value!r} ({type(value).__name__})")
    for part in ABLATIONS:
        if value == part:
            return part
    raise ValueError(f"{name} must be one of {', '.join(repr(a) for a in ABLATIONS)}, "
                     f"got {value!r}")


def pheromone_factors(reading: PheromoneReading | SenseReading | None,
                      divisor: float) -> tuple[float, float]:
    """CR and CA of eq. 4 from the pheromone under the robot."""
    if reading is None:
        return 1.0, 1.0
    return concentration_factors(reading.kind, reading.concentration, divisor)


def concentration_factors(kind: str, concentration: int, divisor: float) -> tuple[float, float]:
    """:func:`pheromone_factors` of a reading given as its kind and concentration."""
    if concentration == 0:
        return 1.0, 1.0
    boost = 1.0 + concentration / divisor
    if kind == REPULSIVE:
        return boost, 1.0
    if kind == ATTRACTIVE:
        return 1.0, boost
    return 1.0, 1.0


def robot_rng(seed: int, robot: int) -> np.random.Generator:
    """The robot's own generator: independent streams for every (seed, robot id)."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(robot)]))


class Brain:
    def __init__(self, robot: int, seed: int, config: BrainConfig = BrainConfig(),
                 body: BodyInfo = BodyInfo(), pheromone: bool = True,
                 learning: bool | Learning = True, ablate: Ablation = "") -> None:
        """``learning`` (:data:`Learning`; True is "learn", False "frozen"): how the rules
        change on events. Events are counted and acted on in every mode (the retrace after
        a collision, trails, monotony's timer). Frozen, no evolution rewrites a rule: a
        controller driven in a world (the learning test's rule bases in an arena of their own,
        antnav.experiments.probes.world_trials), or a run's robots without learning
        (``antnav.Swarm(learning=False)``). "random" and "random-slots" rewrite on the same
        events with random content: the controls of tools/frozen_control.py."""
        self.robot = robot
        self.learning: Learning = learning_mode(learning)
        #: The part of the pheromone mechanism switched off (:data:`ABLATIONS`; "" none).
        self.ablate: Ablation = ablation(ablate)
        self.config = config
        self.body = body
        self.pheromone = pheromone
        self.rng = robot_rng(seed, robot)
        self.rules = RulePopulation(config, body, self.rng)
        self.stats = BrainStats()
        self.consecutive_captures = 0
        # Capture angle alpha of eq. 3 in the turn convention (+ clockwise) per light sensor.
        self._alpha = np.array([-a for a in body.light_directions], dtype=np.float64)
        # Per rule, over the current stretch: how often it acted, and its strength, the light
        # gained on the steps after it acted (the monotony evaluation).
        # (Python lists: one element updated per tick is cheaper than through numpy, and the
        # sums are the same IEEE doubles; monotony, which ranks them, takes them as arrays.)
        self._usage = [0] * config.population
        self._strength = [0.0] * config.population
        self._last_winner = -1
        self._last_turn = 0.0  # the turn of the rule that acted last (eq. 2, relative reflex)
        self._last_light = 0.0
        self._turns: deque[float] = deque(maxlen=config.monotony_turn_window)
        self._turn_sum = 0.0
        self._steps_since_capture = 0
        self._recent: deque[tuple[float, float]] = deque(maxlen=config.retrace_steps)
        self._trajectory: list[tuple[float, float]] = []
        self._trail_open = False  # a capture happened and nothing has broken the trajectory since
        self._seq = 0
        self._tick = -1
        self._sense: Sense | None = None
        self._pending_events: list[BrainEvent] = []
        self._cause: Literal["", MonotonyCause] = ""
        self._retrace = 0

    # -- one tick -----------------------------------------------------------

    def observe(self, sense: Sense) -> list[Deposit]:
        """Take in the tick's readings and events; return the deposit batches to send."""
        self._tick = sense.tick
        self._sense = sense
        self._pending_events = []
        self._cause = ""
        self._retrace = 0
        deposits: list[Deposit] = []
        light = float(sum(sense.light))
        if self._last_winner >= 0 and not sense.events:
            # Credit the rule that moved us here (a capture or collision changes the light
            # for reasons of its own, so those steps earn nothing).
            self._strength[self._last_winner] += light - self._last_light
        self._last_light = light
        self._last_winner = -1
        point = (sense.x, sense.y)
        self._recent.append(point)
        self._trajectory.append(point)
        self._steps_since_capture += 1

        for event in sense.events:
            if event.kind == COLLISION:
                deposits += self._on_collision(event)
            elif event.kind == CAPTURE:
                deposits += self._on_capture(event)
            # A robot-robot contact triggers nothing (paper 3.1.3).

        cause = self._monotony_cause()
        if cause:
            self._on_monotony(cause)
        return deposits

    def decide(self, reading: PheromoneReading | SenseReading | None = None) -> Act:
        """The winner's consequents as the actuator command of this tick (paper 3.1.2)."""
        inputs, cr, ca = self.competition_inputs(reading)
        return self.act_on(self.rules.joint_winner(np.array(inputs, dtype=np.float64), cr, ca))

    def competition_inputs(self, reading: PheromoneReading | SenseReading | None = None,
                           ) -> tuple[list[float], float, float]:
        """What this tick's competition needs: the readings (eo, ea) and CR, CA of eq. 4.
        :meth:`decide` is ``act_on(winner of these)``; the split lets a caller holding many
        brains find all winners at once (:func:`robot.rules.joint_winners`)."""
        sense = self._sense
        if sense is None:
            raise RuntimeError("decide() before observe()")
        cr, ca = self.pheromone_factors(reading)
        return [*sense.ir[:self.config.ro_genes], *sense.light[:self.config.ra_genes]], cr, ca

    def pheromone_factors(self, reading: PheromoneReading | SenseReading | None
                          ) -> tuple[float, float]:
        """CR and CA of eq. 4 for this tick's competition (1, 1 without pheromone)."""
        factors = pheromone_factors(reading if self.pheromone else None,
                                    self.config.pheromone_divisor)
        return self._ablated(factors) if self.ablate else factors

    def concentration_factors(self, kind: str, concentration: int) -> tuple[float, float]:
        """:meth:`pheromone_factors` of a reading given as its kind and concentration."""
        if not self.pheromone:
            return 1.0, 1.0
        factors = concentration_factors(kind, concentration, self.config.pheromone_divisor)
        return self._ablated(factors) if self.ablate else factors

    def _ablated(self, factors: tuple[float, float]) -> tuple[float, float]:
        """CR and CA with the ablated term (if any) left at 1."""
        if self.ablate == "cr":
            return 1.0, factors[1]
        if self.ablate == "ca":
            return factors[0], 1.0
        return factors

    def act_on(self, winner: int) -> Act:
        """The command of rule ``winner``, the winner of :meth:`competition_inputs`."""
        sense = self._sense
        if sense is None:
            raise RuntimeError("act_on() before observe()")
        rules = self.rules
        turn = rules.turn.item(winner)  # Python scalars straight from the arrays, as float()/int()
        self._usage[winner] += 1
        self._last_winner = winner
        self._last_turn = turn
        turns = self._turns
        if turns.maxlen:
            if len(turns) == turns.maxlen:
                self._turn_sum -= turns[0]
            turns.append(turn)
            self._turn_sum += turn
        return Act(tick=sense.tick, robot=self.robot, turn=turn,
                   speed_step=rules.speed.item(winner), retrace=self._retrace,
                   events=self._pending_events, cause=self._cause)

    @property
    def last_winner(self) -> int:
        """The rule that acted this tick (after :meth:`decide`; -1 before it): for probes that
        follow which rules act where."""
        return self._last_winner

    # -- events -------------------------------------------------------------

    def _on_collision(self, event: Event) -> list[Deposit]:
        self.stats.collisions += 1
        ir = np.asarray(event.ir, dtype=np.float64)
        left = ir[FRONT_LEFT].sum() > ir[FRONT_RIGHT].sum()  # "left collision": docs/CONFIG.md
        acted = self._last_turn if self.config.reflex == "relative" else None
        error = evolution.collision_direction_error(self.rules.turn, left, acted,
                                                    self.body.max_turn)
        self._evolve(event, error, self.config.procreation_reset, "collision",
                     self.config.collision_speed)
        self.consecutive_captures = 0
        if self.config.monotony_timer_reset == "event":
            self._steps_since_capture = 0  # a collision is an event: not monotony (3.1.3.1.3)
        # Retrace the last movements backwards, marking each point repulsive (paper 3.2).
        path = list(reversed(self._recent))[: self.body.max_retrace]
        self._retrace = min(self.config.retrace_steps, self.body.max_retrace, len(path))
        deposits = self._deposit(REPULSIVE, path)
        self._break_trajectory()
        return deposits

    def _on_capture(self, event: Event) -> list[Deposit]:
        self.stats.captures += 1
        self.consecutive_captures += 1
        light = np.asarray(event.light)
        alpha = float(self._alpha[int(np.argmax(light))])  # the sensor that detected the capture
        rate = evolution.procreation_rate(self.consecutive_captures,
                                          self.config.procreation_table)
        self._evolve(event, evolution.capture_direction_error(self.rules.turn, alpha), rate,
                     "capture", self.config.capture_speed)
        deposits = self._deposit(ATTRACTIVE, list(self._recent)[-self.config.capture_points:])
        if self._trail_open:
            # An intact trajectory: two captures with no collision or monotony between.
            length = _path_length(self._trajectory)
            self.stats.intact_trails += 1
            self.stats.trail_length_sum += length
            deposits += self._deposit(ATTRACTIVE, self._trajectory)
        self._trajectory = [(self._sense.x, self._sense.y)] if self._sense else []
        self._trail_open = True
        self._steps_since_capture = 0
        self._reset_stretch()
        return deposits

    def _monotony_cause(self) -> Literal["", MonotonyCause]:
        """Why this tick is monotonous: "timeout" (tested first), "circling", or "" (it is not)."""
        if self._steps_since_capture >= self.config.monotony_steps:
            return "timeout"
        turns = self._turns
        if turns.maxlen and len(turns) == turns.maxlen \
                and abs(self._turn_sum) >= self.config.monotony_turn_threshold:
            return "circling"
        return ""

    def _on_monotony(self, cause: MonotonyCause) -> None:
        config = self.config
        self.stats.monotony += 1
        if cause == "timeout":
            self.stats.monotony_timeout += 1
        else:
            self.stats.monotony_circling += 1
        self.consecutive_captures = 0
        count = config.monotony_replace_count \
            or evolution.offspring_count(config.procreation_reset, config.population)
        if self.learning != "frozen":
            self.stats.evolutions += 1
            # Monotony's own operator already writes random rules, into the worst of those
            # that acted: "random" keeps it; "random-slots" draws the slots uniformly.
            replace = evolution.replace_at_random if self.learning == "random-slots" \
                else evolution.replace_monotonous
            replace(self.rules, np.array(self._usage, dtype=np.int64),
                    np.array(self._strength, dtype=np.float64), count, self.rng,
                    negative_only=config.monotony_replace_scope == "negative")
        self._pending_events.append(MONOTONY)
        self._cause = cause
        self._steps_since_capture = 0
        self._break_trajectory()

    def _evolve(self, event: Event, direction_error: np.ndarray, rate: int, kind: str,
                speed: str) -> None:
        eo = np.asarray(event.ir[:self.config.ro_genes], dtype=np.float64)
        ea = np.asarray(event.light[:self.config.ra_genes], dtype=np.float64)
        count = evolution.offspring_count(rate, self.config.population)
        replacement = self.config.replacement_for(kind)
        if self.learning == "learn":
            evolution.evolve(self.rules, eo, ea, direction_error, count, self.rng,
                             replacement=replacement, speed=speed)
        elif self.learning != "frozen":
            evolution.rewrite_randomly(self.rules, eo, ea, direction_error, count, self.rng,
                                       replacement=replacement, speed=speed,
                                       slots="random" if self.learning == "random-slots"
                                       else "learner")
        if self.learning != "frozen":
            self.stats.evolutions += 1
        self._reset_stretch()

    def _reset_stretch(self) -> None:
        """A new stretch starts at every evolution event: usage and turns count from here."""
        self._usage = [0] * self.config.population
        self._strength = [0.0] * self.config.population
        self._last_winner = -1
        self._turns.clear()
        self._turn_sum = 0.0

    def _break_trajectory(self) -> None:
        self._trail_open = False
        self._trajectory = []
        self._recent.clear()
        self._reset_stretch()

    def _deposit(self, kind: DepositKind, points: list[tuple[float, float]]) -> list[Deposit]:
        """One marking action as a batch; none when pheromone is off or there is nothing to mark."""
        if not self.pheromone or not points or self.ablate == f"{kind}-deposits":
            return []
        batch = Deposit(tick=self._tick, robot=self.robot, seq=self._seq, kind=kind,
                        points=list(points))
        self._seq += 1
        self.stats.deposits += 1
        return [batch]

    def skip_deposit_numbers(self, first: int) -> None:
        """Number the next deposit batch at least ``first`` (deposit seqs only ever grow)."""
        self._seq = max(self._seq, int(first))

    # -- persistence (rule base and counters, for robots that come back) ---

    def state(self) -> dict:
        """Everything a brain carries from one tick to the next, between two ticks: a brain
        restored from it decides every later tick as this one would (robot/persistence.py's
        replay relies on it; tests/test_brain.py checks it). ``between_ticks`` is the part
        of it the first checkpoints did not have (a brain restored without it keeps its rule
        base and counters, and starts a new stretch)."""
        return {"rules": self.rules.state(), "stats": self.stats.to_dict(),
                "consecutive_captures": self.consecutive_captures, "seq": self._seq,
                "rng": self.rng.bit_generator.state,
                "between_ticks": {
                    "usage": [int(u) for u in self._usage],
                    "strength": [float(v) for v in self._strength],
                    "last_winner": int(self._last_winner), "last_turn": float(self._last_turn),
                    "last_light": float(self._last_light),
                    "turns": [float(t) for t in self._turns], "turn_sum": float(self._turn_sum),
                    "steps_since_capture": int(self._steps_since_capture),
                    "recent": [[float(x), float(y)] for x, y in self._recent],
                    "trajectory": [[float(x), float(y)] for x, y in self._trajectory],
                    "trail_open": bool(self._trail_open)}}

    def load_state(self, state: dict) -> None:
        self.rules.load_state(state["rules"])
        self.stats = BrainStats(**state["stats"])  # counters added later default to 0
        self.consecutive_captures = int(state["consecutive_captures"])
        self._seq = int(state["seq"])
        self.rng.bit_generator.state = state["rng"]
        between = state.get("between_ticks")
        if between is not None:
            self._load_between_ticks(between)

    def _load_between_ticks(self, b: dict) -> None:
        n = self.config.population
        usage = [int(u) for u in b["usage"]]
        strength = [float(v) for v in b["strength"]]
        if len(usage) != n or len(strength) != n:
            raise ValueError(f"usage and strength must hold {n} rules")
        last_winner = int(b["last_winner"])
        if not -1 <= last_winner < n:
            raise ValueError(f"last_winner {last_winner} is not a rule")
        turns = [float(t) for t in b["turns"]]
        recent = [(float(x), float(y)) for x, y in b["recent"]]
        trajectory = [(float(x), float(y)) for x, y in b["trajectory"]]
        self._usage, self._strength, self._last_winner = usage, strength, last_winner
        self._last_turn, self._last_light = float(b["last_turn"]), float(b["last_light"])
        self._turns = deque(turns, maxlen=self.config.monotony_turn_window)
        self._turn_sum = float(b["turn_sum"])
        self._steps_since_capture = int(b["steps_since_capture"])
        self._recent = deque(recent, maxlen=self.config.retrace_steps)
        self._trajectory = trajectory
        self._trail_open = bool(b["trail_open"])


def _path_length(points: list[tuple[float, float]]) -> float:
    return sum(math.dist(a, b) for a, b in zip(points, points[1:]))
