"""Compiled sensing and event geometry: world/sensing.py's arithmetic as numba loops.

world/sensing.py is the reference: readable numpy, one array operation per step. A world
tick there is ~90 small numpy calls, and at a handful of robots their call overhead is most
of the tick. Here each function is one compiled loop over robots x sensors x (walls,
obstacles, other robots) doing the same operations on the same float64 values in the same
order, so the results are the same bits (tests/test_kernels.py checks it against the
reference):

- no ``fastmath``: LLVM then neither reorders nor contracts a * b + c into an FMA, and
  +, -, *, /, sqrt are exactly rounded, so each value equals numpy's element-wise one;
- ``hypot`` is libm's in both (numpy's npy_hypot and numba's math.hypot call it);
- trigonometry stays in numpy (the caller passes cos/sin of the sensor angles): numpy may
  use its own SIMD cos/sin, which need not match libm's;
- ``x ** 2.0`` and ``x ** 1.0`` are numpy's fast paths (square, copy), i.e. exactly x * x
  and x; other exponents would go through pow, so :func:`exact_exponent` tells the caller
  to use the reference then;
- minimum / maximum / clip follow numpy's rules (the first operand on ties; NaN, where
  they would differ, does not arise from finite poses).

``cache=True`` keeps the machine code next to this file (or in numba's user-wide cache when
that is read-only), so a world process compiles once per installation, not at every start.
"""

from __future__ import annotations

import math

import numpy as np

from antnav.base.jit import njit_cached, no_blas_probe
from antnav.base.settings.world_config import BodyConfig

from . import sensing

# The same constants as the reference.
_TINY = sensing._TINY
_LIGHT_APART = 1e-6  # world.sensing._light: a target this close is dead ahead


def exact_exponent(e: float) -> bool:
    """Whether the kernels reproduce numpy's ``x ** e`` bit for bit (its square/copy paths)."""
    return e in (1.0, 2.0)


@njit_cached
def _min(a, b):
    return a if a <= b else b


@njit_cached
def _max(a, b):
    return a if a >= b else b


@njit_cached
def _power(x, e):
    # numpy's exact paths for the exponents exact_exponent() admits (the world uses the
    # kernels only for those); any other goes through pow (antnav.experiments.trials).
    if e == 2.0:
        return x * x
    if e == 1.0:
        return x
    return x ** e


@njit_cached
def _nonzero(u):
    return math.copysign(_TINY, u) if abs(u) < _TINY else u


@njit_cached
def _circle_time(wx, wy, ux, uy, r2):
    b = wx * ux + wy * uy
    c = wx * wx + wy * wy - r2
    disc = b * b - c
    t = -b - math.sqrt(_max(disc, 0.0))
    if c <= 0.0:
        return 0.0
    if disc >= 0.0 and t >= 0.0:
        return t
    return math.inf


@njit_cached
def wall_obstacle_distance(ox, oy, ux, uy, width, height, obstacles):
    """Distance along the ray (ox, oy) + t (ux, uy) to the arena's walls or the nearest
    obstacle, as world.sensing's _wall_hits and _obstacle_hits: from inside, the ray leaves
    through the wall it moves towards; obstacles by the slab method."""
    sx = _nonzero(ux)
    sy = _nonzero(uy)
    tx = (width - ox if ux > 0 else ox) / abs(sx)
    ty = (height - oy if uy > 0 else oy) / abs(sy)
    inside = ox > 0 and ox < width and oy > 0 and oy < height
    d = _min(tx, ty) if inside else 0.0
    if obstacles.shape[0]:
        ix = 1.0 / sx
        iy = 1.0 / sy
        best = math.inf
        for j in range(obstacles.shape[0]):
            ax = (obstacles[j, 0] - ox) * ix
            bx = (obstacles[j, 2] - ox) * ix
            ay = (obstacles[j, 1] - oy) * iy
            by = (obstacles[j, 3] - oy) * iy
            t_near = _max(_min(ax, bx), _min(ay, by))
            t_far = _min(_max(ax, bx), _max(ay, by))
            if t_near <= t_far and t_far >= 0.0:
                best = _min(best, _max(t_near, 0.0))
        d = _min(d, best)
    return d


@njit_cached
def light_value(ox, oy, ux, uy, tx, ty, light_max, light_half_distance, light_exponent,
                light_blocked, obstacles):
    """One light sensor's value before rounding, as world.sensing._light_values; with
    light_blocked, 0 when its line to the target crosses an obstacle."""
    vx = tx - ox
    vy = ty - oy
    dist = math.hypot(vx, vy)
    cos_phi = (vx * ux + vy * uy) / dist if dist > _LIGHT_APART else 1.0
    gain = _power(_max(cos_phi, 0.0), light_exponent)
    q = dist / light_half_distance
    value = light_max * gain / (1.0 + q * q)
    if light_blocked and _shadowed(obstacles, ox, oy, vx, vy):
        return 0.0
    return value


