"""antnav benchmark: in-process speed and tick-time split, distributed speed over Zenoh, and the
transport floor (bench/floor.py), for several swarm sizes. Prints one table; ``--json`` saves
every number. See bench/README.md.

    python bench/bench.py [--quick] [--repeat R] [--ticks T] [--robots 1,5,20,50]
                          [--inprocess-robots 1,5,20,50,200] [--profile NAME] [--json FILE]
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import platform
import shlex
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import pymunk
from floor import positive, run_floor, sigint_deferred  # bench/ is this script's sys.path[0]

import antnav.swarm
from antnav.base.settings import DEFAULT, Profile, ProfileError, load_profile
from antnav.launcher.processes import cmdline, program_of
from antnav.pheromone.field import PheromoneField
from antnav.robot.brain import Brain
from antnav.robot.rules import JointCompetition
from antnav.swarm import Swarm
from antnav.world.kernels import CompiledSensing
from antnav.world.scenario import (
    Rect,
    Scenario,
    ScenarioError,
    Target,
    load_scenario,
    scenario_to_toml,
)
from antnav.world.sim import World

ROOT = Path(__file__).resolve().parents[1]

FIG4_MAX_ROBOTS = 50  # above this, the tiled 3 x 3 arena (fig4 has no room for 200)
SEED = 1  # launch.py's default seed: the in-process and distributed runs do the same work
SAMPLE_EVERY_S = 0.2
CATEGORIES = ("sensing", "deciding", "pheromone", "physics")
# What World calls to sense and to find the events' geometry: the compiled kernels
# (world/kernels.py; they fall back to world.sensing themselves, counted once when nested).
SENSING_METHODS = ("tick", "readings", "events", "obstacle_gaps", "touching_pairs")


def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


# -- arenas and tick counts ---------------------------------------------------------------


def tiled_fig4(k: int = 3) -> Scenario:
    """fig4 tiled k x k: k*k copies of its obstacles and targets (same density, same legs).

    Tiles are visited in serpentine order, each tile's six targets in fig4's order, so a
    robot's tour crosses the big arena tile by tile. Starts are left to free_start_poses.
    """
    fig4 = load_scenario("fig4")
    tiles = [(i, j) for j in range(k) for i in (range(k) if j % 2 == 0 else reversed(range(k)))]
    w, h = fig4.width, fig4.height
    return replace(
        fig4, name=f"fig4x{k}", width=k * w, height=k * h,
        obstacles=tuple(Rect(o.x0 + i * w, o.y0 + j * h, o.x1 + i * w, o.y1 + j * h)
                        for i, j in tiles for o in fig4.obstacles),
        targets=tuple(Target(t.x + i * w, t.y + j * h) for i, j in tiles for t in fig4.targets),
        starts=(), robots=200, ticks=300,
        description=f"fig4 tiled {k} x {k} for large swarms (bench/bench.py)")


def arena_for(n: int) -> Scenario:
    return load_scenario("fig4") if n <= FIG4_MAX_ROBOTS else tiled_fig4(3)


def inprocess_ticks(n: int, args: argparse.Namespace) -> int:
    if args.ticks:
        return args.ticks
    if args.quick:
        return 200 if n <= FIG4_MAX_ROBOTS else 50
    return 3000 if n <= FIG4_MAX_ROBOTS else 300


def distributed_ticks(n: int, args: argparse.Namespace) -> int:
    """Also the floor's timed ticks, so both see the same run length."""
    if args.ticks:
        return args.ticks
    if args.quick:
        return 100
    return 2000 if n <= 5 else 500 if n <= 20 else 300 if n <= 50 else 100


# -- in-process, plain and instrumented ----------------------------------------------------


