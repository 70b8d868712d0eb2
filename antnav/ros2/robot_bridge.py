"""``python -m antnav.ros2.robot_bridge``: our brain drives a ROS 2 robot.

The body bridge (:mod:`antnav.bridge`) plays the world's side for one brain over a
:class:`~antnav.bridge.driver.Driver`; :class:`RosRobot` is a driver whose body is a ROS 2
robot: it subscribes the robot's odometry, range and light topics under its namespace and
publishes ``cmd_vel``, on rmw_zenoh's wire (:mod:`.node`). Each command is one Twist, held for
one control period (``tick_s``); the bridge's next tick waits for the odometry that follows
it, so the brain decides once per robot update.

What the brain sees is configurable (:class:`SensorMap`, a JSON file of its fields): either
one LaserScan for the eight IR sensors (which entries, and whether a reading is the scan's
intensity, as antnav publishes it, or comes from the range through the world's IR model) or
one ``sensor_msgs/Range`` topic per sensor, as most small robots publish; the light sensors
likewise from one scan's intensities or one ``sensor_msgs/Illuminance`` topic per sensor; and
the command as ``geometry_msgs/Twist`` or ``TwistStamped`` (Jazzy's diff_drive_controller
takes the latter). The default is the layout antnav's own topics have (docs/ROS2.md), so one
of our worlds published with ``--ros2`` and driven with ``--ros2-drive`` is the stand-in
robot:

    python launch.py --robots 1 --ros2-drive 0 --realtime 20 --ticks 100000 --port 7447
    python -m antnav.ros2.robot_bridge --ros2-connect tcp/127.0.0.1:7447 --namespace /robot_0 \\
        --listen tcp/127.0.0.1:7450 --tick-s 0.05 --pheromone off
    python -m antnav.robot --connect tcp/127.0.0.1:7450 --id 0
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import signal
import sys
import threading
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import zenoh

from antnav.base import values
from antnav.base.console import Parser, add_log_level, run_main, zenoh_reason
from antnav.base.protocol import Keys
from antnav.base.settings import DEFAULT, ProfileError, load_profile
from antnav.base.settings.world_config import BodyConfig
from antnav.base.transport import open_session
from antnav.bridge.body import BodyBridge
from antnav.world.scenario import ScenarioError, load_scenario

from . import cdr
from . import messages as m
from .cdr import Ros2Unavailable, typestore
from .conventions import Ros2Config
from .rmw import AttachmentFormat, Distro, check_namespace
from .rmw_node import Context

log = logging.getLogger("ros2.robot_bridge")


@dataclass(frozen=True)
class SensorMap:
    """How a ROS 2 robot's topics become the paper's sensors (a JSON file of these fields)."""

    odom: str = "odom"            # nav_msgs/msg/Odometry, relative to the namespace
    ir: str = "ir"                # sensor_msgs/msg/LaserScan (unless ir_ranges is given)
    light: str = "light"          # sensor_msgs/msg/LaserScan (unless light_topics is given)
    cmd_vel: str = "cmd_vel"      # published
    cmd_vel_type: str = "Twist"   # "Twist" or "TwistStamped" (geometry_msgs)
    # the scan entries of sensors 0..7 (left, 45 left, 10 left, 10 right, 45 right, right,
    # rear pair); empty: antnav's layout, each sensor at its mount angle (docs/ROS2.md)
    ir_bins: tuple[int, ...] = ()
    light_bins: tuple[int, ...] = ()
    # "intensity": the reading is the scan's intensity (antnav's topics); "range": from the
    # range (metres from the robot's centre) through the world's IR model
    ir_from: str = "intensity"
    # instead of the scans: 8 sensor_msgs/msg/Range topics, sensors 0..7 (the range is from
    # the sensor, through the world's IR model), and 8 sensor_msgs/msg/Illuminance topics
    ir_ranges: tuple[str, ...] = ()
    light_topics: tuple[str, ...] = ()
    # readings are multiplied by these, then clamped to 0..ir_max and 0..light_max
    ir_scale: float = 1.0
    light_scale: float = 1.0

    @classmethod
    def load(cls, path: Path) -> SensorMap:
        data = json.loads(path.read_text())
        known = {f.name for f in fields(cls)}
        if not isinstance(data, dict) or set(data) - known:
            raise ValueError(f"{path}: a map with keys among {sorted(known)}")
        for key in ("ir_bins", "light_bins"):
            if key in data:
                data[key] = tuple(int(i) for i in data[key])
        for key in ("ir_ranges", "light_topics"):
            if key in data:
                data[key] = tuple(str(t) for t in data[key])
        made = cls(**data)
        if made.ir_from not in ("intensity", "range"):
            raise ValueError(f"{path}: ir_from must be 'intensity' or 'range'")
        if made.cmd_vel_type not in CMD_TYPES:
            raise ValueError(f"{path}: cmd_vel_type must be one of {sorted(CMD_TYPES)}")
        for key in ("ir_bins", "light_bins", "ir_ranges", "light_topics"):
            if getattr(made, key) and len(getattr(made, key)) != 8:
                raise ValueError(f"{path}: {key} lists the 8 sensors' entries")
        return made

    def topics(self) -> dict[str, tuple[str, str]]:
        """What to subscribe: a name for each message held -> (relative topic, type)."""
        out = {"odom": (self.odom, m.ODOMETRY)}
        if self.ir_ranges:
            out |= {f"ir{k}": (t, m.RANGE) for k, t in enumerate(self.ir_ranges)}
        else:
            out["ir"] = (self.ir, m.LASER_SCAN)
        if self.light_topics:
            out |= {f"light{k}": (t, m.ILLUMINANCE) for k, t in enumerate(self.light_topics)}
        else:
            out["light"] = (self.light, m.LASER_SCAN)
        return out


CMD_TYPES = {"Twist": m.TWIST, "TwistStamped": m.TWIST_STAMPED}


class RosRobot:
    """A :class:`~antnav.bridge.driver.Driver` over a ROS 2 robot's topics."""

    def __init__(self, context: Context, namespace: str, body: BodyConfig,
                 sensors: SensorMap = SensorMap(), config: Ros2Config = Ros2Config(),
                 update_timeout_s: float = 2.0) -> None:
        self.body, self.sensors, self.config = body, sensors, config
        self.update_timeout_s = update_timeout_s
        geometry = m.Body(radius=body.radius, mounts=tuple(body.sensor_mounts),
                          ir_max=body.ir_max, ir_range=body.ir_range,
                          ir_exponent=body.ir_exponent, light_max=body.light_max,
                          max_turn=body.max_turn, min_speed=body.min_speed,
                          max_speed=body.max_speed, speed_step=body.speed_step)
        self.ir_bins = sensors.ir_bins or tuple(geometry.scan_bins())
        self.light_bins = sensors.light_bins or tuple(geometry.scan_bins())
        self._lock = threading.Condition()
        self._latest: dict[str, Any] = {}
        self._odoms = 0
        self.rejected = 0
        ns = namespace.rstrip("/")
        self.node = context.node("antnav_brain", namespace)
        self._wanted = sensors.topics()
        for name, (topic, ros_type) in self._wanted.items():
            # Decoding here, on zenoh's thread, is short and takes no lock but ours.
            def take(raw: bytes, _att: bytes | None, n: str = name, t: str = ros_type) -> None:
                self._take(n, t, raw)
            self.node.subscription(f"{ns}/{topic}", ros_type, take)
        self.cmd_type = CMD_TYPES[sensors.cmd_vel_type]
        self.cmd = self.node.publisher(f"{ns}/{sensors.cmd_vel}", self.cmd_type)
        self._speed = body.start_speed

    def _take(self, name: str, ros_type: str, raw: bytes) -> None:
        try:
            msg = cdr.deserialize(raw, ros_type)
        except ValueError:
            self.rejected += 1
            return
        with self._lock:
            self._latest[name] = msg
            if name == "odom":
                self._odoms += 1
            self._lock.notify_all()

    def wait_ready(self, timeout_s: float) -> bool:
        """Whether odometry and every sensor topic arrived within ``timeout_s``."""
        with self._lock:
            return self._lock.wait_for(lambda: len(self._latest) == len(self._wanted),
                                       timeout=timeout_s)

    def _msg(self, name: str) -> Any:
        with self._lock:
            return self._latest[name]

    def _ir_model(self, gap_du: float) -> float:
        """The world's IR model: the reading of something ``gap_du`` from the sensor."""
        b = self.body
        if not math.isfinite(gap_du) or gap_du >= b.ir_range:
            return 0.0
        return b.ir_max * (1 - max(gap_du, 0.0) / b.ir_range) ** b.ir_exponent

    # -- the Driver -------------------------------------------------------------------------

    def proximity(self) -> list[int]:
        s, du = self.sensors, self.config.metres_per_du
        if s.ir_ranges:  # one Range a sensor, measured from the sensor; beyond max_range: none
            values = []
            for k in range(8):
                r = self._msg(f"ir{k}")
                gap = float(r.range) / du if float(r.range) < float(r.max_range) else math.inf
                values.append(self._ir_model(gap))
        else:
            scan = self._msg("ir")
            if s.ir_from == "intensity":
                values = [float(scan.intensities[b]) for b in self.ir_bins]
            else:  # the range from the centre through the world's model, from the rim
                values = [self._ir_model(float(scan.ranges[b]) / du - self.body.radius)
                          for b in self.ir_bins]
        return [_clamp(v * s.ir_scale, self.body.ir_max) for v in values]

    def light(self, target: tuple[float, float]) -> list[int]:
        # The robot's own sensors see its lamp: target unused.
        if self.sensors.light_topics:
            values = [float(self._msg(f"light{k}").illuminance) for k in range(8)]
        else:
            scan = self._msg("light")
            values = [float(scan.intensities[b]) for b in self.light_bins]
        return [_clamp(v * self.sensors.light_scale, self.body.light_max) for v in values]

    def pose(self) -> tuple[float, float, float]:
        odom, s = self._msg("odom"), self.config.metres_per_du
        p, q = odom.pose.pose.position, odom.pose.pose.orientation
        yaw = math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))
        return p.x / s, p.y / s, math.degrees(yaw) % 360.0

    def speed(self) -> float:
        odom = self._msg("odom")
        return float(odom.twist.twist.linear.x) * self.config.tick_s / self.config.metres_per_du

    def command(self, turn: float, speed_step: int) -> None:
        """One Twist for one control period, then wait for the odometry after it."""
        b = self.body
        self._speed = min(b.max_speed, max(b.min_speed, self.speed() + speed_step * b.speed_step))
        self._send(self._speed, turn)

    def retrace(self, steps: int) -> None:
        """Back up: ``steps`` periods at the current speed, backwards (a ROS 2 robot can; our
        stand-in's body cannot, docs/ROS2.md)."""
        for _ in range(steps):
            self._send(-self._speed, 0.0)

    def _twist(self, speed_du: float, turn: float) -> Any:
        """The command as the robot takes it. A TwistStamped carries the stamp and child frame
        of the robot's newest odometry: its own clock (simulated or not), so a controller's
        command timeout measures from its own last report."""
        c = self.config
        vec = "geometry_msgs/msg/Vector3"
        twist = cdr.message(m.TWIST,
                            linear=cdr.message(vec, x=speed_du * c.metres_per_du / c.tick_s,
                                               y=0.0, z=0.0),
                            angular=cdr.message(vec, x=0.0, y=0.0,
                                                z=-math.radians(turn) / c.tick_s))
        if self.cmd_type == m.TWIST:
            return twist
        with self._lock:
            odom = self._latest.get("odom")
        head = cdr.message("std_msgs/msg/Header",
                           stamp=odom.header.stamp if odom is not None else m.stamp(0, c),
                           frame_id=odom.child_frame_id if odom is not None else "base_link")
        return cdr.message(m.TWIST_STAMPED, header=head, twist=twist)

    def _send(self, speed_du: float, turn: float) -> None:
        twist = self._twist(speed_du, turn)
        with self._lock:
            seen = self._odoms
        self.cmd.publish(twist)
        with self._lock:  # the robot moved on it: its next odometry
            self._lock.wait_for(lambda: self._odoms > seen, timeout=self.update_timeout_s)

    def close(self) -> None:
        """Stop: a zero Twist (the robot holds it until told otherwise)."""
        self.cmd.publish(self._twist(0.0, 0.0))
        self.node.close()


