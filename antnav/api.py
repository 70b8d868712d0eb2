"""The Python API: one call runs a swarm and gives its results as tables (docs/API.md).

    import antnav
    run = antnav.run(scenario="fig6b", robots=3, ticks=2000, seed=1)
    run.totals["captures"], run.robots, run.events, run.trails, run.field, run.plot("f.png")

``antnav.run`` is the run ``python launch.py`` makes, through the same code
(:mod:`antnav.launcher.cli`): in one process by default, or with ``distributed=True`` as
separate processes over Zenoh on loopback, which gives the same results. Both write the same
files, and :meth:`Run.load` reads any finished run folder back. Program-level: it imports
the components and the launcher (the base modules of antnav never do).
"""

from __future__ import annotations

import io
import json
import math
import shutil
import tempfile
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from antnav.pheromone.field import KIND_ATTRACTIVE, KIND_NONE, KIND_REPULSIVE
from antnav.runconfig import DEFAULT, Profile
from antnav.world import results
from antnav.world.scenario import BUILTIN_SCENARIOS, Scenario, load_scenario

# -- tables -----------------------------------------------------------------------------


class Table:
    """Rows of one kind (robots, events, trails): ``records`` is a NumPy record array with a
    field per column, so ``table["tick"]`` is a column and ``table[0]`` a row;
    ``to_pandas()`` gives a DataFrame where pandas is installed (it is not a dependency)."""

    def __init__(self, records: np.ndarray) -> None:
        self.records = records.view(np.recarray)

    @classmethod
    def from_rows(cls, columns: Sequence[str], rows: Sequence[Sequence[Any]],
                  types: Sequence[type] | None = None) -> Table:
        """A table of ``rows`` (one value per column). A column's type is ``types``' (int,
        float, bool or str), or else follows its values: integers, numbers (None becomes
        NaN), booleans or text."""
        values = list(zip(*rows)) if rows else [() for _ in columns]
        kinds = types or [None] * len(columns)
        dtype = [(name, _column_type(col, kind))
                 for name, col, kind in zip(columns, values, kinds)]
        clean = [tuple(math.nan if v is None and np.dtype(t).kind == "f" else
                       ("" if v is None else v) for v, (_, t) in zip(row, dtype))
                 for row in rows]
        return cls(np.array(clean, dtype=dtype))

    @property
    def columns(self) -> tuple[str, ...]:
        return tuple(self.records.dtype.names or ())

    def __len__(self) -> int:
        return len(self.records)

    def __iter__(self) -> Iterator[np.record]:
        return iter(self.records)

    def __getitem__(self, key):
        """A column by name, a table of several columns by a list of names, a row by index,
        a table of rows by a slice or a boolean mask."""
        if isinstance(key, str):
            return np.asarray(self.records[key])
        if isinstance(key, list) and all(isinstance(k, str) for k in key):
            return Table(np.asarray(self.records[key]).copy())
        selected = self.records[key]
        return selected if isinstance(selected, np.record) else Table(np.asarray(selected))

    def __eq__(self, other: object) -> bool:
        """The same columns holding the same values (NaN equal to NaN)."""
        if not isinstance(other, Table) or self.columns != other.columns:
            return False
        return all(self[c].dtype.kind == other[c].dtype.kind and
                   np.array_equal(self[c], other[c], equal_nan=self[c].dtype.kind == "f")
                   for c in self.columns)

    def rows(self) -> list[dict[str, Any]]:
        """Every row as a dict of plain Python values."""
        return [dict(zip(self.columns, row)) for row in self.records.tolist()]

    def to_pandas(self):
        try:
            import pandas
        except ImportError:
            raise ImportError("Table.to_pandas() needs pandas (pip install pandas); the same "
                              "data is a NumPy record array in .records") from None
        return pandas.DataFrame({c: self[c] for c in self.columns})

    def __str__(self) -> str:
        return self.text()

    def __repr__(self) -> str:
        return f"Table({len(self)} rows: {', '.join(self.columns)})"

    def text(self, limit: int = 10) -> str:
        """The first ``limit`` rows as aligned text, with a line saying how many are left."""
        shown = self.records[:limit].tolist()
        cells = [list(self.columns)] + [[_cell(v) for v in row] for row in shown]
        widths = [max(len(r[i]) for r in cells) for i in range(len(self.columns))]
        lines = ["  ".join(c.rjust(w) for c, w in zip(row, widths)).rstrip() for row in cells]
        if not len(self):
            lines.append("(no rows)")
        elif len(self) > limit:
            lines.append(f"... {len(self) - limit} more rows ({len(self)} in all)")
        return "\n".join(lines)


