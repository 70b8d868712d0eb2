"""Our protocol's messages as ROS 2 messages, and a Twist as an Act: pure conversions.

Units and frames (REP-103): metres (``Ros2Config.metres_per_du`` per d.u.), radians, seconds
of simulated time (``tick * tick_s``); the arena's frame ``map`` has x to the right and y up
as ours, so a pose maps one to one; a heading (degrees counter-clockwise from +x) is the
yaw. Our turn is + clockwise, ROS's angular.z + counter-clockwise: the signs are opposite.

Frames (REP-105): each robot has ``robot_N/odom``, fixed in ``map`` (a static identity
transform: the world's poses are ground truth, so odometry never drifts from the map), and
``robot_N/base_link``, moving in its odom frame; Odometry and tf give that second transform.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from antnav.base.protocol import Sense

from .cdr import message
from .conventions import Ros2Config

ODOMETRY = "nav_msgs/msg/Odometry"
LASER_SCAN = "sensor_msgs/msg/LaserScan"
STRING = "std_msgs/msg/String"
CLOCK = "rosgraph_msgs/msg/Clock"
OCCUPANCY_GRID = "nav_msgs/msg/OccupancyGrid"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
TWIST = "geometry_msgs/msg/Twist"
TWIST_STAMPED = "geometry_msgs/msg/TwistStamped"
RANGE = "sensor_msgs/msg/Range"
ILLUMINANCE = "sensor_msgs/msg/Illuminance"
MARKER_ARRAY = "visualization_msgs/msg/MarkerArray"

SCAN_BINS = 360  # one bin a degree: every sensor's mount angle gets a bin of its own


@dataclass(frozen=True)
class Body:
    """What the conversions need of the body, from WorldInfo's ``config.body``."""

    radius: float
    mounts: tuple[float, ...]  # where each sensor sits on the rim, degrees + to the left
    ir_max: int
    ir_range: float
    ir_exponent: float
    light_max: int
    max_turn: float
    min_speed: float
    max_speed: float
    speed_step: float

    @classmethod
    def from_info(cls, info: dict) -> Body:
        b = info["config"]["body"]
        return cls(radius=float(b["radius"]), mounts=tuple(map(float, b["sensor_mounts"])),
                   ir_max=int(b["ir_max"]), ir_range=float(b["ir_range"]),
                   ir_exponent=float(b["ir_exponent"]), light_max=int(b["light_max"]),
                   max_turn=float(b["max_turn"]), min_speed=float(b["min_speed"]),
                   max_speed=float(b["max_speed"]), speed_step=float(b["speed_step"]))

    def scan_bins(self) -> list[int]:
        """The LaserScan index of each sensor: its mount angle rounded to a degree, from
        -180 (index 0). Refused when two sensors would share a bin."""
        bins = [int(round(m)) % 360 for m in self.mounts]
        bins = [(b + 180) % 360 for b in bins]
        if len(set(bins)) != len(bins):
            raise ValueError(f"sensor mounts {self.mounts} share a 1-degree scan bin")
        return bins


def stamp(tick: int, config: Ros2Config) -> Any:
    """builtin_interfaces/Time of the start of ``tick`` in simulated time."""
    ns = round(tick * config.tick_s * 1e9)
    return message("builtin_interfaces/msg/Time", sec=ns // 1_000_000_000,
                   nanosec=ns % 1_000_000_000)


def header(tick: int, frame: str, config: Ros2Config) -> Any:
    return message("std_msgs/msg/Header", stamp=stamp(tick, config), frame_id=frame)


def base_frame(robot: int) -> str:
    return f"robot_{robot}/base_link"


def odom_frame(robot: int) -> str:
    return f"robot_{robot}/odom"


def clock(tick: int, config: Ros2Config) -> Any:
    return message(CLOCK, clock=stamp(tick, config))


def _quaternion(yaw: float) -> Any:
    return message("geometry_msgs/msg/Quaternion", x=0.0, y=0.0, z=math.sin(yaw / 2),
                   w=math.cos(yaw / 2))


def _vector(x: float = 0.0, y: float = 0.0, z: float = 0.0) -> Any:
    return message("geometry_msgs/msg/Vector3", x=x, y=y, z=z)


