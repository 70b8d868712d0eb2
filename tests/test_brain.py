"""The navigation system against the paper's equations, worked by hand."""

import json
import math

import numpy as np
import pytest

from antnav.base.protocol import (
    ATTRACTIVE,
    CAPTURE,
    COLLISION,
    CONTACT,
    MONOTONY,
    REPULSIVE,
    Event,
    PheromoneReading,
    Sense,
    SenseReading,
    encode,
)
from antnav.base.settings.brain_config import BodyInfo, BrainConfig
from antnav.robot import evolution, rulebase
from antnav.robot.brain import Brain, pheromone_factors
from antnav.robot.rules import (
    JointCompetition,
    RulePopulation,
    decode_direction,
    decode_speed,
    joint_winners,
)

FIG3_RO = [900, 900, 900, 700, 90, 50]
FIG3_RA = [0, 0, 20, 100, 350, 100, 20, 0]
FIG3_RD = [1, 1, 0, 0, 0, 0, 0, 1, 1]
FIG3_RV = [0, 0, 1, 1, 1]


def test_figure3_rule_turns_minus_3_degrees_and_speeds_up():
    assert decode_direction(np.array(FIG3_RD)) == -3.0
    assert decode_speed(np.array(FIG3_RV)) == 1


@pytest.mark.parametrize("bits,expected", [
    ([1, 1, 1, 0, 0, 1, 1, 1, 1], 15.0),   # three ones among the sign bits: positive
    ([0, 0, 0, 0, 0, 1, 1, 1, 1], -15.0),
    ([1, 1, 1, 1, 1, 0, 0, 0, 0], 0.0),
    ([0, 1, 0, 1, 1, 1, 0, 1, 0], 10.0),
])
def test_direction_decoding_majority_sign_and_binary_magnitude(bits, expected):
    assert decode_direction(np.array(bits)) == expected


@pytest.mark.parametrize("bits,expected", [([0, 0, 0, 0, 0], -1), ([1, 1, 0, 0, 0], -1),
                                           ([1, 1, 1, 0, 0], 1), ([1, 1, 1, 1, 1], 1)])
def test_speed_decoding_majority(bits, expected):
    assert decode_speed(np.array(bits)) == expected


def make_population(n=3):
    config = BrainConfig(population=n)
    return RulePopulation(config, BodyInfo(), np.random.default_rng(0))


def test_equation_1_similarity_worked_example():
    pop = make_population(2)
    pop.set_rule(0, FIG3_RO, FIG3_RA, FIG3_RD, FIG3_RV)
    pop.set_rule(1, [0] * 6, [0] * 8, FIG3_RD, FIG3_RV)
    eo = np.array([900, 900, 900, 700, 90, 50], dtype=float)
    ea = np.array([0, 0, 20, 100, 350, 100, 20, 100], dtype=float)  # one light reading differs
    s = pop.similarity(eo, ea, cr=1.0, ca=1.0)
    max_o, max_a = 1023 * math.sqrt(6), 500 * math.sqrt(8)
    assert s[0] == pytest.approx(0 + 100 / max_a)
    assert s[1] == pytest.approx(np.linalg.norm(eo) / max_o + np.linalg.norm(ea) / max_a)
    assert pop.winner(eo, ea) == 0
    # CR and CA weigh the two terms (eq. 1).
    s2 = pop.similarity(eo, ea, cr=2.0, ca=3.0)
    assert s2[1] == pytest.approx(2 * np.linalg.norm(eo) / max_o + 3 * np.linalg.norm(ea) / max_a)


def test_pheromone_changes_the_winner_through_cr_and_ca():
    pop = make_population(2)
    # Rule 0 matches the obstacle part exactly, rule 1 the target part exactly.
    eo = np.array([500] * 6, dtype=float)
    ea = np.array([200] * 8, dtype=float)
    pop.set_rule(0, eo, [0] * 8, FIG3_RD, FIG3_RV)
    pop.set_rule(1, [0] * 6, ea, FIG3_RD, FIG3_RV)
    neutral = pop.similarity(eo, ea)
    assert neutral[0] == pytest.approx(200 / 500)   # 0.4: only the target term is off
    assert neutral[1] == pytest.approx(500 / 1023)  # 0.489: only the obstacle term is off
    assert pop.winner(eo, ea) == 0
    # On attractive ground (CA = 5) target mismatches cost more: the target rule wins.
    cr, ca = pheromone_factors(PheromoneReading(0, ATTRACTIVE, 40), 10.0)
    assert (cr, ca) == (1.0, 5.0)
    assert pop.winner(eo, ea, cr, ca) == 1
    # On repulsive ground (CR = 5) obstacle mismatches cost more: the obstacle rule wins.
    cr, ca = pheromone_factors(PheromoneReading(0, REPULSIVE, 40), 10.0)
    assert (cr, ca) == (5.0, 1.0)
    assert pop.winner(eo, ea, cr, ca) == 0


