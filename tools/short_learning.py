"""Does a short run show learning? The paired learning test on each snapshot of one run.

    python tools/short_learning.py --robots 9 --ticks 15000 --seeds 300,302 --profile second-search

Runs a scenario (default fig6b) in-process with the pheromone off (the profile's values, default
``default``; the figures docs/EXPERIMENTS.md records were made with the profile then called
default, now ``second-search``), keeps every robot's rule base at each quarter of the run, and
puts each snapshot and the random rule bases the robots started from through the learning
test's trials (antnav.experiments.learning). Prints, per seed and snapshot, each robot's
open-trial captures (of 24) beside its random rule base's, and the two-sided Wilcoxon
signed-rank p of the differences (docs/EXPERIMENTS.md, "What the learning test shows").
Deterministic.
"""

from __future__ import annotations

import argparse
import sys

from antnav.base import values
from antnav.base.console import Parser, checked
from antnav.base.settings import load_profile
from antnav.experiments import learning
from antnav.experiments.stats import paired
from antnav.swarm import Swarm
from antnav.world.scenario import load_scenario


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog="python tools/short_learning.py", description=__doc__,
               formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenario", default="fig6b")
    p.add_argument("--robots", type=int, default=None, help="default: the scenario's")
    p.add_argument("--ticks", type=int, required=True)
    p.add_argument("--seeds", required=True, help="e.g. 300,302 or 300-302 (100-299 are "
                   "reserved)")
    p.add_argument("--profile", default="default")
    p.add_argument("--situation", default="open", choices=("open", "wall", "corridor"))
    args = p.parse_args(argv)
    seeds = checked(p, values.seed_list, args.seeds, "--seeds")
    profile = load_profile(args.profile)
    scenario = load_scenario(args.scenario)
    robots = args.robots or scenario.robots
    for seed in seeds:
        run = Swarm(scenario, robots, seed, False, profile, ticks=args.ticks)
        run.run()
        ids = sorted({b.robot for b in run.rule_bases})
        randoms = learning.random_bases(ids, seed, profile.brain, profile.world)
        scores, _ = learning.score([*run.rule_bases, *randoms], profile.world, profile.brain,
                                   seeker=False)
        random = [s.captures[args.situation] for s in scores[len(run.rule_bases):]]
        by_tick: dict[int, list[int]] = {}
        for base, s in zip(run.rule_bases, scores):
            by_tick.setdefault(base.tick, []).append(s.captures[args.situation])
        print(f"seed {seed}: random {random} (sum {sum(random)})")
        for tick, learnt in sorted(by_tick.items()):
            test = paired(list(zip(learnt, random)))
            p_text = "—" if test.p is None else f"{test.p:.3g}"
            print(f"  tick {tick}: learnt {learnt} (sum {sum(learnt)}), p {p_text}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
