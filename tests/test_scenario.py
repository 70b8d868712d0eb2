"""Scenarios: the built-ins match the paper's text, files round-trip, bad files say why."""

from __future__ import annotations

import itertools
import json
import math
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest

from antnav.base.settings.world_config import BodyConfig, WorldConfig
from antnav.world.scenario import (
    BUILTIN_SCENARIOS,
    START_CLEARANCE,
    Pose,
    Rect,
    Scenario,
    ScenarioError,
    Target,
    free_start_poses,
    load_scenario,
    rect_distance,
    scenario_from_dict,
    scenario_to_toml,
    validate_scenario,
    wall_distance,
)

R = BodyConfig().radius
CAPTURE = WorldConfig().capture_radius
NAMES = sorted(BUILTIN_SCENARIOS)
ROOT = Path(__file__).resolve().parents[1]


def segment_hits_rect(ax: float, ay: float, bx: float, by: float, r: Rect) -> bool:
    """Liang-Barsky clip of segment a-b against the rectangle's interior."""
    t0, t1 = 0.0, 1.0
    dx, dy = bx - ax, by - ay
    for p, q in ((-dx, ax - r.x0), (dx, r.x1 - ax), (-dy, ay - r.y0), (dy, r.y1 - ay)):
        if p == 0:
            if q <= 0:
                return False
            continue
        t = q / p
        if p < 0:
            t0 = max(t0, t)
        else:
            t1 = min(t1, t)
    return t0 < t1


def legs(s: Scenario) -> list[tuple[Target, Target]]:
    return list(zip(s.targets, s.targets[1:] + s.targets[:1]))


# --- built-ins ------------------------------------------------------------------------


def test_builtin_names() -> None:
    assert NAMES == ["fig4", "fig6a", "fig6a-small-obstacle", "fig6a-wide", "fig6b"]
    for name, s in BUILTIN_SCENARIOS.items():
        assert s.name == name
        assert load_scenario(name) is s


@pytest.mark.parametrize("name", NAMES)
def test_builtin_validates_and_is_roomy(name: str) -> None:
    s = BUILTIN_SCENARIOS[name]
    validate_scenario(s)
    assert len(s.starts) >= 8
    assert len(s.starts) >= s.robots
    for p in s.starts:
        assert wall_distance(s, p.x, p.y) - R >= START_CLEARANCE
        for o in s.obstacles:
            assert rect_distance(o, p.x, p.y) - R >= START_CLEARANCE
        for t in s.targets:
            # The whole disc is outside the capture circle, with clearance to spare.
            assert math.hypot(p.x - t.x, p.y - t.y) >= CAPTURE + R + START_CLEARANCE
    for p, q in itertools.combinations(s.starts, 2):
        assert math.hypot(p.x - q.x, p.y - q.y) - 2 * R >= START_CLEARANCE
    for t in s.targets:
        assert wall_distance(s, t.x, t.y) >= 50
        for o in s.obstacles:
            # A robot centre can sit on the target.
            assert rect_distance(o, t.x, t.y) >= R


def test_fig4_matches_paper() -> None:
    s = BUILTIN_SCENARIOS["fig4"]
    assert (s.robots, s.ticks) == (4, 150_000)
    assert len(s.obstacles) == 3 and len(s.targets) == 6
    cx, cy = s.width / 2, s.height / 2
    for o in s.obstacles:  # "central" obstacles: inside the middle half of the arena
        assert s.width / 4 <= o.x0 < o.x1 <= 3 * s.width / 4
        assert s.height / 5 <= o.y0 < o.y1 <= 4 * s.height / 5
    assert any(o.x0 <= cx <= o.x1 and o.y0 <= cy <= o.y1 for o in s.obstacles)
    # The targets ring the cluster: legs short enough for the paper's capture rate.
    lengths = [math.dist((a.x, a.y), (b.x, b.y)) for a, b in legs(s)]
    assert 400 <= sum(lengths) / len(lengths) <= 550
    assert all(rect_distance(o, t.x, t.y) >= 100 for o in s.obstacles for t in s.targets)