@pytest.mark.parametrize("kind,conc,expected", [
    (REPULSIVE, 7, (1.7, 1.0)), (ATTRACTIVE, 40, (1.0, 5.0)), ("none", 0, (1.0, 1.0)),
    (ATTRACTIVE, 0, (1.0, 1.0)),
])
def test_equation_4_pheromone_factors(kind, conc, expected):
    assert pheromone_factors(PheromoneReading(0, kind, conc), 10.0) == pytest.approx(expected)
    assert pheromone_factors(None, 10.0) == (1.0, 1.0)


def test_equation_2_turn_reflex():
    turns = np.array([-15.0, -3.0, 0.0, 15.0])
    # Left collision: the reflex turns clockwise (+15), away from the obstacle.
    assert evolution.collision_direction_error(turns, True).tolist() == [30, 18, 15, 0]
    assert evolution.collision_direction_error(turns, False).tolist() == [0, 12, 15, 30]


def test_equation_3_capture_angle():
    turns = np.array([-15.0, -3.0, 10.0])
    assert evolution.capture_direction_error(turns, -10.0).tolist() == [5, 7, 20]


def test_speed_evaluation_prefers_the_slow_down_pattern():
    rv = np.array([[0, 0, 0, 0, 0], [0, 0, 1, 1, 1], [1, 1, 1, 1, 1]])
    assert evolution.slow_down_distance(rv).tolist() == [0, 3, 5]


@pytest.mark.parametrize("captures,rate", [(0, 10), (1, 10), (2, 8), (3, 7), (4, 6), (5, 5),
                                           (6, 4), (7, 3), (8, 2), (9, 1), (50, 1)])
def test_table_1_procreation_rate(captures, rate):
    assert evolution.procreation_rate(captures, BrainConfig().procreation_table) == rate


def test_offspring_count_never_below_one():
    assert evolution.offspring_count(10, 100) == 10
    assert evolution.offspring_count(1, 100) == 1
    assert evolution.offspring_count(1, 20) == 1


def test_rank_weights_and_roulette_favour_small_errors():
    w = evolution.rank_weights(np.array([3.0, 1.0, 2.0]))
    assert w.tolist() == [1, 3, 2]
    picks = evolution.roulette_pairs(w, 3000, np.random.default_rng(1)).ravel()
    counts = np.bincount(picks, minlength=3) / picks.size
    assert counts == pytest.approx([1 / 6, 3 / 6, 2 / 6], abs=0.02)


def test_one_point_crossover_swaps_tails():
    genes = np.array([[1, 1, 1, 1], [2, 2, 2, 2]])
    children = evolution.one_point_crossover(genes, np.array([[0, 1]]), np.random.default_rng(3))
    a, b = children
    cut = int(np.argmax(a != 1))
    assert 1 <= cut <= 3
    assert a.tolist() == [1] * cut + [2] * (4 - cut)
    assert b.tolist() == [2] * cut + [1] * (4 - cut)


def test_collision_evolution_replaces_rules_with_offspring_near_the_situation():
    pop = RulePopulation(BrainConfig(), BodyInfo(), np.random.default_rng(5))
    eo = np.array([1000, 1000, 1000, 0, 0, 0], dtype=float)
    ea = np.zeros(8)
    before = pop.similarity(eo, ea).copy()
    slots = evolution.evolve(pop, eo, ea,
                             evolution.collision_direction_error(pop.turn, True), 10,
                             np.random.default_rng(6))
    assert len(set(slots.tolist())) == 10
    after = pop.similarity(eo, ea)
    # Offspring come from parents picked by similarity: on average closer than the population.
    assert after[slots].mean() < before.mean()


def test_monotony_replaces_the_acting_rules_with_the_least_strength():
    pop = make_population(5)
    ro_before = pop.ro.copy()
    usage = np.array([0, 7, 0, 3, 1])
    strength = np.array([-50.0, 20.0, -90.0, -5.0, -5.0])  # rule 2 never acted
    slots = evolution.replace_monotonous(pop, usage, strength, 2, np.random.default_rng(0))
    assert slots.tolist() == [3, 4]  # tie on strength: both replaced; rule 1 earned light
    assert np.array_equal(pop.ro[[0, 1, 2]], ro_before[[0, 1, 2]])
    slots = evolution.replace_monotonous(pop, usage, strength, 1, np.random.default_rng(0))
    assert slots.tolist() == [3]  # same strength: the rule that acted more goes first


# -- the brain through its two calls -------------------------------------------


def sense(tick, x=100.0, y=100.0, events=(), ir=None, light=None):
    return Sense(tick=tick, robot=0, ir=ir or [0] * 8, light=light or [0, 0, 50, 50, 0, 0, 0, 0],
                 x=x, y=y, heading=0.0, speed=2.0, target=0, events=list(events))


def collision(ir=None):
    return Event(COLLISION, ir or [1000, 900, 800, 10, 0, 0, 0, 0], [0] * 8, target=-1, other=-1)


def capture(light=None):
    return Event(CAPTURE, [0] * 8, light or [0, 0, 400, 300, 0, 0, 0, 0], target=0, other=-1)


def drive(brain, ticks, start=0, step=2.0):
    for t in range(start, start + ticks):
        brain.observe(sense(t, x=100.0 + step * t))
        brain.decide(None)


