"""Why nothing is learnt in fig6a (docs/research/fig6a-learnable.md): which evolution events rewrite
the rules that act at the obstacle, and what frozen rule bases do in the arena itself.

    python tools/fig6a_learnable.py probe --seeds 330-334 --out runs/fig6a-learnable
    python tools/fig6a_learnable.py trials runs/stage/variants/NAME/runs/table3/off-seed340 ...

``probe`` runs the pheromone-off arm of a scenario (default fig6a, profile default, its full
length) seed by seed, stepped as every in-process run is (antnav.Swarm), and follows every
rule *life* (a rule slot from the tick it was written, at the start or by an evolution event,
to the tick it is written again): how often it acted, where, and which event ended it. It
writes ``seed-S/run/`` (the run folder, as launch.py --inprocess), ``seed-S/lives.json``,
``seed-S/trials.json`` and, over the seeds, ``learnable.json`` and ``findings.md``.

Situations (robot centre, current target): **behind** the obstacle is within 100 d.u. of it
with the straight line to the target crossing it (the robot must go round). A stretch of
consecutive ticks behind is an *approach*; it ends **round** (the next tick has the target in
sight, no collision in the stretch), in a **collision** (with anything), in **monotony**, or
**backed off** (out of the 100 d.u. with the line still crossing). The rules that acted in an
approach that ended round are the rules that took the robot round the obstacle.

``trials`` drives frozen rule bases (the final ones of a run, and the random ones its robots
started from) through trials in a **world** (world.sim.World, its physics and events; the
brain with ``learning=False``: it retraces after a collision as in a run, but no evolution
rewrites a rule), one robot alone, each trial until the first capture or 1,500 ticks:

- ``leg``: in the run's own arena (its summary's scenario), the robot at a target's centre
  with the next target its current one, at 8 headings (0, 45, ..., 315): one leg of the
  capture cycle from each target (16 trials for two targets);
- ``wall``: the learning test's 9 wall trials (antnav.experiments.trials) as a world
  scenario each, beside the learning test's own loop on the same rule bases, so the loop's
  difference from the world (it refuses a move into a wall where the world slides;
  docs/ARCHITECTURE.md) is measured on the rule bases that matter here.

Each robot's final rule base is paired with its own random one (Wilcoxon signed-rank over
robots, antnav.experiments.stats.paired). Seeds 100-299 are refused (reserved).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from antnav.experiments.trials import BUDGET  # ticks per trial, as the learning test's

# The earlier probe's geometry and its "near" (within 100 d.u.), from the sibling tool: this
# file runs as a script from tools/, or is loaded by path in the tests.
sys.path.insert(0, str(Path(__file__).resolve().parent))
from fig6a_probe import NEAR, rect_distance, segments_cross  # noqa: E402

RESERVED = range(100, 300)
EVENTS = ("collision", "capture", "monotony")
BEFORE_CAPTURE = 20  # ticks: the rules that acted this close before a capture "captured"
ENDINGS = ("round", "collision", "monotony", "backed off", "run ended")


# -- the command line -----------------------------------------------------------------


def parse_seeds(text: str) -> list[int]:
    """``330-334``, ``330,332`` or ``5``: the seeds, none in the reserved 100..299."""
    seeds: list[int] = []
    for part in filter(None, (p.strip() for p in text.split(","))):
        lo, _, hi = part.partition("-")
        try:
            a, b = int(lo), int(hi or lo)
        except ValueError:
            raise ValueError(f"--seeds {text!r}: expected e.g. 330-334 or 330,331") from None
        if a > b or a < 0:
            raise ValueError(f"--seeds {text!r}: {a}-{b} is not a range of seeds")
        seeds += range(a, b + 1)
    if not seeds:
        raise ValueError(f"--seeds {text!r}: no seed")
    bad = [s for s in seeds if s in RESERVED]
    if bad:
        raise ValueError(f"--seeds {text!r}: seed {bad[0]} is reserved (100-299 are never run)")
    return sorted(set(seeds))


# -- geometry (pure) ------------------------------------------------------------------


def behind(rects: np.ndarray, targets: np.ndarray, xy: np.ndarray, target: np.ndarray,
           near: float = NEAR) -> tuple[np.ndarray, np.ndarray]:
    """(T, R) masks: behind the obstacle (within ``near`` of it, the line to the current
    target crossing it), and blocked (the line crossing it, anywhere)."""
    shape = target.shape
    x, y = xy[..., 0].ravel(), xy[..., 1].ravel()
    cur = target.ravel().astype(int)
    blocked = segments_cross(rects, x, y, targets[cur, 0], targets[cur, 1])
    close = rect_distance(rects, x, y) <= near
    return (close & blocked).reshape(shape), blocked.reshape(shape)


def approaches(inside: np.ndarray, blocked: np.ndarray, collided: np.ndarray,
               monotony: np.ndarray) -> list[tuple[int, int, str]]:
    """One robot's stretches behind the obstacle: (first tick, end tick exclusive, how it
    ended: round, collision, monotony, backed off or run ended). ``inside``, ``blocked``:
    per tick (the pose at its start); ``collided``, ``monotony``: the event arose in that
    tick (a collision detected by its movement, monotony declared at it)."""
    out = []
    t, n = 0, len(inside)
    while t < n:
        if not inside[t]:
            t += 1
            continue
        start = t
        while t < n and inside[t]:
            t += 1
        if collided[start:t].any():
            end = "collision"
        elif monotony[start:t].any():
            end = "monotony"
        elif t == n:
            end = "run ended"
        elif not blocked[t]:
            end = "round"
        else:
            end = "backed off"
        out.append((start, t, end))
    return out


# -- the run, with every rule life followed -------------------------------------------


@dataclass
class Life:
    """One rule slot between two writes: when written (and by what), how it acted, its end."""

    robot: int
    slot: int
    born: int
    by: str  # "start" or the event that wrote it
    acted: int = 0
    behind: int = 0
    round: int = 0  # ticks it acted in approaches that ended round
    before_capture: int = 0  # ticks it acted within BEFORE_CAPTURE ticks before a capture
    first_round: int = -1  # the first tick it acted in an approach that ended round
    ended: int = -1  # the tick it was written again (-1: it lived to the run's end)
    ended_by: str = ""
    ticks: list[int] = field(default_factory=list, repr=False)  # ticks it acted (working)


def _genes(brain) -> np.ndarray:
    r = brain.rules
    return np.concatenate([r.ro, r.ra, r.rd, r.rv], axis=1)


def followed_run(scenario, robots: int, ticks: int, seed: int, profile):
    """One pheromone-off run (antnav.Swarm, as every in-process run) with, every tick and
    robot, the pose at the tick's start, the current target and the slot that acted, and
    every write of a rule: (swarm, xy (T, R, 2), target (T, R), winner (T, R), writes:
    list of (tick, robot, event kinds, slots), turn (T, R), speed (T, R): the command and
    the speed it was given at)."""
    from antnav.swarm import Swarm

    swarm = Swarm(scenario, robots, seed, False, profile, ticks=ticks)
    order = sorted(swarm.brains)
    xy = np.zeros((ticks, robots, 2), np.float64)
    target = np.zeros((ticks, robots), np.int8)
    winner = np.zeros((ticks, robots), np.int16)
    turn = np.zeros((ticks, robots), np.int8)
    speed = np.zeros((ticks, robots), np.float32)
    writes: list[tuple[int, int, tuple[str, ...], list[int]]] = []
    genes = {rid: _genes(swarm.brains[rid]) for rid in order}
    counts = {rid: (0, 0, 0, 0) for rid in order}

    def record(s) -> None:
        t = s.tick - 1
        for i, rid in enumerate(order):
            sense, brain = s.senses[rid], s.brains[rid]
            xy[t, i] = sense.x, sense.y
            target[t, i] = sense.target
            winner[t, i] = brain.last_winner
            turn[t, i] = s.acts[rid].turn
            speed[t, i] = sense.speed
            st = brain.stats
            now = (st.evolutions, st.collisions, st.captures, st.monotony)
            if now[0] != counts[rid][0]:
                kinds = tuple(k for k, a, b in zip(EVENTS, now[1:], counts[rid][1:]) if a != b)
                g = _genes(brain)
                slots = np.flatnonzero((g != genes[rid]).any(axis=1)).tolist()
                writes.append((t, rid, kinds, slots))
                genes[rid] = g
            counts[rid] = now

    swarm.observe(record)
    swarm.run(ticks)
    return swarm, xy, target, winner, writes, turn, speed


SPIN_WINDOW, SPIN_DEGREES = 50, 360.0  # the legacy circling test's window and threshold
TOUCH_GAP = 5.0  # d.u.: two rims this close are touching


def spinning(turn: np.ndarray, window: int = SPIN_WINDOW,
             threshold: float = SPIN_DEGREES) -> np.ndarray:
    """(T, R): the turns of the last ``window`` ticks sum to ``threshold`` degrees or more
    either way (what the circling test, off in default, would call moving in circles)."""
    c = np.cumsum(np.asarray(turn, float), axis=0)
    out = np.zeros(turn.shape, dtype=bool)
    if len(turn) >= window:
        prev = np.vstack([np.zeros((1,) + turn.shape[1:]), c[:-window]])
        out[window - 1:] = np.abs(c[window - 1:] - prev) >= threshold
    return out


def extras(scenario, radius: float, xy: np.ndarray, target: np.ndarray, turn: np.ndarray,
           speed: np.ndarray, event_log, min_speed: float) -> dict:
    """What else the run shows, per quarter where it moves: where collisions happen (the
    nearest solid a wall or the obstacle, and at the obstacle with the target beyond it);
    the share of robot-ticks spinning (the circling test's window) and at the minimum speed;
    touching another robot; the ticks from a capture to the next monotony."""
    ticks, robots = target.shape
    rects = np.array([[o.x0, o.y0, o.x1, o.y1] for o in scenario.obstacles],
                     float).reshape(-1, 4)
    targets = np.array([[t.x, t.y] for t in scenario.targets], float)
    q = ticks // 4
    quarters = [slice(i * q, (i + 1) * q) for i in range(4)]
    spin = spinning(turn)
    slow = speed <= min_speed + 1e-9
    d = np.hypot(xy[:, :, None, 0] - xy[:, None, :, 0], xy[:, :, None, 1] - xy[:, None, :, 1])
    d[:, np.arange(robots), np.arange(robots)] = np.inf
    touching = d.min(axis=2) < 2 * radius + TOUCH_GAP
    col = [(t, r) for t, r, k in event_log if k == "collision"]
    places = {"wall": 0, "obstacle": 0, "obstacle, target beyond": 0}
    for t, r in col:
        at = min(t + 1, ticks - 1)  # the pose the collision was detected at
        x, y = xy[at, r]
        wall = min(x, scenario.width - x, y, scenario.height - y)
        obstacle = rect_distance(rects, np.array([x]), np.array([y]))[0]
        if wall <= obstacle:
            places["wall"] += 1
        else:
            places["obstacle"] += 1
            cur = int(target[at, r])
            if segments_cross(rects, np.array([x]), np.array([y]), targets[cur:cur + 1, 0],
                              targets[cur:cur + 1, 1])[0]:
                places["obstacle, target beyond"] += 1
    since = []
    last = {}
    for t, r, k in event_log:
        if k == "capture":
            last[r] = t
        elif k == "monotony" and r in last:
            since.append(t - last.pop(r))
    return {"collision_places": places,
            "spinning": [round(float(spin[p].mean()), 3) for p in quarters],
            "spinning_at_min_speed": [round(float((spin & slow)[p].mean()), 3)
                                      for p in quarters],
            "at_min_speed": [round(float(slow[p].mean()), 3) for p in quarters],
            "touching": [round(float(touching[p].mean()), 3) for p in quarters],
            "monotony_after_a_capture": len(since),
            "monotony_median_ticks_after_capture": float(np.median(since)) if since else None}


def follow_lives(ticks: int, robots: int, winner: np.ndarray, inside: np.ndarray,
                 round_ticks: np.ndarray, capture_near: np.ndarray,
                 writes: Sequence[tuple[int, int, Sequence[str], Sequence[int]]],
                 population: int) -> list[Life]:
    """Every rule life of a run from the slots that acted (``winner``, (T, R)), the masks of
    ticks behind the obstacle, in approaches that ended round and just before a capture, and
    the writes (tick, robot, event kinds, slots): the rules written at tick t were written
    before that tick's competition, so that tick's winner may already be the new rule."""
    lives: list[Life] = []
    current = {(r, s): Life(r, s, 0, "start") for r in range(robots) for s in range(population)}
    by_tick: dict[int, list] = {}
    for t, r, kinds, slots in writes:
        by_tick.setdefault(t, []).append((r, kinds, slots))
    for t in range(ticks):
        for r, kinds, slots in by_tick.get(t, ()):
            label = "+".join(kinds) or "unknown"
            for s in slots:
                old = current[(r, s)]
                old.ended, old.ended_by = t, label
                lives.append(old)
                current[(r, s)] = Life(r, s, t, label)
        for r in range(robots):
            w = int(winner[t, r])
            if w < 0:
                continue
            life = current[(r, w)]
            life.acted += 1
            if inside[t, r]:
                life.behind += 1
            if round_ticks[t, r]:
                life.round += 1
                if life.first_round < 0:
                    life.first_round = t
            if capture_near[t, r]:
                life.before_capture += 1
    lives += current.values()
    return lives


def lives_summary(lives: Sequence[Life]) -> dict:
    """How the lives that acted behind the obstacle, took a robot round it, or acted just
    before a capture ended (by which event), against all lives that acted."""
    kinds = ("collision", "capture", "monotony", "several", "lived to the end")

    def ending(life: Life) -> str:
        if life.ended < 0:
            return "lived to the end"
        return life.ended_by if life.ended_by in EVENTS else "several"

    groups = {"acted at all": [x for x in lives if x.acted],
              "acted behind the obstacle": [x for x in lives if x.behind],
              "took a robot round": [x for x in lives if x.round],
              "acted just before a capture": [x for x in lives if x.before_capture]}
    out = {}
    for name, group in groups.items():
        ends = {k: sum(ending(x) == k for x in group) for k in kinds}
        ages = [x.ended - x.born for x in group if x.ended >= 0]
        after_round = [x.ended - x.first_round for x in group
                       if x.first_round >= 0 and x.ended >= 0]
        out[name] = {"lives": len(group), "ended_by": ends,
                     "median_life_ticks": float(np.median(ages)) if ages else None,
                     "median_ticks_after_first_round": float(np.median(after_round))
                     if after_round else None,
                     "median_acted": float(np.median([x.acted for x in group]))
                     if group else None}
    # Who acts behind: rule-ticks behind the obstacle by the event that wrote the rule.
    out["behind ticks by writer"] = {}
    for x in lives:
        if x.behind:
            key = x.by if x.by in ("start", *EVENTS) else "several"
            out["behind ticks by writer"][key] = out["behind ticks by writer"].get(key, 0) \
                + x.behind
    return out


def write_counts(writes, lives: Sequence[Life]) -> dict:
    """Per event kind: the generations, rules written, and how many of the rules they
    overwrote had acted behind the obstacle / taken a robot round / acted just before a
    capture in the life that ended."""
    ended = {(x.robot, x.slot, x.ended): x for x in lives if x.ended >= 0}
    out: dict[str, dict] = {}
    for t, r, kinds, slots in writes:
        key = "+".join(kinds) if len(kinds) == 1 else "several"
        row = out.setdefault(key, {"generations": 0, "rules": 0, "had acted": 0,
                                   "had acted behind": 0, "had taken a robot round": 0,
                                   "had acted before a capture": 0})
        row["generations"] += 1
        row["rules"] += len(slots)
        for s in slots:
            life = ended[(r, s, t)]
            row["had acted"] += life.acted > 0
            row["had acted behind"] += life.behind > 0
            row["had taken a robot round"] += life.round > 0
            row["had acted before a capture"] += life.before_capture > 0
    return out


def analyse_run(scenario, profile, xy, target, winner, writes, event_log) -> dict:
    """Approaches to the obstacle and their endings; the rule lives and what ended them."""
    ticks, robots = target.shape
    rects = np.array([[o.x0, o.y0, o.x1, o.y1] for o in scenario.obstacles],
                     float).reshape(-1, 4)
    targets = np.array([[t.x, t.y] for t in scenario.targets], float)
    inside, blocked = behind(rects, targets, xy, target)
    collided = np.zeros((ticks, robots), bool)
    monotony = np.zeros((ticks, robots), bool)
    capture_near = np.zeros((ticks, robots), bool)
    for t, r, kind in event_log:
        if kind == "collision":
            collided[t, r] = True
        elif kind == "monotony":
            monotony[t, r] = True
        elif kind == "capture":
            capture_near[max(0, t - BEFORE_CAPTURE + 1):t + 1, r] = True
    round_ticks = np.zeros((ticks, robots), bool)
    ends = {k: 0 for k in ENDINGS}
    lengths: dict[str, list[int]] = {k: [] for k in ENDINGS}
    by_quarter = np.zeros((4, len(ENDINGS)), int)
    for r in range(robots):
        for a, b, end in approaches(inside[:, r], blocked[:, r], collided[:, r],
                                    monotony[:, r]):
            ends[end] += 1
            lengths[end].append(b - a)
            by_quarter[min(3, a * 4 // ticks), ENDINGS.index(end)] += 1
            if end == "round":
                round_ticks[a:b, r] = True
    lives = follow_lives(ticks, robots, winner, inside, round_ticks, capture_near, writes,
                         profile.brain.population)
    return {"approaches": ends,
            "approach_median_ticks": {k: float(np.median(v)) if v else None
                                      for k, v in lengths.items()},
            "approaches_by_quarter": {k: by_quarter[:, i].tolist()
                                      for i, k in enumerate(ENDINGS)},
            "behind_share": round(float(inside.mean()), 4),
            "lives": lives_summary(lives), "writes": write_counts(writes, lives)}


# -- frozen rule bases in a world -------------------------------------------------------


@dataclass(frozen=True)
class WorldTrial:
    situation: str
    scenario: object  # world.scenario.Scenario: its first target is the trial's
    x: float
    y: float
    heading: float


def leg_trials(scenario) -> list[WorldTrial]:
    """From each target's centre, the next target current, at 8 headings: the legs of the
    capture cycle in the arena itself."""
    import dataclasses

    from antnav.world.scenario import Pose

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
    from antnav.experiments import trials
    from antnav.world.scenario import Pose, Rect, Scenario, Target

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


def drive(base, trial: WorldTrial, world_config, brain_config, budget: int = BUDGET,
          ) -> tuple[int, int]:
    """One frozen rule base (a RuleBase) through one trial in a world: (capture tick or -1,
    collisions)."""
    from antnav.base.settings.brain import BodyInfo
    from antnav.world.scenario import Pose
    from antnav.world.sim import World

    world = World(trial.scenario, world_config, seed=0)
    world.add_robot(0, Pose(trial.x, trial.y, trial.heading))
    brain = _frozen(base, brain_config, BodyInfo.from_wire(world.info()["body"]))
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


def solo(base, scenario, start: int, world_config, brain_config, ticks: int = SOLO_TICKS,
         ) -> tuple[int, int, float, float, float]:
    """One frozen rule base alone in the arena from the scenario's start ``start`` for
    ``ticks`` ticks, capturing the targets in order as in a run: (captures, collisions, the
    span of its positions over the second half (the larger side of their box, d.u.), its
    mean speed and mean absolute turn there)."""
    import dataclasses

    trial = WorldTrial("solo", dataclasses.replace(scenario, robots=1),
                       scenario.starts[start].x, scenario.starts[start].y,
                       scenario.starts[start].heading)
    from antnav.base.settings.brain import BodyInfo
    from antnav.world.scenario import Pose
    from antnav.world.sim import World

    world = World(trial.scenario, world_config, seed=0)
    world.add_robot(0, Pose(trial.x, trial.y, trial.heading))
    brain = _frozen(base, brain_config, BodyInfo.from_wire(world.info()["body"]))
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


def _frozen(base, brain_config, body):
    from antnav.robot.brain import Brain

    brain = Brain(0, 0, brain_config, body, pheromone=False, learning=False)
    brain.rules.ro[:] = base.ro
    brain.rules.ra[:] = base.ra
    brain.rules.rd[:] = base.rd
    brain.rules.rv[:] = base.rv
    brain.rules.refresh()
    return brain


def loop_wall(bases, brain_config, world_config) -> list[tuple[int, int]]:
    """The learning test's own loop on the wall trials: (captures, collisions) per base."""
    from antnav.base.settings.brain import BodyInfo
    from antnav.experiments import trials
    from antnav.experiments.learning import controllers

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
    from antnav.experiments.learning import random_bases, run_configs
    from antnav.robot import rulebase
    from antnav.world.scenario import load_scenario

    summary = json.loads((run_dir / "summary.json").read_text())
    world_config, brain_config = run_configs(summary)
    scenario = load_scenario(scenario or summary["scenario"])
    bases = rulebase.load_run(run_dir)
    last = max(b.tick for b in bases)
    final = sorted((b for b in bases if b.tick == last), key=lambda b: b.robot)
    robots = [b.robot for b in final]
    random = random_bases(robots, int(summary["seed"]), brain_config, world_config)
    groups = {k: v for k, v in (("leg", leg_trials(scenario)), ("wall", wall_trials()))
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
                 row[f"{which} solo abs turn"]) = solo(base, scenario, i % len(scenario.starts),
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
    return {"run": str(run_dir), "seed": int(summary["seed"]), "scenario": scenario.name,
            "trials": {k: len(v) for k, v in groups.items()}, "solo_ticks": SOLO_TICKS,
            "final_tick": last,
            "per_robot": per_robot}


def paired_trials(tests: Sequence[dict]) -> dict:
    """Over the robots of many runs: final against random captures in each trial set (and
    the wall trials in the loop), paired per robot."""
    from antnav.experiments.stats import paired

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


# -- the declared stage (docs/research/fig6a-learnable.md): its figures and its rule -----

# Table 3's pheromone-off means (paper, section 4): the cells the stage is compared with.
PAPER_OFF = {"collisions": 118.67, "captures": 135.0, "monotony": 90.33, "intact_trails": 51.0}
FLOOR = 0.5  # a mean of 0 events is floored at half an event, as calibrate's distance
LEARNING_TIE = 0.5  # captures per robot: solo-trial differences this close are a tie


def stage_distance(means: dict[str, float]) -> float:
    """Mean over Table 3's four off-arm cells of |ln(ours / paper)| (full length: no
    scaling)."""
    return float(np.mean([abs(np.log(max(means[k], FLOOR) / v)) for k, v in PAPER_OFF.items()]))


def stage_spread(values: dict[str, list[float]], resamples: int = 400) -> float:
    """The distance's spread over seeds: its standard deviation over resamplings of the
    seeds with replacement (a fixed generator, so the figure repeats)."""
    rng = np.random.default_rng(0)
    n = len(next(iter(values.values())))
    boots = []
    for _ in range(resamples):
        pick = rng.integers(0, n, n)
        boots.append(stage_distance({k: float(np.mean(np.asarray(v)[pick]))
                                     for k, v in values.items()}))
    return float(np.std(boots))


def stage_choice(rows: Sequence[dict]) -> tuple[dict | None, list[dict]]:
    """The declared rule: among the candidates whose distance lies within the noise
    (sqrt(sd1^2 + sd2^2)) of the closest, the one whose final rule bases gain most over
    their own random ones in the solo trials (mean difference per robot; None counts as
    none), differences within LEARNING_TIE going to the lower distance. Nothing is chosen
    unless it is closer than the base by more than the noise. (chosen or None, the
    candidates within the noise)."""
    ranked = sorted((r for r in rows if r.get("distance") is not None),
                    key=lambda r: r["distance"])
    if not ranked:
        return None, []
    best = ranked[0]
    near = [r for r in ranked
            if r is best or r["distance"] - best["distance"]
            < float(np.hypot(best["sd"], r["sd"]))]
    gain = [-np.inf if r.get("solo_gain") is None else r["solo_gain"] for r in near]
    top = max(gain)
    chosen = next(r for r, g in zip(near, gain) if g >= top - LEARNING_TIE)
    base = next((r for r in rows if r["name"] == "base"), None)
    if chosen["name"] == "base" or base is None or base.get("distance") is None \
            or base["distance"] - chosen["distance"] <= float(np.hypot(base["sd"],
                                                                       chosen["sd"])):
        return None, near
    return chosen, near


def stage_rows(out: Path, names: Sequence[str], solo: bool = True) -> list[dict]:
    """Per variant of a calibrate --tables table3 folder: Table 3's four cells (mean over
    seeds and every seed), their factors against the paper, the distance and its spread,
    and (``solo``) the solo trials of its final and random rule bases, paired."""
    rows = []
    for name in names:
        runs = sorted((out / "variants" / name / "runs" / "table3").glob("off-seed*"))
        summaries = [json.loads((r / "summary.json").read_text()) for r in runs
                     if (r / "summary.json").is_file()]
        summaries = [s for s in summaries if s.get("complete")]
        if not summaries:
            rows.append({"name": name, "distance": None, "seeds": 0})
            continue
        values = {k: [float(s["totals"][k]) for s in summaries] for k in PAPER_OFF}
        means = {k: float(np.mean(v)) for k, v in values.items()}
        row = {"name": name, "seeds": len(summaries), "values": values, "means": means,
               "factors": {k: means[k] / PAPER_OFF[k] for k in PAPER_OFF},
               "distance": stage_distance(means), "sd": stage_spread(values),
               "seed_list": [int(s["seed"]) for s in summaries]}
        tests = [json.loads((r / "learning.json").read_text())["final"] for r in runs
                 if (r / "learning.json").is_file()]
        if tests:
            row["test_learnt"] = float(np.mean([t["learnt"] for t in tests]))
            row["test_random"] = float(np.mean([t["random"] for t in tests]))
        if solo:
            scenario = _arena_of(out / "variants" / name / "profile.toml", runs[0])
            found = []
            for r in runs:
                cache = r / "world-trials-solo.json"
                if not cache.is_file():
                    cache.write_text(json.dumps(run_trials(r, scenario, ("solo",)), indent=1)
                                     + "\n")
                found.append(json.loads(cache.read_text()))
            pt = paired_trials(found)["solo captures"]
            row["solo"] = pt
            row["solo_gain"] = pt["final"] - pt["random"]
        rows.append(row)
    return rows


def _arena_of(profile_toml: Path, run: Path) -> str | Path:
    """The arena a run of the stage used: the built-in its summary names, or the arena file
    beside the variants that has that name."""
    from antnav.world.scenario import BUILTIN_SCENARIOS

    name = json.loads((run / "summary.json").read_text())["scenario"]
    if name in BUILTIN_SCENARIOS:
        return name
    return Path(__file__).resolve().parents[1] / "antnav" / "experiments" / "variants" \
        / "arenas" / f"{name}.toml"


def stage_report(rows: Sequence[dict], command: str) -> str:
    chosen, near = stage_choice(rows)
    lines = ["# fig6a stage: Table 3's pheromone-off arm against the paper", "",
             "```bash", command, "```", "",
             "| variant | seeds | collisions (×) | captures (×) | monotony (×) | intact trails (×) "
             "| distance ± sd | learning test T3 learnt / random | solo trials: final / random "
             "per robot (p) |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r.get("distance") is None:
            lines.append(f"| {r['name']} | 0 | not run | | | | | | |")
            continue
        cells = " | ".join(f"{r['means'][k]:.1f} (×{r['factors'][k]:.2f})" for k in PAPER_OFF)
        test = (f"{r['test_learnt']:.1f} / {r['test_random']:.1f}"
                if "test_learnt" in r else "—")
        so = r.get("solo")
        solo = f"{so['final']:.2f} / {so['random']:.2f} ({_p(so['p'])})" if so else "—"
        lines.append(f"| {r['name']} | {r['seeds']} | {cells} | {r['distance']:.3f} ± "
                     f"{r['sd']:.3f} | {test} | {solo} |")
    lines += ["", "Within the noise of the closest: " + (", ".join(
        f"{r['name']} ({r['distance']:.3f})" for r in near) or "none") + ".",
        "By the declared rule: " + (f"**{chosen['name']}**." if chosen else
                                    "nothing is chosen (no candidate closer than the base "
                                    "by more than the noise).")]
    return "\n".join(lines) + "\n"


# -- the probe: runs, lives, trials, report -------------------------------------------


def probe_seed(scenario_name: str, seed: int, profile_name: str, ticks: int | None,
               out: Path, sets: Sequence[str] = ("solo", "leg", "wall")) -> dict:
    from antnav.base.settings import load_profile
    from antnav.launcher.outputs import write_inprocess_run
    from antnav.world.scenario import load_scenario

    folder = out / f"seed-{seed}"
    done = folder / "lives.json"
    if done.is_file() and (folder / "trials.json").is_file() \
            and "extras" in json.loads(done.read_text()):
        return {"seed": seed, "ran": False, "lives": json.loads(done.read_text()),
                "trials": json.loads((folder / "trials.json").read_text())}
    profile = load_profile(profile_name)
    scenario = load_scenario(scenario_name)
    ticks = ticks or scenario.ticks
    swarm, xy, target, winner, writes, turn, speed = followed_run(
        scenario, scenario.robots, ticks, seed, profile)
    run_dir = folder / "run"
    run_dir.mkdir(parents=True, exist_ok=True)
    write_inprocess_run(swarm, run_dir, ticks=ticks, pheromone=False, render=False,
                        profile=profile)
    lives = analyse_run(scenario, profile, xy, target, winner, writes, swarm.world.event_log)
    lives["totals"] = {k: swarm.world.totals()[k] for k in
                       ("collisions", "captures", "monotony", "intact_trails")}
    lives["extras"] = extras(scenario, profile.body.radius, xy, target, turn, speed,
                             swarm.world.event_log, profile.body.min_speed)
    done.write_text(json.dumps(lives, indent=1) + "\n")
    if (folder / "trials.json").is_file():  # an earlier probe's trials of the same run
        return {"seed": seed, "ran": True, "lives": lives,
                "trials": json.loads((folder / "trials.json").read_text())}
    trials = run_trials(run_dir, scenario_name, sets)
    (folder / "trials.json").write_text(json.dumps(trials, indent=1) + "\n")
    return {"seed": seed, "ran": True, "lives": lives, "trials": trials}


def _sum(dicts: Sequence[dict]) -> dict:
    out: dict = {}
    for d in dicts:
        for k, v in d.items():
            if isinstance(v, dict):
                out[k] = _sum([out.get(k, {}), v]) if k in out else _sum([v])
            elif isinstance(v, int | float) and not isinstance(v, bool):
                out[k] = out.get(k, 0) + v
            elif isinstance(v, list) and all(isinstance(a, int) for a in v):
                out[k] = [a + b for a, b in zip(out.get(k, [0] * len(v)), v)]
    return out


def _p(p: float | None) -> str:
    return "—" if p is None else f"{p:.3g}"


def report(result: dict, command: str) -> str:
    seeds = result["seeds"]
    lives = [s["lives"] for s in result["per_seed"]]
    lines = [f"# fig6a: which events rewrite the rules at the obstacle ({result['scenario']}, "
             f"profile `{result['profile']}`)", "",
             f"Pheromone off; seeds {', '.join(map(str, seeds))}; full length. Sums over "
             "seeds unless said.", "", "```bash", command, "```", "",
             "| seed | collisions | captures | monotony | intact trails | share of robot-ticks "
             "behind the obstacle |", "|---|---|---|---|---|---|"]
    for s, lv in zip(seeds, lives):
        t = lv["totals"]
        lines.append(f"| {s} | {t['collisions']} | {t['captures']} | {t['monotony']} | "
                     f"{t['intact_trails']} | {lv['behind_share']:.3f} |")
    ap = _sum([lv["approaches"] for lv in lives])
    q = _sum([lv["approaches_by_quarter"] for lv in lives])
    lines += ["", "## Approaches to the obstacle (stretches behind it) and how they end", "",
              "| ending | approaches | by quarter | median ticks (per-seed medians) |",
              "|---|---|---|---|"]
    for k in ENDINGS:
        med = [lv["approach_median_ticks"][k] for lv in lives
               if lv["approach_median_ticks"][k] is not None]
        lines.append(f"| {k} | {ap.get(k, 0)} | {q.get(k, [0] * 4)} | "
                     f"{', '.join(f'{m:.0f}' for m in med)} |")
    w = _sum([lv["writes"] for lv in lives])
    lines += ["", "## Who overwrites which rules (every generation of the runs)", "",
              "| event | generations | rules written | overwritten rules that had acted | "
              "… acted behind | … taken a robot round | … acted ≤ 20 ticks before a capture |",
              "|---|---|---|---|---|---|---|"]
    for k, row in sorted(w.items()):
        lines.append(f"| {k} | {row['generations']} | {row['rules']} | {row['had acted']} | "
                     f"{row['had acted behind']} | {row['had taken a robot round']} | "
                     f"{row['had acted before a capture']} |")
    lines += ["", "## How rule lives end", "",
              "| lives | count | ended by collision | capture | monotony | several | lived "
              "to the end | median life (ticks) | median ticks from first rounding to end | "
              "median ticks acted |", "|---|---|---|---|---|---|---|---|---|---|"]
    for name in ("acted at all", "acted behind the obstacle", "took a robot round",
                 "acted just before a capture"):
        rows = [lv["lives"][name] for lv in lives]
        e = _sum([r["ended_by"] for r in rows])
        meds = [r["median_life_ticks"] for r in rows if r["median_life_ticks"] is not None]
        aft = [r["median_ticks_after_first_round"] for r in rows
               if r["median_ticks_after_first_round"] is not None]
        act = [r["median_acted"] for r in rows if r["median_acted"] is not None]
        lines.append(f"| {name} | {sum(r['lives'] for r in rows)} | {e.get('collision', 0)} | "
                     f"{e.get('capture', 0)} | {e.get('monotony', 0)} | {e.get('several', 0)} | "
                     f"{e.get('lived to the end', 0)} | "
                     f"{np.median(meds) if meds else float('nan'):.0f} | "
                     f"{np.median(aft) if aft else float('nan'):.0f} | "
                     f"{np.median(act) if act else float('nan'):.0f} |")
    wr = _sum([lv["lives"]["behind ticks by writer"] for lv in lives])
    total = sum(wr.values()) or 1
    lines += ["", "Rule-ticks behind the obstacle by what wrote the acting rule: "
              + ", ".join(f"{k} {v} ({100 * v / total:.0f} %)" for k, v in sorted(wr.items()))
              + ".", ""]
    ex = [lv.get("extras") for lv in lives]
    if all(ex):
        places = _sum([e["collision_places"] for e in ex])
        lines += ["## What else the runs show (mean over seeds, by quarter)", "",
                  "Collisions by the nearest solid (sum): " + ", ".join(
                      f"{k} {v}" for k, v in places.items()) + ".", ""]
        for key, label in (("spinning", "spinning (the last 50 turns sum to 360° or more)"),
                           ("spinning_at_min_speed", "spinning at the minimum speed"),
                           ("at_min_speed", "at the minimum speed"),
                           ("touching", "touching another robot")):
            vals = np.mean([e[key] for e in ex], axis=0)
            lines.append(f"- share of robot-ticks {label}: "
                         + ", ".join(f"{v:.3f}" for v in vals))
        meds = [e["monotony_median_ticks_after_capture"] for e in ex
                if e["monotony_median_ticks_after_capture"] is not None]
        lines += [f"- monotony events that follow a capture (the robot's first monotony after "
                  f"it): {sum(e['monotony_after_a_capture'] for e in ex)}, median ticks after "
                  f"the capture per seed {', '.join(f'{m:.0f}' for m in meds)}", ""]
    pt = result["paired_trials"]
    lines += ["## Frozen rule bases in a world (final against the random ones they started "
              "from, paired per robot)", "",
              "| trials | robots | final captures per robot | random | random sd | median "
              "difference | p (Wilcoxon) |", "|---|---|---|---|---|---|---|"]
    for k, v in pt.items():
        if "final" in v and "robots" in v:
            lines.append(f"| {k} | {v['robots']} | {v['final']:.2f} | {v['random']:.2f} | "
                         f"{v['random_sd']:.2f} | {v['median_difference']:.1f} | "
                         f"{_p(v['p'])} |")
    for k, v in pt.items():
        if "standing still" in v:
            lines.append(f"\n{k}: {v['standing still']} of {v['of']} stand still (their positions "
                         f"over the second half span under {STILL:g} d.u.); mean speed "
                         f"{v['mean speed']:.2f} d.u. a tick, mean |turn| "
                         f"{v['mean abs turn']:.1f}° (second half).")
        elif "robots" not in v:
            lines.append(f"\n{k} per robot: final {v['final']:.2f}, random {v['random']:.2f}.")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python tools/fig6a_learnable.py", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", required=True)
    pr = sub.add_parser("probe", help="runs with every rule life followed, and their trials")
    pr.add_argument("--profile", default="default")
    pr.add_argument("--scenario", default="fig6a")
    pr.add_argument("--seeds", default="330-334")
    pr.add_argument("--ticks", type=int, default=None, help="default: the scenario's")
    pr.add_argument("--sets", default="solo,leg,wall", help="which world trials (default "
                    "%(default)s)")
    pr.add_argument("--out", type=Path, required=True)
    tr = sub.add_parser("trials", help="the world trials of finished run folders, paired")
    tr.add_argument("runs", nargs="+", type=Path, help="run folders (summary.json, rules.npz)")
    tr.add_argument("--scenario", default=None, help="the runs' arena, NAME or FILE (default: "
                    "the built-in each run's summary names)")
    tr.add_argument("--sets", default="solo,leg,wall", help="which trials (default "
                    "%(default)s)")
    tr.add_argument("--out", type=Path, default=None, help="write the results as JSON here")
    st = sub.add_parser("stage", help="the declared stage's figures and rule, from a "
                        "calibrate --tables table3 folder")
    st.add_argument("folder", type=Path, help="calibrate's --out")
    st.add_argument("--variants", required=True,
                    help="the variants' names in the declared order, comma-separated")
    st.add_argument("--no-solo", action="store_true", help="skip the solo trials")
    args = p.parse_args(argv)
    command = "python tools/fig6a_learnable.py " + " ".join(argv if argv is not None
                                                            else sys.argv[1:])
    if args.command == "stage":
        names = ["base", *(n.strip() for n in args.variants.split(",")
                           if n.strip() and n.strip() != "base")]
        rows = stage_rows(args.folder, names, solo=not args.no_solo)
        (args.folder / "stage.json").write_text(json.dumps(rows, indent=1) + "\n")
        text = stage_report(rows, command)
        (args.folder / "stage.md").write_text(text)
        print(text)
        return 0
    if args.command == "trials":
        tests = []
        for run in args.runs:
            sets = tuple(x.strip() for x in args.sets.split(",") if x.strip())
            cache = run / f"world-trials-{'-'.join(sets)}.json"
            if cache.is_file():
                tests.append(json.loads(cache.read_text()))
                continue
            test = run_trials(run, args.scenario, sets)
            cache.write_text(json.dumps(test, indent=1) + "\n")
            tests.append(test)
        result = {"runs": [str(r) for r in args.runs], "paired": paired_trials(tests)}
        text = json.dumps(result, indent=1)
        if args.out:
            args.out.write_text(text + "\n")
        print(text)
        return 0
    try:
        seeds = parse_seeds(args.seeds)
    except ValueError as exc:
        p.error(str(exc))
    args.out.mkdir(parents=True, exist_ok=True)
    per_seed = []
    for seed in seeds:
        started = time.perf_counter()
        res = probe_seed(args.scenario, seed, args.profile, args.ticks, args.out,
                         tuple(x.strip() for x in args.sets.split(",") if x.strip()))
        print(f"seed {seed}: " + (f"ran in {time.perf_counter() - started:.0f} s"
                                  if res["ran"] else "on disk"), file=sys.stderr)
        per_seed.append(res)
    result = {"scenario": args.scenario, "profile": args.profile, "seeds": seeds,
              "per_seed": per_seed,
              "paired_trials": paired_trials([s["trials"] for s in per_seed])}
    (args.out / "learnable.json").write_text(json.dumps(result, indent=1) + "\n")
    (args.out / "findings.md").write_text(report(result, command))
    print(f"wrote {args.out / 'findings.md'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
