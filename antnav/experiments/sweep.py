"""``antnav.sweep(...)``: many runs over tables or scenarios, seeds, arms and profiles.

The experiments' commands go through it (``reproduce``, ``calibrate``)::

    import antnav
    result = antnav.sweep(["table4"], seeds=5, scale=0.1, out="runs/t4")
    result                        # a table, a row per run: label, seed, arm, totals ...
    result.to_pandas()            # the same as a DataFrame
    result.load(0)                # the first run as an antnav.Run

Every run is in-process and deterministic; runs go to a local process pool or, with
``cluster="tcp://HOST:8786"``, to a Dask scheduler, with the same results to the last digit.
A sweep resumes: the same call with the same ``out`` keeps every run already complete there
(same spec, same profile values) and redoes none of them. The folder records what it was
asked (``sweep.json``): another sweep into it is refused unless ``overwrite=True``, so a
result's rows and the runs they load can never disagree. Without ``out``, each call has a
folder of its own (``runs/sweep-<time>``).
"""

from __future__ import annotations

import functools
import hashlib
import io
import itertools
import json
import numbers
import os
import re
import shutil
import sys
from collections.abc import Callable, Iterable, Mapping, Sequence
from datetime import datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO, cast

from antnav.base import values as check
from antnav.base.settings import DEFAULT, Profile, apply_overrides, load_profile

from .paper import TABLES
from .runner import RunSpec, execute, grid_name, is_done, plan_runs

if TYPE_CHECKING:
    from antnav.world.scenario import Scenario

    from .sweep_table import SweepResult