def test_collision_retraces_last_ten_points_backwards_as_repulsive():
    brain = Brain(0, seed=1)
    drive(brain, 12)
    deposits = brain.observe(sense(12, x=124.0, events=[collision()]))
    act = brain.decide(None)
    assert act.retrace == 10
    assert len(deposits) == 1 and deposits[0].kind == REPULSIVE
    xs = [p[0] for p in deposits[0].points]
    assert xs == [124.0 - 2 * i for i in range(10)]  # newest first: backwards
    assert brain.stats.collisions == 1


def test_capture_marks_ten_points_and_intact_trail_marks_whole_trajectory():
    brain = Brain(0, seed=1)
    drive(brain, 20)
    first = brain.observe(sense(20, x=140.0, events=[capture()]))
    brain.decide(None)
    assert [d.kind for d in first] == [ATTRACTIVE]  # no trail yet: nothing before
    assert len(first[0].points) == 10
    drive(brain, 30, start=21)
    second = brain.observe(sense(51, x=202.0, events=[capture()]))
    brain.decide(None)
    assert [d.kind for d in second] == [ATTRACTIVE, ATTRACTIVE]
    trail = second[1].points
    assert trail[0] == (140.0, 100.0) and trail[-1] == (202.0, 100.0)
    assert len(trail) == 32
    assert brain.stats.intact_trails == 1
    assert brain.stats.trail_length_sum == pytest.approx(62.0)
    assert [d.seq for d in first + second] == [0, 1, 2]


def test_collision_between_captures_breaks_the_trail_but_contact_does_not():
    brain = Brain(0, seed=2)
    drive(brain, 5)
    brain.observe(sense(5, events=[capture()]))
    brain.decide(None)
    brain.observe(sense(6, events=[Event(CONTACT, [0] * 8, [0] * 8, target=-1, other=1)]))
    brain.decide(None)
    out = brain.observe(sense(7, events=[capture()]))
    brain.decide(None)
    assert len(out) == 2 and brain.stats.intact_trails == 1
    brain.observe(sense(8, events=[collision()]))
    brain.decide(None)
    out = brain.observe(sense(9, events=[capture()]))
    brain.decide(None)
    assert len(out) == 1 and brain.stats.intact_trails == 1


def test_robot_contact_triggers_no_evolution():
    brain = Brain(0, seed=3)
    drive(brain, 3)
    rules = brain.rules.state()
    brain.observe(sense(3, events=[Event(CONTACT, [900] * 8, [0] * 8, target=-1, other=2)]))
    assert brain.rules.state() == rules
    assert brain.stats.evolutions == 0


def test_consecutive_captures_lower_the_procreation_rate_and_collision_resets_it():
    brain = Brain(0, seed=4)
    changed = []
    for t in range(12):
        before = brain.rules.state()
        brain.observe(sense(t, events=[capture()]))
        brain.decide(None)
        after = brain.rules.state()
        changed.append(sum(a != b for a, b in zip(before["ro"], after["ro"])))
    # Offspring per capture follow Table 1 (the replaced rules can at most equal the count).
    assert all(c <= r for c, r in zip(changed, [10, 8, 7, 6, 5, 4, 3, 2, 1, 1, 1, 1]))
    assert brain.consecutive_captures == 12
    brain.observe(sense(12, events=[collision()]))
    assert brain.consecutive_captures == 0


def test_monotony_after_too_long_without_capture():
    config = BrainConfig(monotony_steps=30)
    brain = Brain(0, seed=5, config=config)
    events = []
    for t in range(65):
        brain.observe(sense(t))
        events += brain.decide(None).events
    assert events == [MONOTONY, MONOTONY]
    assert brain.stats.monotony == 2


def test_monotony_when_turning_in_circles():
    def first_monotony(config):
        brain = Brain(0, seed=6, config=config)
        brain.rules.rd[:] = [1, 1, 1, 0, 0, 0, 1, 1, 1]  # every rule turns +7 degrees
        brain.rules.refresh()
        for t in range(100):
            brain.observe(sense(t))
            if brain.decide(None).events:
                return t
        return None

    # The circling test with a window of 50 turns and 360 degrees (legacy's and literal's; the
    # default profile turns it off).
    circling = BrainConfig(monotony_turn_window=50, monotony_turn_threshold=360.0)
    # 50 turns of 7 degrees make 350 < 360: a window of 50 never fills up to the threshold.
    assert first_monotony(circling) is None
    # 15-degree turns: the 50-turn window holds 750 >= 360 once full, at tick 50.
    brain = Brain(0, seed=6, config=circling)
    brain.rules.rd[:] = [1, 1, 1, 0, 0, 1, 1, 1, 1]
    brain.rules.refresh()
    flagged = []
    for t in range(60):
        brain.observe(sense(t))
        if brain.decide(None).events:
            flagged.append(t)
    assert flagged == [50]


def test_same_seed_same_decisions_and_different_robots_differ():
    def run(robot, seed):
        brain = Brain(robot, seed=seed)
        acts = []
        for t in range(200):
            events = [collision()] if t % 37 == 5 else [capture()] if t % 23 == 7 else []
            brain.observe(sense(t, x=float(t), events=events,
                                light=[t % 500, 0, 0, 0, 0, 0, 0, 0]))
            acts.append(brain.decide(None).to_wire())
        return acts

    assert run(0, 9) == run(0, 9)
    assert run(0, 9) != run(1, 9)


