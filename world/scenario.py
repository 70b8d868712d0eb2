"""Scenarios: the arena, its obstacles, the targets in capture order and the start poses.

The paper's figures are lost, so the three built-ins (``fig4``, ``fig6a``, ``fig6b``) are
reconstructions from its text (section 4); docs/SCENARIOS.md gives the reasoning and the
file format. Users can load their own scenario from TOML or JSON with :func:`load_scenario`
and start from a built-in with :func:`scenario_to_toml`.

Conventions: lengths in d.u. (1 d.u. = 1 mm); headings in degrees, 0 = +x axis,
counter-clockwise positive. The arena is closed: walls on x = 0, x = width, y = 0 and
y = height; the walls are implicit and never listed among the obstacles.
"""

from __future__ import annotations

import json
import math
import tomllib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any, NoReturn

import numpy as np

from antnav.base import values
from antnav.base.settings.checks import check_value
from antnav.base.settings.world_config import BodyConfig, WorldConfig
from antnav.world import sensing

_BODY_RADIUS = BodyConfig().radius
_CAPTURE_RADIUS = WorldConfig().capture_radius
# chosen: the clearance the built-ins keep around every start, and the default for extra poses.
START_CLEARANCE = 15.0
# chosen: defaults for a user file that leaves them out (the middle of the paper's runs).
DEFAULT_ROBOTS = 1
DEFAULT_TICKS = 50_000


class ScenarioError(ValueError):
    """A scenario that cannot be used; the message names the source and the problem."""


def _numbers(kind: str, fields: dict[str, Any]) -> None:
    """A geometry's fields are real numbers (never a bool, nor a string), as a file's are."""
    for key, value in fields.items():
        if isinstance(value, bool) or not isinstance(value, int | float | np.floating |
                                                            np.integer):
            raise TypeError(f"{kind}.{key} must be a number, got {value!r} "
                            f"({type(value).__name__})")


@dataclass(frozen=True)
class Rect:
    """Axis-aligned obstacle, x0 < x1 and y0 < y1."""

    x0: float
    y0: float
    x1: float
    y1: float

    def __post_init__(self) -> None:
        _numbers("Rect", self.to_dict())

    def to_dict(self) -> dict[str, float]:
        """Plain data in the scenario file format."""
        return {"x0": self.x0, "y0": self.y0, "x1": self.x1, "y1": self.y1}


@dataclass(frozen=True)
class Target:
    """A target's centre; a robot captures it with its centre within the capture radius."""

    x: float
    y: float

    def __post_init__(self) -> None:
        _numbers("Target", self.to_dict())

    def to_dict(self) -> dict[str, float]:
        """Plain data in the scenario file format."""
        return {"x": self.x, "y": self.y}


@dataclass(frozen=True)
class Pose:
    """Position and heading (degrees, 0 = +x, counter-clockwise positive)."""

    x: float
    y: float
    heading: float

    def __post_init__(self) -> None:
        _numbers("Pose", self.to_dict())

    def to_dict(self) -> dict[str, float]:
        """Plain data in the scenario file format."""
        return {"x": self.x, "y": self.y, "heading": self.heading}