@njit_cached
def ir_reading(distance, ir_range, ir_max, ir_exponent):
    """A proximity reading from its hit distance, as world.sensing.proximity_reading."""
    frac = _min(_max(1.0 - distance / ir_range, 0.0), 1.0)
    return np.int64(np.rint(ir_max * _power(frac, ir_exponent)))


@njit_cached
def light_reading(value, light_max):
    """A light reading from its value, as world.sensing.light rounds and clips it."""
    return np.int64(_min(_max(np.rint(value), 0.0), light_max))


@njit_cached
def raw_readings(xs, ys, cos_angles, sin_angles, targets, target_of, width, height, obstacles,
                 radius, ir_range, light_max, light_half_distance, light_exponent,
                 light_blocked, dense_up_to):
    """Before rounding: (distances, light values), float (N, K), as
    world.sensing.ray_distances and world.sensing.light_values. Robot i's target is
    ``targets[target_of[i]]`` (targets is (T, 2)); ``cos_angles`` and ``sin_angles`` are
    (N, 2K): cos/sin of the sensor mount angles (columns 0..K-1) and of the look angles
    (K..2K-1), in radians."""
    n = cos_angles.shape[0]
    k = cos_angles.shape[1] // 2
    distances = np.empty((n, k))
    values = np.empty((n, k))
    reach = ir_range + 2.0 * radius
    reach2 = reach * reach
    r2 = radius * radius
    cull = n > dense_up_to
    near = np.empty(n, dtype=np.int64)
    for i in range(n):
        # The discs robot i's rays are tested against: every other one up to dense_up_to
        # robots, else those whose centres lie within reach (the reference's culling: the
        # same pairs, in the same order).
        count = 0
        for j in range(n):
            if j == i:
                continue
            if cull:
                dx = xs[i] - xs[j]
                dy = ys[i] - ys[j]
                if not dx * dx + dy * dy < reach2:
                    continue
            near[count] = j
            count += 1
        for s in range(k):
            ox = xs[i] + radius * cos_angles[i, s]
            oy = ys[i] + radius * sin_angles[i, s]
            ux = cos_angles[i, k + s]
            uy = sin_angles[i, k + s]
            d = wall_obstacle_distance(ox, oy, ux, uy, width, height, obstacles)
            # Other robots' discs.
            best = math.inf
            for jj in range(count):
                j = near[jj]
                best = _min(best, _circle_time(ox - xs[j], oy - ys[j], ux, uy, r2))
            d = _min(d, best)
            distances[i, s] = d if d < ir_range else math.inf
            values[i, s] = light_value(ox, oy, ux, uy, targets[target_of[i], 0],
                                       targets[target_of[i], 1], light_max,
                                       light_half_distance, light_exponent, light_blocked,
                                       obstacles)
    return distances, values


@njit_cached
def _shadowed(obstacles, ox, oy, vx, vy):
    """world.sensing.shadowed for one segment: does (ox, oy) + t (vx, vy), t in [0, 1],
    cross an obstacle?"""
    ix = 1.0 / _nonzero(vx)
    iy = 1.0 / _nonzero(vy)
    for j in range(obstacles.shape[0]):
        ax = (obstacles[j, 0] - ox) * ix
        bx = (obstacles[j, 2] - ox) * ix
        ay = (obstacles[j, 1] - oy) * iy
        by = (obstacles[j, 3] - oy) * iy
        t_near = _max(_min(ax, bx), _min(ay, by))
        t_far = _min(_max(ax, bx), _max(ay, by))
        if t_near <= t_far and t_far >= 0.0 and t_near <= 1.0:
            return True
    return False


@njit_cached
def readings(xs, ys, cos_angles, sin_angles, targets, target_of, width, height, obstacles,
             radius, ir_range, ir_max, ir_exponent, light_max, light_half_distance,
             light_exponent, light_blocked, dense_up_to):
    """(ir, light) int64 arrays (N, K), as world.sensing.readings: :func:`raw_readings`
    rounded as world.sensing.proximity_reading and world.sensing.light round them."""
    distances, values = raw_readings(xs, ys, cos_angles, sin_angles, targets, target_of,
                                     width, height, obstacles, radius, ir_range, light_max,
                                     light_half_distance, light_exponent, light_blocked,
                                     dense_up_to)
    n, k = distances.shape
    ir = np.empty((n, k), dtype=np.int64)
    light = np.empty((n, k), dtype=np.int64)
    for i in range(n):
        for s in range(k):
            ir[i, s] = ir_reading(distances[i, s], ir_range, ir_max, ir_exponent)
            light[i, s] = light_reading(values[i, s], light_max)
    return ir, light