def test_pheromone_off_deposits_nothing():
    brain = Brain(0, seed=1, pheromone=False)
    drive(brain, 12)
    assert brain.observe(sense(12, events=[collision()])) == []
    assert brain.decide(PheromoneReading(12, REPULSIVE, 40)).retrace == 10


def test_state_round_trip_restores_rules_and_generator():
    a = Brain(0, seed=1)
    drive(a, 5)
    a.observe(sense(5, events=[collision()]))
    a.decide(None)
    b = Brain(0, seed=99)
    b.load_state(a.state())
    assert b.rules.state() == a.rules.state()
    assert b.rng.random() == a.rng.random()


def test_offspring_replace_the_rules_least_similar_to_the_event():
    pop = RulePopulation(BrainConfig(replacement="least_similar"), BodyInfo(),
                         np.random.default_rng(8))
    eo = np.array([800, 900, 1000, 200, 0, 0], dtype=float)
    ea = np.array([0, 0, 100, 100, 0, 0, 0, 0], dtype=float)
    least_similar = set(np.argsort(pop.similarity(eo, ea))[-7:].tolist())
    slots = evolution.evolve(pop, eo, ea, evolution.collision_direction_error(pop.turn, True),
                             7, np.random.default_rng(9))
    assert set(slots.tolist()) == least_similar


def _learnt(brain: Brain) -> Brain:
    """``brain`` after five plain ticks and a collision: rules, counters and seq moved on."""
    drive(brain, 5)
    brain.observe(sense(5, events=[collision()]))
    brain.decide(None)
    return brain


def test_checkpoint_round_trip_and_bad_files(tmp_path):
    from antnav.robot import persistence

    a = _learnt(Brain(3, seed=1))
    path = persistence.path_for(tmp_path, 3)
    persistence.save(a, path, tick=5)
    b = Brain(3, seed=42)
    assert persistence.load(b, path) == {"robot": 3, "tick": 5, "run": None, "journal": None,
                                         "next_tick": None}
    assert b.rules.state() == a.rules.state() and b.stats == a.stats
    assert b.state()["seq"] == a.state()["seq"] == 1
    assert b.rng.random() == a.rng.random()
    with pytest.raises(persistence.CheckpointError, match="belongs to robot 3"):
        persistence.load(Brain(4, seed=1), path)
    path.write_text("{not json")
    with pytest.raises(persistence.CheckpointError, match=str(path)):
        persistence.load(Brain(3, seed=1), path)


def test_a_checkpoint_is_resumed_only_in_the_run_that_saved_it(tmp_path):
    from antnav.robot import persistence

    a = _learnt(Brain(3, seed=1))
    path = persistence.path_for(tmp_path, 3)
    persistence.save(a, path, tick=5, run="run-a")
    fresh = Brain(3, seed=1)
    untouched = fresh.state()
    with pytest.raises(persistence.OtherRunCheckpoint, match="run-a"):
        persistence.load(fresh, path, run="run-b")
    assert fresh.state() == untouched
    assert persistence.load(fresh, path, run="run-a")["run"] == "run-a"
    assert fresh.rules.state() == a.rules.state()
    # Either side without a run id (a world or a file from before protocol 1.3): taken as is.
    assert persistence.load(Brain(3, seed=1), path)["tick"] == 5
    persistence.save(a, path, tick=6)
    assert persistence.load(Brain(3, seed=1), path, run="run-b")["tick"] == 6


def test_a_robot_in_a_new_run_ignores_the_rule_base_of_an_old_one(tmp_path, caplog):
    """A folder reused across runs (python -m antnav.robot's default runs/robots) must not carry a
    rule base into another run: that run would not be the one its seed names."""
    from antnav.robot import persistence
    from antnav.robot.node import RobotNode
    from antnav.world.scenario import load_scenario
    from antnav.world.sim import World

    info = {"seed": 1, "pheromone": True, "body": World(load_scenario("fig4")).info()["body"]}
    old = RobotNode(None, 3, info={**info, "run": "old"}, checkpoint_dir=tmp_path)
    _learnt(old.brain)
    old._last_tick = 5
    old.save_checkpoint()
    learnt = old.brain.rules.state()
    assert learnt != Brain(3, seed=1).rules.state()

    with caplog.at_level("WARNING", logger="robot.node"):
        new = RobotNode(None, 3, info={**info, "run": "new"}, checkpoint_dir=tmp_path)
    assert new.brain.rules.state() == Brain(3, seed=1).rules.state()
    assert "fresh rule base" in caplog.text
    same = RobotNode(None, 3, info={**info, "run": "old"}, checkpoint_dir=tmp_path)
    assert same.brain.rules.state() == learnt
    new._last_tick = 7
    new.save_checkpoint()  # the new run's file replaces the old one
    assert json.loads(persistence.path_for(tmp_path, 3).read_text())["run"] == "new"


