"""The in-process loop against the naive baseline, side by side in one run.

    python bench/loop.py                          # 5 and 50 robots, 3 rounds
    python bench/loop.py --robots 5 --ticks 5000 --rounds 5

Each round runs, for every swarm size, a fresh process of ``bench/naive_loop.py`` and a fresh
process stepping ``antnav.Swarm`` (fig4, seed 1, the default profile, pheromone on), in turn,
so load that drifts hits both alike. A figure is robot-steps a second over the ticking alone
(set-up and compilation excluded), of wall time and of the process's CPU time (steadier on a
shared machine); the table shows the median and minimum-maximum of the rounds, the ratio
in-process / naive of the medians, and the cost per robot-step. Memory per robot is the
difference of peak resident memory between the largest and smallest swarm, per robot.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

_SWARM = """
import json, resource, sys, time
import antnav
robots, ticks = int(sys.argv[1]), int(sys.argv[2])
swarm = antnav.Swarm("fig4", robots, ticks=ticks, seed=1)
swarm.step(1)  # the kernels are loaded (or compiled) by now
wall, cpu = time.perf_counter(), time.process_time()
swarm.step(ticks - 1)
wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print(json.dumps([robots * (ticks - 1) / wall, robots * (ticks - 1) / cpu, rss]))
"""

_NAIVE = """
import json, resource, sys, time
sys.path.insert(0, sys.argv[3])
import naive_loop
robots, ticks = int(sys.argv[1]), int(sys.argv[2])
wall, cpu = naive_loop.run(robots, ticks)
rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print(json.dumps([wall, cpu, rss]))
"""


def measure(code: str, robots: int, ticks: int) -> list[float]:
    """[robot-steps/s of wall time, of CPU time, peak RSS MB] of one fresh process."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-c", code, str(robots), str(ticks),
                           str(ROOT / "bench")], capture_output=True, text=True, env=env)
    if done.returncode != 0:
        sys.exit(f"error: {done.stderr.strip().splitlines()[-1]}")
    return json.loads(done.stdout)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python bench/loop.py", description=__doc__.split("\n")[0])
    p.add_argument("--robots", default="5,50", help="swarm sizes (default %(default)s)")
    p.add_argument("--ticks", type=int, default=3000, help="ticks per run (default %(default)s)")
    p.add_argument("--naive-ticks", type=int, default=1000,
                   help="ticks per naive run (default %(default)s: it is slow)")
    p.add_argument("--rounds", type=int, default=3, help="runs of each (default %(default)s)")
    p.add_argument("--json", type=Path, help="also write every sample to this file")
    args = p.parse_args(argv)
    sizes = [int(n) for n in args.robots.split(",")]
    samples: dict[str, dict[int, list[list[float]]]] = {"naive": {}, "swarm": {}}
    for r in range(args.rounds):
        for n in sizes:
            print(f"round {r + 1}/{args.rounds}, {n} robots", file=sys.stderr)
            samples["naive"].setdefault(n, []).append(measure(_NAIVE, n, args.naive_ticks))
            samples["swarm"].setdefault(n, []).append(measure(_SWARM, n, args.ticks))
    print(f"load average at the end: {os.getloadavg()[0]:.1f}; "
          f"fig4, seed 1; {args.rounds} rounds; median (min-max)")
    print("| robots | naive robot-steps/s (wall) | naive (CPU time) | "
          "in-process robot-steps/s (wall) | in-process (CPU time) | in-process / naive "
          "(wall, CPU) | µs per robot-step (CPU) |")
    print("|---|---|---|---|---|---|---|")

    def cell(values: list[float]) -> str:
        return f"{statistics.median(values):,.0f} ({min(values):,.0f}-{max(values):,.0f})"

    for n in sizes:
        naive = [s[0] for s in samples["naive"][n]]
        naive_cpu = [s[1] for s in samples["naive"][n]]
        wall = [s[0] for s in samples["swarm"][n]]
        cpu = [s[1] for s in samples["swarm"][n]]
        ratio = statistics.median(wall) / statistics.median(naive)
        ratio_cpu = statistics.median(cpu) / statistics.median(naive_cpu)
        print(f"| {n} | {cell(naive)} | {cell(naive_cpu)} | {cell(wall)} | {cell(cpu)} | "
              f"{ratio:.1f}, {ratio_cpu:.1f} | {1e6 / statistics.median(cpu):.1f} |")
    if len(sizes) > 1:
        lo, hi = min(sizes), max(sizes)
        rss = {n: statistics.median(s[2] for s in samples["swarm"][n]) for n in (lo, hi)}
        print(f"peak RSS: {rss[lo]:.0f} MB at {lo} robots, {rss[hi]:.0f} MB at {hi}: "
              f"{(rss[hi] - rss[lo]) / (hi - lo) * 1024:.0f} kB per robot")
    if args.json:
        args.json.write_text(json.dumps(samples, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