@contextmanager
def instrumented() -> Iterator[dict[str, float]]:
    """Patch the hot functions with time accumulators (seconds per category) for the
    duration of the block, then restore them. Only the outermost timed call counts, and
    nothing counts inside World.add_robot (set-up, outside the run's wall time)."""
    totals = dict.fromkeys(CATEGORIES, 0.0)
    busy = [0]  # > 0 while inside a timed call or add_robot
    patches: list[tuple[Any, str, Any]] = []
    clock = time.perf_counter

    def patch(owner: Any, name: str, make: Callable[[Any], Any]) -> None:
        original = owner.__dict__[name]
        patches.append((owner, name, original))
        setattr(owner, name, functools.wraps(original)(make(original)))

    def timer(category: str) -> Callable[[Any], Any]:
        def make(original: Any) -> Any:
            def timed(*a: Any, **kw: Any) -> Any:
                if busy[0]:
                    return original(*a, **kw)
                busy[0] += 1
                t0 = clock()
                try:
                    return original(*a, **kw)
                finally:
                    totals[category] += clock() - t0
                    busy[0] -= 1
            return timed
        return make

    def untimed(original: Any) -> Any:
        def setup(*a: Any, **kw: Any) -> Any:
            busy[0] += 1
            try:
                return original(*a, **kw)
            finally:
                busy[0] -= 1
        return setup

    try:
        for name in SENSING_METHODS:
            patch(CompiledSensing, name, timer("sensing"))
        patch(Brain, "observe", timer("deciding"))
        patch(Brain, "decide", timer("deciding"))
        # The in-process runner decides in three steps, the competition batched over brains.
        patch(Brain, "competition_inputs", timer("deciding"))
        patch(Brain, "act_on", timer("deciding"))
        patch(antnav.swarm, "joint_winners", timer("deciding"))
        patch(JointCompetition, "winners", timer("deciding"))
        patch(PheromoneField, "read", timer("pheromone"))
        patch(PheromoneField, "deposit", timer("pheromone"))
        patch(pymunk.Space, "step", timer("physics"))
        patch(World, "add_robot", untimed)
        yield totals
    finally:
        for owner, name, original in reversed(patches):
            setattr(owner, name, original)


@dataclass
class InProcess:
    ticks: int
    ticks_per_s: list[float] = field(default_factory=list)
    split_us: dict[str, list[float]] = field(default_factory=dict)  # per tick, per run

    def median_split(self) -> dict[str, float]:
        return {k: statistics.median(v) for k, v in self.split_us.items()}

    def to_dict(self, n: int) -> dict[str, Any]:
        tps = statistics.median(self.ticks_per_s)
        return {"scenario": arena_for(n).name, "ticks": self.ticks, "ticks_per_s": tps,
                "robot_steps_per_s": tps * n, "split_us_per_tick": self.median_split(),
                "samples": {"ticks_per_s": self.ticks_per_s, "split_us_per_tick": self.split_us}}


def measure_inprocess(n: int, ticks: int, repeat: int, profile: Profile) -> InProcess:
    scenario = arena_for(n)
    result = InProcess(ticks, split_us={k: [] for k in (*CATEGORIES, "other")})
    for r in range(repeat):
        run = Swarm(scenario, n, SEED, True, profile, ticks=ticks)  # plain: speed
        run.run()
        result.ticks_per_s.append(run.world.tick / run.wall_time_s)
        with instrumented() as totals:  # separate run: instrumentation costs time
            timed = Swarm(scenario, n, SEED, True, profile, ticks=ticks)
            timed.run()
        if not all(totals.values()):
            log(f"  warning: nothing timed for {[k for k, v in totals.items() if not v]}; "
                "has a patched function been renamed?")
        played = timed.world.tick
        per_tick = {k: v / played * 1e6 for k, v in totals.items()}
        per_tick["other"] = timed.wall_time_s / played * 1e6 - sum(per_tick.values())
        for k, v in per_tick.items():
            result.split_us[k].append(v)
        log(f"  N={n} in-process {r + 1}/{repeat}: {result.ticks_per_s[-1]:.0f} ticks/s")
    return result


# -- distributed (launch.py) and the floor ---------------------------------------------


def _stat_fields(pid: int) -> list[str] | None:
    """Fields of /proc/<pid>/stat after the command name (field 3 onwards); None if gone."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return text[text.rindex(")") + 2:].split()


def children_of(ppid: int) -> dict[int, str]:
    """{pid: start time} of the processes whose parent is ``ppid`` (a scan of /proc)."""
    out = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            fields = _stat_fields(int(entry))
            if fields is not None and int(fields[1]) == ppid:
                out[int(entry)] = fields[19]  # starttime: tells a reused pid apart
    return out


def is_robot(pid: int) -> bool:
    return program_of(cmdline(pid)) == "robot"


def peak_rss_mb(pid: int) -> float | None:
    """VmHWM (peak resident set) in MB of 2**20 bytes; None when the process is gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return None


