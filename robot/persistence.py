"""A robot's rule base and counters on disk, so a robot that comes back resumes what it learnt."""

from __future__ import annotations

import json
import os
from pathlib import Path

from .brain import Brain

FORMAT = 1


class CheckpointError(ValueError):
    """A checkpoint file that cannot be used; the message names the file and the problem."""


class OtherRunCheckpoint(CheckpointError):
    """A sound checkpoint, learnt in another run than the world's: not to be resumed."""


def path_for(directory: Path, robot: int) -> Path:
    return directory / f"robot-{robot}.json"


def save(brain: Brain, path: Path, tick: int, run: str | None = None) -> None:
    """Written to a temporary file and renamed, so a crash never leaves half a checkpoint.
    ``run`` is the world's run id (world/info's ``run``), when it sent one."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps({"format": FORMAT, "robot": brain.robot, "tick": tick,
                               "run": run, "brain": brain.state()}))
    os.replace(tmp, path)


def load(brain: Brain, path: Path, run: str | None = None) -> dict:
    """Restore ``brain`` from ``path``; returns the checkpoint's header (robot, tick).

    Raises :class:`OtherRunCheckpoint`, leaving ``brain`` untouched, when both the checkpoint
    and the world name their run and the runs differ: a rule base learnt under another seed,
    scenario or start is not this run's. A world or checkpoint without a run id is taken at
    its word."""
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise CheckpointError(f"checkpoint {path}: cannot be read: {exc}") from exc
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise CheckpointError(f"checkpoint {path}: not an antnav robot checkpoint "
                              f"(format {doc.get('format') if isinstance(doc, dict) else '?'})")
    if doc.get("robot") != brain.robot:
        raise CheckpointError(f"checkpoint {path}: belongs to robot {doc.get('robot')}, "
                              f"not {brain.robot}")
    saved_run = doc.get("run")
    if run is not None and saved_run is not None and saved_run != run:
        raise OtherRunCheckpoint(f"checkpoint {path}: learnt in run {saved_run}, "
                                 f"not in this world's run {run}")
    try:
        brain.load_state(doc["brain"])
    except (KeyError, TypeError, ValueError) as exc:
        raise CheckpointError(f"checkpoint {path}: bad brain state: {exc}") from exc
    return {"robot": doc["robot"], "tick": doc.get("tick"), "run": saved_run}
