"""``python -m antnav.experiments calibrate``: readings of the paper, compared on the off arm.

Each variant is the base profile with a few values overridden (a variants file, TOML)::

    [[variant]]
    name = "monotony-timeout-only"
    reading = "3.1.3.1.3: monotony is navigation 'that do not produce collision or target ..."
    [variant.brain]
    monotony_turn_threshold = 1e9

Every variant runs the pheromone-OFF arm of Tables 2, 3 and 4 (the on arm is never run nor
shown here: the reconstruction is chosen without looking at the effect it is to test), at
``--scale`` of the paper's iterations, ``--seeds`` seeds each, in parallel and resumable. The
report (calibration.md, calibration.json) ranks the variants by one distance to the paper.
"""

from __future__ import annotations

import argparse
import json
import math
import random
import re
import statistics
import sys
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from antnav.base.settings import TABLES as PROFILE_TABLES
from antnav.base.settings import Profile, ProfileError, apply_overrides, load_profile
from antnav.robot.brain import LEARNING_MODES

from .cluster import ClusterError, dask_logs_to
from .curves import PAPER_CLAIMS, curve_table, mean_curve
from .learning import LEARNING_FILE
from .learning import ratio as learning_ratio
from .paper import TABLES
from .report import DIAGNOSTICS as REPORT_DIAGNOSTICS
from .runner import RunSpec, add_run_arguments, check_run_arguments, is_done
from .sweep import plan_sweep, run_sweep, table_arenas
from .trials import TRIALS

BASE = "base"
DEFAULT_BASE = "legacy"
CELLS = ("collisions", "captures", "monotony")  # the paper's three columns of every table
# Events compared on a log scale: a mean of 0 events would be an infinite distance, so our
# means are floored at half an event (one event in two seeds) before the logarithm.
FLOOR = 0.5
# Diagnostics a run's summary.json may carry in totals (skipped quietly when absent).
DIAGNOSTICS = (*REPORT_DIAGNOSTICS, "test_learnt", "test_random", "test_ratio")
VARIANT_KEYS = ("name", "reading", "scenarios", *PROFILE_TABLES)
VARIANTS_FOLDER = Path(__file__).parent / "variants"  # the searches' variants files
# Files of VARIANTS_FOLDER no longer under these names: old name -> the name now. Refused,
# naming the new one, so that an old command says what to type instead of failing to read.
RENAMED_VARIANTS = {
    "readings.toml": "first-search-readings.toml",
    "combinations.toml": "first-search-combinations.toml",
    "full-length.toml": "first-search-full-length.toml",
    "issue17-readings.toml": "second-search-readings.toml",
    "issue17-combinations.toml": "second-search-combinations.toml",
    "issue17-full-length.toml": "second-search-full-length.toml",
    "issue17-pheromone.toml": "pheromone-readings.toml",
    "issue17-pheromone-full-length.toml": "pheromone-full-length.toml",
}
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.+-]*")


@dataclass(frozen=True)
class Variant:
    name: str
    reading: str
    overrides: dict = field(hash=False, compare=False)
    profile: Profile
    # A reading of a lost figure: table -> the arena its runs use instead of the table's
    # scenario (a built-in name or a scenario file, relative to the variants file).
    scenarios: dict = field(default_factory=dict, hash=False, compare=False)


def add_parser(sub) -> None:
    c = sub.add_parser("calibrate", help="compare reconstruction variants on the pheromone-off "
                       "arm of Tables 2-4 against the paper")
    c.add_argument("--variants", type=Path, default=None, metavar="FILE",
                   help="TOML file of [[variant]] tables (name, reading, [variant.brain] ...); "
                        "without it only the base runs")
    c.add_argument("--base", default=DEFAULT_BASE, metavar="PROFILE",
                   help="profile the variants override (default %(default)s)")
    add_run_arguments(c, seeds=5, scale=1 / 3, scale_text="1/3", out="runs/calibration",
                      writes="calibration.md and .json")
    c.add_argument("--arm", choices=("off", "on"), default="off",
                   help="the arm run and compared with the paper's: off (default; readings of "
                        "the navigation system) or on (the pheromone mechanism's readings, "
                        "which the off arm cannot see: only in a stage declared for it, "
                        "docs/EXPERIMENTS.md)")
    c.add_argument("--only", default=None, metavar="NAME,...",
                   help="run only these variants (and the base); the report still lists "
                        "every variant of the file")
    c.add_argument("--arena", action="append", default=[], metavar="TABLE=SCENARIO",
                   help="run a table in another arena (a built-in scenario or a file) for every "
                        "variant that names none of its own, e.g. table3=fig6a (the arena "
                        "Table 3 ran in before fig6a-wide); repeatable")
    c.add_argument("--control", choices=LEARNING_MODES, default="learn",
                   help="the robots' learning: learn (default), or a control run on the same "
                        "seeds and compared with it: random (each event rewrites the rules "
                        "the learner would, with random content), random-slots, frozen")
    c.add_argument("--tables", default=",".join(TABLES), metavar="TABLE,...",
                   help="the tables run and compared (default all: %(default)s); the "
                        "distance is over their cells only")


