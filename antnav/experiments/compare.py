"""``python -m antnav.experiments compare OUT [OUT ...]``: finished experiments side by side.

Each OUT is a folder ``reproduce`` wrote (its ``runs/TABLE/{on,off}-seedNN/``). For every
table and column the command prints, per folder, the off and on means over its seeds, the
increment and the two-sided Mann-Whitney p, beside the paper's increment; then, per folder,
the paper's five headline effects (captures up in Tables 2-4, mean distance down in Tables 3
and 4) and whether collisions rise anywhere, and the learning test of the final rule bases:
each robot against the random rule base it started from (Wilcoxon signed-rank over the
robots), the unpaired test over runs the record used before beside it, and the random rule
bases' spread per robot.
Every figure comes from the runs' own files, so the same folders print the same table.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from dataclasses import dataclass
from pathlib import Path

from .calibrate import distance, paper_scaled
from .learning import LEARNING_FILE, RunTest, ratio, robot_pairs
from .paper import COLUMNS, LABELS, TABLES
from .stats import ALPHA, Comparison, compare, holm, paired

# The paper's headline effects (section 4): (table, column, the sign the paper reports).
HEADLINE = (("table2", "captures", +1), ("table3", "captures", +1), ("table4", "captures", +1),
            ("table3", "mean_distance", -1), ("table4", "mean_distance", -1))


@dataclass(frozen=True)
class Experiment:
    """The runs of one reproduce folder: totals and final learning scores per (table, arm)."""

    out: Path
    profile: str
    seeds: tuple[int, ...]
    totals: dict[tuple[str, bool], list[dict]]
    learning: dict[tuple[str, bool], list[tuple[int, int]]]  # (learnt, random) per run
    robots: dict[tuple[str, bool], list[tuple[int, int]]]  # (learnt, random) per robot
    ticks: dict[str, int]  # table -> the runs' iterations
    arenas: dict[str, str]  # table -> the scenario its runs used (the table's, or --arena's)
    by_seed: dict[tuple[str, bool], dict[int, dict]]  # the totals again, by seed
    ablate: str = ""  # the part of the pheromone mechanism its runs switched off, if any

    @property
    def label(self) -> str:
        """The profile and seeds, and any table run in an arena other than the paper's."""
        moved = "".join(f", {t.replace('table', 'Table ')} in `{a}`"
                        for t, a in sorted(self.arenas.items()) if a != TABLES[t].scenario)
        off = f", without {self.ablate}" if self.ablate else ""
        return f"`{self.profile}` (seeds {self.seeds[0]}–{self.seeds[-1]}{moved}{off})"

    def distance(self, pheromone: bool = False) -> float | None:
        """calibrate's distance of one arm to the paper's nine cells of that arm (None when
        a table's runs are missing)."""
        ours, paper = {}, {}
        for table in TABLES:
            runs = self.totals.get((table, pheromone))
            if not runs:
                return None
            for column, value in paper_scaled(table, self.ticks[table], pheromone).items():
                ours[(table, column)] = statistics.fmean(t[column] for t in runs)
                paper[(table, column)] = value
        return distance(ours, paper)

    def comparison(self, table: str, column: str) -> Comparison | None:
        on, off = self.totals.get((table, True)), self.totals.get((table, False))
        if not on or not off:
            return None
        return compare([t[column] for t in on], [t[column] for t in off])

    def seed_pairs(self, table: str, column: str) -> list[tuple[float, float]]:
        """(on, off) of every seed run on both arms. The two runs of a seed share their start:
        the same start poses and the same first rule bases (each robot's generator is seeded
        by the seed and its id), so they differ only by what pheromone changes."""
        on, off = self.by_seed.get((table, True), {}), self.by_seed.get((table, False), {})
        return [(on[s][column], off[s][column]) for s in sorted(set(on) & set(off))
                if on[s].get(column) is not None and off[s].get(column) is not None]

    def headline_p(self, paired_by_seed: bool = False) -> list[tuple[float | None, bool]]:
        """The five headline effects: each one's two-sided p (Mann-Whitney over the runs, or
        Wilcoxon signed-rank over the seeds' on-off pairs) and whether it goes the paper's way."""
        out = []
        for table, column, sign in HEADLINE:
            c = self.comparison(table, column)
            way = bool(c and c.increment is not None and c.increment * sign > 0)
            p = paired(self.seed_pairs(table, column)).p if paired_by_seed else \
                (c.p if c else None)
            out.append((p, way))
        return out


