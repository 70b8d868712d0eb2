"""pymunk's per-tick calls without its Python layer: the world's physics hot path.

A world tick sets every body's velocity, steps the space a few times and reads every position
back. Through pymunk's properties and ``Space.step`` each is a Python frame or two around one
chipmunk call; here each is that chipmunk call (pymunk's own cffi ``lib``), which does the
same thing to the same bodies, so the motion is the same bits. ``Space.step``'s extra work
(deferred adds and removes, post-step callbacks, the mass check of new bodies) has nothing
to do in the world, which never asks for any of it; :func:`step_space` goes through pymunk
whenever some of it is pending.
"""

from __future__ import annotations

import pymunk
from pymunk._chipmunk import lib  # type: ignore[import-not-found]  # cffi: no stub

_SPACE_STEP = lib.cpSpaceStep
_SET_VELOCITY = lib.cpBodySetVelocity
_GET_POSITION = lib.cpBodyGetPosition


def step_space(space: pymunk.Space, dt: float, substeps: int) -> None:
    """``space.step(dt)`` ``substeps`` times."""
    if (space._bodies_to_check or space._add_later or space._remove_later
            or space._post_step_callbacks or space.threaded):
        for _ in range(substeps):
            space.step(dt)
        return
    raw = space._space
    space._locked = True  # as Space.step: an add or remove meanwhile is deferred
    try:
        for _ in range(substeps):
            _SPACE_STEP(raw, dt)
        space._removed_shapes.clear()
    finally:
        space._locked = False


def set_velocity(body: pymunk.Body, vx: float, vy: float) -> None:
    """``body.velocity = (vx, vy)``."""
    _SET_VELOCITY(body._body, (vx, vy))


def positions(bodies: list[pymunk.Body]) -> tuple[list[float], list[float]]:
    """Every body's ``position`` as two lists (x, y), in the order given."""
    points = [_GET_POSITION(b._body) for b in bodies]
    return [p.x for p in points], [p.y for p in points]


def position(body: pymunk.Body) -> tuple[float, float]:
    """``body.position`` as a plain tuple."""
    p = _GET_POSITION(body._body)
    return p.x, p.y