def check_args(p: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    check_run_arguments(p, args, min_seeds=1)
    args.arena = parse_arenas(p, args.arena)
    try:
        args.tables = parse_tables(args.tables)
    except ValueError as exc:
        p.error(str(exc))


def parse_arenas(p: argparse.ArgumentParser, given: list[str]) -> dict[str, str]:
    """``--arena TABLE=SCENARIO`` options as {table: scenario}; a malformed one is refused."""
    arenas = {}
    for item in given:
        table, sep, scenario = item.partition("=")
        if not sep or table not in TABLES or not scenario:
            p.error(f"--arena {item}: expected TABLE=SCENARIO with TABLE one of "
                    f"{', '.join(TABLES)}")
        arenas[table] = scenario
    return arenas


def parse_tables(text: str) -> list[str]:
    """``table3`` or ``table2,table4``: the tables, in the paper's order."""
    names = [t.strip() for t in text.split(",") if t.strip()]
    unknown = [t for t in names if t not in TABLES]
    if unknown or not names:
        raise ValueError(f"--tables {text!r}: expected some of {', '.join(TABLES)}")
    return [t for t in TABLES if t in names]


def load_variants(path: Path | None, base: Profile) -> list[Variant]:
    """The base (no overrides) first, then the file's variants in its order."""
    variants = [Variant(BASE, f"the base profile {base.name!r} as it is", {}, base)]
    if path is None:
        return variants
    renamed = RENAMED_VARIANTS.get(path.name)
    if renamed and not path.exists() and path.parent.resolve() == VARIANTS_FOLDER.resolve():
        raise ProfileError(f"{path}: that file is now called {path.with_name(renamed)}")
    try:
        data = tomllib.loads(path.read_text())
    except (OSError, UnicodeDecodeError) as exc:
        raise ProfileError(f"{path}: cannot read: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ProfileError(f"{path}: not valid TOML: {exc}") from None
    extra = [k for k in data if k != "variant"]
    if extra or not isinstance(data.get("variant", []), list):
        raise ProfileError(f"{path}: expected only [[variant]] tables, found {extra or data}")
    for i, entry in enumerate(data.get("variant", []), start=1):
        where = f"{path}: variant {i}"
        if not isinstance(entry, dict):
            raise ProfileError(f"{where}: expected a [[variant]] table, got {entry!r}")
        name = entry.get("name")
        if not isinstance(name, str) or not _NAME.fullmatch(name):
            raise ProfileError(f"{where}: name must be a word of letters, digits and _.+- "
                               f"(it names a folder), got {name!r}")
        where = f"{path}: variant {name!r}"
        unknown = [k for k in entry if k not in VARIANT_KEYS]
        if unknown:
            raise ProfileError(f"{where}: unknown key {unknown[0]!r}; a variant holds "
                               f"{', '.join(VARIANT_KEYS)}")
        reading = entry.get("reading", "")
        if not isinstance(reading, str):
            raise ProfileError(f"{where}: reading must be a string")
        overrides = {t: entry[t] for t in PROFILE_TABLES if t in entry}
        scenarios = _scenarios(entry.get("scenarios", {}), path, where)
        if any(v.name == name for v in variants):
            if name == BASE and not any(overrides.values()):
                variants[0] = Variant(BASE, reading or variants[0].reading, {}, base)
                continue
            raise ProfileError(f"{where}: the name is used twice"
                               + (" (base is the base profile, with no overrides)"
                                  if name == BASE else ""))
        profile = apply_overrides(base, overrides, name=f"{base.name}+{name}",
                                  description=reading, where=where)
        variants.append(Variant(name, reading, overrides, profile, scenarios))
    return variants


def _scenarios(given, path: Path, where: str) -> dict:
    """A variant's ``[variant.scenarios]``: table -> the arena loaded (a built-in name, or a
    file relative to the variants file), checked before any run."""
    from antnav.world.scenario import ScenarioError

    if not isinstance(given, dict):
        raise ProfileError(f"{where}: scenarios must be a table of table = scenario")
    try:
        return table_arenas(given, base=path.parent, name="scenarios")
    except (TypeError, ValueError, ScenarioError) as exc:
        raise ProfileError(f"{where}: {exc}") from None


def select(variants: list[Variant], only: str | None) -> list[Variant]:
    """The variants to run: those named (and the base), or all."""
    if not only:
        return variants
    names = [n.strip() for n in only.split(",") if n.strip()]
    known = [v.name for v in variants]
    for n in names:
        if n not in known:
            raise ProfileError(f"--only {n}: no such variant; the variants are "
                               f"{', '.join(known)}")
    return [v for v in variants if v.name == BASE or v.name in names]


def paper_scaled(table: str, ticks: int, pheromone: bool = False) -> dict[str, float]:
    """The paper's means of one arm (off unless ``pheromone``) per column, scaled to our
    iterations (events per iteration compared: a run of a third of the paper's length should
    see a third of its events)."""
    paper = TABLES[table]
    scaled = {}
    for c in CELLS:
        mean = paper.mean(pheromone, c)
        assert mean is not None, f"the paper reports every {c} of {table}"
        scaled[c] = mean * ticks / paper.ticks
    return scaled


def distance(ours: dict[tuple[str, str], float], paper: dict[tuple[str, str], float]) -> float:
    """Mean over the cells of |ln(ours / paper)|, ours floored at FLOOR events."""
    return sum(abs(math.log(max(ours[k], FLOOR) / paper[k])) for k in paper) / len(paper)


def distance_spread(cells: dict, floor: float = FLOOR, resamples: int = 400) -> float | None:
    """The seed-to-seed spread of a variant's distance: the standard deviation of the
    distance over ``resamples`` resamplings of its seeds with replacement (a fixed generator,
    so the figure repeats). ``cells``: calibration.json's, table -> column -> values."""
    columns = [cell for table in cells.values() for cell in table.values()]
    seeds = len(columns[0]["values"]) if columns else 0
    if seeds < 2 or any(len(c["values"]) != seeds for c in columns):
        return None
    rng = random.Random(0)
    boots = []
    for _ in range(resamples):
        picks = [rng.randrange(seeds) for _ in range(seeds)]
        # distance() of the resampled means, averaged with fmean as the recorded spreads were
        # (sum()/len rounds differently in the last digit)
        boots.append(statistics.fmean(
            abs(math.log(max(statistics.fmean(c["values"][i] for i in picks), floor)
                         / c["paper_scaled"])) for c in columns))
    return statistics.pstdev(boots)


def learning_score(result: dict) -> float | None:
    """A variant's learning test in one figure: the smallest over the tables of its final
    rule bases' test captures over its random rule bases' (``test_ratio``)."""
    ratios = [d.get("test_ratio") for d in result["diagnostics"].values()]
    return None if not ratios or None in ratios else min(ratios)


# The readings of the pheromone mechanism as the text words them (docs/CONFIG.md): +1 per point
# deposited, the sensor at the robot's centre, a point marking the cell under it.
TEXT_PHEROMONE = {"deposit_increment": "point", "sense_radius": 0.0, "mark_radius": 0.0}


def readings_off_the_text(result: dict) -> int:
    """How many of a variant's pheromone readings differ from the text's (TEXT_PHEROMONE)."""
    given = result["overrides"].get("pheromone", {})
    return sum(1 for k, v in given.items() if k in TEXT_PHEROMONE and v != TEXT_PHEROMONE[k])


def pheromone_choice(results: list[dict]) -> tuple[dict | None, list[dict]]:
    """The declared rule of the pheromone stage (docs/research/pheromone-readings.md): among
    the variants within the noise of the closest on the on arm, the one with the fewest
    readings away from the text's, ties to the lower distance."""
    near = _within_noise(results)
    if not near:
        return None, []
    return min(near, key=lambda r: (readings_off_the_text(r), r["distance"])), near


def _within_noise(results: list[dict]) -> list[dict]:
    """The variants whose distance lies within the noise of the closest one, by distance."""
    ranked = [r for r in results if r["distance"] is not None]
    if not ranked:
        return []
    best = min(ranked, key=lambda r: r["distance"])
    sd = best.get("distance_sd") or 0.0
    return sorted((r for r in ranked
                   if r["distance"] - best["distance"] < math.hypot(sd, r.get("distance_sd")
                                                                   or 0.0) or r is best),
                  key=lambda r: r["distance"])


# The declared rule of the second search (docs/research/second-search.md, committed before
# its runs): two variants' distances are within the noise when they differ by less than the
# spread of their difference, sqrt(sd1^2 + sd2^2); among the variants within the noise of the
# closest, the one whose robots learnt most (learning_score) is chosen, and learning scores
# within LEARNING_TIE of each other go to the lower distance.
LEARNING_TIE = 0.1


def declared_choice(results: list[dict]) -> tuple[dict | None, list[dict]]:
    """The variant the declared rule picks, and the variants within the noise of the
    closest (the candidates it chose among)."""
    near = _within_noise(results)
    if not near:
        return None, []
    scores = [-math.inf if (s := learning_score(r)) is None else s for r in near]
    top = max(scores)
    chosen = next(r for r, s in zip(near, scores) if s >= top - LEARNING_TIE)
    return chosen, near


def main(args: argparse.Namespace) -> int:
    try:
        base = load_profile(args.base)
    except ProfileError as exc:
        print(f"error: --base {exc}", file=sys.stderr)
        return 2
    try:
        variants = load_variants(args.variants, base)
    except ProfileError as exc:
        print(f"error: --variants {exc}", file=sys.stderr)
        return 2
    try:
        chosen = {v.name for v in select(variants, args.only)}
    except ProfileError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    tables = getattr(args, "tables", None) or list(TABLES)
    try:
        arenas = table_arenas(dict(getattr(args, "arena", {}) or {}), name="--arena")
    except (ValueError, TypeError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    specs: dict[str, list[RunSpec]] = {}
    for v in variants:
        folder = args.out / "variants" / v.name
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "profile.toml").write_text(v.profile.to_toml())
        # One arm: off while choosing the navigation system's readings (the on arm is never run
        # then), on only in a stage declared for the pheromone readings.
        specs[v.name] = plan_sweep(
            tables, seeds=args.seeds, first_seed=args.first_seed, arms=(args.arm,),
            profile={v.name: v.profile}, scale=args.scale, out=args.out / "variants",
            learning="final", learning_cache=args.out / "learning-cache",
            arenas={**arenas, **v.scenarios},
            control=getattr(args, "control", "learn"))
    # --only runs a subset; the report still shows every variant whose runs are on disk.
    every = [s for name, group in specs.items() if name in chosen for s in group]
    where = f"cluster {args.cluster}" if args.cluster else f"{args.jobs} jobs"
    print(f"calibrate: {len(chosen)} variants of profile {base.name} x {len(tables)} tables "
          f"x {args.seeds} seeds, pheromone {args.arm} = {len(every)} runs, "
          f"scale {args.scale:g}, {where}; output in {args.out}", file=sys.stderr)
    try:
        with dask_logs_to(args.out / "logs" / "cluster.log" if args.cluster else None):
            timing = run_sweep(every, jobs=args.jobs, cluster=args.cluster, keep_going=True).timing
    except ClusterError as exc:
        print(f"error: {exc}; finished runs are kept (the same command resumes)",
              file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted: finished runs are kept; run the same command to resume",
              file=sys.stderr)
        return 130
    not_run = {s.label: "not run (not in --only)" for name, group in specs.items()
               if name not in chosen for s in group}
    on = args.arm == "on"
    results = summarise(variants, specs, {**not_run, **timing.get("failed", {})}, on, tables)
    ticks = {s.table: s.ticks for s in specs[BASE]}
    doc = {"base": base.record(), "scale": args.scale, "seeds": args.seeds,
           "first_seed": args.first_seed, "floor": FLOOR, "arm": args.arm,
           "control": getattr(args, "control", "learn"),
           "tables": {t: {"ticks": ticks[t], "paper_ticks": TABLES[t].ticks,
                          f"paper_{args.arm}_scaled": paper_scaled(t, ticks[t], on)}
                      for t in tables},
           "timing": timing, "variants": results}
    (args.out / "calibration.json").write_text(json.dumps(doc, indent=2) + "\n")
    report = args.out / "calibration.md"
    report.write_text(render(doc, variants, specs))
    best = next((r for r in results if r["distance"] is not None), None)
    print(timing_line(timing), file=sys.stderr)
    print(f"report: {report}" + (f"; closest: {best['name']} (distance {best['distance']:.3f})"
                                 if best else ""), file=sys.stderr)
    return 1 if timing.get("failed") else 0


def summarise(variants: list[Variant], specs: dict[str, list[RunSpec]],
              failed: dict[str, str], pheromone: bool = False,
              tables: list[str] | None = None) -> list[dict]:
    """Per variant: the cells of ``tables`` (default all three; mean, sd, every seed),
    diagnostics, distance; sorted by distance, failed variants (no distance) last."""
    tables = tables or list(TABLES)
    results = []
    for v in variants:
        cells: dict[str, dict[str, dict]] = {}
        diagnostics, problems, learning = {}, {}, {}
        ours, paper = {}, {}
        for table in tables:
            runs = [s for s in specs[v.name] if s.table == table]
            totals, tests = [], []
            for s in runs:
                if is_done(s):
                    totals.append(json.loads((s.out / "summary.json").read_text())["totals"])
                    if (s.out / LEARNING_FILE).is_file():
                        tests.append(json.loads((s.out / LEARNING_FILE).read_text())["final"])
                else:
                    problems[s.label] = failed.get(s.label, "no complete summary.json")
            scaled = paper_scaled(table, runs[0].ticks, pheromone)
            cells[table] = {}
            for c in CELLS:
                values = [t[c] for t in totals]
                mean = statistics.fmean(values) if values else None
                sd = statistics.stdev(values) if len(values) > 1 else None
                cells[table][c] = {"mean": mean, "sd": sd, "values": values,
                                   "paper_scaled": scaled[c],
                                   "log_ratio": None if mean is None else
                                   math.log(max(mean, FLOOR) / scaled[c])}
                if mean is not None:
                    ours[(table, c)], paper[(table, c)] = mean, scaled[c]
            present = {k: [t[k] for t in totals if t.get(k) is not None] for k in DIAGNOSTICS}
            diagnostics[table] = {k: statistics.fmean(vals) for k, vals in present.items()
                                  if vals}
            if tests and len(tests) == len(totals):  # the learning test, mean per run
                learnt = statistics.fmean(t["learnt"] for t in tests)
                randoms = statistics.fmean(t["random"] for t in tests)
                diagnostics[table].update(test_learnt=learnt, test_random=randoms,
                                          test_ratio=learning_ratio(learnt, randoms))
                learning[table] = {"learnt": [t["learnt"] for t in tests],
                                   "random": [t["random"] for t in tests]}
        complete = not problems and len(ours) == len(tables) * len(CELLS)
        results.append({"name": v.name, "reading": v.reading, "overrides": v.overrides,
                        "scenarios": {t: a.name for t, a in v.scenarios.items()},
                        "profile_hash": v.profile.values_hash(),
                        "distance": distance(ours, paper) if complete else None,
                        "distance_sd": distance_spread(cells) if complete else None,
                        "failed": problems, "cells": cells, "diagnostics": diagnostics,
                        "learning": learning})
    results.sort(key=lambda r: (r["distance"] is None, r["distance"] or 0.0))
    return results


# -- the report -----------------------------------------------------------------


def _short(table: str) -> str:
    return {"table2": "T2", "table3": "T3", "table4": "T4"}[table]


def _num(value: float) -> str:
    return f"{value:.1f}" if abs(value) < 10 else f"{value:.0f}"


def _cell(cell: dict) -> str:
    if cell["mean"] is None:
        return "—"
    sd = "" if cell["sd"] is None else f" ± {_num(cell['sd'])}"
    return f"{_num(cell['mean'])}{sd}"


def _overrides(overrides: dict) -> str:
    parts = [f"{t}.{k} = {json.dumps(v)}" for t, kv in overrides.items() for k, v in kv.items()]
    return ", ".join(f"`{p}`" for p in parts) or "none"


def timing_line(timing: dict) -> str:
    """How long the runs took: wall time, and CPU time, which another user of the machine
    does not inflate (CPU time / jobs: the wall time on that many idle cores)."""
    line = (f"{timing['runs']} runs ({timing['skipped']} resumed from disk); {timing['ran']} "
            f"ran in {timing['wall_time_s'] / 60:.1f} min")
    if timing.get("robot_steps_per_s"):
        line += f", {timing['robot_steps_per_s']:,.0f} robot-steps/s"
    if timing.get("cpu_s"):
        line += (f"; {timing['cpu_s'] / 60:.1f} CPU-minutes, "
                 f"{timing['cpu_s'] / 60 / timing['jobs']:.1f} min on {timing['jobs']} idle cores")
    return line + "."


def render(doc: dict, variants: list[Variant], specs: dict[str, list[RunSpec]]) -> str:
    results, timing = doc["variants"], doc["timing"]
    tables = doc["tables"]
    arm = doc.get("arm", "off")
    if arm == "on":
        arm_text = ("Only the pheromone-**on** arm is run: this stage chooses the pheromone "
                    "mechanism's readings, which the off arm cannot see "
                    "(docs/research/pheromone-readings.md).")
    else:
        names = [t.replace("table", "") for t in tables]
        which = names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]
        arm_text = (f"Only the pheromone-**off** arm of Table{'s' * (len(names) > 1)} {which} "
                    "is run: the reconstruction is chosen without looking at the pheromone "
                    "effect it is meant to test.")
    lines = [f"# antnav: calibration of the reconstruction on the pheromone-{arm} arm", "",
             f"Base profile **{doc['base']['name']}** ({doc['base']['source']}, values hash "
             f"`{doc['base']['hash']}`); {len(results)} variants, {doc['seeds']} seeds each "
             f"({doc['first_seed']}..{doc['first_seed'] + doc['seeds'] - 1}), "
             f"iterations × {doc['scale']:.4g} of the paper's "
             + "(" + ", ".join(f"{_short(t)} {v['ticks']:,} of {v['paper_ticks']:,}"
                               for t, v in tables.items()) + ").", "",
             arm_text, "",
             *([f"**A control, not the learner**: the robots' rules are `{doc['control']}` "
                "(antnav.Swarm's `learning`), on the same seeds as the learner's runs.", ""]
               if doc.get("control", "learn") != "learn" else []),
             f"Events are compared per iteration: the paper's {arm}-arm means (3 runs each) are "
             f"scaled by our iterations over the paper's (× {doc['scale']:.4g}). Each cell is "
             "our mean over seeds ± the standard deviation between seeds. The **distance** is "
             + ("the mean over the nine cells (collisions, captures, monotony × 3 tables) of "
                if len(tables) == 3 else f"the mean over the {3 * len(tables)} cells "
                "(collisions, captures, monotony of the tables run) of ") +
             "|ln(ours / paper scaled)|: 0 is the paper exactly, 0.41 is a factor of 1.5 in "
             f"every cell. A mean of 0 events is floored at {FLOOR:g} events before the "
             "logarithm; ± is its spread over seeds (the standard deviation of the distance "
             "over 400 resamplings of the seeds). **learning** is the learning test's "
             "smallest ratio over the tables of the final rule bases' captures to those of "
             "the random rules they started from (2 or more: they capture at least twice "
             "what random rules do). Variants are sorted by distance; failed ones come last, "
             "without one.", ""]
    lines += [timing_line(timing), ""]
    header = ["#", "variant", "distance", "learning"] + [f"{_short(t)} {c}" for t in tables
                                                         for c in CELLS]
    lines += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines.append("| | **paper (scaled)** | | | " + " | ".join(
        _num(tables[t][f"paper_{arm}_scaled"][c]) for t in tables for c in CELLS) + " |")
    for rank, r in enumerate(results, start=1):
        d = "**failed**" if r["distance"] is None else f"{r['distance']:.3f}"
        if r.get("distance_sd") is not None:
            d += f" ± {r['distance_sd']:.3f}"
        score = learning_score(r)
        lines.append(f"| {rank} | {r['name']} | {d} | "
                     f"{'—' if score is None else f'{score:.2f}'} | " + " | ".join(
                         _cell(r["cells"][t][c]) for t in tables for c in CELLS) + " |")
    if arm == "on":
        chosen, near = pheromone_choice(results)
        rule = "pheromone-readings.md"
        notes = {id(r): f"{readings_off_the_text(r)} off the text" for r in near}
    else:
        chosen, near = declared_choice(results)
        rule = "second-search.md"
        notes = {id(r): "learning " + ("—" if (s := learning_score(r)) is None else f"{s:.2f}")
                 for r in near}
    if chosen is not None:
        lines += ["", f"By the declared rule (docs/research/{rule}): "
                  f"**{chosen['name']}**; within the noise of the closest: "
                  + ", ".join(f"{r['name']} ({r['distance']:.3f}, {notes[id(r)]})"
                              for r in near) + "."]
    lines += ["", "## Variants: the reading each tests", "",
              "| variant | reading | overrides of the base |", "|---|---|---|"]
    for r in results:
        reading = " ".join(r["reading"].split()).replace("|", "\\|") or "—"
        arenas = "".join(f", {_short(t)} arena `{a}`" for t, a in r.get("scenarios", {}).items())
        lines.append(f"| {r['name']} | {reading} | {_overrides(r['overrides'])}{arenas} |")
    failed = [r for r in results if r["failed"]]
    if failed:
        lines += ["", "## Failed or missing runs", ""]
        for r in failed:
            for label, error in r["failed"].items():
                lines.append(f"- {label}: {error}")
    lines += _diagnostics(results, tables)
    lines += _curves(results, specs, tables, arm)
    return "\n".join(lines) + "\n"


def _diagnostics(results: list[dict], tables: dict) -> list[str]:
    shown = [k for k in DIAGNOSTICS
             if any(k in r["diagnostics"].get(t, {}) for r in results for t in tables)]
    if not shown:
        return []
    header = ["variant"] + [f"{_short(t)} {k}" for t in tables for k in shown]
    lines = ["", "## Diagnostics (mean over seeds)", "",
             "`monotony_timeout` / `monotony_circling`: monotony events by cause; "
             "`mean_speed`: d.u. per step; `pheromone_share`: share of robot-ticks on "
             "pheromone (CR or CA above 1); `pheromone_mean_concentration`: the mean "
             "concentration sensed; `steering_share`: of the ticks whose target lay more "
             "than 15 degrees off the heading, the share on which the robot turned towards "
             "it (random rules: about 0.5); `test_learnt` / `test_random`: captures of the "
             "final rule bases of a run / of the random rule bases its robots started from, "
             "in the learning test (python -m antnav.experiments learning; "
             f"{len(TRIALS)} trials per robot), mean over seeds, and `test_ratio` their "
             "ratio.", "",
             "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for r in results:
        cells = []
        for t in tables:
            for k in shown:
                v = r["diagnostics"].get(t, {}).get(k)
                cells.append("—" if v is None else f"{v:.3g}")
        lines.append(f"| {r['name']} | " + " | ".join(cells) + " |")
    return lines


def _curves(results: list[dict], specs: dict[str, list[RunSpec]], tables: dict,
            arm: str) -> list[str]:
    lines = ["", f"## Learning curves (pheromone {arm})", "",
             "Events per 5,000 iterations (all robots of a run, mean over seeds; a shorter "
             "last interval is scaled to 5,000) and the mean length of the intact trails "
             "completed in each interval. " + PAPER_CLAIMS["table4"], ""]
    for r in results:
        lines += ["<details>", f"<summary>{r['name']}</summary>", ""]
        for t in tables:
            done = [s.out for s in specs[r["name"]] if s.table == t and is_done(s)]
            curve = mean_curve(done, tables[t]["ticks"])
            if curve is None:
                continue
            lines += [f"**{TABLES[t].title}**", "", *curve_table({"off": curve}), ""]
        lines += ["</details>", ""]
    return lines