def test_joint_winners_are_each_populations_own_winners_bit_for_bit():
    """The in-process runner's batched competition picks what each robot's decide() would."""
    rng = np.random.default_rng(11)
    pops = [RulePopulation(BrainConfig(), BodyInfo(), np.random.default_rng(i)) for i in range(7)]
    for _ in range(200):
        readings = np.concatenate([rng.integers(0, 1024, (7, 6)), rng.integers(0, 501, (7, 8))],
                                  axis=1).astype(np.float64)
        readings[0] = pops[0]._antecedents[3]  # an exact match: similarity 0
        cr = rng.choice([1.0, 1.5, 2.25], 7)
        ca = rng.choice([1.0, 1.75, 3.0], 7)
        expected = [p.joint_winner(readings[i], cr[i], ca[i]) for i, p in enumerate(pops)]
        assert joint_winners(pops, readings, cr, ca) == expected
        assert expected[0] == 3


def test_winners_of_many_readings_are_joint_winner_of_each_and_each_term_alone():
    rules = RulePopulation(BrainConfig(), BodyInfo(), np.random.default_rng(4))
    rng = np.random.default_rng(5)
    readings = np.concatenate([rng.integers(0, 1024, (300, 6)), rng.integers(0, 501, (300, 8))],
                              axis=1).astype(float)
    readings[:100, :6] = 0  # the open: no obstacle in sight
    readings[100] = rules._antecedents[17]  # an exact match
    for cr, ca in ((1.0, 1.0), (2.25, 1.0), (1.0, 3.0)):
        win = rules.winners(readings, cr, ca, chunk=64)  # chunks of the rows: the same winners
        assert win.tolist() == [rules.joint_winner(r, cr, ca) for r in readings]
    assert win[100] == 17
    # Either term alone: the nearest obstacle antecedent, the nearest light antecedent.
    assert rules.winners(readings, 1.0, 0.0).tolist() == \
        [int(np.linalg.norm(rules.ro - r[:6], axis=1).argmin()) for r in readings]
    assert rules.winners(readings, 0.0, 1.0).tolist() == \
        [int(np.linalg.norm(rules.ra - r[6:], axis=1).argmin()) for r in readings]


def test_set_rules_replaces_every_rule_and_what_the_competition_derives_from_it():
    config = BrainConfig()
    source = RulePopulation(config, BodyInfo(), np.random.default_rng(1))
    pops = [RulePopulation(config, BodyInfo(), np.random.default_rng(i)) for i in (2, 3)]
    competition = JointCompetition(pops)  # bound to a shared buffer: set in place
    target = pops[0]
    target.set_rules(source.ro.astype(np.int16), source.ra.astype(np.int16), source.rd,
                     source.rv)
    assert target.state() == source.state()
    assert (target.turn == source.turn).all() and (target.speed == source.speed).all()
    readings = np.random.default_rng(6).integers(0, 501, (20, 14)).astype(float)
    assert [competition.winners([r, r], [1.0, 1.0], [1.0, 1.0])[0] for r in readings] == \
        [source.joint_winner(r) for r in readings]
    with pytest.raises(ValueError, match="ro of shape"):
        target.set_rules(source.ro[:10], source.ra, source.rd, source.rv)
    assert target.state() == source.state()  # refused before anything was written


def test_a_kept_rule_base_becomes_a_population_with_the_same_rules():
    config = BrainConfig(max_o_scale=3.0)
    brain = Brain(2, seed=7, config=config)
    base = rulebase.RuleBase.of(2, 100, brain.rules)
    rules = base.population(config, BodyInfo())
    assert rules.state() == brain.rules.state() and rules.max_o == brain.rules.max_o
    reading = np.full(14, 200.0)
    assert rules.joint_winner(reading) == brain.rules.joint_winner(reading)


def test_one_compiled_competition_of_every_brain_stays_each_brains_own_as_rules_evolve():
    """JointCompetition keeps the populations' antecedents in one buffer; evolution and
    monotony write into it, so its winners stay joint_winner's, bit for bit."""
    rng = np.random.default_rng(12)
    config = BrainConfig(max_o_scale=3.0)
    pops = [RulePopulation(config, BodyInfo(), np.random.default_rng(i)) for i in range(5)]
    competition = JointCompetition(pops)
    assert competition.joint
    for step in range(120):
        readings = np.concatenate([rng.integers(0, 1024, (5, 6)), rng.integers(0, 501, (5, 8))],
                                  axis=1).astype(np.float64)
        cr = rng.choice([1.0, 1.5, 2.25], 5)
        ca = rng.choice([1.0, 1.75, 3.0], 5)
        expected = [p.joint_winner(readings[i], cr[i], ca[i]) for i, p in enumerate(pops)]
        assert competition.winners(readings.tolist(), cr.tolist(), ca.tolist()) == expected
        # and straight from the world's sensor arrays (ints, 8 columns each)
        ir = np.concatenate([readings[:, :6], rng.integers(0, 1024, (5, 2))], axis=1)
        light = readings[:, 6:]
        assert competition.winners_of_readings(ir.astype(np.int64), light.astype(np.int64),
                                               cr.tolist(), ca.tolist()) == expected
        i = step % 5
        if step % 3 == 0:  # a generation writes its offspring into the shared buffer
            evolution.evolve(pops[i], readings[i, :6], readings[i, 6:],
                             evolution.capture_direction_error(pops[i].turn, -10.0), 10, rng)
        elif step % 3 == 1:  # monotony replaces rules by random ones
            pops[i].randomise(np.array([0, 7, 42]), rng)
        else:  # a restored rule base (a full refresh) lands in the buffer too
            pops[i].load_state(RulePopulation(config, BodyInfo(), rng).state())
    sizes = [RulePopulation(BrainConfig(population=p), BodyInfo(), rng) for p in (50, 100)]
    assert not JointCompetition(sizes).joint  # different shapes: each competes on its own
    reading = np.zeros(14)
    assert JointCompetition(sizes).winners([reading, reading], [1.0, 1.0], [1.0, 1.0]) == \
        [p.joint_winner(reading) for p in sizes]
    zeros = np.zeros((2, 8), dtype=np.int64)
    assert JointCompetition(sizes).winners_of_readings(zeros, zeros, [1.0, 1.0], [1.0, 1.0]) \
        == [p.joint_winner(reading) for p in sizes]


