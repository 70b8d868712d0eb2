"""The compiled kernels (world/kernels.py, robot/compiled.py) against the numpy reference.

Every recorded experiment depends on same seed -> same results, so the kernels must agree
with world.sensing bit for bit, in the corners too: bodies touching walls, obstacles and
each other, sensor origins inside obstacles or outside the arena, rays parallel to the axes,
no obstacles, one robot, and more robots than DENSE_UP_TO (the culled path).
"""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from antnav.base.settings.world_config import BodyConfig
from antnav.world import sensing
from antnav.world.kernels import CompiledSensing, exact_exponent
from antnav.world.scenario import BUILTIN_SCENARIOS

# Legacy's body (light halving at 200 d.u., cosine lobe): LIGHT_MODELS below are the others,
# the default profile's 1,500 d.u. among them.
BODY = BodyConfig(light_half_distance=200.0, light_exponent=1.0)
R = BODY.radius
ROOT = Path(__file__).resolve().parents[1]
ARENAS = {
    "obstacles": sensing.Geometry(1000.0, 800.0, [(100, 100, 300, 200), (500, 400, 700, 700),
                                                  (290, 190, 420, 260)]),
    "empty": sensing.Geometry(1000.0, 800.0),
    "fig4": sensing.Geometry.from_scenario(BUILTIN_SCENARIOS["fig4"]),
}