def kill_tracked(children: dict[int, str], grace_s: float = 5.0) -> None:
    """SIGTERM, then SIGKILL, the launcher's children we saw that still run (same start time,
    so never a stranger that reused the pid)."""
    def alive() -> list[int]:
        return [pid for pid, start in children.items()
                if (f := _stat_fields(pid)) is not None and f[19] == start and f[0] != "Z"]

    for sig in (signal.SIGTERM, signal.SIGKILL):
        for pid in alive():
            try:
                os.kill(pid, sig)
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + grace_s
        while alive() and time.monotonic() < deadline:
            time.sleep(0.1)


def stop_launcher(proc: subprocess.Popen, children: dict[int, str]) -> None:
    """Ctrl-C the launcher (it asks the world to stop and stops its children), a second
    Ctrl-C if it lingers, then SIGKILL; finally stop any child of it still running."""
    with sigint_deferred():
        for sig, wait_s in ((signal.SIGINT, 20.0), (signal.SIGINT, 10.0), (signal.SIGKILL, 5.0)):
            if proc.poll() is not None:
                break
            proc.send_signal(sig)
            try:
                proc.wait(timeout=wait_s)
            except subprocess.TimeoutExpired:
                pass
        kill_tracked(children)


def run_distributed(n: int, ticks: int, workdir: Path, profile: str
                    ) -> tuple[float, float | None]:
    """One ``launch.py`` run: (ticks/s from summary.json, max over robots of peak RSS MB)."""
    scenario = arena_for(n)
    if scenario.name == "fig4":
        scenario_arg = "fig4"
    else:  # a bigger arena travels as a scenario file
        path = workdir / f"{scenario.name}.toml"
        path.write_text(scenario_to_toml(scenario))
        scenario_arg = str(path)
    out = Path(tempfile.mkdtemp(prefix=f"dist-n{n}-", dir=workdir))
    cmd = [sys.executable, "launch.py", "--robots", str(n), "--ticks", str(ticks),
           "--scenario", scenario_arg, "--seed", str(SEED), "--profile", profile,
           "--out", str(out / "run")]
    deadline = time.monotonic() + 120 + 3 * n + ticks / 5  # only a guard against hangs
    children: dict[int, str] = {}
    peaks: dict[int, float] = {}
    with open(out / "launch.stdout", "wb") as so, open(out / "launch.stderr", "wb") as se:
        # Own session: a Ctrl-C of ours reaches the launcher only through stop_launcher().
        proc = subprocess.Popen(cmd, cwd=ROOT, stdin=subprocess.DEVNULL, stdout=so, stderr=se,
                                start_new_session=True)
    try:
        while proc.poll() is None:
            children.update(children_of(proc.pid))
            # Checked every time: a child forked but not yet exec'd still shows the launcher's
            # command line.
            peaks.update({pid: 0.0 for pid in children if pid not in peaks and is_robot(pid)})
            for pid in peaks:
                rss = peak_rss_mb(pid)
                if rss is not None:
                    peaks[pid] = max(peaks[pid], rss)
            if time.monotonic() > deadline:
                raise TimeoutError(f"launch.py with {n} robots overran; logs in {out}")
            time.sleep(SAMPLE_EVERY_S)
    finally:
        stop_launcher(proc, children)
    summary_path = out / "run" / "summary.json"
    if proc.returncode != 0 or not summary_path.exists():
        tail = (out / "launch.stderr").read_text(errors="replace").strip().splitlines()[-3:]
        raise RuntimeError(f"launch.py exited with code {proc.returncode}; logs in {out}: "
                           + " | ".join(tail))
    summary = json.loads(summary_path.read_text())
    if not summary.get("complete") or summary.get("ticks_per_s") is None:
        raise RuntimeError(f"launch.py run incomplete; see {out}")
    shutil.rmtree(out, ignore_errors=True)
    return float(summary["ticks_per_s"]), (max(peaks.values()) if peaks else None)


