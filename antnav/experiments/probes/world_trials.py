"""Frozen rule bases driven through trials in a world (world.sim.World, its physics and
events; the brain with ``learning=False``: it retraces after a collision as in a run, but no
evolution rewrites a rule), one robot alone, each trial until the first capture or BUDGET
ticks:

- ``leg``: in the run's own arena, the robot at a target's centre with the next target its
  current one, at 8 headings: one leg of the capture cycle from each target;
- ``wall``: the learning test's wall trials (antnav.experiments.trials) as a world scenario
  each, beside the learning test's own loop on the same rule bases;
- ``solo``: each robot alone in the arena from its start for SOLO_TICKS.

Each robot's final rule base is paired with its own random one (antnav.experiments.stats).
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from antnav.base.settings.brain_config import BodyInfo, BrainConfig
from antnav.base.settings.world_config import WorldConfig
from antnav.experiments import trials
from antnav.experiments.learning import controllers, random_bases, run_configs
from antnav.experiments.stats import paired
from antnav.experiments.trials import BUDGET  # ticks per trial, as the learning test's
from antnav.robot import rulebase
from antnav.robot.brain import Brain
from antnav.robot.rulebase import RuleBase
from antnav.world.scenario import Pose, Rect, Scenario, Target, load_scenario
from antnav.world.sim import World


@dataclass(frozen=True)
class WorldTrial:
    situation: str
    scenario: Scenario  # its first target is the trial's
    x: float
    y: float
    heading: float


def leg_trials(scenario: Scenario) -> list[WorldTrial]:
    """From each target's centre, the next target current, at 8 headings: the legs of the
    capture cycle in the arena itself."""
    out = []
    k = len(scenario.targets)
    for i, start in enumerate(scenario.targets):
        order = tuple(scenario.targets[(i + 1 + j) % k] for j in range(k))
        arena = dataclasses.replace(scenario, name=f"{scenario.name}-leg{i + 1}",
                                    targets=order, starts=(Pose(start.x, start.y, 0.0),),
                                    robots=1)
        out += [WorldTrial("leg", arena, start.x, start.y, float(h)) for h in range(0, 360, 45)]
    return out


def wall_trials() -> list[WorldTrial]:
    """The learning test's wall trials, each as a world scenario (its room, its wall)."""
    out = []
    for t in trials.TRIALS:
        if t.situation != "wall":
            continue
        room = trials.ROOMS[t.room]
        arena = Scenario(f"wall-room-{t.room}", trials.ROOM, trials.ROOM,
                         tuple(Rect(*o) for o in room.obstacles), (Target(t.tx, t.ty),),
                         (Pose(t.x, t.y, t.heading),), 1, BUDGET)
        out.append(WorldTrial("wall", arena, t.x, t.y, t.heading))
    return out


def drive(base: RuleBase, trial: WorldTrial, world_config: WorldConfig,
          brain_config: BrainConfig, budget: int = BUDGET,
          ) -> tuple[int, int]:
    """One frozen rule base (a RuleBase) through one trial in a world: (capture tick or -1,
    collisions)."""
    world = World(trial.scenario, world_config, seed=0)
    world.add_robot(0, Pose(trial.x, trial.y, trial.heading))
    brain = frozen_brain(base, brain_config, BodyInfo.from_wire(world.info()["body"]))
    stats = world.robots[0].stats
    for _ in range(budget):
        brain.observe(world.senses()[0])
        world.step({0: brain.decide(None)})
        if stats.captures:
            return world.tick, stats.collisions
    return -1, stats.collisions


SOLO_TICKS = 8000  # ticks a frozen robot drives alone in the arena: a fifth of a fig6a run
# d.u.: a robot whose positions over the solo trial's second half span less stands still.
STILL = 50.0


def solo(base: RuleBase, scenario: Scenario, start: int, world_config: WorldConfig,
         brain_config: BrainConfig, ticks: int = SOLO_TICKS,
         ) -> tuple[int, int, float, float, float]:
    """One frozen rule base alone in the arena from the scenario's start ``start`` for
    ``ticks`` ticks, capturing the targets in order as in a run: (captures, collisions, the
    span of its positions over the second half (the larger side of their box, d.u.), its
    mean speed and mean absolute turn there)."""
    trial = WorldTrial("solo", dataclasses.replace(scenario, robots=1),
                       scenario.starts[start].x, scenario.starts[start].y,
                       scenario.starts[start].heading)
    world = World(trial.scenario, world_config, seed=0)
    world.add_robot(0, Pose(trial.x, trial.y, trial.heading))
    brain = frozen_brain(base, brain_config, BodyInfo.from_wire(world.info()["body"]))
    path, turns, speeds = [], [], []
    for t in range(ticks):
        sense = world.senses()[0]
        brain.observe(sense)
        act = brain.decide(None)
        world.step({0: act})
        if t >= ticks // 2:
            path.append((sense.x, sense.y))
            turns.append(abs(act.turn))
            speeds.append(sense.speed)
    stats = world.robots[0].stats
    span = float(np.ptp(np.array(path), axis=0).max()) if path else 0.0
    return (stats.captures, stats.collisions, round(span, 1),
            round(float(np.mean(speeds)), 3) if speeds else 0.0,
            round(float(np.mean(turns)), 2) if turns else 0.0)


