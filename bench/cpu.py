"""CPU per tick of every process of a real distributed run, read from /proc.

Runs ``launch.py`` (distributed, lockstep) and reads each child's CPU time (user + system,
all its threads) at two progress lines: the second one, so start-up is left out, and the
last but one, so the finish is too. Prints ticks/s between them and, per role (world,
pheromone, robot), the CPU microseconds each process spent per tick:

    python bench/cpu.py --robots 5 --ticks 15000
    python bench/cpu.py --robots 50 --ticks 3000 --threads
    python bench/cpu.py --robots 5 --ticks 15000 -- --pheromone off   # flags for launch.py
    python bench/cpu.py --robots 5 --repo /tmp/old-checkout             # another checkout

``--threads`` also splits one robot's CPU by thread (its main thread, the other Python
threads, zenoh's rx/tx/app threads). Progress lines come every few seconds, so a run needs
some 20 s or more to give a figure. Linux only (/proc).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from antnav.base import values
from antnav.base.console import Parser, checked
from antnav.launcher.processes import program_of

ROOT = Path(__file__).resolve().parents[1]
ROLES = ("world", "pheromone", "robot")  # as ``python -m antnav.ROLE`` in launch.py's children
PROGRESS = re.compile(r"tick\s+(\d+)/")


def _cpu_ticks(stat_path: str) -> int | None:
    """utime + stime of /proc/.../stat, in clock ticks (None when the process is gone)."""
    try:
        fields = Path(stat_path).read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return int(fields[11]) + int(fields[12])


def _children(out: str) -> dict[int, str]:
    """pid -> role of the processes launch.py started for the run writing to ``out``."""
    found = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            cmd = Path(f"/proc/{entry}/cmdline").read_bytes().decode().split("\0")
        except OSError:
            continue
        role = program_of(cmd)
        if role in ROLES and any(out in c for c in cmd):
            found[int(entry)] = role
    return found


def _threads(pid: int) -> dict[str, int]:
    """CPU clock ticks per thread of ``pid``, keyed ``name/tid`` (``main`` for the main one)."""
    res = {}
    try:
        tids = os.listdir(f"/proc/{pid}/task")
    except OSError:
        return res
    for tid in tids:
        try:
            stat = Path(f"/proc/{pid}/task/{tid}/stat").read_text()
        except OSError:
            continue
        name = "main" if int(tid) == pid else stat[stat.index("(") + 1:stat.rindex(")")]
        cpu = _cpu_ticks(f"/proc/{pid}/task/{tid}/stat")
        if cpu is not None:
            res[f"{name}/{tid}"] = cpu
    return res


def measure(robots: int, ticks: int, launch_args: list[str], threads: bool = False,
            repo: Path = ROOT) -> dict:
    out = tempfile.mkdtemp(prefix="antnav-cpu-")
    cmd = [sys.executable, str(repo / "launch.py"), "--robots", str(robots), "--ticks",
           str(ticks), "--out", out, *launch_args]
    samples = []
    try:
        with subprocess.Popen(cmd, cwd=repo, stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, text=True) as proc:
            watched = None
            for line in proc.stdout:
                m = PROGRESS.match(line)
                if not m:
                    continue
                kids = _children(out)
                cpu = {pid: _cpu_ticks(f"/proc/{pid}/stat") for pid in kids}
                if watched is None:
                    watched = next((p for p, r in sorted(kids.items()) if r == "robot"), None)
                per_thread = _threads(watched) if threads and watched else {}
                samples.append((int(m.group(1)), time.monotonic(), kids, cpu, per_thread))
            proc.wait()
            if proc.returncode != 0:
                raise RuntimeError(f"launch.py exited with {proc.returncode}")
    finally:
        shutil.rmtree(out, ignore_errors=True)
    if len(samples) < 4:
        raise RuntimeError(f"only {len(samples)} progress lines: run more ticks")
    (t0, w0, kids, c0, th0), (t1, w1, _, c1, th1) = samples[1], samples[-2]
    n, hz = t1 - t0, os.sysconf("SC_CLK_TCK")
    per_role: dict[str, list[float]] = {}
    for pid, role in kids.items():
        if c0.get(pid) is not None and c1.get(pid) is not None:
            per_role.setdefault(role, []).append((c1[pid] - c0[pid]) / hz / n * 1e6)
    result = {"robots": robots, "ticks": n, "ticks_per_s": round(n / (w1 - w0), 1),
              "us_per_tick": {r: round(sum(v) / len(v)) for r, v in per_role.items()},
              "processes": {r: len(v) for r, v in per_role.items()}}
    total = sum(sum(v) for v in per_role.values())
    result["all_us_per_tick"] = round(total)
    result["cores_busy"] = round(total / 1e6 * n / (w1 - w0), 2)
    if threads:
        result["robot_threads_us_per_tick"] = {
            k: round((th1[k] - v) / hz / n * 1e6) for k, v in th0.items() if k in th1}
    return result


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog="python bench/cpu.py", description=__doc__,
               formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--robots", type=int, default=5, help="robot processes (default 5)")
    p.add_argument("--ticks", type=int, default=15000, help="ticks of the run (default 15000)")
    p.add_argument("--seed", type=int, default=3, help="run seed (default 3)")
    p.add_argument("--threads", action="store_true", help="split one robot's CPU by thread")
    p.add_argument("--json", action="store_true", help="print one JSON line instead")
    p.add_argument("--repo", type=Path, default=ROOT,
                   help="the checkout whose launch.py to run (default: this one), for "
                        "before/after figures from another worktree")
    p.add_argument("launch_args", nargs="*", help="more flags for launch.py, after --")
    args = p.parse_args(argv)
    if args.robots < 1 or args.ticks < 1:
        p.error("--robots and --ticks must be >= 1")
    if not (args.repo / "launch.py").is_file():
        p.error(f"--repo {args.repo}: no launch.py there")
    checked(p, values.seed, args.seed, "--seed")
    try:
        r = measure(args.robots, args.ticks, ["--seed", str(args.seed), *args.launch_args],
                    args.threads, args.repo.resolve())
    except RuntimeError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps(r))
        return 0
    print(f"{r['robots']} robots: {r['ticks']} ticks at {r['ticks_per_s']} ticks/s; "
          f"{r['all_us_per_tick']} us CPU per tick ({r['cores_busy']} cores busy)")
    for role, us in r["us_per_tick"].items():
        count = r["processes"][role]
        print(f"  {role:10s} x{count:<3d} {us:7d} us/tick each, {us * count:7d} in all")
    for name, us in sorted(r.get("robot_threads_us_per_tick", {}).items(),
                           key=lambda kv: -kv[1]):
        if us:
            print(f"    robot thread {name:22s} {us:6d} us/tick")
    return 0


if __name__ == "__main__":
    sys.exit(main())
