"""World checkpoints: the whole simulated state at the end of a tick, in one msgpack file.

The world server writes one every ``checkpoint_every`` ticks (and at tick 0); a world
restarted with ``--resume`` loads it and goes on from that tick. What is saved is what the
next ticks depend on: every body's pose, speed, target, counters, undo stack, collision
and trail state, the events it has not yet been sent, the robots in contact, the robots
that left, and how many rows of the events and trails logs belong to the saved tick (the
rows after them are cut off on resume, so the logs hold each event once).
A ``copyable`` world's checkpoint (the server's is) also holds its physics log
(:class:`world.physics.SpaceLog`), and a restore replays it, so the space is the saved one to
the last bit and the restored world steps on as the saved one would have.

The file is replaced atomically (written aside, then renamed): a kill during a write
leaves the previous checkpoint whole.
"""

from __future__ import annotations

import os
import sys
from array import array
from collections import deque
from dataclasses import asdict
from pathlib import Path
from typing import Any

import msgpack

from antnav.base.protocol import Event, ProtocolError

from . import physics
from .results import CHECKPOINT_FILE as CHECKPOINT_FILE  # its file, named where it is light
from .scenario import Pose
from .sim import RobotBody, RobotStats, World

CHECKPOINT_VERSION = 1


class CheckpointError(Exception):
    """A checkpoint that cannot be loaded; the message names the file and the problem."""


def _stats_to_dict(s: RobotStats) -> dict:
    # Every counter, so that one added to RobotStats is checkpointed without a change here.
    d = asdict(s)
    d["trail_lengths"] = list(s.trail_lengths)
    return d


def _stats_from_dict(d: dict) -> RobotStats:
    counters: dict[str, Any] = {k: (list(map(float, v)) if k == "trail_lengths" else v)
                                for k, v in d.items()}
    return RobotStats(**counters)


def world_state(world: World, extra: dict | None = None) -> dict:
    """The state of ``world`` between two ticks, as plain values."""
    robots = []
    for rid in sorted(world.robots):
        r = world.robots[rid]
        x, y = r.body.position
        robots.append({"id": rid, "x": float(x), "y": float(y), "heading": r.heading,
                       "speed": r.speed, "target": r.target, "stats": _stats_to_dict(r.stats),
                       "history": [list(p) for p in r.history], "in_collision": r.in_collision,
                       "trail_start": r.trail_start, "retrace_left": r.retrace_left,
                       "events": [e.to_wire() for e in r.events]})
    return {"v": CHECKPOINT_VERSION, "scenario": world.scenario.to_dict(), "seed": world.seed,
            "config": world.config.to_dict(), "tick": world.tick, "robots": robots,
            "departed": [[rid, _stats_to_dict(s)] for rid, s in sorted(world.departed.items())],
            "contacts": sorted(list(pair) for pair in world._contacts),
            "events_logged": len(world.event_log), "trails_logged": len(world.trail_log),
            "series_logged": len(world.series_log),
            **({} if world._space_log is None else {"space_log": _log_to_dict(world._space_log)}),
            **(extra or {})}


def _log_to_dict(log: physics.SpaceLog) -> dict:
    # The velocities as the bytes of their doubles (little-endian: "order" says so).
    assert not log._pending, "a checkpoint is taken between two ticks"
    return {"steps": log.steps, "order": sys.byteorder, "velocities": log.velocities.tobytes(),
            "changes": [list(c) for c in log.changes]}


def _log_from_dict(d: dict) -> physics.SpaceLog:
    log = physics.SpaceLog()
    log.steps = int(d["steps"])
    velocities = array("d")
    velocities.frombytes(bytes(d["velocities"]))
    if d["order"] != sys.byteorder:
        velocities.byteswap()
    log.velocities = velocities
    log.changes = [(int(n), str(what), int(robot), float(x), float(y))
                   for n, what, robot, x, y in d["changes"]]
    # Checked before anything is replayed: what the changes leave present, step by step, is
    # how many velocities the log must hold (a damaged file is refused, not stepped through).
    present: set[int] = set()
    at = needed = 0
    for n, what, robot, _, _ in log.changes:
        if not at <= n <= log.steps or what not in (physics.ADD, physics.REMOVE, physics.PLACE):
            raise ValueError(f"a space log with a change {what!r} at step {n}")
        if (what == physics.ADD) == (robot in present):
            raise ValueError(f"a space log that {what}s robot {robot} twice or before adding it"
                             if what != physics.PLACE else f"a space log placing robot {robot}"
                             " before adding it")
        needed += 2 * len(present) * (n - at)
        at = n
        if what == physics.ADD:
            present.add(robot)
        elif what == physics.REMOVE:
            present.discard(robot)
    needed += 2 * len(present) * (log.steps - at)
    if needed != len(velocities):
        raise ValueError(f"a space log of {log.steps} steps with {len(velocities)} "
                         f"velocities, not {needed}")
    return log


