"""A robot's rule base and counters on disk, so a robot that comes back resumes what it learnt."""

from __future__ import annotations

import json
import os
from pathlib import Path

from .brain import Brain

FORMAT = 1


class CheckpointError(ValueError):
    """A checkpoint file that cannot be used; the message names the file and the problem."""


def path_for(directory: Path, robot: int) -> Path:
    return directory / f"robot-{robot}.json"


def save(brain: Brain, path: Path, tick: int) -> None:
    """Written to a temporary file and renamed, so a crash never leaves half a checkpoint."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps({"format": FORMAT, "robot": brain.robot, "tick": tick,
                               "brain": brain.state()}))
    os.replace(tmp, path)


def load(brain: Brain, path: Path) -> dict:
    """Restore ``brain`` from ``path``; returns the checkpoint's header (robot, tick)."""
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
    try:
        brain.load_state(doc["brain"])
    except (KeyError, TypeError, ValueError) as exc:
        raise CheckpointError(f"checkpoint {path}: bad brain state: {exc}") from exc
    return {"robot": doc["robot"], "tick": doc.get("tick")}
