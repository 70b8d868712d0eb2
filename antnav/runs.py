"""A run's results: :class:`Run` (its summary, tables and final field, in memory or loaded
from its folder) and :class:`FieldMap` (a pheromone field as arrays).

A run's folder holds summary.json (written last: its presence means the files are whole),
events.csv, trails.csv, series.csv (when the run kept one), pheromone_field.json and
rules.npz. :meth:`Run.load` reads it back, checking each file and that the tables agree
with the summary's totals; a damaged folder raises :class:`RunFolderError`, naming the file
and what is wrong.
"""

from __future__ import annotations

import csv
import io
import json
import logging
import warnings
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from antnav.pheromone.field import KIND_ATTRACTIVE, KIND_NONE, KIND_REPULSIVE
from antnav.world import results
from antnav.world.scenario import BUILTIN_SCENARIOS, Scenario, load_scenario

from .tables import Table, html_pairs

T = TypeVar("T")

log = logging.getLogger(__name__)


class RunFolderError(ValueError):
    """A run's folder that cannot be read as a run: the message names the file and what is
    wrong with it."""


class PartialRunWarning(UserWarning):
    """A run loaded from a folder whose run stopped before its length (or is still going)."""


# -- the pheromone field ---------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class FieldMap:
    """The final pheromone field: ``kinds[row, col]`` (NONE, ATTRACTIVE, REPULSIVE) and
    ``conc[row, col]`` (0..sigma_max), row 0 at y = 0, cells of ``cell_size`` d.u."""

    kinds: np.ndarray
    conc: np.ndarray
    cell_size: float
    width: float
    height: float
    sigma_max: int

    NONE = KIND_NONE
    ATTRACTIVE = KIND_ATTRACTIVE
    REPULSIVE = KIND_REPULSIVE

    @classmethod
    def from_dict(cls, doc: dict) -> FieldMap:
        """From ``pheromone_field.json`` (antnav.world.results.write_field)."""
        shape = (int(doc["rows"]), int(doc["cols"]))
        return cls(np.array(doc["kinds"], dtype=np.uint8).reshape(shape),
                   np.array(doc["conc"], dtype=np.uint8).reshape(shape),
                   float(doc["cell"]), float(doc["width"]), float(doc["height"]),
                   int(doc["sigma_max"]))

    @property
    def attractive(self) -> np.ndarray:
        """Where the field is attractive (a boolean array of the grid's shape)."""
        return (self.kinds == KIND_ATTRACTIVE) & (self.conc > 0)

    @property
    def repulsive(self) -> np.ndarray:
        """Where the field is repulsive (a boolean array of the grid's shape)."""
        return (self.kinds == KIND_REPULSIVE) & (self.conc > 0)

    def signed(self) -> np.ndarray:
        """One array: the concentration, positive where attractive, negative where repulsive."""
        conc = self.conc.astype(np.int16)
        return np.where(self.attractive, conc, 0) - np.where(self.repulsive, conc, 0)

    def plot(self, path: str | Path | None = None, title: str | None = None, *,
             ax: Any = None, obstacles: Sequence[Sequence[float]] = (),
             targets: Sequence[Sequence[float]] = ()) -> Any:
        """Draw the field as the paper's Figure 5 and return the matplotlib Figure (on
        ``ax`` when given; also written to ``path`` as a PNG when given). ``obstacles``:
        ``(x0, y0, x1, y1)`` rectangles, ``targets``: ``(x, y)`` points, numbered in order
        (:meth:`Run.plot` passes its scenario's)."""
        from antnav.figures import ShownFigure
        from antnav.pheromone.render import draw_field, field_figure

        fig = field_figure(self.width, self.height, ShownFigure) if ax is None else ax.figure
        draw_field(fig.add_subplot(1, 1, 1) if ax is None else ax, self.kinds, self.conc,
                   self.cell_size, self.width, self.height, sigma_max=self.sigma_max,
                   obstacles=obstacles, targets=targets, title=title)
        if ax is None:
            fig.tight_layout()
        if path is not None:
            path = Path(path)
            path.parent.mkdir(parents=True, exist_ok=True)
            fig.savefig(path, format="png", facecolor="white")
        return fig

    def _repr_png_(self) -> bytes:
        """The field's picture in a notebook (as :meth:`plot` draws it, smaller)."""
        fig = self.plot()
        buffer = io.BytesIO()
        fig.savefig(buffer, format="png", facecolor="white", dpi=60)
        return buffer.getvalue()

    def __eq__(self, other: object) -> bool:
        return (isinstance(other, FieldMap) and np.array_equal(self.kinds, other.kinds)
                and np.array_equal(self.conc, other.conc)
                and (self.cell_size, self.width, self.height, self.sigma_max)
                == (other.cell_size, other.width, other.height, other.sigma_max))

    def __repr__(self) -> str:
        rows, cols = self.kinds.shape
        return (f"FieldMap({rows} x {cols} cells of {self.cell_size:g} d.u.: "
                f"{int(self.attractive.sum())} attractive, {int(self.repulsive.sum())} "
                f"repulsive, highest {int(self.conc.max(initial=0))} of {self.sigma_max})")


