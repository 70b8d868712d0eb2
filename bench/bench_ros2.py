"""What ``launch.py --ros2`` costs a lockstep run, and what it publishes a second.

    python bench/bench_ros2.py [--rounds 3] [--ticks 2000] [--robots 5] [-- LAUNCH_FLAGS]

Alternates, round after round, three arms of the same run (``--scenario fig4``, seed 1, pheromone
on): ``off`` (no ROS 2 side), ``on`` (``--ros2``, nobody on the ROS 2 side listening) and
``on+sub`` (``--ros2`` and a subscriber on every key of the domain, standing in for
``ros2 topic echo`` and rviz2: it counts each topic's samples, which gives the published
rates). Each run's speed is the world's own ``ticks_per_s`` (summary.json: first tick to last,
start-up excluded). Prints every run, the medians, each arm's ratio to ``off`` and the rates;
the machine's load average at the start and end, since a busy machine moves every figure.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from antnav.base.transport import free_port, open_session

ROOT = Path(__file__).resolve().parent.parent


class Counter:
    """Every sample of the ROS 2 domain, counted by topic (callbacks only count)."""

    def __init__(self, endpoint: str, domain: int = 0) -> None:
        self.counts: collections.Counter[str] = collections.Counter()
        self.first: dict[str, float] = {}
        self.last: dict[str, float] = {}
        self.lock = threading.Lock()
        self.session = open_session("client", connect=[endpoint])
        self.sub = self.session.declare_subscriber(f"{domain}/**", self._count)

    def _count(self, sample) -> None:
        topic = "/" + "/".join(str(sample.key_expr).split("/")[1:-2])
        now = time.monotonic()
        with self.lock:
            self.counts[topic] += 1
            self.first.setdefault(topic, now)
            self.last[topic] = now

    def rates(self) -> dict[str, float]:
        with self.lock:
            return {t: (n - 1) / (self.last[t] - self.first[t])
                    for t, n in sorted(self.counts.items())
                    if n > 1 and self.last[t] > self.first[t]}

    def close(self) -> None:
        self.sub.undeclare()
        self.session.close()


def one_run(arm: str, ticks: int, robots: int, extra: list[str]) -> tuple[float, dict]:
    port = free_port()
    with tempfile.TemporaryDirectory() as out:
        flags = ["--robots", str(robots), "--ticks", str(ticks), "--scenario", "fig4",
                 "--port", str(port), "--out", out, *extra]
        if arm != "off":
            flags.append("--ros2")
        proc = subprocess.Popen([sys.executable, str(ROOT / "launch.py"), *flags],
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        counter = None
        try:
            if arm == "on+sub":
                counter = Counter(f"tcp/127.0.0.1:{port}")
            _, err = proc.communicate(timeout=1800)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
            rates = counter.rates() if counter else {}
            if counter:
                counter.close()
        if proc.returncode != 0:
            sys.exit(f"{arm}: launch.py exited {proc.returncode}: {err.strip()[-500:]}")
        summary = json.loads((Path(out) / "summary.json").read_text())
    return summary["ticks_per_s"], rates


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--ticks", type=int, default=2000)
    p.add_argument("--robots", type=int, default=5)
    p.add_argument("extra", nargs="*", help="more launch.py arguments (after --)")
    args = p.parse_args()
    arms = ("off", "on", "on+sub")
    print(f"load average at start: {os.getloadavg()[0]:.2f}")
    one_run("off", 200, args.robots, args.extra)  # warm: caches, compiled kernels
    speeds: dict[str, list[float]] = {a: [] for a in arms}
    rates: list[dict] = []
    for r in range(args.rounds):
        order = arms if r % 2 == 0 else arms[::-1]  # ABC CBA ...: drift hits every arm alike
        for arm in order:
            tps, got = one_run(arm, args.ticks, args.robots, args.extra)
            speeds[arm].append(tps)
            if got:
                rates.append(got)
            print(f"round {r + 1} {arm:7s} {tps:7.1f} ticks/s", flush=True)
    print(f"load average at end: {os.getloadavg()[0]:.2f}")
    base = statistics.median(speeds["off"])
    for arm in arms:
        med = statistics.median(speeds[arm])
        print(f"{arm:7s} median {med:7.1f} ticks/s ({min(speeds[arm]):.1f}-"
              f"{max(speeds[arm]):.1f}), {med / base:.3f} of off")
    if rates:
        print("published samples a second (on+sub, median over its runs):")
        for topic in sorted(rates[0]):
            values = [r[topic] for r in rates if topic in r]
            print(f"  {topic:24s} {statistics.median(values):7.1f}")


if __name__ == "__main__":
    main()
