"""``python -m antnav.ros2.publisher``: a run's robots, events and field as ROS 2 topics.

A client of the world that only listens, as the viewer does: it subscribes every robot's
Sense, the world's Scenes (for the brains' monotony counts) and status, polls the pheromone field,
and republishes all of it in rmw_zenoh's format (:mod:`.topics` lists the topics) under one
ROS 2 node, ``/antnav_swarm``. The world never waits for it: the hub drops what a slow
listener cannot take (docs/RELIABILITY.md, "A listener"), so a run's results are the same
with it as without.

    python -m antnav.ros2.publisher --connect tcp/127.0.0.1:7447 [--domain 0]
        [--ros2-connect tcp/ROS_HOST:7447]    # an rmw_zenohd router, if not the world's hub
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import threading
import time

import zenoh
from zenoh.handlers import RingChannel

from antnav.base.console import Parser, add_log_level, run_main, zenoh_reason
from antnav.base.protocol import Keys, ProtocolError, Scene, Sense, Status, decode_map
from antnav.base.transport import (
    START_TIMEOUT_S,
    Rejections,
    exit_with_parent,
    fetch_world_info,
    open_session,
    use_one_zenoh_thread,
)

from . import messages as m
from .cdr import Ros2Unavailable, typestore
from .config import Ros2Config
from .launching import robot_ids
from .node import Context
from .topics import SwarmTopics
from .wire import AttachmentFormat

log = logging.getLogger("ros2")

NODE_NAME = "antnav_swarm"
FINISH_GRACE_S = 0.5  # after "finished", how long to keep taking what is still in flight
POLL_S = 0.005  # chosen: the loop's nap when nothing came; 5 ms is nothing at 20 Hz
SENSE_RING = 4096  # chosen: a second of Senses of 40 robots at 100 ticks/s


class SwarmPublisher:
    """The listener's loop: one thread takes every sample from zenoh's channels and publishes."""

    def __init__(self, world: zenoh.Session, context: Context, keys: Keys, info: dict,
                 config: Ros2Config, skip: frozenset[int] = frozenset()) -> None:
        self.world, self.context, self.keys, self.config = world, context, keys, config
        self.skip = skip  # robots another process publishes (the Twist-driven ones)
        self.rejections = Rejections(log)
        self.node = context.node(NODE_NAME)
        self.topics = SwarmTopics(self.node, m.Body.from_info(info), config)
        # The robots already in the world get their topics now, not on their first Sense: a
        # publisher that joins after tick 0 would otherwise show none of them while the run
        # waits (for a Twist-driven robot, say) and sends no next Sense.
        for robot in info.get("robots", []):
            if isinstance(robot, int) and robot not in skip:
                self.topics.robot(robot)
        self.grids = (self.node.publisher("/pheromone/attractive", m.OCCUPANCY_GRID),
                      self.node.publisher("/pheromone/repulsive", m.OCCUPANCY_GRID))
        self.pheromone = bool(info.get("pheromone", True))
        self.stop_event = threading.Event()
        self.finished = False
        self.published = 0
        self._monotony_seen: dict[int, tuple[int, int]] = {}

    def run(self, exit_on_finish: bool = False) -> None:
        k = self.keys
        # Zenoh's own ring channels rather than Python callbacks: no Python runs on zenoh's
        # threads, and a listener that falls behind loses the oldest samples, never holds
        # anyone (the hub drops for it too).
        channels = [
            ("sense", self.world.declare_subscriber(k.sense("*"), RingChannel(SENSE_RING))),
            # Monotony is the brain's: its Acts say it, and Scenes count it. Subscribing every
            # Act put this listener's link on the path of each Act to the world (measured:
            # about -15 % ticks/s at 5 robots); a Scene comes every 10 ticks.
            ("scene", self.world.declare_subscriber(k.world_scene, RingChannel(16))),
            ("status", self.world.declare_subscriber(k.world_status, RingChannel(16))),
        ]
        next_field = time.monotonic()
        finished_at = None
        try:
            while not self.stop_event.is_set():
                if not self._poll(channels):
                    time.sleep(POLL_S)
                now = time.monotonic()
                self.published += self.topics.flush(now)
                if self.pheromone and now >= next_field and any(g.matched for g in self.grids):
                    self._field()
                    next_field = now + 1.0 / self.config.field_hz
                if self.finished and finished_at is None:
                    finished_at = now
                    if any(g.matched for g in self.grids):
                        self._field()  # the final field
                if finished_at is not None and exit_on_finish \
                        and now - finished_at >= FINISH_GRACE_S:
                    self._poll(channels)
                    self.topics.flush(float("inf"))
                    log.info("run finished; ROS 2 publisher exits")
                    return
        finally:
            for _, subscriber in channels:
                subscriber.undeclare()
            self.context.close()

    def _poll(self, channels) -> int:
        """Apply what the channels hold; how many samples that was."""
        n = 0
        for kind, subscriber in channels:
            while (sample := subscriber.try_recv()) is not None:
                n += 1
                self._apply(kind, sample.payload.to_bytes())
        return n

    def _apply(self, kind: str, payload: bytes) -> None:
        try:
            if kind == "sense":
                sense = Sense.from_wire(payload)
                if sense.robot in self.skip:
                    self.topics.saw(sense.tick)  # /clock is ours even when no robot is
                else:
                    self.topics.take(sense)
            elif kind == "scene":
                self._monotony(Scene.from_wire(payload))
            elif Status.from_wire(payload).state == "finished":
                self.finished = True
        except (ProtocolError, ValueError, TypeError) as exc:  # a Scene's rows are free maps
            self.rejections.reject(kind, exc)

    def _monotony(self, scene: Scene) -> None:
        """A monotony event for each one a robot's counters gained since the last Scene, at
        the Scene's tick (so within 10 ticks of the Act that reported it)."""
        for row in scene.per_robot:
            robot = row.get("robot")
            if not isinstance(robot, int) or robot in self.skip:
                continue
            counts = (int(row.get("monotony_timeout", 0)), int(row.get("monotony_circling", 0)))
            before = self._monotony_seen.get(robot, (0, 0))
            self._monotony_seen[robot] = counts
            for cause, now, then in zip(("timeout", "circling"), counts, before):
                for _ in range(max(0, now - then)):
                    self.topics.monotony(scene.tick, robot, cause)

    def _field(self) -> None:
        try:
            for reply in self.world.get(self.keys.pheromone_field,
                                        timeout=self.config.query_timeout_s):
                if reply.ok is None:
                    continue
                field = decode_map(reply.ok.payload.to_bytes())
                for grid, publisher in zip(m.occupancy_grids(field, max(self.topics.tick, 0),
                                                             self.config), self.grids):
                    publisher.publish(grid)
                return
        except (zenoh.ZError, ProtocolError, KeyError, ValueError, TypeError) as exc:
            self.rejections.reject("pheromone/field", exc)