def restore_world(world: World, state: dict) -> None:
    """Load ``state`` into a fresh ``world`` built from the same scenario, config and seed.

    Raises ValueError when the state does not belong to this world.
    """
    if world.robots or world.tick:
        raise ValueError("restore into a fresh world")
    for name, mine in (("scenario", world.scenario.to_dict()), ("seed", world.seed),
                       ("config", world.config.to_dict())):
        if _plain(state.get(name)) != _plain(mine):
            raise ValueError(f"saved for another {name}")
    try:
        bodies = _replayed_space(world, state)
        for d in state["robots"]:  # in id order, as the run added them
            if bodies is None:  # no physics log: the bodies are put where they were
                r = world.add_robot(int(d["id"]), Pose(float(d["x"]), float(d["y"]),
                                                       float(d["heading"])))
            else:
                r = _replayed_robot(world, d, bodies)
            r.speed = float(d["speed"])
            r.target = int(d["target"])
            r.stats = _stats_from_dict(d["stats"])
            # (x, y, heading, speed); a checkpoint from before headings were kept has
            # (x, y): the heading and speed of now stand in (only "ticks" retraces use them).
            r.history = deque((_history_entry(p, r.heading, r.speed) for p in d["history"]),
                              maxlen=world.body_config.max_retrace)
            r.retrace_left = int(d.get("retrace_left", 0))
            r.in_collision = bool(d["in_collision"])
            r.trail_start = None if d["trail_start"] is None else float(d["trail_start"])
            r.events = [Event.from_wire(e) for e in d["events"]]
        if bodies is not None and set(bodies) != set(world.robots):
            raise ValueError(f"the space log has robots {sorted(bodies)}, the checkpoint "
                             f"{sorted(world.robots)}")
        world.departed = {int(rid): _stats_from_dict(s) for rid, s in state["departed"]}
        world._contacts = {(int(a), int(b)) for a, b in state["contacts"]}
        world.tick = int(state["tick"])
    except (KeyError, TypeError, ValueError, IndexError, ProtocolError) as exc:
        # IndexError: a space log with fewer velocities than its steps need.
        raise ValueError(f"not a world state: {exc!r}") from None
    world._refresh_readings()  # readings follow from poses and targets


def _replayed_space(world: World, state: dict) -> dict | None:
    """With the saved world's physics log (a ``copyable`` world's): the space made again by
    replaying it onto this world's, so it is the saved space to the last bit, contacts and
    all (a space rebuilt from positions alone resolves the next contacts in another order:
    docs/RELIABILITY.md); the robots' bodies by id. None without one."""
    saved = state.get("space_log")
    if saved is None:
        return None
    log = _log_from_dict(saved)
    bodies = physics.replay(log, world._space, world.body_config.radius, world.config.substeps)
    world._space_log = log  # the log goes on, so the next checkpoint holds the whole run
    return bodies


def _replayed_robot(world: World, d: dict, bodies: dict) -> RobotBody:
    rid = int(d["id"])
    if rid not in bodies:
        raise ValueError(f"robot {rid} is not in the space log")
    body, shape = bodies[rid]
    if physics.position(body) != (float(d["x"]), float(d["y"])):
        raise ValueError(f"robot {rid}'s body is not where the checkpoint has it: "
                         f"{physics.position(body)} against {(d['x'], d['y'])}")
    r = RobotBody(id=rid, body=body, shape=shape, heading=float(d["heading"]),
                  speed=world.body_config.start_speed,
                  history=deque(maxlen=world.body_config.max_retrace))
    world.departed.pop(rid, None)
    world.robots[rid] = r
    world._reorder()
    return r


def _history_entry(p: list, heading: float, speed: float) -> tuple[float, ...]:
    entry = tuple(map(float, p))
    if len(entry) == 2:
        return (*entry, heading, speed)
    if len(entry) != 4:
        raise ValueError(f"a history entry of {len(entry)} values")
    return entry


def _plain(value):
    """Tuples and lists compare equal after a msgpack round trip."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def save(path: Path, state: dict) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as fh:
        fh.write(msgpack.packb(state))
        fh.flush()
        os.fsync(fh.fileno())
    tmp.replace(path)


def load(path: Path) -> dict:
    """The checkpoint at ``path``; CheckpointError naming the file when it is unusable."""
    try:
        state = msgpack.unpackb(path.read_bytes(), raw=False, strict_map_key=False)
    except (OSError, ValueError, TypeError, msgpack.UnpackException) as exc:
        # TypeError: a map whose key is a list or a map (unhashable).
        raise CheckpointError(f"{path}: not a readable world checkpoint ({exc})") from None
    if not isinstance(state, dict) or state.get("v") != CHECKPOINT_VERSION:
        raise CheckpointError(f"{path}: not a version-{CHECKPOINT_VERSION} world checkpoint")
    return state
