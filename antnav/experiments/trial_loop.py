"""The learning test's trials as one compiled loop (antnav.experiments.trials.run calls it):
every agent through every trial, tick by tick, from the world's own compiled pieces."""

from __future__ import annotations

import math

import numpy as np

from antnav.base.jit import njit_cached
from antnav.robot.compiled import winner
from antnav.world.kernels import (
    ir_reading,
    light_reading,
    light_value,
    obstacle_gap,
    wall_obstacle_distance,
)


@njit_cached
def run_trials(ants, turns, speeds, w_o, w_a, genes, rules, agents, poses, rooms, obstacles,
               counts,
               size, mounts, looks, directions, radius, ir_range, ir_max, ir_exponent,
               light_max, light_half, light_exponent, light_blocked, max_turn, min_speed,
               max_speed, speed_step, start_speed, collision_gap, light_capture,
               capture_radius, capture_threshold, budget, skip_cycles=True):
    """(capture tick or -1, collisions), each (agents, trials): agent a < rules runs the
    frozen rules ``ants[a]`` (antecedents), ``turns[a]``, ``speeds[a]``; any agent after them
    is the light seeker. Trial t starts at ``poses[t]`` (x, y, heading, target x, target y) in
    room ``rooms[t]``, whose obstacles are ``obstacles[room, :counts[room]]``.

    A frozen controller's next state is a function of its state (x, y, heading, speed,
    touching) alone, so once a state comes back exactly (a robot stuck against a wall, turning
    through the same headings) the rest of the trial repeats that cycle: with
    ``skip_cycles`` the loop stops there and adds the cycle's collisions for the ticks left
    (Brent's cycle detection), which gives the same results as running them."""
    trials = poses.shape[0]
    k = mounts.shape[0]
    captured = np.full((agents, trials), -1, dtype=np.int64)
    collisions = np.zeros((agents, trials), dtype=np.int64)
    reading = np.zeros(ants.shape[2] if rules else 14)
    light = np.zeros(k, dtype=np.int64)
    before = np.zeros(budget + 1, dtype=np.int64)  # collisions before each tick
    for a in range(agents):
        for t in range(trials):
            room = obstacles[rooms[t], :counts[rooms[t]]]
            x, y, h, tx, ty = poses[t, 0], poses[t, 1], poses[t, 2], poses[t, 3], poses[t, 4]
            v = start_speed
            touching = False
            # Brent: the state saved at tick `saved`, compared with every later one; the
            # window doubles each time the saved state moves on. From tick 1 on only, since
            # the light capture is not checked at tick 0.
            sx, sy, sh, sv, st, saved, window, since = x, y, h, v, touching, -1, 1, 0
            for tick in range(budget):
                before[tick] = collisions[a, t]
                if tick >= 1 and skip_cycles:
                    if saved >= 1 and x == sx and y == sy and h == sh and v == sv \
                            and touching == st:
                        period = tick - saved
                        left = budget - tick
                        per_cycle = collisions[a, t] - before[saved]
                        collisions[a, t] += (left // period) * per_cycle \
                            + before[saved + left % period] - before[saved]
                        break
                    since += 1
                    if since == window:
                        sx, sy, sh, sv, st, saved = x, y, h, v, touching, tick
                        window *= 2
                        since = 0
                # Sensing, as world.kernels.raw_readings for a robot alone.
                brightest, best_light = 0, -1
                for s in range(k):
                    mount = math.radians(h) + mounts[s]
                    look = math.radians(h) + looks[s]
                    ox = x + radius * math.cos(mount)
                    oy = y + radius * math.sin(mount)
                    ux, uy = math.cos(look), math.sin(look)
                    d = wall_obstacle_distance(ox, oy, ux, uy, size, size, room)
                    if not d < ir_range:
                        d = math.inf
                    ir = ir_reading(d, ir_range, ir_max, ir_exponent)
                    value = light_value(ox, oy, ux, uy, tx, ty, light_max, light_half,
                                        light_exponent, light_blocked, room)
                    light[s] = light_reading(value, light_max)
                    if light[s] > best_light:
                        brightest, best_light = s, light[s]
                    if s < genes:
                        reading[s] = ir
                if light_capture and tick and best_light >= capture_threshold:
                    captured[a, t] = tick
                    break
                if a < rules:
                    for s in range(reading.shape[0] - genes):
                        reading[genes + s] = light[s]
                    best = winner(ants[a], reading, genes, w_o, w_a)
                    turn, step = turns[a, best], speeds[a, best]
                else:  # the seeker: towards the brightest light sensor, straight on in the dark
                    turn = 0.0
                    if best_light > 0:
                        turn = min(max(-directions[brightest], -max_turn), max_turn)
                    step = 0.0
                h = (h - turn) % 360.0
                v = min(max_speed, max(min_speed, v + step * speed_step))
                nx = x + v * math.cos(math.radians(h))
                ny = y + v * math.sin(math.radians(h))
                if obstacle_gap(nx, ny, size, size, room, radius) >= 0.0:
                    x, y = nx, ny
                now = obstacle_gap(x, y, size, size, room, radius) < collision_gap
                if now and not touching:
                    collisions[a, t] += 1
                touching = now
                if not light_capture and math.hypot(x - tx, y - ty) < capture_radius:
                    captured[a, t] = tick + 1
                    break
    return captured, collisions
