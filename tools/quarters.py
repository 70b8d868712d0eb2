"""Events per quarter of the run, mean per run, for one table of a reproduce folder.

    python tools/quarters.py runs/fresh-default table2

Reads every run's events.csv under OUT/runs/TABLE/{off,on}-seed*/ and prints, per arm, the
captures, collisions and monotony events in each quarter of the run's ticks, averaged over the
runs (docs/research/paper-test-fresh-seeds.md). Deterministic: the runs' own files.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from antnav.experiments.curves import run_counts

# What the research page reports per quarter (the curves' columns of those events).
COLUMNS = ("captures", "collisions", "monotony")


def quarters(folder: Path, table: str, arm: str) -> tuple[int, dict[str, list[float]]]:
    """(runs, {column: mean count per run in each quarter}), from the learning curves' own
    counting (antnav.experiments.curves.run_counts) with bins of a quarter of the run."""
    sums = {c: [0] * 4 for c in COLUMNS}
    runs = sorted((folder / "runs" / table).glob(f"{arm}-seed*/summary.json"))
    for summary in runs:
        ticks = json.loads(summary.read_text())["ticks"]
        counts, _ = run_counts(summary.parent, ticks, size=-(-ticks // 4))
        for c in COLUMNS:
            for q, v in enumerate(counts[c]):
                sums[c][q] += v
    n = max(1, len(runs))
    return len(runs), {c: [round(v / n, 1) for v in sums[c]] for c in COLUMNS}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("folder", type=Path)
    p.add_argument("table")
    args = p.parse_args(argv)
    for arm in ("off", "on"):
        runs, per = quarters(args.folder, args.table, arm)
        if not runs:
            print(f"{arm}: no runs under {args.folder / 'runs' / args.table}")
            continue
        print(f"{arm} ({runs} runs): " + "; ".join(
            f"{c} {', '.join(f'{v:g}' for v in per[c])}" for c in COLUMNS))
    return 0


if __name__ == "__main__":
    sys.exit(main())
