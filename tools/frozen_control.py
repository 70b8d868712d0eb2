"""Do the robots learn? Each robot beside itself with learning off, in the same run.

    python tools/frozen_control.py --scenario fig6b --ticks 20000 --seeds 310-313

Runs a scenario in-process with the pheromone off twice per seed: as it is, and with every
robot's rule base frozen as the random one it starts with (``antnav.Swarm(learning=False)``:
no event rewrites a rule; events and counts as usual). Same seed, same start, same first rules:
the only difference is learning. Prints each robot's captures and collisions in both runs, and
the paired tests over the robots: a two-sided Wilcoxon signed-rank test of the collisions and
of the captures, and a two-sided sign test of the captures (how many robots capture more with
learning than frozen; robust to the few random rule bases that are good light seekers from the
start). Deterministic (docs/EXPERIMENTS.md, "What the learning test shows").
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


@dataclass(frozen=True)
class Pair:
    """One robot's counts with learning and frozen."""

    seed: int
    robot: int
    captures: int
    frozen_captures: int
    collisions: int
    frozen_collisions: int


def robot_counts(scenario: str, seed: int, ticks: int, profile: str, learning: bool
                 ) -> list[tuple[int, int]]:
    """(captures, collisions) per robot after ``ticks``, pheromone off."""
    swarm = antnav.Swarm(scenario, seed=seed, pheromone=False, profile=profile, ticks=ticks,
                         learning=learning)
    swarm.run()
    stats = swarm.world.all_stats()
    return [(stats[r].captures, stats[r].collisions) for r in sorted(stats)]


def pairs(scenario: str, seeds: list[int], ticks: int, profile: str = "default") -> list[Pair]:
    """Every robot of every seed, learning beside frozen."""
    out = []
    for seed in seeds:
        learnt = robot_counts(scenario, seed, ticks, profile, True)
        frozen = robot_counts(scenario, seed, ticks, profile, False)
        out += [Pair(seed, r, lc, fc, ll, fl)
                for r, ((lc, ll), (fc, fl)) in enumerate(zip(learnt, frozen))]
    return out


def paired_tests(rows: list[Pair]) -> dict[str, float | int]:
    """The paired tests over the robots (two-sided p values, by the methods
    antnav.experiments.stats names) and the sign counts."""
    caps = np.array([(p.captures, p.frozen_captures) for p in rows], dtype=float)
    cols = np.array([(p.collisions, p.frozen_collisions) for p in rows], dtype=float)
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
    args = p.parse_args(argv)
    seeds = checked(p, values.seed_list, args.seeds, "--seeds")
    rows = pairs(args.scenario, seeds, args.ticks, args.profile)
    print("seed robot | captures learnt frozen | collisions learnt frozen")
    for r in rows:
        print(f"{r.seed} {r.robot} | {r.captures} {r.frozen_captures} | "
              f"{r.collisions} {r.frozen_collisions}")
    t = paired_tests(rows)
    print(f"captures: learnt {sum(r.captures for r in rows)}, frozen "
          f"{sum(r.frozen_captures for r in rows)}; more with learning for {t['capture_more']} "
          f"of {t['robots']} robots, fewer for {t['capture_fewer']} (sign test p "
          f"{t['capture_sign_p']:.3g}; Wilcoxon p {t['capture_wilcoxon_p']:.3g})")
    print(f"collisions: learnt {sum(r.collisions for r in rows)}, frozen "
          f"{sum(r.frozen_collisions for r in rows)}; fewer with learning for "
          f"{t['collide_fewer']} of {t['robots']} robots (Wilcoxon p "
          f"{t['collision_wilcoxon_p']:.3g})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