def _clamp(value: float, top: int) -> int:
    return int(min(top, max(0, round(value)))) if math.isfinite(value) else 0


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = Parser(prog="python -m antnav.ros2.robot_bridge", description=__doc__,
               formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--ros2-connect", required=True, metavar="ENDPOINT",
                   help="the Zenoh router of the ROS 2 side (client mode)")
    p.add_argument("--namespace", required=True, help="the robot's ROS 2 namespace (/robot_0)")
    p.add_argument("--domain", type=int, default=Ros2Config.domain)
    p.add_argument("--distro", choices=[d.value for d in Distro],
                   default=Ros2Config.distro.value,
                   help="the robot's ROS 2 distribution (default %(default)s; docs/ROS2.md)")
    p.add_argument("--tick-s", type=float, default=Ros2Config.tick_s, metavar="S",
                   help="seconds a command lasts (default %(default)s)")
    p.add_argument("--attachment", choices=[f.value for f in AttachmentFormat],
                   default=Ros2Config.attachment.value,
                   help="compact (the default) or labelled (rmw_zenoh Jazzy 0.2.0-0.2.3, "
                        "Humble 0.1.0-0.1.1)")
    p.add_argument("--sensors", type=Path, default=None, metavar="FILE.json",
                   help="how the robot's topics map to the 8 IR and 8 light sensors")
    p.add_argument("--listen", default="tcp/127.0.0.1:7450",
                   help="where the brain connects (the bridge is its hub)")
    p.add_argument("--robot-id", type=int, default=0)
    p.add_argument("--scenario", default="fig4", help="where the targets are")
    p.add_argument("--ticks", type=int, default=10_000)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--pheromone", choices=("on", "off"), default="on")
    p.add_argument("--profile", default=DEFAULT, metavar="NAME|FILE")
    p.add_argument("--act-timeout", type=float, default=1.0)
    add_log_level(p, "WARNING")
    args = p.parse_args(argv)
    try:
        check_namespace(args.namespace)
        Ros2Config(domain=args.domain, tick_s=args.tick_s)
        values.seed(args.seed, "--seed")
    except ValueError as exc:
        p.error(str(exc))
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    logging.basicConfig(level=args.log_level.upper(),
                        format="%(asctime)s ros2.robot_bridge %(levelname)s %(message)s")
    try:
        typestore()
        scenario = load_scenario(args.scenario)
        profile = load_profile(args.profile)
        sensors = SensorMap.load(args.sensors) if args.sensors else SensorMap()
    except (Ros2Unavailable, ScenarioError, ProfileError, ValueError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    config = Ros2Config(domain=args.domain, tick_s=args.tick_s,
                        attachment=AttachmentFormat(args.attachment), distro=Distro(args.distro))
    try:
        ros = open_session("client", connect=[args.ros2_connect])
    except zenoh.ZError as exc:
        print(f"error: cannot connect to {args.ros2_connect}: {zenoh_reason(exc)}",
              file=sys.stderr)
        return 1
    with ros:
        context = Context(ros, config.domain, attachment=config.attachment,
                          distro=config.distro)
        context.peers.start()
        robot = RosRobot(context, args.namespace, profile.body, sensors, config)
        ready = robot.wait_ready(60.0)
        context.peers.poll()  # a peer we cannot talk to is the likeliest reason for silence
        if not ready:
            robot.close()
            print(f"error: no odometry and scans under {args.namespace} within 60 s",
                  file=sys.stderr)
            return 1
        try:
            hub = open_session("router", listen=[args.listen])
        except zenoh.ZError as exc:
            robot.close()
            print(f"error: the bridge cannot listen on {args.listen}: {zenoh_reason(exc)}",
                  file=sys.stderr)
            return 2
        with hub:
            bridge = BodyBridge(hub, robot, args.robot_id, scenario, ticks=args.ticks,
                                seed=args.seed, pheromone=args.pheromone == "on",
                                keys=Keys(), act_timeout_s=args.act_timeout,
                                config=profile.world, run_config=profile.run_config())
            for sig in (signal.SIGTERM, signal.SIGINT):
                signal.signal(sig, lambda *_: bridge.stop_requested.set())
            stats = bridge.run()  # closes the driver
    print(json.dumps(asdict(stats)))
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main, "ros2.robot_bridge"))