def frozen_brain(base: RuleBase, config: BrainConfig, body: BodyInfo) -> Brain:
    """A brain that acts on ``base``'s rules and never rewrites one (robot 0, seed 0)."""
    brain = Brain(0, 0, config, body, pheromone=False, learning=False)
    brain.rules.set_rules(base.ro, base.ra, base.rd, base.rv)
    return brain


def loop_wall(bases: Sequence[RuleBase], brain_config: BrainConfig, world_config: WorldConfig,
              ) -> list[tuple[int, int]]:
    """The learning test's own loop on the wall trials: (captures, collisions) per base."""
    body = BodyInfo.from_wire(world_config.body.announce())
    captured, collisions = trials.run(controllers(bases, brain_config, body), world_config,
                                      seeker=False)
    walls = [i for i, t in enumerate(trials.TRIALS) if t.situation == "wall"]
    return [(int((captured[a, walls] >= 0).sum()), int(collisions[a, walls].sum()))
            for a in range(len(bases))]


def run_trials(run_dir: Path, scenario: str | Path | None = None,
               sets: Sequence[str] = ("solo", "leg", "wall")) -> dict:
    """Final and random rule bases of one run through the leg and wall trials in a world,
    and the wall trials in the learning test's loop, per robot. ``scenario``: the run's arena
    (default the built-in its summary names; a file for a run in an arena of its own);
    ``sets``: which trials (solo: each robot alone from its start for SOLO_TICKS)."""
    summary = json.loads((run_dir / "summary.json").read_text())
    world_config, brain_config = run_configs(summary)
    arena = load_scenario(scenario or summary["scenario"])
    bases = rulebase.load_run(run_dir)
    last = max(b.tick for b in bases)
    final = sorted((b for b in bases if b.tick == last), key=lambda b: b.robot)
    robots = [b.robot for b in final]
    random = random_bases(robots, int(summary["seed"]), brain_config, world_config)
    groups = {k: v for k, v in (("leg", leg_trials(arena)), ("wall", wall_trials()))
              if k in sets}
    per_robot = []
    if "wall" in sets:
        loop_final = loop_wall(final, brain_config, world_config)
        loop_random = loop_wall(random, brain_config, world_config)
    for i, rid in enumerate(robots):
        row: dict = {"robot": rid}
        for which, base in (("final", final[i]), ("random", random[i])):
            if "solo" in sets:
                (row[f"{which} solo captures"], row[f"{which} solo collisions"],
                 row[f"{which} solo span"], row[f"{which} solo speed"],
                 row[f"{which} solo abs turn"]) = solo(base, arena, i % len(arena.starts),
                                                       world_config, brain_config)
            for name, group in groups.items():
                res = [drive(base, t, world_config, brain_config) for t in group]
                row[f"{which} {name} captures"] = sum(c >= 0 for c, _ in res)
                row[f"{which} {name} collisions"] = sum(n for _, n in res)
                row[f"{which} {name} ticks"] = [c for c, _ in res]
        if "wall" in sets:
            row["final wall captures (loop)"], row["final wall collisions (loop)"] = \
                loop_final[i]
            row["random wall captures (loop)"], row["random wall collisions (loop)"] = \
                loop_random[i]
        per_robot.append(row)
    return {"run": str(run_dir), "seed": int(summary["seed"]), "scenario": arena.name,
            "trials": {k: len(v) for k, v in groups.items()}, "solo_ticks": SOLO_TICKS,
            "final_tick": last,
            "per_robot": per_robot}


def paired_trials(tests: Sequence[dict]) -> dict:
    """Over the robots of many runs: final against random captures in each trial set (and
    the wall trials in the loop), paired per robot."""
    rows = [r for t in tests for r in t["per_robot"]]
    out = {}
    for name in ("solo", "leg", "wall"):
        for where in ("", " (loop)"):
            key = f"{name} captures{where}"
            fk, rk = f"final {key}", f"random {key}"
            if not rows or fk not in rows[0]:
                continue
            p = paired([(r[fk], r[rk]) for r in rows])
            out[key] = {"robots": p.n, "final": p.mean, "random": p.baseline.mean,
                        "random_sd": p.baseline.sd, "median_difference": p.median_difference,
                        "p": p.p}
        if name == "solo" and rows and "final solo span" in rows[0]:
            for which in ("final", "random"):
                mine = [r for r in rows if f"{which} solo span" in r]
                out[f"solo, {which}"] = {
                    "standing still": sum(r[f"{which} solo span"] < STILL for r in mine),
                    "of": len(mine),
                    "mean speed": float(np.mean([r[f"{which} solo speed"] for r in mine])),
                    "mean abs turn": float(np.mean([r[f"{which} solo abs turn"]
                                                    for r in mine]))}
        if rows and f"final {name} collisions" in rows[0]:
            out[f"{name} collisions"] = {
                "final": float(np.mean([r[f"final {name} collisions"] for r in rows])),
                "random": float(np.mean([r[f"random {name} collisions"] for r in rows]))}
    return out
