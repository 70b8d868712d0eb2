"""Results of a run as the world knows them: ``summary.json`` and the events log.

Both the world server and the in-process runner write through these functions,
so a distributed run and its in-process twin produce the same files.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import TYPE_CHECKING

from antnav.base.protocol import BRAIN_EVENTS, WORLD_EVENTS

if TYPE_CHECKING:  # the simulation loads numba: a launcher that only reads results need not
    from .sim import World

# Fields that depend on the machine, not on the seed; comparisons of runs leave them out.
TIMING_FIELDS = ("ticks_per_s", "wall_time_s", "mode", "out")
# What a distributed world counts of its peers' traffic (refused messages) and how it treats
# their presence: no in-process run has it, and it changes nothing the run computes.
TRANSPORT_FIELDS = ("rejections", "act_refusals", "presence_grace_s", "senses_resent")
# What a run was asked to record besides its results (the series' period): it changes nothing
# the run computes.
RECORDING_FIELDS = ("series_every",)


def summary(world: World, *, ticks_requested: int, pheromone: bool, run_config: dict,
            wall_time_s: float, mode: str, complete: bool, partial: bool = False,
            extra: dict | None = None) -> dict:
    """The summary of ``world`` so far. ``partial``: written while the run goes on (at a
    checkpoint), so the figures stop at ``ticks``; the final summary has it False."""
    ticks = world.tick
    result = {
        "scenario": world.scenario.name,
        "seed": world.seed,
        "robots": len(world.all_stats()),
        "ticks": ticks,
        "ticks_requested": ticks_requested,
        "complete": complete,
        "partial": partial,
        "pheromone": pheromone,
        "mode": mode,
        "ticks_per_s": round(ticks / wall_time_s, 1) if wall_time_s > 0 else None,
        "wall_time_s": round(wall_time_s, 3),
        # The profile the values came from ({name, source, hash}; None: none named).
        "profile": run_config.get("profile"),
        # Every value: world (with its body), brain, pheromone. The world's own are the truth.
        "config": {"world": world.config.to_dict(),
                   **{k: v for k, v in run_config.items() if k not in ("profile", "world")}},
        **world.summary_stats(),
    }
    if extra:
        result.update(extra)
    return result


EVENTS_HEADER = ["tick", "robot", "event"]
TRAILS_HEADER = ["tick", "robot", "length"]
# series.csv: each robot's state every N ticks (World.series_every), counters cumulative.
SERIES_HEADER = ["tick", "robot", "x", "y", "heading", "speed", "target", "collisions",
                 "captures", "monotony", "intact_trails"]
SERIES_FILE = "series.csv"


def _event_row(row: list[str]) -> tuple[int, int, str]:
    tick, robot, event = row
    if event not in EVENTS:
        raise ValueError(f"{event!r} is not an event ({', '.join(EVENTS)})")
    return int(tick), int(robot), event


EVENTS = (*WORLD_EVENTS, *BRAIN_EVENTS)


def _trail_row(row: list[str]) -> tuple[int, int, float]:
    tick, robot, length = row
    return int(tick), int(robot), float(length)


def _series_row(row: list[str]) -> tuple:
    t, r, x, y, h, v, target, collisions, captures, monotony, trails = row
    return (int(t), int(r), float(x), float(y), float(h), float(v), int(target),
            int(collisions), int(captures), int(monotony), int(trails))


def _trail_rows(rows):
    return [(t, r, round(length, 6)) for t, r, length in rows]


class ResultsLog:
    """events.csv and trails.csv written as the run goes: :meth:`flush` appends the rows
    the world logged since the last call and flushes them to the OS, so a crash loses
    only what came after. The files end up byte-identical to :func:`write_results`'."""

    def __init__(self, out_dir: Path, world: World, fresh: bool = True) -> None:
        """``fresh``: a new run, which owns the folder's logs; otherwise the logs are
        appended to (after :meth:`resume` cut them back to a checkpoint)."""
        out_dir.mkdir(parents=True, exist_ok=True)
        self.world = world
        mode = "w" if fresh else "a"
        self._events = open(out_dir / "events.csv", mode, newline="")
        self._trails = open(out_dir / "trails.csv", mode, newline="")
        self._event_writer = csv.writer(self._events)
        self._trail_writer = csv.writer(self._trails)
        logs = [(self._events, self._event_writer, EVENTS_HEADER),
                (self._trails, self._trail_writer, TRAILS_HEADER)]
        self._series = None
        if world.series_every:
            self._series = open(out_dir / SERIES_FILE, mode, newline="")
            self._series_writer = csv.writer(self._series)
            logs.append((self._series, self._series_writer, SERIES_HEADER))
        for f, w, header in logs:
            if f.tell() == 0:
                w.writerow(header)
        self.events_written = len(world.event_log)
        self.trails_written = len(world.trail_log)
        self.series_written = len(world.series_log)

    @staticmethod
    def resume(out_dir: Path, world: World, events: int, trails: int,
               series: int = 0) -> None:
        """Cut the logs back to their first ``events`` / ``trails`` / ``series`` rows (those
        of a checkpoint) and load those rows into ``world``, which resumes from it."""
        world.event_log = _cut_csv(out_dir / "events.csv", events, _event_row)
        world.trail_log = _cut_csv(out_dir / "trails.csv", trails, _trail_row)
        if world.series_every:
            world.series_log = _cut_csv(out_dir / SERIES_FILE, series, _series_row)
            world._series_tick = world.series_log[-1][0] if world.series_log else -1

    def flush(self) -> None:
        world = self.world
        self._event_writer.writerows(world.event_log[self.events_written:])
        self._trail_writer.writerows(_trail_rows(world.trail_log[self.trails_written:]))
        self.events_written = len(world.event_log)
        self.trails_written = len(world.trail_log)
        self._events.flush()
        self._trails.flush()
        if self._series is not None:
            self._series_writer.writerows(world.series_log[self.series_written:])
            self.series_written = len(world.series_log)
            self._series.flush()

    def close(self) -> None:
        self.flush()
        self._events.close()
        self._trails.close()
        if self._series is not None:
            self._series.close()