def test_fig6a_matches_paper() -> None:
    s = BUILTIN_SCENARIOS["fig6a"]
    assert (s.robots, s.ticks) == (5, 40_000)
    assert len(s.obstacles) == 1 and len(s.targets) == 2
    (o,), (a, b) = s.obstacles, s.targets
    assert segment_hits_rect(a.x, a.y, b.x, b.y, o)
    # Blocked for a robot too: the straight corridor of the robot's width crosses it.
    for off in (-R, R):
        assert segment_hits_rect(a.x, a.y + off, b.x, b.y + off, o)


def test_fig6a_small_obstacle_is_fig6a_with_a_smaller_obstacle_and_the_stages_arena() -> None:
    s, big = BUILTIN_SCENARIOS["fig6a-small-obstacle"], BUILTIN_SCENARIOS["fig6a"]
    assert (s.width, s.height, s.robots, s.ticks, s.starts) == \
        (big.width, big.height, big.robots, big.ticks, big.starts)
    (o,), (a, b) = s.obstacles, s.targets
    assert segment_hits_rect(a.x, a.y, b.x, b.y, o)
    # Each capture circle (radius 50) 100 d.u. from the obstacle, fig6a's 65.
    assert [rect_distance(o, t.x, t.y) - 50 for t in s.targets] == [100.0, 100.0]
    # The arena the declared stage ran, as docs/research/fig6a-learnable.md records it: the
    # built-in must stay that arena, or the stage's figures are not its.
    assert (s.width, s.height) == (1000.0, 600.0)
    assert s.obstacles == (Rect(490.0, 280.0, 510.0, 320.0),)
    assert s.targets == (Target(340.0, 300.0), Target(660.0, 300.0))
    assert [(p.x, p.y, p.heading) for p in s.starts] == [
        (100, 300, 0), (900, 300, 180), (500, 100, 90), (500, 500, 270), (100, 100, 45),
        (900, 500, 225), (100, 500, 315), (900, 100, 135), (250, 500, 0), (750, 100, 180),
        (250, 100, 90), (750, 500, 270)]


def test_fig6b_matches_paper() -> None:
    s = BUILTIN_SCENARIOS["fig6b"]
    assert (s.robots, s.ticks) == (3, 50_000)
    assert s.obstacles == () and len(s.targets) == 4
    sides = [math.hypot(b.x - a.x, b.y - a.y) for a, b in legs(s)]
    assert sides == [200.0] * 4
    assert sum(sides) == 800.0
    # A square (both diagonals 200 * sqrt 2), centred in the arena.
    t = s.targets
    assert math.isclose(math.dist((t[0].x, t[0].y), (t[2].x, t[2].y)), 200 * math.sqrt(2))
    assert math.isclose(math.dist((t[1].x, t[1].y), (t[3].x, t[3].y)), 200 * math.sqrt(2))
    assert sum(p.x for p in t) / 4 == s.width / 2 and sum(p.y for p in t) / 4 == s.height / 2


# --- round trips ----------------------------------------------------------------------


@pytest.mark.parametrize("name", NAMES)
def test_toml_round_trip(name: str, tmp_path: Path) -> None:
    s = BUILTIN_SCENARIOS[name]
    path = tmp_path / f"{name}.toml"
    path.write_text(scenario_to_toml(s), encoding="utf-8")
    assert load_scenario(str(path)) == s


@pytest.mark.parametrize("name", NAMES)
def test_json_round_trip(name: str, tmp_path: Path) -> None:
    s = BUILTIN_SCENARIOS[name]
    path = tmp_path / f"{name}.json"
    path.write_text(json.dumps(s.to_dict()), encoding="utf-8")
    assert load_scenario(path) == s


