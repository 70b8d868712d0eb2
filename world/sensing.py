"""Analytic sensor model: IR proximity and light readings for all robots at once.

Everything is vectorised over robots and sensors with numpy; there is no per-robot Python
loop. Geometry follows antnav/base/settings/world_config.py: robots are discs of
``BodyConfig.radius``; robot i has centre (x_i, y_i) and heading h_i (degrees,
counter-clockwise from +x). Sensor k sits on the rim at angle ``sensor_mounts[k]`` from the
heading and looks along ``sensor_directions[k]`` from the heading (+ = left).

Proximity is a ray cast from each sensor along its direction, up to ``ir_range``, against the
four walls, the obstacle rectangles and the other robots' discs. Light is read from each
robot's own current target only, without occlusion (see :func:`light`).
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from antnav.base.settings.world_config import BodyConfig

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

# Ray direction components smaller than this are replaced by it (with the sign kept), so the
# slab method never computes 0 * inf; the error this introduces is far below 1e-6 d.u.
_TINY = 1e-12

# Up to this many robots every ray is tested against every disc (N, K, N): fewer numpy calls
# than culling the pairs first (np.unique, reduceat, fancy indexing), with the same readings,
# since a culled pair cannot be hit within ir_range and hits beyond it read 0.
DENSE_UP_TO = 8


class Geometry:
    """The static part of the world, as arrays: arena size and obstacle rectangles."""

    def __init__(self, width: float, height: float, obstacles: ArrayLike = ()) -> None:
        self.width = float(width)
        self.height = float(height)
        obs = np.asarray(obstacles, dtype=float).reshape(-1, 4)
        if self.width <= 0 or self.height <= 0:
            raise ValueError(f"arena {width} x {height} must have positive sides")
        if np.any(obs[:, 0] >= obs[:, 2]) or np.any(obs[:, 1] >= obs[:, 3]):
            raise ValueError("obstacles need x0 < x1 and y0 < y1")
        obs.setflags(write=False)
        self.obstacles: FloatArray = obs
        # Split once so the hot path broadcasts (1, 1, M) views without re-slicing.
        self._x0, self._y0, self._x1, self._y1 = (obs[:, c].reshape(1, 1, -1) for c in range(4))

    @classmethod
    def from_scenario(cls, scenario: Any) -> Geometry:
        """From anything with ``width``, ``height`` and ``obstacles`` of Rect-like items."""
        rows = [(o.x0, o.y0, o.x1, o.y1) for o in scenario.obstacles]
        return cls(scenario.width, scenario.height, rows)

    def __repr__(self) -> str:
        return f"Geometry({self.width:g} x {self.height:g}, {len(self.obstacles)} obstacles)"


def _poses(xs: ArrayLike, ys: ArrayLike, headings: ArrayLike) -> tuple[FloatArray, ...]:
    x = np.asarray(xs, dtype=float).reshape(-1)
    y = np.asarray(ys, dtype=float).reshape(-1)
    h = np.asarray(headings, dtype=float).reshape(-1)
    if not (x.shape == y.shape == h.shape):
        raise ValueError(f"xs, ys, headings differ in length: {x.size}, {y.size}, {h.size}")
    return x, y, h


def sensor_rays(
    xs: ArrayLike, ys: ArrayLike, headings: ArrayLike, body: BodyConfig
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Sensor origins (ox, oy) and unit directions (ux, uy), each of shape (N, K)."""
    x, y, h = _poses(xs, ys, headings)
    mounts, directions = _body_angles(body)
    mount = np.radians(h[:, None] + mounts)
    look = np.radians(h[:, None] + directions)
    ox = x[:, None] + body.radius * np.cos(mount)
    oy = y[:, None] + body.radius * np.sin(mount)
    return ox, oy, np.cos(look), np.sin(look)


@lru_cache(maxsize=8)
def _body_angles(body: BodyConfig) -> tuple[FloatArray, FloatArray]:
    """The body's sensor angles as (1, K) arrays, converted once per body (it is frozen)."""
    return (np.asarray(body.sensor_mounts, dtype=float)[None, :],
            np.asarray(body.sensor_directions, dtype=float)[None, :])


