"""antnav/protocol.py as it was before its messages were declared once (commit dbcc97b, revision
1.5): hand-written checks and C-level fast paths. Kept, unchanged below this note, as the
baseline of bench/schema_decode.py and as the oracle of tests/test_schema.py (the declared
decoders accept and refuse what these did). Not imported by antnav itself.

The antnav wire protocol: key expressions and message schemas, version 1.

This module is the single source of truth for what travels between processes;
``docs/PROTOCOL.md`` documents the same content for implementers in other
languages. Every payload is a msgpack map carrying ``"v": PROTOCOL_VERSION``.

Decoding is strict: a payload that is not valid msgpack, is not a map, has the
wrong version, misses a field, has a field of the wrong type, or carries a
non-finite number raises :class:`ProtocolError` with a reason. Receivers count
and log those rejections; they never crash on them.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Any

import msgpack

PROTOCOL_VERSION = 1
# Minor revision: additions that old peers may ignore (new keys, new optional fields).
# 1.1 added world/scene, pheromone/deposits, alive/recorder and the pause/resume controls;
# 1.2 added pheromone/read_all and the optional ``reading`` of a Sense;
# 1.3 added ``run`` (the run's id) to world/info;
# 1.4 added the optional ``cause`` of an Act that reports monotony;
# 1.5 added each robot's own read key robot/<id>/read, world/tick (the world's tick, which the
# store paces reads and deposits by), robot/<id>/error (why an Act was refused) and the limits
# on a store's reads and deposits (docs/PROTOCOL.md, "The store's tick guarantee").
PROTOCOL_MINOR = 5
PREFIX = f"antnav/v{PROTOCOL_VERSION}"

# Pheromone kinds as they appear on the wire.
NONE, ATTRACTIVE, REPULSIVE = "none", "attractive", "repulsive"
PHEROMONE_KINDS = (NONE, ATTRACTIVE, REPULSIVE)

# Events the world reports in a sense message, and the one the brain reports back.
COLLISION, CAPTURE, CONTACT, MONOTONY = "collision", "capture", "contact", "monotony"
WORLD_EVENTS = (COLLISION, CAPTURE, CONTACT)
BRAIN_EVENTS = (MONOTONY,)
# (1.4) Why the brain declared monotony: no capture for long, or turning in circles.
MONOTONY_CAUSES = ("timeout", "circling")

MAX_DEPOSIT_POINTS = 100_000
MAX_BATCH_ROBOTS = 100_000
# An Act's events: each brain event at most once a tick (the world counts one per Act).
MAX_ACT_EVENTS = len(BRAIN_EVENTS)
_NAMESPACE = re.compile(r"[A-Za-z0-9_-]+(/[A-Za-z0-9_-]+)*")


class ProtocolError(ValueError):
    """A payload that does not follow this protocol; the message says why."""


# (1.5) Why a well-formed request for a tick was refused, as the ``code`` of its error reply:
# AHEAD: the world has not reached that tick yet (a robot may ask again shortly); BEHIND: the
# tick is over for the store, an answer would not be that tick's (asking again cannot help).
AHEAD, BEHIND = "ahead", "behind"


class TickRefused(ProtocolError):
    """A request for a tick the store cannot answer as that tick; ``code`` is AHEAD or BEHIND."""

    def __init__(self, reason: str, code: str) -> None:
        super().__init__(reason)
        self.code = code


class Keys:
    """Key expressions, optionally scoped by a run namespace (``antnav/v1/<ns>/...``)."""

    def __init__(self, namespace: str = "") -> None:
        if namespace and not _NAMESPACE.fullmatch(namespace):
            raise ValueError(f"invalid namespace {namespace!r}: use letters, digits, - and _")
        self.root = f"{PREFIX}/{namespace}" if namespace else PREFIX

    def sense(self, robot: int | str) -> str:
        return f"{self.root}/robot/{robot}/sense"

    def act(self, robot: int | str) -> str:
        return f"{self.root}/robot/{robot}/act"

    @property
    def act_all(self) -> str:
        return f"{self.root}/robot/*/act"

    def robot_alive(self, robot: int | str) -> str:
        return f"{self.root}/alive/robot/{robot}"

    @property
    def robot_alive_all(self) -> str:
        return f"{self.root}/alive/robot/*"

    @property
    def world_alive(self) -> str:
        return f"{self.root}/alive/world"

    @property
    def pheromone_alive(self) -> str:
        return f"{self.root}/alive/pheromone"

    @property
    def recorder_alive(self) -> str:
        return f"{self.root}/alive/recorder"

    @property
    def world_scene(self) -> str:
        return f"{self.root}/world/scene"

    @property
    def pheromone_deposits(self) -> str:
        return f"{self.root}/pheromone/deposits"

    @property
    def everything(self) -> str:
        """Every key of this run (a recorder's subscription)."""
        return f"{self.root}/**"

    @property
    def world_info(self) -> str:
        return f"{self.root}/world/info"

    @property
    def world_join(self) -> str:
        return f"{self.root}/world/join"

    @property
    def world_status(self) -> str:
        return f"{self.root}/world/status"

    @property
    def world_control(self) -> str:
        return f"{self.root}/world/control"

    @property
    def pheromone_read(self) -> str:
        return f"{self.root}/pheromone/read"

    @property
    def pheromone_read_all(self) -> str:
        """(1.2) Every robot's reading of one tick in one query (the world asks it)."""
        return f"{self.root}/pheromone/read_all"

    def read(self, robot: int | str) -> str:
        """(1.5) Robot ``robot``'s pheromone reads: the store checks the body's robot against
        the key, and access control can give each robot its own."""
        return f"{self.root}/robot/{robot}/read"

    @property
    def read_all_robots(self) -> str:
        """Every robot's read key (the store's queryable)."""
        return f"{self.root}/robot/*/read"

    def error(self, robot: int | str) -> str:
        """(1.5) Where the world tells robot ``robot`` why it refused one of its Acts."""
        return f"{self.root}/robot/{robot}/error"

    @property
    def world_tick(self) -> str:
        """(1.5) The tick the world is playing, put when its Senses go out without batched
        readings; the store refuses reads and deposits for ticks beyond it."""
        return f"{self.root}/world/tick"

    def deposit(self, robot: int | str) -> str:
        """Robot ``robot``'s deposits: one key per robot, so access control can grant each
        robot its own (the store checks the body's robot against the key)."""
        return f"{self.root}/robot/{robot}/deposit"

    @property
    def deposit_all(self) -> str:
        return f"{self.root}/robot/*/deposit"

    @property
    def pheromone_deposit(self) -> str:
        """The shared deposit key of the first protocol release, still answered for robots
        written against it; no per-robot access rule can cover it, so ``--secure`` denies it."""
        return f"{self.root}/pheromone/deposit"

    @property
    def pheromone_field(self) -> str:
        return f"{self.root}/pheromone/field"

    def size_limits(self) -> list[tuple[str, tuple[str, ...], int]]:
        """(1.5) The largest payload the hub lets in on each key: (key expression, message
        kinds, bytes). Each is well above the largest valid message (an Act is ~100 bytes, a
        Deposit of MAX_DEPOSIT_POINTS points ~1.9 MB), so only garbage is dropped, at the
        router, before any process decodes it (docs/PROTOCOL.md, "Size limits")."""
        small, deposit = 4 * 1024, 2 * 1024 * 1024
        world_only = 0  # only the world's own session publishes these: from anyone, garbage
        return [
            (self.act_all, ("put",), small),
            (self.world_control, ("put",), small),
            (self.world_tick, ("put",), world_only),
            (f"{self.root}/robot/*/sense", ("put",), world_only),
            (f"{self.root}/robot/*/error", ("put",), world_only),
            (self.world_status, ("put",), world_only),
            (self.world_scene, ("put",), world_only),
            (self.read_all_robots, ("query",), small),
            (self.pheromone_read, ("query",), small),
            (self.world_info, ("query",), small),
            (self.world_join, ("query",), small),
            (self.world_scene, ("query",), small),
            (self.pheromone_field, ("query",), small),
            (self.deposit_all, ("query",), deposit),
            (self.pheromone_deposit, ("query",), deposit),
            (self.pheromone_deposits, ("put",), deposit),
            (self.pheromone_read_all, ("query",), 16 * 1024 * 1024),
        ]

    @staticmethod
    def robot_of(key: str) -> int:
        """The robot id of ``.../robot/<id>/<leaf>`` or ``.../alive/robot/<id>``, read from the
        end of the key, so a namespace that itself contains ``robot`` cannot confuse it."""
        parts = str(key).split("/")
        try:
            if len(parts) >= 2 and parts[-2] == "robot":
                return int(parts[-1])
            if len(parts) >= 3 and parts[-3] == "robot":
                return int(parts[-2])
        except ValueError as exc:
            raise ProtocolError(f"no robot id in key {key!r}") from exc
        raise ProtocolError(f"no robot id in key {key!r}")


# ---------------------------------------------------------------------------
# Field checks: small, explicit, and they say what is wrong.


# Exact types, for the fast paths' one-call checks (bool is not int here, as below).
_INT, _FLOAT = frozenset((int,)), frozenset((float,))


def _get(d: dict, name: str) -> Any:
    if name not in d:
        raise ProtocolError(f"missing field {name!r}")
    return d[name]


def _int(d: dict, name: str, lo: int | None = None, hi: int | None = None) -> int:
    value = _get(d, name)
    if isinstance(value, bool) or not isinstance(value, int):
        raise ProtocolError(f"field {name!r} must be an integer, got {type(value).__name__}")
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        raise ProtocolError(f"field {name!r}={value} outside [{lo}, {hi}]")
    return value


def _num(value: Any, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ProtocolError(f"field {name!r} must be a number, got {type(value).__name__}")
    value = float(value)
    if not math.isfinite(value):
        raise ProtocolError(f"field {name!r} must be finite, got {value}")
    return value


def _float(d: dict, name: str) -> float:
    return _num(_get(d, name), name)


def _str(d: dict, name: str, choices: tuple[str, ...] | None = None) -> str:
    value = _get(d, name)
    if not isinstance(value, str):
        raise ProtocolError(f"field {name!r} must be a string, got {type(value).__name__}")
    if choices is not None and value not in choices:
        raise ProtocolError(f"field {name!r}={value!r} not one of {choices}")
    return value


def _int_list(d: dict, name: str, length: int, lo: int, hi: int) -> list[int]:
    value = _get(d, name)
    if not isinstance(value, (list, tuple)) or len(value) != length:
        raise ProtocolError(f"field {name!r} must be a list of {length} integers")
    for item in value:
        if isinstance(item, bool) or not isinstance(item, int) or not lo <= item <= hi:
            raise ProtocolError(f"field {name!r} must hold integers in [{lo}, {hi}], got {item!r}")
    return list(value)


def _bool(d: dict, name: str) -> bool:
    value = _get(d, name)
    if not isinstance(value, bool):
        raise ProtocolError(f"field {name!r} must be a boolean")
    return value


def _as_map(payload: bytes | dict) -> dict:
    if isinstance(payload, dict):
        obj = payload
    else:
        try:
            obj = msgpack.unpackb(bytes(payload), raw=False, strict_map_key=False)
        except Exception as exc:  # msgpack raises several unrelated types
            raise ProtocolError(f"not msgpack: {exc.__class__.__name__}: {exc}") from exc
    if not isinstance(obj, dict):
        raise ProtocolError(f"payload must be a map, got {type(obj).__name__}")
    version = obj.get("v")
    # Exactly the integer 1: not 1.0, not True (both == 1 in Python).
    if type(version) is not int or version != PROTOCOL_VERSION:
        raise ProtocolError(f"schema version {version!r}, expected {PROTOCOL_VERSION}")
    return obj


def pack(obj: dict) -> bytes:
    return msgpack.packb(obj, use_bin_type=True)


def error_payload(reason: str, code: str | None = None) -> bytes:
    """The payload of an error reply: a versioned map with the reason, and (1.5) the ``code``
    of a :class:`TickRefused`."""
    body = {"v": PROTOCOL_VERSION, "error": reason}
    if code is not None:
        body["code"] = code
    return pack(body)


def decode_error(payload: bytes) -> tuple[str, str | None]:
    """(reason, code) of an error reply's payload; anything unreadable is its own reason."""
    try:
        d = _as_map(payload)
    except ProtocolError as exc:
        return f"unreadable error reply ({exc})", None
    reason, code = d.get("error"), d.get("code")
    return (reason if isinstance(reason, str) else repr(reason),
            code if isinstance(code, str) else None)


def check_any_query(payload: bytes | None) -> None:
    """The payload of a query that takes "any" payload (world/info, world/join, world/scene,
    pheromone/field): none, or a map of this version. Anything else (another version,
    garbage) raises ProtocolError, which the queryable answers with an error reply."""
    if payload is not None and len(payload):
        _as_map(payload)


# ---------------------------------------------------------------------------
# Messages


IR_MAX = 1023
LIGHT_MAX = 500


@dataclass(slots=True)
class Event:
    """Something the world detected after the last movement.

    ``ir`` and ``light`` are the readings at the instant of the event (for a
    capture, the light of the target just captured). ``other`` is the other
    robot of a contact, -1 otherwise.
    """

    kind: str
    ir: list[int]
    light: list[int]
    target: int = -1
    other: int = -1

    def to_wire(self) -> dict:
        return {"kind": self.kind, "ir": self.ir, "light": self.light,
                "target": self.target, "other": self.other}

    @classmethod
    def from_wire(cls, d: Any) -> Event:
        if not isinstance(d, dict):
            raise ProtocolError("event must be a map")
        return cls(kind=_str(d, "kind", WORLD_EVENTS),
                   ir=_int_list(d, "ir", 8, 0, IR_MAX),
                   light=_int_list(d, "light", 8, 0, LIGHT_MAX),
                   target=_int(d, "target", -1), other=_int(d, "other", -1))


@dataclass(slots=True)
class Sense:
    """World -> robot, once per tick: what the body feels at the start of ``tick``."""

    tick: int
    robot: int
    ir: list[int]
    light: list[int]
    x: float
    y: float
    heading: float
    speed: float
    target: int
    events: list[Event] = field(default_factory=list)
    # (1.2) The pheromone reading of this tick, when the world fetched it for the robot;
    # absent: the robot asks pheromone/read itself.
    reading: PheromoneReading | None = None

    def to_wire(self) -> dict:
        wire = {"v": PROTOCOL_VERSION, "tick": self.tick, "robot": self.robot,
                "ir": self.ir, "light": self.light, "x": self.x, "y": self.y,
                "heading": self.heading, "speed": self.speed, "target": self.target,
                "events": [e.to_wire() for e in self.events]}
        if self.reading is not None:
            wire["reading"] = {"kind": self.reading.kind,
                               "concentration": self.reading.concentration}
        return wire

    @classmethod
    def from_wire(cls, payload: bytes | dict) -> Sense:
        d = _as_map(payload)
        sense = _fast_sense(d)
        # Not the common shape: the field by field checks accept it or say what is wrong.
        return sense if sense is not None else cls.checked(d)

    @classmethod
    def checked(cls, d: dict) -> Sense:
        """A decoded map checked field by field (what :meth:`from_wire` falls back to)."""
        events = _get(d, "events")
        if not isinstance(events, list):
            raise ProtocolError("field 'events' must be a list")
        return cls(tick=_int(d, "tick", 0), robot=_int(d, "robot", 0),
                   ir=_int_list(d, "ir", 8, 0, IR_MAX),
                   light=_int_list(d, "light", 8, 0, LIGHT_MAX),
                   x=_float(d, "x"), y=_float(d, "y"), heading=_float(d, "heading"),
                   speed=_float(d, "speed"), target=_int(d, "target", 0),
                   events=[Event.from_wire(e) for e in events],
                   reading=_sense_reading(d))


def _fast_sense(d: dict) -> Sense | None:
    """The Sense of the shape every world sends (exact ints and floats, no events), checked in
    a few C-level calls; None for anything else, which :meth:`Sense.from_wire` then checks
    field by field. It accepts a subset of what those checks accept, with the same values,
    so it changes no result and no rejection, only the cost (robot per-tick handling)."""
    try:
        tick, robot, ir, light = d["tick"], d["robot"], d["ir"], d["light"]
        x, y, heading, speed = d["x"], d["y"], d["heading"], d["speed"]
        target, events = d["target"], d["events"]
    except KeyError:
        return None
    if not (type(ir) is list and type(light) is list and len(ir) == 8 and len(light) == 8
            and _INT.issuperset(map(type, (tick, robot, target, *ir, *light)))
            and _FLOAT.issuperset(map(type, (x, y, heading, speed)))
            and tick >= 0 and robot >= 0 and target >= 0
            and min(ir) >= 0 and max(ir) <= IR_MAX and min(light) >= 0
            and max(light) <= LIGHT_MAX and events == []
            and math.isfinite(x) and math.isfinite(y) and math.isfinite(heading)
            and math.isfinite(speed)):
        return None
    reading = None
    if "reading" in d:
        r = d["reading"]
        if type(r) is not dict:
            return None
        kind, conc = r.get("kind"), r.get("concentration")
        if type(kind) is not str or kind not in PHEROMONE_KINDS or type(conc) is not int \
                or not 0 <= conc <= 255:
            return None
        reading = PheromoneReading(tick=tick, kind=kind, concentration=conc)
    return Sense(tick=tick, robot=robot, ir=ir, light=light, x=x, y=y, heading=heading,
                 speed=speed, target=target, events=[], reading=reading)


def _sense_reading(d: dict) -> PheromoneReading | None:
    if "reading" not in d:
        return None
    r = d["reading"]
    if not isinstance(r, dict):
        raise ProtocolError("field 'reading' must be a map")
    return PheromoneReading(tick=_int(d, "tick", 0), kind=_str(r, "kind", PHEROMONE_KINDS),
                            concentration=_int(r, "concentration", 0, 255))


@dataclass(slots=True)
class Act:
    """Robot -> world, once per tick: the actuator command answering ``Sense`` of ``tick``.

    ``turn`` is degrees, positive clockwise, in [-15, 15]; ``speed_step`` is -1
    (slow down one step) or +1 (speed up one step); ``retrace`` is how many of
    the last movements the body undoes, backwards, before anything else (0 for
    none); ``events`` lists brain-side events of this tick (``"monotony"``), and
    ``cause`` (1.4, optional: sent only with a monotony event) says why: ``"timeout"``
    or ``"circling"``. Out-of-range numbers are clamped by the world and counted, not
    rejected.
    """

    tick: int
    robot: int
    turn: float
    speed_step: int
    retrace: int = 0
    events: list[str] = field(default_factory=list)
    cause: str = ""

    def to_wire(self) -> dict:
        wire = {"v": PROTOCOL_VERSION, "tick": self.tick, "robot": self.robot,
                "turn": self.turn, "speed_step": self.speed_step,
                "retrace": self.retrace, "events": self.events}
        if self.cause:
            wire["cause"] = self.cause
        return wire

    @classmethod
    def from_wire(cls, payload: bytes | dict) -> Act:
        d = _as_map(payload)
        act = _fast_act(d)
        return act if act is not None else cls.checked(d)

    @classmethod
    def checked(cls, d: dict) -> Act:
        """A decoded map checked field by field (what :meth:`from_wire` falls back to)."""
        events = _get(d, "events")
        if not isinstance(events, list) or len(events) > MAX_ACT_EVENTS \
                or any(type(e) is not str or e not in BRAIN_EVENTS for e in events) \
                or len(set(events)) != len(events):
            raise ProtocolError(f"field 'events' must list each of {BRAIN_EVENTS} at most once")
        cause = d.get("cause", "")
        if cause != "" and (cause not in MONOTONY_CAUSES or MONOTONY not in events):
            raise ProtocolError(f"field 'cause' must be one of {MONOTONY_CAUSES}, "
                                "and only with a monotony event")
        return cls(tick=_int(d, "tick", 0), robot=_int(d, "robot", 0),
                   turn=_float(d, "turn"), speed_step=_int(d, "speed_step"),
                   retrace=_int(d, "retrace"), events=list(events), cause=cause)


def _fast_act(d: dict) -> Act | None:
    """The Act of the shape every robot sends (exact ints, a float turn, no events), checked in
    a few C-level calls; None for anything else, which :meth:`Act.checked` then accepts or
    refuses with the reason. Accepts a subset of what those checks accept, with the same
    values (the world's per-act handling, 50 a tick at 50 robots)."""
    try:
        tick, robot, turn = d["tick"], d["robot"], d["turn"]
        speed_step, retrace, events = d["speed_step"], d["retrace"], d["events"]
    except KeyError:
        return None
    if not (_INT.issuperset(map(type, (tick, robot, speed_step, retrace))) and type(turn) is float
            and tick >= 0 and robot >= 0 and events == [] and math.isfinite(turn)
            and "cause" not in d):
        return None
    return Act(tick=tick, robot=robot, turn=turn, speed_step=speed_step, retrace=retrace,
               events=[])


@dataclass(slots=True)
class ActRefused:
    """World -> robot (``robot/<id>/error``, 1.5): an Act of this robot was refused, and why.
    ``tick`` is the tick the world is playing; ``reason`` one of :data:`ACT_REFUSALS`, and
    ``detail`` says what was wrong. A refused Act counts as not sent: the robot may send a
    corrected one for the same tick."""

    tick: int
    robot: int
    reason: str
    detail: str

    def to_wire(self) -> dict:
        return {"v": PROTOCOL_VERSION, "tick": self.tick, "robot": self.robot,
                "reason": self.reason, "error": self.detail}

    @classmethod
    def from_wire(cls, payload: bytes | dict) -> ActRefused:
        d = _as_map(payload)
        return cls(tick=_int(d, "tick", 0), robot=_int(d, "robot", 0),
                   reason=_str(d, "reason", ACT_REFUSALS), detail=_str(d, "error"))


# Why the world refuses an Act (summary.json: act_refusals): "malformed" (not a valid Act:
# the detail names the field), "wrong_key" (its robot is not the key's), "unknown_robot" (not
# in the world), "wrong_tick" (not the tick being played), "duplicate" (a second Act of the
# tick).
ACT_REFUSALS = ("malformed", "wrong_key", "unknown_robot", "wrong_tick", "duplicate")


@dataclass(slots=True)
class WorldTick:
    """World -> store (``world/tick``, 1.5): the tick the world is playing. The store refuses
    reads and deposits for later ticks (the world's batched read says the same)."""

    tick: int

    def to_wire(self) -> dict:
        return {"v": PROTOCOL_VERSION, "tick": self.tick}

    @classmethod
    def from_wire(cls, payload: bytes | dict) -> WorldTick:
        return cls(tick=_int(_as_map(payload), "tick", 0))


@dataclass(slots=True)
class PheromoneQuery:
    """Robot -> store (query on ``pheromone/read``): the pheromone sensor at (x, y) for ``tick``."""

    tick: int
    robot: int
    x: float
    y: float

    def to_wire(self) -> dict:
        return {"v": PROTOCOL_VERSION, "tick": self.tick, "robot": self.robot,
                "x": self.x, "y": self.y}

    @classmethod
    def from_wire(cls, payload: bytes | dict) -> PheromoneQuery:
        d = _as_map(payload)
        return cls(tick=_int(d, "tick", 0), robot=_int(d, "robot", 0),
                   x=_float(d, "x"), y=_float(d, "y"))


@dataclass(slots=True)
class PheromoneReading:
    """Store -> robot (reply): type and integer concentration of the cell under (x, y)."""

    tick: int
    kind: str
    concentration: int

    def to_wire(self) -> dict:
        return {"v": PROTOCOL_VERSION, "tick": self.tick, "kind": self.kind,
                "concentration": self.concentration}

    @classmethod
    def from_wire(cls, payload: bytes | dict) -> PheromoneReading:
        d = _as_map(payload)
        return cls(tick=_int(d, "tick", 0), kind=_str(d, "kind", PHEROMONE_KINDS),
                   concentration=_int(d, "concentration", 0, 255))


@dataclass(slots=True)
class PheromoneBatchQuery:
    """World -> store (query on ``pheromone/read_all``, 1.2): every robot's sensor of ``tick``
    at once, ``robots[i]`` at (``x[i]``, ``y[i]``)."""

    tick: int
    robots: list[int]
    x: list[float]
    y: list[float]

    def to_wire(self) -> dict:
        return {"v": PROTOCOL_VERSION, "tick": self.tick, "robots": self.robots,
                "x": self.x, "y": self.y}

    @classmethod
    def from_wire(cls, payload: bytes | dict) -> PheromoneBatchQuery:
        d = _as_map(payload)
        robots, xs, ys = _get(d, "robots"), _get(d, "x"), _get(d, "y")
        if not all(isinstance(v, list) for v in (robots, xs, ys)) \
                or not len(robots) == len(xs) == len(ys) or len(robots) > MAX_BATCH_ROBOTS:
            raise ProtocolError(f"'robots', 'x' and 'y' must be lists of one length "
                                f"(at most {MAX_BATCH_ROBOTS})")
        tick = _int(d, "tick", 0)
        # The shape the world sends (exact ints and finite floats), checked in a few C-level
        # calls per list; anything else gets the checks one by one below, which accept a
        # superset of it with the same values, or say what is wrong.
        if _INT.issuperset(map(type, robots)) and _FLOAT.issuperset(map(type, xs)) \
                and _FLOAT.issuperset(map(type, ys)) and (not robots or min(robots) >= 0) \
                and math.isfinite(sum(xs)) and math.isfinite(sum(ys)):
            return cls(tick=tick, robots=robots, x=xs, y=ys)
        for rid in robots:
            if isinstance(rid, bool) or not isinstance(rid, int) or rid < 0:
                raise ProtocolError(f"robot ids must be integers >= 0, got {rid!r}")
        return cls(tick=tick, robots=list(robots),
                   x=[_num(v, "x") for v in xs], y=[_num(v, "y") for v in ys])


@dataclass(slots=True)
class PheromoneBatchReading:
    """Store -> world (reply, 1.2): ``kinds[i]`` and ``concentrations[i]`` for ``robots[i]``."""

    tick: int
    kinds: list[str]
    concentrations: list[int]

    def to_wire(self) -> dict:
        return {"v": PROTOCOL_VERSION, "tick": self.tick, "kinds": self.kinds,
                "concentrations": self.concentrations}

    @classmethod
    def from_wire(cls, payload: bytes | dict) -> PheromoneBatchReading:
        d = _as_map(payload)
        kinds, conc = _get(d, "kinds"), _get(d, "concentrations")
        if not isinstance(kinds, list) or not isinstance(conc, list) or len(kinds) != len(conc):
            raise ProtocolError("'kinds' and 'concentrations' must be lists of one length")
        if any(k not in PHEROMONE_KINDS for k in kinds) or any(
                isinstance(c, bool) or not isinstance(c, int) or not 0 <= c <= 255 for c in conc):
            raise ProtocolError("kinds must be pheromone kinds, concentrations in [0, 255]")
        return cls(tick=_int(d, "tick", 0), kinds=list(kinds), concentrations=list(conc))


@dataclass(slots=True)
class Deposit:
    """Robot -> store (query on ``pheromone/deposit``): one marking action.

    Every distinct cell under ``points`` receives one deposit of ``kind``;
    ``seq`` numbers a robot's deposits from 0 so a resent batch is recognised.
    """

    tick: int
    robot: int
    seq: int
    kind: str
    points: list[tuple[float, float]]

    def to_wire(self) -> dict:
        return {"v": PROTOCOL_VERSION, "tick": self.tick, "robot": self.robot,
                "seq": self.seq, "kind": self.kind,
                "points": [[float(x), float(y)] for x, y in self.points]}

    @classmethod
    def from_wire(cls, payload: bytes | dict) -> Deposit:
        d = _as_map(payload)
        raw = _get(d, "points")
        if not isinstance(raw, list) or len(raw) > MAX_DEPOSIT_POINTS:
            raise ProtocolError(f"field 'points' must be a list of at most "
                                f"{MAX_DEPOSIT_POINTS} [x, y] pairs")
        points = []
        for p in raw:
            if not isinstance(p, (list, tuple)) or len(p) != 2:
                raise ProtocolError("each point must be an [x, y] pair")
            points.append((_num(p[0], "points.x"), _num(p[1], "points.y")))
        return cls(tick=_int(d, "tick", 0), robot=_int(d, "robot", 0), seq=_int(d, "seq", 0),
                   kind=_str(d, "kind", (ATTRACTIVE, REPULSIVE)), points=points)


@dataclass(slots=True)
class DepositAck:
    """Store -> robot (reply to a deposit): the batch is applied (or was already)."""

    robot: int
    seq: int
    cells: int
    duplicate: bool = False

    def to_wire(self) -> dict:
        return {"v": PROTOCOL_VERSION, "robot": self.robot, "seq": self.seq,
                "cells": self.cells, "duplicate": self.duplicate}

    @classmethod
    def from_wire(cls, payload: bytes | dict) -> DepositAck:
        d = _as_map(payload)
        return cls(robot=_int(d, "robot", 0), seq=_int(d, "seq", 0),
                   cells=_int(d, "cells", 0), duplicate=_bool(d, "duplicate"))


@dataclass(slots=True)
class Status:
    """World -> anyone (``world/status``): progress, published periodically and at the end."""

    tick: int
    ticks: int
    state: str  # "waiting" | "running" | "finished"
    ticks_per_s: float
    robots: list[int]
    totals: dict[str, int]

    def to_wire(self) -> dict:
        return {"v": PROTOCOL_VERSION, "tick": self.tick, "ticks": self.ticks,
                "state": self.state, "ticks_per_s": self.ticks_per_s,
                "robots": self.robots, "totals": self.totals}

    @classmethod
    def from_wire(cls, payload: bytes | dict) -> Status:
        d = _as_map(payload)
        robots = _get(d, "robots")
        totals = _get(d, "totals")
        if not isinstance(robots, list) or not isinstance(totals, dict):
            raise ProtocolError("'robots' must be a list and 'totals' a map")
        return cls(tick=_int(d, "tick", 0), ticks=_int(d, "ticks", 0),
                   state=_str(d, "state", ("waiting", "running", "finished")),
                   ticks_per_s=_float(d, "ticks_per_s"), robots=list(robots),
                   totals=dict(totals))


CONTROL_COMMANDS = ("stop", "pause", "resume")


def decode_control(payload: bytes | dict) -> str:
    """``world/control``: ``{"v": 1, "command": "stop"}`` ends the run after the current tick;
    ``"pause"`` holds the world between two ticks until ``"resume"`` (protocol 1.1)."""
    return _str(_as_map(payload), "command", CONTROL_COMMANDS)


def encode_control(command: str) -> bytes:
    return pack({"v": PROTOCOL_VERSION, "command": command})


@dataclass(slots=True)
class ScenePose:
    """One robot of a :class:`Scene`: where it is and which target it is after."""

    robot: int
    x: float
    y: float
    heading: float
    speed: float
    target: int

    def to_wire(self) -> dict:
        return {"robot": self.robot, "x": self.x, "y": self.y, "heading": self.heading,
                "speed": self.speed, "target": self.target}

    @classmethod
    def from_wire(cls, d: Any) -> ScenePose:
        if not isinstance(d, dict):
            raise ProtocolError("a scene robot must be a map")
        return cls(robot=_int(d, "robot", 0), x=_float(d, "x"), y=_float(d, "y"),
                   heading=_float(d, "heading"), speed=_float(d, "speed"),
                   target=_int(d, "target", 0))


@dataclass(slots=True)
class Scene:
    """World -> viewers (``world/scene``, protocol 1.1): the poses of every robot present and
    every robot's counters, published every few ticks and answered as a query."""

    tick: int
    ticks: int
    state: str  # as Status.state
    paused: bool
    robots: list[ScenePose]
    per_robot: list[dict]  # summary.json's per_robot rows, robots that left included
    totals: dict

    def to_wire(self) -> dict:
        return {"v": PROTOCOL_VERSION, "tick": self.tick, "ticks": self.ticks,
                "state": self.state, "paused": self.paused,
                "robots": [r.to_wire() for r in self.robots],
                "per_robot": self.per_robot, "totals": self.totals}

    @classmethod
    def from_wire(cls, payload: bytes | dict) -> Scene:
        d = _as_map(payload)
        robots, per_robot, totals = _get(d, "robots"), _get(d, "per_robot"), _get(d, "totals")
        if not isinstance(robots, list) or not isinstance(per_robot, list) \
                or not all(isinstance(r, dict) for r in per_robot) \
                or not isinstance(totals, dict):
            raise ProtocolError("'robots' and 'per_robot' must be lists, 'totals' a map")
        return cls(tick=_int(d, "tick", 0), ticks=_int(d, "ticks", 0),
                   state=_str(d, "state", ("waiting", "running", "finished")),
                   paused=_bool(d, "paused"),
                   robots=[ScenePose.from_wire(r) for r in robots],
                   per_robot=list(per_robot), totals=dict(totals))


def decode_map(payload: bytes | dict) -> dict:
    """A versioned map with no fixed schema (``world/info``, ``pheromone/field``)."""
    return _as_map(payload)


def encode(message: Any) -> bytes:
    return pack(message.to_wire())
