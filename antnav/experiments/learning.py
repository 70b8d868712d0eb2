"""``python -m antnav.experiments learning RUN_DIR ...``: did the robots learn?

A direct test of learning: each rule base a run kept (robot/rulebase.py: every
robot's rules at each quarter of the run) is frozen — no evolution, no pheromone, CR = CA = 1 —
and driven through fixed trials, the same for every run and scenario
(antnav/experiments/trials.py: a target in the open at 8 bearings x 3 distances, a target
behind a wall, a corridor), each until a capture or for at most 1,500 ticks. The random rule
base each robot started from (its own generator: exactly its rules at tick 0) and a
hand-written light seeker run the same trials. The report compares the captures per robot,
per run and per scenario: paired, each robot's final rule base against the random rule base
that same robot started from (a Wilcoxon signed-rank test over the robots), with the random
rule bases' spread; its last line reads ``learnt N captures, random M, ratio R``.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import os
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from antnav.base.settings.brain_config import BodyInfo, BrainConfig
from antnav.base.settings.checks import config_from_dict
from antnav.base.settings.world_config import BodyConfig, WorldConfig
from antnav.robot import rulebase
from antnav.robot.brain import robot_rng
from antnav.robot.rulebase import RuleBase
from antnav.robot.rules import RulePopulation, decode_direction, decode_speed

from . import trials
from .trials import BUDGET

LEARNING_FILE = "learning.json"


def controllers(bases: Sequence[RuleBase], config: BrainConfig, body: BodyInfo,
                ) -> trials.Controllers:
    """Frozen rule bases for the trials, with the normalisers of robot.rules.RulePopulation."""
    max_o = body.ir_max * np.sqrt(config.ro_genes) * config.max_o_scale
    max_a = body.light_max * np.sqrt(config.ra_genes) * config.max_a_scale
    return trials.Controllers(
        np.stack([np.concatenate([b.ro, b.ra], axis=1) for b in bases]).astype(np.float64),
        np.stack([decode_direction(b.rd) for b in bases]),
        np.stack([decode_speed(b.rv) for b in bases]).astype(np.float64),
        1.0 / max_o, 1.0 / max_a, config.ro_genes)


# -- a run's test -----------------------------------------------------------------


@dataclass(frozen=True)
class Score:
    """One rule base's (or controller's) results over the trials of every situation."""

    captures: dict[str, int]  # situation -> trials captured
    ticks: dict[str, float | None]  # situation -> mean ticks to capture (captured trials)
    collisions: dict[str, int]

    @property
    def total(self) -> int:
        return sum(self.captures.values())

    def to_dict(self) -> dict:
        return {"captures": self.captures, "ticks": self.ticks, "collisions": self.collisions,
                "total": self.total}

    @classmethod
    def from_dict(cls, d: dict) -> Score:
        return cls(d["captures"], d["ticks"], d["collisions"])


def _scores(ticks: np.ndarray, collisions: np.ndarray) -> list[Score]:
    situation = np.array([t.situation for t in trials.TRIALS])
    out = []
    for a in range(len(ticks)):
        caps, times, cols = {}, {}, {}
        for name in trials.SITUATIONS:
            mine = situation == name
            hit = ticks[a][mine] >= 0
            caps[name] = int(hit.sum())
            times[name] = round(float(ticks[a][mine][hit].mean()), 1) if hit.any() else None
            cols[name] = int(collisions[a][mine].sum())
        out.append(Score(caps, times, cols))
    return out


def score(bases: Sequence[RuleBase], world: WorldConfig, brain: BrainConfig,
          budget: int = BUDGET, seeker: bool = True) -> tuple[list[Score], Score | None]:
    """Each frozen rule base through every trial, and (``seeker``) the light seeker."""
    body = BodyInfo.from_wire(world.body.announce())
    frozen = controllers(bases, brain, body) if bases else None
    scores = _scores(*trials.run(frozen, world, budget, seeker=seeker))
    return (scores[:-1], scores[-1]) if seeker else (scores, None)


def random_bases(robots: Sequence[int], seed: int, brain: BrainConfig,
                 world: WorldConfig) -> list[RuleBase]:
    """The rule bases these robots started from: robot.brain.Brain's first draw from its own
    generator (seeded by seed and robot id), i.e. exactly the run's rules at tick 0."""
    body = BodyInfo.from_wire(world.body.announce())
    return [RuleBase.of(r, 0, RulePopulation(brain, body, robot_rng(seed, r))) for r in robots]


