"""What a run leaves in its folder, shared by launch.py and the experiment runner."""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from antnav.base.settings import DEFAULT, Profile, load_profile
from antnav.robot import rulebase
from antnav.world import results
from antnav.world.scenario import Scenario

if TYPE_CHECKING:  # the in-process runner loads the simulation (numba): only when it runs
    from antnav.swarm import Swarm

log = logging.getLogger(__name__)


def run_config(profile: Profile | None = None) -> dict:
    """The run's configuration as the world, store and robots take it (``run_config.json``,
    world/info) and summary.json records it: the profile's name, source and hash, and every
    value (``world`` holds the body; default: the ``default`` profile)."""
    return (profile or load_profile(DEFAULT)).run_config()


def inprocess_summary(run: Swarm, *, ticks: int, pheromone: bool,
                      profile: Profile | None = None) -> dict:
    """summary.json of an in-process run so far. ``profile``: the one the run's configs came
    from (recorded; it must match them)."""
    field_config = run.store.config
    if profile is not None and (profile.world, profile.brain, profile.field) != (
            run.world.config, run.brain_config, field_config):
        raise ValueError(f"the run's configuration is not that of profile {profile.name!r}")
    config = run_config(profile) if profile is not None else {
        "profile": None, "brain": run.brain_config.to_dict(),
        "pheromone": field_config.to_dict()}
    every = run.world.series_every
    return results.summary(run.world, ticks_requested=ticks, pheromone=pheromone,
                           run_config=config,
                           wall_time_s=run.wall_time_s, mode="inprocess",
                           complete=run.complete,
                           extra={"rejections": {}, "timing": "lockstep",
                                  **({"series_every": every} if every else {}),
                                  # only a frozen control says so: learning runs keep the
                                  # summary they always had
                                  **({} if run.learning else {"learning": False})})


def field_doc(run: Swarm) -> dict:
    """pheromone_field.json of an in-process run's field now."""
    field_config = run.store.config
    kinds, conc = run.store.snapshot(commit=False)  # a look: the run may go on
    return {"cell": field_config.cell_size, "width": run.world.scenario.width,
            "height": run.world.scenario.height, "rows": kinds.shape[0],
            "cols": kinds.shape[1], "sigma_max": field_config.sigma_max,
            "kinds": kinds.tobytes(), "conc": conc.tobytes()}


def write_inprocess_run(run: Swarm, out: Path, *, ticks: int, pheromone: bool,
                        render: bool = True, profile: Profile | None = None) -> dict:
    """summary.json, events.csv, trails.csv, series.csv (when the run keeps one),
    pheromone_field.json, rules.npz (and pheromone.png); the summary.
    ``profile``: the one the run's configs came from (recorded; it must match them)."""
    run.world.sample_series()  # the last tick: each robot's last row holds its totals
    summary = inprocess_summary(run, ticks=ticks, pheromone=pheromone, profile=profile)
    results.write_field(out, field_doc(run))
    rulebase.save(out / rulebase.RULES_FILE, run.rule_bases)
    results.write_results(out, summary, run.world)
    if render:
        render_pheromone_png(out, run.world.scenario)
    return summary


def render_pheromone_png(out: Path, scenario: Scenario, path: Path | None = None,
                         title: str | None = None) -> Path | None:
    """pheromone.png, like the paper's Figure 5, from the field the run saved."""
    from antnav.pheromone.render import render_field

    source = out / results.FIELD_FILE
    if not source.exists():
        log.warning("no %s: pheromone.png not drawn", source)
        return None
    field = json.loads(source.read_text())
    return render_field(path or out / "pheromone.png", np.array(field["kinds"], dtype=np.uint8),
                        np.array(field["conc"], dtype=np.uint8), field["cell"], scenario.width,
                        scenario.height, sigma_max=field["sigma_max"],
                        obstacles=[(o.x0, o.y0, o.x1, o.y1) for o in scenario.obstacles],
                        targets=[(t.x, t.y) for t in scenario.targets],
                        title=title or f"{scenario.name}: final pheromone field")
