"""Where a robot is in an arena, for the probes: regions, situations behind the obstacle,
turns towards the target and spinning; the distances come from world.sensing.

Regions (robot centre; the first that applies): near a target (within NEAR of its centre),
near an obstacle (within NEAR of the rectangle), along a wall (within NEAR of a wall), the
open.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from antnav.base.settings.world_config import WorldConfig
from antnav.world import sensing
from antnav.world.scenario import Scenario

NEAR = 100.0  # d.u.: "within 100 d.u." of a wall, the obstacle, a target
STEERING_CONE = 15.0  # degrees, as world.sim.STEERING_CONE
# The legacy circling test's window and threshold (antnav/base/settings/brain_config.py): moving in
# circles.
SPIN_WINDOW = 50
SPIN_DEGREES = 360.0

REGIONS = ("target", "obstacle", "wall", "open")


@dataclass
class Arena:
    """A scenario's geometry as arrays, with the robots' radius and capture radius."""

    width: float
    height: float
    rects: np.ndarray  # (M, 4)
    targets: np.ndarray  # (K, 2)
    radius: float
    capture_radius: float

    @classmethod
    def of(cls, scenario: Scenario, world_config: WorldConfig) -> Arena:
        return cls(scenario.width, scenario.height,
                   np.array([[o.x0, o.y0, o.x1, o.y1] for o in scenario.obstacles],
                            float).reshape(-1, 4),
                   np.array([[t.x, t.y] for t in scenario.targets], float).reshape(-1, 2),
                   world_config.body.radius, world_config.capture_radius)

    @cached_property
    def geometry(self) -> sensing.Geometry:
        return sensing.Geometry(self.width, self.height, self.rects)

    def free_area_shares(self, step: float = 2.0) -> dict[str, float]:
        """The share of the space a robot centre can occupy (radius from walls and obstacles)
        that each region covers: what uniform occupancy would give."""
        r = self.radius
        xs = np.arange(r + step / 2, self.width - r, step)
        ys = np.arange(r + step / 2, self.height - r, step)
        gx, gy = (a.ravel() for a in np.meshgrid(xs, ys))
        ok = sensing.obstacle_distances(self.geometry, gx, gy) >= r
        code = region_codes(self, gx[ok], gy[ok])
        return {name: round(float((code == i).mean()), 3) for i, name in enumerate(REGIONS)}


def region_codes(arena: Arena, x: np.ndarray, y: np.ndarray, near: float = NEAR) -> np.ndarray:
    """Index into REGIONS per point: target > obstacle > wall > open (the first that applies)."""
    x, y = np.asarray(x, float).ravel(), np.asarray(y, float).ravel()
    code = np.full(x.shape, REGIONS.index("open"), dtype=np.int8)
    code[sensing.wall_distances(arena.width, arena.height, x, y) <= near] = REGIONS.index("wall")
    code[sensing.obstacle_distances(arena.geometry, x, y) <= near] = REGIONS.index("obstacle")
    targets = arena.targets
    dt = np.hypot(x[:, None] - targets[:, 0], y[:, None] - targets[:, 1]).min(axis=1)
    code[dt <= near] = REGIONS.index("target")
    return code


def behind(arena: Arena, xy: np.ndarray, target: np.ndarray, near: float = NEAR,
           ) -> tuple[np.ndarray, np.ndarray]:
    """(T, R) masks from positions (T, R, 2) and current targets (T, R): behind the obstacle
    (within ``near`` of it, the line to the current target crossing it), and blocked (the
    line crossing it, anywhere)."""
    shape = target.shape
    x, y = xy[..., 0].ravel(), xy[..., 1].ravel()
    cur = target.ravel().astype(int)
    tx, ty = arena.targets[cur, 0], arena.targets[cur, 1]
    blocked = sensing.lines_blocked(arena.geometry, x, y, tx, ty)
    close = sensing.obstacle_distances(arena.geometry, x, y) <= near
    return (close & blocked).reshape(shape), blocked.reshape(shape)


def nearest_is_wall(arena: Arena, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Per point: whether the nearest solid is a wall rather than an obstacle (where a
    collision there happened)."""
    x, y = np.asarray(x, float).ravel(), np.asarray(y, float).ravel()
    return sensing.wall_distances(arena.width, arena.height, x, y) \
        <= sensing.obstacle_distances(arena.geometry, x, y)


def bearing_off(x: np.ndarray, y: np.ndarray, heading: np.ndarray, tx: np.ndarray,
                ty: np.ndarray) -> np.ndarray:
    """Degrees from the heading to the target, in [-180, 180): + the target is to the left."""
    bearing = np.degrees(np.arctan2(np.asarray(ty) - y, np.asarray(tx) - x))
    return (bearing - np.asarray(heading) + 180.0) % 360.0 - 180.0


def seeking(off: np.ndarray, turn: np.ndarray, cone: float = STEERING_CONE) -> np.ndarray:
    """Per sample: 1 a turn towards the target, 0 not, -1 the target within the cone (not
    counted), as the world's steering diagnostic (+ turn is clockwise, i.e. to the right)."""
    off, turn = np.asarray(off, float), np.asarray(turn, float)
    toward = ((off > 0) & (turn < 0)) | ((off < 0) & (turn > 0))
    return np.where(np.abs(off) > cone, toward.astype(np.int8), np.int8(-1))


def share(flags: np.ndarray) -> float | None:
    """The share of counted samples (>= 0) that are 1; None when none is counted."""
    counted = flags[flags >= 0]
    return round(float(counted.mean()), 3) if counted.size else None


def quarter_slices(ticks: int) -> dict[str, slice]:
    q = ticks // 4
    return {"all": slice(0, ticks), "first quarter": slice(0, q),
            "last quarter": slice(ticks - q, ticks)}


def spinning(turn: np.ndarray, window: int = SPIN_WINDOW,
             threshold: float = SPIN_DEGREES) -> np.ndarray:
    """(T, R): the turns of the last ``window`` ticks (this one included) sum to at least
    ``threshold`` degrees either way: what the brain's circling test (window 50, 360 degrees;
    off in the default profile) would call moving in circles."""
    c = np.cumsum(np.asarray(turn, float), axis=0)
    out = np.zeros(turn.shape, dtype=bool)
    if len(turn) >= window:
        prev = np.vstack([np.zeros((1,) + turn.shape[1:]), c[:-window]])
        out[window - 1:] = np.abs(c[window - 1:] - prev) >= threshold
    return out
