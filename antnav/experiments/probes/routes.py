"""The shortest routes a trail can take in an arena: what it measures at best."""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence

import numpy as np


def inflated_polygon(rect: Sequence[float], r: float, per_arc: int = 8) -> np.ndarray:
    """A convex polygon containing the rectangle grown by ``r`` (rounded corners): vertices on
    arcs of radius r / cos(half step), so its edges stay outside the rounded shape."""
    x0, y0, x1, y1 = rect
    corners = ((x1, y0, -90.0), (x1, y1, 0.0), (x0, y1, 90.0), (x0, y0, 180.0))
    step = 90.0 / per_arc
    rr = r / math.cos(math.radians(step / 2))
    pts = []
    for cx, cy, start in corners:
        for k in range(per_arc):
            a = math.radians(start + step * (k + 0.5))
            pts.append((cx + rr * math.cos(a), cy + rr * math.sin(a)))
    return np.array(pts)


def _enters(poly: list[tuple[float, float, float, float]], px: float, py: float, qx: float,
            qy: float, eps: float = 1e-7) -> bool:
    """Whether the segment p-q passes through the open interior of a convex polygon, given as
    its edges (ax, ay, nx, ny): a point on each and its outward normal (Cyrus-Beck)."""
    dx, dy = qx - px, qy - py
    t0, t1 = 0.0, 1.0
    for ax, ay, nx, ny in poly:
        num = nx * (ax - px) + ny * (ay - py) - eps  # strictly inside: n . (x - a) < -eps
        den = nx * dx + ny * dy
        if abs(den) < 1e-12:
            if num <= 0:
                return False
            continue
        t = num / den
        if den > 0:
            t1 = min(t1, t)
        else:
            t0 = max(t0, t)
        if t0 >= t1:
            return False
    return t1 - t0 > 1e-9


def _edges(poly: np.ndarray) -> list[tuple[float, float, float, float]]:
    """A CCW polygon's edges as (a point, the outward normal)."""
    out = []
    for i in range(len(poly)):
        (ax, ay), (bx, by) = poly[i].tolist(), poly[(i + 1) % len(poly)].tolist()
        out.append((ax, ay, by - ay, ax - bx))
    return out


def geodesic(p: Sequence[float] | np.ndarray, q: Sequence[float] | np.ndarray,
             polys: Sequence[np.ndarray]) -> tuple[float, list[np.ndarray]]:
    """The shortest path from p to q around convex polygons (a visibility graph)."""
    nodes = [(float(p[0]), float(p[1])), (float(q[0]), float(q[1]))]
    for poly in polys:
        nodes += [tuple(v) for v in poly.tolist()]
    edges = [_edges(poly) for poly in polys]
    n = len(nodes)

    def clear(i: int, j: int) -> bool:
        (px, py), (qx, qy) = nodes[i], nodes[j]
        return not any(_enters(e, px, py, qx, qy) for e in edges)

    best = [math.inf] * n
    prev = [-1] * n
    best[0] = 0.0
    heap = [(0.0, 0)]
    done = [False] * n
    while heap:
        d, i = heapq.heappop(heap)
        if done[i]:
            continue
        done[i] = True
        if i == 1:
            break
        for j in range(n):
            if not done[j]:
                nd = d + math.dist(nodes[i], nodes[j])
                if nd < best[j] and clear(i, j):
                    best[j], prev[j] = nd, i
                    heapq.heappush(heap, (nd, j))
    path, i = [], 1
    while i != -1:
        path.append(np.array(nodes[i]))
        i = prev[i]
    return best[1], path[::-1]


def _point_along(path: list[np.ndarray], s: float) -> np.ndarray:
    for a, b in zip(path, path[1:]):
        seg = float(np.hypot(*(b - a)))
        if s <= seg:
            return a + (b - a) * (s / seg if seg else 0.0)
        s -= seg
    return path[-1]


def optimum_legs(targets: Sequence[Sequence[float]], rects: Sequence[Sequence[float]],
                 radius: float, capture_radius: float, cycles: int = 4) -> dict:
    """Shortest legs of the capture cycle for a robot centre keeping ``radius`` from every
    obstacle: target centre to target centre, and capture to capture (a capture the centre
    entering the capture circle, as world/sim.py; the next leg starts where it entered),
    in the steady cycle."""
    polys = [inflated_polygon(r, radius) for r in rects]
    t = [np.asarray(v, float) for v in targets]
    k = len(t)
    centre = [geodesic(t[i], t[(i + 1) % k], polys)[0] for i in range(k)]
    at = t[0]
    legs: list[float] = []
    for _ in range(cycles):
        legs = []
        for i in range(k):
            length, path = geodesic(at, t[(i + 1) % k], polys)
            legs.append(max(0.0, length - capture_radius))
            at = _point_along(path, length - capture_radius) if length > capture_radius else at
    return {"target_to_target": [round(v, 1) for v in centre],
            "target_to_target_mean": round(float(np.mean(centre)), 1),
            "capture_to_capture": [round(v, 1) for v in legs],
            "capture_to_capture_mean": round(float(np.mean(legs)), 1),
            "straight_line": [round(float(np.hypot(*(t[(i + 1) % k] - t[i]))), 1)
                              for i in range(k)]}