@dataclass(frozen=True)
class Scenario:
    """An arena: its size, rectangular obstacles, targets in capture order, start poses, and
    the robots and iterations a run in it has unless told otherwise.

    Built in Python (``Scenario("mine", 800, 600, targets=[Target(200, 300), ...])``) it is
    usable wherever a scenario's name or file is; lists become tuples and a wrong type is a
    TypeError at once. Its geometry is checked where a run uses it, for the run's body
    radius (:func:`validate_scenario`, as a file's is: a ScenarioError naming the problem).
    """

    name: str
    width: float
    height: float
    obstacles: tuple[Rect, ...] = ()
    # In capture order; every robot captures them cyclically.
    targets: tuple[Target, ...] = ()
    starts: tuple[Pose, ...] = ()
    # The paper's robot count and iteration count for this environment.
    robots: int = DEFAULT_ROBOTS
    ticks: int = DEFAULT_TICKS
    description: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise TypeError(f"Scenario.name must be a non-empty string, got {self.name!r}")
        if not isinstance(self.description, str):
            raise TypeError(f"Scenario.description must be a string, got "
                            f"{self.description!r}")
        _numbers("Scenario", {"width": self.width, "height": self.height})
        for key in ("robots", "ticks"):
            values.integer(f"Scenario.{key}", getattr(self, key))
        for key, kind in (("obstacles", Rect), ("targets", Target), ("starts", Pose)):
            items = getattr(self, key)
            if isinstance(items, str | bytes) or not isinstance(items, Sequence):
                raise TypeError(f"Scenario.{key} must be a sequence of {kind.__name__}, got "
                                f"{items!r}")
            for i, item in enumerate(items):
                if not isinstance(item, kind):
                    raise TypeError(f"Scenario.{key}[{i}] must be a {kind.__name__}, got "
                                    f"{item!r}")
            object.__setattr__(self, key, tuple(items))

    def to_dict(self) -> dict[str, Any]:
        """Plain data in the file format (``json.dumps`` of it is a valid scenario file)."""
        return {
            "name": self.name,
            "width": self.width,
            "height": self.height,
            "robots": self.robots,
            "ticks": self.ticks,
            "description": self.description,
            "obstacles": [o.to_dict() for o in self.obstacles],
            "targets": [t.to_dict() for t in self.targets],
            "starts": [s.to_dict() for s in self.starts],
        }


# ---------------------------------------------------------------------------------------
# Built-in scenarios (reconstructions; see docs/SCENARIOS.md)


def _poses(*rows: tuple[float, float, float]) -> tuple[Pose, ...]:
    return tuple(Pose(float(x), float(y), float(h)) for x, y, h in rows)


def _targets(*rows: tuple[float, float]) -> tuple[Target, ...]:
    return tuple(Target(float(x), float(y)) for x, y in rows)


_FIG4 = Scenario(
    name="fig4",
    width=1000.0,
    height=1000.0,
    # Three vertical bars in the centre; the middle one is the tallest.
    obstacles=(
        Rect(260.0, 300.0, 330.0, 700.0),
        Rect(465.0, 200.0, 535.0, 800.0),
        Rect(670.0, 300.0, 740.0, 700.0),
    ),
    # A ring round the cluster, visited clockwise: legs of 354 and 700 d.u. (mean 470), so
    # that robots as slow as the paper's (~0.5 d.u. a step) capture at its rate.
    targets=_targets(
        (150, 850), (500, 900), (850, 850), (850, 150), (500, 100), (150, 150)
    ),
    starts=_poses(
        (397.5, 500, 90), (602.5, 500, 270), (150, 500, 0), (850, 500, 180),
        (300, 850, 0), (700, 150, 180), (300, 150, 90), (700, 850, 270),
        (150, 650, 270), (850, 350, 90), (150, 350, 90), (850, 650, 270),
    ),
    robots=4,
    ticks=150_000,
    description=(
        "Paper Figure 4 (reconstruction): closed arena, three central obstacles, "
        "six targets captured 1 to 6 cyclically; 4 robots, 150000 iterations (Table 2)."
    ),
)

_FIG6A = Scenario(
    name="fig6a",
    width=1000.0,
    height=600.0,
    # Blocks the straight line between the targets with 50 d.u. to spare on each side.
    obstacles=(Rect(475.0, 250.0, 525.0, 350.0),),
    targets=_targets((360, 300), (640, 300)),
    starts=_poses(
        (100, 300, 0), (900, 300, 180), (500, 100, 90), (500, 500, 270), (100, 100, 45),
        (900, 500, 225), (100, 500, 315), (900, 100, 135), (250, 500, 0), (750, 100, 180),
        (250, 100, 90), (750, 500, 270),
    ),
    robots=5,
    ticks=40_000,
    description=(
        "Paper Figure 6(a) (reconstruction): closed arena, one central obstacle between "
        "two targets captured alternately; 5 robots, 40000 iterations (Table 3)."
    ),
)

