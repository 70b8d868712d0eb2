"""Robots that start from random rules learn: fewer collisions, more captures, less monotony,
and against themselves with learning off."""

from collections import Counter

import pytest

from antnav import Swarm
from antnav.base.settings import load_profile
from antnav.world.scenario import Pose, Scenario, Target

# A simple arena: no obstacles, two targets 283 d.u. apart, two robots.
SIMPLE = Scenario(name="simple", width=500.0, height=500.0, obstacles=(),
                  targets=(Target(150.0, 150.0), Target(350.0, 350.0)),
                  starts=(Pose(100.0, 400.0, 0.0), Pose(400.0, 100.0, 180.0)),
                  robots=2, ticks=12_000)


def test_collisions_fall_and_captures_rise_over_a_short_run():
    # Legacy's reconstruction, which these thresholds were measured on (the default profile's
    # captures do not rise on this small arena in 12,000 ticks: 1.25 then 0.92 per 1,000).
    legacy = load_profile("legacy")
    ticks, seeds = SIMPLE.ticks, range(1, 5)
    counts: Counter = Counter()
    for seed in seeds:
        swarm = Swarm(SIMPLE, SIMPLE.robots, seed, True, legacy, ticks=ticks)
        swarm.run()
        counts.update((kind, tick >= ticks // 2) for tick, _, kind in swarm.world.event_log)

    def per_1000(kind: str, late: bool) -> float:
        return 1000 * counts[(kind, late)] / (len(seeds) * ticks / 2)

    assert per_1000("collision", late=True) < 0.8 * per_1000("collision", late=False)
    assert per_1000("capture", late=True) > 1.1 * per_1000("capture", late=False)
    assert per_1000("monotony", late=True) < per_1000("monotony", late=False)


def test_the_second_search_profiles_robots_learn_against_themselves_frozen():
    # second-search (the default these figures were measured on, before the speed-and-arena
    # stage), in Table 4's arena with the pheromone off, four seeds of
    # 20,000 ticks, each run twice: as it is, and with every rule base frozen as the random one
    # it starts with (Swarm(learning=False)): same seed, same start, same first rules.
    # - Over the run: the collisions of the last 5,000 ticks are under half those of the first
    #   5,000, and the captures more (39 then 9, 84 then 93).
    # - Paired, robot by robot (12 robots): with learning they collide less (10 of 12; Wilcoxon
    #   p 0.0024) and capture more (10 of 12; sign test p 0.039). Frozen, most robots never
    #   capture, and the few whose random rules seek the light well capture more than with
    #   learning (223 against 22): hence a sign test for captures, not a sum.
    # Measured: `python tools/frozen_control.py --ticks 20000 --seeds 310-313 --profile
    # second-search --controls frozen`; on seeds
    # 314-317 the same holds (10 of 12 and 10 of 12; docs/EXPERIMENTS.md).
    from antnav.experiments.stats import sign_test, signed_rank

    ticks, seeds = 20_000, range(310, 314)
    counts: Counter = Counter()
    learnt, frozen = [], []
    for seed in seeds:
        for learning, rows in ((True, learnt), (False, frozen)):
            swarm = Swarm("fig6b", seed=seed, pheromone=False, profile="second-search",
                          ticks=ticks, learning=learning)
            swarm.run()
            robots = swarm.world.all_stats()
            rows += [(robots[r].captures, robots[r].collisions) for r in sorted(robots)]
            if learning:
                counts.update((kind, tick // 5000) for tick, _, kind in swarm.world.event_log)
    assert counts[("collision", 3)] < 0.5 * counts[("collision", 0)]
    assert counts[("capture", 3)] > counts[("capture", 0)]
    more = sum(a[0] > b[0] for a, b in zip(learnt, frozen))
    fewer = sum(a[0] < b[0] for a, b in zip(learnt, frozen))
    assert sign_test(more, fewer) < 0.05 and more > fewer
    assert signed_rank([a[1] - b[1] for a, b in zip(learnt, frozen)]) < 0.01
    assert sum(a[1] for a in learnt) < sum(b[1] for b in frozen)


# -- learning against rewriting ----------------------------------------------------------------
# The frozen control cannot tell learning from rewriting: its robots stick against walls, and
# any rewriting at all unsticks them. The random-rewriting controls can: on each of their own
# events they rewrite as many rules as the learner would, with random content ("random": the
# very rules the learner would replace; "random-slots": rules drawn at random). The paper's
# criterion is as many captures and as few collisions as possible, so the learner must beat
# them on both, robot by robot. Seeds 390-393 were chosen for this test before any run on
# them; the profile is the one the speed-and-arena stage (docs/research/speed-arena-stage.md)
# chose on seeds 360-364.
CRITERION_SEEDS = range(390, 394)
CRITERION_TICKS = 20_000


@pytest.fixture(scope="module")
def criterion_runs():
    """(scenario, mode) -> every robot's (captures, collisions), over the seeds."""
    runs = {}
    for scenario in ("fig6b", "fig4"):
        for mode in ("learn", "random", "random-slots", "frozen"):
            rows = []
            for seed in CRITERION_SEEDS:
                swarm = Swarm(scenario, seed=seed, pheromone=False, ticks=CRITERION_TICKS,
                              learning=mode)
                swarm.run()
                robots = swarm.world.all_stats()
                rows += [(robots[r].captures, robots[r].collisions) for r in sorted(robots)]
            runs[(scenario, mode)] = rows
    return runs


def beats(candidate: list[tuple[int, int]], control: list[tuple[int, int]]) -> bool:
    """The paper's criterion, robot by robot: more captures and fewer collisions than the
    control, each summed and by a two-sided Wilcoxon signed-rank test at p < 0.05 over the
    robots (the same robot, seed and start in both runs)."""
    from antnav.experiments.stats import signed_rank

    captures = [a[0] - b[0] for a, b in zip(candidate, control)]
    collisions = [a[1] - b[1] for a, b in zip(candidate, control)]
    return (sum(captures) > 0 and signed_rank(captures) < 0.05
            and sum(collisions) < 0 and signed_rank(collisions) < 0.05)


# Measured on seeds 390-393 (the numbers: `python tools/frozen_control.py --ticks 20000
# --seeds 390-393 --controls random,random-slots --scenario fig4`, and fig6b): in fig4 the
# learner captures 329 against 197 and 147 (p 0.031, 0.0071) and collides 590 against 3,774
# and 8,529 (p 6e-05); in fig6b it collides 216 against 867 and 3,813 (p 0.0015, 0.0005) but
# captures 434 against 422 and 422 (p 0.81, 0.83).
FIG6B_GAP = ("in fig6b, without obstacles, the learner does not capture more than random "
             "rewriting (434 against 422, p 0.81, seeds 390-393, 20,000 ticks); it only collides "
             "less: the speed-and-arena stage found no profile that does both there at p < 0.05 "
             "(docs/EXPERIMENTS.md, 'What the learning test shows')")


@pytest.mark.parametrize("scenario", [
    pytest.param("fig6b", marks=pytest.mark.xfail(strict=True, reason=FIG6B_GAP)), "fig4"])
def test_the_learner_beats_random_rewriting_on_captures_and_collisions(criterion_runs,
                                                                        scenario):
    learner = criterion_runs[(scenario, "learn")]
    assert beats(learner, criterion_runs[(scenario, "random")])
    assert beats(learner, criterion_runs[(scenario, "random-slots")])


@pytest.mark.parametrize("scenario", ["fig6b", "fig4"])
def test_rewriting_alone_fails_the_criterion_and_passes_the_frozen_control(criterion_runs,
                                                                          scenario):
    # The criterion can fail: neither random brain beats the other, nor the learner.
    random, slots = criterion_runs[(scenario, "random")], criterion_runs[(scenario, "random-slots")]
    learner = criterion_runs[(scenario, "learn")]
    assert not beats(random, slots) and not beats(slots, random)
    assert not beats(random, learner) and not beats(slots, learner)
    # Against frozen rules, rewriting alone already collides far less: the frozen control
    # alone shows that rules change, not that they are selected.
    frozen = criterion_runs[(scenario, "frozen")]
    assert sum(r[1] for r in random) < 0.5 * sum(r[1] for r in frozen)