def load_experiment(out: Path) -> Experiment:
    """Every complete run under ``out/runs``; ValueError when there is none."""
    totals: dict[tuple[str, bool], list[dict]] = {}
    learning: dict[tuple[str, bool], list[tuple[int, int]]] = {}
    robots: dict[tuple[str, bool], list[tuple[int, int]]] = {}
    ticks: dict[str, int] = {}
    by_seed: dict[tuple[str, bool], dict[int, dict]] = {}
    arenas: dict[str, set[str]] = {}
    profiles, seeds, ablations = set(), set(), set()
    for path in sorted(out.glob("runs/*/*-seed*/summary.json")):
        summary = json.loads(path.read_text())
        table = path.parent.parent.name
        if table not in TABLES or not summary.get("complete", True) or summary.get("partial"):
            continue
        key = (table, bool(summary["pheromone"]))
        totals.setdefault(key, []).append(summary["totals"])
        by_seed.setdefault(key, {})[int(summary["seed"])] = summary["totals"]
        ticks[table] = int(summary["ticks"])
        arenas.setdefault(table, set()).add(str(summary.get("scenario", TABLES[table].scenario)))
        profiles.add((summary.get("profile") or {}).get("name", "?"))
        seeds.add(int(summary["seed"]))
        ablations.add(str(summary.get("ablate", "")))
        test = path.parent / LEARNING_FILE
        if test.is_file():
            doc = json.loads(test.read_text())
            final = doc.get("final") or {}
            if "learnt" in final:
                learning.setdefault(key, []).append((final["learnt"], final["random"]))
                robots.setdefault(key, []).extend(
                    robot_pairs([RunTest.from_dict(path.parent, doc)]))
    if not totals:
        raise ValueError(f"{out}: no finished run under {out / 'runs'} (is it a reproduce "
                         "folder?)")
    return Experiment(out, "/".join(sorted(profiles)), tuple(sorted(seeds)), totals, learning,
                      robots, ticks, {t: "/".join(sorted(a)) for t, a in arenas.items()},
                      by_seed, "/".join(sorted(a for a in ablations if a)))


def _mean(value: float | None, column: str) -> str:
    if value is None:
        return "—"
    return f"{value:.0f}" if column != "mean_distance" and value >= 100 else f"{value:.1f}"


def _p(p: float | None) -> str:
    return "—" if p is None else (f"{p:.2g}" if p < 0.001 else f"{p:.3f}")


def _inc(value: float | None) -> str:
    return "—" if value is None else f"{value:+.1f} %"


