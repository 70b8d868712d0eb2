"""The declared fig6a stage (docs/research/fig6a-learnable.md): Table 3's pheromone-off arm
of each variant of a ``calibrate --tables table3`` folder against the paper, and the rule
that chooses among them."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from antnav.world.scenario import BUILTIN_SCENARIOS

from .world_trials import paired_trials, run_trials

# The variants' own arenas (antnav/experiments/variants/arenas/NAME.toml).
ARENAS = Path(__file__).resolve().parents[1] / "variants" / "arenas"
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
    rows: list[dict] = []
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
    name = json.loads((run / "summary.json").read_text())["scenario"]
    if name in BUILTIN_SCENARIOS:
        return name
    return ARENAS / f"{name}.toml"


def p_text(p: float | None) -> str:
    """A p value as the reports print it ("—" for none)."""
    return "—" if p is None else f"{p:.3g}"


def stage_report(rows: Sequence[dict], command: str) -> str:
    """stage.md: each variant's cells, distance, learning figures, and the rule's choice."""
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
        solo = f"{so['final']:.2f} / {so['random']:.2f} ({p_text(so['p'])})" if so else "—"
        lines.append(f"| {r['name']} | {r['seeds']} | {cells} | {r['distance']:.3f} ± "
                     f"{r['sd']:.3f} | {test} | {solo} |")
    lines += ["", "Within the noise of the closest: " + (", ".join(
        f"{r['name']} ({r['distance']:.3f})" for r in near) or "none") + ".",
        "By the declared rule: " + (f"**{chosen['name']}**." if chosen else
                                    "nothing is chosen (no candidate closer than the base "
                                    "by more than the noise).")]
    return "\n".join(lines) + "\n"