# -- a run ---------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Run:
    """A run's results: ``summary`` (summary.json as a dict), ``robots`` (per-robot
    statistics, a row per robot), ``events`` (tick, robot, event), ``trails`` (tick, robot,
    length of each intact trail), ``field`` (the final pheromone field), ``out`` (its
    folder, or None when it was run without one), ``scenario`` and ``series`` (each robot
    over time, with ``every``). A run whose processes were killed has no final field
    (``field`` None) and what it logged up to its last checkpoint's summary."""

    summary: dict
    robots: Table
    events: Table
    trails: Table
    field: FieldMap | None
    out: Path | None = None
    scenario: Scenario | None = None
    #: Each robot's state every ``summary["series_every"]`` ticks (tick, robot, x, y,
    #: heading, speed, target, and its collisions, captures, monotony and intact trails so
    #: far); None when the run kept none (``every`` not given).
    series: Table | None = None

    @classmethod
    def load(cls, path: str | Path, scenario: Scenario | str | Path | None = None) -> Run:
        """A run from its folder (as ``launch.py`` or :func:`antnav.run` wrote it, in either
        mode). ``scenario`` (an object, a name or a file) is only for :meth:`plot`; a
        built-in is found by the name the summary records. A folder that is not a whole run
        raises :class:`RunFolderError` naming the file and line (a FileNotFoundError where
        there is no folder or no summary.json); a run that stopped before its length loads
        with a :class:`PartialRunWarning`, and so does one whose processes were killed: its
        summary is its last checkpoint's, its tables are cut back to that tick (the logs go
        on between checkpoints) and it has no final field."""
        out = Path(path)
        if not out.is_dir():
            raise FileNotFoundError(f"{out}: no such folder")
        summary = _read_summary(out)
        # Written while the run went on (at its checkpoints): the logs may hold later ticks.
        going = bool(summary.get("partial"))
        ticks = int(summary["ticks"])
        field_file = out / results.FIELD_FILE
        field = None if going and not field_file.exists() else \
            FieldMap.from_dict(_read(field_file, results.read_field, out))
        event_rows = _read(out / "events.csv", results.read_events, out)
        trail_rows = _read(out / "trails.csv", results.read_trails, out)
        series_rows = None
        if summary.get("series_every"):
            series_rows = _read(out / results.SERIES_FILE, results.read_series, out)
        if going:  # a tick's events carry it as they happen; its series row comes after
            event_rows = [r for r in event_rows if r[0] < ticks]
            trail_rows = [r for r in trail_rows if r[0] < ticks]
            series_rows = None if series_rows is None else \
                [r for r in series_rows if r[0] <= ticks]
        events = Table.from_rows(results.EVENTS_HEADER, event_rows, (int, int, str))
        trails = Table.from_rows(results.TRAILS_HEADER, trail_rows, (int, int, float))
        series = None if series_rows is None else series_table(series_rows)
        _check_totals(out, summary, events, trails)
        if series is not None and not going:
            _check_series(out, summary, series)
        if not summary.get("complete") or going:
            warnings.warn(f"{out}: a partial run: it stopped at tick {ticks} of "
                          f"{summary.get('ticks_requested', '?')}"
                          + (" (written while it went on: its last checkpoint"
                             + ("" if field is not None else ", no final field") + ")"
                             if going else ""),
                          PartialRunWarning, stacklevel=2)
        if isinstance(scenario, str | Path):
            scenario = load_scenario(scenario)
        elif scenario is None:
            scenario = BUILTIN_SCENARIOS.get(summary.get("scenario", ""))
        return cls(summary, robots_table(summary), events, trails, field, out, scenario, series)

    @property
    def totals(self) -> dict[str, Any]:
        """The run's totals: collisions, captures, monotony, intact_trails, ..."""
        return self.summary["totals"]

    @property
    def config(self) -> dict[str, Any]:
        """Every value the run used: ``world`` (with ``body``), ``brain``, ``pheromone``."""
        return self.summary["config"]

    @property
    def figures(self) -> list[Path]:
        """The pictures in the run's folder (``pheromone.png``)."""
        return sorted(self.out.glob("*.png")) if self.out is not None else []

    def comparable(self) -> dict:
        """The summary without what depends on the machine (timing, transport)."""
        return results.comparable(self.summary)

    def same_results(self, other: Run) -> bool:
        """Whether ``other`` computed the same run: summary, tables and field, and the series
        where both kept one at the same period (a series records a run; it changes none)."""
        both = self.series is not None and other.series is not None
        same_period = self.summary.get("series_every") == other.summary.get("series_every")
        return (self.comparable() == other.comparable() and self.robots == other.robots
                and self.events == other.events and self.trails == other.trails
                and self.field == other.field
                and (not both or not same_period or self.series == other.series))

    def plot(self, path: str | Path | None = None, title: str | None = None, *,
             ax: Any = None) -> Any:
        """Draw the final field as the paper's Figure 5 (attractive blue, repulsive red,
        darker where concentrated; obstacles and targets when the scenario is known) and
        return the matplotlib Figure. ``ax``: draw on these Axes of a figure of yours
        instead of a new one; ``path``: also write the picture there as a PNG."""
        s = self.scenario
        name = self.summary.get("scenario", "run")
        if self.field is None:
            raise ValueError(f"{self.out}: the run has no final field to draw (its processes "
                             f"were killed before it ended)")
        return self.field.plot(path, title or f"{name}: final pheromone field", ax=ax,
                               obstacles=[(o.x0, o.y0, o.x1, o.y1) for o in s.obstacles]
                               if s else (),
                               targets=[(t.x, t.y) for t in s.targets] if s else ())

    def _repr_html_(self) -> str:
        """The run in a notebook: what was run, its totals and its robots' head."""
        s = self.summary
        profile = (s.get("profile") or {}).get("name")
        what = {"scenario": s["scenario"], "robots": s["robots"],
                "ticks": f"{s['ticks']} of {s.get('ticks_requested', s['ticks'])}",
                "seed": s["seed"], "pheromone": "on" if s["pheromone"] else "off",
                "profile": profile, "mode": s.get("mode"),
                "complete": s.get("complete"), "folder": self.out}
        totals = {k: v for k, v in self.totals.items() if not isinstance(v, dict | list)}
        more = ["robots", "events", "trails"] + (["field"] if self.field is not None else []) \
            + (["series"] if self.series else [])
        return (f"<div><strong>antnav.Run</strong>{html_pairs(what)}"
                f"<div>totals</div>{html_pairs(totals)}"
                f"<div>robots</div>{self.robots.html(limit=5)}"
                f"<div style='color:gray'>also: {', '.join('.' + m for m in more)}, "
                f".plot()</div></div>")

    def __repr__(self) -> str:
        s = self.summary
        profile = (s.get("profile") or {}).get("name")
        return (f"Run(scenario={s['scenario']!r}, robots={s['robots']}, ticks={s['ticks']}, "
                f"seed={s['seed']}, pheromone={s['pheromone']}, profile={profile!r}, "
                f"mode={s['mode']!r}, complete={s['complete']})")


