"""Robots that start from random rules learn: fewer collisions, more captures, less monotony."""

from collections import Counter

from antnav.base.settings import load_profile
from antnav.world.scenario import Pose, Scenario, Target, load_scenario

from antnav.launcher.inprocess import run_inprocess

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
        run = run_inprocess(SIMPLE, SIMPLE.robots, ticks, seed, pheromone=True,
                            world_config=legacy.world, brain_config=legacy.brain,
                            field_config=legacy.field)
        counts.update((kind, tick >= ticks // 2) for tick, _, kind in run.world.event_log)

    def per_1000(kind: str, late: bool) -> float:
        return 1000 * counts[(kind, late)] / (len(seeds) * ticks / 2)

    assert per_1000("collision", late=True) < 0.8 * per_1000("collision", late=False)
    assert per_1000("capture", late=True) > 1.1 * per_1000("capture", late=False)
    assert per_1000("monotony", late=True) < per_1000("monotony", late=False)


def test_the_default_profiles_robots_collide_less_and_capture_more_as_they_run():
    # The profile the results use, in Table 4's arena with the pheromone off: over four seeds
    # the collisions of the last 5,000 of 20,000 ticks are under half those of the first
    # 5,000, and the captures are more (measured on the full-length runs of these seeds,
    # docs/research/paper-test-fresh-seeds.md: collisions 39 then 9, captures 84 then 93).
    # The learning test's frozen rule bases show no robust gain over random ones in runs this
    # short (docs/EXPERIMENTS.md, "A short run does not show it"), so this checks learning in
    # the run itself; first-search's robots pass it too (collisions 54 then 19, captures 37
    # then 51): it guards the default's learning, it does not tell the profiles apart.
    default = load_profile("default")
    scenario = load_scenario("fig6b")
    ticks, seeds = 20_000, range(310, 314)
    counts: Counter = Counter()
    for seed in seeds:
        run = run_inprocess(scenario, scenario.robots, ticks, seed, pheromone=False,
                            world_config=default.world, brain_config=default.brain,
                            field_config=default.field)
        counts.update((kind, tick // 5000) for tick, _, kind in run.world.event_log)
    assert counts[("collision", 3)] < 0.5 * counts[("collision", 0)]
    assert counts[("capture", 3)] > counts[("capture", 0)]