@njit_cached
def obstacle_gap(x, y, width, height, obstacles, radius):
    """One body's rim-to-nearest-wall-or-obstacle distance, as world.sensing.obstacle_gaps."""
    gap = _min(_min(x, width - x), _min(y, height - y))
    if obstacles.shape[0]:
        best = math.inf
        for j in range(obstacles.shape[0]):
            mx = _max(obstacles[j, 0] - x, x - obstacles[j, 2])
            my = _max(obstacles[j, 1] - y, y - obstacles[j, 3])
            if mx <= 0.0 and my <= 0.0:
                signed = _max(mx, my)
            else:
                signed = math.hypot(_max(mx, 0.0), _max(my, 0.0))
            best = _min(best, signed)
        gap = _min(gap, best)
    return gap - radius


@njit_cached
def obstacle_gaps(xs, ys, width, height, obstacles, radius):
    """(N,) rim-to-nearest-wall-or-obstacle distances, as world.sensing.obstacle_gaps."""
    n = xs.shape[0]
    out = np.empty(n)
    for i in range(n):
        out[i] = obstacle_gap(xs[i], ys[i], width, height, obstacles, radius)
    return out


@njit_cached
def _touching(xs, ys, a, b, diameter, contact_gap):
    dx = xs[a] - xs[b]
    dy = ys[a] - ys[b]
    # hypot(dx, dy) >= |dx| even rounded, so this skips only pairs that the exact test
    # would reject too, and most pairs cost no hypot.
    if abs(dx) - diameter >= contact_gap or abs(dy) - diameter >= contact_gap:
        return False
    return math.hypot(dx, dy) - diameter < contact_gap


@njit_cached
def touching_pairs(xs, ys, radius, contact_gap):
    """(P, 2) index pairs a < b, row-major, whose rim-to-rim distance (world.sensing.robot_gaps)
    is under ``contact_gap``."""
    n = xs.shape[0]
    diameter = 2.0 * radius
    count = 0
    for a in range(n):
        for b in range(a + 1, n):
            if _touching(xs, ys, a, b, diameter, contact_gap):
                count += 1
    out = np.empty((count, 2), dtype=np.int64)
    if count == 0:
        return out
    count = 0
    for a in range(n):
        for b in range(a + 1, n):
            if _touching(xs, ys, a, b, diameter, contact_gap):
                out[count, 0] = a
                out[count, 1] = b
                count += 1
    return out


@njit_cached
def events(xs, ys, targets, target_of, width, height, obstacles, radius, collision_gap,
           capture_radius, contact_gap):
    """What a tick's event detection needs, in one call: (colliding, near, touching) with
    ``colliding[i]`` obstacle_gaps < collision_gap, ``near[i]`` robot i's centre within
    ``capture_radius`` of its target, ``touching`` as :func:`touching_pairs`."""
    n = xs.shape[0]
    gaps = obstacle_gaps(xs, ys, width, height, obstacles, radius)
    colliding = np.empty(n, dtype=np.bool_)
    near = np.empty(n, dtype=np.bool_)
    for i in range(n):
        colliding[i] = gaps[i] < collision_gap
        t = target_of[i]
        near[i] = math.hypot(xs[i] - targets[t, 0], ys[i] - targets[t, 1]) < capture_radius
    return colliding, near, touching_pairs(xs, ys, radius, contact_gap)


@njit_cached
def tick(xs, ys, cos_angles, sin_angles, targets, target_of, width, height, obstacles,
         radius, ir_range, ir_max, ir_exponent, light_max, light_half_distance, light_exponent,
         light_blocked, dense_up_to, collision_gap, capture_radius, contact_gap):
    """:func:`readings` and :func:`events` of the same poses in one call (ir, light,
    colliding, near, touching): what a world tick needs, for one call's overhead."""
    ir, light = readings(xs, ys, cos_angles, sin_angles, targets, target_of, width, height,
                         obstacles, radius, ir_range, ir_max, ir_exponent, light_max,
                         light_half_distance, light_exponent, light_blocked, dense_up_to)
    colliding, near, touching = events(xs, ys, targets, target_of, width, height, obstacles,
                                       radius, collision_gap, capture_radius, contact_gap)
    return ir, light, colliding, near, touching


def _c(a: np.ndarray) -> np.ndarray:
    # One array type per argument, so each kernel compiles (and caches) one specialisation.
    return np.ascontiguousarray(a, dtype=np.float64)


