"""``antnav.run``: one call runs a swarm and gives its results as tables (docs/API.md).

    import antnav
    run = antnav.run(scenario="fig6b", robots=3, ticks=2000, seed=1, every=100)
    run.totals["captures"], run.robots, run.events, run.trails, run.series, run.field

It plans the run as ``python launch.py`` does and runs it through the same code
(:mod:`antnav.launcher`): in one process by default, stepping an :class:`antnav.Swarm` to
the run's length, or with ``distributed=True`` as separate processes over Zenoh on loopback,
which gives the same results. The command line is a shell over the same plan; nothing here
parses one.
"""

from __future__ import annotations

import io
import shutil
import sys
import tempfile
import warnings
from pathlib import Path

from antnav.base import values
from antnav.base.settings import DEFAULT, Profile
from antnav.base.values import KEYWORD
from antnav.world.scenario import Scenario

from .launcher.progress import ProgressArg
from .runs import PartialRunWarning, Run


def run(scenario: str | Path | Scenario = "fig4", robots: int | None = None,
        ticks: int | None = None, seed: int = 1, pheromone: bool | str = True,
        profile: str | Path | Profile = DEFAULT, distributed: bool = False,
        out: str | Path | None = None, *, every: int = 0, overwrite: bool = False,
        progress: ProgressArg = True) -> Run:
    """Run a swarm as ``python launch.py`` does and return its results.

    ``scenario``: a built-in name (fig4, fig6a, fig6b), a scenario file or a Scenario;
    ``robots`` and ``ticks``: default the scenario's; ``seed``: an integer >= 0;
    ``pheromone``: True/False or "on"/"off"; ``profile``: a built-in name (default, legacy,
    literal, pheromone, ...), a profile file or a Profile (antnav.load_profile,
    antnav.apply_overrides); ``distributed``: separate processes over Zenoh on loopback
    instead of one process (the same results); ``out``: the run's folder (the files
    launch.py writes, pheromone.png included), or None to write nothing; a folder that holds
    a run already is refused unless ``overwrite``; ``every``: keep each robot's state every
    ``every`` ticks (``run.series``, series.csv); ``progress``: True for the progress line
    on stderr, False for silence, or a function called as ``fn(tick, total_ticks, totals)``.

    A run interrupted with Ctrl-C returns what it computed (``run.summary["complete"]`` is
    False). A wrong type is a TypeError and a bad value a ValueError naming the parameter (a
    bad scenario ScenarioError, a bad profile ProfileError, both ValueErrors); a folder that
    holds a run, FileExistsError; a run that fails, RuntimeError."""
    from .launcher.execute import execute
    from .launcher.options import LaunchOptions
    from .launcher.plan import LaunchError, RunFolderTaken, plan_run

    distributed = values.flag("distributed", distributed)
    overwrite = values.flag("overwrite", overwrite)
    if out is not None and not isinstance(out, str | Path):
        raise TypeError(f"out must be a folder (a str or a Path) or None, got {out!r}")
    folder = Path(out) if out is not None else None
    scratch = None
    if distributed and folder is None:  # the processes write files: a folder, then none
        scratch = folder = Path(tempfile.mkdtemp(prefix="antnav-run-"))
    try:
        try:
            plan = plan_run(scenario=scenario, profile=profile, robots=robots, ticks=ticks,
                            seed=seed, pheromone=pheromone, inprocess=not distributed,
                            out=folder, every=every, overwrite=overwrite, spell=KEYWORD)
        except RunFolderTaken as exc:
            raise FileExistsError(str(exc)) from None
        except LaunchError as exc:  # no room in the arena, an unusable folder ...
            raise ValueError(str(exc)) from None
        stream = sys.stderr if progress is True else io.StringIO()
        try:
            _, result = execute(LaunchOptions(), plan, stream=stream,
                                render=out is not None, progress=progress,
                                kept=scratch is None)
        except LaunchError as exc:
            logs = folder / "logs" if folder is not None else None
            where = f"; the logs are in {logs}" if logs is not None and logs.is_dir() else ""
            raise RuntimeError(f"{exc}{where}") from None
    except BaseException:
        if scratch is not None and not (scratch / "logs").is_dir():
            shutil.rmtree(scratch, ignore_errors=True)
        raise
    if scratch is not None:  # nothing kept on disk
        shutil.rmtree(scratch, ignore_errors=True)
        result = Run(result.summary, result.robots, result.events, result.trails,
                     result.field, None, result.scenario, result.series)
    if not result.summary["complete"]:
        warnings.warn(f"the run stopped at tick {result.summary['ticks']} of {plan.ticks}",
                      PartialRunWarning, stacklevel=2)
    return result


__all__ = ["run"]
