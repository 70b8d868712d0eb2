"""World checkpoints: a restored world is the saved one, and bad files are named."""

from __future__ import annotations

import random

import msgpack
import pytest

from antnav.base.protocol import Act
from antnav.base.settings.world_config import WorldConfig
from antnav.world import checkpoint
from antnav.world.checkpoint import CheckpointError, restore_world, world_state
from antnav.world.scenario import load_scenario
from antnav.world.sim import World


def _acts(world: World, rng: random.Random) -> dict[int, Act]:
    return {rid: Act(tick=world.tick, robot=rid, turn=rng.uniform(-15, 15),
                     speed_step=rng.choice((-1, 0, 1)),
                     retrace=rng.randint(1, 10) if rng.random() < 0.03 else 0, events=[])
            for rid in sorted(world.robots)}


def _world(robots: int = 4, config: WorldConfig = WorldConfig()) -> World:
    w = World(load_scenario("fig4"), config, seed=3)
    for rid in range(robots):
        w.add_robot(rid)
    return w


@pytest.mark.parametrize("retrace_mode", ["jump", "ticks"])
def test_a_restored_world_senses_and_counts_what_the_saved_one_did(tmp_path, retrace_mode):
    config = WorldConfig(retrace_mode=retrace_mode)
    w = _world(config=config)
    rng = random.Random(1)
    for _ in range(1500):
        w.step(_acts(w, rng))
    if retrace_mode == "ticks":  # saved in the middle of a retrace
        w.step({rid: Act(tick=w.tick, robot=rid, turn=0.0, speed_step=0, retrace=10, events=[])
                for rid in sorted(w.robots)})
        assert all(w.retracing(rid) for rid in w.robots)
    w.remove_robot(2)  # a departed robot's counters travel too
    path = tmp_path / checkpoint.CHECKPOINT_FILE
    checkpoint.save(path, world_state(w))
    back = World(load_scenario("fig4"), config, seed=3)
    restore_world(back, checkpoint.load(path))
    assert back.tick == w.tick
    assert back.senses() == w.senses()  # poses, readings, targets and pending events
    assert back.all_stats() == w.all_stats()
    assert back._contacts == w._contacts
    for rid in w.robots:
        assert list(back.robots[rid].history) == list(w.robots[rid].history)
        assert back.robots[rid].trail_start == w.robots[rid].trail_start
        assert back.robots[rid].retrace_left == w.robots[rid].retrace_left
    for _ in range(5):  # the rest of a retrace goes on after the restore
        acts = _acts(w, rng)
        w.step(acts)
        back.step(acts)
    # (positions may part by rounding where bodies touch: docs/RELIABILITY.md)
    for rid in w.robots:
        assert back.robots[rid].retrace_left == w.robots[rid].retrace_left
        assert back.robots[rid].stats.retrace_ticks == w.robots[rid].stats.retrace_ticks


def test_a_checkpoint_of_another_world_is_refused(tmp_path):
    w = _world(2)
    state = msgpack.unpackb(msgpack.packb(world_state(w)), raw=False, strict_map_key=False)
    with pytest.raises(ValueError, match="seed"):
        restore_world(World(load_scenario("fig4"), WorldConfig(), seed=4), state)
    with pytest.raises(ValueError, match="scenario"):
        restore_world(World(load_scenario("fig6a"), WorldConfig(), seed=3), state)


@pytest.mark.parametrize("content", [b"", b"\xc1\xc1\xc1", msgpack.packb([1, 2]),
                                     msgpack.packb({"v": 99})])
def test_unreadable_checkpoints_name_the_file(tmp_path, content):
    path = tmp_path / checkpoint.CHECKPOINT_FILE
    path.write_bytes(content)
    with pytest.raises(CheckpointError, match=checkpoint.CHECKPOINT_FILE):
        checkpoint.load(path)


def test_a_checkpoint_with_wrong_fields_is_a_value_error(tmp_path):
    state = world_state(_world(2))
    state["robots"][0]["x"] = "left"
    with pytest.raises(ValueError, match="not a world state"):
        restore_world(World(load_scenario("fig4"), WorldConfig(), seed=3), state)


def test_a_copyable_world_restored_from_its_checkpoint_steps_on_as_the_straight_one(tmp_path):
    # A crowd in fig6b: bodies press on each other and on walls at the checkpoint, where a
    # space rebuilt from positions alone resolves the next contact in another order (the
    # first step after such a restore moved two touching bodies by ~1e-5). The physics log
    # in the checkpoint makes the same space again, so every later tick is the same bits.
    w = World(load_scenario("fig6b"), WorldConfig(), seed=300, copyable=True)
    for rid in range(6):
        w.add_robot(rid)
    rng = random.Random(1)
    for _ in range(600):
        w.step(_acts(w, rng))
    w.remove_robot(4)  # bodies removed and added again are in the log too
    for _ in range(200):
        w.step(_acts(w, rng))
    w.add_robot(4)
    for _ in range(200):
        w.step(_acts(w, rng))
    path = tmp_path / checkpoint.CHECKPOINT_FILE
    checkpoint.save(path, world_state(w))
    back = World(load_scenario("fig6b"), WorldConfig(), seed=300)
    restore_world(back, checkpoint.load(path))
    assert back.senses() == w.senses()
    events_before = len(w.event_log)
    for _ in range(800):
        acts = _acts(w, random.Random(w.tick))
        w.step(acts)
        back.step(acts)
        assert back.snapshot() == w.snapshot(), f"parted at tick {w.tick}"
    assert back.event_log == w.event_log[events_before:]
    assert back.all_stats() == w.all_stats()
    # and the restored world's own checkpoint holds the whole run's log
    assert world_state(back)["space_log"] == world_state(w)["space_log"]


def test_a_space_log_that_does_not_match_the_robots_is_refused(tmp_path):
    w = World(load_scenario("fig4"), WorldConfig(), seed=3, copyable=True)
    for rid in range(3):
        w.add_robot(rid)
    for _ in range(10):
        w.step(_acts(w, random.Random(w.tick)))
    state = world_state(w)
    state["robots"][0]["x"] += 1.0
    with pytest.raises(ValueError, match="not where the checkpoint has it"):
        restore_world(World(load_scenario("fig4"), WorldConfig(), seed=3), state)
    state = world_state(w)
    state["space_log"]["velocities"] = state["space_log"]["velocities"][:-8]
    with pytest.raises(ValueError, match="not a world state"):
        restore_world(World(load_scenario("fig4"), WorldConfig(), seed=3), state)