def __getattr__(name: str) -> Any:
    # The result's types hold tables (numpy): loaded when a sweep has run, not on import.
    if name in ("RunResult", "SweepResult"):
        from . import sweep_table

        return getattr(sweep_table, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def sweep(tables: Sequence[str] | None = None, *,
          scenarios: Sequence[str | Path | Scenario] | None = None,
          seeds: int | Iterable[int] = 10, first_seed: int = 1,
          arms: Sequence[str | bool] = ("on", "off"),
          profile: str | Path | Profile | Mapping[str, Profile] = DEFAULT,
          scale: float = 1.0, robots: int | Sequence[int] | None = None,
          ticks: int | Sequence[int] | None = None,
          values: Mapping[str, Sequence[Any]] | None = None, every: int = 0,
          out: str | Path | None = None, overwrite: bool = False, jobs: int | None = None,
          cluster: Any = None, keep_going: bool = False,
          progress: TextIO | bool | None = True, learning: str = "",
          learning_cache: str | Path | None = None,
          arenas: Mapping[str, str | Path] | None = None,
          control: bool | str = True, ablate: str = "") -> SweepResult:
    """Plan and run every (table or scenario, seed, arm) run, resume what is on disk, and
    return the runs as one table (:class:`~antnav.experiments.sweep_table.SweepResult`: a
    row per run with its totals; ``.to_pandas()``; ``.load(i)`` opens a run as an
    :class:`antnav.Run`).

    Works from a plain script without an ``if __name__ == "__main__":`` guard: the local
    pool's workers are fresh ``python -m antnav.experiments.worker`` processes that never
    import the caller's script.

    - ``tables``: the paper's tables (``table2``, ``table3``, ``table4``; the scenario, robots
      and iterations of each), at ``scale`` of the paper's iterations. Default: all three,
      unless ``scenarios`` are given.
    - ``scenarios``: built-in names, scenario files or :class:`antnav.Scenario` objects;
      ``robots`` and ``ticks`` default to the scenario's (ticks times ``scale``). An arena
      that is not a built-in travels with its runs.
    - ``seeds``: a count (from ``first_seed``) or the seeds themselves (NumPy integers too:
      ``np.arange(300, 310)``). ``arms``: the pheromone arms, ``"on"`` and/or ``"off"``
      (or True/False; one arm alone is fine).
    - ``profile``: a built-in name, a file or a :class:`Profile`; or ``{name: Profile}``, each
      with its own folder ``out/NAME/`` and its name in the labels (calibration's variants).
    - ``out``: runs go to ``out/runs/GROUP/{on,off}-seedNN/`` (what ``launch.py --inprocess``
      writes, without the picture); default: a new folder ``runs/sweep-<time>`` for this
      call. ``out/sweep.json`` records the sweep: the same call resumes it; another is
      refused (FileExistsError) unless ``overwrite``, which replaces its runs.
      ``jobs``: local processes (default: the cores).
      ``cluster``: a Dask scheduler's address, a ``distributed.Client`` or a cluster object
      (dask-jobqueue), instead of the local pool.
    - ``keep_going``: a failed run is recorded (``result.failed``) and the rest go on;
      otherwise the first failure raises. ``progress``: the stream the lines go to, a line
      per finished run (True, the default: stderr as it is at the call; None or False:
      nowhere); stderr in a Jupyter notebook is one line rewritten in place.
    - ``learning``: ``"final"`` or ``"all"`` puts each run's final (or every kept) rule
      bases through the direct test of learning (antnav.experiments.learning), written to
      the run's learning.json; ``learning_cache``: a folder for its baselines' scores.
    - ``arenas``: ``{table: scenario}``, a table's runs in another arena (a built-in name or a
      scenario file: another reading of a lost figure, e.g. ``{"table3":
      "fig6a-small-obstacle"}``, docs/SCENARIOS.md); the table's robots, iterations and paper
      figures stay, its run folders keep the table's name, summary.json records the arena.
    - ``control``: the robots' learning, as :class:`antnav.Swarm`'s ``learning``: True (they
      learn), or a control on the same seeds: False (frozen rules), ``"random"`` (each event
      rewrites the rules the learner would, with random content) or ``"random-slots"``.
    - ``ablate``: one part of the pheromone mechanism switched off in every run (as
      :class:`antnav.Swarm`'s ``ablate``).
    - A grid, as Mesa's ``batch_run``: ``robots`` and ``ticks`` given as lists (scenarios
      only: a table has its own), and ``values``, profile values by ``TABLE.FIELD`` (``{"brain.
      population": [50, 100], "body.max_speed": [4.0, 8.0]}``, applied as
      :func:`antnav.apply_overrides` does), sweep every combination, each in a folder of its
      own (``out/robots=3,brain.population=50/``, or ``out/grid-<hash>/`` when that is too
      long), its values in its label, in sweep.json and in the result's columns (``robots``,
      ``ticks``, a column per ``values`` key).
    - ``every``: each run keeps its series (each robot's state every ``every`` ticks, as
      :class:`antnav.Swarm`'s ``every``): ``result.series()`` is one table over the sweep.

    A wrong type is a TypeError and a bad value a ValueError (or ProfileError,
    ScenarioError), each one line naming the parameter; and
    :class:`antnav.experiments.cluster.ClusterError` when the cluster cannot take the runs.
    """
    for name, value in (("out", out), ("learning_cache", learning_cache)):
        if not isinstance(value, str | os.PathLike) and value is not None:
            raise TypeError(f"{name} must be a folder (a str or a Path), got {value!r}")
    overwrite = check.flag("overwrite", overwrite)
    folder = default_sweep_out() if out is None else Path(out)
    specs = plan_sweep(tables, scenarios=scenarios, seeds=seeds, first_seed=first_seed,
                       arms=arms, profile=profile, scale=scale, robots=robots, ticks=ticks,
                       values=values, every=every, out=folder, learning=learning,
                       learning_cache=None if learning_cache is None else Path(learning_cache),
                       arenas=arenas, control=control, ablate=ablate)
    jobs, stream = _run_options(jobs, progress)  # refused before the folder is claimed
    claim_folder(folder, specs, overwrite=overwrite, given=out)
    return run_sweep(specs, jobs=jobs, cluster=cluster, keep_going=keep_going,
                     progress=stream)


SWEEP_FILE = "sweep.json"


def default_sweep_out() -> Path:
    """A new folder under runs/ for one sweep call."""
    base = Path("runs") / f"sweep-{datetime.now().strftime('%Y%m%d-%H%M%S')}"
    out, n = base, 1
    while out.exists():
        n += 1
        out = base.with_name(f"{base.name}-{n}")
    return out


def claim_folder(out: Path, specs: list[RunSpec], *, overwrite: bool = False,
                 given: Any = None) -> None:
    """Record in ``out/sweep.json`` which runs ``specs`` are. A folder that records another
    sweep is refused (FileExistsError naming the first difference) unless ``overwrite``,
    which removes that sweep's runs. ``given``: ``out`` as the caller spelled it."""
    record = {"runs": [_run_record(s, out) for s in specs]}
    path = out / SWEEP_FILE
    try:
        held = json.loads(path.read_text()) if path.exists() else None
    except (OSError, ValueError):
        held = {"runs": []}  # unreadable: another sweep's, whatever it was
    if held is not None and held != record:
        if not overwrite:
            raise FileExistsError(
                f"out={str(given if given is not None else out)!r}: holds another sweep "
                f"({_difference(held, record)}); give overwrite=True to replace it, or "
                f"another folder")
        for run in held.get("runs", []):
            if isinstance(run, dict) and isinstance(run.get("out"), str):
                shutil.rmtree(out / run["out"], ignore_errors=True)
    out.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(record, indent=1) + "\n")