def body_velocity(sense: Sense, previous: Sense | None,
                  config: Ros2Config) -> tuple[float, float, float]:
    """How the body actually moved from ``previous`` to ``sense``, in its own frame at
    ``sense``: forward and leftward m/s, yaw rate rad/s. A robot held by a wall reads 0
    whatever it commanded; a retrace reads backwards. Zero without an earlier Sense (or
    across a rewind)."""
    if previous is None or sense.tick <= previous.tick:
        return 0.0, 0.0, 0.0
    dt = (sense.tick - previous.tick) * config.tick_s  # more than a tick when Senses were lost
    dx = (sense.x - previous.x) * config.metres_per_du
    dy = (sense.y - previous.y) * config.metres_per_du
    h = math.radians(sense.heading)
    turned = (sense.heading - previous.heading + 180.0) % 360.0 - 180.0
    return ((dx * math.cos(h) + dy * math.sin(h)) / dt,
            (-dx * math.sin(h) + dy * math.cos(h)) / dt, math.radians(turned) / dt)


def odometry(sense: Sense, previous: Sense | None, config: Ros2Config) -> Any:
    """nav_msgs/Odometry in ``robot_N/odom`` (REP-105): the ground-truth pose, and the
    velocity the body really had since ``previous`` (:func:`body_velocity`) in
    ``robot_N/base_link``; covariances zero (ground truth)."""
    s = config.metres_per_du
    pose = message("geometry_msgs/msg/Pose",
                   position=message("geometry_msgs/msg/Point", x=sense.x * s, y=sense.y * s,
                                    z=0.0),
                   orientation=_quaternion(math.radians(sense.heading)))
    vx, vy, wz = body_velocity(sense, previous, config)
    twist = message(TWIST, linear=_vector(vx, vy), angular=_vector(z=wz))
    return message(ODOMETRY, header=header(sense.tick, odom_frame(sense.robot), config),
                   child_frame_id=base_frame(sense.robot),
                   pose=message("geometry_msgs/msg/PoseWithCovariance", pose=pose,
                                covariance=np.zeros(36)),
                   twist=message("geometry_msgs/msg/TwistWithCovariance", twist=twist,
                                 covariance=np.zeros(36)))


def transform(sense: Sense, config: Ros2Config) -> Any:
    """The robot's pose as one tf transform, ``robot_N/odom`` -> ``robot_N/base_link``."""
    s = config.metres_per_du
    return message("geometry_msgs/msg/TransformStamped",
                   header=header(sense.tick, odom_frame(sense.robot), config),
                   child_frame_id=base_frame(sense.robot),
                   transform=message("geometry_msgs/msg/Transform",
                                     translation=_vector(sense.x * s, sense.y * s),
                                     rotation=_quaternion(math.radians(sense.heading))))


def static_transform(robot: int, config: Ros2Config) -> Any:
    """``map`` -> ``robot_N/odom``: the identity, for all time (stamp 0, as tf2's static
    broadcasters send; static transforms are not looked up by time)."""
    return message("geometry_msgs/msg/TransformStamped",
                   header=message("std_msgs/msg/Header", stamp=stamp(0, config),
                                  frame_id=config.frame),
                   child_frame_id=odom_frame(robot),
                   transform=message("geometry_msgs/msg/Transform", translation=_vector(),
                                     rotation=_quaternion(0.0)))


def tf(transforms: list[Any]) -> Any:
    return message(TF_MESSAGE, transforms=transforms)


def ir_distance(reading: int, body: Body) -> float:
    """The gap (d.u., from the sensor on the rim) an IR reading stands for, inverting the
    world's model reading = ir_max (1 - d / ir_range) ** ir_exponent; inf for 0 (nothing
    within range). Rounding the reading to an integer makes it exact to about a d.u."""
    if reading <= 0:
        return math.inf
    return body.ir_range * (1.0 - (min(reading, body.ir_max) / body.ir_max)
                            ** (1.0 / body.ir_exponent))


