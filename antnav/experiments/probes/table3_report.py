"""The fig6a probe's findings.md: its figures (probe.json) as tables, a section each."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from .arena import REGIONS, SPIN_DEGREES, SPIN_WINDOW


def _f(v, digits: int = 1) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "—"
    return f"{v:.{digits}f}"


def _ms(values, digits: int = 1, scale: float = 1.0) -> str:
    m, s = mean_sd([None if v is None else v * scale for v in values])
    return f"{_f(m, digits)} ± {_f(s, digits)}"


def mean_sd(values: Sequence[float | None]) -> tuple[float, float]:
    a = np.asarray([v for v in values if v is not None], float)
    if a.size == 0:
        return float("nan"), float("nan")
    return float(a.mean()), float(a.std(ddof=1)) if a.size > 1 else 0.0


def report(result: dict, command: str) -> str:
    """findings.md: the probe's figures, and the ``command`` that made them."""
    seeds = result["seeds"]
    lines = [f"# fig6a probe: {result['scenario']}, profile `{result['profile']}`", "",
             f"Pheromone off; seeds {', '.join(map(str, seeds))}; {result['ticks']} ticks; "
             f"{result['robots']} robots; profile values hash {result['values_hash']}. "
             "Means ± standard deviation over seeds.", "", "```bash", command, "```", ""]
    for section in (events_section, between_captures_section, occupancy_section,
                    rules_section, light_section, learning_section, routes_section):
        lines += section(result)
    return "\n".join(lines)


def events_section(result: dict) -> list[str]:
    """The events per seed, and where and when they happen."""
    seeds = result["seeds"]
    ps = [result["per_seed"][s] for s in seeds]
    lines = ["## Events", "",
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
    return lines


def between_captures_section(result: dict) -> list[str]:
    """Legs between captures, what broke the trails, pace and commands."""
    seeds = result["seeds"]
    ps = [result["per_seed"][s] for s in seeds]
    legs = [p["legs"] for p in ps]
    lines = ["### Between captures", "",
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
    return lines


def occupancy_section(result: dict) -> list[str]:
    """Where the robots spend their time, spinning, beside another robot."""
    seeds = result["seeds"]
    ps = [result["per_seed"][s] for s in seeds]
    area = result["area_shares"]
    lines = ["## Where the robots spend their time", "",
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
    return lines


def rules_section(result: dict) -> list[str]:
    """Which rules win in each situation of the last quarter."""
    seeds = result["seeds"]
    ps = [result["per_seed"][s] for s in seeds]
    lines = ["## Which rules win there (last quarter, final rule bases)", "",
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
    return lines


def light_section(result: dict) -> list[str]:
    """What the light sensors read behind the obstacle."""
    light = result["light"]
    if not light:
        return []
    lines = [f"## What the light sensors read behind the obstacle ({light['side']}'s "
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
    return lines


def learning_section(result: dict) -> list[str]:
    """The learning test of each seed's final rule bases."""
    seeds = result["seeds"]
    ps = [result["per_seed"][s] for s in seeds]
    lines = ["## The learning test (antnav.experiments.learning, frozen final rule bases)", "",
             "| seed | learnt | random | seeker per robot | learnt by situation | random by "
             "situation | learnt at each snapshot |", "|---|---|---|---|---|---|---|"]
    for s, p in zip(seeds, ps):
        lt = p["learning"]
        lines.append(f"| {s} | {lt['learnt']} | {lt['random']} | {lt['seeker_per_robot']} of "
                     f"{lt['trials_per_robot']} | {lt['by_situation']} | "
                     f"{lt['random_by_situation']} | {lt['by_tick']} |")
    lines.append("")
    return lines


def routes_section(result: dict) -> list[str]:
    """The shortest routes in the arena."""
    routes = result["routes"]
    lines = ["## Shortest routes in this arena", "",
             f"Robot centre keeping {35} d.u. from the obstacle: target centre to target "
             f"centre {routes['target_to_target']} (mean {routes['target_to_target_mean']}); "
             f"capture to capture in the steady cycle (the next leg starts where the capture "
             f"circle was entered; what trails.csv measures at best) "
             f"{routes['capture_to_capture']} (mean {routes['capture_to_capture_mean']}); "
             f"straight lines {routes['straight_line']}.", ""]
    return lines
