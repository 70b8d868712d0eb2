"""Plan and run an experiment: every (table, pheromone on/off, seed) run, in parallel, resumable."""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

from antnav.profiles import Profile

from .paper import TABLES


def add_run_arguments(p: argparse.ArgumentParser, *, seeds: int, scale: float, scale_text: str,
                      out: str, writes: str) -> None:
    """The options every experiment command shares: how many seeds from which, how long, how
    many at once and where to."""
    p.add_argument("--seeds", type=int, default=seeds, help=f"seeds per arm (default {seeds})")
    p.add_argument("--first-seed", type=int, default=1,
                   help="seeds run from this one (default 1; a fresh set: e.g. 11)")
    p.add_argument("--scale", type=float, default=scale,
                   help=f"multiplies the paper's iteration counts (default {scale_text})")
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1,
                   help="runs in parallel (default: the number of cores)")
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
    if args.first_seed < 0:
        p.error("--first-seed must be >= 0")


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

    @property
    def work(self) -> int:
        """Robot-steps: the cost of the run, for progress estimates."""
        return self.ticks * self.robots

    @property
    def label(self) -> str:
        run = f"{self.table} {'on ' if self.pheromone else 'off'} seed {self.seed}"
        return f"{self.variant}: {run}" if self.variant else run


def plan(tables: list[str], seeds: int, scale: float, out: Path, profile: Profile,
         arms: tuple[bool, ...] = (True, False), variant: str = "",
         first_seed: int = 1, learning: str = "",
         learning_cache: Path | None = None) -> list[RunSpec]:
    """Every (table, seed, arm) run under ``profile``, seeds first_seed .. first_seed +
    seeds - 1; ``arms``: pheromone on, off or both; ``learning``: the learning test after
    each run (RunSpec.learning)."""
    specs = []
    for name in tables:
        table = TABLES[name]
        ticks = max(1, round(table.ticks * scale))
        for seed in range(first_seed, first_seed + seeds):
            for pheromone in arms:
                run_dir = out / "runs" / name / f"{'on' if pheromone else 'off'}-seed{seed:02d}"
                specs.append(RunSpec(name, table.scenario, table.robots, ticks, seed, pheromone,
                                     run_dir, profile, variant, learning, learning_cache))
    return specs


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
            and (s.get("profile") or {}).get("hash") == spec.profile.values_hash())


def run_one(spec: RunSpec) -> tuple[RunSpec, float, float]:
    """One in-process run, written like ``launch.py --inprocess`` writes it (no picture).
    Returns the spec, its wall time and its CPU time (which a busy machine does not inflate)."""
    from antnav.launcher.inprocess import run_inprocess
    from antnav.launcher.outputs import write_inprocess_run
    from world.scenario import load_scenario

    started, cpu = time.perf_counter(), time.process_time()
    p = spec.profile
    if not simulated(spec):
        run = run_inprocess(load_scenario(spec.scenario), spec.robots, spec.ticks, spec.seed,
                            spec.pheromone, p.world, p.brain, p.field)
        write_inprocess_run(run, spec.out, ticks=spec.ticks, pheromone=spec.pheromone,
                            render=False, profile=p)
    if spec.learning:
        from .learning import examine_run

        examine_run(spec.out, final_only=spec.learning == "final", cache=spec.learning_cache)
    return spec, time.perf_counter() - started, time.process_time() - cpu


def execute(specs: list[RunSpec], jobs: int, stream: TextIO = sys.stderr,
            keep_going: bool = False) -> dict:
    """Run what is not done yet, largest first; print runs done, left and time left.
    ``keep_going``: a run that fails is reported and recorded (``failed``: label -> error),
    and the others go on; otherwise the first failure ends the experiment."""
    todo = sorted((s for s in specs if not is_done(s)), key=lambda s: -s.work)
    skipped = len(specs) - len(todo)
    if skipped:
        stream.write(f"resuming: {skipped} of {len(specs)} runs already done\n")
    total_work = sum(s.work for s in todo)
    done_work, done = 0, 0
    started = time.perf_counter()
    failed: dict[str, str] = {}
    cpu_s = 0.0
    if todo:
        # Spawned workers: no forked copies of whatever this process has opened.
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=jobs, mp_context=context) as pool:
            futures = {pool.submit(run_one, spec): spec for spec in todo}
            for future in as_completed(futures):
                try:
                    spec, seconds, cpu = future.result()
                    cpu_s += cpu
                except Exception as exc:
                    if not keep_going:
                        raise
                    spec, seconds = futures[future], float("nan")
                    failed[spec.label] = f"{type(exc).__name__}: {exc}"
                    stream.write(f"FAILED {spec.label}: {failed[spec.label]}\n")
                done += 1
                done_work += spec.work
                elapsed = time.perf_counter() - started
                left = elapsed * (total_work - done_work) / done_work if done_work else 0.0
                stream.write(f"[{done + skipped:>3}/{len(specs)}] {spec.label:<20} "
                             f"{seconds:6.1f} s  | {len(todo) - done} left, "
                             f"elapsed {_clock(elapsed)}, about {_clock(left)} to go\n")
                stream.flush()
    wall = time.perf_counter() - started
    return {"runs": len(specs), "ran": len(todo), "skipped": skipped, "wall_time_s": wall,
            "robot_steps": total_work,
            "robot_steps_per_s": total_work / wall if wall > 0 and todo else None,
            # CPU seconds of the runs: / jobs, the wall time on as many idle cores.
            "cpu_s": cpu_s, "jobs": jobs, "failed": failed}


def _clock(seconds: float) -> str:
    seconds = int(round(seconds))
    return f"{seconds // 60}:{seconds % 60:02d}"
