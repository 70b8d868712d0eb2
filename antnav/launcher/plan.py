"""A run resolved once, before anything starts: which scenario, profile, robots, ticks, seed,
arm and folder, each checked. ``launch.py`` and ``antnav.run`` both plan here; an error names
the parameter as its caller spells it (``--robots`` on the command line, ``robots=`` in
Python)."""

from __future__ import annotations

import shutil
from collections.abc import Callable
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path

from antnav.base.settings import Profile, load_profile
from antnav.world import results
from antnav.world.scenario import (
    BUILTIN_SCENARIOS,
    Scenario,
    free_start_poses,
    load_scenario,
    scenario_to_toml,
)

# measured: a robot process's peak resident memory (docs/PERFORMANCE.md, "peak RSS per robot").
ROBOT_RSS_MB = 53

# The files whose presence says a folder holds a run (or the start of one).
RUN_FILES = ("summary.json", "events.csv", results.CHECKPOINT_FILE)


class LaunchError(Exception):
    """Why a run cannot start or failed, in one line: ``launch.py`` prints it as
    ``error: ...`` (and ``note``, a second line, when there is one) and exits with ``code``."""

    def __init__(self, message: str, code: int = 2, note: str | None = None) -> None:
        super().__init__(message)
        self.code, self.note = code, note


class RunFolderTaken(LaunchError):
    """The results folder holds a run and the caller did not ask to overwrite it."""


# How a caller spells a parameter and its value: "--out runs/x" or "out='runs/x'".
Spelling = Callable[[str, object], str]


def flag(name: str, value: object) -> str:
    """The command line's spelling: ``--robots 7``."""
    return f"--{name.replace('_', '-')} {value}"


def keyword(name: str, value: object) -> str:
    """Python's spelling: ``robots=7``."""
    return f"{name}={str(value)!r}" if isinstance(value, Path) else f"{name}={value!r}"


@dataclass(frozen=True)
class Plan:
    """A run as its caller resolved it, once: every mode starts from this."""

    scenario: Scenario
    scenario_arg: str | None  # how a world process finds the scenario: a built-in or a file
    profile: Profile
    robots: int          # the scenario's unless asked
    ticks: int           # the scenario's unless asked
    seed: int
    pheromone: bool
    inprocess: bool
    out: Path | None     # absolute and created; None: nothing written (in-process only)
    every: int = 0       # series every this many ticks (0: none)


def default_out(scenario: Scenario, seed: int) -> Path:
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    base = Path("runs") / f"{stamp}-{scenario.name}-seed{seed}"
    out, n = base, 1
    while out.exists():
        n += 1
        out = base.with_name(f"{base.name}-{n}")
    return out


def arena_room(scenario: Scenario, robots: int, seed: int, radius: float) -> int:
    """How many of ``robots`` (bodies of ``radius``) the arena has start poses for: the world
    places them so."""
    return len(free_start_poses(scenario, robots, radius, seed, partial=True))


