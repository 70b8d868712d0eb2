"""Explain Table 3 (docs/research/table3-probe.md): where fig6a's robots spend their time,
which rules win there, what the light sensors read behind the obstacle, and the learning test
of the runs.

    python tools/fig6a_probe.py --profile default --seeds 1-5 --ticks 40000 --out DIR
    python tools/fig6a_probe.py --profile default --seeds 1-3 --ticks 13333 --out DIR \\
        --override body.light_blocked=true --scenario my_arena.toml

Pheromone-off arm only (there is no option for the other arm), seeds below 100 only. Each
seed runs in-process with the same components and order as antnav.launcher.inprocess (a test
checks the totals are identical) while the probe records, every tick and robot, the pose, the
current target, the competition's inputs (6 front IR, 8 light readings) and the turn and
speed step commanded. It writes into DIR:

- ``seed-S/run/``: the run folder launch.py --inprocess writes (summary.json, events.csv,
  trails.csv, rules.npz, ...) and learning.json (antnav.experiments.learning.examine_run);
  ``seed-S/trace.npz`` the recording. A seed whose files are there for the same scenario,
  ticks and profile values is not run again (the analysis is).
- ``occupancy.png``: robot centres over the arena (all robots, all ticks, mean over seeds),
  and the first and last quarter of the run;
- ``probe.json``: every figure below; ``findings.md``: the same as tables, with the command.

Per seed: the events (where and when; collisions at a wall or the obstacle), what follows
each capture (an intact trail, or the collision or monotony that broke it), the pace and the
commands the winners gave; time per region, spinning (the legacy circling test's window and
threshold) and beside other robots; per situation of the last quarter, the winners of the
final and of the starting rule bases on the readings met there; the light readings behind
the obstacle; the learning test; and the shortest routes a trail can take in the arena.

Regions (robot centre; the first that applies): near a target (within 100 d.u. of its
centre), near an obstacle (within 100 of the rectangle), along a wall (within 100 of a wall),
the open. For the rules, finer situations use the current target too: near a target heading
for it or just leaving it; near the obstacle with the target in sight; along the walls; the
open middle (a partition, in that order); and, overlapping them, behind the obstacle (within
100 of it, nearer one target, the line from the centre to the current target crossing it).

A "seeking" turn is the steering diagnostic's (world/sim.py): with the target more than 15
degrees off the heading, a turn towards it (+ turn is clockwise).
"""

from __future__ import annotations

import argparse
import heapq
import json
import math
import sys
import time
import tomllib
from collections.abc import Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

NEAR = 100.0  # d.u.: "within 100 d.u." of a wall, the obstacle, a target
CELL = 10.0  # d.u.: occupancy map cells
STEERING_CONE = 15.0  # degrees, as world.sim.STEERING_CONE
# The legacy circling test's window and threshold (antnav/base/settings/brain.py): moving in
# circles.
SPIN_WINDOW = 50
SPIN_DEGREES = 360.0
TRACE_FILE = "trace.npz"
META_FILE = "meta.json"
MAX_SEED = 99  # seeds 100 and above are reserved for independent checks

REGIONS = ("target", "obstacle", "wall", "open")


# -- the command line -------------------------------------------------------------------


def parse_seeds(text: str) -> list[int]:
    """``1-5``, ``1,3,4`` or ``2``: the seeds, each 1..99 (100 and above are reserved)."""
    seeds: list[int] = []
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        lo, _, hi = part.partition("-")
        try:
            a, b = int(lo), int(hi or lo)
        except ValueError:
            raise ValueError(f"--seeds {text!r}: expected e.g. 1-5 or 1,2,3") from None
        if a > b:
            raise ValueError(f"--seeds {text!r}: {a}-{b} is an empty range")
        seeds += range(a, b + 1)
    if not seeds:
        raise ValueError(f"--seeds {text!r}: no seed")
    bad = [s for s in seeds if not 1 <= s <= MAX_SEED]
    if bad:
        raise ValueError(f"--seeds {text!r}: seed {bad[0]} not in 1..{MAX_SEED} (seeds 100 and "
                         "above are reserved for independent checks)")
    return sorted(set(seeds))


def parse_override(text: str) -> tuple[str, str, object]:
    """``table.key=value`` with the value read as TOML (``true``, ``1500``, ``"parents"``);
    a bare word that is not TOML is taken as a string."""
    name, sep, raw = text.partition("=")
    table, dot, key = name.strip().partition(".")
    if not sep or not dot or not table or not key:
        raise ValueError(f"--override {text!r}: expected table.key=value, e.g. "
                         "body.light_blocked=true")
    raw = raw.strip()
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return table, key, value


def overrides_dict(items: Iterable[str]) -> dict:
    out: dict[str, dict] = {}
    for item in items:
        table, key, value = parse_override(item)
        out.setdefault(table, {})[key] = value
    return out


# -- geometry (pure) --------------------------------------------------------------------


