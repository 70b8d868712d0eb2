"""report.md and the figures of an experiment, from the runs' own files."""

from __future__ import annotations

import csv
import json
import statistics
from pathlib import Path

from antnav.base.settings import Profile

from .curves import PAPER_CLAIMS, SETTLED, curve_table, mean_curve, plot_curves
from .paper import COLUMNS, LABELS, TABLES
from .runner import RunSpec
from .stats import compare, verdict


def load_totals(spec: RunSpec) -> dict:
    return json.loads((spec.out / "summary.json").read_text())["totals"]


def _fmt(value: float | None, digits: int = 1) -> str:
    if value is None:
        return "—"
    if isinstance(value, int) or float(value).is_integer() and digits == 0:
        return str(int(value))
    return f"{value:.{digits}f}"


def _cell(column: str, value: float | None) -> str:
    return _fmt(value, 2 if column == "mean_distance" else 0)


def write_report(out: Path, specs: list[RunSpec], scale: float, timing: dict | None,
                 profile: Profile, learning: str = "all") -> Path:
    """OUT/report.md of a finished sweep; ``learning``: the depth of the learning test the
    sweep ran (reproduce --learning), "none" leaving its section out with a line that says
    so."""
    lines = ["# antnav: the paper's experiments, reproduced", ""]
    lines += [f"Profile **{profile.name}** ({profile.source}; values hash "
              f"`{profile.values_hash()}`): {profile.description or 'no description'}. Every "
              "run's summary.json holds the profile and all its values.", ""]
    seeds = sorted({s.seed for s in specs})
    lines += [f"Seeds {seeds[0]}..{seeds[-1]} ({len(seeds)} per arm), iterations × {scale:g} "
              "of the paper's, every run in-process from random rules. Each table shows our runs, "
              "their means and the paper's means (3 runs each). Spread is the standard "
              "deviation and the 95 % Student-t interval of the mean; p is the two-sided "
              "Mann–Whitney U test of on against off.", ""]
    if timing:
        lines += [f"This experiment ran {timing['ran']} runs ({timing['skipped']} resumed from "
                  f"disk) in {timing['wall_time_s'] / 60:.1f} min"
                  + (f" ({timing['cpu_s'] / 60:.1f} CPU-minutes)" if timing.get("cpu_s") else "")
                  + ".", ""]
    for name in dict.fromkeys(s.table for s in specs):
        lines += _table_section(out, name, [s for s in specs if s.table == name], learning)
    path = out / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def _table_section(out: Path, name: str, specs: list[RunSpec], learning: str = "all"
                   ) -> list[str]:
    paper = TABLES[name]
    ticks = specs[0].ticks
    runs = {(s.pheromone, s.seed): load_totals(s) for s in specs}
    lines = [f"## {paper.title}", "",
             f"Scenario `{specs[0].scenario}`"
             + ("" if specs[0].scenario == paper.scenario else
                f" (the table's arena replaced; the paper's table: `{paper.scenario}`)")
             + f", {paper.robots} robots, {ticks} iterations (paper: {paper.ticks}).", ""]
    header = "| pheromone | seed | " + " | ".join(LABELS[c] for c in COLUMNS) + " |"
    lines += [header, "|" + "---|" * (len(COLUMNS) + 2)]
    for pheromone in (False, True):
        arm = "on" if pheromone else "off"
        for (ph, seed), totals in sorted(runs.items(), key=lambda kv: kv[0][1]):
            if ph == pheromone:
                lines.append(f"| {arm} | {seed} | "
                             + " | ".join(_cell(c, totals[c]) for c in COLUMNS) + " |")
        comparisons = {c: _compare(runs, c) for c in COLUMNS}
        means = [getattr(comparisons[c], arm).mean for c in COLUMNS]
        lines.append(f"| **{arm} mean** | | " + " | ".join(
            f"**{_fmt(m, 2 if c == 'mean_distance' else 1)}**" for c, m in zip(COLUMNS, means))
            + " |")
        lines.append(f"| paper {arm} mean | | " + " | ".join(
            _fmt(paper.mean(pheromone, c), 2) for c in COLUMNS) + " |")
    comparisons = {c: _compare(runs, c) for c in COLUMNS}
    lines.append("| **increment %** | | " + " | ".join(
        f"**{_fmt(comparisons[c].increment, 1)}**" for c in COLUMNS) + " |")
    lines.append("| paper increment % | | " + " | ".join(
        _fmt(paper.increment(c), 1) for c in COLUMNS) + " |")
    lines += ["", "| column | off: sd, 95 % CI | on: sd, 95 % CI | U | p | verdict |",
              "|---|---|---|---|---|---|"]
    for c in COLUMNS:
        cmp = comparisons[c]
        lines.append(f"| {LABELS[c]} | {_spread(cmp.off)} | {_spread(cmp.on)} | "
                     f"{_fmt(cmp.u, 1)} | {_fmt(cmp.p, 3)} | "
                     f"{verdict(cmp.increment, paper.increment(c), cmp.p)} |")
    if name == "table3":
        lines += ["", "The paper prints +307.84 % for intact trails; its own means (51 and 157) "
                  "give +207.84 % (the trails were \"triplicated\", as its text says), which is "
                  "the figure used above."]
    lines += ["", f"![final pheromone field]({_figure_field(out, name, specs)})",
              f"![mean distance of intact trails]({_figure_distance(out, name, specs)})", ""]
    lines += _diagnostics_section(runs)
    if learning == "none":
        lines += ["### The learning test", "",
                  "Not run (reproduce --learning none): without it, nothing here says whether "
                  "the robots' rule bases got better than the random ones they started from.",
                  ""]
    else:
        lines += _learning_section(out, name, specs)
    lines += _curves_section(out, name, specs)
    return lines