def _cut_csv(path: Path, rows: int, parse) -> list:
    """The first ``rows`` data rows of ``path`` (parsed); the file is truncated after them.
    Raises ValueError naming the file when it holds fewer."""
    if rows == 0:
        path.unlink(missing_ok=True)
        return []
    kept: list = []
    with open(path, "r+", newline="") as f:
        reader = csv.reader(iter(f.readline, ""))
        next(reader, None)  # header
        for row in reader:
            kept.append(parse(row))
            if len(kept) == rows:
                break
        if len(kept) < rows:
            raise ValueError(f"{path}: {len(kept)} rows, the checkpoint counts {rows}")
        f.truncate(f.tell())
    return kept


def write_summary(out_dir: Path, summary_dict: dict) -> None:
    """summary.json, replaced atomically: a reader never sees half of one."""
    out_dir.mkdir(parents=True, exist_ok=True)
    tmp = out_dir / "summary.json.tmp"
    tmp.write_text(json.dumps(summary_dict, indent=2, sort_keys=False) + "\n")
    tmp.replace(out_dir / "summary.json")


def write_results(out_dir: Path, summary_dict: dict, world: World) -> None:
    """summary.json (written last, atomically: its presence means the run's files are whole),
    events.csv (tick, robot, event) and trails.csv (tick, robot, length of each intact trail)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    _write_csv(out_dir / "events.csv", EVENTS_HEADER, world.event_log)
    _write_csv(out_dir / "trails.csv", TRAILS_HEADER, _trail_rows(world.trail_log))
    if world.series_every:  # with the last tick's rows, which a run that goes on does not keep
        _write_csv(out_dir / SERIES_FILE, SERIES_HEADER, world.series_rows())
    write_summary(out_dir, summary_dict)


def _write_csv(path: Path, header: list[str], rows) -> None:
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(header)
        writer.writerows(rows)


FIELD_FILE = "pheromone_field.json"
# Written by world/checkpoint.py; named here, where the launcher can look for it without
# loading the simulation (and numba) that the checkpoint module brings.
CHECKPOINT_FILE = "world-checkpoint.msgpack"


def write_field(out_dir: Path, field: dict) -> None:
    """The final pheromone field as the store sent it (``pheromone/field``), as JSON rows."""
    rows, cols = int(field["rows"]), int(field["cols"])
    kinds = list(bytes(field["kinds"]))
    conc = list(bytes(field["conc"]))
    doc = {"cell": field["cell"], "width": field["width"], "height": field["height"],
           "rows": rows, "cols": cols, "sigma_max": field["sigma_max"],
           "kinds": [kinds[r * cols:(r + 1) * cols] for r in range(rows)],
           "conc": [conc[r * cols:(r + 1) * cols] for r in range(rows)]}
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / FIELD_FILE).write_text(json.dumps(doc, separators=(",", ":")) + "\n")


def read_events(out_dir: Path) -> list[tuple[int, int, str]]:
    """events.csv's rows: (tick, robot, event)."""
    return _read_csv(out_dir / "events.csv", EVENTS_HEADER, _event_row)


def read_trails(out_dir: Path) -> list[tuple[int, int, float]]:
    """trails.csv's rows: (tick, robot, length), the lengths as written (6 decimals)."""
    return _read_csv(out_dir / "trails.csv", TRAILS_HEADER, _trail_row)


def read_series(out_dir: Path) -> list[tuple]:
    """series.csv's rows (SERIES_HEADER's columns)."""
    return _read_csv(out_dir / SERIES_FILE, SERIES_HEADER, _series_row)


def read_field(out_dir: Path) -> dict:
    """pheromone_field.json as :func:`write_field` wrote it (``kinds`` and ``conc`` as rows)."""
    return json.loads((out_dir / FIELD_FILE).read_text())


def _read_csv(path: Path, header: list[str], parse) -> list:
    """The rows of one of a run's CSV files, each parsed; a ValueError naming the file and
    the line for a bad header, a row that does not parse, or a last line cut short (every
    row the run writes ends with a line break)."""
    with open(path, newline="") as f:
        text = f.read()
    lines = text.splitlines()
    if text and not text.endswith(("\n", "\r")):
        raise ValueError(f"{path}: line {len(lines)} is cut short ({lines[-1]!r})")
    reader = csv.reader(lines)
    if next(reader, None) != header:
        raise ValueError(f"{path}: line 1 is not {','.join(header)}")
    rows = []
    for number, row in enumerate(reader, start=2):
        try:
            rows.append(parse(row))
        except ValueError as exc:  # a wrong count of fields, or a field that is not its type
            raise ValueError(f"{path}: line {number} ({','.join(row)!r}) is not a row of "
                             f"{','.join(header)}: {exc}") from None
    return rows


def comparable(summary_dict: dict) -> dict:
    """The summary without its timing, transport and recording fields: equal for equal
    seeds."""
    return {k: v for k, v in summary_dict.items()
            if k not in TIMING_FIELDS and k not in TRANSPORT_FIELDS
            and k not in RECORDING_FIELDS}