def wall_distance(width: float, height: float, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.minimum(np.minimum(x, width - x), np.minimum(y, height - y))


def rect_distance(rects: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """(N,) distance from each point to the nearest rectangle of ``rects`` (M, 4); 0 inside;
    inf when there is none."""
    x = np.asarray(x, dtype=float)[:, None]
    y = np.asarray(y, dtype=float)[:, None]
    if len(rects) == 0:
        return np.full(x.shape[0], np.inf)
    dx = np.maximum(np.maximum(rects[:, 0] - x, x - rects[:, 2]), 0.0)
    dy = np.maximum(np.maximum(rects[:, 1] - y, y - rects[:, 3]), 0.0)
    return np.hypot(dx, dy).min(axis=1)


def segments_cross(rects: np.ndarray, x: np.ndarray, y: np.ndarray, tx: np.ndarray,
                   ty: np.ndarray) -> np.ndarray:
    """(N,) whether the segment from (x, y) to (tx, ty) crosses any rectangle (slab method)."""
    x, y = np.asarray(x, float)[:, None], np.asarray(y, float)[:, None]
    vx, vy = np.asarray(tx, float)[:, None] - x, np.asarray(ty, float)[:, None] - y
    if len(rects) == 0:
        return np.zeros(x.shape[0], dtype=bool)
    with np.errstate(divide="ignore", invalid="ignore"):
        ix = 1.0 / np.where(np.abs(vx) < 1e-12, 1e-12, vx)
        iy = 1.0 / np.where(np.abs(vy) < 1e-12, 1e-12, vy)
        ax, bx = (rects[:, 0] - x) * ix, (rects[:, 2] - x) * ix
        ay, by = (rects[:, 1] - y) * iy, (rects[:, 3] - y) * iy
    t_near = np.maximum(np.minimum(ax, bx), np.minimum(ay, by))
    t_far = np.minimum(np.maximum(ax, bx), np.maximum(ay, by))
    return ((t_near <= t_far) & (t_far >= 0.0) & (t_near <= 1.0)).any(axis=1)


def region_codes(width: float, height: float, rects: np.ndarray, targets: np.ndarray,
                 x: np.ndarray, y: np.ndarray, near: float = NEAR) -> np.ndarray:
    """Index into REGIONS per point: target > obstacle > wall > open (the first that applies)."""
    x, y = np.asarray(x, float).ravel(), np.asarray(y, float).ravel()
    code = np.full(x.shape, REGIONS.index("open"), dtype=np.int8)
    code[wall_distance(width, height, x, y) <= near] = REGIONS.index("wall")
    code[rect_distance(rects, x, y) <= near] = REGIONS.index("obstacle")
    dt = np.hypot(x[:, None] - targets[:, 0], y[:, None] - targets[:, 1]).min(axis=1)
    code[dt <= near] = REGIONS.index("target")
    return code


def bearing_off(x, y, heading, tx, ty) -> np.ndarray:
    """Degrees from the heading to the target, in [-180, 180): + the target is to the left."""
    bearing = np.degrees(np.arctan2(np.asarray(ty) - y, np.asarray(tx) - x))
    return (bearing - np.asarray(heading) + 180.0) % 360.0 - 180.0


def seeking(off: np.ndarray, turn: np.ndarray, cone: float = STEERING_CONE) -> np.ndarray:
    """Per sample: 1 a turn towards the target, 0 not, -1 the target within the cone (not
    counted), as the world's steering diagnostic (+ turn is clockwise, i.e. to the right)."""
    off, turn = np.asarray(off, float), np.asarray(turn, float)
    toward = ((off > 0) & (turn < 0)) | ((off < 0) & (turn > 0))
    return np.where(np.abs(off) > cone, toward.astype(np.int8), np.int8(-1))


def share(flags: np.ndarray) -> float | None:
    counted = flags[flags >= 0]
    return round(float(counted.mean()), 3) if counted.size else None


# -- shortest routes (pure): what a trail measures at best ------------------------------


def inflated_polygon(rect: Sequence[float], r: float, per_arc: int = 8) -> np.ndarray:
    """A convex polygon containing the rectangle grown by ``r`` (rounded corners): vertices on
    arcs of radius r / cos(half step), so its edges stay outside the rounded shape."""
    x0, y0, x1, y1 = rect
    corners = ((x1, y0, -90.0), (x1, y1, 0.0), (x0, y1, 90.0), (x0, y0, 180.0))
    step = 90.0 / per_arc
    rr = r / math.cos(math.radians(step / 2))
    pts = []
    for cx, cy, start in corners:
        for k in range(per_arc):
            a = math.radians(start + step * (k + 0.5))
            pts.append((cx + rr * math.cos(a), cy + rr * math.sin(a)))
    return np.array(pts)


def _enters(poly: list[tuple[float, float, float, float]], px: float, py: float, qx: float,
            qy: float, eps: float = 1e-7) -> bool:
    """Whether the segment p-q passes through the open interior of a convex polygon, given as
    its edges (ax, ay, nx, ny): a point on each and its outward normal (Cyrus-Beck)."""
    dx, dy = qx - px, qy - py
    t0, t1 = 0.0, 1.0
    for ax, ay, nx, ny in poly:
        num = nx * (ax - px) + ny * (ay - py) - eps  # strictly inside: n . (x - a) < -eps
        den = nx * dx + ny * dy
        if abs(den) < 1e-12:
            if num <= 0:
                return False
            continue
        t = num / den
        if den > 0:
            t1 = min(t1, t)
        else:
            t0 = max(t0, t)
        if t0 >= t1:
            return False
    return t1 - t0 > 1e-9


def _edges(poly: np.ndarray) -> list[tuple[float, float, float, float]]:
    """A CCW polygon's edges as (a point, the outward normal)."""
    out = []
    for i in range(len(poly)):
        (ax, ay), (bx, by) = poly[i].tolist(), poly[(i + 1) % len(poly)].tolist()
        out.append((ax, ay, by - ay, ax - bx))
    return out


def geodesic(p: Sequence[float], q: Sequence[float], polys: Sequence[np.ndarray],
             ) -> tuple[float, list[np.ndarray]]:
    """The shortest path from p to q around convex polygons (a visibility graph)."""
    nodes = [(float(p[0]), float(p[1])), (float(q[0]), float(q[1]))]
    for poly in polys:
        nodes += [tuple(v) for v in poly.tolist()]
    edges = [_edges(poly) for poly in polys]
    n = len(nodes)

    def clear(i: int, j: int) -> bool:
        (px, py), (qx, qy) = nodes[i], nodes[j]
        return not any(_enters(e, px, py, qx, qy) for e in edges)

    best = [math.inf] * n
    prev = [-1] * n
    best[0] = 0.0
    heap = [(0.0, 0)]
    done = [False] * n
    while heap:
        d, i = heapq.heappop(heap)
        if done[i]:
            continue
        done[i] = True
        if i == 1:
            break
        for j in range(n):
            if not done[j]:
                nd = d + math.dist(nodes[i], nodes[j])
                if nd < best[j] and clear(i, j):
                    best[j], prev[j] = nd, i
                    heapq.heappush(heap, (nd, j))
    path, i = [], 1
    while i != -1:
        path.append(np.array(nodes[i]))
        i = prev[i]
    return best[1], path[::-1]


def _point_along(path: list[np.ndarray], s: float) -> np.ndarray:
    for a, b in zip(path, path[1:]):
        seg = float(np.hypot(*(b - a)))
        if s <= seg:
            return a + (b - a) * (s / seg if seg else 0.0)
        s -= seg
    return path[-1]


def optimum_legs(targets: Sequence[Sequence[float]], rects: Sequence[Sequence[float]],
                 radius: float, capture_radius: float, cycles: int = 4) -> dict:
    """Shortest legs of the capture cycle for a robot centre keeping ``radius`` from every
    obstacle: target centre to target centre, and capture to capture (a capture the centre
    entering the capture circle, as world/sim.py; the next leg starts where it entered),
    in the steady cycle."""
    polys = [inflated_polygon(r, radius) for r in rects]
    t = [np.asarray(v, float) for v in targets]
    k = len(t)
    centre = [geodesic(t[i], t[(i + 1) % k], polys)[0] for i in range(k)]
    at = t[0]
    legs: list[float] = []
    for _ in range(cycles):
        legs = []
        for i in range(k):
            length, path = geodesic(at, t[(i + 1) % k], polys)
            legs.append(max(0.0, length - capture_radius))
            at = _point_along(path, length - capture_radius) if length > capture_radius else at
    return {"target_to_target": [round(v, 1) for v in centre],
            "target_to_target_mean": round(float(np.mean(centre)), 1),
            "capture_to_capture": [round(v, 1) for v in legs],
            "capture_to_capture_mean": round(float(np.mean(legs)), 1),
            "straight_line": [round(float(np.hypot(*(t[(i + 1) % k] - t[i]))), 1)
                              for i in range(k)]}


# -- the run, recorded -------------------------------------------------------------------


@dataclass
class Trace:
    """Every tick and robot: the pose at the start of the tick, the current target, the
    competition's inputs (front IR then light) and the command the winner gave."""

    xy: np.ndarray  # (T, R, 2) float64
    heading: np.ndarray  # (T, R) float64, degrees
    target: np.ndarray  # (T, R) int8
    inputs: np.ndarray  # (T, R, ro + ra) int16
    turn: np.ndarray  # (T, R) int8, degrees, + clockwise
    speed: np.ndarray  # (T, R) int8, speed step
    events: np.ndarray  # (E, 3) int64: tick, robot, kind index into EVENT_KINDS
    trails: np.ndarray  # (K, 3) float64: tick, robot, length

    def save(self, path: Path) -> None:
        np.savez_compressed(path, **{k: getattr(self, k) for k in self.__dataclass_fields__})

    @classmethod
    def load(cls, path: Path) -> Trace:
        with np.load(path) as f:
            return cls(**{k: f[k] for k in cls.__dataclass_fields__})


EVENT_KINDS = ("collision", "capture", "monotony", "contact")


def probe_run(scenario, robots: int, ticks: int, seed: int, profile):
    """One pheromone-off run, stepped as every in-process run is (antnav.Swarm), and its
    trace recorded tick by tick by an observer: (the swarm after its run, Trace)."""
    from antnav.swarm import Swarm

    swarm = Swarm(scenario, robots, seed, False, profile, ticks=ticks)
    genes = profile.brain.ro_genes + profile.brain.ra_genes
    xy = np.zeros((ticks, robots, 2), np.float64)
    heading = np.zeros((ticks, robots), np.float64)
    target = np.zeros((ticks, robots), np.int8)
    inputs = np.zeros((ticks, robots, genes), np.int16)
    turn = np.zeros((ticks, robots), np.int8)
    speed = np.zeros((ticks, robots), np.int8)

    def record(s: Swarm) -> None:  # after each tick: what that tick sensed and did
        t = s.tick - 1
        senses = list(s.senses.values())
        xy[t] = [(c.x, c.y) for c in senses]
        heading[t] = [c.heading for c in senses]
        target[t] = [c.target for c in senses]
        inputs[t] = s.inputs
        turn[t] = [s.acts[c.robot].turn for c in senses]
        speed[t] = [s.acts[c.robot].speed_step for c in senses]

    swarm.observe(record)
    swarm.run(ticks)
    world = swarm.world
    kind = {k: i for i, k in enumerate(EVENT_KINDS)}
    events = np.array([(t, r, kind[k]) for t, r, k in world.event_log],
                      dtype=np.int64).reshape(-1, 3)
    trails = np.array(world.trail_log, dtype=np.float64).reshape(-1, 3)
    return swarm, Trace(xy, heading, target, inputs, turn, speed, events, trails)


@dataclass(frozen=True)
class Job:
    scenario: str  # a built-in name or a file path
    seed: int
    ticks: int
    robots: int
    profile: str
    overrides: dict
    out: Path


def _meta(job: Job, profile) -> dict:
    return {"scenario": job.scenario, "seed": job.seed, "ticks": job.ticks,
            "robots": job.robots, "profile": profile.name, "overrides": job.overrides,
            "values_hash": profile.values_hash(), "pheromone": False}


def build_profile(name: str, overrides: dict):
    from antnav.base.settings import apply_overrides, load_profile

    profile = load_profile(name)
    if overrides:
        label = ",".join(f"{t}.{k}={v}" for t, kv in overrides.items() for k, v in kv.items())
        profile = apply_overrides(profile, overrides, name=f"{profile.name}+{label}")
    return profile


def run_seed(job: Job) -> tuple[int, float, bool]:
    """Run (unless already on disk for the same values), write the run folder, the trace and
    the learning test. (seed, seconds, ran)."""
    from antnav.experiments.learning import examine_run
    from antnav.launcher.outputs import write_inprocess_run
    from antnav.world.scenario import load_scenario

    profile = build_profile(job.profile, job.overrides)
    folder = job.out / f"seed-{job.seed}"
    meta = _meta(job, profile)
    meta_path = folder / META_FILE
    run_dir = folder / "run"
    if meta_path.is_file() and json.loads(meta_path.read_text()) == meta \
            and (folder / TRACE_FILE).is_file() and (run_dir / "learning.json").is_file():
        return job.seed, 0.0, False
    started = time.perf_counter()
    scenario = load_scenario(job.scenario)
    run, trace = probe_run(scenario, job.robots, job.ticks, job.seed, profile)
    run_dir.mkdir(parents=True, exist_ok=True)
    write_inprocess_run(run, run_dir, ticks=job.ticks, pheromone=False, render=False,
                        profile=profile)
    trace.save(folder / TRACE_FILE)
    examine_run(run_dir)
    meta_path.write_text(json.dumps(meta, indent=1) + "\n")
    return job.seed, time.perf_counter() - started, True


# -- analyses ----------------------------------------------------------------------------


@dataclass
class Arena:
    width: float
    height: float
    rects: np.ndarray  # (M, 4)
    targets: np.ndarray  # (K, 2)
    radius: float
    capture_radius: float

    @classmethod
    def of(cls, scenario, world_config) -> Arena:
        return cls(scenario.width, scenario.height,
                   np.array([[o.x0, o.y0, o.x1, o.y1] for o in scenario.obstacles],
                            float).reshape(-1, 4),
                   np.array([[t.x, t.y] for t in scenario.targets], float).reshape(-1, 2),
                   world_config.body.radius, world_config.capture_radius)

    def free_area_shares(self, step: float = 2.0) -> dict[str, float]:
        """The share of the space a robot centre can occupy (radius from walls and obstacles)
        that each region covers: what uniform occupancy would give."""
        r = self.radius
        xs = np.arange(r + step / 2, self.width - r, step)
        ys = np.arange(r + step / 2, self.height - r, step)
        gx, gy = (a.ravel() for a in np.meshgrid(xs, ys))
        ok = rect_distance(self.rects, gx, gy) >= r
        code = region_codes(self.width, self.height, self.rects, self.targets, gx[ok], gy[ok])
        return {name: round(float((code == i).mean()), 3) for i, name in enumerate(REGIONS)}


def quarter_slices(ticks: int) -> dict[str, slice]:
    q = ticks // 4
    return {"all": slice(0, ticks), "first quarter": slice(0, q),
            "last quarter": slice(ticks - q, ticks)}


def spinning(turn: np.ndarray, window: int = SPIN_WINDOW,
             threshold: float = SPIN_DEGREES) -> np.ndarray:
    """(T, R): the turns of the last ``window`` ticks (this one included) sum to at least
    ``threshold`` degrees either way: what the brain's circling test (window 50, 360 degrees;
    off in the default profile) would call moving in circles."""
    c = np.cumsum(np.asarray(turn, float), axis=0)
    out = np.zeros(turn.shape, dtype=bool)
    if len(turn) >= window:
        prev = np.vstack([np.zeros((1,) + turn.shape[1:]), c[:-window]])
        out[window - 1:] = np.abs(c[window - 1:] - prev) >= threshold
    return out


def occupancy(arena: Arena, trace: Trace) -> dict:
    """Time shares per region, per period (and the share of each region's ticks spent
    spinning); the occupancy histograms (cells of CELL)."""
    ticks = trace.xy.shape[0]
    nx, ny = int(math.ceil(arena.width / CELL)), int(math.ceil(arena.height / CELL))
    spin = spinning(trace.turn)
    out: dict = {"shares": {}, "spinning": {}, "maps": {}}
    for name, sl in quarter_slices(ticks).items():
        x = trace.xy[sl, :, 0].astype(float).ravel()
        y = trace.xy[sl, :, 1].astype(float).ravel()
        code = region_codes(arena.width, arena.height, arena.rects, arena.targets, x, y)
        out["shares"][name] = {r: float((code == i).mean()) for i, r in enumerate(REGIONS)}
        sp = spin[sl].ravel()
        out["spinning"][name] = {"all": float(sp.mean()),
                                 **{r: float(sp[code == i].mean()) if (code == i).any()
                                    else None for i, r in enumerate(REGIONS)}}
        h, _, _ = np.histogram2d(y, x, bins=(ny, nx), range=((0, ny * CELL), (0, nx * CELL)))
        out["maps"][name] = h / max(1, x.size)
    return out


def event_places(arena: Arena, trace: Trace) -> dict:
    """Where events happen: collisions at a wall or an obstacle (whichever is nearer), every
    kind by region and by quarter."""
    ticks, robots = trace.xy.shape[:2]
    ev = trace.events
    res: dict = {}
    if len(ev) == 0:
        return res
    after = np.minimum(ev[:, 0] + 1, ticks - 1)  # the position the event was detected at
    x = trace.xy[after, ev[:, 1], 0].astype(float)
    y = trace.xy[after, ev[:, 1], 1].astype(float)
    code = region_codes(arena.width, arena.height, arena.rects, arena.targets, x, y)
    quarter = np.minimum(ev[:, 0] * 4 // ticks, 3)
    for k, kind in enumerate(EVENT_KINDS):
        mine = ev[:, 2] == k
        res[kind] = {"total": int(mine.sum()),
                     "by_quarter": [int((mine & (quarter == q)).sum()) for q in range(4)],
                     "by_region": {r: int((mine & (code == i)).sum())
                                   for i, r in enumerate(REGIONS)}}
    col = ev[:, 2] == EVENT_KINDS.index("collision")
    at_wall = wall_distance(arena.width, arena.height, x, y) <= rect_distance(arena.rects, x, y)
    res["collision"]["at_wall"] = int((col & at_wall).sum())
    res["collision"]["at_obstacle"] = int((col & ~at_wall).sum())
    # At the obstacle, was the current target beyond it (the line to it crossing it)?
    cur = trace.target[ev[:, 0], ev[:, 1]].astype(int)
    beyond = segments_cross(arena.rects, x, y, arena.targets[cur, 0], arena.targets[cur, 1])
    res["collision"]["at_obstacle_target_beyond"] = int((col & ~at_wall & beyond).sum())
    return res


def leg_fates(arena: Arena, trace: Trace) -> dict:
    """What follows each capture (but a robot's last): the next capture with nothing between
    (an intact trail), or what broke the trail first: a collision at a wall, at the obstacle,
    or monotony; with the ticks from the capture to it (median)."""
    ticks = trace.xy.shape[0]
    ev = trace.events
    col, cap, mono = (EVENT_KINDS.index(k) for k in ("collision", "capture", "monotony"))
    fates: dict[str, list[int]] = {"intact": [], "collision at a wall": [],
                                   "collision at the obstacle": [], "monotony": []}
    for r in np.unique(ev[:, 1]) if len(ev) else []:
        mine = ev[(ev[:, 1] == r) & (ev[:, 2] != EVENT_KINDS.index("contact"))]
        for i in np.nonzero(mine[:, 2] == cap)[0]:
            later = mine[i + 1:]
            if not len(later) or not (later[:, 2] == cap).any():
                continue  # the robot's last capture: no leg to judge
            t, kind = int(later[0, 0]), int(later[0, 2])
            dt = t - int(mine[i, 0])
            if kind == cap:
                fates["intact"].append(dt)
            elif kind == mono:
                fates["monotony"].append(dt)
            elif kind == col:
                at = min(t + 1, ticks - 1)
                x, y = trace.xy[at, r]
                wall = wall_distance(arena.width, arena.height, np.array([x]), np.array([y]))
                if wall[0] <= rect_distance(arena.rects, np.array([x]), np.array([y]))[0]:
                    fates["collision at a wall"].append(dt)
                else:
                    fates["collision at the obstacle"].append(dt)
    return {k: {"legs": len(v), "median_ticks": float(np.median(v)) if v else None}
            for k, v in fates.items()}


def company(trace: Trace, radius: float, ir_range: float, touch_gap: float = 5.0,
            long_episode: int = 500) -> dict:
    """How much of its time a robot spends beside another: within IR reach (centres closer
    than 2 radii + ir_range, so the other robot can be read), touching (rims within
    ``touch_gap``), per quarter; and the share of touching time in episodes (a pair touching
    without a break) of ``long_episode`` ticks or more."""
    xy = trace.xy
    ticks, robots = xy.shape[:2]
    if robots < 2:
        return {}
    d = np.hypot(xy[:, :, None, 0] - xy[:, None, :, 0], xy[:, :, None, 1] - xy[:, None, :, 1])
    d[:, np.arange(robots), np.arange(robots)] = np.inf
    nearest = d.min(axis=2)
    reach = nearest < 2 * radius + ir_range
    touch = nearest < 2 * radius + touch_gap
    q = ticks // 4
    total = long = 0
    for a in range(robots):
        for b in range(a + 1, robots):
            t = (d[:, a, b] < 2 * radius + touch_gap).astype(int)
            edges = np.diff(np.concatenate([[0], t, [0]]))
            lengths = np.nonzero(edges == -1)[0] - np.nonzero(edges == 1)[0]
            total += int(lengths.sum())
            long += int(lengths[lengths >= long_episode].sum())
    return {"in_reach": [round(float(reach[i * q:(i + 1) * q].mean()), 3) for i in range(4)],
            "touching": [round(float(touch[i * q:(i + 1) * q].mean()), 3) for i in range(4)],
            "in_reach_all": round(float(reach.mean()), 3),
            "touching_all": round(float(touch.mean()), 3),
            "touching_in_long_episodes": round(long / total, 3) if total else None}


def commands(trace: Trace) -> dict:
    """What the winning rules commanded, per quarter: the share of ticks with a full turn
    (|turn| = 15, the largest), no turn, and a speed decrease."""
    q = len(trace.turn) // 4
    parts = [slice(i * q, (i + 1) * q) for i in range(4)]
    a = np.abs(trace.turn.astype(int))
    return {"full_turn": [round(float((a[p] == a.max()).mean()), 3) for p in parts],
            "no_turn": [round(float((a[p] == 0).mean()), 3) for p in parts],
            "mean_abs_turn": [round(float(a[p].mean()), 2) for p in parts],
            "slow_down": [round(float((trace.speed[p] < 0).mean()), 3) for p in parts]}


def speed_by_quarter(trace: Trace) -> list[float]:
    """Path per tick (d.u.) in each quarter, all robots: the robots' real pace."""
    steps = np.hypot(*np.diff(trace.xy, axis=0).transpose(2, 0, 1))
    steps = np.where(steps > 8.0, 0.0, steps)  # a retrace jump is no pace (max_speed is 4)
    q = len(steps) // 4
    return [round(float(steps[i * q:(i + 1) * q].mean()), 3) for i in range(4)]


def capture_legs(trace: Trace) -> dict:
    """Between consecutive captures of a robot: ticks and path length (positions' steps; a
    retrace counts its straight jump), and how many of them were intact (trails.csv)."""
    ticks, robots = trace.xy.shape[:2]
    ev = trace.events
    steps = np.hypot(*np.diff(trace.xy.astype(float), axis=0).transpose(2, 0, 1))  # (T-1, R)
    odo = np.vstack([np.zeros((1, robots)), np.cumsum(steps, axis=0)])
    legs_t, legs_d = [], []
    for r in range(robots):
        caps = ev[(ev[:, 1] == r) & (ev[:, 2] == EVENT_KINDS.index("capture")), 0]
        at = np.minimum(caps + 1, ticks - 1)
        legs_t += np.diff(caps).tolist()
        legs_d += np.diff(odo[at, r]).tolist()
    lengths = trace.trails[:, 2] if len(trace.trails) else np.zeros(0)
    when = trace.trails[:, 0] if len(trace.trails) else np.zeros(0)
    return {"legs": len(legs_t),
            "first_intact_tick": int(when.min()) if len(when) else None,
            "intact_before_15000": int((when < 15000).sum()),
            "leg_ticks_median": float(np.median(legs_t)) if legs_t else None,
            "leg_length_median": float(np.median(legs_d)) if legs_d else None,
            "leg_length_mean": float(np.mean(legs_d)) if legs_d else None,
            "intact": int(len(lengths)),
            "intact_length_mean": float(lengths.mean()) if len(lengths) else None,
            "intact_lengths": [round(float(v), 1) for v in lengths]}


def situations(arena: Arena, trace: Trace, sl: slice) -> dict[str, np.ndarray]:
    """Boolean masks (T', R) over the ticks of ``sl``: the finer situations for the rules."""
    x = trace.xy[sl, :, 0].astype(float)
    y = trace.xy[sl, :, 1].astype(float)
    cur = trace.target[sl].astype(int)
    shape = x.shape
    xf, yf = x.ravel(), y.ravel()
    tx, ty = arena.targets[cur.ravel(), 0], arena.targets[cur.ravel(), 1]
    dt = np.hypot(xf[:, None] - arena.targets[:, 0], yf[:, None] - arena.targets[:, 1])
    nearest = dt.argmin(axis=1)
    near_target = dt.min(axis=1) <= NEAR
    by_obstacle = rect_distance(arena.rects, xf, yf) <= NEAR
    near_obstacle = by_obstacle & ~near_target
    blocked = segments_cross(arena.rects, xf, yf, tx, ty)
    wall = (wall_distance(arena.width, arena.height, xf, yf) <= NEAR) & ~near_target \
        & ~near_obstacle
    out: dict[str, np.ndarray] = {}
    k = len(arena.targets)
    for i in range(k):
        here = near_target & (nearest == i)
        out[f"near T{i + 1}, heading for it"] = (here & (cur.ravel() == i)).reshape(shape)
        out[f"near T{i + 1}, just left it"] = (here & (cur.ravel() != i)).reshape(shape)
    for i in range(k if len(arena.rects) else 0):
        for j in range(k):
            if i != j:
                # Overlaps the near-target rows: the targets stand within 100 of it.
                m = by_obstacle & blocked & (nearest == i) & (cur.ravel() == j)
                out[f"behind the obstacle on T{i + 1}'s side, T{j + 1} beyond"] = \
                    m.reshape(shape)
    if len(arena.rects):
        out["near the obstacle, target in sight"] = (near_obstacle & ~blocked).reshape(shape)
    out["along the walls"] = wall.reshape(shape)
    out["open middle"] = (~near_target & ~near_obstacle & ~wall).reshape(shape)
    return out


@dataclass
class Bases:
    """Rule bases as arrays for the competition: (R, P, G) antecedents, (R, P) turns, speeds,
    RO, RA genes; the weights of eq. 1 with CR = CA = 1."""

    antecedents: np.ndarray
    turn: np.ndarray
    speed: np.ndarray
    ro_genes: int
    w_o: float
    w_a: float


def bases_from(rule_bases, brain_config, body) -> Bases:
    from antnav.robot.rules import decode_direction, decode_speed

    max_o = body.ir_max * np.sqrt(brain_config.ro_genes) * brain_config.max_o_scale
    max_a = body.light_max * np.sqrt(brain_config.ra_genes) * brain_config.max_a_scale
    bases = sorted(rule_bases, key=lambda b: b.robot)
    return Bases(np.stack([np.concatenate([b.ro, b.ra], axis=1) for b in bases]).astype(float),
                 np.stack([decode_direction(b.rd) for b in bases]),
                 np.stack([decode_speed(b.rv) for b in bases]).astype(float),
                 brain_config.ro_genes, 1.0 / max_o, 1.0 / max_a)


def winners(antecedents: np.ndarray, readings: np.ndarray, ro_genes: int, w_o: float,
            w_a: float, chunk: int = 4096) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each reading (N, G): the winner of eq. 1 (CR = CA = 1; ties to the lowest index,
    as robot.rules), and the winners of the obstacle term alone and the light term alone."""
    n = len(readings)
    win = np.zeros(n, np.int64)
    win_o = np.zeros(n, np.int64)
    win_a = np.zeros(n, np.int64)
    for a in range(0, n, chunk):
        d = antecedents[None, :, :] - readings[a:a + chunk, None, :].astype(float)
        d *= d
        no = np.sqrt(d[:, :, :ro_genes].sum(axis=2))
        na = np.sqrt(d[:, :, ro_genes:].sum(axis=2))
        win[a:a + chunk] = (no * w_o + na * w_a).argmin(axis=1)
        win_o[a:a + chunk] = no.argmin(axis=1)
        win_a[a:a + chunk] = na.argmin(axis=1)
    return win, win_o, win_a


def rules_in_situations(arena: Arena, trace: Trace, final: Bases, random: Bases,
                        top: int = 3) -> dict:
    """Per situation (last quarter): the ticks met there, the winners of the final rule bases
    (and of the random ones the robots started from) on the readings met there."""
    ticks, robots = trace.xy.shape[:2]
    sl = quarter_slices(ticks)["last quarter"]
    masks = situations(arena, trace, sl)
    x, y = trace.xy[sl, :, 0].astype(float), trace.xy[sl, :, 1].astype(float)
    cur = trace.target[sl].astype(int)
    off = bearing_off(x, y, trace.heading[sl].astype(float), arena.targets[cur, 0],
                      arena.targets[cur, 1])
    inputs = trace.inputs[sl]
    acted = trace.turn[sl].astype(float)
    spin = spinning(trace.turn)[sl]
    g = final.ro_genes
    total = int(np.prod(x.shape))
    out = {}
    for name, mask in masks.items():
        res: dict = {"ticks": int(mask.sum()), "share": round(float(mask.sum()) / total, 4)}
        out[name] = res
        if not mask.any():
            continue
        acc = {"final": [], "random": [], "acted": [], "obstacle_decides": [],
               "light_decides": [], "straight": [], "ir_max": [], "light_max": [],
               "spinning": []}
        tops: list[dict] = []
        distinct = 0
        for r in range(robots):
            m = mask[:, r]
            if not m.any():
                continue
            reading = inputs[m, r].astype(float)
            o = off[m, r]
            win, win_o, win_a = winners(final.antecedents[r], reading, g, final.w_o, final.w_a)
            rwin = winners(random.antecedents[r], reading, g, random.w_o, random.w_a)[0]
            turns = final.turn[r][win]
            acc["final"].append(seeking(o, turns))
            acc["random"].append(seeking(o, random.turn[r][rwin]))
            acc["acted"].append(seeking(o, acted[m, r]))
            acc["obstacle_decides"].append(win == win_o)
            acc["light_decides"].append(win == win_a)
            acc["straight"].append(turns == 0)
            acc["spinning"].append(spin[m, r])
            acc["ir_max"].append(reading[:, :g].max(axis=1))
            acc["light_max"].append(reading[:, g:].max(axis=1))
            ids, counts = np.unique(win, return_counts=True)
            distinct += len(ids)
            for rule, c in zip(ids, counts):
                here = win == rule
                tops.append({"robot": r, "rule": int(rule), "ticks": int(c),
                             "ro": final.antecedents[r, rule, :g].astype(int).tolist(),
                             "ra": final.antecedents[r, rule, g:].astype(int).tolist(),
                             "turn": int(final.turn[r, rule]),
                             "speed": int(final.speed[r, rule]),
                             "seeking": share(seeking(o[here], turns[here])),
                             "mean_ir": [round(v) for v in reading[here, :g].mean(axis=0)],
                             "mean_light": [round(v) for v in reading[here, g:].mean(axis=0)]})
        cat = {k: np.concatenate(v) for k, v in acc.items()}
        tops.sort(key=lambda d: -d["ticks"])
        covered = sum(d["ticks"] for d in tops[:top])
        res.update({
            "distinct_winners": distinct,
            "top_winners_share": round(covered / res["ticks"], 3),
            "seeking_final": share(cat["final"]), "seeking_random": share(cat["random"]),
            "seeking_acted": share(cat["acted"]),
            "obstacle_term_decides": round(float(cat["obstacle_decides"].mean()), 3),
            "light_term_decides": round(float(cat["light_decides"].mean()), 3),
            "straight": round(float(cat["straight"].mean()), 3),
            "spinning": round(float(cat["spinning"].mean()), 3),
            "mean_ir_max": round(float(cat["ir_max"].mean()), 1),
            "mean_light_max": round(float(cat["light_max"].mean()), 1),
            "top": tops[:top]})
    return out


def learning_summary(run_dir: Path) -> dict:
    from antnav.experiments import trials
    from antnav.experiments.learning import load_or_test

    test = load_or_test(run_dir)
    final = test.learnt[test.final_tick]
    by = {s: sum(final[r].captures[s] for r in test.robots) for s in trials.SITUATIONS}
    rnd = {s: sum(test.random[r].captures[s] for r in test.robots) for s in trials.SITUATIONS}
    return {"final_tick": test.final_tick, "learnt": test.total(),
            "random": test.random_total, "seeker_per_robot": test.seeker.total,
            "robots": len(test.robots), "trials_per_robot": len(trials.TRIALS),
            "by_situation": by, "random_by_situation": rnd,
            "by_tick": {t: test.total(t) for t in sorted(test.learnt)}}


# -- the light sensors behind the obstacle -------------------------------------------------


def light_probe(arena: Arena, body, near_target: int = 0, far_target: int = 1) -> dict:
    """The 8 light readings and the 6 front IR of a robot standing behind the obstacle, on
    ``near_target``'s side, whose current target is ``far_target`` (the obstacle between),
    at a grid of points and headings; the same points with the obstacle taken away; and
    where the light's gradient points. Under the body's light model with light_blocked
    False and True."""
    import dataclasses

    from antnav.world import sensing

    if not len(arena.rects):
        return {}
    x0, y0, x1, y1 = arena.rects[0]
    tx, ty = arena.targets[far_target]
    left = arena.targets[near_target, 0] < x0
    face = x0 if left else x1
    sign = -1.0 if left else 1.0
    clear = arena.radius + 5.0
    xs = [face + sign * (clear + d) for d in (0.0, 30.0, 60.0)]
    cy = (y0 + y1) / 2
    ys = [cy - 40.0, cy, cy + 40.0]
    headings = list(range(0, 360, 45))
    geometry = sensing.Geometry(arena.width, arena.height, arena.rects)
    empty = sensing.Geometry(arena.width, arena.height)
    models = {f"blocked={flag}": dataclasses.replace(body, light_blocked=flag)
              for flag in (False, True)}
    models["half=200, blocked=False (legacy light, for the distance gradient)"] = \
        dataclasses.replace(body, light_half_distance=200.0, light_blocked=False)
    points = []
    for x in xs:
        for y in ys:
            bearing = math.degrees(math.atan2(ty - y, tx - x)) % 360
            row = {"x": x, "y": y, "distance": round(math.hypot(tx - x, ty - y), 1),
                   "bearing": round(bearing, 1),
                   "line_crosses_obstacle": bool(segments_cross(arena.rects, np.array([x]),
                                                                np.array([y]), np.array([tx]),
                                                                np.array([ty]))[0]),
                   "models": {}}
            for name, b in models.items():
                n = len(headings)
                hs = np.array(headings, float)
                ir, li = sensing.readings(geometry, np.full(n, x), np.full(n, y), hs,
                                          np.full(n, tx), np.full(n, ty), b, others=False)
                ir0, li0 = sensing.readings(empty, np.full(n, x), np.full(n, y), hs,
                                            np.full(n, tx), np.full(n, ty), b, others=False)
                # The heading (1 degree steps) at which the two front light sensors read most.
                scan = np.arange(0.0, 360.0, 1.0)
                m = len(scan)
                _, ls = sensing.readings(geometry, np.full(m, x), np.full(m, y), scan,
                                         np.full(m, tx), np.full(m, ty), b, others=False)
                front = ls[:, 2] + ls[:, 3]
                best = float(scan[int(front.argmax())]) if front.max() > 0 else None
                # The front reading facing the target, 10 d.u. nearer along the line.
                ux, uy = (tx - x) / row["distance"], (ty - y) / row["distance"]
                _, step = sensing.readings(empty, np.array([x, x + 10 * ux]),
                                           np.array([y, y + 10 * uy]),
                                           np.array([bearing, bearing]), np.array([tx, tx]),
                                           np.array([ty, ty]), b, others=False)
                row["models"][name] = {
                    "headings": headings,
                    "light": li.tolist(), "ir_front": ir[:, :6].tolist(),
                    "light_without_obstacle": li0.tolist(),
                    "ir_front_without_obstacle": ir0[:, :6].tolist(),
                    "all_dark_headings": int((li.sum(axis=1) == 0).sum()),
                    "brightest_front_heading": best,
                    "front_gain_per_10du_towards_target": int(step[1, 2:4].sum()
                                                              - step[0, 2:4].sum()) / 2}
            points.append(row)
    # Where light_blocked darkens the far target: the share of the free space whose line of
    # sight from the centre to it crosses an obstacle.
    r = arena.radius
    gx, gy = (a.ravel() for a in np.meshgrid(np.arange(r + 1, arena.width - r, 4.0),
                                             np.arange(r + 1, arena.height - r, 4.0)))
    ok = rect_distance(arena.rects, gx, gy) >= r
    gx, gy = gx[ok], gy[ok]
    shadow = {}
    for k, (kx, ky) in enumerate(arena.targets):
        s = segments_cross(arena.rects, gx, gy, np.full(gx.size, kx), np.full(gx.size, ky))
        shadow[f"T{k + 1}"] = round(float(s.mean()), 3)
    return {"target": f"T{far_target + 1}", "side": f"T{near_target + 1}", "points": points,
            "shadow_share_of_free_space": shadow}


# -- putting it together -----------------------------------------------------------------


def mean_sd(values: Sequence[float]) -> tuple[float, float]:
    a = np.asarray([v for v in values if v is not None], float)
    if a.size == 0:
        return float("nan"), float("nan")
    return float(a.mean()), float(a.std(ddof=1)) if a.size > 1 else 0.0


def analyse(out: Path, scenario, profile, seeds: Sequence[int], ticks: int) -> dict:
    from antnav.base.settings.brain import BodyInfo
    from antnav.experiments.learning import random_bases
    from antnav.robot import rulebase

    arena = Arena.of(scenario, profile.world)
    body_info = BodyInfo.from_wire(profile.world.body.announce())
    per_seed = {}
    maps: dict[str, list[np.ndarray]] = {}
    for seed in seeds:
        folder = out / f"seed-{seed}"
        trace = Trace.load(folder / TRACE_FILE)
        summary = json.loads((folder / "run" / "summary.json").read_text())
        bases = rulebase.load_run(folder / "run")
        last = max(b.tick for b in bases)
        robots = sorted({b.robot for b in bases})
        final = bases_from([b for b in bases if b.tick == last], profile.brain, body_info)
        random = bases_from(random_bases(robots, seed, profile.brain, profile.world),
                            profile.brain, body_info)
        occ = occupancy(arena, trace)
        for k, v in occ["maps"].items():
            maps.setdefault(k, []).append(v)
        # The world's steering share again, from the recorded turns: a check of the trace.
        x, y = trace.xy[:, :, 0].astype(float), trace.xy[:, :, 1].astype(float)
        cur = trace.target.astype(int)
        off = bearing_off(x, y, trace.heading.astype(float), arena.targets[cur, 0],
                          arena.targets[cur, 1])
        per_seed[seed] = {
            "totals": {k: summary["totals"][k] for k in
                       ("collisions", "captures", "monotony", "intact_trails", "mean_distance",
                        "mean_speed", "steering_share")},
            "steering_share_from_trace": share(seeking(off, trace.turn.astype(float))),
            "occupancy": occ["shares"],
            "spinning": occ["spinning"],
            "events": event_places(arena, trace),
            "legs": capture_legs(trace),
            "fates": leg_fates(arena, trace),
            "pace": speed_by_quarter(trace),
            "commands": commands(trace),
            "company": company(trace, profile.world.body.radius, profile.world.body.ir_range),
            "rules": rules_in_situations(arena, trace, final, random),
            "learning": learning_summary(folder / "run")}
    mean_maps = {k: np.mean(v, axis=0) for k, v in maps.items()}
    result = {"scenario": scenario.name, "profile": profile.name,
              "values_hash": profile.values_hash(), "seeds": list(seeds), "ticks": ticks,
              "robots": trace.xy.shape[1], "area_shares": arena.free_area_shares(),
              "routes": optimum_legs(arena.targets.tolist(), arena.rects.tolist(),
                                     arena.radius, arena.capture_radius),
              "light": light_probe(arena, profile.world.body),
              "per_seed": per_seed}
    np.savez_compressed(out / "occupancy.npz", **{k.replace(" ", "_"): v
                                                  for k, v in mean_maps.items()})
    draw_occupancy(out / "occupancy.png", arena, mean_maps, scenario.name, profile.name,
                   len(seeds), ticks)
    return result


def draw_occupancy(path: Path, arena: Arena, maps: dict[str, np.ndarray], scenario: str,
                   profile: str, seeds: int, ticks: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm
    from matplotlib.patches import Circle, Rectangle

    names = ["all", "first quarter", "last quarter"]
    aspect = arena.height / arena.width
    fig, axes = plt.subplots(len(names), 1, figsize=(7.5, 1.0 + 7.5 * aspect * len(names)))
    vmax = max(float(m.max()) for m in maps.values())
    vmin = vmax * 1e-3
    for ax, name in zip(axes, names):
        m = np.where(maps[name] > 0, maps[name], np.nan)
        im = ax.imshow(m, origin="lower", extent=(0, m.shape[1] * CELL, 0, m.shape[0] * CELL),
                       cmap="viridis", norm=LogNorm(vmin=vmin, vmax=vmax), interpolation="none")
        for x0, y0, x1, y1 in arena.rects:
            ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, color="black"))
        for k, (tx, ty) in enumerate(arena.targets):
            ax.add_patch(Circle((tx, ty), arena.capture_radius, fill=False, color="red", lw=1.2))
            ax.text(tx, ty, f"T{k + 1}", color="red", ha="center", va="center", fontsize=9)
        ax.set_xlim(0, arena.width)
        ax.set_ylim(0, arena.height)
        ax.set_aspect("equal")
        ax.set_title(f"{name} of the run", fontsize=9)
        fig.colorbar(im, ax=ax, fraction=0.025, pad=0.01, label="share of robot-ticks per cell")
    fig.suptitle(f"{scenario}, profile {profile}: robot centres, {CELL:g} d.u. cells "
                 f"(pheromone off, mean of {seeds} seeds, {ticks} ticks)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# -- the report --------------------------------------------------------------------------


def _f(v, digits: int = 1) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "—"
    return f"{v:.{digits}f}"


def _ms(values, digits: int = 1, scale: float = 1.0) -> str:
    m, s = mean_sd([None if v is None else v * scale for v in values])
    return f"{_f(m, digits)} ± {_f(s, digits)}"


def report(result: dict, command: str) -> str:
    seeds = result["seeds"]
    ps = [result["per_seed"][s] for s in seeds]
    lines = [f"# fig6a probe: {result['scenario']}, profile `{result['profile']}`", "",
             f"Pheromone off; seeds {', '.join(map(str, seeds))}; {result['ticks']} ticks; "
             f"{result['robots']} robots; profile values hash {result['values_hash']}. "
             "Means ± standard deviation over seeds.", "", "```bash", command, "```", ""]
    lines += ["## Events", "",
              "| | collisions | captures | monotony | intact trails | mean distance | "
              "mean speed | steering share |", "|---|---|---|---|---|---|---|---|"]
    for s, p in zip(seeds, ps):
        t = p["totals"]
        lines.append(f"| seed {s} | {t['collisions']} | {t['captures']} | {t['monotony']} | "
                     f"{t['intact_trails']} | {_f(t['mean_distance'])} | "
                     f"{_f(t['mean_speed'], 2)} | {_f(t['steering_share'], 3)} |")
    cols = ("collisions", "captures", "monotony", "intact_trails", "mean_distance")
    lines.append("| mean | " + " | ".join(_ms([p["totals"][c] for p in ps]) for c in cols)
                 + f" | {_ms([p['totals']['mean_speed'] for p in ps], 2)} | "
                 f"{_ms([p['totals']['steering_share'] for p in ps], 3)} |")
    lines.append("")
    lines.append("Steering share recomputed from the trace (must equal the world's): "
                 + ", ".join(f"{p['steering_share_from_trace']}" for p in ps) + ".")
    lines.append("")
    # Where events happen.
    lines += ["### Where and when the events happen (sum over seeds)", "",
              "| event | total | near a target | near the obstacle | along a wall | open | "
              "1st quarter | 2nd | 3rd | 4th |", "|---|---|---|---|---|---|---|---|---|---|"]
    for kind in ("collision", "capture", "monotony"):
        evs = [p["events"].get(kind) for p in ps if p["events"].get(kind)]
        if not evs:
            continue
        tot = sum(e["total"] for e in evs)
        reg = [sum(e["by_region"][r] for e in evs) for r in REGIONS]
        qs = [sum(e["by_quarter"][q] for e in evs) for q in range(4)]
        lines.append(f"| {kind} | {tot} | " + " | ".join(map(str, reg)) + " | "
                     + " | ".join(map(str, qs)) + " |")
    cols_ = [p["events"].get("collision") for p in ps if p["events"].get("collision")]
    if cols_:
        wall = sum(c["at_wall"] for c in cols_)
        obst = sum(c["at_obstacle"] for c in cols_)
        beyond = sum(c["at_obstacle_target_beyond"] for c in cols_)
        lines += ["", f"Collisions whose nearest solid is a wall: {wall}; the obstacle: {obst} "
                  f"({_f(100 * obst / max(1, wall + obst))} % at the obstacle), {beyond} of "
                  "them with the current target beyond the obstacle."]
    lines.append("")
    legs = [p["legs"] for p in ps]
    lines += ["### Between captures", "",
              f"Consecutive-capture legs (any, intact or not): {sum(g['legs'] for g in legs)}; "
              f"median ticks {_ms([g['leg_ticks_median'] for g in legs], 0)}, median path "
              f"{_ms([g['leg_length_median'] for g in legs], 0)} d.u., mean path "
              f"{_ms([g['leg_length_mean'] for g in legs], 0)} d.u. Intact trails: "
              f"{sum(g['intact'] for g in legs)}, mean length "
              f"{_ms([g['intact_length_mean'] for g in legs], 0)} d.u.; the first at tick "
              f"{', '.join(str(g['first_intact_tick']) for g in legs)} (per seed), "
              f"{sum(g['intact_before_15000'] for g in legs)} of them before tick 15,000.", "",
              "What follows a capture (every capture but a robot's last; sum over seeds): the "
              "next capture with nothing between (intact), or what broke the trail first, "
              "with the median ticks from the capture to it:", "",
              "| after a capture | legs | median ticks |", "|---|---|---|"]
    for fate in ps[0]["fates"]:
        n = sum(p["fates"][fate]["legs"] for p in ps)
        med = [p["fates"][fate]["median_ticks"] for p in ps]
        lines.append(f"| {fate} | {n} | {_ms(med, 0)} |")
    pace = np.array([p["pace"] for p in ps])
    lines += ["", "Pace (path per tick, d.u., retrace jumps left out) by quarter, mean over "
              "seeds: " + ", ".join(f"{v:.2f}" for v in pace.mean(axis=0)) + ".", ""]
    cmd = {k: np.array([p["commands"][k] for p in ps]).mean(axis=0)
           for k in ps[0]["commands"]}
    lines += ["What the winners commanded, by quarter (share of robot-ticks, mean over seeds): "
              "a full turn (|turn| 15) " + ", ".join(f"{v:.3f}" for v in cmd["full_turn"])
              + "; no turn " + ", ".join(f"{v:.3f}" for v in cmd["no_turn"])
              + "; mean |turn| " + ", ".join(f"{v:.1f}" for v in cmd["mean_abs_turn"])
              + "°; a speed decrease " + ", ".join(f"{v:.3f}" for v in cmd["slow_down"])
              + ".", ""]
    # (a) occupancy.
    area = result["area_shares"]
    lines += ["## Where the robots spend their time", "",
              "Share of robot-ticks with the centre near a target (within 100 d.u. of its "
              "centre), else near the obstacle (within 100 of it), else within 100 of a wall, "
              "else in the open; 'area' is the share of the space a centre can reach (35 from "
              "walls and obstacle) each region covers, what uniform wandering would give. "
              "Map: `occupancy.png`.", "",
              "| region | area | all ticks | first quarter | last quarter |",
              "|---|---|---|---|---|"]
    for r in REGIONS:
        cells = [_ms([p["occupancy"][period][r] for p in ps], 3)
                 for period in ("all", "first quarter", "last quarter")]
        lines.append(f"| {r} | {area[r]:.3f} | " + " | ".join(cells) + " |")
    lines += ["", f"Share of each region's ticks spent spinning (the turns of the last "
              f"{SPIN_WINDOW} ticks summing to {SPIN_DEGREES:g}° or more, the legacy circling "
              "test), mean over seeds:", "",
              "| region | all ticks | first quarter | last quarter |", "|---|---|---|---|"]
    for r in ("all", *REGIONS):
        cells = [_ms([p["spinning"][period][r] for p in ps], 3)
                 for period in ("all", "first quarter", "last quarter")]
        lines.append(f"| {r} | " + " | ".join(cells) + " |")
    lines.append("")
    comp = [p["company"] for p in ps if p["company"]]
    if comp:
        reach = np.array([c["in_reach"] for c in comp]).mean(axis=0)
        touch = np.array([c["touching"] for c in comp]).mean(axis=0)
        lines += ["Beside another robot (share of robot-ticks, mean over seeds; by quarter): "
                  "within IR reach of one (centres closer than 2 radii + IR range) "
                  f"{_ms([c['in_reach_all'] for c in comp], 3)} ("
                  + ", ".join(f"{v:.3f}" for v in reach) + "); touching one (rims within 5 "
                  f"d.u.) {_ms([c['touching_all'] for c in comp], 3)} ("
                  + ", ".join(f"{v:.3f}" for v in touch) + "); share of the touching time in "
                  "episodes of 500 ticks or more: "
                  f"{_ms([c['touching_in_long_episodes'] for c in comp], 3)}.", ""]
    # (b) rules.
    lines += ["## Which rules win there (last quarter, final rule bases)", "",
              "For every tick of the last quarter a robot spent in a situation, the winner of "
              "its own final rule base on the readings it met there (eq. 1, CR = CA = 1). "
              "'seeking' is the share of those ticks (target more than 15° off the heading) "
              "on which the winner turns towards the target: final rules, the random rules "
              "the robot started from (same readings), and the rules that actually acted "
              "then. 'obstacle term decides': the winner is also the winner of the obstacle "
              "term of eq. 1 alone ('light term', of the light term alone); 'spinning': "
              "the robot was spinning (below). Sums and shares over all seeds and robots; "
              "the 'behind the obstacle' rows overlap the others (the targets stand within "
              "100 d.u. of it).", "",
              "| situation | share of ticks | distinct winners | top 3 cover | seeking final | "
              "random | acted | obstacle term decides | light term decides | turn 0 | "
              "spinning | mean max IR | mean max light |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    names = list(ps[0]["rules"])
    for name in names:
        rs = [p["rules"][name] for p in ps]
        n = sum(r["ticks"] for r in rs)
        if n == 0:
            lines.append(f"| {name} | 0 | | | | | | | | | | | |")
            continue

        def wmean(key: str, digits: int = 3, rs: list = rs) -> str:
            vals = [(r[key], r["ticks"]) for r in rs if r.get(key) is not None]
            w = sum(t for _, t in vals)
            return _f(sum(v * t for v, t in vals) / w, digits) if w else "—"

        tops = sum(r.get("top_winners_share", 0) * r["ticks"] for r in rs) / n
        lines.append(f"| {name} | {_f(sum(r['share'] for r in rs) / len(rs), 3)} | "
                     f"{sum(r.get('distinct_winners', 0) for r in rs)} | {_f(tops, 2)} | "
                     f"{wmean('seeking_final')} | {wmean('seeking_random')} | "
                     f"{wmean('seeking_acted')} | {wmean('obstacle_term_decides')} | "
                     f"{wmean('light_term_decides')} | {wmean('straight')} | "
                     f"{wmean('spinning')} | "
                     f"{wmean('mean_ir_max', 0)} | {wmean('mean_light_max', 0)} |")
    lines += ["", "The most frequent winners per situation (seed, robot, rule: share of the "
              "situation's ticks in that seed; RO genes | RA genes; turn, speed step; seeking "
              "share; mean readings met, IR | light):", ""]
    for name in names:
        items = []
        for s, p in zip(seeds, ps):
            r = p["rules"][name]
            for t in r.get("top", [])[:2]:
                items.append((t["ticks"] / r["ticks"], s, t))
        if not items:
            continue
        lines.append(f"- **{name}**")
        for frac, s, t in sorted(items, key=lambda v: -v[0])[:4]:
            lines.append(f"  - seed {s} robot {t['robot']} rule {t['rule']}: {frac:.2f}; "
                         f"RO {t['ro']} | RA {t['ra']}; turn {t['turn']:+d}, speed "
                         f"{t['speed']:+d}; seeking {t['seeking']}; met IR {t['mean_ir']} | "
                         f"light {t['mean_light']}")
    lines.append("")
    # (c) light.
    light = result["light"]
    if light:
        lines += [f"## What the light sensors read behind the obstacle ({light['side']}'s "
                  f"side, current target {light['target']})", "",
                  "Readings 0..7 (0 left, 2-3 front, 5 right, 6-7 rear) and the 6 front IR, "
                  "facing the target (the heading nearest its bearing) and facing away; "
                  "'no obstacle': the same pose with the obstacle taken away.", ""]
        for pt in light["points"]:
            lines.append(f"- ({pt['x']:g}, {pt['y']:g}): {pt['distance']:g} d.u. from "
                         f"{light['target']}, bearing {pt['bearing']:g}°, line crosses the "
                         f"obstacle: {pt['line_crosses_obstacle']}")
            for model, m in pt["models"].items():
                hs = m["headings"]
                face = min(range(len(hs)), key=lambda i: abs((hs[i] - pt["bearing"] + 180)
                                                             % 360 - 180))
                away = (face + len(hs) // 2) % len(hs)
                lines.append(f"  - {model}: facing ({hs[face]}°) light {m['light'][face]}, IR "
                             f"{m['ir_front'][face]}; no obstacle: light "
                             f"{m['light_without_obstacle'][face]}, IR "
                             f"{m['ir_front_without_obstacle'][face]}; away ({hs[away]}°) "
                             f"light {m['light'][away]}; dark at {m['all_dark_headings']} of "
                             f"{len(hs)} headings; front sensors brightest at heading "
                             f"{m['brightest_front_heading']}; front gain per 10 d.u. nearer "
                             f"{m['front_gain_per_10du_towards_target']}")
        lines += ["", "Share of the free space whose line of sight to each target crosses the "
                  "obstacle (dark under light_blocked = true): "
                  + ", ".join(f"{k} {v}" for k, v in light["shadow_share_of_free_space"].items())
                  + ".", ""]
    # (d) learning.
    lines += ["## The learning test (antnav.experiments.learning, frozen final rule bases)", "",
              "| seed | learnt | random | seeker per robot | learnt by situation | random by "
              "situation | learnt at each snapshot |", "|---|---|---|---|---|---|---|"]
    for s, p in zip(seeds, ps):
        lt = p["learning"]
        lines.append(f"| {s} | {lt['learnt']} | {lt['random']} | {lt['seeker_per_robot']} of "
                     f"{lt['trials_per_robot']} | {lt['by_situation']} | "
                     f"{lt['random_by_situation']} | {lt['by_tick']} |")
    lines.append("")
    routes = result["routes"]
    lines += ["## Shortest routes in this arena", "",
              f"Robot centre keeping {35} d.u. from the obstacle: target centre to target "
              f"centre {routes['target_to_target']} (mean {routes['target_to_target_mean']}); "
              f"capture to capture in the steady cycle (the next leg starts where the capture "
              f"circle was entered; what trails.csv measures at best) "
              f"{routes['capture_to_capture']} (mean {routes['capture_to_capture_mean']}); "
              f"straight lines {routes['straight_line']}.", ""]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python tools/fig6a_probe.py", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--profile", default="default", help="NAME or FILE (default %(default)s)")
    p.add_argument("--scenario", default="fig6a", help="NAME or FILE (default %(default)s)")
    p.add_argument("--seeds", default="1-5", help="e.g. 1-5 or 1,2,3 (1..99; default "
                   "%(default)s)")
    p.add_argument("--ticks", type=int, default=None, help="default: the scenario's")
    p.add_argument("--robots", type=int, default=None, help="default: the scenario's")
    p.add_argument("--override", action="append", default=[], metavar="TABLE.KEY=VALUE",
                   help="a profile value for a variant (repeatable): brain.*, body.*, world.*")
    p.add_argument("--jobs", type=int, default=1, help="seeds at a time (default 1)")
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args(argv)
    from antnav.base.settings import ProfileError
    from antnav.world.scenario import ScenarioError, load_scenario

    try:
        seeds = parse_seeds(args.seeds)
        overrides = overrides_dict(args.override)
        if "pheromone" in overrides:
            raise ValueError("--override pheromone.*: the probe runs the pheromone-off arm only")
        profile = build_profile(args.profile, overrides)
        scenario = load_scenario(args.scenario)
    except (ValueError, ProfileError, ScenarioError) as exc:
        p.error(str(exc))
    ticks = args.ticks or scenario.ticks
    robots = args.robots or scenario.robots
    if ticks < 8 or robots < 1 or args.jobs < 1:
        p.error("--ticks needs at least 8, --robots and --jobs at least 1")
    args.out.mkdir(parents=True, exist_ok=True)
    jobs = [Job(args.scenario, s, ticks, robots, args.profile, overrides, args.out)
            for s in seeds]
    started = time.perf_counter()
    if args.jobs == 1:
        done = map(run_seed, jobs)
    else:
        pool = ProcessPoolExecutor(max_workers=args.jobs)
        done = pool.map(run_seed, jobs)
    for seed, seconds, ran in done:
        print(f"seed {seed}: " + (f"ran in {seconds:.0f} s" if ran else "on disk"),
              file=sys.stderr)
    if args.jobs > 1:
        pool.shutdown()
    result = analyse(args.out, scenario, profile, seeds, ticks)
    command = "python tools/fig6a_probe.py " + " ".join(
        a if " " not in a else repr(a) for a in (argv if argv is not None else sys.argv[1:]))
    (args.out / "probe.json").write_text(json.dumps(result, indent=1, default=float) + "\n")
    (args.out / "findings.md").write_text(report(result, command) + "\n")
    print(f"wrote {args.out / 'findings.md'}, probe.json, occupancy.png "
          f"({time.perf_counter() - started:.0f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
