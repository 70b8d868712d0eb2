"""The baseline: a naive single-process robot loop, as one would write it in an afternoon.

pymunk bodies in fig4, eight proximity sensors as pymunk segment queries, eight light sensors
from the distance and angle to the current target, and a random rule base per robot matched
with numpy (eq. 1's similarity, winner takes all). No evolution, no pheromone, no events
beyond moving to the next target: the loop antnav's in-process run is measured against
(``python bench/loop.py`` prints both side by side).

    python bench/naive_loop.py --robots 5 --ticks 3000
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
import pymunk

from antnav.base.settings.world_config import BodyConfig
from antnav.world.scenario import free_start_poses, load_scenario

POPULATION = 100  # rules per robot, as the default profile


def build(robots: int, seed: int) -> tuple[pymunk.Space, list[pymunk.Body], object]:
    scenario = load_scenario("fig4")
    body = BodyConfig()
    space = pymunk.Space()
    w, h, t = scenario.width, scenario.height, 50.0
    boxes = [(-t, -t, w + t, 0.0), (-t, h, w + t, h + t), (-t, 0.0, 0.0, h), (w, 0.0, w + t, h)]
    boxes += [(o.x0, o.y0, o.x1, o.y1) for o in scenario.obstacles]
    for x0, y0, x1, y1 in boxes:
        space.add(pymunk.Poly(space.static_body, [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]))
    bodies = []
    for pose in free_start_poses(scenario, robots, body.radius, seed):
        b = pymunk.Body(mass=1.0, moment=float("inf"))
        b.position = (pose.x, pose.y)
        b.angle = math.radians(pose.heading)
        space.add(b, pymunk.Circle(b, body.radius))
        bodies.append(b)
    return space, bodies, scenario


def run(robots: int, ticks: int, seed: int = 1) -> tuple[float, float]:
    """Robot-steps a second of ``ticks`` ticks of ``robots`` robots (set-up excluded), of wall
    time and of the process's CPU time."""
    space, bodies, scenario = build(robots, seed)
    body = BodyConfig()
    rng = np.random.default_rng([seed, 0])
    ro = rng.integers(0, body.ir_max + 1, size=(robots, POPULATION, 6)).astype(float)
    ra = rng.integers(0, body.light_max + 1, size=(robots, POPULATION, 8)).astype(float)
    turns = rng.integers(-15, 16, size=(robots, POPULATION)).astype(float)
    steps = rng.choice([-1, 1], size=(robots, POPULATION))
    max_o, max_a = body.ir_max * math.sqrt(6), body.light_max * math.sqrt(8)
    mounts = np.radians(body.sensor_mounts)
    looks = np.radians(body.sensor_directions)
    targets = [(t.x, t.y) for t in scenario.targets]
    goal = [0] * robots
    speed = [body.start_speed] * robots
    own = pymunk.ShapeFilter()
    started, cpu = time.perf_counter(), time.process_time()
    for _ in range(ticks):
        for i, b in enumerate(bodies):
            x, y, a = b.position.x, b.position.y, b.angle
            ir, light = np.zeros(8), np.zeros(8)
            tx, ty = targets[goal[i]]
            for s in range(8):
                ox = x + body.radius * math.cos(a + mounts[s])
                oy = y + body.radius * math.sin(a + mounts[s])
                ux, uy = math.cos(a + looks[s]), math.sin(a + looks[s])
                hit = space.segment_query_first((ox, oy), (ox + ux * body.ir_range,
                                                           oy + uy * body.ir_range), 0, own)
                if hit is not None:
                    ir[s] = round(body.ir_max * (1 - hit.alpha) ** 2)
                d = math.hypot(tx - ox, ty - oy)
                cos_phi = max(((tx - ox) * ux + (ty - oy) * uy) / d, 0.0)
                light[s] = round(body.light_max * cos_phi / (1 + (d / 3000.0) ** 2))
            s = (np.sqrt(((ro[i] - ir[:6]) ** 2).sum(axis=1)) / max_o
                 + np.sqrt(((ra[i] - light) ** 2).sum(axis=1)) / max_a)
            winner = int(np.argmin(s))
            speed[i] = min(body.max_speed, max(body.min_speed,
                                               speed[i] + steps[i, winner] * body.speed_step))
            b.angle = a - math.radians(turns[i, winner])
            b.velocity = (speed[i] * math.cos(b.angle), speed[i] * math.sin(b.angle))
            if math.hypot(tx - x, ty - y) < 50.0:
                goal[i] = (goal[i] + 1) % len(targets)
        for _ in range(4):
            space.step(0.25)
    steps = robots * ticks
    return steps / (time.perf_counter() - started), steps / (time.process_time() - cpu)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python bench/naive_loop.py",
                                description=__doc__.split("\n")[0])
    p.add_argument("--robots", type=int, default=5)
    p.add_argument("--ticks", type=int, default=3000)
    args = p.parse_args(argv)
    wall, cpu = run(args.robots, args.ticks)
    print(f"naive loop: {wall:,.0f} robot-steps/s ({cpu:,.0f} of CPU time)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