# -- readings of the text that are options (docs/CONFIG.md) -----------------------------


def test_relative_reflex_alters_the_acting_rules_turn_by_15():
    turns = np.array([-15.0, -3.0, 0.0, 15.0])
    # The rule that acted turned -10: a left collision asks for -10 + 15 = +5.
    assert evolution.collision_direction_error(turns, True, -10.0).tolist() == [20, 8, 5, 10]
    # +10 on a right collision asks for -5; +12 on a left one is clipped to the range: +15.
    assert evolution.collision_direction_error(turns, False, 10.0).tolist() == [10, 2, 5, 20]
    assert evolution.collision_direction_error(turns, True, 12.0).tolist() == [30, 18, 15, 0]


def test_relative_reflex_takes_the_turn_of_the_rule_that_acted(monkeypatch):
    brain = Brain(0, seed=2, config=BrainConfig(reflex="relative"))
    brain.rules.rd[:] = [0, 0, 0, 0, 0, 1, 0, 1, 0]  # every rule turns -10
    brain.rules.refresh()
    drive(brain, 3)
    brain.rules.rd[0] = [1, 1, 1, 0, 0, 0, 1, 0, 1]  # +5: the reflex's own target on the left
    brain.rules.refresh()
    errors = []
    original = evolution.collision_direction_error
    monkeypatch.setattr(evolution, "collision_direction_error",
                        lambda *a: errors.append(original(*a)) or errors[-1])
    brain.observe(sense(3, events=[collision()]))  # left collision (left sensors higher)
    assert errors[0][0] == 0.0 and set(errors[0][1:].tolist()) == {15.0}


def test_monotony_timer_restarts_at_collisions_only_when_asked():
    def monotony_ticks(reset):
        brain = Brain(0, seed=5, config=BrainConfig(monotony_steps=30,
                                                    monotony_timer_reset=reset))
        flagged = []
        for t in range(55):
            brain.observe(sense(t, events=[collision()] if t == 20 else []))
            if brain.decide(None).events:
                flagged.append(t)
        return flagged

    assert monotony_ticks("capture") == [29]  # 30 steps since the start, collision or not
    assert monotony_ticks("event") == [50]  # 30 steps after the collision at tick 20


def test_monotony_reports_its_cause_and_circling_can_be_turned_off():
    brain = Brain(0, seed=6, config=BrainConfig(monotony_steps=80, monotony_turn_window=50,
                                                monotony_turn_threshold=360.0))
    brain.rules.rd[:] = [1, 1, 1, 0, 0, 1, 1, 1, 1]  # every rule turns +15
    brain.rules.refresh()
    acts = []
    for t in range(81):
        brain.observe(sense(t))
        acts.append(brain.decide(None))
    flagged = [(a.tick, a.cause) for a in acts if a.events]
    assert flagged == [(50, "circling")]
    assert (brain.stats.monotony_circling, brain.stats.monotony_timeout) == (1, 0)

    brain = Brain(0, seed=6, config=BrainConfig(monotony_steps=80, monotony_turn_window=0))
    brain.rules.rd[:] = [1, 1, 1, 0, 0, 1, 1, 1, 1]
    brain.rules.refresh()
    causes = []
    for t in range(81):
        brain.observe(sense(t))
        act = brain.decide(None)
        if act.events:
            causes.append((t, act.cause))
    assert causes == [(79, "timeout")]


def test_monotony_can_replace_only_rules_that_lost_light():
    pop = make_population(5)
    usage = np.array([0, 7, 4, 3, 1])
    strength = np.array([-50.0, 20.0, 0.0, -5.0, -9.0])  # rule 0 never acted
    slots = evolution.replace_monotonous(pop, usage, strength, 10, np.random.default_rng(0),
                                         negative_only=True)
    assert slots.tolist() == [3, 4]
    slots = evolution.replace_monotonous(pop, usage, strength, 10, np.random.default_rng(0))
    assert slots.tolist() == [1, 2, 3, 4]


