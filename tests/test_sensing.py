"""Sensor model: worked examples by hand, invariances, and a cross-check against pymunk."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pymunk
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from antnav.base.settings.world_config import BodyConfig
from antnav.world.scenario import BUILTIN_SCENARIOS, Rect, Scenario, Target, free_start_poses
from antnav.world.sensing import (
    Geometry,
    light,
    lines_blocked,
    obstacle_distances,
    obstacle_gaps,
    proximity,
    proximity_reading,
    ray_distances,
    rect_distances,
    robot_gaps,
    sensor_rays,
    wall_distances,
)

# Legacy's light model, light halving at 200 d.u. (the hand-computed readings below use it).
BODY = BodyConfig(light_half_distance=200.0, light_exponent=1.0)
R = BODY.radius
C10, S10 = math.cos(math.radians(10)), math.sin(math.radians(10))
C45 = math.cos(math.radians(45))
EMPTY = Geometry(1000.0, 1000.0)


def ir(d: float) -> int:
    """The proximity curve written out: 1023 * (1 - d / 100) ** 2."""
    return round(1023 * (1 - d / 100) ** 2) if d < 100 else 0


# --- proximity: worked examples --------------------------------------------------------


def test_sensor_positions_on_rim() -> None:
    ox, oy, ux, uy = sensor_rays([500.0], [500.0], [0.0], BODY)
    assert np.allclose(np.hypot(ox - 500, oy - 500), R)
    assert np.allclose(np.hypot(ux, uy), 1.0)
    assert (ox[0, 0], oy[0, 0]) == pytest.approx((500.0, 535.0))  # sensor 0 on the left
    assert (ux[0, 5], uy[0, 5]) == pytest.approx((0.0, -1.0))  # sensor 5 looks right


def test_facing_a_wall() -> None:
    # Robot 50 d.u. (rim to wall) from the wall x = 1000, facing it.
    x = 1000 - R - 50
    d_front = (1000 - (x + R * C10)) / C10  # sensors 2, 3: mount and look at +-10 degrees
    d_diag = (1000 - (x + R * C45)) / C45  # sensors 1, 4: +-45 degrees
    assert d_front == pytest.approx(51.3113, abs=1e-4)
    assert d_diag == pytest.approx(85.2082, abs=1e-4)
    expected = [0, ir(d_diag), ir(d_front), ir(d_front), ir(d_diag), 0, 0, 0]
    assert expected == [0, 22, 243, 243, 22, 0, 0, 0]
    reading = proximity(EMPTY, [x], [500.0], [0.0], BODY)
    assert reading.dtype.kind == "i" and reading.shape == (1, 8)
    assert reading[0].tolist() == expected
    dist = ray_distances(EMPTY, [x], [500.0], [0.0], BODY)[0]
    assert dist[2] == pytest.approx(d_front) and dist[1] == pytest.approx(d_diag)
    assert np.isinf(dist[[0, 5, 6, 7]]).all()
    # The same situation turned by 90 degrees: facing the wall y = 1000.
    turned = proximity(EMPTY, [500.0], [x], [90.0], BODY)
    assert turned[0].tolist() == expected


def test_backing_onto_a_wall_uses_rear_sensors() -> None:
    x = R + 20  # rim 20 d.u. from the wall x = 0, facing away from it
    reading = proximity(EMPTY, [x], [500.0], [0.0], BODY)[0]
    # Rear sensors sit at +-160 degrees on the rim and look straight back.
    d = x + R * math.cos(math.radians(160))
    assert reading[6] == reading[7] == ir(d) > 0
    assert reading[:6].tolist() == [0] * 6


def test_obstacle_seen_by_right_sensor() -> None:
    # Sensor 5 sits at (500, 465) looking at -y; the box's top face is at y = 420.
    g = Geometry(1000.0, 1000.0, [(450.0, 380.0, 550.0, 420.0)])
    reading = proximity(g, [500.0], [500.0], [0.0], BODY)[0]
    assert reading.tolist() == [0, 0, 0, 0, 0, ir(45.0), 0, 0]
    assert ir(45.0) == 309


def test_robot_seen_by_right_sensor() -> None:
    # Another robot whose disc top is at y = 420, straight to the right of robot 0.
    xs, ys, hs = [500.0, 500.0], [500.0, 420.0 - R], [0.0, 0.0]
    reading = proximity(EMPTY, xs, ys, hs, BODY)
    assert reading[0].tolist() == [0, 0, 0, 0, 0, 309, 0, 0]
    # And robot 1 sees robot 0 with its left sensor; nobody sees itself.
    assert reading[1].tolist() == [309, 0, 0, 0, 0, 0, 0, 0]
    alone = proximity(EMPTY, xs[:1], ys[:1], hs[:1], BODY)
    assert alone[0].tolist() == [0] * 8


def test_touching_and_inside_read_max() -> None:
    # The robot overlaps the box's left face (x = 535) by 10 d.u., so the origins of
    # sensors 2 and 3 (x = 510 + R cos 10 = 544.5) lie inside the box.
    g = Geometry(1000.0, 1000.0, [(500.0 + R, 400.0, 700.0, 600.0)])
    inside = proximity(g, [510.0], [500.0], [0.0], BODY)[0]
    assert inside[2] == inside[3] == BODY.ir_max
    # Overlapping a wall: sensor 0 starts beyond y = 1000.
    over = proximity(EMPTY, [500.0], [1000.0 - R + 5], [0.0], BODY)[0]
    assert over[0] == BODY.ir_max
    # Inside another robot's disc.
    pair = proximity(EMPTY, [500.0, 500.0 + 2 * R - 10], [500.0, 500.0], [0.0, 0.0], BODY)
    assert pair[0, 2] == pair[0, 3] == BODY.ir_max
    assert proximity_reading([0.0, 50.0, 100.0, np.inf], BODY).tolist() == [1023, 256, 0, 0]


def test_cull_matches_dense() -> None:
    rng = np.random.default_rng(3)
    g = Geometry.from_scenario(BUILTIN_SCENARIOS["fig4"])
    for n in (1, 2, 30, 120):
        xs, ys = rng.uniform(0, 1000, n), rng.uniform(0, 1000, n)
        hs = rng.uniform(-720, 720, n)
        a = ray_distances(g, xs, ys, hs, BODY, neighbour_cull=True)
        b = ray_distances(g, xs, ys, hs, BODY, neighbour_cull=False)
        np.testing.assert_array_equal(a, b)


# --- light: worked examples ------------------------------------------------------------


def test_light_target_ahead() -> None:
    reading = light([500.0], [500.0], [0.0], [800.0], [500.0], BODY)[0]
    assert reading.dtype.kind == "i"
    # Sensor 2 by hand: at (500 + R cos 10, 500 + R sin 10), looking at +10 degrees.
    vx, vy = 800 - (500 + R * C10), -R * S10
    d = math.hypot(vx, vy)
    cos_phi = (vx * C10 + vy * S10) / d
    assert reading[2] == round(500 * cos_phi / (1 + (d / 200) ** 2)) == 177
    assert reading[2] == reading[3] == reading.max()
    assert reading[0] == reading[5] == reading[6] == reading[7] == 0
    assert reading[1] == reading[4] < reading[2]


def test_light_target_left_and_behind() -> None:
    left = light([500.0], [500.0], [0.0], [500.0], [800.0], BODY)[0]
    assert left.argmax() == 0 and left[5] == 0
    # Sensor 0 looks straight at it: d = 300 - R.
    assert left[0] == round(500 / (1 + ((300 - R) / 200) ** 2))
    behind = light([500.0], [500.0], [0.0], [200.0], [500.0], BODY)[0]
    assert behind[6] == behind[7] == behind.max() > 0 and behind[2] == behind[3] == 0


def test_light_each_robot_sees_its_own_target() -> None:
    r = light([500.0, 500.0], [500.0, 500.0], [0.0, 0.0], [800.0, 200.0], [500.0, 500.0], BODY)
    assert r[0].argmax() in (2, 3) and r[1].argmax() in (6, 7)


def test_light_blocked_by_an_obstacle_only_when_the_reading_says_so() -> None:
    # A wall from y 450 to 550 between the robot (x 300) and its target (x 700).
    wall = Geometry(1000.0, 1000.0, [(480.0, 450.0, 520.0, 550.0)])
    blocked = replace(BODY, light_blocked=True)
    through = light([300.0], [500.0], [0.0], [700.0], [500.0], BODY, wall)[0]
    shadow = light([300.0], [500.0], [0.0], [700.0], [500.0], blocked, wall)[0]
    assert through[2] == through[3] > 0  # the default: the light passes the wall
    assert shadow.max() == 0  # every sensor's line to the target crosses it
    # Beside the wall the same body sees exactly what the unblocked one does.
    aside = ([300.0], [800.0], [0.0], [700.0], [800.0])
    assert (light(*aside, blocked, wall) == light(*aside, BODY, wall)).all()
    # Lines that pass just above the wall's top edge (the lowest sensor sits at y 555) are
    # not blocked; a target straight behind its corner is, for the front sensors.
    above = ([300.0], [590.0], [0.0], [700.0], [590.0])
    assert (light(*above, blocked, wall) == light(*above, BODY, wall)).all()
    corner = light([300.0], [400.0], [0.0], [700.0], [600.0], blocked, wall)[0]
    assert corner[2] == corner[3] == 0 < light([300.0], [400.0], [0.0], [700.0], [600.0],
                                               BODY, wall)[0][2]
    # Without a geometry there is nothing to shadow (the reading needs the arena).
    assert (light([300.0], [500.0], [0.0], [700.0], [500.0], blocked)[0] == through).all()


def test_light_bounds_and_target_on_sensor() -> None:
    # A target exactly at sensor 2's position: full intensity there.
    ox, oy, _, _ = sensor_rays([500.0], [500.0], [0.0], BODY)
    r = light([500.0], [500.0], [0.0], [ox[0, 2]], [oy[0, 2]], BODY)[0]
    assert r[2] == BODY.light_max and (r >= 0).all() and (r <= BODY.light_max).all()
    with pytest.raises(ValueError):
        light([1.0, 2.0], [1.0, 2.0], [0.0, 0.0], [1.0], [1.0], BODY)


@settings(max_examples=100, deadline=None)
@given(
    st.floats(-2000, 2000), st.floats(-2000, 2000), st.floats(-360, 360),
    st.floats(-500, 500), st.floats(-500, 500), st.floats(-180, 180),
)
def test_light_invariant_under_rigid_motion(dx, dy, rot, tx, ty, h) -> None:
    """Turning and shifting robot and target together leaves the readings unchanged."""
    base = light([0.0], [0.0], [h], [tx], [ty], BODY)
    c, s = math.cos(math.radians(rot)), math.sin(math.radians(rot))
    moved = light([dx], [dy], [h + rot], [dx + c * tx - s * ty], [dy + s * tx + c * ty], BODY)
    # Rounding can flip by one at a .5 boundary.
    assert np.abs(base - moved).max() <= 1


@settings(max_examples=100, deadline=None)
@given(st.floats(-360, 360), st.floats(80, 170), st.floats(-180, 180), st.floats(-180, 180))
def test_robot_proximity_invariant_under_rotation(rot, sep, h0, h1) -> None:
    """Two robots in the middle of a huge arena: only the robot-robot geometry matters."""
    big = Geometry(1e5, 1e5)
    cx = cy = 5e4
    pts = np.array([[0.0, 0.0], [sep, 0.0]])
    c, s = math.cos(math.radians(rot)), math.sin(math.radians(rot))
    turned = pts @ np.array([[c, s], [-s, c]])
    a = ray_distances(big, cx + pts[:, 0], cy + pts[:, 1], [h0, h1], BODY)
    b = ray_distances(big, cx + turned[:, 0], cy + turned[:, 1], [h0 + rot, h1 + rot], BODY)
    finite = np.isfinite(a) & np.isfinite(b)
    np.testing.assert_allclose(a[finite], b[finite], rtol=1e-7, atol=1e-7)
    # Hit/miss may differ only for a ray ending on the disc (rounding at the range limit).
    assert np.abs(proximity_reading(a, BODY) - proximity_reading(b, BODY)).max() <= 1


# --- gaps -------------------------------------------------------------------------------


def test_obstacle_gaps() -> None:
    g = Geometry(1000.0, 800.0, [(400.0, 300.0, 600.0, 500.0)])
    xs = [100.0, 500.0, 300.0, 700.0, 500.0, 20.0, 650.0, 500.0]
    ys = [400.0, 400.0, 400.0, 600.0, 770.0, 400.0, 550.0, 310.0]
    gaps = obstacle_gaps(g, xs, ys, R)
    expected = [
        100 - R,  # nearest is the wall x = 0
        -100 - R,  # centre of the obstacle: 100 deep
        100 - R,  # 100 left of the obstacle (and 300 from the wall)
        math.hypot(100, 100) - R,  # diagonal from the corner (600, 500)
        30 - R,  # the wall y = 800
        20 - R,  # overlapping the wall x = 0
        math.hypot(50, 50) - R,  # corner (600, 500) again
        -10 - R,  # just inside the bottom face
    ]
    np.testing.assert_allclose(gaps, expected)


def test_distances_to_walls_and_obstacles_are_signed_and_per_point() -> None:
    g = Geometry(1000.0, 800.0, [(400.0, 300.0, 600.0, 500.0), (700.0, 0.0, 800.0, 100.0)])
    xs, ys = [100.0, 500.0, 650.0, 1010.0], [400.0, 310.0, 550.0, 50.0]
    np.testing.assert_allclose(wall_distances(1000.0, 800.0, xs, ys), [100, 310, 250, -10])
    each = rect_distances(g.obstacles, xs, ys)
    assert each.shape == (4, 2)
    np.testing.assert_allclose(each[:, 0], [300, -10, math.hypot(50, 50),
                                            math.hypot(410, 250)])
    # The nearest of the two, and inf in an arena without any.
    np.testing.assert_allclose(obstacle_distances(g, xs, ys),
                               [300, -10, math.hypot(50, 50), 210])
    assert np.isinf(obstacle_distances(EMPTY, xs, ys)).all()


def test_a_line_to_the_target_is_blocked_only_through_an_obstacle() -> None:
    g = Geometry(1000.0, 600.0, [(475.0, 250.0, 525.0, 350.0)])
    # Through the obstacle; beside it; ending short of it; vertical, through it; vertical,
    # beside it.
    xs, ys = [360.0, 360.0, 360.0, 500.0, 450.0], [300.0, 400.0, 300.0, 100.0, 100.0]
    txs, tys = [640.0, 640.0, 470.0, 500.0, 450.0], [300.0, 400.0, 300.0, 500.0, 500.0]
    assert lines_blocked(g, xs, ys, txs, tys).tolist() == [True, False, False, True, False]
    assert not lines_blocked(EMPTY, xs, ys, txs, tys).any()


def test_robot_gaps() -> None:
    g = robot_gaps([0.0, 100.0, 0.0], [0.0, 0.0, 50.0], R)
    assert np.isinf(np.diag(g)).all()
    assert g[0, 1] == g[1, 0] == pytest.approx(100 - 2 * R)
    assert g[0, 2] == pytest.approx(50 - 2 * R) and g[0, 2] < 0  # overlapping
    assert g[1, 2] == pytest.approx(math.hypot(100, 50) - 2 * R)


# --- cross-check against pymunk ray casts ------------------------------------------------


def pymunk_distances(scenario: Scenario, xs: np.ndarray, ys: np.ndarray, hs: np.ndarray,
                     body: BodyConfig) -> np.ndarray:
    """Same rays cast with pymunk: static segment walls, box polys, circle robots."""
    space = pymunk.Space()
    sb = space.static_body
    w, h = scenario.width, scenario.height
    corners = [(0, 0), (w, 0), (w, h), (0, h)]
    for a, b in zip(corners, corners[1:] + corners[:1]):
        space.add(pymunk.Segment(sb, a, b, 0.0))
    for o in scenario.obstacles:
        space.add(pymunk.Poly(sb, [(o.x0, o.y0), (o.x1, o.y0), (o.x1, o.y1), (o.x0, o.y1)]))
    for i, (x, y) in enumerate(zip(xs, ys)):
        circle = pymunk.Circle(sb, body.radius, offset=(float(x), float(y)))
        circle.filter = pymunk.ShapeFilter(group=i + 1)  # a query in group i+1 skips it
        space.add(circle)
    ox, oy, ux, uy = sensor_rays(xs, ys, hs, body)
    out = np.full(ox.shape, np.inf)
    for i in range(ox.shape[0]):
        own = pymunk.ShapeFilter(group=i + 1)
        for k in range(ox.shape[1]):
            start = (float(ox[i, k]), float(oy[i, k]))
            end = (start[0] + body.ir_range * ux[i, k], start[1] + body.ir_range * uy[i, k])
            hit = space.segment_query_first(start, end, 0.0, own)
            if hit is not None:
                out[i, k] = hit.alpha * body.ir_range
    return out


CROWDED = Scenario(
    name="crowded",
    width=500.0,
    height=400.0,
    obstacles=(Rect(150.0, 120.0, 230.0, 200.0), Rect(320.0, 250.0, 420.0, 290.0),
               Rect(0.0, 330.0, 60.0, 400.0)),
    targets=(Target(400.0, 100.0),),
    starts=(),
    robots=10,
    ticks=1,
)


@pytest.mark.parametrize("scenario", [CROWDED, replace(BUILTIN_SCENARIOS["fig4"], starts=())],
                         ids=["crowded", "fig4"])
def test_matches_pymunk_ray_casts(scenario: Scenario) -> None:
    g = Geometry.from_scenario(scenario)
    robot_hits = misses = 0
    for seed in range(20):  # 20 layouts x 10 robots = 200 poses, 1600 rays per scenario
        # Clearance 1 keeps every sensor origin strictly outside every shape, where a
        # segment query's answer is unambiguous.
        poses = free_start_poses(scenario, 10, R, seed, clearance=1.0, capture_radius=0.0)
        xs = np.array([p.x for p in poses])
        ys = np.array([p.y for p in poses])
        hs = np.array([p.heading for p in poses])
        ours = ray_distances(g, xs, ys, hs, BODY)
        theirs = pymunk_distances(scenario, xs, ys, hs, BODY)
        both = np.isfinite(ours) & np.isfinite(theirs)
        np.testing.assert_allclose(ours[both], theirs[both], rtol=1e-6, atol=1e-9)
        # Hit/miss agree except for rays ending within 1e-6 of a surface.
        differ = np.isfinite(ours) != np.isfinite(theirs)
        near_limit = np.abs(np.where(np.isfinite(ours), ours, theirs) - BODY.ir_range) < 1e-6
        assert not (differ & ~near_limit).any()
        assert np.abs(proximity_reading(ours, BODY) - proximity_reading(theirs, BODY)).max() <= 1
        np.testing.assert_array_equal(ours, ray_distances(g, xs, ys, hs, BODY,
                                                          neighbour_cull=False))
        # Each robot alone sees only walls and obstacles; a shorter ray saw a robot.
        alone = np.vstack([ray_distances(g, xs[i:i + 1], ys[i:i + 1], hs[i:i + 1], BODY)
                           for i in range(len(xs))])
        robot_hits += int((ours < alone).sum())
        misses += int((~np.isfinite(ours)).sum())
    # The layouts exercise robots, walls/obstacles and misses alike.
    assert robot_hits > 20 and misses > 100
