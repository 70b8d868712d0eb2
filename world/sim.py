"""The world's ground truth: arena, bodies, physics (pymunk), sensing and events.

One lockstep tick of the world is: :meth:`World.senses` gives every robot its
readings at the start of the tick (and the events of its last movement), the
robots answer with :class:`~antnav.base.protocol.Act` commands, and
:meth:`World.step` applies them in robot-id order, advances the physics by one
step and detects the events of that movement. Nothing here knows about Zenoh,
so the server process and the in-process runner drive exactly the same code.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pymunk

from antnav.base.protocol import (
    CAPTURE,
    COLLISION,
    CONTACT,
    MONOTONY,
    Act,
    Event,
    Sense,
    WorldEvent,
)
from antnav.base.settings.world_config import WorldConfig

from . import physics, sensing
from .kernels import CompiledSensing
from .scenario import Pose, Scenario, ScenarioError, free_start_poses


@dataclass
class RobotStats:
    """Ground-truth counters of one robot."""

    collisions: int = 0
    captures: int = 0
    monotony: int = 0
    monotony_timeout: int = 0  # monotony by the cause its robot reported (Act.cause)
    monotony_circling: int = 0
    robot_contacts: int = 0
    trail_lengths: list[float] = field(default_factory=list)
    distance: float = 0.0
    clamped_commands: int = 0
    ticks: int = 0
    missed_ticks: int = 0  # real time: ticks that passed without this robot's answer
    retrace_ticks: int = 0  # retrace_mode "ticks": ticks spent driving a retrace
    speed_sum: float = 0.0  # commanded speed summed over ticks (0 on a tick without a command)
    pheromone_ticks: int = 0  # ticks whose pheromone reading under the robot was above 0
    pheromone_sum: int = 0  # the concentrations of those readings, summed
    # Ticks on which the current target lay more than STEERING_CONE degrees off the heading,
    # and how many of them the commanded turn went towards it: a robot that has learnt to seek
    # targets turns towards them; random rules do so about half the time.
    steering_ticks: int = 0
    steering_toward: int = 0

    @property
    def intact_trails(self) -> int:
        return len(self.trail_lengths)

    @property
    def mean_distance(self) -> float | None:
        return sum(self.trail_lengths) / len(self.trail_lengths) if self.trail_lengths else None

    @property
    def mean_speed(self) -> float | None:
        return self.speed_sum / self.ticks if self.ticks else None

    @property
    def steering_share(self) -> float | None:
        return self.steering_toward / self.steering_ticks if self.steering_ticks else None

    @property
    def pheromone_share(self) -> float:
        return self.pheromone_ticks / self.ticks if self.ticks else 0.0

    @property
    def pheromone_mean_concentration(self) -> float | None:
        return self.pheromone_sum / self.pheromone_ticks if self.pheromone_ticks else None

    def to_dict(self) -> dict:
        return {"collisions": self.collisions, "captures": self.captures,
                "monotony": self.monotony, "monotony_timeout": self.monotony_timeout,
                "monotony_circling": self.monotony_circling,
                "intact_trails": self.intact_trails,
                "mean_distance": self.mean_distance, "robot_contacts": self.robot_contacts,
                "distance": self.distance, "clamped_commands": self.clamped_commands,
                "ticks": self.ticks, "missed_ticks": self.missed_ticks,
                "retrace_ticks": self.retrace_ticks, "mean_speed": self.mean_speed,
                "pheromone_share": self.pheromone_share,
                "steering_share": self.steering_share,
                "pheromone_mean_concentration": self.pheromone_mean_concentration}


@dataclass
class RobotBody:
    id: int
    body: pymunk.Body
    shape: pymunk.Circle
    heading: float
    speed: float
    target: int = 0
    stats: RobotStats = field(default_factory=RobotStats)
    # (x, y, heading, speed) before each movement: the undo stack a retrace pops.
    history: deque = field(default_factory=deque)
    retrace_left: int = 0  # retrace_mode "ticks": movements still to undo, one per tick
    in_collision: bool = False
    trail_start: float | None = None  # odometer at the last capture while the trail is intact
    events: list[Event] = field(default_factory=list)  # detected in the last step, sent next tick


class World:
    def __init__(self, scenario: Scenario, config: WorldConfig = WorldConfig(),
                 seed: int = 0, series_every: int = 0, copyable: bool = False) -> None:
        """``series_every``: keep every robot's state every that many ticks in
        :attr:`series_log` (0: none). It records; it changes nothing of the run.
        ``copyable``: log what is done to the physics (:class:`physics.SpaceLog`, 16 bytes
        per robot and tick) so that ``copy.deepcopy`` and ``pickle`` can make the same world
        again and it goes on as this one; a world without it refuses to be copied."""
        self.scenario = scenario
        self.config = config
        self.body_config = config.body
        self.seed = seed
        self.tick = 0
        self.robots: dict[int, RobotBody] = {}
        self.departed: dict[int, RobotStats] = {}
        self.event_log: list[tuple[int, int, str]] = []
        self.trail_log: list[tuple[int, int, float]] = []  # (tick, robot, length) per intact trail
        # A row per robot present every series_every ticks (results.SERIES_HEADER's columns).
        self.series_every = series_every
        self.series_log: list[tuple] = []
        self._series_tick = -1  # the tick last sampled: a tick is sampled once
        self.geometry = sensing.Geometry.from_scenario(scenario)
        # Compiled sensing and event geometry, bit for bit world.sensing's (the reference).
        self._sensing = CompiledSensing(self.geometry, self.body_config)
        self._light_capture = config.capture_mode == "light"
        self._targets = np.array([[t.x, t.y] for t in scenario.targets], dtype=np.float64)
        self._target_points = self._targets.tolist()  # the same floats, for per-robot use
        self._space = self._build_space()
        self._space_log = physics.SpaceLog() if copyable else None
        self._contacts: set[tuple[int, int]] = set()
        self._ir = np.zeros((0, 8), dtype=np.int64)
        self._light = np.zeros((0, 8), dtype=np.int64)
        self._order: list[int] = []
        self._bodies: list[RobotBody] = []  # self.robots' values, in _order
        self._xy: tuple[list[float], list[float]] = ([], [])  # positions, in _order

    # -- robots -------------------------------------------------------------

    def add_robot(self, robot_id: int, pose: Pose | None = None) -> RobotBody:
        if robot_id in self.robots:
            raise ValueError(f"robot {robot_id} already exists")
        if pose is None:
            pose = self.free_pose(robot_id)
        body, shape = physics.new_body(pose.x, pose.y, self.body_config.radius)
        self._space.add(body, shape)
        if self._space_log is not None:
            self._space_log.change(physics.ADD, robot_id, pose.x, pose.y)
        robot = RobotBody(id=robot_id, body=body, shape=shape, heading=pose.heading,
                          speed=self.body_config.start_speed,
                          history=deque(maxlen=self.body_config.max_retrace))
        robot.stats = self.departed.pop(robot_id, RobotStats())
        self.robots[robot_id] = robot
        self._reorder()
        self._refresh_readings()
        return robot

    def free_pose(self, robot_id: int) -> Pose:
        """Start pose ``robot_id`` of the scenario (or a seeded extra one); if another robot
        stands there, the first free pose of the same deterministic list."""
        radius = self.body_config.radius
        wanted = free_start_poses(self.scenario, robot_id + 1, radius, self.seed)
        if self._is_free(wanted[-1].x, wanted[-1].y):
            return wanted[-1]
        try:
            candidates = free_start_poses(self.scenario, robot_id + 1 + len(self.robots),
                                          radius, self.seed)
        except ScenarioError:  # the arena is nearly full: make do with the shorter list
            candidates = wanted
        for pose in candidates:
            if self._is_free(pose.x, pose.y):
                return pose
        raise RuntimeError(f"no free start pose left in {self.scenario.name} for robot {robot_id}")

    def remove_robot(self, robot_id: int) -> None:
        robot = self.robots.pop(robot_id)
        self._space.remove(robot.body, robot.shape)
        if self._space_log is not None:
            self._space_log.change(physics.REMOVE, robot_id)
        self.departed[robot_id] = robot.stats
        self._contacts = {pair for pair in self._contacts if robot_id not in pair}
        self._reorder()
        self._refresh_readings()

    def all_stats(self) -> dict[int, RobotStats]:
        stats = dict(self.departed)
        stats.update({rid: r.stats for rid, r in self.robots.items()})
        return dict(sorted(stats.items()))

    # -- one tick -----------------------------------------------------------

    def senses(self) -> dict[int, Sense]:
        """Every robot's readings at the start of this tick, with last movement's events."""
        out = {}
        irs, lights = self._ir.tolist(), self._light.tolist()  # one conversion, not N
        xs, ys = self._xy
        tick = self.tick
        for i, r in enumerate(self._bodies):
            out[r.id] = Sense(tick=tick, robot=r.id, ir=irs[i], light=lights[i],
                              x=xs[i], y=ys[i], heading=r.heading, speed=r.speed,
                              target=r.target, events=r.events)
        return out

    def readings(self) -> tuple[np.ndarray, np.ndarray]:
        """This tick's (ir, light) readings, int (robots, sensors), a row per robot in id
        order: the arrays :meth:`senses` lists (not copies: read them before :meth:`step`)."""
        return self._ir, self._light

    def sensed_positions(self) -> tuple[list[float], list[float]]:
        """This tick's positions (xs, ys), robot id order: the ``x`` and ``y`` of
        :meth:`senses` (not copies: read them before :meth:`step`)."""
        return self._xy

    def step(self, acts: dict[int, Act],
             on_moved: Callable[[list[int], list[float], list[float]], None] | None = None,
             ) -> None:
        """Apply this tick's commands (robot-id order), move, and detect the events.

        ``on_moved(robots, xs, ys)``, if given, is called with the new positions as soon as
        the bodies have moved, before sensing and event detection: a server can start
        fetching what depends on positions alone (the pheromone readings) meanwhile."""
        cfg = self.body_config
        min_speed, max_speed, speed_step_size = cfg.min_speed, cfg.max_speed, cfg.speed_step
        log = self._space_log
        set_velocity = physics.set_velocity if log is None else log.setter()
        targets, degrees, atan2 = self._target_points, math.degrees, math.atan2
        ticks_mode = self.config.retrace_mode == "ticks"
        xs0, ys0 = self._xy
        # In _order: the pose before this tick's movement (the undo stack's next entry), or
        # None where the robot does not make a movement (a retrace is none).
        before: list[tuple[float, float, float, float] | None] = [None] * len(xs0)
        retracing: list[tuple[int, float, float, float, float]] = []  # i, from, to
        for i, r in enumerate(self._bodies):
            r.events = []
            r.stats.ticks += 1
            act = acts.get(r.id)
            if act is None and not r.retrace_left:
                # No command: held still (where others push it, that is a movement too).
                before[i] = (xs0[i], ys0[i], r.heading, r.speed)
                set_velocity(r.body, 0.0, 0.0)
                continue
            turn, speed_step, retrace = self._clamp(r, act) if act is not None else (0.0, 0, 0)
            if act is not None and act.events and MONOTONY in act.events:
                r.stats.monotony += 1
                if act.cause == "timeout":
                    r.stats.monotony_timeout += 1
                elif act.cause == "circling":
                    r.stats.monotony_circling += 1
                r.trail_start = None
                self.event_log.append((self.tick, r.id, MONOTONY))
            if ticks_mode:
                if retrace:  # a new collision's request replaces what was left of a retrace
                    r.retrace_left = retrace
                if r.retrace_left and r.history:
                    # One undone movement: drive back to where it started, with the heading
                    # and speed it started with; this tick's turn and speed are ignored.
                    px, py, r.heading, r.speed = r.history.pop()
                    r.retrace_left -= 1
                    r.stats.retrace_ticks += 1
                    r.stats.speed_sum += r.speed
                    x0, y0 = xs0[i], ys0[i]
                    set_velocity(r.body, px - x0, py - y0)  # reaches it in one tick
                    retracing.append((i, x0, y0, px, py))
                    continue
                r.retrace_left = 0  # nothing left to undo: the robot drives as usual
                moved_back = False
            else:
                moved_back = self._retrace(r, retrace) if retrace else False
            start = (xs0[i], ys0[i], r.heading, r.speed)
            if act is not None:
                # The steering diagnostic: does this tick's turn go towards the target?
                tx, ty = targets[r.target]
                off = (degrees(atan2(ty - ys0[i], tx - xs0[i])) - r.heading + 180.0) % 360.0 \
                    - 180.0
                if off > STEERING_CONE or off < -STEERING_CONE:
                    stats = r.stats
                    stats.steering_ticks += 1
                    # off > 0: the target is to the left (counter-clockwise); a left turn is
                    # negative.
                    if (off > 0.0 and turn < 0.0) or (off < 0.0 and turn > 0.0):
                        stats.steering_toward += 1
            r.heading = (r.heading - turn) % 360.0  # + turn is clockwise
            r.speed = min(max_speed, max(min_speed, r.speed + speed_step * speed_step_size))
            r.stats.speed_sum += r.speed
            if moved_back:
                set_velocity(r.body, 0.0, 0.0)  # the undo stack is already popped
            else:
                before[i] = start
                h = math.radians(r.heading)
                set_velocity(r.body, r.speed * math.cos(h), r.speed * math.sin(h))

        physics.step_space(self._space, 1.0 / self.config.substeps, self.config.substeps)
        if log is not None:
            log.stepped()

        # Velocities are left as they are: the next step sets every robot's before moving,
        # and a body added meanwhile starts at rest.
        xl, yl = self._position_lists()  # once per tick: pymunk's position getter is not free
        if retracing:
            self._end_retrace_ticks(retracing, xl, yl)
        if on_moved is not None:
            on_moved(self._order, xl, yl)
        for r, x, y, began in zip(self._bodies, xl, yl, before):
            if began is not None:
                moved = math.hypot(x - began[0], y - began[1])
                if moved > 0.0:
                    r.history.append(began)
                    r.stats.distance += moved
        xs, ys = np.array(xl, dtype=np.float64), np.array(yl, dtype=np.float64)
        if self._order:
            # The tick's readings and event geometry in one compiled call.
            self._xy = (xl, yl)
            world = self.config
            self._ir, self._light, colliding, near, close = self._sensing.tick(
                xs, ys, self._headings(), self._targets, self._target_indices(),
                world.collision_gap, world.capture_radius, world.contact_gap)
            if self._light_capture:
                # A light sensor detects the capture: the readings just computed (those of
                # the current target) at or above the threshold.
                near = self._light.max(axis=1) >= world.capture_light_threshold
            self._detect_events(xs, ys, colliding, near, close)
        else:
            self._refresh_readings(xs, ys)
        self.tick += 1
        if self.series_every and self.tick % self.series_every == 0:
            self.sample_series()

    def sample_series(self) -> None:
        """Append every robot's state now to :attr:`series_log`: tick, robot, pose, speed,
        current target and its counters so far. Each tick once; nothing without
        ``series_every``. The world samples itself every ``series_every`` ticks; a run's end
        samples its last tick, so each robot's last row holds its totals (a run that may go
        on takes :meth:`series_rows` instead)."""
        if not self.series_every or self._series_tick == self.tick:
            return
        self._series_tick = self.tick
        self.series_log += self._series_now()

    def series_rows(self) -> list[tuple]:
        """The series of the run so far as if it ended now: :attr:`series_log` and, unless
        this tick is sampled already, every robot's row now (each robot's last row then holds
        its totals). Nothing is kept, so a run that goes on has the rows of its own ticks
        only, as the straight run."""
        if not self.series_every or self._series_tick == self.tick:
            return self.series_log
        return self.series_log + self._series_now()

    def _series_now(self) -> list[tuple]:
        rows = []
        for r in self._bodies:
            s = r.stats
            x, y = physics.position(r.body)
            rows.append((self.tick, r.id, float(x), float(y), r.heading, r.speed, r.target,
                         s.collisions, s.captures, s.monotony, len(s.trail_lengths)))
        return rows

    def note_readings(self, concentrations: dict[int, int]) -> None:
        """The pheromone concentration under each robot this tick (robot id -> reading's
        concentration), for the diagnostics: how often a robot stands on pheromone and how
        strong it is there. The world does not own the field: the in-process runner and the
        server (from its batched ``pheromone/read_all``) pass what the robots are given."""
        robots = self.robots
        for rid, concentration in concentrations.items():
            if concentration > 0 and rid in robots:
                stats = robots[rid].stats
                stats.pheromone_ticks += 1
                stats.pheromone_sum += concentration

    def retracing(self, robot_id: int) -> bool:
        """Whether the robot is in the middle of a retrace (retrace_mode "ticks"): its next
        ticks' turn and speed commands are ignored until it is over."""
        r = self.robots[robot_id]
        return bool(r.retrace_left and r.history)

    # -- internals ----------------------------------------------------------

    def _end_retrace_ticks(self, retracing: list[tuple[int, float, float, float, float]],
                           xl: list[float], yl: list[float]) -> None:
        """After the physics of a tick in which these robots drove back one movement: the
        odometer counts the path driven; a body that was not blocked stands exactly where
        the movement started (the integration's rounding aside)."""
        for i, x0, y0, px, py in retracing:
            r = self._bodies[i]
            x, y = xl[i], yl[i]
            if abs(x - px) < _RETRACE_SNAP and abs(y - py) < _RETRACE_SNAP:
                self._place(r, px, py)
                x, y = xl[i], yl[i] = px, py
            r.stats.distance += math.hypot(x - x0, y - y0)
            if not r.history:
                r.retrace_left = 0


    def _clamp(self, r: RobotBody, act: Act) -> tuple[float, int, int]:
        cfg = self.body_config
        turn, speed_step, retrace = act.turn, act.speed_step, act.retrace
        if -cfg.max_turn <= turn <= cfg.max_turn and -1 <= speed_step <= 1 \
                and 0 <= retrace <= cfg.max_retrace:
            return turn, speed_step, retrace  # the usual case: nothing to clamp
        turn = min(cfg.max_turn, max(-cfg.max_turn, turn))
        speed_step = min(1, max(-1, speed_step))
        retrace = min(cfg.max_retrace, max(0, retrace))
        if (turn, speed_step, retrace) != (act.turn, act.speed_step, act.retrace):
            r.stats.clamped_commands += 1
        return turn, speed_step, retrace

    def _retrace(self, r: RobotBody, steps: int) -> bool:
        """Undo the last ``steps`` movements, backwards; the odometer counts the path driven."""
        if not r.history:
            return False
        x, y = r.body.position
        path = 0.0
        for _ in range(min(steps, len(r.history))):
            px, py = r.history.pop()[:2]
            path += math.hypot(x - px, y - py)
            x, y = px, py
        self._place(r, x, y)
        r.stats.distance += path
        return True

    def _place(self, r: RobotBody, x: float, y: float) -> None:
        """Put the robot's body at (x, y) (a retrace)."""
        r.body.position = (x, y)
        if self._space_log is not None:
            self._space_log.change(physics.PLACE, r.id, x, y)

    def _detect_events(self, xs: np.ndarray, ys: np.ndarray, colliding_now: np.ndarray,
                       near: np.ndarray, close: np.ndarray) -> None:
        """Events of this tick's movement from CompiledSensing.tick's geometry: whether each
        robot collides, is near its target, and the touching pairs."""
        recaptured = []
        for i, (r, colliding, reached) in enumerate(zip(self._bodies, colliding_now.tolist(),
                                                        near.tolist())):
            rid = r.id
            if colliding and not r.in_collision:
                r.stats.collisions += 1
                r.trail_start = None
                self._event(r, i, COLLISION)
            r.in_collision = colliding
            if reached:
                r.stats.captures += 1
                if r.trail_start is not None:
                    length = r.stats.distance - r.trail_start
                    r.stats.trail_lengths.append(length)
                    self.trail_log.append((self.tick, rid, length))
                r.trail_start = r.stats.distance
                self._event(r, i, CAPTURE, target=r.target)
                r.target = (r.target + 1) % len(self._targets)
                recaptured.append(i)
        if recaptured:
            self._light[recaptured] = self._light_for(recaptured, xs, ys)
        self._detect_contacts(close)

    def _detect_contacts(self, close: np.ndarray) -> None:
        """Contact events for the pairs (indices into _order, a < b) touching now."""
        if len(self._order) < 2:
            self._contacts = set()
            return
        if not self._contacts and not len(close):  # most ticks: nobody near anybody
            return
        pairs = {(self._order[a], self._order[b]) for a, b in close.tolist()}
        index = {rid: i for i, rid in enumerate(self._order)}
        for a, b in sorted(pairs - self._contacts):
            for me, other in ((a, b), (b, a)):
                r = self.robots[me]
                r.stats.robot_contacts += 1
                self._event(r, index[me], CONTACT, other=other)
        self._contacts = pairs

    def _event(self, r: RobotBody, i: int, kind: WorldEvent, target: int = -1,
               other: int = -1) -> None:
        r.events.append(Event(kind=kind, ir=self._ir[i].tolist(), light=self._light[i].tolist(),
                              target=target, other=other))
        self.event_log.append((self.tick, r.id, kind))

    def _position_lists(self) -> tuple[list[float], list[float]]:
        return physics.positions([r.body for r in self._bodies])

    def _positions(self) -> tuple[np.ndarray, np.ndarray]:
        xl, yl = self._position_lists()
        return np.array(xl, dtype=np.float64), np.array(yl, dtype=np.float64)

    def _headings(self) -> np.ndarray:
        return np.array([r.heading for r in self._bodies], dtype=np.float64)

    def _target_indices(self) -> np.ndarray:
        return np.array([r.target for r in self._bodies], dtype=np.int64)

    def _light_for(self, rows: list[int], xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
        # Light depends on the robot's own pose and target only, so a subset reads the same.
        return self._sensing.readings(xs[rows], ys[rows], self._headings()[rows],
                                      self._targets, self._target_indices()[rows])[1]

    def _refresh_readings(self, xs: np.ndarray | None = None,
                          ys: np.ndarray | None = None) -> None:
        if not self._order:
            self._ir = np.zeros((0, 8), dtype=np.int64)
            self._light = np.zeros((0, 8), dtype=np.int64)
            self._xy = ([], [])
            return
        if xs is None or ys is None:
            xs, ys = self._positions()
        # Positions as floats, for senses() and the next step: bodies move only in step().
        self._xy = (xs.tolist(), ys.tolist())
        self._ir, self._light = self._sensing.readings(xs, ys, self._headings(), self._targets,
                                                       self._target_indices())

    def _reorder(self) -> None:
        self._order = sorted(self.robots)
        self._bodies = [self.robots[rid] for rid in self._order]

    def _is_free(self, x: float, y: float) -> bool:
        radius = self.body_config.radius
        return all(math.hypot(x - r.body.position.x, y - r.body.position.y) > 2 * radius + 5
                   for r in self.robots.values())

    def _build_space(self) -> pymunk.Space:
        space = pymunk.Space()
        space.gravity = (0.0, 0.0)
        static = space.static_body
        w, h = self.scenario.width, self.scenario.height
        thickness = 50.0  # walls are thick so that nothing tunnels through them
        for x0, y0, x1, y1 in ((-thickness, -thickness, w + thickness, 0.0),
                               (-thickness, h, w + thickness, h + thickness),
                               (-thickness, 0.0, 0.0, h), (w, 0.0, w + thickness, h)):
            space.add(_box(static, x0, y0, x1, y1))
        for o in self.scenario.obstacles:
            space.add(_box(static, o.x0, o.y0, o.x1, o.y1))
        return space

    # -- copies -------------------------------------------------------------

    def __getstate__(self) -> dict:
        """The world for copy.deepcopy and pickle: everything but the pymunk space and the
        robots' bodies in it, which :meth:`__setstate__` makes again from the space log."""
        if self._space_log is None:
            raise TypeError(
                "this World cannot be copied: a copy of its pymunk space would resolve "
                "contacts in another order (chipmunk's contact order comes from the space's "
                "whole history), so it would be another run; make it World(..., "
                "copyable=True), which logs the physics to make the same space again")
        state = self.__dict__.copy()
        del state["_space"], state["_bodies"]
        # Each robot without its body and shape, with what the copy must find them doing.
        state["robots"] = {rid: {**r.__dict__, "body": None, "shape": None}
                           for rid, r in self.robots.items()}
        state["_moving"] = {rid: _motion(r.body) for rid, r in self.robots.items()}
        return state

    def __setstate__(self, state: dict) -> None:
        robots, moving = state.pop("robots"), state.pop("_moving")
        self.__dict__.update(state)
        self._space = self._build_space()
        assert self._space_log is not None  # __getstate__ copies no world without one
        bodies = physics.replay(self._space_log, self._space, self.body_config.radius,
                                self.config.substeps)
        self.robots = {}
        for rid, fields in robots.items():
            r = self.robots[rid] = RobotBody.__new__(RobotBody)
            r.__dict__.update(fields)
            r.body, r.shape = bodies[rid]
            if _motion(r.body) != moving[rid]:  # a change to the space the log missed
                raise RuntimeError(f"robot {rid}'s body is not where the copied world had "
                                   f"it: {_motion(r.body)} against {moving[rid]}")
        self._reorder()

    def info(self) -> dict:
        """What a robot (or a viewer) needs to know of this world."""
        return {"scenario": self.scenario.to_dict(), "config": self.config.to_dict(),
                "body": self.body_config.announce(), "tick": self.tick,
                "robots": list(self._order)}

    def snapshot(self) -> list[dict]:
        """Poses of every robot (for status and viewers)."""
        return [{"robot": rid, "x": float(r.body.position.x), "y": float(r.body.position.y),
                 "heading": r.heading, "speed": r.speed, "target": r.target}
                for rid, r in ((rid, self.robots[rid]) for rid in self._order)]

    def summary_stats(self) -> dict:
        """``totals`` and ``per_robot`` as summary.json holds them."""
        return summarise_stats(self.all_stats())

    def totals(self) -> dict:
        return summarise_stats(self.all_stats())["totals"]


# The steering diagnostic counts ticks whose target lies more than this off the heading
# (degrees): nearer the axis, going straight is as good as turning.
STEERING_CONE = 15.0

# A retracing body this close to the point it drove back to is put on it exactly: the
# physics' substeps leave rounding error, and a retrace repeats the recorded points.
_RETRACE_SNAP = 1e-6


def _motion(body: pymunk.Body) -> tuple[float, float, float, float]:
    """A body's position and velocity, for the check that a copy made the same space."""
    (x, y), (vx, vy) = body.position, body.velocity
    return x, y, vx, vy


def _box(body: pymunk.Body, x0: float, y0: float, x1: float, y1: float) -> pymunk.Poly:
    shape = pymunk.Poly(body, [(x0, y0), (x1, y0), (x1, y1), (x0, y1)])
    shape.friction = 0.0
    shape.elasticity = 0.0
    return shape


def summarise_stats(stats: dict[int, RobotStats]) -> dict:
    """``totals`` and ``per_robot`` as summary.json holds them."""
    per_robot = [{"robot": rid, **s.to_dict()} for rid, s in sorted(stats.items())]
    lengths = [length for s in stats.values() for length in s.trail_lengths]
    totals = {key: sum(s[key] for s in per_robot)
              for key in ("collisions", "captures", "monotony", "monotony_timeout",
                          "monotony_circling", "intact_trails",
                          "robot_contacts", "clamped_commands", "missed_ticks")}
    totals["mean_distance"] = sum(lengths) / len(lengths) if lengths else None
    totals["distance"] = sum(s.distance for s in stats.values())
    totals["retrace_ticks"] = sum(s.retrace_ticks for s in stats.values())
    ticks = sum(s.ticks for s in stats.values())
    on = sum(s.pheromone_ticks for s in stats.values())
    totals["mean_speed"] = sum(s.speed_sum for s in stats.values()) / ticks if ticks else None
    totals["pheromone_share"] = on / ticks if ticks else 0.0
    steering = sum(s.steering_ticks for s in stats.values())
    totals["steering_share"] = (sum(s.steering_toward for s in stats.values()) / steering
                                if steering else None)
    totals["pheromone_mean_concentration"] = (
        sum(s.pheromone_sum for s in stats.values()) / on if on else None)
    return {"totals": totals, "per_robot": per_robot}


__all__ = ["World", "RobotBody", "RobotStats", "summarise_stats"]
