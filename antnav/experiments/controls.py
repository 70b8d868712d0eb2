"""``python -m antnav.experiments controls LEARNER CONTROL``: two ``calibrate`` folders of the
same variants and seeds, one run as they are and one as a control (``calibrate --control
random``), side by side: per variant and table, the learner's captures and collisions against
the control's (summed, and paired robot by robot), the mean speed, Table 3's captures per
quarter and its collision rate over Table 2's, the off-arm cells within ×1.5 of the paper,
and the choice made by the speed-and-arena stage's declared rule
(docs/research/speed-arena-stage.md):

1. eligible: the learner captures more *and* collides less than its control in Tables 2 and 4
   together (summed over robots and seeds);
2. among the eligible, the most of the nine cells within ×1.5 of the paper's;
3. ties: the lowest distance.

Writes ``LEARNER/controls.md`` and ``controls.json`` and prints the ranking."""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

from .curves import run_counts
from .paper import TABLES
from .stats import paired

WITHIN = math.log(1.5)  # a cell "within ×1.5" of the paper's: |ln(ours / paper)| <= ln 1.5
SEEKING_TABLES = ("table2", "table4")  # the rule's tables: with and without obstacles


def _per_robot_iteration(table: str, column: str, pheromone: bool = False) -> float:
    paper = TABLES[table]
    return (paper.mean(pheromone, column) or 0.0) / (paper.robots * paper.ticks)


# Paper, Tables 3 and 2's off arms: collisions per robot-iteration, Table 3's over Table 2's.
PAPER_T3_OVER_T2 = (_per_robot_iteration("table3", "collisions")
                    / _per_robot_iteration("table2", "collisions"))
# Paper, Table 4's on arm: the intact trails' length per robot-iteration, the least mileage a
# robot must cover (it also drives legs that were not intact).
PAPER_MILEAGE = (_per_robot_iteration("table4", "intact_trails", True)
                 * (TABLES["table4"].mean(True, "mean_distance") or 0.0))


def add_parser(sub) -> None:
    c = sub.add_parser("controls", help="two calibrate folders, the learner and a control, "
                                        "side by side, and the speed-and-arena stage's rule")
    c.add_argument("learner", type=Path, help="calibrate --out of the variants as they are")
    c.add_argument("control", type=Path, help="calibrate --out of the same variants and seeds "
                                              "run with --control random (or another)")


@dataclass(frozen=True)
class TableFigures:
    """One variant's table: the learner's and the control's totals, paired per robot."""

    captures: int
    control_captures: int
    collisions: int
    control_collisions: int
    captures_p: float | None  # two-sided Wilcoxon signed-rank over the robots
    collisions_p: float | None
    robots: int
    mean_speed: float | None  # d.u. per robot-iteration, the learner's
    control_mean_speed: float | None
    collisions_per_robot_iteration: float
    # The learning test (frozen trials) of the final rule bases, summed over the runs: the
    # learner's, the control's, and the random ones both started from (None: not run).
    test_learner: int | None = None
    test_control: int | None = None
    test_random: int | None = None


@dataclass(frozen=True)
class Candidate:
    name: str
    cells_within: int
    distance: float | None
    eligible: bool
    tables: dict[str, TableFigures]
    table3_quarters: list[float]  # captures per run in each quarter of Table 3's runs
    table3_over_table2: float | None  # collisions per robot-iteration, Table 3's over Table 2's


