"""Learning curves: events per 5,000 ticks over a run, from its events.csv and trails.csv."""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

BIN = 5_000  # ticks per bin: the curves count events per 5,000 ticks
EVENTS = ("collision", "capture", "monotony")  # as events.csv names them
CURVE_COLUMNS = ("collisions", "captures", "monotony", "intact_trails")
CURVE_LABELS = {"collisions": "collisions", "captures": "captures", "monotony": "monotony",
                "intact_trails": "intact trails", "trail_length": "trail length (d.u.)"}

# What the paper says of the course of learning, to read beside the curves.
PAPER_CLAIMS = {
    "table2": "The paper gives no curve for Table 2.",
    "table3": "Paper, Figure 7 (mean distance against iterations): with pheromone the mean "
              "distance of intact trails converges faster (see the mean-distance figure).",
    "table4": "Paper, section 4 (Figure 6b): the behaviours are settled by about 24,000 "
              "iterations; from then on intact trails are more frequent and shorter. "
              "Figure 7: with pheromone the mean distance converges faster.",
}


@dataclass(frozen=True)
class Curve:
    """Per bin: [start, end) ticks, events per 5,000 ticks by column, mean trail length."""
    bins: tuple[tuple[int, int], ...]
    rates: dict[str, tuple[float, ...]]
    trail_length: tuple[float | None, ...]


def bins_of(ticks: int, size: int = BIN) -> tuple[tuple[int, int], ...]:
    return tuple((start, min(start + size, ticks)) for start in range(0, ticks, size))


def run_counts(run_dir: Path, ticks: int, size: int = BIN
               ) -> tuple[dict[str, list[int]], list[list[float]]]:
    """Events of one run (all robots) counted per bin of ``size`` ticks, and the intact trails'
    lengths per bin."""
    n = len(bins_of(ticks, size))
    counts = {c: [0] * n for c in CURVE_COLUMNS}
    lengths: list[list[float]] = [[] for _ in range(n)]
    column = dict(zip(EVENTS, CURVE_COLUMNS))
    with open(run_dir / "events.csv") as f:
        for row in csv.DictReader(f):
            kind = column.get(row["event"])
            if kind is not None:
                counts[kind][min(int(row["tick"]) // size, n - 1)] += 1
    with open(run_dir / "trails.csv") as f:
        for row in csv.DictReader(f):
            b = min(int(row["tick"]) // size, n - 1)
            counts["intact_trails"][b] += 1
            lengths[b].append(float(row["length"]))
    return counts, lengths


def mean_curve(run_dirs: list[Path], ticks: int) -> Curve | None:
    """Events per 5,000 ticks, averaged over runs (a short last bin is scaled to 5,000)."""
    bins = bins_of(ticks)
    if not run_dirs or not bins:
        return None
    sums = {c: [0.0] * len(bins) for c in CURVE_COLUMNS}
    pooled: list[list[float]] = [[] for _ in bins]
    for run_dir in run_dirs:
        counts, lengths = run_counts(run_dir, ticks)
        for c in CURVE_COLUMNS:
            for i, v in enumerate(counts[c]):
                sums[c][i] += v
        for i, ls in enumerate(lengths):
            pooled[i] += ls
    rates = {c: tuple(sums[c][i] / len(run_dirs) * BIN / (end - start)
                      for i, (start, end) in enumerate(bins)) for c in CURVE_COLUMNS}
    trail = tuple(sum(ls) / len(ls) if ls else None for ls in pooled)
    return Curve(bins, rates, trail)


def curve_table(curves: dict[str, Curve]) -> list[str]:
    """A markdown table: one row per bin, the columns of each labelled curve (e.g. off, on)."""
    first = next(iter(curves.values()))
    header = ["ticks"]
    for label in curves:
        prefix = f"{label}: " if len(curves) > 1 else ""
        header += [prefix + CURVE_LABELS[c] for c in (*CURVE_COLUMNS, "trail_length")]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for i, (start, end) in enumerate(first.bins):
        cells = [f"{start // 1000:g}k–{end / 1000:g}k"]
        for curve in curves.values():
            cells += [f"{curve.rates[c][i]:.1f}" for c in CURVE_COLUMNS]
            length = curve.trail_length[i]
            cells.append("—" if length is None else f"{length:.0f}")
        lines.append("| " + " | ".join(cells) + " |")
    return lines


# Where the paper says learning settles (Figure 6b: "about 24,000 iterations"), marked on plots.
SETTLED = {"table4": 24_000}


def plot_curves(path: Path, title: str, curves: dict[str, Curve], ticks: int,
                settled: int | None = None) -> Path:
    """Four panels (collisions, captures, monotony, intact trails), one line per curve;
    ``settled``: a dashed line where the paper says behaviours settle."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 6))
    FigureCanvasAgg(fig)
    colours = {"on": "tab:blue", "off": "tab:red"}
    for k, column in enumerate(CURVE_COLUMNS):
        ax = fig.add_subplot(2, 2, k + 1)
        for label, curve in curves.items():
            mids = [(s + e) / 2 for s, e in curve.bins]
            ax.plot(mids, curve.rates[column], marker="o", markersize=3,
                    color=colours.get(label), label=f"pheromone {label}")
        ax.set_title(CURVE_LABELS[column], fontsize=9)
        ax.set_xlabel("iteration", fontsize=8)
        ax.set_ylabel(f"per {BIN:,} iterations", fontsize=8)
        ax.set_ylim(bottom=0)
        ax.set_xlim(0, ticks)
        if settled is not None and settled < ticks:
            ax.axvline(settled, color="grey", ls="--", lw=1,
                       label=f"paper: settled by ~{settled:,}")
        ax.tick_params(labelsize=7)
        if k == 0:
            ax.legend(fontsize=7)
    fig.suptitle(f"{title}: events per {BIN:,} iterations (mean over seeds)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    return path
