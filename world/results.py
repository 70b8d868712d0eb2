"""Results of a run as the world knows them: ``summary.json`` and the events log.

Both the world server and the in-process runner write through these functions,
so a distributed run and its in-process twin produce the same files.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

from .sim import World, summarise_stats

# Fields that depend on the machine, not on the seed; comparisons of runs leave them out.
TIMING_FIELDS = ("ticks_per_s", "wall_time_s", "mode", "out")


def summary(world: World, *, ticks_requested: int, pheromone: bool, run_config: dict,
            wall_time_s: float, mode: str, complete: bool, extra: dict | None = None) -> dict:
    ticks = world.tick
    result = {
        "scenario": world.scenario.name,
        "seed": world.seed,
        "robots": len(world.all_stats()),
        "ticks": ticks,
        "ticks_requested": ticks_requested,
        "complete": complete,
        "pheromone": pheromone,
        "mode": mode,
        "ticks_per_s": round(ticks / wall_time_s, 1) if wall_time_s > 0 else None,
        "wall_time_s": round(wall_time_s, 3),
        "config": {"world": world.config.to_dict(), **run_config},
        **summarise_stats(world.all_stats()),
    }
    if extra:
        result.update(extra)
    return result


def write_results(out_dir: Path, summary_dict: dict, world: World) -> None:
    """summary.json (written last, atomically: its presence means the run's files are whole),
    events.csv (tick, robot, event) and trails.csv (tick, robot, length of each intact trail)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    _write_csv(out_dir / "events.csv", ["tick", "robot", "event"], world.event_log)
    _write_csv(out_dir / "trails.csv", ["tick", "robot", "length"],
               [(t, r, round(length, 6)) for t, r, length in world.trail_log])
    tmp = out_dir / "summary.json.tmp"
    tmp.write_text(json.dumps(summary_dict, indent=2, sort_keys=False) + "\n")
    tmp.replace(out_dir / "summary.json")


def _write_csv(path: Path, header: list[str], rows) -> None:
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(header)
        writer.writerows(rows)


FIELD_FILE = "pheromone_field.json"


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


def comparable(summary_dict: dict) -> dict:
    """The summary without its timing fields: equal for equal seeds."""
    return {k: v for k, v in summary_dict.items() if k not in TIMING_FIELDS}
