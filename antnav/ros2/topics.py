"""The ROS 2 topics of a run: one robot's, and the swarm's (clock, tf, static facts).

What a Sense becomes on ROS 2, at most ``publish_hz`` times a second per robot (events every
time), and only on the topics someone subscribes (zenoh's matching status); the listener
(:mod:`.publisher`) is the one publisher of all of them:

| topic | type |
|---|---|
| ``/robot_N/odom`` | nav_msgs/msg/Odometry (in ``robot_N/odom``) |
| ``/robot_N/ir``, ``/robot_N/light`` | sensor_msgs/msg/LaserScan (8 bins used of 360) |
| ``/robot_N/events`` | std_msgs/msg/String (one JSON object an event) |
| ``/tf`` | tf2_msgs/msg/TFMessage (``robot_N/odom`` -> ``robot_N/base_link``) |
| ``/tf_static`` | tf2_msgs/msg/TFMessage (``map`` -> ``robot_N/odom``, transient local) |
| ``/clock`` | rosgraph_msgs/msg/Clock (tick x tick_s) |

Every stamp goes out at or before the ``/clock`` it belongs to: /clock is brought up to a
sample's tick before the sample is sent. A world resumed from its checkpoint plays ticks it
had played: /clock follows it back (ROS time jumps backwards, which tf buffers and rviz2
take as a reset).
"""

from __future__ import annotations

import logging
import time
from typing import Any

from antnav.base.protocol import Sense

from . import messages as m
from .conventions import Ros2Config
from .rmw import TRANSIENT_LOCAL, QoS
from .rmw_node import Node

log = logging.getLogger(__name__)

# tf2's listener subscribes /tf with depth 100; rclcpp's clock subscription keeps one; tf2's
# static broadcaster and listener use transient local, depth 1 (the newest message holds
# every static transform).
TF_QOS = QoS(depth=100)
CLOCK_QOS = QoS(depth=1)
LATCHED_QOS = QoS(durability=TRANSIENT_LOCAL, depth=1)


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
        self.previous: Sense | None = None  # the Sense before the newest, for the velocity
        self.newest: Sense | None = None
        self.published_at = -float("inf")
        self.fresh = False

    def take(self, sense: Sense) -> None:
        """A new Sense: its events go out at once, the rest when :meth:`due`."""
        if sense.events and self.events.matched:
            for event in m.event_strings(sense):
                self.events.publish(event)
        self.previous, self.newest, self.fresh = self.newest, sense, True

    def forget(self) -> None:
        """The world went back in time: nothing held is current any more."""
        self.previous = self.newest = None
        self.fresh = False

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
    """Every robot's topics on one node, /tf, /tf_static and /clock, published as they fall
    due."""

    def __init__(self, node: Node, body: m.Body, config: Ros2Config) -> None:
        self.node, self.body, self.config = node, body, config
        self.robots: dict[int, RobotTopics] = {}
        self.tf = node.publisher("/tf", m.TF_MESSAGE, TF_QOS)
        self.tf_static = node.publisher("/tf_static", m.TF_MESSAGE, LATCHED_QOS)
        self.clock = node.publisher("/clock", m.CLOCK, CLOCK_QOS)
        self.tick = -1
        self.published_tick = -1
        self.clock_at = -float("inf")

    def robot(self, robot: int) -> RobotTopics:
        topics = self.robots.get(robot)
        if topics is None:
            topics = self.robots[robot] = RobotTopics(self.node, robot, self.body, self.config)
            # One message holds every robot's static transform (a latched depth of 1).
            self.tf_static.publish(m.tf([m.static_transform(r, self.config)
                                         for r in sorted(self.robots)]))
        return topics

    def take(self, sense: Sense) -> None:
        topics = self.robot(sense.robot)
        if topics.newest is not None and sense.tick < topics.newest.tick:
            self.rewind(sense.tick)  # a robot's Senses only go back when its world did
        topics.take(sense)
        self.tick = max(self.tick, sense.tick)

    def rewind(self, tick: int) -> None:
        """The world resumed at ``tick``, before ticks already published: follow it."""
        log.info("the world went back from tick %d to %d (resumed): /clock follows",
                 self.tick, tick)
        self.tick, self.published_tick = tick, -1
        for topics in self.robots.values():
            topics.forget()

    def monotony(self, tick: int, robot: int, cause: str) -> None:
        events = self.robot(robot).events
        if events.matched:
            events.publish(m.monotony_string(tick, robot, cause))

    def clock_to(self, tick: int) -> None:
        """Make sure /clock has said at least ``tick`` (with the newest tick seen) before a
        sample stamped ``tick`` goes out."""
        if tick > self.published_tick and self.clock.matched:
            self._publish_clock(time.monotonic())

    def _publish_clock(self, now: float) -> None:
        self.clock.publish(m.clock(self.tick, self.config))
        self.published_tick, self.clock_at = self.tick, now

    def flush(self, now: float | None = None) -> int:
        """Publish what is due; how many robots' samples went out."""
        now = time.monotonic() if now is None else now
        due = [t for t in self.robots.values() if t.due(now)]
        if due:
            # a due robot is fresh, so it holds a newest Sense (take sets both, forget clears)
            self.clock_to(max(t.newest.tick for t in due if t.newest is not None))
        tf = self.tf.matched
        transforms = [t.publish(now, tf) for t in due]
        if tf and transforms:
            self.tf.publish(m.tf(transforms))
        period = 1.0 / self.config.publish_hz if self.config.publish_hz > 0 else 0.0
        if self.tick != self.published_tick and now - self.clock_at >= period \
                and self.clock.matched:
            self._publish_clock(now)
        return len(due)