def test_toml_round_trip_awkward_values(tmp_path: Path) -> None:
    s = replace(
        BUILTIN_SCENARIOS["fig6b"],
        name='my "odd" \\ scenario',
        description="line one\nline two\ttab \x01 é",
        width=600.1,
        targets=(Target(0.1 + 0.2, 1e-7), Target(599.0, 123.456789012345)),
    )
    path = tmp_path / "odd.toml"
    path.write_text(scenario_to_toml(s), encoding="utf-8")
    assert load_scenario(path) == s


def test_minimal_file_gets_defaults(tmp_path: Path) -> None:
    path = tmp_path / "mini.toml"
    path.write_text('name = "mini"\nwidth = 500\nheight = 400\n[[targets]]\nx = 100\ny = 100\n')
    s = load_scenario(path)
    assert s.width == 500.0 and isinstance(s.width, float)
    assert s.obstacles == () and s.starts == () and s.targets == (Target(100.0, 100.0),)
    assert s.robots >= 1 and s.ticks >= 1 and s.description == ""


# --- bad files ------------------------------------------------------------------------

GOOD = """\
name = "t"
width = 1000
height = 800
robots = 2
ticks = 100
description = "test"

[[obstacles]]
x0 = 400
y0 = 300
x1 = 600
y1 = 500

[[targets]]
x = 200
y = 400

[[targets]]
x = 800
y = 400

[[starts]]
x = 100
y = 100
heading = 0

[[starts]]
x = 900
y = 700
heading = 90
"""


def edit(text: str, old: str, new: str) -> str:
    assert old in text
    return text.replace(old, new, 1)


BAD_TOML = {
    "parse error": (edit(GOOD, 'name = "t"', "name = t t"), "parse error"),
    "missing key": (edit(GOOD, "width = 1000\n", ""), "missing key 'width'"),
    "extra key": (GOOD.replace("ticks = 100", "ticks = 100\ncolour = 3"), "unknown key 'colour'"),
    "extra table key": (
        edit(GOOD, "x = 200\ny = 400", "x = 200\ny = 400\nz = 1"),
        "targets[0]: unknown key 'z'",
    ),
    "missing table key": (edit(GOOD, "x0 = 400\n", ""), "obstacles[0]: missing key 'x0'"),
    "wrong type number": (edit(GOOD, "width = 1000", 'width = "wide"'), "width: expected a number"),
    "wrong type bool": (edit(GOOD, "height = 800", "height = true"), "height: expected a number"),
    "wrong type int": (edit(GOOD, "robots = 2", "robots = 2.5"), "robots: expected an integer"),
    "wrong type string": (edit(GOOD, 'description = "test"', "description = 3"), "description"),
    "wrong type table": (
        edit(GOOD, "[[obstacles]]\nx0 = 400\ny0 = 300\nx1 = 600\ny1 = 500\n", "").replace(
            "ticks = 100", "ticks = 100\nobstacles = 3"
        ),
        "obstacles: expected an array of tables, got int",
    ),
    "non-finite": (edit(GOOD, "x = 200", "x = nan"), "targets[0]: x=nan is not a finite"),
    "infinite": (edit(GOOD, "width = 1000", "width = inf"), "width=inf is not a finite"),
    "non-positive size": (edit(GOOD, "height = 800", "height = 0"), "height=0 must be positive"),
    "negative size": (edit(GOOD, "width = 1000", "width = -10"), "width=-10 must be positive"),
    "empty name": (edit(GOOD, 'name = "t"', 'name = ""'), "name: must not be empty"),
    "zero robots": (edit(GOOD, "robots = 2", "robots = 0"), "robots=0 must be at least 1"),
    "obstacle outside": (
        edit(GOOD, "x1 = 600", "x1 = 1200"),
        "obstacles[0]: x0=400..x1=1200 outside the arena [0, 1000]",
    ),
    "obstacle degenerate": (edit(GOOD, "y1 = 500", "y1 = 300"), "obstacles[0]: degenerate"),
    "no targets": (
        GOOD.replace("[[targets]]\nx = 200\ny = 400\n\n", "")
        .replace("[[targets]]\nx = 800\ny = 400\n\n", "")
        .replace("ticks = 100", "ticks = 100\ntargets = []"),
        "at least 1 target",
    ),
    "targets missing": (
        GOOD.replace("[[targets]]\nx = 200\ny = 400\n\n", "").replace(
            "[[targets]]\nx = 800\ny = 400\n\n", ""
        ),
        "missing key 'targets'",
    ),
    "target outside": (
        edit(GOOD, "x = 800", "x = -5"),
        "targets[1]: x=-5 outside the arena [0, 1000]",
    ),
    "target in obstacle": (
        edit(GOOD, "x = 200", "x = 500"),
        "targets[0]: (500, 400) is inside obstacles[0]",
    ),
    "start overlaps wall": (edit(GOOD, "x = 100\ny = 100", "x = 20\ny = 100"), "starts[0]"),
    "start overlaps obstacle": (
        edit(GOOD, "x = 900\ny = 700", "x = 380\ny = 400"),
        "starts[1]: robot disc (radius 35) at (380, 400) overlaps obstacles[0]",
    ),
    "starts overlap": (edit(GOOD, "x = 900\ny = 700", "x = 150\ny = 120"), "overlaps starts[0]"),
    "start outside": (
        edit(GOOD, "y = 700", "y = 900"),
        "starts[1]: y=900 outside the arena [0, 800]",
    ),
}


