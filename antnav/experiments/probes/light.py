"""What the light sensors read behind the obstacle, under the light models (world.sensing)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from antnav.base.settings.world_config import BodyConfig
from antnav.world import sensing

from .arena import Arena

HEADINGS = tuple(range(0, 360, 45))


def light_probe(arena: Arena, body: BodyConfig, near_target: int = 0, far_target: int = 1,
                ) -> dict:
    """The 8 light readings and the 6 front IR of a robot standing behind the obstacle, on
    ``near_target``'s side, whose current target is ``far_target`` (the obstacle between),
    at a grid of points and headings; the same points with the obstacle taken away; and
    where the light's gradient points. Under the body's light model with light_blocked
    False and True."""
    if not len(arena.rects):
        return {}
    x0, y0, x1, y1 = arena.rects[0]
    tx, ty = arena.targets[far_target]
    left = arena.targets[near_target, 0] < x0
    face = x0 if left else x1
    sign = -1.0 if left else 1.0
    clear = arena.radius + 5.0
    xs = [face + sign * (clear + d) for d in (0.0, 30.0, 60.0)]
    cy = (y0 + y1) / 2
    ys = [cy - 40.0, cy, cy + 40.0]
    models = {f"blocked={flag}": dataclasses.replace(body, light_blocked=flag)
              for flag in (False, True)}
    models["half=200, blocked=False (legacy light, for the distance gradient)"] = \
        dataclasses.replace(body, light_half_distance=200.0, light_blocked=False)
    points = [point_readings(arena, x, y, float(tx), float(ty), models) for x in xs for y in ys]
    return {"target": f"T{far_target + 1}", "side": f"T{near_target + 1}", "points": points,
            "shadow_share_of_free_space": shadow_shares(arena)}


def point_readings(arena: Arena, x: float, y: float, tx: float, ty: float,
                   models: dict[str, BodyConfig]) -> dict:
    """One point's row: where the target lies, whether the line to it crosses the obstacle,
    and each light model's readings there (:func:`model_readings`)."""
    bearing = math.degrees(math.atan2(ty - y, tx - x)) % 360
    distance = round(math.hypot(tx - x, ty - y), 1)
    readings: dict[str, dict] = {}
    row = {"x": x, "y": y, "distance": distance,
           "bearing": round(bearing, 1),
           "line_crosses_obstacle": bool(sensing.lines_blocked(arena.geometry, [x], [y], [tx],
                                                               [ty])[0]),
           "models": readings}
    for name, body in models.items():
        readings[name] = model_readings(arena, x, y, tx, ty, distance, bearing, body)
    return row


def model_readings(arena: Arena, x: float, y: float, tx: float, ty: float, distance: float,
                   bearing: float, body: BodyConfig) -> dict:
    """At one point under one light model: the readings at every heading of HEADINGS with and
    without the obstacle, the heading at which the front sensors read most, and the front
    gain one step nearer the target."""
    geometry = arena.geometry
    empty = sensing.Geometry(arena.width, arena.height)
    n = len(HEADINGS)
    hs = np.array(HEADINGS, float)
    ir, li = sensing.readings(geometry, np.full(n, x), np.full(n, y), hs,
                              np.full(n, tx), np.full(n, ty), body, others=False)
    ir0, li0 = sensing.readings(empty, np.full(n, x), np.full(n, y), hs,
                                np.full(n, tx), np.full(n, ty), body, others=False)
    # The heading (1 degree steps) at which the two front light sensors read most.
    scan = np.arange(0.0, 360.0, 1.0)
    m = len(scan)
    _, ls = sensing.readings(geometry, np.full(m, x), np.full(m, y), scan,
                             np.full(m, tx), np.full(m, ty), body, others=False)
    front = ls[:, 2] + ls[:, 3]
    best = float(scan[int(front.argmax())]) if front.max() > 0 else None
    # The front reading facing the target, 10 d.u. nearer along the line.
    ux, uy = (tx - x) / distance, (ty - y) / distance
    _, step = sensing.readings(empty, np.array([x, x + 10 * ux]), np.array([y, y + 10 * uy]),
                               np.array([bearing, bearing]), np.array([tx, tx]),
                               np.array([ty, ty]), body, others=False)
    return {"headings": list(HEADINGS),
            "light": li.tolist(), "ir_front": ir[:, :6].tolist(),
            "light_without_obstacle": li0.tolist(),
            "ir_front_without_obstacle": ir0[:, :6].tolist(),
            "all_dark_headings": int((li.sum(axis=1) == 0).sum()),
            "brightest_front_heading": best,
            "front_gain_per_10du_towards_target": int(step[1, 2:4].sum()
                                                      - step[0, 2:4].sum()) / 2}


def shadow_shares(arena: Arena) -> dict[str, float]:
    """Where light_blocked darkens each target: the share of the free space whose line of
    sight from the centre to it crosses an obstacle."""
    r = arena.radius
    gx, gy = (a.ravel() for a in np.meshgrid(np.arange(r + 1, arena.width - r, 4.0),
                                             np.arange(r + 1, arena.height - r, 4.0)))
    ok = sensing.obstacle_distances(arena.geometry, gx, gy) >= r
    gx, gy = gx[ok], gy[ok]
    shadow = {}
    for k, (kx, ky) in enumerate(arena.targets):
        s = sensing.lines_blocked(arena.geometry, gx, gy, np.full(gx.size, kx),
                                  np.full(gx.size, ky))
        shadow[f"T{k + 1}"] = round(float(s.mean()), 3)
    return shadow