def _nonzero(u: FloatArray) -> FloatArray:
    return np.where(np.abs(u) < _TINY, np.copysign(_TINY, u), u)


def _wall_hits(geometry: Geometry, ox: FloatArray, oy: FloatArray,
               ux: FloatArray, uy: FloatArray, sx: FloatArray, sy: FloatArray) -> FloatArray:
    """Distance to the walls; ``sx``, ``sy`` are ``_nonzero(ux)``, ``_nonzero(uy)``."""
    # From inside the arena the ray leaves through the wall it moves towards on each axis.
    tx = np.where(ux > 0, geometry.width - ox, ox) / np.abs(sx)
    ty = np.where(uy > 0, geometry.height - oy, oy) / np.abs(sy)
    # An origin on or beyond a wall is inside the solid outside the arena: distance 0.
    inside = (ox > 0) & (ox < geometry.width) & (oy > 0) & (oy < geometry.height)
    return np.where(inside, np.minimum(tx, ty), 0.0)


def _obstacle_hits(geometry: Geometry, ox: FloatArray, oy: FloatArray,
                   sx: FloatArray, sy: FloatArray) -> FloatArray:
    """Nearest obstacle hit per ray (slab method over (N, K, M)); inf when none.
    ``sx``, ``sy`` are the ray directions through ``_nonzero``."""
    if len(geometry.obstacles) == 0:
        return np.full(ox.shape, np.inf)
    ix = 1.0 / sx[..., None]
    iy = 1.0 / sy[..., None]
    ox3, oy3 = ox[..., None], oy[..., None]
    ax, bx = (geometry._x0 - ox3) * ix, (geometry._x1 - ox3) * ix
    ay, by = (geometry._y0 - oy3) * iy, (geometry._y1 - oy3) * iy
    t_near = np.maximum(np.minimum(ax, bx), np.minimum(ay, by))
    t_far = np.minimum(np.maximum(ax, bx), np.maximum(ay, by))
    hit = (t_near <= t_far) & (t_far >= 0.0)
    # t_near < 0 <= t_far: the origin is inside (or on) the rectangle, so the distance is 0.
    t = np.where(hit, np.maximum(t_near, 0.0), np.inf)
    return t.min(axis=-1)


def _circle_times(wx: FloatArray, wy: FloatArray, ux: FloatArray, uy: FloatArray,
                  radius: float) -> FloatArray:
    """First hit time of rays o + t u with circles, given w = o - centre; inf when none."""
    b = wx * ux + wy * uy
    c = wx * wx + wy * wy - radius * radius
    disc = b * b - c
    t = -b - np.sqrt(np.maximum(disc, 0.0))
    # c <= 0: the origin is inside/on the disc (distance 0). Otherwise a hit needs real roots
    # in front of the origin; with c > 0 both roots share a sign, so t >= 0 suffices.
    return np.where(c <= 0.0, 0.0, np.where((disc >= 0.0) & (t >= 0.0), t, np.inf))


def _robot_hits(xs: FloatArray, ys: FloatArray, ox: FloatArray, oy: FloatArray,
                ux: FloatArray, uy: FloatArray, radius: float, reach: float,
                neighbour_cull: bool) -> FloatArray:
    """Nearest hit on another robot's disc per ray; inf when none."""
    n = xs.size
    if n < 2:
        return np.full(ox.shape, np.inf)
    if not neighbour_cull or n <= DENSE_UP_TO:
        # Dense (N, K, N): ray of robot i against every disc j, self masked out.
        t = _circle_times(ox[:, :, None] - xs[None, None, :], oy[:, :, None] - ys[None, None, :],
                          ux[:, :, None], uy[:, :, None], radius)
        t[np.arange(n), :, np.arange(n)] = np.inf
        return t.min(axis=-1)
    # Cull: a disc can only be hit within ir_range when its centre is closer than
    # ir_range + 2 radius to the ray owner's centre; test only those (i, j) pairs.
    d2 = (xs[:, None] - xs[None, :]) ** 2 + (ys[:, None] - ys[None, :]) ** 2
    near = d2 < reach * reach
    np.fill_diagonal(near, False)
    pi, pj = np.nonzero(near)  # row-major, so pi is sorted
    out = np.full(ox.shape, np.inf)
    if pi.size == 0:
        return out
    t = _circle_times(ox[pi] - xs[pj, None], oy[pi] - ys[pj, None], ux[pi], uy[pi], radius)
    owners, first = np.unique(pi, return_index=True)
    out[owners] = np.minimum.reduceat(t, first, axis=0)
    return out


