"""The fig6a learnable probe's findings.md: its figures (learnable.json) as tables."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .lives import ENDINGS
from .stage import p_text
from .world_trials import STILL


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


def report(result: dict, command: str) -> str:
    """findings.md: the probe's figures, and the ``command`` that made them."""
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
    for section in (approaches_section, writes_section, endings_section, extras_section):
        lines += section(lives)
    lines += trials_section(result["paired_trials"])
    return "\n".join(lines) + "\n"


def approaches_section(lives: list[dict]) -> list[str]:
    """How the approaches to the obstacle end."""
    ap = _sum([lv["approaches"] for lv in lives])
    q = _sum([lv["approaches_by_quarter"] for lv in lives])
    lines = ["", "## Approaches to the obstacle (stretches behind it) and how they end", "",
             "| ending | approaches | by quarter | median ticks (per-seed medians) |",
             "|---|---|---|---|"]
    for k in ENDINGS:
        med = [lv["approach_median_ticks"][k] for lv in lives
               if lv["approach_median_ticks"][k] is not None]
        lines.append(f"| {k} | {ap.get(k, 0)} | {q.get(k, [0] * 4)} | "
                     f"{', '.join(f'{m:.0f}' for m in med)} |")
    return lines


def writes_section(lives: list[dict]) -> list[str]:
    """Which events overwrite which rules."""
    w = _sum([lv["writes"] for lv in lives])
    lines = ["", "## Who overwrites which rules (every generation of the runs)", "",
             "| event | generations | rules written | overwritten rules that had acted | "
             "… acted behind | … taken a robot round | … acted ≤ 20 ticks before a capture |",
             "|---|---|---|---|---|---|---|"]
    for k, row in sorted(w.items()):
        lines.append(f"| {k} | {row['generations']} | {row['rules']} | {row['had acted']} | "
                     f"{row['had acted behind']} | {row['had taken a robot round']} | "
                     f"{row['had acted before a capture']} |")
    return lines


def endings_section(lives: list[dict]) -> list[str]:
    """How rule lives end, and who wrote the rules acting behind."""
    lines = ["", "## How rule lives end", "",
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
    return lines


def extras_section(lives: list[dict]) -> list[str]:
    """Collision places, spinning, speed, company and monotony."""
    if not all(lv.get("extras") for lv in lives):
        return []
    ex = [lv["extras"] for lv in lives]
    places = _sum([e["collision_places"] for e in ex])
    lines = ["## What else the runs show (mean over seeds, by quarter)", "",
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
    return lines


def trials_section(pt: dict) -> list[str]:
    """The frozen rule bases' world trials, final against random, paired per robot."""
    lines = ["## Frozen rule bases in a world (final against the random ones they started "
             "from, paired per robot)", "",
             "| trials | robots | final captures per robot | random | random sd | median "
             "difference | p (Wilcoxon) |", "|---|---|---|---|---|---|---|"]
    for k, v in pt.items():
        if "final" in v and "robots" in v:
            lines.append(f"| {k} | {v['robots']} | {v['final']:.2f} | {v['random']:.2f} | "
                         f"{v['random_sd']:.2f} | {v['median_difference']:.1f} | "
                         f"{p_text(v['p'])} |")
    for k, v in pt.items():
        if "standing still" in v:
            lines.append(f"\n{k}: {v['standing still']} of {v['of']} stand still (their positions "
                         f"over the second half span under {STILL:g} d.u.); mean speed "
                         f"{v['mean speed']:.2f} d.u. a tick, mean |turn| "
                         f"{v['mean abs turn']:.1f}° (second half).")
        elif "robots" not in v:
            lines.append(f"\n{k} per robot: final {v['final']:.2f}, random {v['random']:.2f}.")
    return lines