def run_configs(summary: dict) -> tuple[WorldConfig, BrainConfig]:
    """The world (with its body) and brain configuration a run recorded in summary.json."""
    config = summary["config"]
    where = "summary.json"
    world = dict(config["world"])
    body = config_from_dict(BodyConfig, world.pop("body"), where, "body")
    return (config_from_dict(WorldConfig, {**world, "body": body}, where, "world"),
            config_from_dict(BrainConfig, config["brain"], where, "brain"))


@dataclass
class RunTest:
    """The test of one run: per snapshot tick, each robot's score; the random rule bases'
    and the seeker's scores beside them."""

    run: Path
    scenario: str
    seed: int
    ticks: int
    robots: list[int]
    learnt: dict[int, dict[int, Score]]  # tick -> robot -> score
    random: dict[int, Score]
    seeker: Score
    budget: int = BUDGET

    @property
    def final_tick(self) -> int:
        return max(self.learnt)

    def total(self, tick: int | None = None) -> int:
        return sum(s.total for s in self.learnt[self.final_tick if tick is None else tick]
                   .values())

    @property
    def random_total(self) -> int:
        return sum(s.total for s in self.random.values())

    def to_dict(self) -> dict:
        return {"budget": self.budget, "trials": trials.trial_counts(),
                "scenario": self.scenario, "seed": self.seed, "ticks": self.ticks,
                "robots": self.robots,
                "learnt": {str(t): {str(r): s.to_dict() for r, s in by.items()}
                           for t, by in self.learnt.items()},
                "random": {str(r): s.to_dict() for r, s in self.random.items()},
                "seeker": self.seeker.to_dict(),
                "final": {"tick": self.final_tick, "learnt": self.total(),
                          "random": self.random_total,
                          "seeker_per_robot": self.seeker.total}}

    @classmethod
    def from_dict(cls, run: Path, d: dict) -> RunTest:
        return cls(run, d["scenario"], d["seed"], d["ticks"], d["robots"],
                   {int(t): {int(r): Score.from_dict(s) for r, s in by.items()}
                    for t, by in d["learnt"].items()},
                   {int(r): Score.from_dict(s) for r, s in d["random"].items()},
                   Score.from_dict(d["seeker"]), d["budget"])


def examine_run(run_dir: Path, final_only: bool = False, budget: int = BUDGET,
                cache: Path | None = None) -> RunTest:
    """Put a finished run's rule bases through the trials (``final_only``: the last snapshot
    alone, as calibrate does) and write learning.json beside the run's files. ``cache``: a
    folder keeping the random rule bases' and the seeker's scores, which depend on the seed,
    the robots and the configuration the trials see, not on how a run learnt (calibrate's
    variants mostly share them)."""
    run_dir = Path(run_dir)
    summary_path = run_dir / "summary.json"
    if not summary_path.is_file():
        raise LearningError(f"{run_dir}: no summary.json (not a finished run folder)")
    summary = json.loads(summary_path.read_text())
    bases = rulebase.load_run(run_dir)
    if not bases:
        raise LearningError(f"{run_dir}: the run kept no rule bases ({rulebase.RULES_FILE} or "
                            "robots/rules/robot-N.tick-T.json); older versions kept none")
    world, brain = run_configs(summary)
    if final_only:
        last = max(b.tick for b in bases)
        bases = [b for b in bases if b.tick == last]
    robots = sorted({b.robot for b in bases})
    seed = int(summary["seed"])
    cached = _cached_baselines(cache, robots, seed, world, brain, budget)
    if cached is None:
        randoms = random_bases(robots, seed, brain, world)
        scores, seeker = score([*bases, *randoms], world, brain, budget)
        assert seeker is not None  # score() was asked for it
        random = dict(zip(robots, scores[len(bases):]))
        _cache_baselines(cache, robots, seed, world, brain, budget, random, seeker)
    else:
        random, seeker = cached
        scores, _ = score(bases, world, brain, budget, seeker=False)
    learnt: dict[int, dict[int, Score]] = {}
    for base, got in zip(bases, scores):
        learnt.setdefault(base.tick, {})[base.robot] = got
    result = RunTest(run_dir, summary["scenario"], seed, int(summary["ticks"]), robots,
                     learnt, random, seeker, budget)
    (run_dir / LEARNING_FILE).write_text(json.dumps(result.to_dict(), indent=1) + "\n")
    return result