def ray_distances(
    geometry: Geometry,
    xs: ArrayLike,
    ys: ArrayLike,
    headings: ArrayLike,
    body: BodyConfig,
    *,
    neighbour_cull: bool = True,
) -> FloatArray:
    """(N, K) distance from each sensor to the nearest wall, obstacle or other robot.

    0 when the sensor origin is inside or touching something; inf when nothing lies within
    ``body.ir_range`` (beyond the range the distance is not computed exactly).
    """
    x, y, h = _poses(xs, ys, headings)
    return _distances(geometry, x, y, sensor_rays(x, y, h, body), body, neighbour_cull)


def _distances(geometry: Geometry, x: FloatArray, y: FloatArray, rays: tuple[FloatArray, ...],
               body: BodyConfig, neighbour_cull: bool, others: bool = True) -> FloatArray:
    ox, oy, ux, uy = rays
    sx, sy = _nonzero(ux), _nonzero(uy)
    d = np.minimum(_wall_hits(geometry, ox, oy, ux, uy, sx, sy),
                   _obstacle_hits(geometry, ox, oy, sx, sy))
    reach = body.ir_range + 2.0 * body.radius
    if others:
        d = np.minimum(d, _robot_hits(x, y, ox, oy, ux, uy, body.radius, reach, neighbour_cull))
    return np.where(d < body.ir_range, d, np.inf)


def readings(geometry: Geometry, xs: ArrayLike, ys: ArrayLike, headings: ArrayLike,
             target_xs: ArrayLike, target_ys: ArrayLike, body: BodyConfig, *,
             others: bool = True) -> tuple[IntArray, IntArray]:
    """Proximity and light together, sharing the sensor rays: what a world tick needs.
    ``others`` False: the robots do not see each other (each is alone in its own copy of the
    arena, as the learning test's trials are)."""
    x, y, h = _poses(xs, ys, headings)
    rays = sensor_rays(x, y, h, body)
    ir = proximity_reading(_distances(geometry, x, y, rays, body, True, others), body)
    return ir, _light(x, rays, target_xs, target_ys, body, geometry)


def proximity_reading(distances: ArrayLike, body: BodyConfig) -> IntArray:
    """IR reading for hit distances: ir_max * (1 - d / ir_range) ** ir_exponent, 0 beyond range."""
    d = np.asarray(distances, dtype=float)
    frac = np.clip(1.0 - d / body.ir_range, 0.0, 1.0)  # inf -> 0
    return np.rint(body.ir_max * frac**body.ir_exponent).astype(np.int64)


def proximity(
    geometry: Geometry,
    xs: ArrayLike,
    ys: ArrayLike,
    headings: ArrayLike,
    body: BodyConfig,
    *,
    neighbour_cull: bool = True,
) -> IntArray:
    """(N, K) IR proximity readings, 0 (nothing within ir_range) to ir_max (touching).

    All K sensors are computed, the rear ones included; the navigation system ignores the
    rear readings (paper, section 2) but other users (logging, tests) may want them.
    """
    d = ray_distances(geometry, xs, ys, headings, body, neighbour_cull=neighbour_cull)
    return proximity_reading(d, body)


def light(
    xs: ArrayLike,
    ys: ArrayLike,
    headings: ArrayLike,
    target_xs: ArrayLike,
    target_ys: ArrayLike,
    body: BodyConfig,
    geometry: Geometry | None = None,
) -> IntArray:
    """(N, K) light readings; robot i sees only its own current target (target_xs[i], target_ys[i]).

    reading = light_max * max(0, cos phi) ** light_exponent / (1 + (d / light_half_distance)^2)
    with d the distance from the sensor to the target and phi the angle between the sensor's
    direction and the sensor-to-target vector; rounded and clipped to [0, light_max].

    Occlusion is a reading (``body.light_blocked``; the paper's simulator is silent on it).
    Off: obstacles and other robots do not shadow the target, the light gradient exists
    everywhere in the arena, and a robot behind an obstacle can still tell where its target
    lies. On (with ``geometry`` given): a sensor whose straight line to the target crosses an
    obstacle reads 0. Other robots never shadow it.
    """
    x, y, h = _poses(xs, ys, headings)
    return _light(x, sensor_rays(x, y, h, body), target_xs, target_ys, body, geometry)