class CompiledSensing:
    """world.sensing's readings and event geometry for one arena and body, compiled.

    Falls back to the numpy reference for the readings when the body's exponents are ones
    the kernels cannot reproduce exactly (see :func:`exact_exponent`)."""

    def __init__(self, geometry: sensing.Geometry, body: BodyConfig) -> None:
        self.geometry = geometry
        self.body = body
        self.exact = exact_exponent(body.ir_exponent) and exact_exponent(body.light_exponent)
        # Mount angles then look angles: one radians/cos/sin call each per tick.
        self._angles = np.array([*body.sensor_mounts, *body.sensor_directions],
                                dtype=np.float64)[None, :]
        self._obstacles = np.ascontiguousarray(geometry.obstacles, dtype=np.float64)
        self._constants = (float(geometry.width), float(geometry.height), self._obstacles,
                           float(body.radius), float(body.ir_range), float(body.ir_max),
                           float(body.ir_exponent), float(body.light_max),
                           float(body.light_half_distance), float(body.light_exponent),
                           bool(body.light_blocked), sensing.DENSE_UP_TO)
        # Load (or compile) the kernels now, not in the first ticks: with no robots they
        # do nothing else. A cold cache makes this take seconds once per installation.
        none = np.zeros(0)
        with no_blas_probe():
            self.tick(none, none, none, np.zeros((1, 2)), np.zeros(0, np.int64), 0.0, 0.0, 0.0)
            self.readings(none, none, none, np.zeros((1, 2)), np.zeros(0, np.int64))

    def readings(self, xs: np.ndarray, ys: np.ndarray, headings: np.ndarray,
                 targets: np.ndarray, target_of: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(ir, light) as :func:`world.sensing.readings`, robot i's target being
        ``targets[target_of[i]]``; float64 (N,) poses, (T, 2) targets, (N,) int indices."""
        targets = _c(targets)
        target_of = np.ascontiguousarray(target_of, dtype=np.int64)
        if not self.exact:
            return sensing.readings(self.geometry, xs, ys, headings, targets[target_of, 0],
                                    targets[target_of, 1], self.body)
        angles = np.radians(_c(headings)[:, None] + self._angles)
        return readings(_c(xs), _c(ys), np.cos(angles), np.sin(angles), targets, target_of,
                        *self._constants)

    def tick(self, xs: np.ndarray, ys: np.ndarray, headings: np.ndarray, targets: np.ndarray,
             target_of: np.ndarray, collision_gap: float, capture_radius: float,
             contact_gap: float) -> tuple[np.ndarray, ...]:
        """(ir, light, colliding, near, touching): :meth:`readings` and :meth:`events` of the
        same poses at once."""
        if not self.exact:
            return (*self.readings(xs, ys, headings, targets, target_of),
                    *self.events(xs, ys, targets, target_of, collision_gap, capture_radius,
                                 contact_gap))
        angles = np.radians(_c(headings)[:, None] + self._angles)
        return tick(_c(xs), _c(ys), np.cos(angles), np.sin(angles), _c(targets),
                    np.ascontiguousarray(target_of, dtype=np.int64), *self._constants,
                    float(collision_gap), float(capture_radius), float(contact_gap))

    def raw_readings(self, xs: np.ndarray, ys: np.ndarray, headings: np.ndarray,
                     targets: np.ndarray, target_of: np.ndarray,
                     ) -> tuple[np.ndarray, np.ndarray]:
        """(distances, light values) before rounding, for tests: see :func:`raw_readings`."""
        angles = np.radians(_c(headings)[:, None] + self._angles)
        c = self._constants
        return raw_readings(_c(xs), _c(ys), np.cos(angles), np.sin(angles), _c(targets),
                            np.ascontiguousarray(target_of, dtype=np.int64), *c[:5], *c[7:])

    def obstacle_gaps(self, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
        """As :func:`world.sensing.obstacle_gaps`."""
        g = self.geometry
        return obstacle_gaps(_c(xs), _c(ys), g.width, g.height, self._obstacles,
                             float(self.body.radius))

    def touching_pairs(self, xs: np.ndarray, ys: np.ndarray, contact_gap: float) -> np.ndarray:
        """Pairs (a, b), a < b, with :func:`world.sensing.robot_gaps` under ``contact_gap``."""
        return touching_pairs(_c(xs), _c(ys), float(self.body.radius), float(contact_gap))

    def events(self, xs: np.ndarray, ys: np.ndarray, targets: np.ndarray,
               target_of: np.ndarray, collision_gap: float, capture_radius: float,
               contact_gap: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(colliding, near, touching) for World._detect_events: obstacle_gaps <
        collision_gap, centre within capture_radius of ``targets[target_of[i]]``, and
        :meth:`touching_pairs`."""
        g = self.geometry
        return events(_c(xs), _c(ys), _c(targets), np.ascontiguousarray(target_of, np.int64),
                      g.width, g.height, self._obstacles, float(self.body.radius),
                      float(collision_gap), float(capture_radius), float(contact_gap))
