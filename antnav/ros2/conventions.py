"""The ROS 2 side's numbers: units, rates, frames. None of them touches a run's results."""

from __future__ import annotations

from dataclasses import dataclass

from .rmw import AttachmentFormat, Distro


@dataclass(frozen=True)
class Ros2Config:
    # ROS_DOMAIN_ID's default; the first chunk of every key and token.
    domain: int = 0
    # docs/PROTOCOL.md, "Units": 1 d.u. = 1 mm, so positions and lengths in metres are
    # d.u. / 1000 (REP-103: metres, radians, x forward, z up, yaw counter-clockwise).
    metres_per_du: float = 0.001
    # chosen: the simulated duration of one lockstep tick, for /clock and velocities. 0.1 s
    # makes the body's 0.5..4 d.u. a tick 5..40 mm/s and its 15 degree turn 2.6 rad/s, a
    # Khepera's range. With --realtime HZ a tick lasts 1/HZ seconds instead (the launcher
    # passes it).
    tick_s: float = 0.1
    # chosen: at most this many publications a second of each robot's odom, ir, light and
    # tf (0: every Sense). 20 Hz is smooth in rviz2 and `ros2 topic echo`, and bounds the
    # cost whatever the lockstep speed (bench/bench_ros2.py); events are never skipped.
    publish_hz: float = 20.0
    # chosen: pheromone field polls a second (one poll costs the store about a millisecond,
    # docs/VIEWER.md); the field changes slowly at ROS tools' scale.
    field_hz: float = 1.0
    # chosen: the fixed frame of poses, grids and tf (rviz2's default fixed frame).
    frame: str = "map"
    # the ROS 2 side's distribution: the type hash form of keys and tokens (docs/ROS2.md).
    distro: Distro = Distro.JAZZY
    # the attachment rmw_zenoh expects: COMPACT for all but its oldest releases (docs/ROS2.md).
    attachment: AttachmentFormat = AttachmentFormat.COMPACT
    # chosen: explicit timeout of every query (docs/ZENOH.md: every wait has a timeout).
    query_timeout_s: float = 2.0

    def __post_init__(self) -> None:
        if not 0 <= self.domain <= 232:  # rmw's limit for DDS; rmw_zenoh takes any size_t
            raise ValueError(f"ROS 2 domain {self.domain}: must lie in 0..232")
        if self.tick_s <= 0 or self.publish_hz < 0 or self.field_hz <= 0:
            raise ValueError("tick_s and field_hz must be > 0, publish_hz >= 0")