# Another reading of the lost Figure 6(a), chosen by a declared stage on Table 3's pheromone-off
# arm (docs/research/fig6a-learnable.md): fig6a's arena and starts, a 20 x 40 obstacle and the
# targets 320 apart (docs/SCENARIOS.md). The one copy of this arena: the stage's variants name it.
_FIG6A_SMALL = Scenario(
    name="fig6a-small-obstacle",
    width=1000.0,
    height=600.0,
    # Still blocks the line between the targets; each capture circle is 100 d.u. from it.
    obstacles=(Rect(490.0, 280.0, 510.0, 320.0),),
    targets=_targets((340, 300), (660, 300)),
    starts=_FIG6A.starts,
    robots=5,
    ticks=40_000,
    description=(
        "Paper Figure 6(a), another reconstruction, chosen for Table 3 by a declared stage: "
        "fig6a with a 20 x 40 central obstacle and the two targets 320 apart; 5 robots, "
        "40000 iterations (Table 3)."
    ),
)

# Table 3's arena: fig6a-small-obstacle's obstacle, targets and starts centred in a larger
# closed arena (200 d.u. more to the side walls, 100 to the others), chosen by the
# speed-and-arena stage on the pheromone-off arm (docs/research/speed-arena-stage.md).
_FIG6A_WIDE = Scenario(
    name="fig6a-wide",
    width=1400.0,
    height=800.0,
    obstacles=(Rect(690.0, 380.0, 710.0, 420.0),),
    targets=_targets((540, 400), (860, 400)),
    starts=tuple(Pose(p.x + 200.0, p.y + 100.0, p.heading) for p in _FIG6A.starts),
    robots=5,
    ticks=40_000,
    description=(
        "Paper Figure 6(a), the reconstruction Table 3 runs in, chosen by a declared stage: "
        "fig6a-small-obstacle's layout centred in a 1400 x 800 arena; 5 robots, 40000 "
        "iterations (Table 3)."
    ),
)

_FIG6B = Scenario(
    name="fig6b",
    width=600.0,
    height=600.0,
    obstacles=(),
    # A square of side 200 centred in the arena: cycle 800, optimum mean distance 200.
    targets=_targets((200, 200), (400, 200), (400, 400), (200, 400)),
    starts=_poses(
        (300, 300, 0), (100, 100, 45), (500, 500, 225), (500, 100, 135), (100, 500, 315),
        (300, 100, 90), (500, 300, 180), (300, 500, 270), (100, 300, 0),
    ),
    robots=3,
    ticks=50_000,
    description=(
        "Paper Figure 6(b) (reconstruction): closed arena without obstacles, four targets "
        "each 200 d.u. from the previous one; 3 robots, 50000 iterations (Table 4)."
    ),
)

# Read-only view: the built-ins are shared constants.
BUILTIN_SCENARIOS: Mapping[str, Scenario] = MappingProxyType(
    {s.name: s for s in (_FIG4, _FIG6A, _FIG6A_SMALL, _FIG6A_WIDE, _FIG6B)}
)


# ---------------------------------------------------------------------------------------
# Geometry helpers: one point (world.sensing computes the same for many)


def rect_distance(rect: Rect, x: float, y: float) -> float:
    """Signed distance from a point to a rectangle: negative inside (depth to the nearest edge)."""
    return float(sensing.rect_distances([(rect.x0, rect.y0, rect.x1, rect.y1)], [x], [y])[0, 0])


def wall_distance(scenario: Scenario, x: float, y: float) -> float:
    """Distance from a point to the nearest wall (negative outside the arena)."""
    return float(sensing.wall_distances(scenario.width, scenario.height, [x], [y])[0])


def _num(v: float) -> str:
    return f"{v:g}"


# ---------------------------------------------------------------------------------------
# Validation