def _learning_section(out: Path, name: str, specs: list[RunSpec]) -> list[str]:
    """The learning test of each arm's final rule bases against the random rules the same
    robots started from (antnav.experiments.learning), and the figure of test captures
    against the tick the rule bases were taken at."""
    from .learning import LEARNING_FILE, RunTest, plot_curve, ratio, robot_pairs
    from .stats import paired, spread

    tests = {}
    for spec in specs:
        path = spec.out / LEARNING_FILE
        if path.is_file():
            tests[spec] = RunTest.from_dict(spec.out, json.loads(path.read_text()))
    if not tests:
        return []
    lines = ["### The learning test", "",
             "Captures of each run's final rule bases in the learning test's 38 trials per "
             "robot (python -m antnav.experiments learning; docs/EXPERIMENTS.md), against "
             "the random rule base the same robot started from. Per robot: learnt and random "
             "(mean ± sd over the robots of every seed, the random ones' range), and p of a "
             "two-sided Wilcoxon signed-rank test of each robot's learnt minus its own random "
             "(all 38 trials, then the 24 open ones). p unpaired: the Mann–Whitney test over "
             "the seeds' totals, the test of the older records, kept for comparison.", "",
             "| arm | learnt per robot | random per robot (range) | ratio | p paired | "
             "p paired, open trials | p unpaired | seeker per robot |",
             "|---|---|---|---|---|---|---|---|"]
    for pheromone, arm in ((False, "off"), (True, "on")):
        group = [t for s, t in tests.items() if s.pheromone == pheromone]
        if not group:
            continue
        learnt = [t.total() for t in group]
        random = [t.random_total for t in group]
        c = compare(learnt, random)
        robots = paired(robot_pairs(group))
        mine = [a for a, _ in robot_pairs(group)]
        lines.append(f"| pheromone {arm} | {_spread_mean(spread(mine))} | "
                     f"{_spread_mean(robots.baseline)} ({robots.low:.0f}–{robots.high:.0f}) | "
                     f"{ratio(sum(learnt), sum(random)):.2f} | {_pval(robots.p)} | "
                     f"{_pval(paired(robot_pairs(group, 'open')).p)} | {_pval(c.p)} | "
                     f"{group[0].seeker.total} |")
    path = out / f"{name}_learning.png"
    on = {id(t): s.pheromone for s, t in tests.items()}
    off_first = [t for _, t in sorted(tests.items(), key=lambda st: st[0].pheromone)]
    if plot_curve(off_first, path, label=lambda t: f"pheromone {'on' if on[id(t)] else 'off'}"):
        lines += ["", f"![the learning test against the tick of the rule bases]({path.name})"]
    return lines + [""]


def _pval(p: float | None) -> str:
    return "—" if p is None else (f"{p:.2g}" if p < 0.001 else f"{p:.3f}")


def _spread_mean(s) -> str:
    if s.mean is None:
        return "—"
    return f"{s.mean:.1f}" + ("" if s.sd is None else f" ± {s.sd:.1f}")


# Diagnostics a run's totals may hold (older runs do not: skipped quietly).
DIAGNOSTICS = {"monotony_timeout": "monotony by timeout", "monotony_circling":
               "monotony by circling", "mean_speed": "mean speed (d.u./step)",
               "pheromone_share": "share of ticks on pheromone",
               "pheromone_mean_concentration": "mean concentration sensed",
               "steering_share": "share of turns towards an off-axis target"}