def test_good_file_loads(tmp_path: Path) -> None:
    path = tmp_path / "good.toml"
    path.write_text(GOOD)
    s = load_scenario(path)
    assert s.obstacles == (Rect(400.0, 300.0, 600.0, 500.0),)
    assert s.targets == (Target(200.0, 400.0), Target(800.0, 400.0))
    assert s.starts == (Pose(100.0, 100.0, 0.0), Pose(900.0, 700.0, 90.0))
    assert (s.robots, s.ticks, s.description) == (2, 100, "test")


@pytest.mark.parametrize("case", sorted(BAD_TOML))
def test_bad_toml(case: str, tmp_path: Path) -> None:
    text, expected = BAD_TOML[case]
    path = tmp_path / "foo.toml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(str(path))
    message = str(info.value)
    assert message.startswith(f"scenario file {path}: "), message
    assert expected in message, message


def test_error_is_value_error() -> None:
    assert issubclass(ScenarioError, ValueError)


@pytest.mark.parametrize(
    "text, expected",
    [
        ("{not json", "parse error"),
        ('["a list"]', "top level: expected a table"),
        (json.dumps({"name": "j", "width": 100, "height": 100, "targets": [{"x": 50, "y": "y"}]}),
         "targets[0]: y: expected a number, got str"),
        (json.dumps({"name": "j", "width": 100, "height": 100, "targets": [[50, 50]]}),
         "targets[0]: expected a table"),
        ('{"name": "j", "width": NaN, "height": 100, "targets": [{"x": 1, "y": 1}]}',
         "width=nan is not a finite"),
    ],
)
def test_bad_json(text: str, expected: str, tmp_path: Path) -> None:
    path = tmp_path / "bar.json"
    path.write_text(text)
    with pytest.raises(ScenarioError, match="scenario file .*bar.json: ") as info:
        load_scenario(path)
    assert expected in str(info.value)


def test_unknown_name_lists_builtins() -> None:
    with pytest.raises(ScenarioError) as info:
        load_scenario("fig5")
    assert "unknown scenario 'fig5'" in str(info.value)
    for name in NAMES:
        assert name in str(info.value)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match=r"nope\.toml: no such file$"):
        load_scenario(str(tmp_path / "nope.toml"))