@dataclass
class Distributed:
    ticks: int
    ticks_per_s: list[float] = field(default_factory=list)
    peak_rss_mb: list[float] = field(default_factory=list)
    floor_ticks_per_s: list[float] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)

    def medians(self) -> dict[str, float | None]:
        def med(xs: list[float]) -> float | None:
            return statistics.median(xs) if xs else None
        dist, flo = med(self.ticks_per_s), med(self.floor_ticks_per_s)
        return {"ticks_per_s": dist, "floor_ticks_per_s": flo,
                "ratio": dist / flo if dist and flo else None,
                # the largest robot process seen in any repeat
                "peak_rss_mb": max(self.peak_rss_mb) if self.peak_rss_mb else None}

    def to_dict(self) -> dict[str, Any]:
        return {"ticks": self.ticks, **self.medians(), "errors": self.errors,
                "samples": {"ticks_per_s": self.ticks_per_s,
                            "floor_ticks_per_s": self.floor_ticks_per_s,
                            "peak_rss_mb": self.peak_rss_mb}}


def measure_distributed(n: int, ticks: int, repeat: int, warmup: int,
                        workdir: Path, profile: str) -> Distributed:
    """Distributed and floor runs alternate, so slow drifts of the machine hit both alike."""
    result = Distributed(ticks)
    for r in range(repeat):
        try:
            tps, rss = run_distributed(n, ticks, workdir, profile)
            result.ticks_per_s.append(tps)
            if rss is not None:
                result.peak_rss_mb.append(rss)
            rss_text = "n/a" if rss is None else f"{rss:.0f} MB"
            log(f"  N={n} distributed {r + 1}/{repeat}: {tps:.0f} ticks/s, "
                f"peak RSS/robot {rss_text}")
        except (RuntimeError, TimeoutError) as exc:
            result.errors.append(f"distributed: {exc}")
            log(f"  N={n} distributed {r + 1}/{repeat} FAILED: {exc}")
        try:
            floor = run_floor(n, ticks, warmup=warmup, log_dir=None)
            result.floor_ticks_per_s.append(float(floor["ticks_per_s"]))
            log(f"  N={n} floor {r + 1}/{repeat}: {floor['ticks_per_s']:.0f} ticks/s")
        except (RuntimeError, TimeoutError) as exc:
            result.errors.append(f"floor: {exc}")
            log(f"  N={n} floor {r + 1}/{repeat} FAILED: {exc}")
    return result


# -- output -----------------------------------------------------------------------------

HEADERS = ("N", "inproc ticks/s", "robot-steps/s", "sensing µs", "deciding µs",
           "pheromone µs", "physics µs", "other µs", "distrib ticks/s", "floor ticks/s",
           "distrib/floor", "peak RSS/robot MB")


def _fmt(value: float | None, digits: int = 0) -> str:
    return "" if value is None else f"{value:,.{digits}f}"


def table(rows: list[dict[str, Any]]) -> str:
    cells = []
    for row in rows:
        ip, d = row.get("inprocess"), row.get("distributed")
        split = ip["split_us_per_tick"] if ip else {}
        ip_failed = "failed" if "inprocess_error" in row else ""
        d_failed = "failed" if d and d["errors"] else ""
        cells.append((
            str(row["robots"]),
            _fmt(ip and ip["ticks_per_s"]) or ip_failed, _fmt(ip and ip["robot_steps_per_s"]),
            *(_fmt(split.get(k)) for k in (*CATEGORIES, "other")),
            _fmt(d and d["ticks_per_s"]) or d_failed,
            _fmt(d and d["floor_ticks_per_s"]) or d_failed,
            _fmt(d and d["ratio"], 2), _fmt(d and d["peak_rss_mb"]),
        ))
    widths = [max([len(h), *(len(c[i]) for c in cells)]) for i, h in enumerate(HEADERS)]
    lines = [" | ".join(h.rjust(w) for h, w in zip(HEADERS, widths)),
             "-+-".join("-" * w for w in widths)]
    lines += [" | ".join(c.rjust(w) for c, w in zip(cell, widths)) for cell in cells]
    return "\n".join(lines)


def machine() -> dict[str, Any]:
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return {"nproc": cpus, "python": platform.python_version(),
            "implementation": platform.python_implementation(), "platform": platform.platform(),
            "loadavg_at_start": [round(x, 2) for x in os.getloadavg()]}


# -- command line -----------------------------------------------------------------------