def _light(x: FloatArray, rays: tuple[FloatArray, ...], target_xs: ArrayLike,
           target_ys: ArrayLike, body: BodyConfig, geometry: Geometry | None) -> IntArray:
    value = _light_values(x, rays, target_xs, target_ys, body, geometry)
    return np.clip(np.rint(value), 0, body.light_max).astype(np.int64)


def light_values(xs: ArrayLike, ys: ArrayLike, headings: ArrayLike, target_xs: ArrayLike,
                 target_ys: ArrayLike, body: BodyConfig,
                 geometry: Geometry | None = None) -> FloatArray:
    """:func:`light` before rounding and clipping (for checking other implementations)."""
    x, y, h = _poses(xs, ys, headings)
    return _light_values(x, sensor_rays(x, y, h, body), target_xs, target_ys, body, geometry)


def shadowed(geometry: Geometry, ox: FloatArray, oy: FloatArray, vx: FloatArray,
             vy: FloatArray) -> np.ndarray:
    """Whether the segment from each sensor origin (ox, oy) along (vx, vy) to its target
    crosses an obstacle (slab method with t in [0, 1], over (N, K, M)); False without any."""
    if len(geometry.obstacles) == 0:
        return np.zeros(ox.shape, dtype=bool)
    ix = 1.0 / _nonzero(vx)[..., None]
    iy = 1.0 / _nonzero(vy)[..., None]
    ox3, oy3 = ox[..., None], oy[..., None]
    ax, bx = (geometry._x0 - ox3) * ix, (geometry._x1 - ox3) * ix
    ay, by = (geometry._y0 - oy3) * iy, (geometry._y1 - oy3) * iy
    t_near = np.maximum(np.minimum(ax, bx), np.minimum(ay, by))
    t_far = np.minimum(np.maximum(ax, bx), np.maximum(ay, by))
    return ((t_near <= t_far) & (t_far >= 0.0) & (t_near <= 1.0)).any(axis=-1)


def _light_values(x: FloatArray, rays: tuple[FloatArray, ...], target_xs: ArrayLike,
                  target_ys: ArrayLike, body: BodyConfig,
                  geometry: Geometry | None = None) -> FloatArray:
    tx = np.asarray(target_xs, dtype=float).reshape(-1)
    ty = np.asarray(target_ys, dtype=float).reshape(-1)
    if tx.shape != x.shape or ty.shape != x.shape:
        raise ValueError(f"need one target per robot: {x.size} robots, {tx.size}/{ty.size} targets")
    ox, oy, ux, uy = rays
    vx, vy = tx[:, None] - ox, ty[:, None] - oy
    d = np.hypot(vx, vy)
    # A target at the sensor (within rounding error) is dead ahead of it (cos phi = 1): the
    # direction of a vanishing vector is noise.
    apart = d > 1e-6
    cos_phi = np.where(apart, (vx * ux + vy * uy) / np.where(apart, d, 1.0), 1.0)
    gain = np.maximum(cos_phi, 0.0) ** body.light_exponent
    value = body.light_max * gain / (1.0 + (d / body.light_half_distance) ** 2)
    if body.light_blocked and geometry is not None:
        value = np.where(shadowed(geometry, ox, oy, vx, vy), 0.0, value)
    return value


def facing_light_readings(distance: float, body: BodyConfig) -> list[int]:
    """The K light readings of a robot facing its target, centre to centre ``distance``
    away (what docs/CONFIG.md tabulates for the light model's options)."""
    return light([0.0], [0.0], [0.0], [float(distance)], [0.0], body)[0].tolist()


def facing_light_reading(distance: float, body: BodyConfig) -> int:
    """The brightest reading of a robot facing its target ``distance`` away: with the
    default sensor layout, that of each front sensor."""
    return max(facing_light_readings(distance, body))


