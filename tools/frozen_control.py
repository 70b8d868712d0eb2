"""Do the robots learn? Each robot beside itself under the controls, in the same run.

    python tools/frozen_control.py --scenario fig6b --ticks 20000 --seeds 310-313

Runs a scenario in-process with the pheromone off once per seed as it is and once per control
(``--controls``, default all three), each an ``antnav.Swarm(learning=...)``: ``frozen`` (every
rule base stays the random one it starts with; events and counts as usual), ``random`` (each
collision, capture and monotony rewrites the rules the learner would, as many, with random
content and no breeding) and ``random-slots`` (as many rules, drawn at random). Same seed, same
start, same first rules: the only difference is how the rules change. Prints each robot's
captures and collisions under each, and per control the paired tests over the robots: a
two-sided Wilcoxon signed-rank test of the collisions and of the captures, and a two-sided sign
test of the captures (how many robots capture more with learning; robust to the few random
rule bases that are good light seekers from the start). The learner beats a control on the
paper's criterion when it captures more *and* collides less: the tool says whether it does in
the sums (the speed-and-arena stage's rule) and each also at p < 0.05 (the test's). Deterministic
(docs/EXPERIMENTS.md, "What the learning test shows"). The frozen control's figures recorded
there for seeds 310-317 were made with the profile then called default, now ``second-search``:
``--profile second-search --controls frozen`` gives them.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass

import numpy as np

import antnav
from antnav.base import values
from antnav.base.console import Parser, checked
from antnav.experiments.stats import sign_test, signed_rank
from antnav.robot.brain import LEARNING_MODES

CONTROLS = tuple(m for m in LEARNING_MODES if m != "learn")


@dataclass(frozen=True)
class Pair:
    """One robot's counts as the learner and under one control."""

    seed: int
    robot: int
    control: str
    captures: int
    control_captures: int
    collisions: int
    control_collisions: int


def robot_counts(scenario: str, seed: int, ticks: int, profile: str, learning: bool | str
                 ) -> list[tuple[int, int]]:
    """(captures, collisions) per robot after ``ticks``, pheromone off."""
    swarm = antnav.Swarm(scenario, seed=seed, pheromone=False, profile=profile, ticks=ticks,
                         learning=learning)
    swarm.run()
    stats = swarm.world.all_stats()
    return [(stats[r].captures, stats[r].collisions) for r in sorted(stats)]


def pairs(scenario: str, seeds: list[int], ticks: int, profile: str = "default",
          controls: tuple[str, ...] = CONTROLS) -> list[Pair]:
    """Every robot of every seed, the learner beside each control."""
    out = []
    for seed in seeds:
        learnt = robot_counts(scenario, seed, ticks, profile, True)
        for control in controls:
            theirs = robot_counts(scenario, seed, ticks, profile, control)
            out += [Pair(seed, r, control, lc, cc, ll, cl)
                    for r, ((lc, ll), (cc, cl)) in enumerate(zip(learnt, theirs))]
    return out


def paired_tests(rows: list[Pair]) -> dict[str, float | int]:
    """The paired tests over the robots of one control (two-sided p values, by the methods
    antnav.experiments.stats names) and the sign counts."""
    caps = np.array([(p.captures, p.control_captures) for p in rows], dtype=float)
    cols = np.array([(p.collisions, p.control_collisions) for p in rows], dtype=float)
    more = int((caps[:, 0] > caps[:, 1]).sum())
    fewer = int((caps[:, 0] < caps[:, 1]).sum())
    return {"robots": len(rows), "capture_more": more, "capture_fewer": fewer,
            "capture_sign_p": sign_test(more, fewer),
            "capture_wilcoxon_p": signed_rank(caps[:, 0] - caps[:, 1]),
            "collision_wilcoxon_p": signed_rank(cols[:, 0] - cols[:, 1]),
            "collide_fewer": int((cols[:, 0] < cols[:, 1]).sum())}


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog="python tools/frozen_control.py", description=__doc__,
               formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenario", default="fig6b")
    p.add_argument("--ticks", type=int, required=True)
    p.add_argument("--seeds", required=True, help="e.g. 310-313 or 300,302 (100-299 are "
                   "reserved)")
    p.add_argument("--profile", default="default")
    p.add_argument("--controls", default=",".join(CONTROLS),
                   help=f"the controls, comma-separated (default all: {', '.join(CONTROLS)})")
    args = p.parse_args(argv)
    seeds = checked(p, values.seed_list, args.seeds, "--seeds")
    controls = tuple(c.strip() for c in args.controls.split(",") if c.strip())
    unknown = [c for c in controls if c not in CONTROLS]
    if unknown or not controls:
        p.error(f"--controls {args.controls}: expected some of {', '.join(CONTROLS)}")
    rows = pairs(args.scenario, seeds, args.ticks, args.profile, controls)
    print("control seed robot | captures learnt control | collisions learnt control")
    for r in rows:
        print(f"{r.control} {r.seed} {r.robot} | {r.captures} {r.control_captures} | "
              f"{r.collisions} {r.control_collisions}")
    for control in controls:
        mine = [r for r in rows if r.control == control]
        t = paired_tests(mine)
        caught, collided = sum(r.captures for r in mine), sum(r.collisions for r in mine)
        theirs_caught = sum(r.control_captures for r in mine)
        theirs_collided = sum(r.control_collisions for r in mine)
        print(f"against {control}: captures learnt {caught}, {control} {theirs_caught}; more "
              f"with learning for {t['capture_more']} of {t['robots']} robots, fewer for "
              f"{t['capture_fewer']} (sign test p {t['capture_sign_p']:.3g}; Wilcoxon p "
              f"{t['capture_wilcoxon_p']:.3g})")
        print(f"against {control}: collisions learnt {collided}, {control} {theirs_collided}; "
              f"fewer with learning for {t['collide_fewer']} of {t['robots']} robots "
              f"(Wilcoxon p {t['collision_wilcoxon_p']:.3g})")
        summed = caught > theirs_caught and collided < theirs_collided
        significant = summed and t["capture_wilcoxon_p"] < 0.05 \
            and t["collision_wilcoxon_p"] < 0.05
        print(f"against {control}: the paper's criterion (more captures and fewer collisions) "
              f"in the sums {'met' if summed else 'not met'}; each also at Wilcoxon p < 0.05 "
              f"(tests/test_learning.py's test) {'met' if significant else 'not met'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
