"""Cost of one tick of sensing (proximity + light for every robot) for N = 5, 50, 200.

Run from the repository root:  python bench/sensing_bench.py

Layouts: the fig4 arena (1000 x 1000, 3 obstacles) with collision-free random poses where
they fit; 200 robots do not fit there, so N = 200 is measured twice: on fig4 with uniform
random (overlapping) poses, the worst case for the neighbour cull, and on fig4 tiled 3 x 3
(3000 x 3000, 27 obstacles) with collision-free poses.
"""

from __future__ import annotations

import statistics
import time
from dataclasses import replace

import numpy as np

from antnav.base.settings.world_config import BodyConfig
from antnav.world.scenario import BUILTIN_SCENARIOS, Rect, Scenario, free_start_poses
from antnav.world.sensing import Geometry, light, obstacle_gaps, proximity, robot_gaps


def tiled(s: Scenario, k: int) -> Scenario:
    obstacles = tuple(
        Rect(o.x0 + i * s.width, o.y0 + j * s.height, o.x1 + i * s.width, o.y1 + j * s.height)
        for i in range(k) for j in range(k) for o in s.obstacles
    )
    return replace(s, name=f"{s.name}x{k}", width=k * s.width, height=k * s.height,
                   obstacles=obstacles, starts=())


def per_call(fn, min_time: float = 0.3) -> float:
    """Median seconds per call over batches lasting at least ``min_time`` in total."""
    fn()
    times = []
    start = time.perf_counter()
    while time.perf_counter() - start < min_time or len(times) < 5:
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    body = BodyConfig()
    fig4 = BUILTIN_SCENARIOS["fig4"]
    rng = np.random.default_rng(0)
    def free(s: Scenario, n: int) -> np.ndarray:
        return np.array([(p.x, p.y, p.heading) for p in free_start_poses(s, n, body.radius, 0)])

    big = tiled(fig4, 3)
    cases = [
        ("fig4, 5 free poses", fig4, free(fig4, 5)),
        ("fig4, 50 free poses", fig4, free(fig4, 50)),
        ("fig4, 200 random poses (overlapping)", fig4,
         np.column_stack([rng.uniform(50, 950, 200), rng.uniform(50, 950, 200),
                          rng.uniform(0, 360, 200)])),
        ("fig4 tiled 3x3, 200 free poses", big, free(big, 200)),
    ]

    print(f"{'layout':40s} {'N':>4s} {'prox+light':>11s} {'(no cull)':>10s} {'gaps':>9s}")
    for label, scenario, poses in cases:
        g = Geometry.from_scenario(scenario)
        x, y, h = poses.T
        n = len(x)
        targets = np.array([(s.x, s.y) for s in scenario.targets])
        tx, ty = targets[rng.integers(0, len(targets), n)].T.copy()

        def tick(cull: bool = True) -> None:
            proximity(g, x, y, h, body, neighbour_cull=cull)
            light(x, y, h, tx, ty, body)

        sensing = per_call(tick)
        dense = per_call(lambda: tick(False))
        gaps = per_call(lambda: (obstacle_gaps(g, x, y, body.radius),
                                 robot_gaps(x, y, body.radius)))
        print(f"{label:40s} {n:4d} {sensing * 1e3:8.3f} ms {dense * 1e3:7.3f} ms "
              f"{gaps * 1e3:6.3f} ms")


if __name__ == "__main__":
    main()