def test_monotony_replace_count_caps_the_rules_replaced():
    def replaced(count):
        readings = np.random.default_rng(3)  # varied readings: many rules act in the stretch
        brain = Brain(0, seed=5, config=BrainConfig(monotony_steps=30,
                                                    monotony_replace_count=count))
        before = brain.rules.state()
        for t in range(30):
            brain.observe(sense(t, ir=readings.integers(0, 1024, 8).tolist(),
                                light=readings.integers(0, 501, 8).tolist()))
            brain.decide(None)
        assert brain.stats.monotony == 1
        return sum(a != b for a, b in zip(before["ro"], brain.rules.state()["ro"]))

    assert replaced(0) == 10  # 0: the procreation reset rate, 10 % of 100 rules
    assert replaced(1) == 1
    assert replaced(2) == 2


@pytest.mark.parametrize("replacement", ["least_similar", "parents", "worst"])
def test_every_replacement_reading_replaces_count_distinct_rules(replacement):
    config = BrainConfig(replacement=replacement)
    pop = RulePopulation(config, BodyInfo(), np.random.default_rng(5))
    eo = np.array([1000, 1000, 1000, 0, 0, 0], dtype=float)
    ea = np.zeros(8)
    error = evolution.collision_direction_error(pop.turn, True)
    similarity = pop.similarity(eo, ea).copy()
    rv_error = evolution.slow_down_distance(pop.rv)
    slots = evolution.evolve(pop, eo, ea, error, 10, np.random.default_rng(6))
    assert len(set(slots.tolist())) == 10
    if replacement == "least_similar":
        assert set(slots.tolist()) == set(np.argsort(similarity)[-10:].tolist())
    elif replacement == "worst":
        ranks = sum(np.argsort(np.argsort(e, kind="stable"), kind="stable")
                    for e in (similarity, error, rv_error))
        assert set(slots.tolist()) == set(np.argsort(ranks, kind="stable")[::-1][:10].tolist())
    else:
        # The parents were drawn by similarity: the replaced rules are mostly the most similar.
        assert similarity[slots].mean() < similarity.mean()


def test_brain_config_names_the_allowed_readings():
    with pytest.raises(ValueError, match="replacement must be one of least_similar, parents"):
        BrainConfig(replacement="parent")
    with pytest.raises(ValueError, match="reflex"):
        BrainConfig(reflex="absolut")
    with pytest.raises(ValueError, match="monotony_turn_window"):
        BrainConfig(monotony_turn_window=-1)


def _event(kind: str, ir: list[int], light: list[int]) -> Event:
    return Event(kind=kind, ir=[*ir, 0, 0], light=light, target=0 if kind == CAPTURE else -1,
                 other=-1)


def test_replacement_per_event_overrides_the_shared_reading(monkeypatch):
    """capture_replacement / collision_replacement: "" takes `replacement`, a value wins for
    that event's generations only."""
    config = BrainConfig(replacement="parents", capture_replacement="least_similar")
    assert config.replacement_for("capture") == "least_similar"
    assert config.replacement_for("collision") == "parents"
    assert BrainConfig(replacement="worst", capture_replacement="").replacement_for("capture") \
        == "worst"
    seen = []
    real = evolution.evolve

    def spy(*args, **kwargs):
        seen.append((kwargs["replacement"], kwargs["speed"]))
        return real(*args, **kwargs)

    monkeypatch.setattr(evolution, "evolve", spy)
    brain = Brain(0, seed=1, config=BrainConfig(replacement="parents",
                                                capture_replacement="least_similar",
                                                collision_speed="fast", capture_speed="none"))
    brain.observe(Sense(tick=0, robot=0, ir=[0] * 8, light=[0] * 8, x=100.0, y=100.0,
                        heading=0.0, speed=2.0, target=0,
                        events=[_event(COLLISION, [900, 900, 900, 0, 0, 0], [0] * 8),
                                _event(CAPTURE, [0] * 6, [0, 0, 300, 300, 0, 0, 0, 0])]))
    assert seen == [("parents", "fast"), ("least_similar", "none")]


def _half_fast_population(seed: int) -> RulePopulation:
    pop = RulePopulation(BrainConfig(mutation_rate=0.0), BodyInfo(), np.random.default_rng(seed))
    pop.rv[:50] = 1  # rules 0-49 speed up, 50-99 slow down
    pop.rv[50:] = 0
    pop.refresh()
    return pop


@pytest.mark.parametrize("speed, ones", [("slow", 0.0), ("fast", 1.0)])
def test_the_speed_evaluation_breeds_towards_its_pattern(speed, ones):
    """"slow": the pattern that decodes as slowing down (00000); "fast": the pattern as
    printed, all ones. With exponential ranking (T = 5) the parents come from the best few
    ranks, all on the rewarded side, so every offspring carries that pattern."""
    pop = _half_fast_population(3)
    eo, ea = np.zeros(6), np.zeros(8)
    error = evolution.collision_direction_error(pop.turn, True)
    slots = evolution.evolve(pop, eo, ea, error, 10, np.random.default_rng(4),
                             replacement="least_similar", speed=speed)
    assert pop.rv[slots].mean() == ones
    assert evolution.speed_error(pop.rv, "none") is None


