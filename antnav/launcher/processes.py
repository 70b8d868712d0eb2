"""Starting and stopping the swarm's OS processes (spawned, never forked: docs/ZENOH.md)."""

from __future__ import annotations

import logging
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from antnav.base.transport import PARENT_ENV

log = logging.getLogger(__name__)

ROOT = Path(__file__).resolve().parents[2]  # the folder that holds the package antnav/


def program_of(argv: list[str]) -> str | None:
    """Which of antnav's programs a command line runs (``"robot"`` for ``python -m
    antnav.robot --id 3 ...``, as :meth:`Processes.start` starts it), or None: the one
    matcher tools that look for a run's processes use (bench/, tools/chaos.py)."""
    for flag, module in zip(argv, argv[1:]):
        if flag == "-m":
            return module.removeprefix("antnav.") if module.startswith("antnav.") else None
    return None


def robot_id_of(argv: list[str]) -> int | None:
    """The ``--id`` of a robot's command line, or None (not a robot, or no id given)."""
    if program_of(argv) != "robot" or "--id" not in argv[:-1]:
        return None
    return int(argv[argv.index("--id") + 1])


@dataclass
class Child:
    name: str
    process: subprocess.Popen
    module: str = ""
    args: tuple[str, ...] = ()
    restarts: int = 0

    @property
    def alive(self) -> bool:
        return self.process.poll() is None


@dataclass
class Processes:
    """The children of one run; each in its own session, so a terminal's Ctrl-C reaches only
    the launcher, which then stops them in order (world first, so it can write results)."""

    log_dir: Path | None = None
    children: list[Child] = field(default_factory=list)

    def start(self, name: str, module: str, *args: str) -> Child:
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
        env.setdefault("PYTHONUNBUFFERED", "1")
        env[PARENT_ENV] = str(os.getpid())  # children stop if the launcher dies
        stderr = None
        if self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
            stderr = open(self.log_dir / f"{name}.log", "ab")
        proc = subprocess.Popen([sys.executable, "-m", module, *args], cwd=ROOT, env=env,
                                stdin=subprocess.DEVNULL, stdout=stderr, stderr=stderr,
                                start_new_session=True)
        if stderr is not None:
            stderr.close()  # the child holds its own descriptor
        child = Child(name, proc, module, args)
        self.children.append(child)
        log.debug("started %s (pid %d)", name, proc.pid)
        return child

    def restart(self, child: Child, *extra: str) -> Child:
        """Start ``child``'s command again (with ``extra`` flags); the new child counts
        one restart more. The dead one's log is appended to, not replaced."""
        args = child.args + tuple(flag for flag in extra if flag not in child.args)
        new = self.start(child.name, child.module, *args)
        new.restarts = child.restarts + 1
        return new

    def log_of(self, child: Child) -> Path | None:
        """The file ``child`` writes its output to (None without a log folder)."""
        return None if self.log_dir is None else self.log_dir / f"{child.name}.log"

    def last_error(self, child: Child) -> str:
        """The last ``error:`` line ``child`` wrote to its log (every antnav process ends a
        failure with one), and where the log is; or only where it is."""
        path = self.log_of(child)
        try:
            lines = path.read_text(errors="replace").splitlines() if path else []
        except OSError:
            lines = []
        for line in reversed(lines):
            if line.startswith("error: "):
                return f"{line[len('error: '):]} ({path})"
        return f"see {path}"

    def running(self) -> list[Child]:
        return [c for c in self.children if c.alive]

    def wait(self, child: Child, timeout: float) -> int | None:
        try:
            return child.process.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            return None

    def terminate_all(self) -> None:
        """SIGTERM everything still running, without waiting for it."""
        for child in self.running():
            child.process.send_signal(signal.SIGTERM)

    def stop_all(self, grace_s: float = 5.0) -> None:
        """SIGTERM everything still running, then SIGKILL whatever ignores it."""
        self.terminate_all()
        deadline = time.monotonic() + grace_s
        for child in self.children:
            remaining = max(0.0, deadline - time.monotonic())
            if self.wait(child, remaining) is None:
                log.warning("%s did not stop; killing it", child.name)
                child.process.kill()
                child.process.wait()


def children_of(pid: int) -> list[int]:
    """Direct children of ``pid``, read from /proc (no third-party dependency)."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        # The command name may hold spaces; the parent pid is the 2nd field after ')'.
        ppid = int(stat.rsplit(")", 1)[1].split()[1])
        if ppid == pid:
            found.append(int(entry.name))
    return found


def cmdline(pid: int) -> list[str]:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().decode().split("\0")
    except OSError:
        return []
