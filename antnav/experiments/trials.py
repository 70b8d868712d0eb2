"""The learning test's fixed trials, and a compiled loop that drives frozen controllers
through them (antnav.experiments.learning reports on it).

Three situations, each in rooms of :data:`ROOM` x :data:`ROOM` d.u. (the room's edges are
walls, as an arena's):

- ``open``: an empty room; the robot at the centre facing +x, its target at 8 bearings x 3
  distances (24 trials);
- ``wall``: a 40 x 300 wall halfway between the robot and a target 600 d.u. away, centred on
  their line or moved 100 d.u. to either side, the robot heading at the target or 30 degrees
  to either side (9 trials);
- ``corridor``: a corridor 140 d.u. wide (two bodies) between two 800 d.u. walls, the robot
  entering it facing along it or up to 30 degrees off, the target 640 d.u. ahead (5 trials).

A trial is one robot alone. Its sensing is the world's, from the same compiled pieces
(world/kernels.py: rays against walls and obstacles, the light model with its occlusion
reading, the rounding), its competition the in-process runner's (robot/compiled.py), its
events the world's rules (a collision when the gap to a wall or obstacle falls under the
collision gap, counted once per contact; a capture by the world's capture rule). What
differs from a world: bodies do not slide along walls — a movement that would overlap a
wall or obstacle is not made, the robot may still turn — and the sensor angles' cos and sin
come from libm rather than numpy (the same values to within an ulp).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from antnav.base.settings.world_config import BodyConfig, WorldConfig

# chosen: the open trials' farthest target, 450 d.u. from the robot, leaves 600 to every wall.
ROOM = 1200.0
# chosen: the longest a trial lasts, in ticks: the paper's robots call 1,500 steps without a
# capture monotony, and 1,500 ticks take the slowest robot (0.5 a tick) 750 d.u.
BUDGET = 1500


@dataclass(frozen=True)
class Trial:
    situation: str
    room: int  # index into ROOMS
    x: float
    y: float
    heading: float  # degrees, counter-clockwise from +x
    tx: float
    ty: float


@dataclass(frozen=True)
class Room:
    situation: str
    obstacles: tuple[tuple[float, float, float, float], ...]


def _layout() -> tuple[tuple[Room, ...], tuple[Trial, ...]]:
    rooms: list[Room] = []
    trials: list[Trial] = []
    c = ROOM / 2

    def room(situation: str, obstacles: tuple = ()) -> int:
        rooms.append(Room(situation, obstacles))
        return len(rooms) - 1

    r = room("open")
    trials += [Trial("open", r, c, c, 0.0, c + d * math.cos(math.radians(b)),
                     c + d * math.sin(math.radians(b)))
               for d in (150.0, 300.0, 450.0) for b in range(0, 360, 45)]
    for shift in (-100.0, 0.0, 100.0):
        r = room("wall", ((580.0, 450.0 + shift, 620.0, 750.0 + shift),))
        trials += [Trial("wall", r, 300.0, c, h, 900.0, c) for h in (-30.0, 0.0, 30.0)]
    r = room("corridor", ((200.0, 510.0, 1000.0, 530.0), (200.0, 670.0, 1000.0, 690.0)))
    trials += [Trial("corridor", r, 260.0, c, h, 900.0, c)
               for h in (-30.0, -15.0, 0.0, 15.0, 30.0)]
    return tuple(rooms), tuple(trials)


ROOMS, TRIALS = _layout()
SITUATIONS = tuple(dict.fromkeys(t.situation for t in TRIALS))  # open, wall, corridor


def trial_counts() -> dict[str, int]:
    """Trials per situation (per robot)."""
    return {name: sum(t.situation == name for t in TRIALS) for name in SITUATIONS}


@dataclass
class Controllers:
    """Frozen rule bases as arrays: (A, P, 14) antecedents (RO | RA), (A, P) turns and speed
    steps, and the weights of eq. 1 with CR = CA = 1 (1 / MaxO, 1 / MaxA)."""

    antecedents: np.ndarray
    turn: np.ndarray
    speed: np.ndarray
    w_o: float
    w_a: float
    obstacle_genes: int

    def __len__(self) -> int:
        return len(self.antecedents)


def run(controllers: Controllers | None, world: WorldConfig, budget: int = BUDGET,
        seeker: bool = True, skip_cycles: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Each controller and, last (with ``seeker``), the hand-written light seeker through
    every trial: (capture tick or -1, collisions), each (agents, len(TRIALS)).
    ``skip_cycles=False`` runs every tick of a trial whose state has come back (the same
    results, slower: for the test that holds the shortcut to it)."""
    body = world.body
    n = 0 if controllers is None else len(controllers)
    if controllers is None:
        ants, turns, speeds = np.zeros((0, 1, 14)), np.zeros((0, 1)), np.zeros((0, 1))
        w_o = w_a = 0.0
        genes = 6
    else:
        ants = np.ascontiguousarray(controllers.antecedents, dtype=np.float64)
        turns = np.ascontiguousarray(controllers.turn, dtype=np.float64)
        speeds = np.ascontiguousarray(controllers.speed, dtype=np.float64)
        w_o, w_a, genes = controllers.w_o, controllers.w_a, controllers.obstacle_genes
    most = max(len(r.obstacles) for r in ROOMS)
    obstacles = np.zeros((len(ROOMS), most, 4))
    counts = np.array([len(r.obstacles) for r in ROOMS], dtype=np.int64)
    for i, room in enumerate(ROOMS):
        if room.obstacles:
            obstacles[i, :len(room.obstacles)] = room.obstacles
    poses = np.array([[t.x, t.y, t.heading, t.tx, t.ty] for t in TRIALS], dtype=np.float64)
    rooms = np.array([t.room for t in TRIALS], dtype=np.int64)
    from .trial_loop import run_trials  # numba: loaded only when trials run

    captured, collisions = run_trials(
        ants, turns, speeds, float(w_o), float(w_a), int(genes), n, n + int(seeker), poses, rooms,
        obstacles, counts, ROOM, *body_angles(body), float(body.radius),
        float(body.ir_range), float(body.ir_max), float(body.ir_exponent),
        float(body.light_max), float(body.light_half_distance), float(body.light_exponent),
        bool(body.light_blocked), float(body.max_turn), float(body.min_speed),
        float(body.max_speed), float(body.speed_step), float(body.start_speed),
        float(world.collision_gap), world.capture_mode == "light", float(world.capture_radius),
        float(world.capture_light_threshold), int(budget), bool(skip_cycles))
    return captured, collisions


def body_angles(body: BodyConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sensor mount and look angles in radians, and the look angles in degrees."""
    directions = np.asarray(body.sensor_directions, dtype=np.float64)
    return (np.radians(np.asarray(body.sensor_mounts, dtype=np.float64)),
            np.radians(directions), directions)