def available_memory_mb() -> float | None:
    """MemAvailable of /proc/meminfo (None where there is none)."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) / 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def plan_run(*, scenario: str | Path | Scenario, profile: str | Path | Profile,
             robots: int | None, ticks: int | None, seed: int, pheromone: bool,
             inprocess: bool, out: Path | None, every: int = 0, auto_out: bool = False,
             overwrite: bool = False, record: Path | None = None,
             spell: Spelling = flag) -> Plan:
    """The run asked for, checked before anything starts: a bad scenario raises
    ScenarioError, a bad profile ProfileError, anything else that stops the run LaunchError.
    ``out`` None with ``auto_out``: a new folder under runs/; without: nothing is written (an
    in-process run only). A folder that holds a run is refused unless ``overwrite``. Leaves
    the results folder created and cleared of an earlier run's state."""
    scenario_arg: str | None
    if isinstance(scenario, Scenario):
        scenario_arg = scenario.name if BUILTIN_SCENARIOS.get(scenario.name) == scenario \
            else None  # written to the results folder below, once it exists
    else:
        scenario_arg = str(scenario)
        path = Path(scenario)
        scenario = load_scenario(scenario)
        if path.is_file():  # absolute: the children run in the project folder
            scenario_arg = str(path.resolve())
    if not isinstance(profile, Profile):
        profile = load_profile(profile)
    robots = scenario.robots if robots is None else robots
    ticks = scenario.ticks if ticks is None else ticks
    if not inprocess:
        problem = _check_machine(robots, spell)
        if problem:
            raise LaunchError(problem)
    radius = profile.body.radius
    room = arena_room(scenario, robots, seed, radius)
    if room < robots:
        raise LaunchError(f"{spell('robots', robots)}: the {scenario.name} arena holds {room} "
                          f"robots (a {radius:g} d.u. body each, kept apart; seed {seed}), not "
                          f"{robots}: ask for at most {room}, or use a larger scenario")
    if out is None and auto_out:
        out = default_out(scenario, seed)
    if out is None and not inprocess:
        raise LaunchError("a distributed run needs a folder for its results")
    if out is not None:
        out = _prepare_out(Path(out), record, overwrite, spell)
        if scenario_arg is None:
            path = out / "scenario.toml"
            path.write_text(scenario_to_toml(scenario))
            scenario_arg = str(path)
    return Plan(scenario, scenario_arg, profile, robots, ticks, seed, pheromone, inprocess,
                out, every)


def _prepare_out(out: Path, record: Path | None, overwrite: bool, spell: Spelling) -> Path:
    """``out`` absolute (the children run in the project folder, not in the caller's), made,
    checked writable, refused if it holds a run and ``overwrite`` is not given, and cleared
    of the state (checkpoints, a store's journal) that would change this run's results."""
    given, out = out, out.resolve()  # errors name the folder as the caller gave it
    held = [name for name in RUN_FILES if (out / name).exists()] if out.is_dir() else []
    if held and not overwrite:
        hint = "--overwrite" if spell is flag else "overwrite=True"
        raise RunFolderTaken(f"{spell('out', given)}: holds a run already ({held[0]}); give "
                             f"{hint} to replace it, or another folder")
    problem = _check_outputs(out, record, spell)
    if problem:
        raise LaunchError(problem)
    for stale in (out / "robots", out / "store"):
        if stale.exists():
            shutil.rmtree(stale)
    (out / results.CHECKPOINT_FILE).unlink(missing_ok=True)
    if overwrite:
        for name in ("summary.json", "events.csv", "trails.csv", results.SERIES_FILE,
                     results.FIELD_FILE, "rules.npz", "pheromone.png"):
            (out / name).unlink(missing_ok=True)
    return out


def _check_machine(robots: int, spell: Spelling) -> str | None:
    """Why this machine cannot hold ``robots`` robot processes (None: it can)."""
    available = available_memory_mb()
    needed = robots * ROBOT_RSS_MB
    if available is not None and needed > available:
        return (f"{spell('robots', robots)}: {robots} robot processes need "
                f"~{needed / 1024:.1f} GB ({ROBOT_RSS_MB} MB each); this machine has "
                f"{available / 1024:.1f} GB available: ask for fewer robots, or run them in "
                f"one process ({'--inprocess' if spell is flag else 'distributed=False'})")
    return None


def _check_outputs(out: Path, record: Path | None, spell: Spelling) -> str | None:
    """Why the results folder or the recording cannot be written (None: they can), found
    before any process starts rather than by a process that dies of it."""
    try:
        out.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        return f"{spell('out', out)}: a file of that name is in the way; name a folder"
    except OSError as exc:
        return f"{spell('out', out)}: cannot create the results folder ({exc.strerror})"
    if record is not None:
        existed = record.exists()
        try:
            with open(record, "ab"):
                pass
        except OSError as exc:
            return f"{spell('record', record)}: cannot write the recording ({exc.strerror})"
        if not existed:
            record.unlink()
    return None