def facing_light_peak(body: BodyConfig, step: float = 0.5,
                      farthest: float = 3000.0) -> tuple[int, float]:
    """(reading, centre distance): the brightest light reading a robot driving straight at
    its target ever gets, and where. Close up the front sensors see the target off their
    axes, so the reading rises, peaks and falls again on the way in: no higher threshold
    is ever reached head-on, and a light capture at this one happens nearest the target."""
    distances = np.arange(body.radius + step, farthest, step)
    n = distances.size
    values = light(np.zeros(n), np.zeros(n), np.zeros(n), distances, np.zeros(n),
                   body).max(axis=1)
    best = int(np.argmax(values))
    return int(values[best]), float(distances[best])


def wall_distances(width: float, height: float, xs: ArrayLike, ys: ArrayLike) -> FloatArray:
    """(N,) distance from each point to the nearest wall of a ``width`` x ``height`` arena
    (negative outside it)."""
    x = np.asarray(xs, dtype=float).reshape(-1)
    y = np.asarray(ys, dtype=float).reshape(-1)
    return np.minimum(np.minimum(x, width - x), np.minimum(y, height - y))


def rect_distances(rects: ArrayLike, xs: ArrayLike, ys: ArrayLike) -> FloatArray:
    """(N, M) signed distance from each point to each rectangle (x0, y0, x1, y1) of
    ``rects``: Euclidean outside, minus the depth to the nearest edge inside."""
    r = np.asarray(rects, dtype=float).reshape(-1, 4)
    x = np.asarray(xs, dtype=float).reshape(-1, 1)
    y = np.asarray(ys, dtype=float).reshape(-1, 1)
    # mx > 0 is how far the point lies left or right of the rectangle, mx <= 0 minus how
    # deep it lies in its x range (likewise my): the depth inside is -max(mx, my).
    mx = np.maximum(r[:, 0] - x, x - r[:, 2])
    my = np.maximum(r[:, 1] - y, y - r[:, 3])
    inside = (mx <= 0.0) & (my <= 0.0)
    outside = np.hypot(np.maximum(mx, 0.0), np.maximum(my, 0.0))
    return np.where(inside, np.maximum(mx, my), outside)


def obstacle_distances(geometry: Geometry, xs: ArrayLike, ys: ArrayLike) -> FloatArray:
    """(N,) signed distance from each point to the nearest obstacle (negative inside one);
    +inf in an arena without obstacles."""
    x = np.asarray(xs, dtype=float).reshape(-1)
    if len(geometry.obstacles) == 0:
        return np.full(x.shape, np.inf)
    return rect_distances(geometry.obstacles, x, ys).min(axis=1)


def lines_blocked(geometry: Geometry, xs: ArrayLike, ys: ArrayLike, target_xs: ArrayLike,
                  target_ys: ArrayLike) -> np.ndarray:
    """(N,) whether the straight line from each point to its target crosses an obstacle:
    what ``light_blocked`` darkens (:func:`shadowed` for points rather than sensors)."""
    x = np.asarray(xs, dtype=float).reshape(-1, 1)
    y = np.asarray(ys, dtype=float).reshape(-1, 1)
    vx = np.asarray(target_xs, dtype=float).reshape(-1, 1) - x
    vy = np.asarray(target_ys, dtype=float).reshape(-1, 1) - y
    return shadowed(geometry, x, y, vx, vy)[:, 0]


def obstacle_gaps(geometry: Geometry, xs: ArrayLike, ys: ArrayLike, radius: float) -> FloatArray:
    """(N,) distance from each robot's rim to the nearest wall or obstacle; negative on overlap."""
    gap = wall_distances(geometry.width, geometry.height, xs, ys)
    if len(geometry.obstacles):
        gap = np.minimum(gap, obstacle_distances(geometry, xs, ys))
    return gap - radius


def robot_gaps(xs: ArrayLike, ys: ArrayLike, radius: float) -> FloatArray:
    """(N, N) rim-to-rim distances between robots, negative if overlapping; +inf on the diagonal."""
    x = np.asarray(xs, dtype=float).reshape(-1)
    y = np.asarray(ys, dtype=float).reshape(-1)
    g = np.hypot(x[:, None] - x[None, :], y[:, None] - y[None, :]) - 2.0 * radius
    np.fill_diagonal(g, np.inf)
    return g
