"""What a short run costs beyond its ticking: `launch.py --ticks 300` timed end to end.

    python bench/first_run.py [--runs 5] [--ticks 300] [-- extra launch.py arguments]

For each run: the whole command's wall time, the ticking (``wall_time_s`` in summary.json)
and the overhead between them (starting the processes, joining, writing results, drawing
pheromone.png). Medians and ranges at the end, with the load average at the start, since a
busy machine moves every figure. Runs ``launch.py`` with this interpreter; a ``python``
found through a shim (pyenv's adds ~0.1-0.2 s) costs that on top.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def one_run(ticks: int, extra: list[str]) -> tuple[float, float]:
    with tempfile.TemporaryDirectory() as out:
        started = time.perf_counter()
        done = subprocess.run([sys.executable, str(ROOT / "launch.py"), "--ticks", str(ticks),
                               "--out", out, *extra], capture_output=True, text=True)
        total = time.perf_counter() - started
        if done.returncode != 0:
            sys.exit(f"launch.py exited {done.returncode}: {done.stderr.strip()[-500:]}")
        ticking = json.loads((Path(out) / "summary.json").read_text())["wall_time_s"]
    return total, ticking


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=5)
    p.add_argument("--ticks", type=int, default=300)
    p.add_argument("extra", nargs="*", help="more launch.py arguments (after --)")
    args = p.parse_args()
    print(f"load average at start: {os.getloadavg()[0]:.2f}")
    one_run(args.ticks, args.extra)  # warm: caches, page cache
    totals, overheads = [], []
    for i in range(args.runs):
        total, ticking = one_run(args.ticks, args.extra)
        totals.append(total)
        overheads.append(total - ticking)
        print(f"run {i + 1}: total {total:.2f} s, ticking {ticking:.2f} s, "
              f"overhead {total - ticking:.2f} s")
    print(f"median total {statistics.median(totals):.2f} s "
          f"({min(totals):.2f}-{max(totals):.2f}); median overhead "
          f"{statistics.median(overheads):.2f} s ({min(overheads):.2f}-{max(overheads):.2f})")


if __name__ == "__main__":
    main()