def test_no_speed_evaluation_draws_rv_parents_from_everyone():
    """"none": without an evaluation every rule is as likely an RV parent, so offspring of
    a half-fast population come from both halves (ranked ties would favour the low slots,
    the fast half)."""
    pop = _half_fast_population(3)
    eo, ea = np.zeros(6), np.zeros(8)
    error = evolution.collision_direction_error(pop.turn, True)
    slots = evolution.evolve(pop, eo, ea, error, 60, np.random.default_rng(4),
                             replacement="least_similar", speed="none")
    assert 0.3 < pop.rv[slots].mean() < 0.7


def test_eq1_normalisers_scale_each_term():
    """MaxO = ir_max sqrt(6) * max_o_scale, MaxA = light_max sqrt(8) * max_a_scale."""
    eo = np.array([1023.0] * 6)
    ea = np.array([500.0] * 8)
    plain = RulePopulation(BrainConfig(), BodyInfo(), np.random.default_rng(1))
    scaled = RulePopulation(BrainConfig(max_o_scale=4.0, max_a_scale=0.5), BodyInfo(),
                            np.random.default_rng(1))
    assert plain.max_o == pytest.approx(1023 * math.sqrt(6))
    assert scaled.max_o == pytest.approx(4 * plain.max_o)
    assert scaled.max_a == pytest.approx(0.5 * plain.max_a)
    o = np.linalg.norm(plain.ro - eo, axis=1) / plain.max_o
    a = np.linalg.norm(plain.ra - ea, axis=1) / plain.max_a
    np.testing.assert_allclose(plain.similarity(eo, ea), o + a)
    np.testing.assert_allclose(scaled.similarity(eo, ea), o / 4 + 2 * a)
    with pytest.raises(ValueError, match="max_o_scale"):
        BrainConfig(max_o_scale=0.0)


def test_a_frozen_brain_acts_on_events_but_never_rewrites_a_rule():
    config = BrainConfig(monotony_steps=30)
    learner = Brain(0, seed=7, config=config)
    frozen = Brain(0, seed=7, config=config, learning=False)
    start = frozen.rules.state()
    acts = {}
    for brain in (learner, frozen):
        drive(brain, 12)
        brain.observe(sense(12, x=124.0, events=[collision()]))
        collided = brain.decide(None)
        brain.observe(sense(13, events=[capture()]))
        brain.decide(None)
        out = []
        for t in range(14, 50):
            brain.observe(sense(t))
            out += brain.decide(None).events
        acts[brain is frozen] = (collided.retrace, out)
    # The same events and retrace, but only the learner's rules changed (3 evolutions).
    assert acts[True] == acts[False] == (10, [MONOTONY])
    assert frozen.rules.state() == start and frozen.stats.evolutions == 0
    assert learner.rules.state() != start and learner.stats.evolutions == 3
    assert frozen.stats.collisions == frozen.stats.captures == frozen.stats.monotony == 1


def test_a_brain_restored_between_two_ticks_decides_every_later_tick_as_the_original():
    """state() holds everything a brain carries between ticks: a brain restored from it (as
    a restarted robot is, before replaying its journal) answers every later Sense with the
    same Act and the same deposits as the brain that went on (robot/persistence.py)."""
    import antnav

    swarm = antnav.Swarm(scenario="fig6b", robots=3, seed=300)
    trace: list = []
    swarm.observe(lambda s: trace.append(
        {rid: Sense.from_wire(sense.to_wire()) for rid, sense in s.senses.items()}))
    swarm.run(1200)
    first = swarm.brains[1]
    body, config = first.body, first.config

    def fresh():
        return Brain(1, 300, config, body, pheromone=True)

    def tick(brain, sense):
        return brain.observe(sense), brain.decide(sense.reading or None)

    going = fresh()
    restored = None
    for t, senses in enumerate(trace):
        if t in (0, 137, 600, 1001):  # restored again and again, through JSON, mid-stretch
            restored = fresh()
            restored.load_state(json.loads(json.dumps(going.state())))
        expected = tick(going, senses[1])
        assert tick(restored, senses[1]) == expected, f"tick {t}"
    assert restored.state() == going.state()
    assert going.stats.evolutions > 0 and going.stats.captures + going.stats.collisions > 0


def test_a_journal_gives_back_its_ticks_and_cuts_a_torn_last_one(tmp_path):
    from antnav.robot import persistence

    a = _learnt(Brain(3, seed=1))
    path = persistence.path_for(tmp_path, 3)
    persistence.save(a, path, tick=5, journal=2, next_tick=6)
    assert persistence.load(Brain(3, seed=1), path)["journal"] == 2
    journal = persistence.Journal(persistence.journal_path(path, 2), fresh=True)
    senses = [sense(6), sense(7, events=[collision()])]
    journal.append(encode(senses[0]), ("attractive", 12))
    journal.append(encode(senses[1]), None)
    journal.close()
    file = persistence.journal_path(path, 2)
    whole = file.read_bytes()
    file.write_bytes(whole + whole[:7])  # a kill in the middle of the next record
    records = persistence.read_journal(file)
    assert [s for s, _ in records] == senses
    assert records[0][1] == SenseReading(kind="attractive", concentration=12)
    assert records[1][1] is None
    assert file.read_bytes() == whole  # the torn record is cut, so appends go on after it
    assert persistence.read_journal(tmp_path / "none") == []
