"""``python -m antnav.ros2.drive --robots ID[,ID...]``: robots that a ROS 2 controller drives.

A stand-in for those robots' brains that speaks our robot protocol to the world exactly as a
robot does (world/info, its Sense key, its liveliness token, an Act a tick), so the world
needs no change and a lockstep world waits for these robots as for any. Each takes its
command from ``geometry_msgs/msg/Twist`` on ``/robot_N/cmd_vel`` (``messages.twist_command``:
the mapping and the clamps); the last Twist holds; before the first one the robot does not
answer, so in lockstep the run waits (the robot stands still, and so does everything else:
the world logs whom it waits for), and in real time (``--realtime HZ``) it coasts. Its node,
``/antnav_drive``, only subscribes: the robots' sensors, tf and /clock are the listener's
(:mod:`.publisher`, which the launcher starts beside it), one publisher of each topic. It
reads no pheromone and deposits none: it has no brain.
"""

from __future__ import annotations

import argparse
import logging
import queue
import signal
import sys
import threading
import time
from dataclasses import dataclass
from typing import Any

import zenoh

from antnav.base.console import Parser, run_main, zenoh_reason
from antnav.base.protocol import Act, Keys, ProtocolError, Sense, Status, encode
from antnav.base.transport import START_TIMEOUT_S, Rejections, ask_world, exit_with_parent

from . import cdr
from . import messages as m
from .cdr import Ros2Unavailable, typestore
from .conventions import Ros2Config
from .launching import robot_ids
from .publisher import add_common, config_from, context_for, open_sessions
from .rmw import Attachment, WireError
from .rmw_node import Context

log = logging.getLogger("ros2.drive")

NODE_NAME = "antnav_drive"


@dataclass
class DrivenRobot:
    robot: int
    act_publisher: Any
    twist: Any = None          # the last Twist, held until another comes
    pending: Sense | None = None  # a Sense that came before any Twist, answered on the first
    last_act: Act | None = None
    twists: int = 0
    acts: int = 0