def _run_record(spec: RunSpec, out: Path) -> dict[str, Any]:
    """What a run of the sweep is: everything that changes its results, and its folder."""
    from antnav.world.scenario import scenario_to_toml

    return {"out": spec.out.relative_to(out).as_posix(), "label": spec.label,
            "scenario": spec.scenario, "robots": spec.robots, "ticks": spec.ticks,
            "seed": spec.seed, "pheromone": spec.pheromone,
            "profile": spec.profile.values_hash(), "learning": spec.learning,
            **({} if spec.control == "learn" else {"control": spec.control}),
            **({"ablate": spec.ablate} if spec.ablate else {}),
            **({"every": spec.every} if spec.every else {}),
            **({"grid": dict(spec.grid)} if spec.grid else {}),
            "arena": None if spec.arena is None else scenario_to_toml(spec.arena)}


def _difference(held: dict, asked: dict) -> str:
    """The first way the sweep a folder holds differs from the one asked for, in words."""
    runs = {r.get("out"): r for r in held.get("runs", []) if isinstance(r, dict)}
    for run in asked["runs"]:
        old = runs.get(run["out"])
        if old is None:
            continue
        for key in dict.fromkeys([*run, *old]):  # a key either record lacks differs too
            if old.get(key) != run.get(key) and key not in ("label", "arena", "profile"):
                unset = 0 if key == "every" else None  # recorded only when given
                return (f"its {run['label']} has {key} {old.get(key, unset)!r}, not "
                        f"{run.get(key, unset)!r}")
        if old != run:
            what = "profile values" if old.get("profile") != run["profile"] else "arena"
            return f"its {run['label']} has other {what}"
    mine = {run["out"] for run in asked["runs"]}
    other = [out for out in runs if out not in mine]
    if other:  # another grid: its points' folders
        return f"{len(runs)} runs, one in {other[0]}, which this sweep has not"
    return f"{len(runs)} runs, where this sweep has {len(asked['runs'])}"


