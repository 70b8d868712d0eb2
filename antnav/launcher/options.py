"""What a distributed run needs besides its plan: how the world ticks and checkpoints, how
it is exposed, what watches it. ``launch.py``'s flags fill it (their defaults are these);
``antnav.run(distributed=True)`` makes one directly, with no command line."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from .exposure import DEFAULT_SPARE_IDS


@dataclass(frozen=True)
class LaunchOptions:
    checkpoint_every: int = 1000       # ticks between the world's checkpoints (0: never)
    realtime: float | None = None      # wall-clock ticks per second (None: lockstep)
    presence_grace: float | None = None  # seconds a vanished robot may take to come back
    tick_deadline: float | None = None   # lockstep: seconds before a silent robot coasts
    give_up_after: float | None = None   # lockstep: seconds a tick may wait before the run ends
    port: int = 0                      # loopback port of the world (0: a free one)
    log_level: str = "WARNING"         # the processes' log level
    # exposure (docs/SECURITY.md)
    listen: str | None = None
    secure: bool = False
    spare_ids: int = DEFAULT_SPARE_IDS
    insecure: bool = False
    tls_cert: Path | None = None
    tls_key: Path | None = None
    tls_ca: Path | None = None
    # watching (docs/VIEWER.md)
    view: int | None = None
    record: Path | None = None
    # ROS 2 through rmw_zenoh (docs/ROS2.md)
    ros2: bool = False
    ros2_domain: int | None = None
    ros2_drive: frozenset[int] = frozenset()
    ros2_attachment: str | None = None
    ros2_distro: str | None = None
    ros2_connect: str | None = None


__all__ = ["LaunchOptions"]