def _tricky_poses(rng: np.random.Generator, geometry: sensing.Geometry, n: int,
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """n poses mixing uniform ones with bodies on walls, on obstacle edges, inside obstacles,
    outside the arena and touching (or overlapping) another robot, and headings that make
    rays parallel to the axes."""
    w, h = geometry.width, geometry.height
    x = rng.uniform(-10.0, w + 10.0, n)
    y = rng.uniform(-10.0, h + 10.0, n)
    for i in range(n):
        kind = rng.integers(0, 7)
        if kind == 1:  # rim on a wall
            x[i] = rng.choice([R, w - R])
        elif kind == 2:  # rim on a wall, the other axis
            y[i] = rng.choice([R, h - R])
        elif kind == 3 and len(geometry.obstacles):  # rim on an obstacle's edge
            x0, y0, x1, y1 = geometry.obstacles[rng.integers(len(geometry.obstacles))]
            x[i], y[i] = rng.choice([x0 - R, x1 + R]), rng.uniform(y0, y1)
        elif kind == 4 and len(geometry.obstacles):  # centre inside an obstacle
            x0, y0, x1, y1 = geometry.obstacles[rng.integers(len(geometry.obstacles))]
            x[i], y[i] = rng.uniform(x0, x1), rng.uniform(y0, y1)
        elif kind == 5 and i:  # touching, or just overlapping, the previous robot
            a = rng.uniform(0, 2 * np.pi)
            gap = rng.choice([0.0, 1.0, -0.5, 1.999])
            x[i] = x[i - 1] + (2 * R + gap) * np.cos(a)
            y[i] = y[i - 1] + (2 * R + gap) * np.sin(a)
    headings = rng.uniform(0.0, 360.0, n)
    axis = rng.random(n) < 0.4
    headings[axis] = rng.choice([0.0, 90.0, 180.0, 270.0, -90.0, 360.0], axis.sum())
    return x, y, headings


def _reference(geometry, x, y, h, targets, target_of, body=BODY):
    return sensing.readings(geometry, x, y, h, targets[target_of, 0], targets[target_of, 1],
                            body)


@pytest.mark.parametrize("blocked", [False, True], ids=["light-through", "light-blocked"])
@pytest.mark.parametrize("arena", sorted(ARENAS))
@pytest.mark.parametrize("n", [1, 2, 5, sensing.DENSE_UP_TO, sensing.DENSE_UP_TO + 1, 40])
def test_readings_are_the_reference_bit_for_bit(arena: str, n: int, blocked: bool) -> None:
    geometry = ARENAS[arena]
    body = replace(BODY, light_blocked=blocked)
    compiled = CompiledSensing(geometry, body)
    rng = np.random.default_rng(n * 1000 + len(arena))
    targets = np.array([[150.0, 650.0], [850.0, 150.0], [500.0, 400.0]])
    for _ in range(60):
        x, y, h = _tricky_poses(rng, geometry, n)
        target_of = rng.integers(0, len(targets), n)
        if rng.random() < 0.2:  # a target right at a sensor, or at the centre
            x[0], y[0] = targets[target_of[0]]
        # Before rounding too: a kernel off by one ulp rarely changes a rounded reading.
        distances, values = compiled.raw_readings(x, y, h, targets, target_of)
        np.testing.assert_array_equal(distances, sensing.ray_distances(geometry, x, y, h, body))
        t = targets[target_of]
        np.testing.assert_array_equal(values, sensing.light_values(x, y, h, t[:, 0], t[:, 1],
                                                                   body, geometry))
        ir, light = compiled.readings(x, y, h, targets, target_of)
        ir_ref, light_ref = _reference(geometry, x, y, h, targets, target_of, body)
        assert ir.dtype == ir_ref.dtype and light.dtype == light_ref.dtype
        np.testing.assert_array_equal(ir, ir_ref)
        np.testing.assert_array_equal(light, light_ref)


def test_the_corners_are_reached() -> None:
    """The pose generator really produces what the test above claims to cover."""
    geometry = ARENAS["obstacles"]
    rng = np.random.default_rng(7)
    x, y, h = _tricky_poses(rng, geometry, 400)
    ir, _ = CompiledSensing(geometry, BODY).readings(x, y, h, np.zeros((1, 2)),
                                                      np.zeros(400, np.int64))
    assert (ir == BODY.ir_max).any()  # a sensor touching or inside something
    assert ((ir > 0) & (ir < BODY.ir_max)).any()
    gaps = sensing.robot_gaps(x, y, R)
    assert (gaps <= 0).any() and ((gaps > 0) & (gaps < 2)).any()
    assert (sensing.obstacle_gaps(geometry, x, y, R) < -R).any()  # a centre inside a solid


@pytest.mark.parametrize("arena", sorted(ARENAS))
@pytest.mark.parametrize("n", [1, 2, 5, 30])
def test_event_geometry_is_the_reference(arena: str, n: int) -> None:
    geometry = ARENAS[arena]
    compiled = CompiledSensing(geometry, BODY)
    rng = np.random.default_rng(n)
    targets = np.array([[150.0, 650.0], [850.0, 150.0]])
    for _ in range(60):
        x, y, _h = _tricky_poses(rng, geometry, n)
        target_of = rng.integers(0, len(targets), n)
        x[-1], y[-1] = targets[target_of[-1]] + rng.choice([0.0, 49.999, 50.0, 30.0])
        gaps = sensing.obstacle_gaps(geometry, x, y, R)
        np.testing.assert_array_equal(compiled.obstacle_gaps(x, y), gaps)
        colliding, near, touching = compiled.events(x, y, targets, target_of, 2.0, 50.0, 2.0)
        np.testing.assert_array_equal(colliding, gaps < 2.0)
        t = targets[target_of]
        np.testing.assert_array_equal(near, np.hypot(x - t[:, 0], y - t[:, 1]) < 50.0)
        expected = np.argwhere(np.triu(sensing.robot_gaps(x, y, R) < 2.0, k=1))
        assert touching.shape == (len(expected), 2)
        np.testing.assert_array_equal(touching, expected)
        np.testing.assert_array_equal(compiled.touching_pairs(x, y, 2.0), expected)
        # The per-tick call is both at once.
        h = rng.uniform(0.0, 360.0, n)
        both = compiled.tick(x, y, h, targets, target_of, 2.0, 50.0, 2.0)
        apart = (*compiled.readings(x, y, h, targets, target_of), colliding, near, touching)
        for got, want in zip(both, apart, strict=True):
            np.testing.assert_array_equal(got, want)


def test_other_exponents_fall_back_to_the_reference() -> None:
    """pow(x, e) need not be numpy's for e other than 1 and 2: those bodies use numpy."""
    assert exact_exponent(1.0) and exact_exponent(2.0) and not exact_exponent(1.5)
    body = replace(BODY, ir_exponent=1.5, light_exponent=3.0)
    geometry = ARENAS["obstacles"]
    compiled = CompiledSensing(geometry, body)
    assert not compiled.exact
    rng = np.random.default_rng(3)
    x, y, h = _tricky_poses(rng, geometry, 6)
    targets, target_of = np.array([[500.0, 300.0]]), np.zeros(6, np.int64)
    for got, want in zip(compiled.readings(x, y, h, targets, target_of),
                         _reference(geometry, x, y, h, targets, target_of, body)):
        np.testing.assert_array_equal(got, want)


def test_numpy_powers_the_kernels_rely_on_are_exact() -> None:
    """The kernels write x ** 2.0 as x * x and x ** 1.0 as x, which numpy's fast paths are."""
    x = np.random.default_rng(0).uniform(0.0, 1.0, 100_000)
    assert np.array_equal(x ** 2.0, x * x) and np.array_equal(x ** 1.0, x)
    assert np.array_equal((x / 200.0) ** 2, (x / 200.0) * (x / 200.0))


def test_robot_processes_do_not_load_numba() -> None:
    """The compiled competition is for the in-process runner only: a robot process imports
    robot.rules but must stay small (<= 80 MB), so numba stays out of it."""
    code = ("import sys, antnav.robot.node, antnav.robot.brain, antnav.robot.rules, "
            "antnav.robot.persistence; "
            "print('numba' in sys.modules)")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=env, cwd=ROOT, timeout=60, check=True)
    assert done.stdout.strip() == "False"


_SHORT_RUN = ("from antnav.swarm import Swarm; "
              "s = Swarm('fig4', 3, 1, True, ticks=200); s.run(); "
              "print(sorted(s.world.totals().items()))")


