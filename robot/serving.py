"""``antnav.serve``: a controller of your own as its own robot process over Zenoh."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # importing antnav.robot loads neither numpy nor zenoh
    from .controller import ControllerFactory


def serve(controller: ControllerFactory, robot: int | None = None,
          connect: str | Sequence[str] = "tcp/127.0.0.1:7447", *,
          namespace: str | None = None, credentials: str | Path | None = None,
          run: str | None = None, start_timeout: float | None = None,
          give_up_after: float | None = None, log_level: str = "WARNING") -> int:
    """Run this process as one robot driven by ``controller`` (a controller class or
    factory, ``factory(robot, seed, body)``: :mod:`antnav.robot.controller`), joined to the
    world at ``connect`` exactly as ``python -m antnav.robot`` joins it (the same options:
    ``robot`` is its ``--id``, default a free one the world hands out; ``namespace``,
    ``credentials``, ``run``, ``start_timeout``, ``give_up_after``, ``log_level``). Returns
    when the run finishes (or the robot is stopped: Ctrl-C, SIGTERM) with the process's exit
    code: 0, or non-zero after one ``error:`` line on stderr (as ``python -m antnav.robot``).
    A controller's error (a refused command: :class:`~antnav.robot.controller.Controlled`)
    is raised here, after the robot has left the run (it sends Leave, so the world frees its
    seat and goes on without it rather than waiting, as it would for a crashed robot). The
    robot keeps no checkpoint: one that comes back starts its controller afresh."""
    from .__main__ import main

    if not callable(controller):
        raise TypeError(f"controller must be a controller class or factory, got "
                        f"{controller!r} ({type(controller).__name__})")
    argv: list[str] = []
    for endpoint in [connect] if isinstance(connect, str) else list(connect):
        argv += ["--connect", str(endpoint)]
    if robot is not None:
        if isinstance(robot, bool) or not isinstance(robot, int):
            raise TypeError(f"robot must be an integer id, got {robot!r} "
                            f"({type(robot).__name__})")
        argv += ["--id", str(robot)]
    for flag, value in (("--namespace", namespace), ("--credentials", credentials),
                        ("--run", run), ("--start-timeout", start_timeout),
                        ("--give-up-after", give_up_after)):
        if value is not None:
            argv += [flag, str(value)]
    argv += ["--no-checkpoint", "--log-level", log_level]
    return main(argv, controller=controller)
