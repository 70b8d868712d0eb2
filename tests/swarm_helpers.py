"""Helpers for tests that start real processes: launch, find children, always clean up."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from antnav.launcher.processes import (  # noqa: F401 (tests import them from here)
    children_of,
    cmdline,
    program_of,
    robot_id_of,
)

ROOT = Path(__file__).resolve().parents[1]


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie is not alive
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


class Launch:
    """``python launch.py ...`` as a subprocess; ``close()`` kills it and every child."""

    def __init__(self, *args: str) -> None:
        env = dict(os.environ, PYTHONPATH=str(ROOT))
        # Output goes to files, not pipes: a pipe nobody reads would block the launcher.
        self._out = tempfile.TemporaryFile("w+")
        self._err = tempfile.TemporaryFile("w+")
        self.proc = subprocess.Popen([sys.executable, str(ROOT / "launch.py"), *args], cwd=ROOT,
                                     env=env, stdin=subprocess.DEVNULL, stdout=self._out,
                                     stderr=self._err, text=True)
        self.seen_children: set[int] = set()

    def children(self) -> list[int]:
        kids = children_of(self.proc.pid)
        self.seen_children.update(kids)
        return kids

    def stderr_so_far(self) -> str:
        """What the launcher has written to stderr so far (its progress lines, messages)."""
        # pread, not seek and read: the launcher writes through the same file offset.
        fd = self._err.fileno()
        return os.pread(fd, os.fstat(fd).st_size, 0).decode(errors="replace")

    def pid_of(self, program: str, robot: int | None = None) -> int | None:
        """The pid of the child running ``program`` (``"world"``, ``"robot"`` with ``robot``
        its id, ...) as the tools see it (program_of, robot_id_of), or None."""
        for pid in self.children():
            line = cmdline(pid)
            if program_of(line) == program and (robot is None or robot_id_of(line) == robot):
                return pid
        return None

    def finish(self, timeout: float = 120.0) -> tuple[int, str]:
        """Wait for the run's end, then close it: (exit code, stderr); no child outlives it."""
        try:
            code, _, err = self.wait(timeout=timeout)
        finally:
            self.close()
        assert not [pid for pid in self.seen_children if alive(pid)], "a child outlived the run"
        return code, err

    def ticks_shown(self) -> int:
        """The last tick the launcher's progress line has shown (0 before the first)."""
        shown = re.findall(r"tick (\d+)/", self.stderr_so_far())
        return int(shown[-1]) if shown else 0

    def wait(self, timeout: float) -> tuple[int, str, str]:
        self.proc.wait(timeout=timeout)
        return self.proc.returncode, self._read(self._out), self._read(self._err)

    @staticmethod
    def _read(f) -> str:
        f.seek(0)
        return f.read()

    def close(self) -> None:
        if self.proc.poll() is None:
            self.seen_children.update(children_of(self.proc.pid))
            self.proc.kill()
            self.proc.wait()
        for pid in self.seen_children:
            if alive(pid):
                os.kill(pid, signal.SIGKILL)


def start_module(*args: str, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                 **kw) -> subprocess.Popen:
    """``python -m <module> <args>`` from the project folder, as the launcher starts it."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.Popen([sys.executable, "-m", *args], cwd=ROOT, env=env,
                            stdin=subprocess.DEVNULL, stdout=stdout, stderr=stderr, **kw)


def kill_all(procs) -> None:
    """Kill and reap whatever of ``procs`` is still running (None entries are skipped)."""
    for p in procs:
        if p is not None and p.poll() is None:
            p.kill()
        if p is not None:
            p.wait()


def ticks_done(out: Path) -> int:
    """The ticks a run's summary.json says it has done (-1 before there is one)."""
    try:
        return json.loads((out / "summary.json").read_text())["ticks"]
    except (OSError, ValueError, KeyError):
        return -1


def wait_until(predicate, timeout: float, interval: float = 0.05) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(interval)
    return False


def load_summary(out: Path) -> dict:
    return json.loads((out / "summary.json").read_text())