def plan_sweep(tables: Sequence[str] | None = None, *,
               scenarios: Sequence[str | Path | Scenario] | None = None,
               seeds: int | Iterable[int] = 10, first_seed: int = 1,
               arms: Sequence[str | bool] = ("on", "off"),
               profile: str | Path | Profile | Mapping[str, Profile] = DEFAULT,
               scale: float = 1.0, robots: int | Sequence[int] | None = None,
               ticks: int | Sequence[int] | None = None,
               values: Mapping[str, Sequence[Any]] | None = None, every: int = 0,
               out: Path = Path("runs/sweep"), learning: str = "",
               learning_cache: Path | None = None,
               arenas: Mapping[str, str | Path] | None = None,
               control: bool | str = True, ablate: str = "") -> list[RunSpec]:
    """The runs :func:`sweep` would make, in its order (nothing runs; see its arguments)."""
    from antnav.world.scenario import Scenario  # numpy: not on import

    seed_list = _seeds(seeds, first_seed)
    if isinstance(arms, str | bool) or not isinstance(arms, Iterable):
        arms = [arms]  # one arm: "off", or False
    arm_flags = tuple(dict.fromkeys(check.pheromone(a, "arms") for a in arms))
    if not arm_flags:
        raise ValueError("arms must hold 'on' and/or 'off' (or True/False), got none")
    if isinstance(scale, bool) or not isinstance(scale, numbers.Real):
        raise TypeError(f"scale must be a number, got {scale!r} ({type(scale).__name__})")
    if not 0 < scale <= 100:
        raise ValueError(f"scale must lie in (0, 100], got {scale}")
    robots_axis = _axis("robots", robots, lambda n, v: check.integer(n, v, minimum=1))
    ticks_axis = _axis("ticks", ticks, lambda n, v: check.integer(n, v, minimum=1))
    robots = None if robots_axis else check.optional_integer("robots", robots, minimum=1)
    ticks = None if ticks_axis else check.optional_integer("ticks", ticks, minimum=1)
    every = check.integer("every", every, minimum=0)
    if learning not in ("", "final", "all"):
        raise ValueError(f"learning must be '', 'final' or 'all', got {learning!r}")
    if isinstance(tables, str):
        tables = [tables]
    if isinstance(scenarios, str | os.PathLike | Scenario):
        scenarios = [scenarios]
    if scenarios is not None and not scenarios and not tables:
        raise ValueError("scenarios must name at least one scenario, got none")
    scenarios = list(scenarios or ())
    for i, s in enumerate(scenarios):
        if not isinstance(s, str | os.PathLike | Scenario):
            raise TypeError(f"scenarios[{i}] must be a name, a file or a Scenario, got {s!r}")
    from antnav.robot.brain import ablation, learning_mode

    test = {"learning": learning, "learning_cache": learning_cache,
            "control": learning_mode(control, "control"), "ablate": ablation(ablate),
            "every": every}
    if tables is None:
        tables = [] if scenarios else list(TABLES)
    unknown = [t for t in tables if t not in TABLES]
    if unknown:
        raise ValueError(f"tables: no table {unknown[0]!r}; the tables are {', '.join(TABLES)}")
    for name, axis in (("robots", robots_axis), ("ticks", ticks_axis)):
        if axis and tables:
            raise ValueError(f"{name}: a list sweeps scenarios' runs; a table's runs have the "
                             f"table's {name} (give the table's scenario instead)")
    replaced = table_arenas(arenas or {})
    if isinstance(profile, Mapping):
        profiles = dict(profile)
        folders = {name: out / name for name in profiles}
    else:
        profiles = {"": profile if isinstance(profile, Profile) else load_profile(profile)}
        folders = {"": out}
    for name, p in profiles.items():  # a bad value is refused before anything runs
        if not isinstance(p, Profile):
            raise TypeError(f"profile[{name!r}] must be a Profile, got {p!r}")
    value_axes = _value_axes(values, next(iter(profiles.values())) if profiles else None)
    axes = [("robots", robots_axis), ("ticks", ticks_axis), *value_axes]
    axes = [(k, v) for k, v in axes if v]
    points = [tuple(zip([k for k, _ in axes], combo))
              for combo in itertools.product(*(v for _, v in axes))]
    specs: list[RunSpec] = []
    for name, p in profiles.items():
        for grid in points:
            point = dict(grid)
            here = folders[name] / grid_folder(grid) if grid else folders[name]
            overrides: dict[str, dict[str, Any]] = {}
            for key, value in grid:
                if "." in key:
                    table_name, field = key.split(".", 1)
                    overrides.setdefault(table_name, {})[field] = value
            q = p if not overrides else apply_overrides(
                p, overrides, name=f"{p.name}+{grid_name(tuple(g for g in grid if '.' in g[0]))}",
                where="values")
            for t in tables:
                table = TABLES[t]
                specs += with_arenas(plan_runs(t, table.scenario, table.robots,
                                               max(1, round(table.ticks * scale)), seed_list,
                                               here, q, arm_flags, name, **test, grid=grid),
                                     replaced)
            for s in scenarios:
                specs += _scenario_runs(s, seed_list, arm_flags, q, name, here, scale,
                                        point.get("robots", robots),
                                        point.get("ticks", ticks), {**test, "grid": grid})
    outs = [spec.out for spec in specs]
    if len(set(outs)) < len(outs):  # two grid points whose values read the same
        twice = next(o for o in outs if outs.count(o) > 1)
        raise ValueError(f"values: two runs would share the folder {twice}; give values that "
                         f"differ as text")
    return specs


