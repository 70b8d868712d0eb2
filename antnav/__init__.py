"""antnav: a distributed robot-swarm simulator reproducing Cazangi, Von Zuben and Figueiredo
(GECCO 2005), and its Python API (docs/API.md)::

    import antnav
    run = antnav.run(scenario="fig6b", robots=3, ticks=2000, seed=1)
    run.totals, run.robots, run.events, run.trails, run.field, run.plot()  # a Figure
    antnav.Run.load("runs/...")   # a finished run's folder, from launch.py or antnav.run
    sweep = antnav.sweep(["table4"], seeds=5, arms=("off", "on"), scale=0.2)  # many runs,
    # on a local pool or a Dask cluster (cluster="tcp://HOST:8786"), resumable; a table,
    # a row per run (sweep.to_pandas(), sweep.load(0) -> antnav.Run)
    arena = antnav.Scenario("mine", 800, 600, targets=[antnav.Target(200, 300),
                                                       antnav.Target(600, 300)])
    antnav.run(scenario=arena, robots=2)   # an arena of your own, wherever a name goes
    antnav.Swarm(robots=2, brains=MyController)   # a controller of your own (antnav.Controller,
    antnav.serve(MyController, robot=0)           # returning antnav.Command), in-process or
    #                                               as a robot process over Zenoh
    antnav.__version__

The API's names load on first use, so ``import antnav`` stays light: no numpy, numba or
zenoh until a run needs them (a robot process imports antnav's base modules, never these).
"""

from __future__ import annotations

import importlib
from typing import Any

# name -> the module that holds it
_LAZY = {
    "run": "antnav.api",
    "Swarm": "antnav.swarm",
    "serve": "antnav.robot.serving",
    "Command": "antnav.robot.controller",
    "Controller": "antnav.robot.controller",
    "Run": "antnav.runs",
    "RunFolderError": "antnav.runs",
    "PartialRunWarning": "antnav.runs",
    "Table": "antnav.tables",
    "FieldMap": "antnav.runs",
    "load_profile": "antnav.base.settings",
    "apply_overrides": "antnav.base.settings",
    "Profile": "antnav.base.settings",
    "Scenario": "antnav.world.scenario",
    "Rect": "antnav.world.scenario",
    "Target": "antnav.world.scenario",
    "Pose": "antnav.world.scenario",
    "ScenarioError": "antnav.world.scenario",
    "load_scenario": "antnav.world.scenario",
    "sweep": "antnav.experiments.sweep",
    "SweepResult": "antnav.experiments.sweep_table",
}

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> Any:
    if name == "__version__":  # the installed package's, so it cannot drift from pyproject
        from importlib.metadata import PackageNotFoundError, version

        try:
            return version("antnav")
        except PackageNotFoundError:  # a checkout on sys.path, never installed
            return "0+unknown"
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'antnav' has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)


def __dir__() -> list[str]:
    return sorted([*globals(), *_LAZY, "__version__"])
