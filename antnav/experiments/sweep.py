"""``antnav.sweep(...)``: many runs over tables or scenarios, seeds, arms and profiles.

The experiments' commands go through it (``reproduce``, ``calibrate``)::

    import antnav
    result = antnav.sweep(["table4"], seeds=5, scale=0.1, out="runs/t4")
    for run in result:
        print(run.label, run.totals["captures"])

Every run is in-process and deterministic; runs go to a local process pool or, with
``cluster="tcp://HOST:8786"``, to a Dask scheduler, with the same results to the last digit.
A sweep resumes: with the same ``out``, every run already complete there (same spec, same
profile values) is kept, not redone.
"""

from __future__ import annotations

import functools
import io
import json
import os
import sys
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from antnav.runconfig import DEFAULT, Profile, load_profile

from .paper import TABLES
from .runner import RunSpec, execute, is_done, plan_runs

ARMS = {"on": True, "off": False, True: True, False: False}


@dataclass(frozen=True)
class RunResult:
    """One run of a sweep: its spec, and its summary.json (None when it did not finish)."""

    spec: RunSpec
    summary: dict | None
    error: str | None = None   # why it has no summary (a failed run)
    resumed: bool = False      # found complete on disk, not run by this sweep

    @property
    def label(self) -> str:
        return self.spec.label

    @property
    def out(self) -> Path:
        return self.spec.out

    @property
    def totals(self) -> dict | None:
        """The run's totals (collisions, captures, monotony, intact_trails, ...)."""
        return None if self.summary is None else self.summary["totals"]


@dataclass
class SweepResult:
    """Every run of a sweep in plan order, and how long they took (``timing``: runs, ran,
    skipped, wall_time_s, cpu_s, robot_steps, jobs, failed, and cluster when there was one)."""

    runs: list[RunResult]
    timing: dict = field(default_factory=dict)

    def __iter__(self) -> Iterator[RunResult]:
        return iter(self.runs)

    def __len__(self) -> int:
        return len(self.runs)

    @property
    def specs(self) -> list[RunSpec]:
        return [r.spec for r in self.runs]

    @property
    def failed(self) -> dict[str, str]:
        """label -> error of every run without a summary."""
        return {r.label: r.error or "no complete summary.json" for r in self.runs
                if r.summary is None}


def sweep(tables: Sequence[str] | None = None, *, scenarios: Sequence[str | Path] = (),
          seeds: int | Iterable[int] = 10, first_seed: int = 1,
          arms: Sequence[str | bool] = ("on", "off"),
          profile: str | Path | Profile | Mapping[str, Profile] = DEFAULT,
          scale: float = 1.0, robots: int | None = None, ticks: int | None = None,
          out: str | Path = "runs/sweep", jobs: int | None = None, cluster: Any = None,
          keep_going: bool = False, progress: TextIO | None = sys.stderr,
          learning: str = "", learning_cache: str | Path | None = None) -> SweepResult:
    """Plan and run every (table or scenario, seed, arm) run, resume what is on disk, and
    return each run's summary.

    - ``tables``: the paper's tables (``table2``, ``table3``, ``table4``; the scenario, robots
      and iterations of each), at ``scale`` of the paper's iterations. Default: all three,
      unless ``scenarios`` are given.
    - ``scenarios``: built-in names or scenario files; ``robots`` and ``ticks`` default to the
      scenario's (ticks times ``scale``). A file's arena travels with its runs.
    - ``seeds``: a count (from ``first_seed``) or the seeds themselves. ``arms``: ``"on"``
      and/or ``"off"`` (pheromone).
    - ``profile``: a built-in name, a file or a :class:`Profile`; or ``{name: Profile}``, each
      with its own folder ``out/NAME/`` and its name in the labels (calibration's variants).
    - ``out``: runs go to ``out/runs/GROUP/{on,off}-seedNN/`` (what ``launch.py --inprocess``
      writes, without the picture). ``jobs``: local processes (default: the cores).
      ``cluster``: a Dask scheduler's address, a ``distributed.Client`` or a cluster object
      (dask-jobqueue), instead of the local pool.
    - ``keep_going``: a failed run is recorded (``result.failed``) and the rest go on;
      otherwise the first failure raises. ``progress``: where the progress lines go (None:
      nowhere).
    - ``learning``: ``"final"`` or ``"all"`` puts each run's final (or every kept) rule
      bases through the direct test of learning (antnav.experiments.learning), written to
      the run's learning.json; ``learning_cache``: a folder for its baselines' scores.

    Raises ValueError (or ProfileError, ScenarioError: one line) for a bad argument, and
    :class:`antnav.experiments.cluster.ClusterError` when the cluster cannot take the runs.
    """
    specs = plan_sweep(tables, scenarios=scenarios, seeds=seeds, first_seed=first_seed,
                       arms=arms, profile=profile, scale=scale, robots=robots, ticks=ticks,
                       out=Path(out), learning=learning,
                       learning_cache=None if learning_cache is None else Path(learning_cache))
    return run_sweep(specs, jobs=jobs, cluster=cluster, keep_going=keep_going,
                     progress=progress)