def _column_type(values: Sequence[Any], kind: type | None = None) -> Any:
    given = [v for v in values if v is not None]
    if kind is not None and kind is not str:
        return {int: np.int64, float: np.float64, bool: np.bool_}[kind]
    if given and all(isinstance(v, bool) for v in given):
        return np.bool_
    if given and all(isinstance(v, int) and not isinstance(v, bool) for v in given) \
            and len(given) == len(values):
        return np.int64
    if all(isinstance(v, int | float) and not isinstance(v, bool) for v in given):
        return np.float64
    return f"U{max((len(str(v)) for v in given), default=1)}"


def _cell(value: Any) -> str:
    if isinstance(value, float):
        return "nan" if math.isnan(value) else f"{value:.6g}"
    return str(value)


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
        """From ``pheromone_field.json`` (world.results.write_field)."""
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
        return (self.kinds == KIND_REPULSIVE) & (self.conc > 0)

    def signed(self) -> np.ndarray:
        """One array: the concentration, positive where attractive, negative where repulsive."""
        conc = self.conc.astype(np.int16)
        return np.where(self.attractive, conc, 0) - np.where(self.repulsive, conc, 0)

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
    """A finished run: ``summary`` (summary.json as a dict), ``robots`` (per-robot statistics,
    a row per robot), ``events`` (tick, robot, event), ``trails`` (tick, robot, length of
    each intact trail), ``field`` (the final pheromone field), ``out`` (its folder, or None
    when it was run without one) and ``scenario``."""

    summary: dict
    robots: Table
    events: Table
    trails: Table
    field: FieldMap
    out: Path | None = None
    scenario: Scenario | None = None

    @classmethod
    def load(cls, path: str | Path, scenario: Scenario | str | Path | None = None) -> Run:
        """A finished run from its folder (as ``launch.py`` or :func:`run` wrote it, in either
        mode). ``scenario`` (an object, a name or a file) is only for :meth:`plot`; a
        built-in is found by the name the summary records."""
        out = Path(path)
        if not (out / "summary.json").is_file():
            raise FileNotFoundError(f"{out}: no summary.json (not a finished run's folder)")
        summary = json.loads((out / "summary.json").read_text())
        if not (out / results.FIELD_FILE).is_file():
            raise FileNotFoundError(f"{out}: no {results.FIELD_FILE}")
        field = FieldMap.from_dict(results.read_field(out))
        if isinstance(scenario, str | Path):
            scenario = load_scenario(scenario)
        elif scenario is None:
            scenario = BUILTIN_SCENARIOS.get(summary.get("scenario", ""))
        return cls(summary, _robots(summary),
                   Table.from_rows(results.EVENTS_HEADER, results.read_events(out),
                                   (int, int, str)),
                   Table.from_rows(results.TRAILS_HEADER, results.read_trails(out),
                                   (int, int, float)), field, out, scenario)

    @property
    def totals(self) -> dict[str, Any]:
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
        """Whether ``other`` computed the same run: summary, tables and field."""
        return (self.comparable() == other.comparable() and self.robots == other.robots
                and self.events == other.events and self.trails == other.trails
                and self.field == other.field)

    def plot(self, path: str | Path | None = None, title: str | None = None) -> Path:
        """Draw the final field as the paper's Figure 5 (attractive blue, repulsive red,
        darker where concentrated; obstacles and targets when the scenario is known) to
        ``path`` (default: pheromone.png in the run's folder); returns the path."""
        from antnav.pheromone.render import render_field

        if path is None:
            if self.out is None:
                raise ValueError("this run has no folder: give plot() a path for the picture")
            path = self.out / "pheromone.png"
        s, f = self.scenario, self.field
        name = self.summary.get("scenario", "run")
        return render_field(path, f.kinds, f.conc, f.cell_size, f.width, f.height,
                            sigma_max=f.sigma_max,
                            obstacles=[(o.x0, o.y0, o.x1, o.y1) for o in s.obstacles] if s else (),
                            targets=[(t.x, t.y) for t in s.targets] if s else (),
                            title=title or f"{name}: final pheromone field")

    def __repr__(self) -> str:
        s = self.summary
        profile = (s.get("profile") or {}).get("name")
        return (f"Run(scenario={s['scenario']!r}, robots={s['robots']}, ticks={s['ticks']}, "
                f"seed={s['seed']}, pheromone={s['pheromone']}, profile={profile!r}, "
                f"mode={s['mode']!r}, complete={s['complete']})")


