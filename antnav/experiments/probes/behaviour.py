"""What a recorded run shows about the robots' behaviour: where they spend their time, where
events happen, what follows a capture, their company, commands and pace."""

from __future__ import annotations

import math

import numpy as np

from antnav.world import sensing

from .arena import REGIONS, Arena, nearest_is_wall, quarter_slices, region_codes, spinning
from .trace import EVENT_KINDS, Trace

CELL = 10.0  # d.u.: occupancy map cells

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
        code = region_codes(arena, x, y)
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
    code = region_codes(arena, x, y)
    quarter = np.minimum(ev[:, 0] * 4 // ticks, 3)
    for k, kind in enumerate(EVENT_KINDS):
        mine = ev[:, 2] == k
        res[kind] = {"total": int(mine.sum()),
                     "by_quarter": [int((mine & (quarter == q)).sum()) for q in range(4)],
                     "by_region": {r: int((mine & (code == i)).sum())
                                   for i, r in enumerate(REGIONS)}}
    col = ev[:, 2] == EVENT_KINDS.index("collision")
    at_wall = nearest_is_wall(arena, x, y)
    res["collision"]["at_wall"] = int((col & at_wall).sum())
    res["collision"]["at_obstacle"] = int((col & ~at_wall).sum())
    # At the obstacle, was the current target beyond it (the line to it crossing it)?
    cur = trace.target[ev[:, 0], ev[:, 1]].astype(int)
    beyond = sensing.lines_blocked(arena.geometry, x, y, arena.targets[cur, 0],
                                   arena.targets[cur, 1])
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
                if nearest_is_wall(arena, x, y)[0]:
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