def test_a_missing_file_named_after_a_built_in_names_the_built_in(tmp_path: Path) -> None:
    # The arena files that were copies of fig6a-small-obstacle, gone: the built-in is it.
    for gone in ("tools/scenarios/fig6a-small-obstacle.toml",
                 "antnav/experiments/variants/arenas/fig6a-small-obstacle.toml"):
        assert not (ROOT / gone).exists()
        with pytest.raises(ScenarioError) as info:
            load_scenario(ROOT / gone)
        assert str(info.value) == (f"scenario file {ROOT / gone}: no such file; "
                                   "'fig6a-small-obstacle' is a built-in scenario: give its name")
    # And a command given one says so in one line, before anything starts.
    gone = "tools/scenarios/fig6a-small-obstacle.toml"
    done = subprocess.run([sys.executable, "launch.py", "--scenario", gone, "--inprocess",
                           "--ticks", "1", "--out", str(tmp_path / "out")],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert (done.returncode, done.stderr) == (
        2, f"error: scenario file {gone}: no such file; 'fig6a-small-obstacle' is a built-in "
           "scenario: give its name\n")
    assert not (tmp_path / "out").exists()


def test_unsupported_extension(tmp_path: Path) -> None:
    path = tmp_path / "s.yaml"
    path.write_text("name: x")
    with pytest.raises(ScenarioError, match="unsupported extension '.yaml'"):
        load_scenario(path)


def test_from_dict_names_its_source() -> None:
    with pytest.raises(ScenarioError, match=r"^my source: missing key 'targets'"):
        scenario_from_dict({"name": "x", "width": 1, "height": 1}, where="my source")


def test_one_target_is_allowed(tmp_path: Path) -> None:
    data = BUILTIN_SCENARIOS["fig6b"].to_dict()
    data["targets"] = data["targets"][:1]
    assert len(scenario_from_dict(data).targets) == 1


# --- free start poses -----------------------------------------------------------------


def test_free_start_poses_scenario_starts_first() -> None:
    s = BUILTIN_SCENARIOS["fig4"]
    assert free_start_poses(s, 3) == list(s.starts[:3])
    assert free_start_poses(s, len(s.starts)) == list(s.starts)
    assert free_start_poses(s, 0) == []


def test_free_start_poses_50_on_fig4_deterministic_and_free() -> None:
    s = BUILTIN_SCENARIOS["fig4"]
    poses = free_start_poses(s, 50, R, seed=7)
    assert poses == free_start_poses(s, 50, R, seed=7)
    assert poses != free_start_poses(s, 50, R, seed=8)
    assert len(poses) == 50 and poses[: len(s.starts)] == list(s.starts)
    for p in poses:
        assert 0 <= p.heading < 360 or p in s.starts
        assert wall_distance(s, p.x, p.y) - R >= START_CLEARANCE
        assert all(rect_distance(o, p.x, p.y) - R >= START_CLEARANCE for o in s.obstacles)
        assert all(math.hypot(p.x - t.x, p.y - t.y) > CAPTURE + R for t in s.targets)
    for p, q in itertools.combinations(poses, 2):
        assert math.hypot(p.x - q.x, p.y - q.y) - 2 * R >= START_CLEARANCE
    # The result is a valid set of starts for the scenario.
    validate_scenario(replace(s, starts=tuple(poses)))


def test_free_start_poses_without_scenario_starts() -> None:
    s = replace(BUILTIN_SCENARIOS["fig6a"], starts=())
    poses = free_start_poses(s, 20, R, seed=1)
    assert len(poses) == 20
    validate_scenario(replace(s, starts=tuple(poses)))


def test_free_start_poses_raises_when_full() -> None:
    s = BUILTIN_SCENARIOS["fig6b"]
    with pytest.raises(ScenarioError, match="found room for only"):
        free_start_poses(s, 200, R, seed=0, max_tries=20_000)


def test_free_start_poses_rejects_starts_too_big_for_radius() -> None:
    with pytest.raises(ScenarioError, match="overlaps"):
        free_start_poses(BUILTIN_SCENARIOS["fig4"], 20, radius=80.0)