def _scan(sense: Sense, body: Body, config: Ros2Config, ranges: list[float],
          intensities: list[int]) -> Any:
    # Both scans share range_max = the IR's reach from the centre: every finite range lies
    # strictly inside (range_min, range_max), which laser_geometry (rviz2's LaserScan
    # display) requires of a point it draws.
    range_max = (body.radius + body.ir_range) * config.metres_per_du
    r = np.full(SCAN_BINS, np.nan, dtype=np.float32)
    i = np.zeros(SCAN_BINS, dtype=np.float32)
    for k, b in enumerate(body.scan_bins()):
        r[b], i[b] = ranges[k], intensities[k]
    return message(LASER_SCAN, header=header(sense.tick, base_frame(sense.robot), config),
                   angle_min=-math.pi, angle_max=math.pi - 2 * math.pi / SCAN_BINS,
                   angle_increment=2 * math.pi / SCAN_BINS, time_increment=0.0,
                   scan_time=config.tick_s, range_min=0.0, range_max=range_max,
                   ranges=r, intensities=i)


def ir_scan(sense: Sense, body: Body, config: Ros2Config) -> Any:
    """The 8 IR readings as a LaserScan of 360 one-degree bins in the robot's frame: sensor
    k in the bin of its mount angle (``Body.scan_bins``), its range the distance from the
    robot's centre to what it sees (radius + the gap the reading stands for, metres; +inf
    when it reads 0), its intensity the raw reading 0..1023; the other bins NaN."""
    s = config.metres_per_du
    ranges = [(body.radius + ir_distance(v, body)) * s for v in sense.ir]
    return _scan(sense, body, config, ranges, sense.ir)


def light_scan(sense: Sense, body: Body, config: Ros2Config) -> Any:
    """The 8 light readings (of the current target) in the same shape: each a point on the
    rim (range the radius, metres: light has no distance, and the rim lies inside the scan's
    range limits, so rviz2 draws it), intensity the raw reading 0..500 (rviz2 colours by it)."""
    rim = body.radius * config.metres_per_du
    return _scan(sense, body, config, [rim] * len(sense.light), sense.light)


def event_strings(sense: Sense) -> list[Any]:
    """Each event of a Sense as std_msgs/String holding one JSON object: ``{"tick", "robot",
    "kind", "target", "other"}`` (kind collision, capture or contact)."""
    return [message(STRING, data=json.dumps(
        {"tick": sense.tick, "robot": sense.robot, "kind": e.kind, "target": e.target,
         "other": e.other}, separators=(",", ":"))) for e in sense.events]


def monotony_string(tick: int, robot: int, cause: str) -> Any:
    """A monotony event (from the robot's Act) in the same shape, with its ``cause``."""
    return message(STRING, data=json.dumps(
        {"tick": tick, "robot": robot, "kind": "monotony", "cause": cause},
        separators=(",", ":")))


def occupancy_grids(field: dict, tick: int, config: Ros2Config) -> tuple[Any, Any]:
    """The pheromone field (a ``pheromone/field`` reply) as two OccupancyGrids, attractive and
    repulsive: 0..100 = concentration / sigma_max, 0 in cells of the other kind or none; the
    grid's origin at the arena's (0, 0), row 0 at y = 0 as in the Field."""
    rows, cols, sigma = int(field["rows"]), int(field["cols"]), int(field["sigma_max"])
    kinds = np.frombuffer(field["kinds"], dtype=np.uint8)
    conc = np.frombuffer(field["conc"], dtype=np.uint8).astype(np.int32)
    if kinds.size != rows * cols or conc.size != rows * cols:
        raise ValueError(f"field of {rows} x {cols} cells with {kinds.size} kinds and "
                         f"{conc.size} concentrations")
    scaled = np.clip(np.rint(conc * 100.0 / max(sigma, 1)), 0, 100).astype(np.int8)
    origin = message("geometry_msgs/msg/Pose",
                     position=message("geometry_msgs/msg/Point", x=0.0, y=0.0, z=0.0),
                     orientation=_quaternion(0.0))
    info = message("nav_msgs/msg/MapMetaData", map_load_time=stamp(tick, config),
                   resolution=float(field["cell"]) * config.metres_per_du, width=cols,
                   height=rows, origin=origin)
    return tuple(message(OCCUPANCY_GRID, header=header(tick, config.frame, config), info=info,
                         data=np.where(kinds == code, scaled, 0).astype(np.int8))
                 for code in (1, 2))


def world_facts(info: dict) -> Any:
    """What does not change during a run (the world/info reply less its tick and robots:
    scenario, configuration, body) as std_msgs/String holding one JSON object."""
    facts = {k: v for k, v in info.items() if k not in ("tick", "robots")}
    return message(STRING, data=json.dumps(facts, separators=(",", ":"), sort_keys=True))