def main(args: argparse.Namespace) -> int:
    try:
        learner = json.loads((args.learner / "calibration.json").read_text())
        control = json.loads((args.control / "calibration.json").read_text())
    except (OSError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    problem = mismatch(learner, control)
    if problem:
        print(f"error: {args.learner} and {args.control}: {problem}", file=sys.stderr)
        return 2
    candidates = [candidate(args.learner, args.control, v, learner["tables"])
                  for v in learner["variants"] if v["distance"] is not None]
    ranked = rank(candidates)
    doc = {"learner": str(args.learner), "control": str(args.control),
           "arm": learner.get("arm", "off"),
           "control_mode": control.get("control", "learn"),
           "seeds": [learner["first_seed"], learner["first_seed"] + learner["seeds"] - 1],
           "paper_mileage": PAPER_MILEAGE, "paper_table3_over_table2": PAPER_T3_OVER_T2,
           "ranking": [asdict(c) for c in ranked],
           "chosen": next((c.name for c in ranked if c.eligible), None)}
    (args.learner / "controls.json").write_text(json.dumps(doc, indent=1) + "\n")
    (args.learner / "controls.md").write_text(render(doc, ranked))
    print(render(doc, ranked))
    return 0


def mismatch(learner: dict, control: dict) -> str:
    """Why two calibration.json documents are not a learner and its control ("" when they
    are): the same seeds, scale, arm, tables, base and variants, the second run as a control."""
    if learner.get("control", "learn") != "learn":
        return f"the first is a control ({learner['control']}), not the learner"
    if control.get("control", "learn") == "learn":
        return "the second is not a control (run it with calibrate --control random)"
    for key in ("seeds", "first_seed", "scale", "arm"):
        if learner.get(key) != control.get(key):
            return f"they ran another {key} ({learner.get(key)} and {control.get(key)})"
    if list(learner.get("tables", {})) != list(control.get("tables", {})):
        return "they ran other tables"
    if (learner.get("base") or {}).get("hash") != (control.get("base") or {}).get("hash"):
        return "they ran other base profiles"
    missing = {v["name"] for v in learner["variants"]} - {v["name"] for v in control["variants"]}
    if missing:
        return f"the control has no run of {', '.join(sorted(missing))}"
    if not set(SEEKING_TABLES) <= set(learner.get("tables", {})):
        return "the rule needs Tables 2 and 4"
    return ""


def rank(candidates: list[Candidate]) -> list[Candidate]:
    """The declared rule's order: eligible first, then the most cells within ×1.5, then the
    lowest distance."""
    return sorted(candidates, key=lambda c: (not c.eligible, -c.cells_within,
                                             math.inf if c.distance is None else c.distance))


def candidate(learner: Path, control: Path, variant: dict, tables: dict) -> Candidate:
    name = variant["name"]
    cells = [cell for table in variant["cells"].values() for cell in table.values()]
    within = sum(1 for c in cells if c["log_ratio"] is not None and abs(c["log_ratio"]) <= WITHIN)
    figures = {t: table_figures(learner / "variants" / name / "runs" / t,
                                control / "variants" / name / "runs" / t, tables[t]["ticks"])
               for t in variant["cells"]}
    seeking = [figures[t] for t in SEEKING_TABLES if t in figures]
    eligible = bool(seeking) and \
        sum(f.captures for f in seeking) > sum(f.control_captures for f in seeking) and \
        sum(f.collisions for f in seeking) < sum(f.control_collisions for f in seeking)
    quarters = quarter_captures(learner / "variants" / name / "runs" / "table3",
                                tables["table3"]["ticks"]) if "table3" in figures else []
    ratio = None
    if "table2" in figures and "table3" in figures and \
            figures["table2"].collisions_per_robot_iteration > 0:
        ratio = (figures["table3"].collisions_per_robot_iteration
                 / figures["table2"].collisions_per_robot_iteration)
    return Candidate(name, within, variant["distance"], eligible, figures, quarters, ratio)


def _robots(folder: Path) -> dict[tuple[str, int], dict]:
    """Every robot of every run in a table's folder, keyed by (run folder, robot id)."""
    out = {}
    for summary in sorted(folder.glob("*/summary.json")):
        doc = json.loads(summary.read_text())
        for robot in doc["per_robot"]:
            out[(summary.parent.name, robot["robot"])] = robot
    return out


def _tests(folder: Path) -> tuple[int, int] | None:
    """The learning test's final (learnt, random) captures summed over a table's runs."""
    finals = []
    for path in sorted(folder.glob("*/learning.json")):
        final = json.loads(path.read_text()).get("final") or {}
        if "learnt" in final:
            finals.append((int(final["learnt"]), int(final["random"])))
    if not finals or len(finals) != len(list(folder.glob("*/summary.json"))):
        return None
    return sum(a for a, _ in finals), sum(b for _, b in finals)


def table_figures(learner: Path, control: Path, ticks: int) -> TableFigures:
    mine, theirs = _robots(learner), _robots(control)
    tested, tested_control = _tests(learner), _tests(control)
    keys = sorted(set(mine) & set(theirs))
    caps = [(mine[k]["captures"], theirs[k]["captures"]) for k in keys]
    cols = [(mine[k]["collisions"], theirs[k]["collisions"]) for k in keys]

    def speed(robots: dict, which: list) -> float | None:
        values = [robots[k]["mean_speed"] for k in which if robots[k].get("mean_speed") is not None]
        return statistics.fmean(values) if values else None

    return TableFigures(
        captures=sum(a for a, _ in caps), control_captures=sum(b for _, b in caps),
        collisions=sum(a for a, _ in cols), control_collisions=sum(b for _, b in cols),
        captures_p=paired(caps).p, collisions_p=paired(cols).p, robots=len(keys),
        mean_speed=speed(mine, keys), control_mean_speed=speed(theirs, keys),
        collisions_per_robot_iteration=sum(a for a, _ in cols) / max(1, len(keys) * ticks),
        test_learner=None if tested is None else tested[0],
        test_control=None if tested_control is None else tested_control[0],
        test_random=None if tested is None else tested[1])


def quarter_captures(folder: Path, ticks: int) -> list[float]:
    """Captures per run in each quarter of the runs in a table's folder (the learning curves'
    own counting, antnav.experiments.curves.run_counts, with bins of a quarter)."""
    runs = sorted(e.parent for e in folder.glob("*/events.csv"))
    if not runs:
        return []
    per_run = [run_counts(run, ticks, size=math.ceil(ticks / 4))[0]["captures"] for run in runs]
    return [sum(r[q] for r in per_run) / len(runs) for q in range(len(per_run[0]))]


def _p(p: float | None) -> str:
    return "—" if p is None else f"{p:.2g}"


def _test(f: TableFigures) -> str:
    if f.test_learner is None:
        return "—"
    return f"{f.test_learner} / {'—' if f.test_control is None else f.test_control} / " \
           f"{f.test_random}"


def _speed(v: float | None) -> str:
    return "—" if v is None else f"{v:.2f}"


def render(doc: dict, ranked: list[Candidate]) -> str:
    first, last = doc["seeds"]
    lines = ["# The learner against its control, and the speed-and-arena stage's rule", "",
             f"Learner: `{doc['learner']}`; control (`{doc['control_mode']}`): "
             f"`{doc['control']}`; seeds {first}–{last}, pheromone {doc['arm']}. Figures on "
             "the seeds a choice is made on are **calibration**.", "",
             "Rule (docs/research/speed-arena-stage.md): eligible when the learner captures "
             "more and collides less than its control in Tables 2 and 4 together; then the "
             "most of the nine cells within ×1.5 of the paper; then the lowest distance.", "",
             "| rank | candidate | eligible | cells within ×1.5 | distance | T3 / T2 collision "
             f"rate (paper {doc['paper_table3_over_table2']:.2f}) | T3 captures per quarter |",
             "|---|---|---|---|---|---|---|"]
    for i, c in enumerate(ranked, start=1):
        ratio = "—" if c.table3_over_table2 is None else f"{c.table3_over_table2:.2f}"
        quarters = ", ".join(f"{q:.1f}" for q in c.table3_quarters)
        lines.append(f"| {i} | `{c.name}` | {'yes' if c.eligible else 'no'} | "
                     f"{c.cells_within} of 9 | {c.distance:.3f} | {ratio} | {quarters} |")
    lines += ["", f"**Chosen by the rule**: `{doc['chosen']}`." if doc["chosen"] else
              "**No candidate is eligible**: nothing is chosen.", "",
              "## Per table: learner against control (sums over robots and seeds; p: "
              "Wilcoxon signed-rank, paired per robot, two-sided)", "",
              f"Mean speed in d.u. a robot-iteration; the paper's Table 4 on arm implies at "
              f"least {doc['paper_mileage']:.2f} on intact trails alone.", "",
              "The learning test: captures in the frozen trials of the final rule bases, the "
              "learner's / the control's / the random ones both started from.", "",
              "| candidate | table | captures: learner / control (p) | collisions: learner / "
              "control (p) | mean speed: learner / control | learning test |",
              "|---|---|---|---|---|---|"]
    for c in ranked:
        for table, f in c.tables.items():
            lines.append(f"| `{c.name}` | {table} | {f.captures} / {f.control_captures} "
                         f"({_p(f.captures_p)}) | {f.collisions} / {f.control_collisions} "
                         f"({_p(f.collisions_p)}) | {_speed(f.mean_speed)} / "
                         f"{_speed(f.control_mean_speed)} | {_test(f)} |")
    return "\n".join(lines) + "\n"
