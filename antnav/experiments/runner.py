"""Plan and run an experiment: every (table, pheromone on/off, seed) run, in parallel, resumable.

Runs go to a process pool on this machine, or, with a cluster address, each run is a task of a
Dask scheduler (antnav/experiments/cluster.py). Either way a run is computed by the same
function and its files are written by the same code, so the results are the same to the last
digit; on a cluster the files travel back as data and this process writes them under OUT.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import os
import sys
import tempfile
import time
from collections.abc import Callable, Generator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

from antnav.base import values
from antnav.base.console import checked
from antnav.base.settings import Profile

from .paper import TABLES

if TYPE_CHECKING:  # a scenario file's arena travels with its runs (to hosts without the file)
    from antnav.world.scenario import Scenario


def add_run_arguments(p: argparse.ArgumentParser, *, seeds: int, scale: float, scale_text: str,
                      out: str, writes: str) -> None:
    """The options every experiment command shares: how many seeds from which, how long, how
    many at once, where they run and where to."""
    p.add_argument("--seeds", type=int, default=seeds, help=f"seeds per arm (default {seeds})")
    p.add_argument("--first-seed", type=int, default=1,
                   help="seeds run from this one (default 1; a fresh set: from 300 up; "
                        "100-299 are reserved)")
    p.add_argument("--scale", type=float, default=scale,
                   help=f"multiplies the paper's iteration counts (default {scale_text})")
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1,
                   help="runs in parallel on this machine (default: the number of cores; "
                        "ignored with --cluster)")
    p.add_argument("--cluster", default=None, metavar="tcp://HOST:8786",
                   help="send each run as a task to this Dask scheduler (its workers: `dask "
                        "worker tcp://HOST:8786`, or dask-jobqueue; pip install "
                        "'antnav[cluster]'; docs/DEPLOY.md); default: the local pool")
    p.add_argument("--out", type=Path, default=Path(out),
                   help=f"folder for runs, {writes} (default {out})")


def check_run_arguments(p: argparse.ArgumentParser, args: argparse.Namespace, *,
                        min_seeds: int, why: str = "") -> None:
    if args.seeds < min_seeds:
        p.error(f"--seeds must be at least {min_seeds}{why}")
    if not 0 < args.scale <= 100:
        p.error("--scale must lie in (0, 100]")
    if args.jobs < 1:
        p.error("--jobs must be at least 1")
    checked(p, values.seed_range, args.first_seed, args.seeds, values.FLAG)
    if args.cluster is not None and not args.cluster.strip():
        p.error("--cluster needs a scheduler address, e.g. tcp://HOST:8786")


@dataclass(frozen=True)
class RunSpec:
    table: str
    scenario: str
    robots: int
    ticks: int
    seed: int
    pheromone: bool
    out: Path
    profile: Profile
    variant: str = ""  # a calibration variant's name (labels only)
    # The direct test of learning on the run's rule bases (antnav.experiments.learning):
    # "" none, "final" the last rule base only, "all" every snapshot.
    learning: str = ""
    learning_cache: Path | None = None  # antnav.experiments.learning.examine_run's cache
    # The arena itself when it comes from a file (None: the built-in of that name), so that a
    # worker on another host needs no copy of the file.
    arena: Scenario | None = None
    # How the robots' rules change (robot.brain.Learning): "learn", or a control ("frozen",
    # "random", "random-slots") run on the same seeds to tell learning from rewriting.
    control: str = "learn"
    # One part of the pheromone mechanism switched off (robot.brain.ABLATIONS; "" none).
    ablate: str = ""
    # Keep each robot's state every ``every`` ticks (antnav.Swarm's ``every``; 0: no series).
    every: int = 0
    # The swept parameters of a grid (antnav.sweep given lists) and this run's values, in
    # order: ("robots", 3), ("brain.population", 50), ... (labels, folders and columns).
    grid: tuple[tuple[str, Any], ...] = ()

    @property
    def work(self) -> int:
        """Robot-steps: the cost of the run, for progress estimates."""
        return self.ticks * self.robots

    @property
    def label(self) -> str:
        run = f"{self.table} {'on ' if self.pheromone else 'off'} seed {self.seed}"
        if self.control != "learn":
            run += f" ({self.control})"
        if self.ablate:
            run += f" (without {self.ablate})"
        if self.grid:
            run += f" [{grid_name(self.grid, ', ')}]"
        return f"{self.variant}: {run}" if self.variant else run


def grid_name(grid: tuple[tuple[str, Any], ...], sep: str = ",") -> str:
    """A grid point in words: ``robots=3,brain.population=50``."""
    return sep.join(f"{k}={v!r}" if isinstance(v, str) else f"{k}={v}" for k, v in grid)


def plan(tables: list[str], seeds: int, scale: float, out: Path, profile: Profile,
         arms: tuple[bool, ...] = (True, False), variant: str = "",
         first_seed: int = 1, learning: str = "",
         learning_cache: Path | None = None) -> list[RunSpec]:
    """Every (table, seed, arm) run under ``profile``, seeds first_seed .. first_seed +
    seeds - 1; ``arms``: pheromone on, off or both; ``learning``: the learning test after
    each run (RunSpec.learning)."""
    runs = []
    for name in tables:
        table = TABLES[name]
        ticks = max(1, round(table.ticks * scale))
        runs += plan_runs(name, table.scenario, table.robots, ticks,
                          range(first_seed, first_seed + seeds), out, profile, arms, variant,
                          learning=learning, learning_cache=learning_cache)
    return runs


def plan_runs(group: str, scenario: str, robots: int, ticks: int, seeds, out: Path,
              profile: Profile, arms: tuple[bool, ...] = (True, False), variant: str = "",
              arena: Scenario | None = None, learning: str = "",
              learning_cache: Path | None = None, control: str = "learn",
              ablate: str = "", every: int = 0,
              grid: tuple[tuple[str, Any], ...] = ()) -> list[RunSpec]:
    """The runs of one group (a table, or a scenario), in OUT/runs/GROUP/{on,off}-seedNN."""
    return [RunSpec(group, scenario, robots, ticks, seed, pheromone,
                    out / "runs" / group / f"{'on' if pheromone else 'off'}-seed{seed:02d}",
                    profile, variant, learning, learning_cache, arena, control,
                    # without pheromone there is no mechanism to ablate: the off run is the
                    # whole mechanism's off run, the same run
                    ablate if pheromone else "", every, grid)
            for seed in seeds for pheromone in arms]


def is_done(spec: RunSpec) -> bool:
    """A finished run of exactly this spec and profile values is on disk, with its learning
    test when the spec asks for one."""
    return simulated(spec) and (not spec.learning or learning_done(spec))


def learning_done(spec: RunSpec) -> bool:
    from .learning import LEARNING_FILE

    path = spec.out / LEARNING_FILE
    if not path.exists():
        return False
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError):
        return False
    return spec.learning == "final" or len(doc.get("learnt", {})) > 1


def simulated(spec: RunSpec) -> bool:
    """A finished run of exactly this spec and profile values is on disk (summary.json is
    written last): a changed profile value never reuses an old run."""
    path = spec.out / "summary.json"
    if not path.exists():
        return False
    try:
        s = json.loads(path.read_text())
    except (OSError, ValueError):
        return False
    return (s.get("complete") is True and s.get("ticks") == spec.ticks
            and s.get("seed") == spec.seed and s.get("pheromone") == spec.pheromone
            and s.get("scenario") == spec.scenario and s.get("robots") == spec.robots
            and (s.get("profile") or {}).get("hash") == spec.profile.values_hash()
            and control_of(s) == spec.control and s.get("ablate", "") == spec.ablate
            # a run without its series (or with another period) is not the run asked for
            and s.get("series_every", 0) == spec.every)


def control_of(summary: dict[str, Any]) -> str:
    """The learning mode a summary.json records (antnav.Swarm's ``learning``): no key for a
    learning run, false when frozen, the control's name otherwise."""
    recorded = summary.get("learning", True)
    if recorded is True:
        return "learn"
    return "frozen" if recorded is False else str(recorded)


def run_one(spec: RunSpec) -> tuple[RunSpec, float, float]:
    """One in-process run, written like ``launch.py --inprocess`` writes it (no picture), and
    its learning test when the spec asks for one. Returns the spec, its wall time and its CPU
    time (which a busy machine does not inflate)."""
    from antnav.robot.brain import ablation, learning_mode
    from antnav.swarm import Swarm  # the simulation and numba: only where a run is computed

    started, cpu = time.perf_counter(), time.process_time()
    if not simulated(spec):
        swarm = Swarm(spec.arena or spec.scenario, spec.robots, spec.seed, spec.pheromone,
                      spec.profile, ticks=spec.ticks,
                      learning=learning_mode(spec.control, "control"),
                      ablate=ablation(spec.ablate), every=spec.every)
        swarm.run()
        swarm.write(spec.out, render=False)
    if spec.learning:
        from .learning import examine_run

        examine_run(spec.out, final_only=spec.learning == "final", cache=spec.learning_cache)
    return spec, time.perf_counter() - started, time.process_time() - cpu


SUMMARY = "summary.json"


def run_to_data(spec: RunSpec, scratch: Path | None = None) -> dict[str, Any]:
    """One run whose files come back as data (a cluster's task): the same :func:`run_one`,
    in a scratch folder of this host (and its learning test's cache there too), every file
    read back byte for byte under its path in the run's folder, the folder removed. The
    caller writes them with :func:`write_run_files`."""
    with tempfile.TemporaryDirectory(prefix="antnav-run-", dir=scratch) as tmp:
        here = dataclasses.replace(
            spec, out=Path(tmp) / "run",
            learning_cache=None if spec.learning_cache is None or scratch is None
            else scratch / "learning-cache")
        _, wall, cpu = run_one(here)
        files = {p.relative_to(here.out).as_posix(): p.read_bytes()
                 for p in sorted(here.out.rglob("*")) if p.is_file()}
    return {"files": files, "wall_s": wall, "cpu_s": cpu}


def write_run_files(out: Path, files: dict[str, bytes]) -> None:
    """A run's files in its folder, summary.json last and atomically: as a run on this machine
    leaves them, so :func:`is_done` and a resumed experiment treat them alike."""
    out.mkdir(parents=True, exist_ok=True)
    for name, data in files.items():
        if name != SUMMARY:
            path = out / name
            if not path.resolve().is_relative_to(out.resolve()):
                raise ValueError(f"a run's file {name!r} lies outside its folder")
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(data)
    tmp = out / (SUMMARY + ".tmp")
    tmp.write_bytes(files[SUMMARY])
    tmp.replace(out / SUMMARY)


# What a backend yields per finished run: its spec, then (wall s, CPU s) or the exception.
Outcome = tuple[RunSpec, "tuple[float, float] | Exception"]


def _local_pool(todo: list[RunSpec], jobs: int) -> Generator[Outcome, None, None]:
    # Worker processes of their own (python -m antnav.experiments.worker), never forked
    # copies of this one nor re-imports of the caller's script: antnav/experiments/pool.py.
    from .pool import local_pool

    return local_pool(todo, jobs)


def execute(specs: list[RunSpec], jobs: int, stream: TextIO = sys.stderr,
            keep_going: bool = False, remote: Callable[[TextIO], Any] | None = None) -> dict:
    """Run what is not done yet, largest first; print runs done, left, the rate and time left.
    ``keep_going``: a run that fails is reported and recorded (``failed``: label -> error),
    and the others go on; otherwise the first failure ends the experiment. ``remote``: instead
    of a local pool of ``jobs`` processes, what makes the backend that takes the runs, called
    with ``stream`` only when there is a run to do (antnav.experiments.sweep passes one for
    ``cluster=``: a :class:`antnav.experiments.cluster.ClusterRunner`, with ``run(todo)``,
    ``threads``, ``address`` and ``close()``); a cluster that cannot take them raises
    :class:`antnav.experiments.cluster.ClusterError` (one line) before or between runs, and
    every run finished until then is on disk."""
    todo = sorted((s for s in specs if not is_done(s)), key=lambda s: -s.work)
    skipped = len(specs) - len(todo)
    if skipped:
        stream.write(f"resuming: {skipped} of {len(specs)} runs already done\n")
    progress = Progress(len(specs), skipped, sum(s.work for s in todo), stream)
    failed: dict[str, str] = {}
    cpu_s = 0.0
    backend = None
    if todo and remote is not None:
        backend = remote(stream)
        jobs = backend.threads
    none: tuple[Outcome, ...] = ()
    try:
        outcomes: Generator[Outcome, None, None] = (
            backend.run(todo) if backend is not None else _local_pool(todo, jobs)
        ) if todo else (outcome for outcome in none)
        # Closed on the way out, so an error or Ctrl-C stops the pool's workers at once.
        with contextlib.closing(outcomes):
            for spec, outcome in outcomes:
                if isinstance(outcome, Exception):
                    if not keep_going:
                        raise outcome
                    seconds = float("nan")
                    failed[spec.label] = f"{type(outcome).__name__}: {outcome}"
                    stream.write(f"FAILED {spec.label}: {failed[spec.label]}\n")
                else:
                    seconds, cpu = outcome
                    cpu_s += cpu
                progress.update(spec, seconds)
    finally:
        if backend is not None:
            backend.close()
    wall = progress.elapsed()
    total_work = progress.total_work
    return {"runs": len(specs), "ran": len(todo), "skipped": skipped, "wall_time_s": wall,
            "robot_steps": total_work,
            "robot_steps_per_s": total_work / wall if wall > 0 and todo else None,
            # CPU seconds of the runs: / jobs, the wall time on as many idle cores.
            "cpu_s": cpu_s, "jobs": jobs, "failed": failed,
            **({"cluster": backend.address} if backend is not None else {})}


class Progress:
    """One line per finished run: runs done of all, the run's time, runs left, the rate, the
    time elapsed and the time left (from the robot-steps done, since runs differ in size)."""

    def __init__(self, runs: int, skipped: int, total_work: int, stream: TextIO) -> None:
        self.runs, self.done, self.total_work, self.stream = runs, skipped, total_work, stream
        self.ran, self.done_work = 0, 0
        self.started = time.perf_counter()

    def elapsed(self) -> float:
        return time.perf_counter() - self.started

    def update(self, spec: RunSpec, seconds: float) -> None:
        self.ran += 1
        self.done += 1
        self.done_work += spec.work
        elapsed = self.elapsed()
        left = (elapsed * (self.total_work - self.done_work) / self.done_work
                if self.done_work else 0.0)
        rate = 60 * self.ran / elapsed if elapsed > 0 else 0.0
        self.stream.write(f"[{self.done:>3}/{self.runs}] {spec.label:<20} {seconds:6.1f} s  | "
                          f"{self.runs - self.done} left, {rate:.1f} runs/min, elapsed "
                          f"{_clock(elapsed)}, about {_clock(left)} to go\n")
        self.stream.flush()


def _clock(seconds: float) -> str:
    seconds = int(round(seconds))
    return f"{seconds // 60}:{seconds % 60:02d}"
