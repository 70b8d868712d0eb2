"""The ROS 2 topics of a run: one robot's, and the swarm's (clock, tf, pheromone field).

What a Sense becomes on ROS 2, at most ``publish_hz`` times a second per robot (events every
time), and only on the topics someone subscribes (zenoh's matching status); shared by the
listener (:mod:`.publisher`) and the Twist-driven robots (:mod:`.drive`):

| topic | type |
|---|---|
| ``/robot_N/odom`` | nav_msgs/msg/Odometry |
| ``/robot_N/ir``, ``/robot_N/light`` | sensor_msgs/msg/LaserScan (8 bins used of 360) |
| ``/robot_N/events`` | std_msgs/msg/String (one JSON object an event) |
| ``/tf`` | tf2_msgs/msg/TFMessage (``map`` -> ``robot_N/base_link``) |
| ``/clock`` | rosgraph_msgs/msg/Clock (tick x tick_s) |
| ``/pheromone/attractive``, ``/pheromone/repulsive`` | nav_msgs/msg/OccupancyGrid |
"""

from __future__ import annotations

import time
from typing import Any

from antnav.base.protocol import Sense

from . import messages as m
from .config import Ros2Config
from .node import Node
from .wire import QoS

# tf2's listener subscribes /tf with depth 100; rclcpp's clock subscription keeps one.
TF_QOS = QoS(depth=100)
CLOCK_QOS = QoS(depth=1)


class RobotTopics:
    """One robot's publishers, created when the listener learns of the robot (world/info, or
    its first Sense)."""

    def __init__(self, node: Node, robot: int, body: m.Body, config: Ros2Config) -> None:
        self.robot, self.body, self.config = robot, body, config
        ns = f"/robot_{robot}"
        self.odom = node.publisher(f"{ns}/odom", m.ODOMETRY)
        self.ir = node.publisher(f"{ns}/ir", m.LASER_SCAN)
        self.light = node.publisher(f"{ns}/light", m.LASER_SCAN)
        self.events = node.publisher(f"{ns}/events", m.STRING)
        self.previous: Sense | None = None  # the Sense before the newest, for the yaw rate
        self.newest: Sense | None = None
        self.published_at = -float("inf")
        self.fresh = False

    def take(self, sense: Sense) -> None:
        """A new Sense: its events go out at once, the rest when :meth:`due`."""
        if sense.events and self.events.matched:
            for event in m.event_strings(sense):
                self.events.publish(event)
        self.previous, self.newest, self.fresh = self.newest, sense, True

    def due(self, now: float) -> bool:
        period = 1.0 / self.config.publish_hz if self.config.publish_hz > 0 else 0.0
        return self.fresh and now - self.published_at >= period

    def publish(self, now: float, tf: bool = True) -> Any:
        """Odometry and the two scans of the newest Sense, each only if someone subscribes
        it; its tf transform, to send (None when nobody subscribes /tf)."""
        sense, c = self.newest, self.config
        assert sense is not None, "publish() before any Sense"
        if self.odom.matched:
            self.odom.publish(m.odometry(sense, self.previous, c))
        if self.ir.matched:
            self.ir.publish(m.ir_scan(sense, self.body, c))
        if self.light.matched:
            self.light.publish(m.light_scan(sense, self.body, c))
        self.published_at, self.fresh = now, False
        return m.transform(sense, c) if tf else None


class SwarmTopics:
    """Every robot's topics on one node, and /tf and /clock, published as they fall due."""

    def __init__(self, node: Node, body: m.Body, config: Ros2Config, clock: bool = True) -> None:
        self.node, self.body, self.config = node, body, config
        self.robots: dict[int, RobotTopics] = {}
        self.tf = node.publisher("/tf", m.TF_MESSAGE, TF_QOS)
        # One /clock for the run (the listener's): two would make ROS time jitter back.
        self.clock = node.publisher("/clock", m.CLOCK, CLOCK_QOS) if clock else None
        self.tick = -1
        self.published_tick = -1
        self.clock_at = -float("inf")

    def robot(self, robot: int) -> RobotTopics:
        topics = self.robots.get(robot)
        if topics is None:
            topics = self.robots[robot] = RobotTopics(self.node, robot, self.body, self.config)
        return topics

    def take(self, sense: Sense) -> None:
        self.robot(sense.robot).take(sense)
        self.saw(sense.tick)

    def saw(self, tick: int) -> None:
        """The run reached ``tick`` (a Sense of any robot, published here or not)."""
        self.tick = max(self.tick, tick)

    def monotony(self, tick: int, robot: int, cause: str) -> None:
        events = self.robot(robot).events
        if events.matched:
            events.publish(m.monotony_string(tick, robot, cause))

    def flush(self, now: float | None = None) -> int:
        """Publish what is due; how many robots' samples went out."""
        now = time.monotonic() if now is None else now
        tf = self.tf.matched
        due = [t.publish(now, tf) for t in self.robots.values() if t.due(now)]
        if tf and due:
            self.tf.publish(m.tf(due))
        period = 1.0 / self.config.publish_hz if self.config.publish_hz > 0 else 0.0
        if self.clock is not None and self.tick != self.published_tick \
                and now - self.clock_at >= period and self.clock.matched:
            self.clock.publish(m.clock(self.tick, self.config))
            self.published_tick, self.clock_at = self.tick, now
        return len(due)