def render(experiments: list[Experiment]) -> str:
    names = [e.label for e in experiments]
    head = "| table | column | paper | " + " | ".join(f"{n}: off → on | p" for n in names) + " |"
    lines = [head, "|---|---|---|" + "---|---|" * len(experiments)]
    for table, paper in TABLES.items():
        for column in COLUMNS:
            cells = []
            for e in experiments:
                c = e.comparison(table, column)
                if c is None:
                    cells += ["—", "—"]
                    continue
                cells += [f"{_mean(c.off.mean, column)} → {_mean(c.on.mean, column)} "
                          f"({_inc(c.increment)})", _p(c.p)]
            used = sorted({e.arenas.get(table, paper.scenario) for e in experiments})
            lines.append(f"| {table[-1]} ({', '.join(f'`{a}`' for a in used)}) | "
                         f"{LABELS[column]} | "
                         f"{_inc(paper.increment(column))} | " + " | ".join(cells) + " |")
    lines += ["", "| | " + " | ".join(names) + " |", "|---|" + "---|" * len(experiments)]
    rows: dict[str, list[str]] = {
        "headline effects the paper's way at p < 0.05 (of 5)": [],
        "the same after Holm's correction over the five (of 5)": [],
        "headline effects, paired by seed (Wilcoxon signed-rank): raw; after Holm (of 5)": [],
        "collisions up with pheromone (p < 0.05)": [],
        "distance to the paper's nine cells (calibrate's), off arm; on arm": []}
    for e in experiments:
        held = 0
        for table, column, sign in HEADLINE:
            c = e.comparison(table, column)
            held += bool(c and c.p is not None and c.p < ALPHA and c.increment is not None
                         and c.increment * sign > 0)
        up = [t[-1] for t in TABLES if (c := e.comparison(t, "collisions")) and c.p is not None
              and c.p < ALPHA and (c.increment or 0) > 0]
        rows["headline effects the paper's way at p < 0.05 (of 5)"].append(str(held))
        rows["the same after Holm's correction over the five (of 5)"].append(
            str(_held_after_holm(e.headline_p())))
        by_seed = e.headline_p(paired_by_seed=True)
        raw = sum(p is not None and p < ALPHA and way for p, way in by_seed)
        rows["headline effects, paired by seed (Wilcoxon signed-rank): raw; after Holm (of 5)"
             ].append(f"{raw}; {_held_after_holm(by_seed)}")
        rows["collisions up with pheromone (p < 0.05)"].append(
            "Table " + ", ".join(up) if up else "none")
        off, on = e.distance(False), e.distance(True)
        rows["distance to the paper's nine cells (calibrate's), off arm; on arm"].append(
            "; ".join("—" if d is None else f"{d:.3f}" for d in (off, on)))
    for arm, pheromone in (("off", False), ("on", True)):
        label = (f"learning test, pheromone {arm}: learnt / random captures (ratio, p paired "
                 "Wilcoxon over robots, p unpaired Mann–Whitney over runs: the old test) "
                 "T2; T3; T4")
        rows[label] = []
        for e in experiments:
            parts = []
            for table in TABLES:
                pairs = e.learning.get((table, pheromone), [])
                if not pairs:
                    parts.append("—")
                    continue
                learnt, random = [a for a, _ in pairs], [b for _, b in pairs]
                c = compare(learnt, random)
                pr = paired(e.robots.get((table, pheromone), []))
                parts.append(f"{ratio(sum(learnt), sum(random)):.2f} ({_p(pr.p)}, {_p(c.p)})")
            rows[label].append("; ".join(parts))
    label = "random rule bases, captures per robot (mean ± sd, range) T2; T3; T4"
    rows[label] = []
    for e in experiments:  # the same seeds draw the same random rule bases on both arms
        parts = []
        for table in TABLES:
            pr = paired(e.robots.get((table, False)) or e.robots.get((table, True)) or [])
            parts.append("—" if pr.n == 0 else
                         f"{pr.baseline.mean:.1f} ± {pr.baseline.sd or 0:.1f} "
                         f"({pr.low:.0f}–{pr.high:.0f})")
        rows[label].append("; ".join(parts))
    for label, cells in rows.items():
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _held_after_holm(tests: list[tuple[float | None, bool]]) -> int:
    """How many effects go the paper's way and stay significant after Holm's correction over
    all five (an effect the other way still counts among the tests corrected for)."""
    return sum(held and way for held, (_, way) in zip(holm([p for p, _ in tests]), tests))


def add_parser(sub: argparse._SubParsersAction) -> None:
    c = sub.add_parser("compare", help="finished experiments side by side (markdown)",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    c.add_argument("out", nargs="+", type=Path, metavar="OUT",
                   help="folders written by reproduce")


def main(args: argparse.Namespace) -> int:
    try:
        experiments = [load_experiment(out) for out in args.out]
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    sys.stdout.write(render(experiments))
    return 0