def _robots(summary: dict) -> Table:
    per_robot = summary.get("per_robot", [])
    columns = list(per_robot[0]) if per_robot else ["robot"]
    return Table.from_rows(columns, [[r.get(c) for c in columns] for r in per_robot])


# -- running -----------------------------------------------------------------------------


def run(scenario: str | Path | Scenario = "fig4", robots: int | None = None,
        ticks: int | None = None, seed: int = 1, pheromone: bool = True,
        profile: str | Path | Profile = DEFAULT, distributed: bool = False,
        out: str | Path | None = None, *, progress: bool = True) -> Run:
    """Run a swarm as ``python launch.py`` does and return its results.

    ``scenario``: a built-in name (fig4, fig6a, fig6b), a scenario file or a Scenario;
    ``robots`` and ``ticks``: default the scenario's; ``profile``: a built-in name (default,
    issue12, legacy, literal, pheromone), a profile file or a Profile
    (antnav.runconfig.load_profile, apply_overrides); ``distributed``: separate processes over
    Zenoh on loopback instead of one process (the same results); ``out``: the run's folder (the
    files launch.py writes, pheromone.png included), or None to keep nothing on disk;
    ``progress``: the launcher's lines and progress on stderr. A run interrupted with Ctrl-C
    returns what it computed (``run.summary["complete"]`` is False). Bad arguments raise
    ValueError (a bad scenario ScenarioError, a bad profile ProfileError); a run that fails
    raises RuntimeError."""
    from antnav.launcher import cli

    for name, value in (("robots", robots), ("ticks", ticks)):
        if value is not None and (not isinstance(value, int) or isinstance(value, bool)
                                  or value < 1):
            raise ValueError(f"{name} must be an integer of at least 1, got {value!r}")
    if not isinstance(seed, int) or isinstance(seed, bool):
        raise ValueError(f"seed must be an integer, got {seed!r}")
    argv = ["--seed", str(seed), "--pheromone", "on" if pheromone else "off"]
    argv += [] if robots is None else ["--robots", str(robots)]
    argv += [] if ticks is None else ["--ticks", str(ticks)]
    argv += [] if distributed else ["--inprocess"]
    if not isinstance(scenario, Scenario):
        argv += ["--scenario", str(scenario)]
    if not isinstance(profile, Profile):
        argv += ["--profile", str(profile)]
    folder = Path(out) if out is not None else Path(tempfile.mkdtemp(prefix="antnav-run-"))
    argv += ["--out", str(folder)]
    try:
        args = cli.parse_args(argv)
        try:
            plan = cli.plan_run(args, scenario=scenario if isinstance(scenario, Scenario)
                                else None, profile=profile if isinstance(profile, Profile)
                                else None)
        except cli.LaunchError as exc:  # no room in the arena, an unusable folder ...
            raise ValueError(str(exc)) from None
        try:
            cli.execute(args, plan, stream=None if progress else io.StringIO(),
                        render=out is not None)
        except cli.LaunchError as exc:
            where = f"; the logs are in {folder / 'logs'}" if (folder / "logs").is_dir() else ""
            raise RuntimeError(f"{exc}{where}") from None
        loaded = Run.load(plan.out, plan.scenario)
    except BaseException:
        if out is None and not (folder / "logs").is_dir():
            shutil.rmtree(folder, ignore_errors=True)
        raise
    if out is None:  # nothing kept on disk
        shutil.rmtree(folder, ignore_errors=True)
        return Run(loaded.summary, loaded.robots, loaded.events, loaded.trails, loaded.field,
                   None, loaded.scenario)
    return loaded


__all__ = ["FieldMap", "Run", "Table", "run"]
