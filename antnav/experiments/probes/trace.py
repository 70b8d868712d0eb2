"""A probe's recording of a run: every tick and robot, what it sensed and did."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from antnav.base.settings import Profile
from antnav.swarm import Swarm
from antnav.world.scenario import Scenario

EVENT_KINDS = ("collision", "capture", "monotony", "contact")


@dataclass
class Trace:
    """Every tick and robot: the pose at the start of the tick, the current target, the
    competition's inputs (front IR then light) and the command the winner gave."""

    xy: np.ndarray  # (T, R, 2) float64
    heading: np.ndarray  # (T, R) float64, degrees
    target: np.ndarray  # (T, R) int8
    inputs: np.ndarray  # (T, R, ro + ra) int16
    turn: np.ndarray  # (T, R) int8, degrees, + clockwise
    speed: np.ndarray  # (T, R) int8, speed step
    events: np.ndarray  # (E, 3) int64: tick, robot, kind index into EVENT_KINDS
    trails: np.ndarray  # (K, 3) float64: tick, robot, length

    def save(self, path: Path) -> None:
        np.savez_compressed(path, **{k: getattr(self, k) for k in self.__dataclass_fields__})

    @classmethod
    def load(cls, path: Path) -> Trace:
        with np.load(path) as f:
            return cls(**{k: f[k] for k in cls.__dataclass_fields__})


def probe_run(scenario: Scenario, robots: int, ticks: int, seed: int, profile: Profile,
              ) -> tuple[Swarm, Trace]:
    """One pheromone-off run, stepped as every in-process run is (antnav.Swarm), and its
    trace recorded tick by tick by an observer: (the swarm after its run, Trace)."""
    swarm = Swarm(scenario, robots, seed, False, profile, ticks=ticks)
    genes = profile.brain.ro_genes + profile.brain.ra_genes
    xy = np.zeros((ticks, robots, 2), np.float64)
    heading = np.zeros((ticks, robots), np.float64)
    target = np.zeros((ticks, robots), np.int8)
    inputs = np.zeros((ticks, robots, genes), np.int16)
    turn = np.zeros((ticks, robots), np.int8)
    speed = np.zeros((ticks, robots), np.int8)

    def record(s: Swarm) -> None:  # after each tick: what that tick sensed and did
        t = s.tick - 1
        senses = list(s.senses.values())
        xy[t] = [(c.x, c.y) for c in senses]
        heading[t] = [c.heading for c in senses]
        target[t] = [c.target for c in senses]
        inputs[t] = s.inputs
        turn[t] = [s.acts[c.robot].turn for c in senses]
        speed[t] = [s.acts[c.robot].speed_step for c in senses]

    swarm.observe(record)
    swarm.run(ticks)
    world = swarm.world
    kind = {k: i for i, k in enumerate(EVENT_KINDS)}
    events = np.array([(t, r, kind[k]) for t, r, k in world.event_log],
                      dtype=np.int64).reshape(-1, 3)
    trails = np.array(world.trail_log, dtype=np.float64).reshape(-1, 3)
    return swarm, Trace(xy, heading, target, inputs, turn, speed, events, trails)