# -- the tables of a run ---------------------------------------------------------------


def robots_table(summary: dict) -> Table:
    """summary.json's per-robot statistics as a table, a row per robot."""
    per_robot = summary.get("per_robot", [])
    columns = list(per_robot[0]) if per_robot else ["robot"]
    return Table.from_rows(columns, [[r.get(c) for c in columns] for r in per_robot])


def events_table(rows: Sequence[tuple[int, int, str]]) -> Table:
    """The world's event log (tick, robot, event) as events.csv holds it."""
    return Table.from_rows(results.EVENTS_HEADER, rows, (int, int, str))


def trails_table(rows: Iterable[tuple[int, int, float]]) -> Table:
    """The world's trail log as trails.csv holds it (lengths to 6 decimals)."""
    return Table.from_rows(results.TRAILS_HEADER, [(t, r, round(length, 6))
                                                   for t, r, length in rows], (int, int, float))


SERIES_TYPES = (int, int, float, float, float, float, int, int, int, int, int)


def series_table(rows: Sequence[tuple]) -> Table:
    """Each robot's state over time as series.csv holds it."""
    return Table.from_rows(results.SERIES_HEADER, rows, SERIES_TYPES)


# -- reading a folder -------------------------------------------------------------------

REQUIRED = ("scenario", "seed", "robots", "ticks", "pheromone", "totals", "per_robot")


