"""The engine of a planned run: :func:`execute` runs a :class:`~antnav.launcher.plan.Plan`
in this process (an :class:`antnav.Swarm` stepped to its length) or as processes over Zenoh
(:mod:`antnav.launcher.distributed`), writes its results and says how it went. ``launch.py``
and ``antnav.run`` both call it; neither runs a swarm any other way."""

from __future__ import annotations

import dataclasses
import sys
import time
from typing import TextIO

from antnav.runs import Run

from .options import LaunchOptions
from .plan import Plan
from .progress import ProgressArg, progress_for
from .sigint import on_sigint


def execute(options: LaunchOptions, plan: Plan, *, stream: TextIO | None = None,
            render: bool = True, progress: ProgressArg = True,
            kept: bool = True) -> tuple[int, Run]:
    """Run ``plan`` (in this process or as processes over Zenoh), write its results to
    ``plan.out`` (an in-process run without one writes nothing) and give the exit code (0,
    or 130 for a run stopped early) and the run. Raises LaunchError when the run cannot start
    or fails. ``stream``: where the lines about the run and its progress go (default
    stderr); ``render``: draw pheromone.png; ``progress``: as antnav.run takes it; ``kept``:
    False when ``plan.out`` is a scratch folder its caller removes (the lines do not name
    it)."""
    stream = stream or sys.stderr
    named = plan.out if kept else None  # the folder the lines name
    where = f"; results in {named}" if named is not None else ""
    print(f"antnav: scenario {plan.scenario.name}, {plan.robots} robots, {plan.ticks} ticks, "
          f"seed {plan.seed}, pheromone {'on' if plan.pheromone else 'off'}, profile "
          f"{plan.profile.name}, {'in-process' if plan.inprocess else 'distributed'}{where}",
          file=stream)
    if plan.inprocess:
        code, run = _run_inprocess(plan, stream, render, progress)
    else:
        from .distributed import run_distributed  # zenoh: not for an in-process run

        code, run = run_distributed(options, plan, stream, render, progress)
    summary = run.summary
    t = summary["totals"]
    ended = ("done" if summary["complete"] else
             f"stopped early at tick {summary['ticks']} of {plan.ticks}")
    written = f"; {named / 'summary.json'}" if named is not None else ""
    print(f"{ended}: {summary['ticks']} ticks at {summary['ticks_per_s']} ticks/s; "
          f"collisions {t['collisions']}, captures {t['captures']}, "
          f"monotony {t['monotony']}, intact trails {t['intact_trails']}, "
          f"mean distance {_fmt(t['mean_distance'])}{written}", file=stream)
    return code, run


def _run_inprocess(plan: Plan, stream: TextIO, render: bool,
                   progress: ProgressArg) -> tuple[int, Run]:
    from antnav.swarm import Swarm  # the simulation and numba: not for a distributed run

    swarm = Swarm.of(plan.inputs)
    shown = progress_for(progress, plan.ticks, stream)
    started = time.perf_counter()

    def report(s: Swarm) -> None:
        elapsed = time.perf_counter() - started
        shown.update(s.tick, s.tick / elapsed if elapsed > 0 else 0.0, s.totals)

    swarm.observe(report, every=plan.profile.world.status_every)
    stop = {"now": False}
    restore = on_sigint(lambda *_: stop.__setitem__("now", True))
    try:
        run = swarm.run(should_stop=lambda: stop["now"])
    finally:
        restore()
        shown.close()
    if plan.out is not None:
        swarm.write(plan.out, render=render)
        run = dataclasses.replace(run, out=plan.out)
    return (0 if run.summary["complete"] else 130), run


def _fmt(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.1f} d.u."


