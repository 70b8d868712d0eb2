"""The learning test's trial loop (antnav/experiments/trial_loop.py) is a model of its own: one
robot alone, no physics engine (docs/ARCHITECTURE.md says why). These tests hold it to the
world's moves: driven by the same commands from the same pose, a robot of the trial loop and
a robot of the world (antnav.world.sim.World, pymunk) reach the same target on the same tick,
and first touch the same wall on the same tick."""

from __future__ import annotations

import numpy as np
import pytest

from antnav.base.protocol import Act
from antnav.base.settings import WorldConfig
from antnav.experiments import trials
from antnav.world.scenario import Pose, Rect, Scenario, Target
from antnav.world.sim import World

POPULATION = 4


def _constant(turn: float, step: float) -> trials.Controllers:
    """A rule base whose every rule turns ``turn`` and changes speed by ``step``: whichever
    wins, the command is the same."""
    return trials.Controllers(np.zeros((1, POPULATION, 14)), np.full((1, POPULATION), turn),
                              np.full((1, POPULATION), step), 1.0, 1.0, 6)


def _world_ticks(trial: trials.Trial, turn: float, step: int, config: WorldConfig,
                 budget: int) -> tuple[int, list[int]]:
    """The world's capture tick (or -1) and collision ticks for one robot from the trial's
    pose, commanded (turn, step) every tick."""
    room = trials.ROOMS[trial.room]
    scenario = Scenario("trial", trials.ROOM, trials.ROOM,
                        tuple(Rect(*o) for o in room.obstacles), (Target(trial.tx, trial.ty),),
                        (Pose(trial.x, trial.y, trial.heading),), 1, budget)
    world = World(scenario, config, seed=0)
    world.add_robot(0, Pose(trial.x, trial.y, trial.heading))
    collisions = []
    for _ in range(budget):
        world.step({0: Act(tick=world.tick, robot=0, turn=turn, speed_step=step, retrace=0,
                                   events=[])})
        for t, _, kind in world.event_log[len(collisions):]:
            if kind == "capture":
                return t + 1, collisions
            if kind == "collision":
                collisions.append(t + 1)
    return -1, collisions


@pytest.mark.parametrize("turn, step", [(0.0, 0), (0.5, 0), (-1.0, 1), (0.3, 1)])
def test_the_open_trials_capture_on_the_worlds_tick(turn, step):
    config = WorldConfig()
    captured, _ = trials.run(_constant(turn, step), config, budget=400, seeker=False)
    opens = [i for i, t in enumerate(trials.TRIALS) if t.situation == "open"]
    compared = 0
    for i in opens:
        tick, hits = _world_ticks(trials.TRIALS[i], turn, step, config, 400)
        assert captured[0, i] == tick, (i, captured[0, i], tick)
        # The first contact with a wall on the same tick (after it, the world's body slides
        # along the wall and the trial's stays put: their later contacts may differ).
        assert (hits[0] if hits else -1) == _first_collision(_constant(turn, step), config,
                                                             i, 400)
        compared += tick > 0
    assert compared >= 1  # some of them do capture: the comparison is not of -1 with -1


def _first_collision(controllers: trials.Controllers, config: WorldConfig, trial: int,
                     budget: int) -> int:
    """The tick of the trial loop's first collision in ``trial`` (-1: none within budget):
    the shortest budget whose run counts one."""
    _, collisions = trials.run(controllers, config, budget=budget, seeker=False)
    if collisions[0, trial] == 0:
        return -1
    low, high = 1, budget  # collisions within `high` ticks, none within `low - 1`
    while low < high:
        mid = (low + high) // 2
        _, c = trials.run(controllers, config, budget=mid, seeker=False)
        low, high = (low, mid) if c[0, trial] else (mid + 1, high)
    return low


@pytest.mark.parametrize("turn, step", [(0.0, 1), (0.2, 0)])
def test_a_robot_drives_into_a_wall_on_the_worlds_tick(turn, step):
    config = WorldConfig()
    controllers = _constant(turn, step)
    walls = [i for i, t in enumerate(trials.TRIALS) if t.situation == "wall"]
    hit = 0
    for i in walls:
        tick, hits = _world_ticks(trials.TRIALS[i], turn, step, config, 300)
        first = _first_collision(controllers, config, i, 300)
        assert (hits[0] if hits else -1) == first, (i, hits[:1], first)
        hit += first > 0
    assert hit >= 3  # walls are met: the comparison is not of -1 with -1


def test_the_known_difference_a_fast_oblique_approach_stops_short_of_the_wall():
    # Trial 25 (a wall trial), turning 0.5 degrees a tick and speeding up: the world's body
    # moves into contact and collides at tick 66; the trial loop refuses the move that would
    # overlap the wall, so its body stops more than collision_gap away and touches only at
    # tick 119. docs/ARCHITECTURE.md ("The learning test's own model") says so; if this
    # changes, so must that page.
    config = WorldConfig()
    tick, hits = _world_ticks(trials.TRIALS[25], 0.5, 1, config, 300)
    assert hits[0] == 66
    assert _first_collision(_constant(0.5, 1), config, 25, 300) == 119