def _read_summary(out: Path) -> dict:
    path = out / "summary.json"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: missing (not a finished run's folder: summary.json "
                                f"is written last)")
    try:
        summary = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise RunFolderError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno}, column "
                             f"{exc.colno}): truncated or damaged") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise RunFolderError(f"{path}: cannot be read ({exc})") from None
    if not isinstance(summary, dict):
        raise RunFolderError(f"{path}: not a summary (a JSON object)")
    missing = [key for key in REQUIRED if key not in summary]
    if missing:
        raise RunFolderError(f"{path}: no {', '.join(missing)}: not a run's summary")
    return summary


def _read(path: Path, reader: Callable[[Path], T], out: Path) -> T:
    """``reader(out)`` for the file at ``path``, its failures as one RunFolderError."""
    if not path.is_file():
        raise RunFolderError(f"{path}: missing (a finished run writes it)")
    try:
        return reader(out)
    except (ValueError, KeyError, TypeError, IndexError, csv.Error, json.JSONDecodeError) as exc:
        text = str(exc) if str(path) in str(exc) else f"{path}: {exc}"
        raise RunFolderError(f"{text}: truncated or damaged") from None
    except OSError as exc:
        raise RunFolderError(f"{path}: cannot be read ({exc.strerror})") from None


def _check_totals(out: Path, summary: dict, events: Table, trails: Table) -> None:
    """The events and trails the files hold are the ones the summary's totals count."""
    totals = summary["totals"]
    held = {name: int(np.count_nonzero(events["event"] == name))
            for name in ("collision", "capture", "monotony")}
    for name, key in (("collision", "collisions"), ("capture", "captures"),
                      ("monotony", "monotony")):
        if key in totals and held[name] != totals[key]:
            raise RunFolderError(
                f"{out / 'events.csv'}: {held[name]} {name} events, but summary.json's totals "
                f"count {totals[key]}: truncated, or the files come from different runs")
    if "intact_trails" in totals and len(trails) != totals["intact_trails"]:
        raise RunFolderError(
            f"{out / 'trails.csv'}: {len(trails)} trails, but summary.json's totals count "
            f"{totals['intact_trails']}: truncated, or the files come from different runs")


def _check_series(out: Path, summary: dict, series: Table) -> None:
    """series.csv ends at the run's last tick, each robot's last row holding its totals."""
    path = out / results.SERIES_FILE
    if not len(series):
        raise RunFolderError(f"{path}: no rows, but the run kept a series: truncated")
    last = int(series["tick"].max())
    if last != summary["ticks"]:
        raise RunFolderError(f"{path}: its last tick is {last}, the run's {summary['ticks']}: "
                             f"truncated, or the files come from different runs")
    final = {int(row["robot"]): row for row in series.records if row["tick"] == last}
    for robot in summary["per_robot"]:
        row = final.get(int(robot["robot"]))
        counts = None if row is None else {k: int(row[k]) for k in
                                           ("collisions", "captures", "monotony",
                                            "intact_trails")}
        if counts is None or any(counts[k] != robot.get(k, counts[k]) for k in counts):
            raise RunFolderError(f"{path}: robot {robot['robot']}'s last row does not hold "
                                 f"its totals in summary.json: truncated, or the files come "
                                 f"from different runs")


def draw_field_png(out: Path, scenario: Scenario, path: Path | None = None,
                   title: str | None = None) -> Path | None:
    """pheromone.png, like the paper's Figure 5, from the field a run saved in ``out``
    (None, and a warning in the log, when there is none)."""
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

