"""The fig6a learnable probe (antnav.experiments.probes.learnable): approaches, rule lives
and their ends, and frozen rule bases driven in a world."""

import numpy as np
import pytest

from antnav import Swarm
from antnav.base.settings import load_profile
from antnav.experiments.probes import arena, learnable, lives, stage, world_trials
from antnav.world.scenario import load_scenario


def _rules_of(brain, rd, rv) -> None:
    """Every rule of ``brain`` with the consequents ``rd``, ``rv`` (its antecedents kept)."""
    rules = brain.rules
    rules.set_rules(rules.ro, rules.ra, np.broadcast_to(rd, rules.rd.shape),
                    np.broadcast_to(rv, rules.rv.shape))


def test_seeds_refuse_the_reserved_range(capsys):
    for bad in ("299-300", "150", "5-3", "x", ""):
        with pytest.raises(SystemExit) as refused:
            learnable.main(["probe", "--seeds", bad, "--out", "unused"])
        assert refused.value.code == 2
        assert capsys.readouterr().err.startswith(f"error: --seeds {bad!r}: ")


def test_behind_the_obstacle_is_near_it_with_the_line_to_the_target_crossing_it():
    rects = np.array([[475.0, 250.0, 525.0, 350.0]])
    targets = np.array([[360.0, 300.0], [640.0, 300.0]])
    xy = np.array([[[420.0, 300.0], [420.0, 300.0], [420.0, 420.0], [200.0, 300.0]]])
    target = np.array([[1, 0, 1, 1]])
    inside, blocked = arena.behind(arena.Arena(1000.0, 600.0, rects, targets, 35.0, 50.0), xy,
                                   target)
    # Facing T2 through the obstacle; T1 in sight; above the obstacle; far from it.
    assert inside.tolist() == [[True, False, False, False]]
    assert blocked.tolist() == [[True, False, False, True]]


def test_approaches_end_round_in_a_collision_in_monotony_or_backing_off():
    inside = np.array([0, 1, 1, 0, 1, 1, 0, 1, 0, 1, 0, 1, 1], bool)
    blocked = np.array([0, 1, 1, 0, 1, 1, 0, 1, 1, 1, 1, 1, 1], bool)
    collided = np.zeros(13, bool)
    monotony = np.zeros(13, bool)
    collided[5] = True
    monotony[9] = True
    assert lives.approaches(inside, blocked, collided, monotony) == [
        (1, 3, "round"), (4, 6, "collision"), (7, 8, "backed off"), (9, 10, "monotony"),
        (11, 13, "run ended")]


def test_a_rule_life_runs_from_one_write_of_its_slot_to_the_next():
    ticks, robots = 6, 1
    winner = np.array([[0], [0], [1], [0], [0], [1]])
    inside = np.array([[0], [1], [1], [0], [0], [0]], bool)
    round_ticks = np.array([[0], [1], [1], [0], [0], [0]], bool)
    capture = np.array([[0], [0], [0], [0], [1], [0]], bool)
    # Slot 0 rewritten by a collision at tick 3 (before that tick's competition, which the
    # new rule already wins), slot 1 by monotony at tick 5.
    writes = [(3, 0, ("collision",), [0]), (5, 0, ("monotony",), [1])]
    followed = lives.follow_lives(ticks, robots, winner, inside, round_ticks, capture, writes,
                                  3)
    by = {(x.slot, x.born): x for x in followed}
    first = by[(0, 0)]
    assert (first.acted, first.behind, first.round, first.ended, first.ended_by) == \
        (2, 1, 1, 3, "collision")
    second = by[(0, 3)]
    assert (second.acted, second.before_capture, second.ended, second.by) == (2, 1, -1, "collision")
    assert (by[(1, 0)].acted, by[(1, 0)].ended_by) == (1, "monotony")
    assert by[(1, 5)].acted == 1 and by[(2, 0)].acted == 0
    summary = lives.lives_summary(followed)
    assert summary["took a robot round"]["ended_by"]["collision"] == 1
    assert summary["took a robot round"]["ended_by"]["monotony"] == 1
    counts = lives.write_counts(writes, followed)
    assert counts["collision"]["had taken a robot round"] == 1
    assert counts["monotony"]["had acted behind"] == 1


def test_the_followed_run_is_the_inprocess_run_and_sees_every_generation():
    profile = load_profile("default")
    scenario = load_scenario("fig6a")
    ticks, seed = 600, 331
    plain = Swarm(scenario, 5, seed, False, profile, ticks=ticks)
    plain.run()
    swarm, xy, target, winner, writes, turn, speed = lives.followed_run(scenario, 5, ticks,
                                                                        seed, profile)
    assert swarm.world.event_log == plain.world.event_log
    generations = sum(b.stats.evolutions for b in swarm.brains.values())
    assert len(writes) == generations > 0
    assert (winner >= 0).all() and xy.shape == (ticks, 5, 2)
    kinds = sum(w[2] == ("collision",) for w in writes)
    assert kinds == sum(1 for _, _, k in swarm.world.event_log if k == "collision")