def add_common(p: argparse.ArgumentParser) -> None:
    """The flags the publisher and the drive share."""
    p.add_argument("--connect", default="tcp/127.0.0.1:7447", metavar="ENDPOINT",
                   help="the world's hub (default %(default)s)")
    p.add_argument("--ros2-connect", default=None, metavar="ENDPOINT",
                   help="a Zenoh router of the ROS 2 side (rmw_zenohd) to publish on, in "
                        "client mode; default: the world's hub itself (docs/ROS2.md)")
    p.add_argument("--domain", type=int, default=Ros2Config.domain,
                   help="ROS_DOMAIN_ID of the ROS 2 side (default %(default)s)")
    p.add_argument("--tick-s", type=float, default=Ros2Config.tick_s, metavar="S",
                   help="simulated seconds a tick lasts, for /clock and velocities "
                        "(default %(default)s; launch.py --realtime HZ passes 1/HZ)")
    p.add_argument("--publish-hz", type=float, default=Ros2Config.publish_hz, metavar="HZ",
                   help="at most this many samples a second of each robot's topics "
                        "(default %(default)s; 0: every tick)")
    p.add_argument("--attachment", choices=[f.value for f in AttachmentFormat],
                   default=Ros2Config.attachment.value,
                   help="rmw_zenoh's attachment: compact for Jazzy 0.2.4 and later, labelled "
                        "for 0.2.0-0.2.3 (default %(default)s; docs/ROS2.md)")
    p.add_argument("--namespace", default="", help="the run's namespace, if any")
    p.add_argument("--exit-on-finish", action="store_true",
                   help="exit once the run has finished (the launcher's do)")
    add_log_level(p, "WARNING")


def config_from(args: argparse.Namespace) -> Ros2Config:
    return Ros2Config(domain=args.domain, tick_s=args.tick_s, publish_hz=args.publish_hz,
                      attachment=AttachmentFormat(args.attachment))


def open_sessions(args: argparse.Namespace) -> tuple[zenoh.Session, zenoh.Session]:
    """The world's session and the ROS 2 side's (the same one without --ros2-connect)."""
    world = open_session("client", connect=[args.connect])
    if not args.ros2_connect:
        return world, world
    try:
        return world, open_session("client", connect=[args.ros2_connect])
    except zenoh.ZError:
        world.close()
        raise


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = Parser(prog="python -m antnav.ros2.publisher", description=__doc__,
               formatter_class=argparse.RawDescriptionHelpFormatter)
    add_common(p)
    p.add_argument("--skip", type=robot_ids, default=frozenset(), metavar="ID[,ID...]",
                   help="robots not to publish (those python -m antnav.ros2.drive plays)")
    args = p.parse_args(argv)
    try:
        config_from(args)
    except ValueError as exc:
        p.error(str(exc))
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    logging.basicConfig(level=args.log_level.upper(),
                        format="%(asctime)s ros2 %(levelname)s %(message)s")
    try:
        typestore()
    except Ros2Unavailable as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    use_one_zenoh_thread()  # a client: a few samples a tick (antnav.base.transport)
    try:
        world, ros = open_sessions(args)
    except zenoh.ZError as exc:
        print(f"error: cannot connect: {zenoh_reason(exc)}", file=sys.stderr)
        return 1
    keys, config = Keys(args.namespace), config_from(args)
    try:
        info = fetch_world_info(world, keys, START_TIMEOUT_S)
        publisher = SwarmPublisher(world, Context(ros, config.domain,
                                                  attachment=config.attachment),
                                   keys, info, config, skip=args.skip)
        for sig in (signal.SIGTERM, signal.SIGINT):
            signal.signal(sig, lambda *_: publisher.stop_event.set())
        exit_with_parent(publisher.stop_event.set)
        print(f"ROS 2 publisher: node /{NODE_NAME} on domain {config.domain}", flush=True)
        publisher.run(exit_on_finish=args.exit_on_finish)
        # What it cost, for bench/bench_ros2.py and the curious (to its log under launch.py).
        print(f"ROS 2 publisher: {publisher.published} robot samples, last tick "
              f"{publisher.topics.tick}, CPU {time.process_time():.2f} s", flush=True)
    except TimeoutError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    finally:
        if ros is not world:
            ros.close()
        world.close()
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main, "ros2"))
