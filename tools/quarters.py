"""Events per quarter of the run, mean per run, for one table of a reproduce folder.

    python tools/quarters.py runs/fresh-default table2

Reads every run's events.csv under OUT/runs/TABLE/{off,on}-seed*/ and prints, per arm, the
captures, collisions and monotony events in each quarter of the run's ticks, averaged over the
runs (docs/research/paper-test-fresh-seeds.md). Deterministic: the runs' own files.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from collections import Counter
from pathlib import Path

KINDS = ("capture", "collision", "monotony")


def quarters(folder: Path, table: str, arm: str) -> tuple[int, dict[str, list[float]]]:
    """(runs, {event kind: mean count per run in each quarter})."""
    counts: Counter = Counter()
    runs = sorted((folder / "runs" / table).glob(f"{arm}-seed*/summary.json"))
    for summary in runs:
        ticks = json.loads(summary.read_text())["ticks"]
        with open(summary.parent / "events.csv", newline="") as f:
            for row in csv.DictReader(f):
                counts[(row["event"], min(3, int(row["tick"]) * 4 // ticks))] += 1
    n = max(1, len(runs))
    return len(runs), {k: [round(counts[(k, q)] / n, 1) for q in range(4)] for k in KINDS}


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
            f"{k} {', '.join(f'{v:g}' for v in per[k])}" for k in KINDS))
    return 0


if __name__ == "__main__":
    sys.exit(main())