def robot_list(text: str) -> list[int]:
    """'1,5,20' -> [1, 5, 20]; '' or 'none' -> [] (skip that part)."""
    if text.strip().lower() in ("", "none"):
        return []
    out = []
    for part in text.split(","):
        try:
            value = int(part)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected comma-separated robot counts such as 1,5,20, got {text!r}") from None
        if value < 1:
            raise argparse.ArgumentTypeError(f"robot counts must be at least 1, got {value}")
        out.append(value)
    return sorted(set(out))


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python bench/bench.py",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true",
                   help="few ticks and 1 repeat: a smoke test, not a measurement")
    p.add_argument("--repeat", type=positive, default=None, metavar="R",
                   help="runs per measurement; the table shows medians (default 3; 1 with "
                        "--quick)")
    p.add_argument("--ticks", type=positive, default=None, metavar="T",
                   help="ticks of every run (default: per N and mode, see bench/README.md)")
    p.add_argument("--robots", type=robot_list, default=[1, 5, 20, 50], metavar="N,N,...",
                   help="swarm sizes of the distributed and floor runs (default 1,5,20,50; "
                        "'none' skips them)")
    p.add_argument("--inprocess-robots", type=robot_list, default=[1, 5, 20, 50, 200],
                   metavar="N,N,...",
                   help="swarm sizes of the in-process runs (default 1,5,20,50,200; "
                        "'none' skips them)")
    p.add_argument("--profile", default=DEFAULT, metavar="NAME|FILE",
                   help="the reconstruction every run uses, as launch.py --profile "
                        "(default %(default)s)")
    p.add_argument("--json", type=Path, default=None, metavar="FILE",
                   help="also write every number (medians and samples) to FILE")
    args = p.parse_args(argv)
    try:
        args.loaded_profile = load_profile(args.profile)
    except ProfileError as exc:
        p.error(f"--profile {exc}")
    if Path(args.profile).is_file():  # launch.py runs in the project folder
        args.profile = str(Path(args.profile).resolve())
    if args.repeat is None:
        args.repeat = 1 if args.quick else 3
    if not args.robots and not args.inprocess_robots:
        p.error("nothing to do: --robots and --inprocess-robots are both empty")
    if args.json is not None and args.json.is_dir():
        p.error(f"--json {args.json}: is a directory")
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    command = shlex.join(["python", *(sys.argv if argv is None else [sys.argv[0], *argv])])
    info = machine()
    log(f"antnav bench: {command}")
    workdir = Path(tempfile.mkdtemp(prefix="antnav-bench-"))
    rows: dict[int, dict[str, Any]] = {}
    failed = interrupted = False
    try:
        for n in args.inprocess_robots:
            try:
                ip = measure_inprocess(n, inprocess_ticks(n, args), args.repeat,
                                       args.loaded_profile)
            except (ScenarioError, RuntimeError) as exc:  # e.g. no room for n robots
                log(f"  N={n} in-process FAILED: {exc}")
                rows.setdefault(n, {"robots": n})["inprocess_error"] = str(exc)
                failed = True
                continue
            rows.setdefault(n, {"robots": n})["inprocess"] = ip.to_dict(n)
        warmup = 20 if args.quick else 50
        for n in args.robots:
            d = measure_distributed(n, distributed_ticks(n, args), args.repeat, warmup, workdir,
                                    args.profile)
            rows.setdefault(n, {"robots": n})["distributed"] = d.to_dict()
            failed |= bool(d.errors)
    except KeyboardInterrupt:
        log("interrupted; every process has been stopped; partial results follow")
        failed = interrupted = True
    finally:
        if failed and any(workdir.iterdir()):
            log(f"logs of the failed runs are in {workdir}")
        else:
            shutil.rmtree(workdir, ignore_errors=True)
    ordered = [rows[n] for n in sorted(rows)]
    print(f"machine: {info['nproc']} CPUs, {info['implementation']} {info['python']}, "
          f"{info['platform']}, load average at start {info['loadavg_at_start']}")
    print(f"command: {command}")
    print(f"profile: {args.loaded_profile.name} (values hash {args.loaded_profile.values_hash()})")
    print(f"medians of {args.repeat} run(s); µs are per tick (in-process, instrumented run); "
          f"N > {FIG4_MAX_ROBOTS} runs on fig4 tiled 3 x 3")
    print(table(ordered))
    if args.json is not None:
        doc = {"machine": info, "command": command, "repeat": args.repeat, "quick": args.quick,
               "seed": SEED, "profile": args.loaded_profile.record(), "results": ordered}
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(doc, indent=2) + "\n")
        print(f"json: {args.json}")
    return 130 if interrupted else 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
