"""``python -m antnav.ros2.publisher``: a run's robots, events and field as ROS 2 topics.

A client of the world that only listens, as the viewer does: it subscribes every robot's
Sense, the world's Scenes (for the brains' monotony counts) and status, polls the pheromone field,
and republishes all of it in rmw_zenoh's format (:mod:`.topics` lists the topics) under one
ROS 2 node, ``/antnav_swarm``, the one publisher of every topic of the run (robots driven by
``cmd_vel`` included). What does not change, or changes slowly, is transient local, kept for
subscribers that join later as rmw_zenoh keeps it: the pheromone grids, ``/tf_static``, the
arena's markers (``/arena``) and the world's facts (``/world_info``). The world never waits
for it: the hub drops what a slow listener cannot take (docs/RELIABILITY.md, "A listener"),
so a run's results are the same with it as without.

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
from .conventions import Ros2Config
from .rmw import AttachmentFormat, Distro
from .rmw_node import Context
from .topics import LATCHED_QOS, SwarmTopics

log = logging.getLogger("ros2")

NODE_NAME = "antnav_swarm"
FINISH_GRACE_S = 0.5  # after "finished", how long to keep taking what is still in flight
POLL_S = 0.005  # chosen: the loop's nap when nothing came; 5 ms is nothing at 20 Hz
SENSE_RING = 4096  # chosen: a second of Senses of 40 robots at 100 ticks/s


class SwarmPublisher:
    """The listener's loop: one thread takes every sample from zenoh's channels and publishes."""

    def __init__(self, world: zenoh.Session, context: Context, keys: Keys, info: dict,
                 config: Ros2Config) -> None:
        self.world, self.context, self.keys, self.config = world, context, keys, config
        self.rejections = Rejections(log)
        self.node = context.node(NODE_NAME)
        self.topics = SwarmTopics(self.node, m.Body.from_info(info), config)
        # The robots already in the world get their topics now, not on their first Sense: a
        # publisher that joins after tick 0 would otherwise show none of them while the run
        # waits (for a Twist-driven robot, say) and sends no next Sense.
        for robot in info.get("robots", []):
            if isinstance(robot, int):
                self.topics.robot(robot)
        # Latched (transient local, depth 1), as map_server's map and rviz2's Map display
        # default: a display that joins late draws the field from the publisher's cache.
        self.grids = (self.node.publisher("/pheromone/attractive", m.OCCUPANCY_GRID,
                                          LATCHED_QOS),
                      self.node.publisher("/pheromone/repulsive", m.OCCUPANCY_GRID,
                                          LATCHED_QOS))
        self.node.publisher("/arena", m.MARKER_ARRAY, LATCHED_QOS).publish(
            m.arena_markers(info, config))
        self.node.publisher("/world_info", m.STRING, LATCHED_QOS).publish(m.world_facts(info))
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
            # Robots that joined after world/info answered: a lockstep world waiting for a
            # Twist-driven robot sends the others no Sense to learn them from.
            ("alive", self.world.liveliness().declare_subscriber(
                k.robot_alive_all, RingChannel(256), history=True)),
        ]
        self.context.peers.start()
        next_field = time.monotonic()
        finished_at = None
        try:
            while not self.stop_event.is_set():
                if not self._poll(channels):
                    time.sleep(POLL_S)
                self.context.peers.poll()
                now = time.monotonic()
                self.published += self.topics.flush(now)
                # The grids are latched: their cache must hold the newest field whether or
                # not anyone listens now (one store query a second).
                if self.pheromone and now >= next_field:
                    self._field()
                    next_field = now + 1.0 / self.config.field_hz
                if self.finished and finished_at is None:
                    finished_at = now
                    if self.pheromone:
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
                if kind == "alive":
                    self._alive(sample)
                else:
                    self._apply(kind, sample.payload.to_bytes())
        return n

    def _alive(self, sample: zenoh.Sample) -> None:
        robot = str(sample.key_expr).rsplit("/", 1)[-1]
        if sample.kind == zenoh.SampleKind.PUT and robot.isdigit():
            self.topics.robot(int(robot))

    def _apply(self, kind: str, payload: bytes) -> None:
        try:
            if kind == "sense":
                self.topics.take(Sense.from_wire(payload))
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
            if not isinstance(robot, int):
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
                tick = max(self.topics.tick, 0)
                self.topics.clock_to(tick)  # no stamp ahead of /clock
                for grid, publisher in zip(m.occupancy_grids(field, tick, self.config),
                                           self.grids):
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
    p.add_argument("--distro", choices=[d.value for d in Distro],
                   default=Ros2Config.distro.value,
                   help="the ROS 2 distribution of the other side: its rmw_zenoh's keys and "
                        "tokens (default %(default)s; docs/ROS2.md)")
    p.add_argument("--attachment", choices=[f.value for f in AttachmentFormat],
                   default=Ros2Config.attachment.value,
                   help="rmw_zenoh's attachment: compact (default) for Jazzy 0.2.4 and later, "
                        "Humble 0.1.2 and later, Kilted, Rolling; labelled for Jazzy "
                        "0.2.0-0.2.3 and Humble 0.1.0-0.1.1 (docs/ROS2.md)")
    p.add_argument("--namespace", default="", help="the run's namespace, if any")
    p.add_argument("--exit-on-finish", action="store_true",
                   help="exit once the run has finished (the launcher's do)")
    add_log_level(p, "WARNING")


def config_from(args: argparse.Namespace) -> Ros2Config:
    return Ros2Config(domain=args.domain, tick_s=args.tick_s, publish_hz=args.publish_hz,
                      attachment=AttachmentFormat(args.attachment), distro=Distro(args.distro))


def context_for(session: zenoh.Session, config: Ros2Config) -> Context:
    return Context(session, config.domain, attachment=config.attachment, distro=config.distro)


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
        publisher = SwarmPublisher(world, context_for(ros, config), keys, info, config)
        for sig in (signal.SIGTERM, signal.SIGINT):
            signal.signal(sig, lambda *_: publisher.stop_event.set())
        exit_with_parent(publisher.stop_event.set)
        print(f"ROS 2 publisher: node /{NODE_NAME} on domain {config.domain} "
              f"({config.distro.value})", flush=True)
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