def _baseline_key(robots: Sequence[int], seed: int, world: WorldConfig, brain: BrainConfig,
                  budget: int) -> str:
    """What the random rule bases and the seeker's scores depend on: the seed, the robots,
    the rules' shape and normalisers, the world and body the trials run with, the trials."""
    shape = {k: getattr(brain, k) for k in ("population", "ro_genes", "ra_genes", "rd_bits",
                                             "rv_bits", "max_o_scale", "max_a_scale")}
    doc = {"robots": list(robots), "seed": seed, "brain": shape, "world": world.to_dict(),
           "budget": budget, "trials": [dataclasses.astuple(t) for t in trials.TRIALS],
           "rooms": [dataclasses.astuple(r) for r in trials.ROOMS]}
    canonical = json.dumps(doc, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(canonical.encode()).hexdigest()[:20]


def _cached_baselines(cache: Path | None, robots, seed, world, brain, budget,
                      ) -> tuple[dict[int, Score], Score] | None:
    if cache is None:
        return None
    path = cache / f"baseline-{_baseline_key(robots, seed, world, brain, budget)}.json"
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return ({int(r): Score.from_dict(s) for r, s in doc["random"].items()},
            Score.from_dict(doc["seeker"]))


def _cache_baselines(cache: Path | None, robots, seed, world, brain, budget,
                     random: dict[int, Score], seeker: Score) -> None:
    if cache is None:
        return
    cache.mkdir(parents=True, exist_ok=True)
    path = cache / f"baseline-{_baseline_key(robots, seed, world, brain, budget)}.json"
    tmp = path.with_suffix(f".{os.getpid()}.tmp")  # two workers may write it at once
    tmp.write_text(json.dumps({"random": {str(r): s.to_dict() for r, s in random.items()},
                               "seeker": seeker.to_dict()}))
    os.replace(tmp, path)


class LearningError(ValueError):
    """A folder that holds no run the test can use; one line."""


def load_or_test(run_dir: Path, final_only: bool = False) -> RunTest:
    """learning.json when the run has one (with every snapshot unless ``final_only``)."""
    path = Path(run_dir) / LEARNING_FILE
    if path.is_file():
        test = RunTest.from_dict(Path(run_dir), json.loads(path.read_text()))
        if final_only or len(test.learnt) > 1 or len(rulebase.load_run(run_dir)) == \
                len(test.robots):
            return test
    return examine_run(run_dir, final_only=final_only)


# -- the command ------------------------------------------------------------------------


def find_runs(paths: Sequence[Path]) -> list[Path]:
    """Run folders (holding summary.json) among ``paths`` and below them, in order."""
    found: list[Path] = []
    for path in paths:
        path = Path(path)
        if (path / "summary.json").is_file():
            found.append(path)
        elif path.is_dir():
            found += sorted(p.parent for p in path.rglob("summary.json"))
        else:
            raise LearningError(f"{path}: no such folder")
    if not found:
        raise LearningError("no run folder (one holding summary.json) in "
                            + ", ".join(map(str, paths)))
    return found


def robot_pairs(tests: Sequence[RunTest], situation: str | None = None,
                ) -> list[tuple[int, int]]:
    """(final rule base's captures, its own random rule base's) for every robot of every run,
    over all the trials or one situation's (``open``, ``wall``, ``corridor``)."""
    def captures(s: Score) -> int:
        return s.total if situation is None else s.captures[situation]
    return [(captures(t.learnt[t.final_tick][r]), captures(t.random[r]))
            for t in tests for r in t.robots]


def paired_line(tests: Sequence[RunTest], situation: str | None = None) -> str:
    """The paired test in words: per robot, learnt against its own random rule base."""
    from .stats import paired

    pr = paired(robot_pairs(tests, situation))
    sd = "" if pr.baseline.sd is None else f" ± {pr.baseline.sd:.1f}"
    p = "—" if pr.p is None else f"{pr.p:.3g}"
    return (f"per robot learnt {pr.mean:.1f}, random {pr.baseline.mean:.1f}{sd} (range "
            f"{pr.low:.0f}–{pr.high:.0f}), median learnt − random {pr.median_difference:+.1f}, "
            f"p {p} (Wilcoxon signed-rank, {pr.n} robots)")


def ratio(learnt: float, random: float) -> float:
    """Learnt over random captures; a random total of 0 counts as half a capture."""
    return learnt / (random if random else 0.5)


def add_parser(sub) -> None:
    p = sub.add_parser("learning", help="freeze the rule bases of finished runs and test them "
                       "against random rule bases and a light seeker")
    p.add_argument("runs", nargs="+", type=Path, metavar="RUN_DIR",
                   help="a run folder, or a folder of runs (an experiment's --out)")
    p.add_argument("--final-only", action="store_true",
                   help="test only the last rule base of each run (faster)")
    p.add_argument("--plot", type=Path, default=None, metavar="FILE.png",
                   help="test captures against the tick the rule base was taken at "
                        "(default: learning.png in the first RUN_DIR)")


def main(args: argparse.Namespace) -> int:
    try:
        runs = find_runs(args.runs)
        tests = []
        for i, run in enumerate(runs, 1):
            print(f"[{i}/{len(runs)}] {run}", file=sys.stderr)
            tests.append(load_or_test(run, final_only=args.final_only))
    except (LearningError, OSError, KeyError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    for line in report_lines(tests):
        print(line)
    plot = args.plot or (Path(args.runs[0]) / "learning.png")
    if not args.final_only and plot_curve(tests, plot):
        print(f"figure: {plot}", file=sys.stderr)
    learnt = sum(t.total() for t in tests)
    random = sum(t.random_total for t in tests)
    print(f"learnt {learnt} captures, random {random}, ratio {ratio(learnt, random):.2f}")
    return 0


def report_lines(tests: Sequence[RunTest]) -> list[str]:
    """Per run and robot: the final rule base's captures by situation against its random
    rule base's; then each scenario's totals with the test over seeds."""
    from .stats import compare

    names = list(trials.SITUATIONS)
    n = trials.trial_counts()
    head = " ".join(f"{name}/{n[name]}" for name in names)
    lines = [f"trials per robot: {head} (at most {BUDGET} ticks each); "
             "captures learnt (random) per situation, then mean ticks to capture"]
    for t in tests:
        lines.append(f"{t.run}: {t.scenario} seed {t.seed}, rule bases at tick {t.final_tick}")
        for r in t.robots:
            s, z = t.learnt[t.final_tick][r], t.random[r]
            cells = " ".join(f"{name} {s.captures[name]:>2} ({z.captures[name]:>2})"
                             for name in names)
            times = ", ".join(f"{s.ticks[name]:.0f}" if s.ticks[name] is not None else "—"
                              for name in names)
            lines.append(f"  robot {r}: {cells}  total {s.total:>2} ({z.total:>2})  "
                         f"ticks {times}")
        lines.append(f"  run: learnt {t.total()}, random {t.random_total}, "
                     f"seeker {t.seeker.total} per robot")
    for scenario in dict.fromkeys(t.scenario for t in tests):
        group = [t for t in tests if t.scenario == scenario]
        learnt = [t.total() for t in group]
        random = [t.random_total for t in group]
        lines.append(f"{scenario}: learnt {sum(learnt)} captures, random {sum(random)}, "
                     f"ratio {ratio(sum(learnt), sum(random)):.2f}; {paired_line(group)}")
        lines.append(f"  open trials: {paired_line(group, 'open')}")
        if len(group) > 1:  # the test of the older records, kept labelled
            c = compare(learnt, random)
            lines.append(f"  unpaired (the old test, runs' totals): p {c.p:.3g} "
                         f"(Mann–Whitney over {len(group)} runs)")
    return lines


def plot_curve(tests: Sequence[RunTest], path: Path,
               label: Callable[[RunTest], str] | None = None) -> bool:
    """Mean test captures per robot against the tick its rule base was taken at (tick 0:
    the random rule bases), one line per group (``label``: default, the scenario); the
    seeker's level dashed."""
    if not any(len(t.learnt) > 1 for t in tests):
        return False
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    label = label or (lambda t: t.scenario)
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for name in dict.fromkeys(label(t) for t in tests):
        group = [t for t in tests if label(t) == name]
        ticks = sorted({tick for t in group for tick in t.learnt})
        xs = [0, *ticks]
        ys = [np.mean([t.random_total / len(t.robots) for t in group])]
        ys += [np.mean([t.total(tick) / len(t.robots) for t in group if tick in t.learnt])
               for tick in ticks]
        (line,) = ax.plot(xs, ys, marker="o", label=name)
        ax.axhline(float(np.mean([t.seeker.total for t in group])), ls="--",
                   color=line.get_color(), lw=0.8)
    total = len(trials.TRIALS)
    ax.set(xlabel="tick the rule base was taken at (0: random rules)",
           ylabel=f"test captures per robot (of {total})",
           title="Frozen rule bases in the learning test (dashed: the light seeker)")
    ax.legend()
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True
