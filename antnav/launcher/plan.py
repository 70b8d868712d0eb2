"""A run resolved once, before anything starts: its inputs (scenario, profile, robots, ticks,
seed, arm, series; :mod:`antnav.run_inputs`), where it runs and its folder, each checked.
``launch.py`` and ``antnav.run`` both plan here; an error names the parameter as its caller
spells it (``--robots`` on the command line, ``robots=`` in Python)."""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Any

from antnav.base.settings import Profile
from antnav.base.values import FLAG, Spelling
from antnav.run_inputs import RunInputs, resolve_inputs
from antnav.world import results
from antnav.world.scenario import BUILTIN_SCENARIOS, Scenario, scenario_to_toml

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


@dataclass(frozen=True)
class Plan:
    """A run as its caller resolved it, once: every mode starts from this."""

    inputs: RunInputs
    scenario_arg: str | None  # how a world process finds the scenario: a built-in or a file
    inprocess: bool
    out: Path | None     # absolute and created; None: nothing written (in-process only)

    # The inputs by name, as every mode reads them.
    @property
    def scenario(self) -> Scenario:
        return self.inputs.scenario

    @property
    def profile(self) -> Profile:
        return self.inputs.profile

    @property
    def robots(self) -> int:
        return self.inputs.robots

    @property
    def ticks(self) -> int:
        return self.inputs.ticks

    @property
    def seed(self) -> int:
        return self.inputs.seed

    @property
    def pheromone(self) -> bool:
        return self.inputs.pheromone

    @property
    def every(self) -> int:
        return self.inputs.every


def default_out(scenario: Scenario, seed: int) -> Path:
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    base = Path("runs") / f"{stamp}-{scenario.name}-seed{seed}"
    out, n = base, 1
    while out.exists():
        n += 1
        out = base.with_name(f"{base.name}-{n}")
    return out


def available_memory_mb() -> float | None:
    """MemAvailable of /proc/meminfo (None where there is none)."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) / 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def plan_run(*, scenario: Any, profile: Any, robots: Any = None, ticks: Any = None,
             seed: Any = 1, pheromone: Any = True, inprocess: bool = True,
             out: Path | None = None, every: Any = 0, auto_out: bool = False,
             overwrite: bool = False, record: Path | None = None,
             spell: Spelling = FLAG) -> Plan:
    """The run asked for, checked before anything starts: bad inputs raise as
    :func:`antnav.run_inputs.resolve_inputs` says (ScenarioError, ProfileError, TypeError,
    ValueError); anything else that stops the run, LaunchError. ``robots`` 0 is a
    distributed world that robots attach to, for the command line only. ``out`` None with
    ``auto_out``: a new folder under runs/; without: nothing is written (an in-process run
    only). A folder that holds a run is refused unless ``overwrite``. Leaves the results
    folder created and cleared of an earlier run's state."""
    attach = spell is FLAG and not inprocess
    if robots == 0 and spell is FLAG and inprocess:
        raise LaunchError("--robots 0 (a world robots attach to) needs the distributed mode, "
                          "not --inprocess")
    if not inprocess and isinstance(robots, int):  # before the arena is searched for room
        _check_machine(robots, spell)
    inputs = resolve_inputs(scenario=scenario, profile=profile, robots=robots, ticks=ticks,
                            seed=seed, pheromone=pheromone, every=every,
                            min_robots=0 if attach else 1, spell=spell)
    if not inprocess and not isinstance(robots, int):  # the scenario's, or a NumPy count
        _check_machine(inputs.robots, spell)
    scenario_arg: str | None
    if isinstance(scenario, Scenario):
        scenario_arg = scenario.name if BUILTIN_SCENARIOS.get(scenario.name) == scenario \
            else None  # written to the results folder below, once it exists
    else:
        path = Path(scenario)  # absolute: the children run in the project folder
        scenario_arg = str(path.resolve()) if path.is_file() else str(scenario)
    if out is None and auto_out:
        out = default_out(inputs.scenario, inputs.seed)
    if out is None and not inprocess:
        raise LaunchError("a distributed run needs a folder for its results")
    if out is not None:
        out = _prepare_out(Path(out), record, overwrite, spell)
        if scenario_arg is None:
            path = out / "scenario.toml"
            path.write_text(scenario_to_toml(inputs.scenario))
            scenario_arg = str(path)
    return Plan(inputs, scenario_arg, inprocess, out)


def _prepare_out(out: Path, record: Path | None, overwrite: bool, spell: Spelling) -> Path:
    """``out`` absolute (the children run in the project folder, not in the caller's), made,
    checked writable, refused if it holds a run and ``overwrite`` is not given, and cleared
    of the state (checkpoints, a store's journal) that would change this run's results."""
    given, out = out, out.resolve()  # errors name the folder as the caller gave it
    held = [name for name in RUN_FILES if (out / name).exists()] if out.is_dir() else []
    if held and not overwrite:
        hint = "--overwrite" if spell is FLAG else "overwrite=True"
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


def _check_machine(robots: int, spell: Spelling) -> None:
    """Raise LaunchError when this machine cannot hold ``robots`` robot processes."""
    available = available_memory_mb()
    needed = robots * ROBOT_RSS_MB
    if available is not None and needed > available:
        raise LaunchError(
            f"{spell('robots', robots)}: {robots} robot processes need "
            f"~{needed / 1024:.1f} GB ({ROBOT_RSS_MB} MB each); this machine has "
            f"{available / 1024:.1f} GB available: ask for fewer robots, or run them in one "
            f"process ({'--inprocess' if spell is FLAG else 'distributed=False'})")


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
