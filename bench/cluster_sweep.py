"""The cost of the cluster path: one sweep on the local pool against the same sweep through a
local Dask scheduler with two one-thread workers, in alternating rounds (ABBA order).

    python bench/cluster_sweep.py                       # 30 runs: all tables, 5 seeds, both arms
    python bench/cluster_sweep.py --rounds 2 --scale 0.1 --json cluster.json

Each cluster round starts a fresh scheduler and fresh workers (``dask scheduler``,
``dask worker --nthreads 1 --nworkers 1``) and waits for both before the clock starts, so the
workers load antnav and its compiled kernels inside the timed sweep, as the pool's spawned
processes do. Timed: the whole ``python -m antnav.experiments reproduce`` command (client start,
runs, report) and the runs alone (timing.json's wall time). Every round's results are
checked equal to the first local round's (summaries' comparable parts, events, trails, field).
Prints the load average and the other busy processes around each round: on a shared machine
the figures mean little without them. Needs ``pip install -e '.[cluster]'``.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DASK = Path(sys.executable).with_name("dask")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def busy_others() -> str:
    """The other processes using CPU now (ps), shortened: who shares the machine."""
    out = subprocess.run(["ps", "-eo", "pcpu,args", "--sort=-pcpu", "--no-headers"],
                         capture_output=True, text=True).stdout.splitlines()
    rows = []
    for line in out[:6]:
        cpu, _, args = line.strip().partition(" ")
        if float(cpu) >= 5 and "cluster_sweep" not in args:
            rows.append(f"{cpu}% {args[:70]}")
    return "; ".join(rows) or "none above 5 %"


def sweep(out: Path, seeds: int, scale: float, extra: list[str]) -> dict:
    argv = [sys.executable, "-m", "antnav.experiments", "reproduce", "all", "--seeds",
            str(seeds), "--scale", str(scale), "--out", str(out), *extra]
    load = os.getloadavg()[0]
    started = time.perf_counter()
    done = subprocess.run(argv, cwd=ROOT, capture_output=True, text=True)
    wall = time.perf_counter() - started
    if done.returncode != 0:
        sys.exit(f"error: {' '.join(argv)} failed:\n{done.stderr[-2000:]}")
    timing = json.loads((out / "timing.json").read_text())
    return {"command_s": wall, "runs_s": timing["wall_time_s"], "cpu_s": timing["cpu_s"],
            "ran": timing["ran"], "load_before": load, "load_after": os.getloadavg()[0],
            "others": busy_others()}


def start_cluster(tmp: Path) -> tuple[str, list[subprocess.Popen]]:
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    log = open(tmp / "dask.log", "a")
    procs = [subprocess.Popen([str(DASK), "scheduler", "--host", "127.0.0.1", "--port",
                               str(port), "--dashboard-address", "127.0.0.1:0"],
                              stdout=log, stderr=log, start_new_session=True, cwd=tmp)]
    procs += [subprocess.Popen([str(DASK), "worker", address, "--nthreads", "1", "--nworkers",
                                "1", "--host", "127.0.0.1", "--no-dashboard"],
                               stdout=log, stderr=log, start_new_session=True, cwd=tmp)
              for _ in range(2)]
    from distributed import Client

    with Client(address, timeout=30, set_as_default=False) as client:
        client.wait_for_workers(2, timeout=60)
    return address, procs


def stop(procs: list[subprocess.Popen]) -> None:
    for p in reversed(procs):
        try:
            os.killpg(p.pid, signal.SIGTERM)
            p.wait(timeout=15)
        except ProcessLookupError:
            pass
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()


def same_results(a: Path, b: Path) -> bool:
    from antnav.world.results import comparable

    runs = sorted(p.parent.relative_to(a) for p in a.glob("runs/*/*/summary.json"))
    for run in runs:
        if comparable(json.loads((a / run / "summary.json").read_text())) != comparable(
                json.loads((b / run / "summary.json").read_text())):
            return False
        for name in ("events.csv", "trails.csv", "pheromone_field.json"):
            if (a / run / name).read_bytes() != (b / run / name).read_bytes():
                return False
    return bool(runs)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=5, help="seeds per arm (default 5: 30 runs)")
    p.add_argument("--scale", type=float, default=0.25,
                   help="of the paper's iterations (default 0.25)")
    p.add_argument("--rounds", type=int, default=3,
                   help="rounds of each, in ABBA order (default 3)")
    p.add_argument("--json", type=Path, default=None, help="also write every figure here")
    args = p.parse_args()
    order = [("local", "cluster"), ("cluster", "local")]
    rows: dict[str, list[dict]] = {"local": [], "cluster": []}
    with tempfile.TemporaryDirectory(prefix="antnav-bench-cluster-") as tmp:
        tmp = Path(tmp)
        reference = None
        for r in range(args.rounds):
            for kind in order[r % 2]:
                out = tmp / f"{kind}-{r}"
                if kind == "local":
                    row = sweep(out, args.seeds, args.scale, ["--jobs", "2"])
                else:
                    address, procs = start_cluster(tmp)
                    try:
                        row = sweep(out, args.seeds, args.scale, ["--cluster", address])
                    finally:
                        stop(procs)
                reference = reference or out
                row["same_results"] = same_results(reference, out)
                rows[kind].append(row)
                print(f"round {r + 1} {kind:<7} command {row['command_s']:6.1f} s, runs "
                      f"{row['runs_s']:6.1f} s, CPU {row['cpu_s']:6.1f} s, {row['ran']} runs, "
                      f"load {row['load_before']:.2f} -> {row['load_after']:.2f}, same: "
                      f"{row['same_results']}; others: {row['others']}", flush=True)
    summary = {}
    for key in ("command_s", "runs_s"):
        local = [r[key] for r in rows["local"]]
        cluster = [r[key] for r in rows["cluster"]]
        summary[key] = {"local_median": statistics.median(local),
                        "cluster_median": statistics.median(cluster),
                        "ratio_of_medians": statistics.median(cluster) / statistics.median(local),
                        "ratio_of_sums": sum(cluster) / sum(local)}
        print(f"{key}: local median {summary[key]['local_median']:.1f} s, cluster median "
              f"{summary[key]['cluster_median']:.1f} s, ratio "
              f"{summary[key]['ratio_of_medians']:.3f}"
              f" (of sums {summary[key]['ratio_of_sums']:.3f})")
    if args.json:
        args.json.write_text(json.dumps({"args": vars(args) | {"json": str(args.json)},
                                         "rounds": rows, "summary": summary}, indent=2) + "\n")
    return 0 if all(r["same_results"] for rs in rows.values() for r in rs) else 1


if __name__ == "__main__":
    sys.exit(main())
