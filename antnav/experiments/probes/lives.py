"""Rule lives: every rule slot of a run followed from the tick it was written to the tick it
is written again, how it acted behind the obstacle, and which evolution event ended it.

Behind the obstacle is within NEAR of it with the straight line to the current target
crossing it. A stretch of consecutive ticks behind is an *approach*; it ends **round** (the
next tick has the target in sight, no collision in the stretch), in a **collision**, in
**monotony**, or **backed off** (out of NEAR with the line still crossing).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from antnav.base.settings import Profile
from antnav.swarm import Swarm
from antnav.world import sensing
from antnav.world.scenario import Scenario

from .arena import Arena, behind, nearest_is_wall, spinning

EVENTS = ("collision", "capture", "monotony")
BEFORE_CAPTURE = 20  # ticks: the rules that acted this close before a capture "captured"
ENDINGS = ("round", "collision", "monotony", "backed off", "run ended")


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


Write = tuple[int, int, tuple[str, ...], list[int]]  # tick, robot, event kinds, slots
EventLog = Sequence[tuple[int, int, str]]  # the world's: tick, robot, kind


def followed_run(scenario: Scenario, robots: int, ticks: int, seed: int, profile: Profile,
                 ) -> tuple[Swarm, np.ndarray, np.ndarray, np.ndarray, list[Write], np.ndarray,
                            np.ndarray]:
    """One pheromone-off run (antnav.Swarm, as every in-process run) with, every tick and
    robot, the pose at the tick's start, the current target and the slot that acted, and
    every write of a rule: (swarm, xy (T, R, 2), target (T, R), winner (T, R), writes:
    list of (tick, robot, event kinds, slots), turn (T, R), speed (T, R): the command and
    the speed it was given at)."""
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


TOUCH_GAP = 5.0  # d.u.: two rims this close are touching


def extras(arena: Arena, xy: np.ndarray, target: np.ndarray, turn: np.ndarray,
           speed: np.ndarray, event_log: EventLog, min_speed: float) -> dict:
    """What else the run shows, per quarter where it moves: where collisions happen (the
    nearest solid a wall or the obstacle, and at the obstacle with the target beyond it);
    the share of robot-ticks spinning (the circling test's window) and at the minimum speed;
    touching another robot; the ticks from a capture to the next monotony."""
    ticks, robots = target.shape
    radius = arena.radius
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
        if nearest_is_wall(arena, x, y)[0]:
            places["wall"] += 1
        else:
            places["obstacle"] += 1
            tx, ty = arena.targets[int(target[at, r])]
            if sensing.lines_blocked(arena.geometry, [x], [y], [tx], [ty])[0]:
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
    out: dict[str, dict] = {}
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


def write_counts(writes: Sequence[Write], lives: Sequence[Life]) -> dict:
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


def analyse_run(scenario: Scenario, profile: Profile, xy: np.ndarray, target: np.ndarray,
                winner: np.ndarray, writes: Sequence[Write], event_log: EventLog) -> dict:
    """Approaches to the obstacle and their endings; the rule lives and what ended them."""
    ticks, robots = target.shape
    inside, blocked = behind(Arena.of(scenario, profile.world), xy, target)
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