def validate_scenario(
    scenario: Scenario, *, radius: float = _BODY_RADIUS, where: str | None = None
) -> None:
    """Raise :class:`ScenarioError` unless the scenario's geometry is usable.

    Checks: positive finite sizes; obstacles non-degenerate and inside the arena; at least
    one target, each inside the arena and not inside an obstacle; starts (discs of
    ``radius``) not overlapping walls, obstacles or each other.
    """
    where = where or f"scenario {scenario.name!r}"

    def fail(msg: str) -> NoReturn:
        raise ScenarioError(f"{where}: {msg}")

    s = scenario
    for key in ("width", "height"):
        v = getattr(s, key)
        if not math.isfinite(v) or v <= 0:
            fail(f"{key}={_num(v)} must be a positive finite number")
    if s.robots < 1:
        fail(f"robots={s.robots} must be at least 1")
    if s.ticks < 1:
        fail(f"ticks={s.ticks} must be at least 1")
    for i, o in enumerate(s.obstacles):
        tag = f"obstacles[{i}]"
        for key in ("x0", "y0", "x1", "y1"):
            if not math.isfinite(getattr(o, key)):
                fail(f"{tag}: {key}={_num(getattr(o, key))} is not finite")
        if not (o.x0 < o.x1 and o.y0 < o.y1):
            fail(f"{tag}: degenerate rectangle (need x0 < x1 and y0 < y1), got "
                 f"x0={_num(o.x0)} y0={_num(o.y0)} x1={_num(o.x1)} y1={_num(o.y1)}")
        if o.x0 < 0 or o.x1 > s.width:
            fail(f"{tag}: x0={_num(o.x0)}..x1={_num(o.x1)} outside the arena [0, {_num(s.width)}]")
        if o.y0 < 0 or o.y1 > s.height:
            fail(f"{tag}: y0={_num(o.y0)}..y1={_num(o.y1)} outside the arena "
                 f"[0, {_num(s.height)}]")
    if not s.targets:
        fail("needs at least 1 target (2 or more recommended)")
    for i, t in enumerate(s.targets):
        _check_point(fail, f"targets[{i}]", s, t.x, t.y)
        for j, o in enumerate(s.obstacles):
            if rect_distance(o, t.x, t.y) < 0:
                fail(f"targets[{i}]: ({_num(t.x)}, {_num(t.y)}) is inside obstacles[{j}]")
    for i, p in enumerate(s.starts):
        tag = f"starts[{i}]"
        _check_point(fail, tag, s, p.x, p.y)
        if not math.isfinite(p.heading):
            fail(f"{tag}: heading={_num(p.heading)} is not finite")
        if wall_distance(s, p.x, p.y) < radius:
            fail(f"{tag}: robot disc (radius {_num(radius)}) at ({_num(p.x)}, {_num(p.y)}) "
                 "overlaps a wall")
        for j, o in enumerate(s.obstacles):
            if rect_distance(o, p.x, p.y) < radius:
                fail(f"{tag}: robot disc (radius {_num(radius)}) at ({_num(p.x)}, {_num(p.y)}) "
                     f"overlaps obstacles[{j}]")
        for j, q in enumerate(s.starts[:i]):
            if math.hypot(p.x - q.x, p.y - q.y) < 2 * radius:
                fail(f"{tag}: robot disc (radius {_num(radius)}) at ({_num(p.x)}, {_num(p.y)}) "
                     f"overlaps starts[{j}]")


def _check_point(
    fail: Callable[[str], NoReturn], tag: str, s: Scenario, x: float, y: float
) -> None:
    for key, v, hi in (("x", x, s.width), ("y", y, s.height)):
        if not math.isfinite(v):
            fail(f"{tag}: {key}={_num(v)} is not finite")
        if not 0 <= v <= hi:
            fail(f"{tag}: {key}={_num(v)} outside the arena [0, {_num(hi)}]")


# ---------------------------------------------------------------------------------------
# Reading files

