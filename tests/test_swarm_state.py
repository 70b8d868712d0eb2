"""What antnav.Swarm holds between ticks, and what is made of it: a copy (copy.deepcopy,
pickle) goes on as the original, a run resumed after run(n) or result() is the straight run
(series too), and each robot's sense carries the pheromone under it, as in a distributed run.
"""

from __future__ import annotations

import copy
import pickle
from pathlib import Path

import numpy as np
import pytest
from msgspec import UNSET

import antnav
from antnav.base.protocol import Act, SenseReading
from antnav.pheromone.field import KIND_NAMES
from antnav.runs import PartialRunWarning
from antnav.world.scenario import Pose, Scenario, Target
from antnav.world.sim import World

COPIES = {"deepcopy": copy.deepcopy, "pickle": lambda s: pickle.loads(pickle.dumps(s))}


def _same_run(a: antnav.Swarm, b: antnav.Swarm, folder: Path) -> None:
    """Two swarms at the same tick hold the same run: the same summary but for its timing,
    and byte for byte the same events, trails, series, final field and rule bases at the
    quarters, as their folders hold them."""
    assert a.result().comparable() == b.result().comparable()
    a.write(folder / "a", render=False)
    b.write(folder / "b", render=False)
    written = {p.name for p in (folder / "a").iterdir()}
    assert written == {"summary.json", "events.csv", "trails.csv", "pheromone_field.json",
                       "rules.npz"} | ({"series.csv"} if a.every else set())
    for name in written:
        if name != "summary.json":
            assert (folder / "a" / name).read_bytes() == (folder / "b" / name).read_bytes(), name


# fig6b seed 300 is the reported case (learning rewrites rules from tick ~490 on); 8 robots
# in fig6b press against each other and the walls (ticks with a robot touching two bodies),
# where the order in which the physics resolves contacts changes the last bits.
# The literal profile retraces a collision tick by tick through the physics.
CASES = {"fig6b-3": dict(scenario="fig6b", robots=3, seed=300, ticks=600, every=70),
         "fig6b-8": dict(scenario="fig6b", robots=8, seed=9, ticks=600, every=70),
         "literal-8": dict(scenario="fig6b", robots=8, seed=9, ticks=600, profile="literal")}


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("how", COPIES)
def test_a_copied_swarm_goes_on_as_the_original(how, case, tmp_path):
    args = CASES[case]
    straight = antnav.Swarm(**args)
    straight.run()
    original = antnav.Swarm(**args)
    original.step(300)
    twin = COPIES[how](original)
    assert twin.tick == 300 and twin.totals == original.totals
    twin.run()
    original.run()
    _same_run(twin, straight, tmp_path / "twin")
    _same_run(original, straight, tmp_path / "original")


# -- resuming: the series of a run stepped in parts is the straight run's -------------------

SERIES = dict(scenario="fig6b", robots=3, seed=4, ticks=600, every=70)  # 600 = 8 * 70 + 40


def test_a_run_resumed_after_run_n_keeps_the_straight_series():
    straight = antnav.Swarm(**SERIES).run()
    resumed = antnav.Swarm(**SERIES)
    early = resumed.run(250)  # 250 is no multiple of 70: the run so far ends with its row
    assert sorted(set(early.series["tick"])) == [70, 140, 210, 250]
    again = resumed.run()
    assert again.series == straight.series and again.same_results(straight)
    assert sorted(set(again.series["tick"])) == [70, 140, 210, 280, 350, 420, 490, 560, 600]
    assert resumed.series == straight.series


def test_looking_at_the_run_mid_way_leaves_the_series_as_it_was(tmp_path):
    straight = antnav.Swarm(**SERIES).run()
    looked = antnav.Swarm(**SERIES)
    looked.step(100)
    mid = looked.result()
    assert list(mid.series["tick"]) == [70] * 3 + [100] * 3  # now: each robot's totals so far
    assert mid.series[mid.series["tick"] == 100]["captures"].sum() == mid.totals["captures"]
    looked.summary()
    assert looked.series == mid.series  # the swarm's series now is its result's
    looked.step(150)
    looked.result()
    looked.write(tmp_path / "mid", render=False)
    with pytest.warns(PartialRunWarning, match="stopped at tick 250 of 600"):
        assert antnav.Run.load(tmp_path / "mid").series == looked.result().series
    run = looked.run()
    assert run.series == straight.series and run.same_results(straight)
    assert 100 not in set(run.series["tick"]) and 250 not in set(run.series["tick"])