def _short_run(extra_env: dict[str, str]) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(ROOT), **extra_env}
    return subprocess.Popen([sys.executable, "-c", _SHORT_RUN], env=env, cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_processes_compiling_into_one_empty_cache_at_once_agree(tmp_path: Path) -> None:
    """Two world processes starting together with an empty cache both compile and write it
    (numba writes through temporary files and renames); a third then loads it."""
    env = {"NUMBA_CACHE_DIR": str(tmp_path)}
    runs = [_short_run(env) for _ in range(2)]
    outs = [p.communicate(timeout=180) for p in runs]
    assert [p.returncode for p in runs] == [0, 0], [err for _, err in outs]
    assert list(tmp_path.rglob("*.nbi")), "nothing was cached"
    third = _short_run(env)
    out, err = third.communicate(timeout=180)
    assert third.returncode == 0, err
    assert outs[0][0] == outs[1][0] == out


def test_no_writable_cache_still_runs(tmp_path: Path) -> None:
    """With no usable cache directory numba refuses cache=True; the kernels then compile
    without one (and say so once) instead of failing the import."""
    env = {"NUMBA_CACHE_LOCATOR_CLASSES": "_UserProvidedCacheLocator",
           "NUMBA_CACHE_DIR": str(tmp_path / "file" / "dir")}
    (tmp_path / "file").write_text("a file where the cache directory would go")
    run = _short_run(env)
    out, err = run.communicate(timeout=180)
    assert run.returncode == 0, err
    assert "no writable numba cache" in err and "('collisions'" in out


# Readings of the text: the light model's fall-off and angular width are options
# (BodyConfig.light_half_distance, light_exponent); each value must reach the readings
# exactly, compiled (exponents 1 and 2) or through the reference (any other).
LIGHT_MODELS = [(1500.0, 1.0), (200.0, 2.0), (1500.0, 2.0), (200.0, 4.0), (1500.0, 3.0),
                (700.0, 0.5)]


@pytest.mark.parametrize("half, exponent", LIGHT_MODELS)
def test_light_options_reach_the_readings_as_the_reference_computes_them(half, exponent):
    body = replace(BODY, light_half_distance=half, light_exponent=exponent)
    geometry = ARENAS["obstacles"]
    compiled = CompiledSensing(geometry, body)
    assert compiled.exact == exact_exponent(exponent)
    rng = np.random.default_rng(int(half + 10 * exponent))
    targets = np.array([[150.0, 650.0], [850.0, 150.0]])
    x, y, h = _tricky_poses(rng, geometry, 7)
    target_of = rng.integers(0, len(targets), 7)
    ir_ref, light_ref = _reference(geometry, x, y, h, targets, target_of, body)
    ir, light = compiled.readings(x, y, h, targets, target_of)
    np.testing.assert_array_equal(light, light_ref)
    np.testing.assert_array_equal(ir, ir_ref)
    ir, light, *_ = compiled.tick(x, y, h, targets, target_of, 2.0, 50.0, 2.0)
    np.testing.assert_array_equal(light, light_ref)
    np.testing.assert_array_equal(ir, ir_ref)
    # ... and they are not BODY's model's readings: the value did reach them.
    default = _reference(geometry, x, y, h, targets, target_of)[1]
    assert not np.array_equal(light, default)


def test_a_world_reads_light_with_its_bodys_model() -> None:
    from antnav.base.settings.world_config import WorldConfig
    from antnav.world.scenario import Pose
    from antnav.world.sim import World

    scenario = BUILTIN_SCENARIOS["fig6b"]
    target = scenario.targets[0]
    pose = Pose(target.x - 300.0, target.y, 0.0)  # facing target 0, 300 d.u. away
    seen = {}
    for half, exponent in [(200.0, 1.0), (1500.0, 1.0), (200.0, 4.0)]:
        body = replace(BODY, light_half_distance=half, light_exponent=exponent)
        world = World(scenario, WorldConfig(body=body))
        world.add_robot(0, pose)
        seen[half, exponent] = world.senses()[0].light
        want = sensing.light([pose.x], [pose.y], [pose.heading], [target.x], [target.y], body)
        assert seen[half, exponent] == want[0].tolist()
    # Slower fall-off brightens every lit sensor; a narrower lobe darkens the side ones.
    assert seen[1500.0, 1.0][2] > seen[200.0, 1.0][2]
    assert seen[200.0, 4.0][1] < seen[200.0, 1.0][1]


def test_a_world_starts_without_scipy_and_numba_still_finds_blas_later():
    """World() loads its kernels without numba's BLAS probe (0.2 s of every start: it
    imports scipy.linalg); scipy and numba's linear algebra still work afterwards."""
    code = (
        "import sys, numpy as np, numba\n"
        "from antnav.world.sim import World\n"
        "from antnav.world.scenario import BUILTIN_SCENARIOS\n"
        "World(BUILTIN_SCENARIOS['fig4'], seed=1)\n"
        "print('scipy.linalg' in sys.modules)\n"
        "import scipy.linalg\n"
        "a = np.eye(3)\n"
        "print(numba.njit(lambda m: np.dot(m, m))(a).trace())\n")
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["False", "3.0"]
