"""Which rules win where: the situations of a recorded run's last quarter, and the winners
of its final and starting rule bases on the readings met there (eq. 1, robot.rules)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from antnav.base.settings.brain_config import BodyInfo, BrainConfig
from antnav.robot.rulebase import RuleBase
from antnav.robot.rules import RulePopulation
from antnav.world import sensing

from .arena import NEAR, Arena, bearing_off, quarter_slices, seeking, share, spinning
from .trace import Trace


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
    by_obstacle = sensing.obstacle_distances(arena.geometry, xf, yf) <= NEAR
    near_obstacle = by_obstacle & ~near_target
    blocked = sensing.lines_blocked(arena.geometry, xf, yf, tx, ty)
    wall = (sensing.wall_distances(arena.width, arena.height, xf, yf) <= NEAR) & ~near_target \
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


def populations(rule_bases: Sequence[RuleBase], config: BrainConfig, body: BodyInfo,
                ) -> list[RulePopulation]:
    """Rule bases as populations for the competition, in robot order."""
    return [b.population(config, body) for b in sorted(rule_bases, key=lambda b: b.robot)]


def rules_in_situations(arena: Arena, trace: Trace, final: Sequence[RulePopulation],
                        random: Sequence[RulePopulation],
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
    g = final[0].config.ro_genes if final else 0
    total = int(np.prod(x.shape))
    out = {}
    for name, mask in masks.items():
        res: dict = {"ticks": int(mask.sum()), "share": round(float(mask.sum()) / total, 4)}
        out[name] = res
        if not mask.any():
            continue
        acc: dict[str, list[np.ndarray]] = {
            "final": [], "random": [], "acted": [], "obstacle_decides": [], "light_decides": [],
            "straight": [], "ir_max": [], "light_max": [], "spinning": []}
        tops: list[dict] = []
        distinct = 0
        for r in range(robots):
            m = mask[:, r]
            if not m.any():
                continue
            reading = inputs[m, r].astype(float)
            o = off[m, r]
            # Eq. 1 with CR = CA = 1, and each of its terms alone.
            win = final[r].winners(reading)
            win_o, win_a = final[r].winners(reading, 1.0, 0.0), final[r].winners(reading, 0.0, 1.0)
            rwin = random[r].winners(reading)
            turns = final[r].turn[win]
            acc["final"].append(seeking(o, turns))
            acc["random"].append(seeking(o, random[r].turn[rwin]))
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
                             "ro": final[r].ro[rule].astype(int).tolist(),
                             "ra": final[r].ra[rule].astype(int).tolist(),
                             "turn": int(final[r].turn[rule]),
                             "speed": int(final[r].speed[rule]),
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