_TOP_REQUIRED = ("name", "width", "height", "targets")
_TOP_OPTIONAL = ("robots", "ticks", "description", "obstacles", "starts")
_TABLE_KEYS = {
    "obstacles": ("x0", "y0", "x1", "y1"),
    "targets": ("x", "y"),
    "starts": ("x", "y", "heading"),
}


class _Reader:
    """Type-checks plain data (from TOML or JSON) with messages that name the source; the
    checks are antnav.base.settings.checks.check_value's (msgspec's), as for profiles and run
    configs."""

    def __init__(self, where: str) -> None:
        self.where = where

    def fail(self, msg: str) -> NoReturn:
        raise ScenarioError(f"{self.where}: {msg}")

    def keys(self, tag: str, data: Any, required: Sequence[str], optional: Sequence[str]) -> None:
        if not isinstance(data, Mapping):
            self.fail(f"{tag or 'top level'}: expected a table, got {type(data).__name__}")
        prefix = f"{tag}: " if tag else ""
        allowed = (*required, *optional)
        for key in data:
            if key not in allowed:
                self.fail(f"{prefix}unknown key {key!r} (allowed: {', '.join(allowed)})")
        for key in required:
            if key not in data:
                self.fail(f"{prefix}missing key {key!r}")

    def number(self, tag: str, key: str, v: Any) -> float:
        # `true` is never a length.
        ok, number = check_value(v, float)
        if not ok:
            self.fail(f"{tag}{key}: expected a number, got {type(v).__name__} {v!r}")
        if not math.isfinite(number):
            self.fail(f"{tag}{key}={number} is not a finite number")
        return number

    def integer(self, tag: str, key: str, v: Any) -> int:
        ok, integer = check_value(v, int)
        if not ok:
            self.fail(f"{tag}{key}: expected an integer, got {type(v).__name__} {v!r}")
        return integer

    def string(self, tag: str, key: str, v: Any) -> str:
        ok, text = check_value(v, str)
        if not ok:
            self.fail(f"{tag}{key}: expected a string, got {type(v).__name__} {v!r}")
        return text

    def tables(self, data: Mapping[str, Any], key: str) -> list[tuple[float, ...]]:
        rows = data.get(key, [])
        if not isinstance(rows, list):
            self.fail(f"{key}: expected an array of tables, got {type(rows).__name__}")
        fields = _TABLE_KEYS[key]
        out = []
        for i, row in enumerate(rows):
            tag = f"{key}[{i}]"
            self.keys(tag, row, fields, ())
            out.append(tuple(self.number(f"{tag}: ", f, row[f]) for f in fields))
        return out


def scenario_from_dict(
    data: Any, *, where: str = "scenario <dict>", radius: float = _BODY_RADIUS
) -> Scenario:
    """Build and validate a scenario from plain data in the file format."""
    r = _Reader(where)
    r.keys("", data, _TOP_REQUIRED, _TOP_OPTIONAL)
    name = r.string("", "name", data["name"])
    if not name.strip():
        r.fail("name: must not be empty")
    width = r.number("", "width", data["width"])
    height = r.number("", "height", data["height"])
    for key, v in (("width", width), ("height", height)):
        if v <= 0:
            r.fail(f"{key}={_num(v)} must be positive")
    robots = r.integer("", "robots", data.get("robots", DEFAULT_ROBOTS))
    ticks = r.integer("", "ticks", data.get("ticks", DEFAULT_TICKS))
    description = r.string("", "description", data.get("description", ""))
    scenario = Scenario(
        name=name,
        width=width,
        height=height,
        obstacles=tuple(Rect(*row) for row in r.tables(data, "obstacles")),
        targets=tuple(Target(*row) for row in r.tables(data, "targets")),
        starts=tuple(Pose(*row) for row in r.tables(data, "starts")),
        robots=robots,
        ticks=ticks,
        description=description,
    )
    validate_scenario(scenario, radius=radius, where=where)
    return scenario