def _axis(name: str, given: Any, check: Callable[[str, Any], Any]) -> list[Any]:
    """A run parameter given as a list: its values, checked and distinct (a grid's axis);
    one value (or None): [] (no axis)."""
    if given is None or isinstance(given, str | bytes) or not isinstance(given, Iterable):
        return []
    items = [check(f"{name}[{i}]", v) for i, v in enumerate(given)]
    if not items:
        raise ValueError(f"{name} must hold at least one value, got none")
    if len(set(map(repr, items))) < len(items):
        raise ValueError(f"{name} must be distinct, got {items}")
    return items


def _plain(value: Any) -> Any:
    """A profile value as plain Python (NumPy's numbers too), for the hash and sweep.json."""
    if isinstance(value, bool | str):
        return value
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real):
        return float(value)
    return value


def _value_axes(given: Any, profile: Profile | None) -> list[tuple[str, list[Any]]]:
    """``values``' axes ({"TABLE.FIELD": [value, ...]}), each value checked on ``profile`` as
    an override naming its key."""
    if given is None:
        return []
    if not isinstance(given, Mapping):
        raise TypeError(f"values must map 'TABLE.FIELD' to a list of values, got {given!r}")
    axes = []
    for key, listed in given.items():
        if not isinstance(key, str) or key.count(".") != 1 or "" in key.split("."):
            raise ValueError(f"values: {key!r} must be TABLE.FIELD, e.g. 'brain.population'")
        if isinstance(listed, str | bytes | Mapping) or not isinstance(listed, Iterable):
            raise TypeError(f"values[{key!r}] must be a list of values, got {listed!r}")
        items = _axis(f"values[{key!r}]", listed, lambda n, v: _plain(v))
        if not items:
            raise ValueError(f"values[{key!r}] must hold at least one value, got none")
        table, field = key.split(".")
        if profile is not None:
            for i, v in enumerate(items):
                apply_overrides(profile, {table: {field: v}}, where=f"values[{key!r}][{i}]")
        axes.append((key, items))
    return axes


def grid_folder(grid: tuple[tuple[str, Any], ...]) -> str:
    """A grid point's folder: its values as text (``robots=3,brain.population=50``), or
    ``grid-<hash>`` when that would be long; sweep.json records the values either way."""
    name = re.sub(r"[^A-Za-z0-9._=,+-]", "_", grid_name(grid))
    if len(name) <= 80:
        return name
    digest = hashlib.sha256(json.dumps(grid, sort_keys=True).encode()).hexdigest()
    return f"grid-{digest[:12]}"


def table_arenas(arenas: Mapping[str, Any], base: Path | None = None,
                 name: str = "arenas") -> dict:
    """``{table: scenario}`` checked and loaded: each key a table, each value a built-in
    scenario's name, a scenario file (relative to ``base`` when given) or a Scenario. Errors
    name the mapping as ``name``."""
    from antnav.world.scenario import BUILTIN_SCENARIOS, Scenario, ScenarioError, load_scenario

    if not isinstance(arenas, Mapping):
        raise TypeError(f"{name} must map a table to a scenario, got {arenas!r}")
    out = {}
    for table, source in arenas.items():
        if table not in TABLES:
            raise ValueError(f"{name}: no table {table!r}; the tables are {', '.join(TABLES)}")
        if isinstance(source, Scenario):
            out[table] = source
            continue
        if not isinstance(source, str | os.PathLike) or not str(source):
            raise TypeError(f"{name}.{table} must be a scenario name or file, got {source!r}")
        if base is not None and str(source) not in BUILTIN_SCENARIOS:
            source = base / source
        try:
            out[table] = load_scenario(source)
        except ScenarioError as exc:
            raise ScenarioError(f"{name}.{table}: {exc}") from None
    return out


def with_arenas(specs: list[RunSpec], arenas: Mapping[str, Any]) -> list[RunSpec]:
    """The runs with each table's arena replaced as ``arenas`` (loaded: table -> Scenario)
    says; the run folders keep the table's name, summary.json records the arena's."""
    import dataclasses

    from antnav.world.scenario import BUILTIN_SCENARIOS, load_scenario

    out = []
    for s in specs:
        arena = arenas.get(s.table)
        if arena is not None:
            # By name only when it is the built-in itself: a file that borrows a built-in's
            # name with other geometry travels with its runs.
            builtin = arena.name in BUILTIN_SCENARIOS and arena == load_scenario(arena.name)
            s = dataclasses.replace(s, scenario=arena.name, arena=None if builtin else arena)
        out.append(s)
    return out


