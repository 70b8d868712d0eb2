"""A sweep's result: :class:`SweepResult`, its runs as one table (a row per run), and
:class:`RunResult`, one run's spec and summary."""

from __future__ import annotations

import json
from dataclasses import dataclass
from html import escape
from pathlib import Path
from typing import TYPE_CHECKING

from antnav.base import values
from antnav.tables import Table
from antnav.world.results import SERIES_HEADER

from .runner import RunSpec

if TYPE_CHECKING:
    from antnav.runs import Run


@dataclass(frozen=True)
class RunResult:
    """One run of a sweep: its spec, and its summary.json (None when it did not finish)."""

    spec: RunSpec
    summary: dict | None
    error: str | None = None   # why it has no summary (a failed run)
    resumed: bool = False      # found complete on disk, not run by this sweep

    @property
    def label(self) -> str:
        """The run's name in the progress lines: ``table4 on  seed 3`` (with its variant)."""
        return self.spec.label

    @property
    def out(self) -> Path:
        """The run's folder."""
        return self.spec.out

    @property
    def totals(self) -> dict | None:
        """The run's totals (collisions, captures, monotony, intact_trails, ...)."""
        return None if self.summary is None else self.summary["totals"]

    @property
    def status(self) -> str:
        """``"ran"`` (by this sweep), ``"resumed"`` (found complete on disk) or ``"failed"``."""
        return "failed" if self.summary is None else "resumed" if self.resumed else "ran"

    def learning(self) -> dict | None:
        """The learning test's final figures (learning.json's ``final``: tick, learnt,
        random, seeker_per_robot), or None when the run had none."""
        from .learning import LEARNING_FILE

        if not self.spec.learning or self.summary is None:
            return None
        try:
            return json.loads((self.out / LEARNING_FILE).read_text())["final"]
        except (OSError, ValueError, KeyError):
            return None

    def load(self) -> Run:
        """The run as an :class:`antnav.Run`, from its folder."""
        from antnav.runs import Run, RunFolderError
        from antnav.world.results import comparable

        if self.summary is None:
            raise ValueError(f"{self.label}: the run did not finish ({self.error})")
        run = Run.load(self.out)
        if comparable(run.summary) != comparable(self.summary):
            raise RunFolderError(f"{self.out}: holds another run than this row's ({self.label}"
                                 f", {self.summary['ticks']} ticks): the folder was run "
                                 f"again since")
        return run


# The totals every run has, as the sweep's table's columns (a failed run's are NaN).
TOTALS = ("collisions", "captures", "monotony", "intact_trails")
LEARNING = ("tick", "learnt", "random", "seeker_per_robot")