def load_scenario(name_or_path: str | Path, *, radius: float = _BODY_RADIUS) -> Scenario:
    """A built-in scenario by name, or a user file (``.toml`` or ``.json``) by path."""
    if isinstance(name_or_path, str) and name_or_path in BUILTIN_SCENARIOS:
        return BUILTIN_SCENARIOS[name_or_path]
    path = Path(name_or_path)
    suffix = path.suffix.lower()
    if suffix not in (".toml", ".json"):
        if path.is_file():
            raise ScenarioError(
                f"scenario file {path}: unsupported extension {path.suffix!r} (use .toml or .json)"
            )
        raise ScenarioError(
            f"unknown scenario {str(name_or_path)!r}: not a built-in "
            f"({', '.join(BUILTIN_SCENARIOS)}) nor a .toml/.json file"
        )
    where = f"scenario file {path}"
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        # Arenas once shipped as files are built-ins now: say so rather than only "missing".
        hint = (f"; {path.stem!r} is a built-in scenario: give its name"
                if path.stem in BUILTIN_SCENARIOS else "")
        raise ScenarioError(f"{where}: no such file{hint}") from None
    except OSError as exc:
        raise ScenarioError(f"{where}: cannot read: {exc.strerror or exc}") from None
    try:
        text = raw.decode("utf-8")
        data = tomllib.loads(text) if suffix == ".toml" else json.loads(text)
    except (UnicodeDecodeError, tomllib.TOMLDecodeError, json.JSONDecodeError) as exc:
        raise ScenarioError(f"{where}: parse error: {exc}") from None
    return scenario_from_dict(data, where=where, radius=radius)


# ---------------------------------------------------------------------------------------
# Writing TOML (by hand: stdlib has a reader only)


def _toml_string(s: str) -> str:
    out = []
    for ch in s:
        if ch == "\\":
            out.append("\\\\")
        elif ch == '"':
            out.append('\\"')
        elif ch == "\n":
            out.append("\\n")
        elif ch == "\t":
            out.append("\\t")
        elif ch == "\r":
            out.append("\\r")
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04X}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _toml_float(v: float) -> str:
    # repr is the shortest text that reads back to the same float, and is valid TOML
    # for finite values (validation rejects the others).
    return repr(float(v))


def scenario_to_toml(s: Scenario) -> str:
    """The scenario as a TOML file that :func:`load_scenario` reads back to an equal one."""
    lines = [
        "# antnav scenario (see docs/SCENARIOS.md). Lengths in d.u. (1 d.u. = 1 mm);",
        "# headings in degrees, 0 = +x, counter-clockwise positive. Walls are implicit.",
        f"name = {_toml_string(s.name)}",
        f"width = {_toml_float(s.width)}",
        f"height = {_toml_float(s.height)}",
        f"robots = {int(s.robots)}",
        f"ticks = {int(s.ticks)}",
        f"description = {_toml_string(s.description)}",
    ]
    for key, rows in (("obstacles", s.obstacles), ("targets", s.targets), ("starts", s.starts)):
        for row in rows:
            lines.append("")
            lines.append(f"[[{key}]]")
            lines.extend(f"{f} = {_toml_float(v)}" for f, v in row.to_dict().items())
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------------------------
# Start poses


