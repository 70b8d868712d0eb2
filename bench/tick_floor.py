"""The floor under the in-process tick: its compiled and C pieces alone, no Python glue.

    python bench/tick_floor.py --robots 5,50

Steps a fig4 swarm (seed 1) 300 ticks, then times, on that state, what a tick cannot do
without: the physics (pymunk's substeps), the sensing and event kernel, every robot's
competition (the compiled loop) and the sensor angles' cos/sin (numpy's, for the same
bits). Their sum per robot-step is what a tick with no Python around them would cost on
this machine: the ceiling of any faster loop built on the same pieces. Each figure is the
best of 7 repeats (the least disturbed by other work on the machine).
"""

from __future__ import annotations

import argparse
import timeit

import numpy as np

import antnav
from antnav.robot.compiled import winners_of_readings
from antnav.world import kernels, physics


def floor(robots: int) -> dict[str, float]:
    """µs per tick of each piece, for ``robots`` robots."""
    swarm = antnav.Swarm("fig4", robots, ticks=100_000, seed=1)
    swarm.step(300)
    world, sensing, competition = swarm.world, swarm.world._sensing, swarm._competition
    xs, ys = (np.array(v) for v in world.sensed_positions())
    headings, target_of = world._headings(), world._target_indices()
    angles = np.radians(headings[:, None] + sensing._angles)
    cos, sin = np.cos(angles), np.sin(angles)
    cfg = world.config
    args = (xs, ys, cos, sin, world._targets, target_of, *sensing._constants,
            cfg.collision_gap, cfg.capture_radius, cfg.contact_gap)
    ir, light = world.readings()
    ones = np.ones(robots)
    genes = swarm.profile.brain.ro_genes

    def best(fn, number: int) -> float:
        return min(timeit.repeat(fn, number=number, repeat=7)) / number * 1e6

    return {
        "physics": best(lambda: physics.step_space(world._space, 1.0 / cfg.substeps,
                                                   cfg.substeps), 300),
        "sensing": best(lambda: kernels.tick(*args), 2000),
        "competition": best(lambda: winners_of_readings(competition._stack, ir, light, genes,
                                                        ones, ones, competition._max_o,
                                                        competition._max_a), 2000),
        "trig": best(lambda: (np.cos(np.radians(headings[:, None] + sensing._angles)),
                              np.sin(angles)), 2000),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python bench/tick_floor.py",
                                description=__doc__.split("\n")[0])
    p.add_argument("--robots", default="5,50", help="swarm sizes (default %(default)s)")
    args = p.parse_args(argv)
    print("| robots | physics µs | sensing µs | competition µs | cos/sin µs | "
          "µs per robot-step | robot-steps/s |")
    print("|---|---|---|---|---|---|---|")
    for n in (int(v) for v in args.robots.split(",")):
        f = floor(n)
        total = sum(f.values())
        print(f"| {n} | {f['physics']:.1f} | {f['sensing']:.1f} | {f['competition']:.1f} | "
              f"{f['trig']:.1f} | {total / n:.2f} | {n / total * 1e6:,.0f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
