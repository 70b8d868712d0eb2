"""Robots that start from random rules learn: fewer collisions, more captures, less monotony,
and against themselves with learning off."""

from collections import Counter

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


def test_the_default_profiles_robots_learn_against_themselves_frozen():
    # The profile the results use, in Table 4's arena with the pheromone off, four seeds of
    # 20,000 ticks, each run twice: as it is, and with every rule base frozen as the random one
    # it starts with (Swarm(learning=False)): same seed, same start, same first rules.
    # - Over the run: the collisions of the last 5,000 ticks are under half those of the first
    #   5,000, and the captures more (39 then 9, 84 then 93).
    # - Paired, robot by robot (12 robots): with learning they collide less (10 of 12; Wilcoxon
    #   p 0.0024) and capture more (10 of 12; sign test p 0.039). Frozen, most robots never
    #   capture, and the few whose random rules seek the light well capture more than with
    #   learning (223 against 22): hence a sign test for captures, not a sum.
    # Measured: `python tools/frozen_control.py --ticks 20000 --seeds 310-313`; on seeds
    # 314-317 the same holds (10 of 12 and 10 of 12; docs/EXPERIMENTS.md).
    from antnav.experiments.stats import sign_test, signed_rank

    ticks, seeds = 20_000, range(310, 314)
    counts: Counter = Counter()
    learnt, frozen = [], []
    for seed in seeds:
        for learning, rows in ((True, learnt), (False, frozen)):
            swarm = Swarm("fig6b", seed=seed, pheromone=False, ticks=ticks, learning=learning)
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
