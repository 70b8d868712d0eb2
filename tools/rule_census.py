"""What a robot's rule base has learnt: open-field target rules, and whether they steer.

    python tools/rule_census.py --scenario fig6b --ticks 20000 --profile default --seed 1

Runs in-process with the pheromone off and prints, per robot at the end: how many rules could
win in the open (every obstacle gene below ``--open``) while seeing a target (a light gene above
``--bright``), the spread of each rule's largest obstacle gene, and the correlation between a
rule's light asymmetry (left genes minus right genes) and its turn: a rule base that has learnt
to turn towards the light has a clearly negative one (+ turn is clockwise, to the right). The
world's ``steering_share`` (summary.json) says the same from the robot's behaviour.
"""

from __future__ import annotations

import argparse

import numpy as np

from antnav.base import values
from antnav.base.console import Parser, checked
from antnav.base.settings import ProfileError, load_profile
from antnav.swarm import Swarm
from antnav.world.scenario import ScenarioError, load_scenario


def census(rules, open_below: float, bright_above: float) -> dict:
    ro_max = rules.ro.max(axis=1)
    seeing = (ro_max < open_below) & (rules.ra.max(axis=1) > bright_above)
    asymmetry = rules.ra[:, 0:3].sum(axis=1) - rules.ra[:, 3:6].sum(axis=1)
    corr = (float(np.corrcoef(asymmetry[seeing], rules.turn[seeing])[0, 1])
            if seeing.sum() > 2 and rules.turn[seeing].std() > 0 else None)
    return {"open_target_rules": int(seeing.sum()),
            "largest_obstacle_gene": np.percentile(ro_max, [0, 25, 50, 75, 100]).round().tolist(),
            "steering_correlation": corr}


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog="python tools/rule_census.py", description=__doc__,
               formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenario", default="fig6b")
    p.add_argument("--robots", type=int, default=None, help="default: the scenario's")
    p.add_argument("--ticks", type=int, default=20000)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--profile", default="default")
    p.add_argument("--open", type=float, default=200.0, help="obstacle genes below this: open")
    p.add_argument("--bright", type=float, default=200.0, help="a light gene above this: seeing")
    args = p.parse_args(argv)
    checked(p, values.seed, args.seed, "--seed")
    try:
        scenario = load_scenario(args.scenario)
        profile = load_profile(args.profile)
    except (ScenarioError, ProfileError) as exc:
        p.error(str(exc))
    robots = args.robots or scenario.robots
    run = Swarm(scenario, robots, args.seed, False, profile, ticks=args.ticks)
    run.run()
    totals = run.world.totals()
    print(f"{scenario.name}, {robots} robots, {args.ticks} ticks, seed {args.seed}, profile "
          f"{profile.name}: collisions {totals['collisions']}, captures {totals['captures']}, "
          f"monotony {totals['monotony']}, steering_share {totals['steering_share']}")
    for rid, brain in sorted(run.brains.items()):
        c = census(brain.rules, args.open, args.bright)
        corr = "n/a" if c["steering_correlation"] is None else f"{c['steering_correlation']:+.2f}"
        print(f"robot {rid}: {c['open_target_rules']} open-field target rules; largest obstacle "
              f"gene per rule (min, quartiles, max) {c['largest_obstacle_gene']}; "
              f"steering correlation {corr}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