class TwistDrive:
    """The robots' loop: one thread owns everything; Zenoh callbacks only queue."""

    def __init__(self, world: zenoh.Session, context: Context, keys: Keys, info: dict,
                 robots: frozenset[int], config: Ros2Config) -> None:
        self.world, self.context, self.keys, self.config = world, context, keys, config
        self.body = m.Body.from_info(info)
        self.rejections = Rejections(log)
        self.node = context.node(NODE_NAME)
        self.stop_event = threading.Event()
        self.finished = False
        self._inbox: queue.SimpleQueue = queue.SimpleQueue()
        self._declared: list[Any] = []
        self.robots: dict[int, DrivenRobot] = {}
        put = self._inbox.put
        for robot in sorted(robots):
            def twist(raw: bytes, att: bytes | None, r: int = robot) -> None:
                put(("twist", r, raw, att))
            self.node.subscription(f"/robot_{robot}/cmd_vel", m.TWIST, twist)
            act = world.declare_publisher(keys.act(robot), express=True,  # BLOCK: as a robot
                                          congestion_control=zenoh.CongestionControl.BLOCK)
            self._declared.append(act)
            self.robots[robot] = DrivenRobot(robot, act)
        for robot in sorted(robots):
            def sense(s: zenoh.Sample, r: int = robot) -> None:
                put(("sense", r, s.payload.to_bytes(), None))
            self._declared.append(world.declare_subscriber(keys.sense(robot), sense))
        self._declared.append(world.declare_subscriber(
            keys.world_status, lambda s: put(("status", -1, s.payload.to_bytes(), None))))
        # Last, as a robot does: the world admits a robot when it sees its token, by when its
        # Sense subscriber must exist.
        for robot in sorted(robots):
            self._declared.append(world.liveliness().declare_token(keys.robot_alive(robot)))

    def run(self, exit_on_finish: bool = True) -> None:
        self.context.peers.start()
        try:
            while not self.stop_event.is_set():
                try:
                    item = self._inbox.get(timeout=0.05)
                except queue.Empty:
                    item = None
                if item is not None:
                    self._apply(*item)
                self.context.peers.poll()
                if self.finished and exit_on_finish:
                    log.info("run finished; the drive exits")
                    return
        finally:
            for entity in reversed(self._declared):
                entity.undeclare()
            self.context.close()

    def _apply(self, kind: str, robot: int, payload: bytes, attachment: bytes | None) -> None:
        if kind == "status":
            try:
                self.finished = Status.from_wire(payload).state == "finished"
            except ProtocolError as exc:
                self.rejections.reject("world/status", exc)
            return
        driven = self.robots[robot]
        if kind == "twist":
            try:
                if attachment is not None:
                    Attachment.decode(attachment)  # rmw_zenoh always sends one; garbage is not
                    self.context.peers.attachment(attachment, f"/robot_{robot}/cmd_vel")
                driven.twist = cdr.deserialize(payload, m.TWIST)
            except (ValueError, WireError) as exc:
                self.rejections.reject(f"/robot_{robot}/cmd_vel", exc)
                return
            driven.twists += 1
            if driven.pending is not None:
                sense, driven.pending = driven.pending, None
                self._answer(driven, sense)
            return
        try:
            sense = Sense.from_wire(payload)
        except ProtocolError as exc:
            self.rejections.reject(f"robot/{robot}/sense", exc)
            return
        if sense.robot != robot:
            self.rejections.reject(f"robot/{robot}/sense", f"a Sense for robot {sense.robot}")
            return
        if driven.last_act is not None and driven.last_act.tick == sense.tick:
            # The world sent it again (a silent robot is resent its Sense): the same answer.
            driven.act_publisher.put(encode(driven.last_act))
            return
        if driven.pending is not None and driven.pending.tick == sense.tick:
            return  # resent while we wait for the first Twist: already held
        if driven.twist is None:
            driven.pending = sense  # stand still: no command yet
            return
        self._answer(driven, sense)

    def _answer(self, driven: DrivenRobot, sense: Sense) -> None:
        turn, step = m.twist_command(driven.twist, sense.speed, self.body, self.config)
        act = Act(tick=sense.tick, robot=driven.robot, turn=turn, speed_step=step, retrace=0,
                  events=[])
        driven.act_publisher.put(encode(act))
        driven.last_act = act
        driven.acts += 1


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = Parser(prog="python -m antnav.ros2.drive", description=__doc__,
               formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--robots", type=robot_ids, required=True, metavar="ID[,ID...]",
                   help="the robots this process plays")
    p.add_argument("--run", default=None, metavar="RUN_ID",
                   help="join only the world of this run (its world/info run id)")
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
                        format="%(asctime)s ros2.drive %(levelname)s %(message)s")
    try:
        typestore()
    except Ros2Unavailable as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    try:
        world, ros = open_sessions(args)
    except zenoh.ZError as exc:
        print(f"error: cannot connect: {zenoh_reason(exc)}", file=sys.stderr)
        return 1
    keys, config = Keys(args.namespace), config_from(args)
    try:
        info = ask_world(world, keys.world_info, START_TIMEOUT_S,
                         valid=lambda i: args.run is None or i.get("run") == args.run)
        drive = TwistDrive(world, context_for(ros, config), keys, info, args.robots, config)
        for sig in (signal.SIGTERM, signal.SIGINT):
            signal.signal(sig, lambda *_: drive.stop_event.set())
        exit_with_parent(drive.stop_event.set)
        names = ", ".join(f"/robot_{r}/cmd_vel" for r in sorted(args.robots))
        print(f"ROS 2 drive: robots {sorted(args.robots)} take {names} "
              f"(domain {config.domain})", flush=True)
        started = time.monotonic()
        drive.run(exit_on_finish=args.exit_on_finish)
        log.info("drove %s for %.1f s", sorted(args.robots), time.monotonic() - started)
    except TimeoutError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    finally:
        if ros is not world:
            ros.close()
        world.close()
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main, "ros2.drive"))