def arena_markers(info: dict, config: Ros2Config) -> Any:
    """The arena as visualization_msgs/MarkerArray in ``map`` for rviz2: the walls (a grey
    line strip), each obstacle (a grey box) and each target (a yellow disc of the capture
    radius, labelled by its place in the capture order)."""
    scenario, s = info["scenario"], config.metres_per_du
    w, h = float(scenario["width"]) * s, float(scenario["height"]) * s
    radius = float(info.get("config", {}).get("capture_radius", 50.0)) * s
    head = message("std_msgs/msg/Header", stamp=stamp(0, config), frame_id=config.frame)
    grey = message("std_msgs/msg/ColorRGBA", r=0.5, g=0.5, b=0.5, a=1.0)
    yellow = message("std_msgs/msg/ColorRGBA", r=1.0, g=0.85, b=0.1, a=0.8)

    def marker(ns: str, ident: int, kind: int, x: float, y: float, sx: float, sy: float,
               color: Any, points: list[Any] | None = None, text: str = "") -> Any:
        pose = message("geometry_msgs/msg/Pose",
                       position=message("geometry_msgs/msg/Point", x=x, y=y, z=0.0),
                       orientation=_quaternion(0.0))
        return message("visualization_msgs/msg/Marker", header=head, ns=ns, id=ident,
                       type=kind, action=0, pose=pose, scale=_vector(sx, sy, 0.01),
                       color=color, lifetime=message("builtin_interfaces/msg/Duration",
                                                     sec=0, nanosec=0),
                       frame_locked=False, points=points or [], colors=[], texture_resource="",
                       texture=message("sensor_msgs/msg/CompressedImage", header=head,
                                       format="", data=np.zeros(0, dtype=np.uint8)),
                       uv_coordinates=[], text=text, mesh_resource="",
                       mesh_file=message("visualization_msgs/msg/MeshFile", filename="",
                                         data=np.zeros(0, dtype=np.uint8)),
                       mesh_use_embedded_materials=False)

    corners = [message("geometry_msgs/msg/Point", x=x, y=y, z=0.0)
               for x, y in ((0, 0), (w, 0), (w, h), (0, h), (0, 0))]
    LINE_STRIP, CUBE, CYLINDER = 4, 1, 3  # visualization_msgs/Marker's types
    markers = [marker("walls", 0, LINE_STRIP, 0.0, 0.0, 0.005, 0.0, grey, corners)]
    for i, o in enumerate(scenario.get("obstacles", [])):
        x0, y0, x1, y1 = (float(o[k]) * s for k in ("x0", "y0", "x1", "y1"))
        markers.append(marker("obstacles", i, CUBE, (x0 + x1) / 2, (y0 + y1) / 2,
                              abs(x1 - x0), abs(y1 - y0), grey))
    for i, t in enumerate(scenario.get("targets", [])):
        markers.append(marker("targets", i, CYLINDER, float(t["x"]) * s, float(t["y"]) * s,
                              2 * radius, 2 * radius, yellow, text=str(i)))
    return message(MARKER_ARRAY, markers=markers)


def twist_command(twist: Any, speed: float, body: Body, config: Ros2Config) -> tuple[float, int]:
    """A Twist as the body's (turn, speed_step) for one tick, clamped as the world clamps.

    turn = -degrees(angular.z * tick_s), within +-max_turn (our turn is + clockwise);
    the wanted speed linear.x * tick_s / metres_per_du d.u. a tick, within the body's
    min_speed..max_speed, is approached one speed_step a tick (the body changes speed only
    so): +1 when it is at least half a step above the current speed, -1 half a step below,
    else 0. The body cannot stop or reverse: linear.x <= 0 means its slowest speed."""
    turn = -math.degrees(float(twist.angular.z) * config.tick_s)
    if not math.isfinite(turn):
        turn = 0.0
    turn = max(-body.max_turn, min(body.max_turn, turn))
    wanted = float(twist.linear.x) * config.tick_s / config.metres_per_du
    if not math.isfinite(wanted):
        wanted = speed
    wanted = max(body.min_speed, min(body.max_speed, wanted))
    step = 0
    if wanted >= speed + body.speed_step / 2:
        step = 1
    elif wanted <= speed - body.speed_step / 2:
        step = -1
    return turn, step