def free_start_poses(
    scenario: Scenario,
    n: int,
    radius: float = _BODY_RADIUS,
    seed: int = 0,
    *,
    clearance: float = START_CLEARANCE,
    capture_radius: float = _CAPTURE_RADIUS,
    max_tries: int = 200_000,
    partial: bool = False,
) -> list[Pose]:
    """``n`` collision-free start poses: the scenario's own first, then seeded random ones.

    Extra poses keep ``clearance`` from walls, obstacles and every other pose, and their disc
    stays outside every target's capture circle (centre farther than capture_radius + radius).
    The same arguments always give the same poses. Raises :class:`ScenarioError` when the
    scenario's starts overlap at this radius or no room is found within ``max_tries`` samples
    (with ``partial``, returns the poses found instead: how many robots the arena holds).
    """
    if n < 0:
        raise ValueError(f"n={n} must be non-negative")
    # The scenario's own starts must fit this radius (it may differ from the default).
    validate_scenario(scenario, radius=radius)
    poses = list(scenario.starts[:n])
    if len(poses) == n:
        return poses

    rng = np.random.default_rng(seed)
    lo = radius + clearance
    if scenario.width <= 2 * lo or scenario.height <= 2 * lo:
        raise ScenarioError(f"scenario {scenario.name!r}: arena too small for radius {radius:g}")
    obstacles = np.array([[o.x0, o.y0, o.x1, o.y1] for o in scenario.obstacles]).reshape(-1, 4)
    targets = np.array([[t.x, t.y] for t in scenario.targets]).reshape(-1, 2)
    placed = np.array([[p.x, p.y] for p in poses]).reshape(-1, 2)
    min_pair = 2 * radius + clearance
    min_target = capture_radius + radius
    batch = 256
    tries = 0
    while len(poses) < n:
        if tries >= max_tries:
            if partial:
                return poses
            raise ScenarioError(
                f"scenario {scenario.name!r}: found room for only {len(poses)} of {n} robots "
                f"(radius {radius:g}, clearance {clearance:g}) after {max_tries} samples"
            )
        # Sample a batch and filter the static constraints vectorised; the pairwise
        # constraint depends on earlier acceptances, so it is checked one by one.
        xs = rng.uniform(lo, scenario.width - lo, batch)
        ys = rng.uniform(lo, scenario.height - lo, batch)
        hs = rng.uniform(0.0, 360.0, batch)
        tries += batch
        ok = np.ones(batch, dtype=bool)
        if len(obstacles):
            dx = np.maximum(np.maximum(obstacles[:, 0] - xs[:, None],
                                       xs[:, None] - obstacles[:, 2]), 0.0)
            dy = np.maximum(np.maximum(obstacles[:, 1] - ys[:, None],
                                       ys[:, None] - obstacles[:, 3]), 0.0)
            ok &= (np.hypot(dx, dy) >= lo).all(axis=1)
        if len(targets):
            dt = np.hypot(xs[:, None] - targets[:, 0], ys[:, None] - targets[:, 1])
            ok &= (dt > min_target).all(axis=1)
        for x, y, h in zip(xs[ok], ys[ok], hs[ok]):
            if len(placed) and np.min(np.hypot(placed[:, 0] - x, placed[:, 1] - y)) < min_pair:
                continue
            poses.append(Pose(float(x), float(y), float(h)))
            placed = np.vstack([placed, [x, y]])
            if len(poses) == n:
                break
    return poses


def arena_room(scenario: Scenario, robots: int, seed: int, radius: float) -> int:
    """How many of ``robots`` (bodies of ``radius``) the arena has start poses for: the world
    places them so."""
    return len(free_start_poses(scenario, robots, radius, seed, partial=True))


def robot_count(scenario: Scenario, robots: Any, *, seed: int, radius: float,
                minimum: int = 1, spell: values.Spelling = values.KEYWORD) -> int:
    """How many robots a run in ``scenario`` has: the scenario's own when ``robots`` is None,
    else ``robots``, an integer of at least ``minimum`` that the arena has room for (bodies
    of ``radius`` placed as ``seed`` places them). The one check of a run's robot count, for
    every entry point; a bad one is a TypeError or ValueError naming it as ``spell`` does."""
    count = values.optional_integer(spell.name("robots"), robots, minimum=minimum)
    count = scenario.robots if count is None else count
    room = arena_room(scenario, count, seed, radius)
    if room < count:
        raise ValueError(f"{spell('robots', count)}: the {scenario.name} arena holds {room} "
                         f"robots (a {radius:g} d.u. body each, kept apart; seed {seed}), not "
                         f"{count}: ask for at most {room}, or use a larger scenario")
    return count