def test_frozen_rule_bases_drive_the_legs_and_the_wall_trials_in_a_world():
    from antnav.base.settings.brain_config import BodyInfo
    from antnav.robot.brain import Brain
    from antnav.robot.rulebase import RuleBase

    profile = load_profile("default")
    body = BodyInfo.from_wire(profile.world.body.announce())
    brain = Brain(0, 1, profile.brain, body)
    # Every rule goes straight on at full speed: from T1's centre facing T2 it meets the
    # obstacle and never captures; facing away it drives into the wall.
    _rules_of(brain, [1, 1, 1, 0, 0, 0, 0, 0, 0], 1)  # sign bits, magnitude 0; speed up
    straight = RuleBase.of(0, 0, brain.rules)
    legs = world_trials.leg_trials(load_scenario("fig6a"))
    assert len(legs) == 16 and legs[0].scenario.targets[0].x == 640.0
    captured, collisions = world_trials.drive(straight, legs[0], profile.world, profile.brain, 400)
    assert captured == -1 and collisions >= 1
    # The wall trials' rooms: straight on meets the wall; with the wall taken away it
    # reaches the target, 600 d.u. ahead, on the tick the loop's model gives at full speed.
    import dataclasses

    wall = world_trials.wall_trials()
    assert len(wall) == 9 and all(len(t.scenario.obstacles) == 1 for t in wall)
    ahead = next(t for t in wall if t.heading == 0.0)
    assert world_trials.drive(straight, ahead, profile.world, profile.brain, 1500)[0] == -1
    clear = dataclasses.replace(ahead, scenario=dataclasses.replace(ahead.scenario,
                                                                    obstacles=()))
    captured, collisions = world_trials.drive(straight, clear, profile.world, profile.brain, 1500)
    assert 0 < captured < 200 and collisions == 0


def test_the_stage_distance_and_its_declared_rule():
    paper = stage.PAPER_OFF
    assert stage.stage_distance(dict(paper)) == 0.0
    doubled = {k: 2 * v for k, v in paper.items()}
    assert stage.stage_distance(doubled) == pytest.approx(np.log(2))
    assert stage.stage_distance({**paper, "intact_trails": 0.0}) == \
        pytest.approx(abs(np.log(0.5 / 51.0)) / 4)

    def row(name, d, sd, gain):
        return {"name": name, "distance": d, "sd": sd, "solo_gain": gain}

    base = row("base", 0.9, 0.05, 0.0)
    # b and c are within the noise of the closest, a; c gains most in the solo trials.
    a, b, c, far = row("a", 0.50, 0.05, 0.1), row("b", 0.55, 0.05, 0.2), \
        row("c", 0.56, 0.04, 1.5), row("far", 0.80, 0.05, 9.0)
    chosen, near = stage.stage_choice([base, a, b, c, far])
    assert chosen["name"] == "c" and [r["name"] for r in near] == ["a", "b", "c"]
    # Gains within the tie go to the lower distance.
    chosen, _ = stage.stage_choice([base, a, b, row("c", 0.56, 0.04, 0.5)])
    assert chosen["name"] == "a"
    # Nothing is chosen unless it is closer than the base by more than the noise.
    chosen, near = stage.stage_choice([row("base", 0.52, 0.05, 0.0), a])
    assert chosen is None and {r["name"] for r in near} == {"a", "base"}


def test_extras_place_collisions_and_count_spinning_and_touching():
    room = arena.Arena.of(load_scenario("fig6a"), load_profile("default").world)
    ticks, robots = 8, 2
    xy = np.zeros((ticks, robots, 2))
    xy[:, 0] = (420.0, 300.0)  # behind the obstacle on T1's side
    xy[:, 1] = (40.0, 300.0)  # at the left wall
    xy[4:, 1] = (420.0, 370.0)  # from tick 4 on beside robot 0: centres 70 apart
    target = np.ones((ticks, robots), np.int8)
    turn = np.full((ticks, robots), 15, np.int8)
    speed = np.full((ticks, robots), 0.5, np.float32)
    log = [(1, 0, "collision"), (1, 1, "collision"), (2, 1, "capture"), (6, 1, "monotony")]
    ex = lives.extras(room, xy, target, turn, speed, log, 0.5)
    assert ex["collision_places"] == {"wall": 1, "obstacle": 1, "obstacle, target beyond": 1}
    assert ex["at_min_speed"] == [1.0] * 4 and ex["touching"] == [0.0, 0.0, 1.0, 1.0]
    assert ex["monotony_after_a_capture"] == 1 and ex["monotony_median_ticks_after_capture"] == 4
    spin = arena.spinning(np.full((60, 1), 15.0))
    assert not spin[:49].any() and spin[49:].all()


def test_a_rule_base_that_turns_fully_and_slows_down_stands_still_in_the_solo_trial():
    from antnav.base.settings.brain_config import BodyInfo
    from antnav.robot.brain import Brain
    from antnav.robot.rulebase import RuleBase

    profile = load_profile("default")
    brain = Brain(0, 1, profile.brain, BodyInfo.from_wire(profile.world.body.announce()))
    _rules_of(brain, 1, 0)  # +15 degrees; slow down
    spinner = RuleBase.of(0, 0, brain.rules)
    captures, collisions, span, speed, turn = world_trials.solo(
        spinner, load_scenario("fig6a"), 0, profile.world, profile.brain, ticks=400)
    assert (captures, collisions) == (0, 0)
    assert span < world_trials.STILL and speed == profile.body.min_speed and turn == 15.0