def plan_sweep(tables: Sequence[str] | None = None, *, scenarios: Sequence[str | Path] = (),
               seeds: int | Iterable[int] = 10, first_seed: int = 1,
               arms: Sequence[str | bool] = ("on", "off"),
               profile: str | Path | Profile | Mapping[str, Profile] = DEFAULT,
               scale: float = 1.0, robots: int | None = None, ticks: int | None = None,
               out: Path = Path("runs/sweep"), learning: str = "",
               learning_cache: Path | None = None) -> list[RunSpec]:
    """The runs :func:`sweep` would make, in its order (nothing runs; see its arguments)."""
    if isinstance(seeds, int):
        if seeds < 1:
            raise ValueError(f"seeds: at least 1, got {seeds}")
        seed_list = list(range(first_seed, first_seed + seeds))
    else:
        seed_list = [int(s) for s in seeds]
    if not seed_list or any(s < 0 for s in seed_list) or len(set(seed_list)) < len(seed_list):
        raise ValueError(f"seeds: distinct seeds >= 0 needed, got {seed_list}")
    try:
        arm_flags = tuple(dict.fromkeys(ARMS[a] for a in arms))
    except (KeyError, TypeError):
        raise ValueError(f"arms: 'on' and/or 'off', got {list(arms)}") from None
    if not arm_flags:
        raise ValueError("arms: 'on' and/or 'off', got none")
    if not 0 < scale <= 100:
        raise ValueError(f"scale: must lie in (0, 100], got {scale}")
    if learning not in ("", "final", "all"):
        raise ValueError(f"learning: '', 'final' or 'all', got {learning!r}")
    test = {"learning": learning, "learning_cache": learning_cache}
    if tables is None:
        tables = [] if scenarios else list(TABLES)
    unknown = [t for t in tables if t not in TABLES]
    if unknown:
        raise ValueError(f"tables: no table {unknown[0]!r}; the tables are {', '.join(TABLES)}")
    if isinstance(profile, Mapping):
        profiles = dict(profile)
        folders = {name: out / name for name in profiles}
    else:
        profiles = {"": profile if isinstance(profile, Profile) else load_profile(profile)}
        folders = {"": out}
    specs: list[RunSpec] = []
    for name, p in profiles.items():
        for t in tables:
            table = TABLES[t]
            specs += plan_runs(t, table.scenario, table.robots,
                               max(1, round(table.ticks * scale)), seed_list, folders[name], p,
                               arm_flags, name, **test)
        for s in scenarios:
            specs += _scenario_runs(s, seed_list, arm_flags, p, name, folders[name], scale,
                                    robots, ticks, test)
    return specs


def _scenario_runs(name_or_path: str | Path, seeds: list[int], arms: tuple[bool, ...],
                   profile: Profile, variant: str, out: Path, scale: float,
                   robots: int | None, ticks: int | None, test: dict) -> list[RunSpec]:
    from antnav.world.scenario import BUILTIN_SCENARIOS, load_scenario, scenario_to_toml

    scenario = load_scenario(name_or_path)
    builtin = isinstance(name_or_path, str) and name_or_path in BUILTIN_SCENARIOS
    n = scenario.robots if robots is None else robots
    t = max(1, round(scenario.ticks * scale)) if ticks is None else ticks
    if n < 1 or t < 1:
        raise ValueError(f"scenario {scenario.name}: robots and ticks must be at least 1")
    if not builtin:
        # A run folder is named after the scenario; summary.json records only its name, so a
        # folder keeps the arena it was run on and refuses another one of the same name.
        kept = out / "runs" / scenario.name / "scenario.toml"
        text = scenario_to_toml(scenario)
        if kept.exists() and kept.read_text() != text:
            raise ValueError(f"scenario {name_or_path}: {kept} holds another arena named "
                             f"{scenario.name!r}; use another out folder")
        kept.parent.mkdir(parents=True, exist_ok=True)
        kept.write_text(text)
    return plan_runs(scenario.name, scenario.name, n, t, seeds, out, profile, arms, variant,
                     None if builtin else scenario, **test)


def run_sweep(specs: list[RunSpec], *, jobs: int | None = None, cluster: Any = None,
              keep_going: bool = False, progress: TextIO | None = sys.stderr) -> SweepResult:
    """Run the planned ``specs`` (those not done yet) and gather every run's summary."""
    stream = progress if progress is not None else io.StringIO()
    on_disk = {s for s in specs if is_done(s)}
    remote = None
    if cluster is not None:
        from .cluster import ClusterRunner  # dask: imported only for a cluster

        remote = functools.partial(ClusterRunner, cluster)  # called with the stream
    timing = execute(specs, jobs or os.cpu_count() or 1, stream, keep_going=keep_going,
                     remote=remote)
    failed = timing.get("failed", {})
    runs = []
    for s in specs:
        summary = None
        if is_done(s):
            summary = json.loads((s.out / "summary.json").read_text())
        runs.append(RunResult(s, summary, None if summary else failed.get(s.label, "not run"),
                              s in on_disk))
    return SweepResult(runs, timing)