def _diagnostics_section(runs: dict) -> list[str]:
    """Per arm, the mean over seeds of each diagnostic the runs recorded."""
    shown = [k for k in DIAGNOSTICS if any(t.get(k) is not None for t in runs.values())]
    if not shown:
        return []
    lines = ["### Diagnostics (mean over seeds)", "",
             "| arm | " + " | ".join(DIAGNOSTICS[k] for k in shown) + " |",
             "|" + "---|" * (len(shown) + 1)]
    for pheromone, arm in ((False, "off"), (True, "on")):
        cells = []
        for k in shown:
            values = [t[k] for (ph, _), t in runs.items() if ph == pheromone
                      and t.get(k) is not None]
            cells.append(f"{statistics.fmean(values):.3g}" if values else "—")
        lines.append(f"| pheromone {arm} | " + " | ".join(cells) + " |")
    return lines + [""]


def _curves_section(out: Path, name: str, specs: list[RunSpec]) -> list[str]:
    """Events per 5,000 iterations for both arms, beside what the paper says of learning."""
    ticks = specs[0].ticks
    curves = {}
    for pheromone, arm in ((False, "off"), (True, "on")):
        curve = mean_curve([s.out for s in specs if s.pheromone == pheromone], ticks)
        if curve is not None:
            curves[arm] = curve
    if not curves:
        return []
    path = plot_curves(out / f"{name}_curves.png", TABLES[name].title.split(":")[0], curves,
                       ticks, SETTLED.get(name))
    return ["### Learning curves", "",
            "Events per 5,000 iterations (all robots of a run, mean over seeds; a shorter last "
            "interval is scaled to 5,000), and the mean length of the intact trails completed "
            "in each interval (all seeds pooled).", "", PAPER_CLAIMS[name], "",
            *curve_table(curves), "", f"![learning curves]({path.name})", ""]


def _compare(runs: dict, column: str):
    on = [t[column] for (ph, _), t in runs.items() if ph]
    off = [t[column] for (ph, _), t in runs.items() if not ph]
    return compare(on, off)


def _spread(s) -> str:
    if s.sd is None:
        return "—"
    return f"{s.sd:.1f}, [{s.ci95[0]:.1f}, {s.ci95[1]:.1f}]"


def representative(specs: list[RunSpec], pheromone: bool) -> RunSpec:
    """The run of the arm whose captures are the median (lower median: a real run)."""
    arm = [s for s in specs if s.pheromone == pheromone]
    captures = {s: load_totals(s)["captures"] for s in arm}
    median = statistics.median_low(captures.values())
    return next(s for s in arm if captures[s] == median)


def _figure_field(out: Path, name: str, specs: list[RunSpec]) -> str:
    from antnav.runs import draw_field_png
    from antnav.world.scenario import load_scenario

    spec = representative(specs, True)
    path = out / f"{name}_field.png"
    draw_field_png(spec.out, spec.arena or load_scenario(spec.scenario), path=path,
                   title=f"{TABLES[name].title.split(':')[0]}: final pheromone field "
                         f"(pheromone on, seed {spec.seed}, median captures)")
    return path.name


def trail_curve(spec: RunSpec) -> tuple[list[int], list[float]]:
    """Mean length of the intact trails so far, at each intact trail (all robots)."""
    ticks, means, total = [], [], 0.0
    with open(spec.out / "trails.csv") as f:
        for i, row in enumerate(csv.DictReader(f), start=1):
            total += float(row["length"])
            ticks.append(int(row["tick"]))
            means.append(total / i)
    return ticks, means


def _figure_distance(out: Path, name: str, specs: list[RunSpec]) -> str:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8, 4.5))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    finals = []
    for pheromone, colour, marker in ((True, "tab:blue", "o"), (False, "tab:red", "s")):
        for spec in specs:
            if spec.pheromone == pheromone:
                x, y = trail_curve(spec)
                ax.plot(x, y, color=colour, alpha=0.15, lw=0.8)
        rep = representative(specs, pheromone)
        x, y = trail_curve(rep)
        finals += y[-1:]
        ax.plot(x, y, color=colour, lw=1.6, marker=marker, markersize=3, markevery=1,
                label=f"pheromone {'on' if pheromone else 'off'} (seed {rep.seed}; "
                      f"markers: intact trails)")
    if finals:
        # Early trails are few and long: keep the axis on where the curves settle.
        ax.set_ylim(0, min(ax.get_ylim()[1], 3 * max(finals)))
    if name == "table4":
        ax.axhline(200, color="grey", ls="--", lw=1, label="optimum 200 d.u. (target to target)")
    ax.set_xlabel("iteration")
    ax.set_ylabel("mean distance of intact trails (d.u.)")
    ax.set_title(f"{TABLES[name].title.split(':')[0]}: mean distance against iterations "
                 "(faint: every seed)")
    ax.legend(loc="upper right", fontsize=8)
    ax.set_xlim(0, specs[0].ticks)
    path = out / f"{name}_distance.png"
    fig.savefig(path, dpi=110, bbox_inches="tight")
    return path.name