class SweepResult(Table):
    """A sweep's runs as one table, a row per run in plan order: ``label``, ``table`` (the
    paper's table or the scenario a run belongs to), ``scenario``, ``seed``, ``arm`` ("on"
    or "off"), ``profile`` (its name), ``variant``, ``robots``, ``ticks``, a column per
    profile value a grid sweeps (``brain.population``, ...), the totals
    (``collisions``, ``captures``, ``monotony``, ``intact_trails``), the learning test's
    figures when it ran (``learning_tick``, ``learning_learnt``, ``learning_random``,
    ``learning_seeker_per_robot``), ``status`` ("ran", "resumed", "failed"), ``error`` and
    ``out`` (the run's folder).

    Beside the table: :meth:`load` opens a run as an :class:`antnav.Run`; :meth:`series`
    (with ``every=``) is every run's series as one table; ``runs`` holds each
    run's :class:`RunResult` (spec, summary); ``timing`` says how long they took (runs, ran,
    skipped, wall_time_s, cpu_s, robot_steps, jobs, failed, and cluster when there was one).
    """

    def __init__(self, runs: list[RunResult], timing: dict | None = None) -> None:
        super().__init__(_table_of(runs).records)
        self.runs = runs
        self.timing = dict(timing or {})

    @property
    def specs(self) -> list[RunSpec]:
        """Every run's spec, in plan order."""
        return [r.spec for r in self.runs]

    @property
    def failed(self) -> dict[str, str]:
        """label -> error of every run without a summary."""
        return {r.label: r.error or "no complete summary.json" for r in self.runs
                if r.summary is None}

    def load(self, run: int | str) -> Run:
        """The run at row ``run`` (or of that label) as an :class:`antnav.Run`."""
        if isinstance(run, str):
            found = [r for r in self.runs if r.label == run]
            if not found:
                raise KeyError(f"no run labelled {run!r} in this sweep")
            return found[0].load()
        return self.runs[values.integer("run", run)].load()

    def series(self) -> Table:
        """Every run's series (``every=``) as one tidy table: the run's ``label``, ``table``,
        ``scenario``, ``seed``, ``arm``, ``profile``, ``variant``, ``robots``, ``ticks`` and
        grid columns (as in this table), then the series' own columns (tick, robot, x, y,
        heading, speed, target, collisions, captures, monotony, intact_trails), each run's
        rows in its own order; ``.to_pandas()`` groups it. A failed run has no rows; a sweep
        without ``every`` raises ValueError."""
        import numpy as np

        if not any(r.spec.every for r in self.runs):
            raise ValueError("the sweep kept no series: give it every=N (each robot's state "
                             "every N ticks)")
        keys = ["label", "table", "scenario", "seed", "arm", "profile", "variant", "robots",
                "ticks", *grid_columns(self.runs)]
        parts: list[np.ndarray] = []
        dtype = None
        for i, r in enumerate(self.runs):
            if r.summary is None:
                continue
            series = r.load().series
            if series is None:
                raise ValueError(f"{r.label}: the run kept no series")
            own = series.records
            if dtype is None:
                dtype = np.dtype([(k, self.records.dtype[k]) for k in keys]
                                 + [(k, own.dtype[k]) for k in series.columns])
            part = np.empty(len(own), dtype=dtype)
            for k in keys:
                part[k] = self.records[k][i]
            for k in series.columns:
                part[k] = own[k]
            parts.append(part)
        if dtype is None:  # no run finished
            return Table.from_rows([*keys, *SERIES_HEADER], [])
        return Table(np.concatenate(parts))

    def __repr__(self) -> str:
        return f"{self.headline()}\n{self.text(limit=5, columns=self._short_columns())}"

    __str__ = __repr__  # every column of every row: sweep.text(limit=len(sweep))

    def _repr_html_(self) -> str:
        return f"<div><strong>{escape(self.headline())}</strong></div>{self.html()}"

    def headline(self) -> str:
        """One line: how many runs, of what, and how they went (the same for the same sweep:
        its times are in ``timing``)."""
        groups = list(dict.fromkeys(r.spec.table for r in self.runs))
        seeds = sorted({r.spec.seed for r in self.runs})
        counts = {k: sum(r.status == k for r in self.runs) for k in ("ran", "resumed", "failed")}
        return (f"SweepResult: {_count(len(self), 'run')} of {', '.join(groups) or 'nothing'}, "
                f"{_count(len(seeds), 'seed')}, {counts['ran']} ran, {counts['resumed']} resumed, "
                f"{counts['failed']} failed")

    def _short_columns(self) -> list[str]:
        wanted = ["label", *TOTALS, *(f"learning_{k}" for k in ("learnt", "random")), "status"]
        return [c for c in wanted if c in self.columns]


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}{'' if n == 1 else 's'}"


def grid_columns(runs: list[RunResult]) -> list[str]:
    """The profile values a grid sweeps (``brain.population``, ...): a column each (robots and
    ticks have theirs already)."""
    return list(dict.fromkeys(k for r in runs for k, _ in r.spec.grid
                              if k not in ("robots", "ticks")))


def _column_type(values: list) -> type:
    kinds = {type(v) for v in values}
    if kinds <= {bool}:
        return bool
    if kinds <= {int}:
        return int
    return float if kinds <= {int, float} else str


def _table_of(runs: list[RunResult]) -> Table:
    learning = any(r.spec.learning for r in runs)
    grid = grid_columns(runs)
    points = [dict(r.spec.grid) for r in runs]
    columns = ["label", "table", "scenario", "seed", "arm", "profile", "variant", "robots",
               "ticks", *grid, *TOTALS,
               *([f"learning_{k}" for k in LEARNING] if learning else []),
               "status", "error", "out"]
    types: list[type] = [str, str, str, int, str, str, str, int, int,
                         *[_column_type([p.get(k) for p in points]) for k in grid],
                         *[float] * len(TOTALS),
                         *([float] * len(LEARNING) if learning else []), str, str, str]
    if all(r.summary is not None for r in runs):  # no gaps: the counts stay integers
        first = 9 + len(grid)
        types[first:first + len(TOTALS)] = [int] * len(TOTALS)
    rows = []
    for r, point in zip(runs, points):
        s = r.spec
        totals = r.totals or {}
        test = r.learning() or {}
        rows.append([r.label, s.table, s.scenario, s.seed, "on" if s.pheromone else "off",
                     s.profile.name, s.variant, s.robots, s.ticks,
                     *[point.get(k) for k in grid],
                     *[totals.get(k) for k in TOTALS],
                     *([test.get(k) for k in LEARNING] if learning else []),
                     r.status, r.error or "", str(s.out)])
    return Table.from_rows(columns, rows, types)