def _seeds(seeds: Any, first: Any) -> list[int]:
    """A count of seeds from ``first``, or the seeds themselves (distinct, at least 0); none
    reserved (antnav.base.values.seed)."""
    if isinstance(seeds, numbers.Integral) and not isinstance(seeds, bool):
        return list(check.seed_range(first, seeds))
    check.integer("first_seed", first, minimum=0)  # unused beside the seeds, still checked
    if isinstance(seeds, str | bytes) or not isinstance(seeds, Iterable):
        raise TypeError(f"seeds must be a count or the seeds themselves (integers), got "
                        f"{seeds!r} ({type(seeds).__name__})")
    seed_list = [check.integer("seeds", s, minimum=0) for s in seeds]
    if not seed_list:
        raise ValueError("seeds must hold at least one seed, got none")
    if len(set(seed_list)) < len(seed_list):
        raise ValueError(f"seeds must be distinct, got {seed_list}")
    for s in seed_list:  # refused as one seed is, naming the list it is in
        check.seed(s, f"seeds={seed_list}: seed")
    return seed_list


def _scenario_runs(name_or_path: str | Path | Scenario, seeds: list[int],
                   arms: tuple[bool, ...],
                   profile: Profile, variant: str, out: Path, scale: float,
                   robots: int | None, ticks: int | None, test: dict) -> list[RunSpec]:
    from antnav.world.scenario import (
        BUILTIN_SCENARIOS,
        load_scenario,
        scenario_to_toml,
        validate_scenario,
    )

    if not isinstance(name_or_path, str | os.PathLike):
        scenario = name_or_path
        validate_scenario(scenario, radius=profile.body.radius)
        builtin = BUILTIN_SCENARIOS.get(scenario.name) == scenario
    else:
        scenario = load_scenario(name_or_path, radius=profile.body.radius)
        builtin = isinstance(name_or_path, str) and name_or_path in BUILTIN_SCENARIOS
    n = scenario.robots if robots is None else robots
    t = max(1, round(scenario.ticks * scale)) if ticks is None else ticks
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


def _run_options(jobs: Any, progress: Any) -> tuple[int | None, TextIO]:
    """``jobs`` checked, and the stream ``progress`` asks for (True: stderr, one line
    rewritten in place in a notebook; None or False: nowhere)."""
    jobs = check.optional_integer("jobs", jobs, minimum=1)
    if progress is True:
        progress = sys.stderr
    if progress is sys.stderr:
        from antnav.launcher.progress import NotebookLines, in_notebook

        if in_notebook():  # one line rewritten in place, not a line per run
            # A text stream as far as a sweep uses one: write and flush.
            progress = cast(TextIO, NotebookLines())
    if progress is not None and progress is not False and not hasattr(progress, "write"):
        raise TypeError(f"progress must be a stream (with write), True, False or None, got "
                        f"{progress!r}")
    return jobs, progress if progress else io.StringIO()


def run_sweep(specs: list[RunSpec], *, jobs: int | None = None, cluster: Any = None,
              keep_going: bool = False, progress: TextIO | bool | None = True
              ) -> SweepResult:
    """Run the planned ``specs`` (those not done yet) and gather every run's summary."""
    jobs, stream = _run_options(jobs, progress)
    on_disk = {s for s in specs if is_done(s)}
    remote = None
    if cluster is not None:
        from .cluster import ClusterRunner  # dask: imported only for a cluster

        remote = functools.partial(ClusterRunner, cluster)  # called with the stream
    timing = execute(specs, jobs or os.cpu_count() or 1, stream, keep_going=keep_going,
                     remote=remote)
    from .sweep_table import RunResult, SweepResult

    failed = timing.get("failed", {})
    runs = []
    for s in specs:
        summary = None
        if is_done(s):
            summary = json.loads((s.out / "summary.json").read_text())
        runs.append(RunResult(s, summary, None if summary else failed.get(s.label, "not run"),
                              s in on_disk))
    return SweepResult(runs, timing)