def test_a_copy_taken_after_result_keeps_the_straight_series():
    straight = antnav.Swarm(**SERIES).run()
    original = antnav.Swarm(**SERIES)
    original.run(300)
    twin = pickle.loads(pickle.dumps(original))
    assert twin.run().series == straight.series
    assert original.run().series == straight.series


# -- the pheromone under each robot, in its sense ------------------------------------------

def test_each_sense_carries_the_pheromone_under_its_robot():
    # After tick t the field's committed cells are those every read of tick t saw (its own
    # deposits wait for tick t + 1): the reading a distributed world brings in the Sense.
    swarm = antnav.Swarm(scenario="fig6b", robots=3, seed=4, ticks=600)
    field = swarm.pheromone_field
    seen, kinds = [], set()

    def look(s):
        for rid, sense in s.senses.items():
            assert sense.tick == s.tick - 1 and field.horizon == sense.tick
            row, col = field.cell_of(sense.x, sense.y)
            kind = KIND_NAMES[field.kinds[row, col]]
            assert sense.reading == SenseReading(kind=kind,
                                                 concentration=int(field.conc[row, col]))
            seen.append((rid, sense.reading.concentration))
            kinds.add(kind)

    swarm.observe(look)
    swarm.run()
    assert len(seen) == 3 * 600
    assert sum(1 for _, c in seen if c) > 50  # robots do walk on pheromone, of both kinds
    assert kinds == {"none", "attractive", "repulsive"}
    stats = swarm.world.all_stats()  # the world's time on pheromone counts the same readings
    assert [stats[r].pheromone_ticks for r in range(3)] == \
        [sum(1 for rid, c in seen if rid == r and c) for r in range(3)]
    # Without pheromone a distributed world sends none, and no robot asks.
    off = antnav.Swarm(scenario="fig6b", robots=3, seed=4, ticks=600, pheromone=False)
    off.step(10)
    assert all(sense.reading is UNSET for sense in off.senses.values())


def _crowd(copyable=True):
    """Six robots on a circle, all driving to its centre: they pile up there, each pushed by
    several others at once."""
    arena = Scenario(name="crowd", width=600.0, height=600.0, obstacles=(),
                     targets=(Target(300.0, 300.0), Target(50.0, 50.0)),
                     starts=(Pose(300.0, 300.0, 0.0),), robots=1, ticks=100)
    world = World(arena, seed=1, copyable=copyable)
    for rid in range(6):
        a = 2 * np.pi * rid / 6
        world.add_robot(rid, Pose(300 + 150 * np.cos(a), 300 + 150 * np.sin(a),
                                  float(np.degrees(a) + 180.0)))
    return world


def _drive(world, ticks):
    for _ in range(ticks):
        world.senses()
        world.step({rid: Act(tick=world.tick, robot=rid, turn=(-1.0) ** rid,
                             speed_step=1, retrace=3 if world.tick % 40 == 39 else 0,
                             events=[])
                    for rid in world.robots})


def _where(world):
    return [(rid, tuple(r.body.position), tuple(r.body.velocity), r.heading, r.speed,
             r.stats.to_dict()) for rid, r in sorted(world.robots.items())]


@pytest.mark.parametrize("how", COPIES)
def test_a_copied_world_pushes_its_robots_as_the_original(how):
    # Robots that come and go change the space too: the copy makes the same space again.
    def history(world):
        _drive(world, 60)
        world.remove_robot(2)
        _drive(world, 10)
        world.add_robot(7, Pose(300.0, 150.0, 90.0))
        _drive(world, 20)

    straight, original = _crowd(), _crowd()
    history(straight)
    history(original)
    twin = COPIES[how](original)
    assert _where(twin) == _where(original)
    for w in (straight, original, twin):
        _drive(w, 120)
    assert straight.totals()["robot_contacts"] > 10
    assert _where(twin) == _where(straight) and _where(original) == _where(straight)
    assert twin.event_log == straight.event_log


def test_a_world_that_keeps_no_physics_log_refuses_to_be_copied():
    world = _crowd(copyable=False)
    _drive(world, 5)
    for how in COPIES.values():
        with pytest.raises(TypeError, match=r"cannot be copied: .*pymunk.*copyable=True"):
            how(world)
