"""A distributed run started as its own process, as a user would (``antnav run``)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import IO

from antnav.launcher.processes import children_of, cmdline, robot_id_of


def launch(args: list[str], stderr: IO | int | None = subprocess.DEVNULL) -> subprocess.Popen:
    """``antnav run ARGS`` (= ``python launch.py ARGS``) in a new process."""
    return subprocess.Popen([sys.executable, "-m", "antnav.cli", "run", *args],
                            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=stderr,
                            text=True)


def ticks_done(out: Path) -> int:
    """The ticks a run writing into ``out`` has checkpointed (its summary.json), 0 before."""
    try:
        return json.loads((out / "summary.json").read_text())["ticks"]
    except (OSError, ValueError, KeyError):
        return 0


def robot_pid(launcher: int, robot: int) -> int:
    """The process id of robot ``robot`` among the launcher's children."""
    for pid in children_of(launcher):
        if robot_id_of(cmdline(pid)) == robot:
            return pid
    raise RuntimeError(f"no process for robot {robot}")
