"""The antnav wire protocol: key expressions and message schemas, version 1.

This module is the single source of truth for what travels between processes;
``docs/PROTOCOL.md`` documents the same content for implementers in other
languages. Every payload is a msgpack map carrying ``"v": PROTOCOL_VERSION``.

Decoding is strict: a payload that is not valid msgpack, is not a map, has the
wrong version, misses a field, has a field of the wrong type, or carries a
non-finite number raises :class:`ProtocolError` with a reason. Receivers count
and log those rejections; they never crash on them. Each message is declared once
(below); antnav/schema.py derives its decoder (msgspec), its encoding, its table in
docs/PROTOCOL.md and its JSON schema from that declaration.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Annotated, Any, Literal

import msgpack
import msgspec
from msgspec import Meta

from .schema import declare, finite, wire
from .schema import reason as schema_reason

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
# Envelope: msgpack, a map, this version. Messages are checked by their declarations below.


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
# Messages: each declared once. The field annotations (type, msgspec constraints, and the
# ``wire`` spec: optional or required on the wire, a one-line meaning) are the schema that
# decoding, docs/PROTOCOL.md's field tables and the recordings' JSON schemas come from
# (antnav/schema.py). Constructor defaults are Python's convenience: a field may be left out
# on the wire only when its spec says ``optional``.

_DECODE_ERRORS = (msgspec.ValidationError, msgspec.DecodeError)


def message(versioned: bool = True, post: Callable[[Any], None] | None = None):
    """Makes the dataclass below a message: ``from_wire`` (checked against its declaration),
    ``to_wire`` (its map), ``__wire__`` (the declaration, for docs and schemas). ``post``
    checks what one field's type cannot say (rules across fields); it raises
    ProtocolError."""

    def wrap(cls):
        spec = declare(cls, version=PROTOCOL_VERSION, versioned=versioned, post=post)
        decode, convert = spec.decoder.decode, spec.convert

        def from_wire(kind, payload: bytes | dict):
            if isinstance(payload, dict):
                try:
                    payload = pack(payload)
                except Exception as exc:  # not something msgpack can carry
                    raise ProtocolError(f"not msgpack: {exc}") from None
            try:
                return convert(decode(payload))
            except _DECODE_ERRORS as exc:
                if versioned:
                    _as_map(payload)  # not msgpack, not a map, another version: say that
                raise ProtocolError(schema_reason(exc)) from None

        from_wire.__doc__ = (f"The {cls.__name__} of a payload (msgpack bytes or a decoded "
                             "map); ProtocolError says what is wrong with any other.")
        cls.__wire__ = spec
        cls.from_wire = classmethod(from_wire)
        cls.to_wire = spec.encode
        return cls

    return wrap


IR_MAX = 1023
LIGHT_MAX = 500
# One reading of each sensor type, in the Sense's sensor order (docs/PROTOCOL.md).
IrReadings = Annotated[list[Annotated[int, Meta(ge=0, le=IR_MAX)]], Meta(min_length=8,
                                                                           max_length=8)]
LightReadings = Annotated[list[Annotated[int, Meta(ge=0, le=LIGHT_MAX)]],
                          Meta(min_length=8, max_length=8)]
Kind = Literal["none", "attractive", "repulsive"]  # PHEROMONE_KINDS
Concentration = Annotated[int, Meta(ge=0, le=255)]
FiniteNumber = Annotated[float, finite()]
State = Literal["waiting", "running", "finished"]


@message(versioned=False)
@dataclass(slots=True)
class Event:
    """Something the world detected after the last movement.

    ``ir`` and ``light`` are the readings at the instant of the event (for a
    capture, the light of the target just captured). ``other`` is the other
    robot of a contact, -1 otherwise.
    """

    kind: Annotated[Literal["collision", "capture", "contact"], wire(
        "`collision`: with a wall or obstacle; `capture`: of the current target, after which "
        "the Sense's `target` has advanced; `contact`: with another robot, which is not a "
        "collision")]
    ir: Annotated[IrReadings, wire("the proximity readings at the instant of the event")]
    light: Annotated[LightReadings, wire(
        "the light readings at the instant of the event (for a capture, of the target just "
        "captured)")]
    target: Annotated[int, wire("the captured target's index, else −1", ge=-1)] = -1
    other: Annotated[int, wire("the other robot of a contact, else −1", ge=-1)] = -1


@message(versioned=False)
@dataclass(slots=True)
class SenseReading:
    """The pheromone reading a Sense brings (1.2): a PheromoneReading without ``tick``, which
    is the Sense's. A decoded Sense holds it as a :class:`PheromoneReading`."""

    kind: Annotated[Kind, wire("the type of the cell under the robot")]
    concentration: Annotated[Concentration, wire("its concentration, 0..σmax")]


def _sense_reading(sense: Sense) -> None:
    r = sense.reading
    if r is not None:
        sense.reading = PheromoneReading(tick=sense.tick, kind=r.kind,
                                         concentration=r.concentration)


@message(post=_sense_reading)
@dataclass(slots=True)
class Sense:
    """World -> robot, once per tick: what the body feels at the start of ``tick``."""

    tick: Annotated[int, wire("the tick this reading opens", ge=0)]
    robot: Annotated[int, wire("the addressee (must equal the id in the key)", ge=0)]
    ir: Annotated[IrReadings, wire(
        f"proximity sensors 0..7 (0..`ir_max`, {IR_MAX}): 0 = left (90°), 1 = 45° left, "
        "2 = 10° left, 3 = 10° right, 4 = 45° right, 5 = right (90°), 6 and 7 rear; "
        f"0 = nothing within range, {IR_MAX} = touching")]
    light: Annotated[LightReadings, wire(
        f"light sensors (0..`light_max`, {LIGHT_MAX}), same directions, reading only this "
        "robot's **current** target")]
    x: Annotated[float, wire("position of the centre", finite=True)]
    y: Annotated[float, wire("position of the centre", finite=True)]
    heading: Annotated[float, wire("heading, in [0, 360)", finite=True)]
    speed: Annotated[float, wire("current speed, d.u. per tick", finite=True)]
    target: Annotated[int, wire("index of the current target in the scenario's capture order",
                                ge=0)]
    events: Annotated[list[Event], wire("what the last movement caused (empty most ticks)")] \
        = field(default_factory=list)
    # (1.2) The pheromone reading of this tick, when the world fetched it for the robot;
    # absent: the robot asks pheromone/read itself. Decoded as a PheromoneReading.
    reading: Annotated[SenseReading | None, wire(
        "the pheromone reading of this tick, when the world fetched it; absent: ask "
        "`robot/<id>/read`", optional=True, since="1.2")] = None


# Why the brain declared monotony (1.4): no capture for long, or turning in circles.
MonotonyCause = Literal["", "timeout", "circling"]


def _act_rules(act: Act) -> None:
    if act.cause and MONOTONY not in act.events:
        raise ProtocolError("field 'cause' must be one of "
                            f"{MONOTONY_CAUSES}, and only with a monotony event")


@message(post=_act_rules)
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

    tick: Annotated[int, wire("must equal the tick of the Sense it answers", ge=0)]
    robot: Annotated[int, wire("the sender (must equal the id in the key)", ge=0)]
    turn: Annotated[float, wire(
        "direction adjustment in degrees, + clockwise; applied within [−15, 15]", finite=True)]
    speed_step: Annotated[int, wire(
        "−1 slow down, 0 keep, +1 speed up by one step (0.5 d.u./tick; speed stays in "
        "0.5..4); applied within −1..1")]
    retrace: Annotated[int, wire(
        "undo this many of the body's last movements, backwards, before turning; applied "
        "within 0..10; a body that retraced does not move forward this tick (one with no "
        "movement left to undo moves as usual). How depends on the world's `retrace_mode` "
        "(in WorldInfo `config.retrace_mode`; see below)")] = 0
    events: Annotated[list[Literal["monotony"]], wire(
        "brain-side events of this tick: `[]` or `[\"monotony\"]`",
        max_length=len(BRAIN_EVENTS), unique=True)] = field(default_factory=list)
    cause: Annotated[MonotonyCause, wire(
        "only with a `\"monotony\"` event: why — `\"timeout\"` (no capture for the brain's "
        "monotony period) or `\"circling\"` (its turns over a window summed past a "
        "threshold); the world counts both in `monotony_timeout` / `monotony_circling`. "
        "Absent or `\"\"` otherwise", optional=True, since="1.4")] = ""


# Why the world refuses an Act (summary.json: act_refusals): "malformed" (not a valid Act:
# the detail names the field), "wrong_key" (its robot is not the key's), "unknown_robot" (not
# in the world), "wrong_tick" (not the tick being played), "duplicate" (a second Act of the
# tick).
ACT_REFUSALS = ("malformed", "wrong_key", "unknown_robot", "wrong_tick", "duplicate")


@message()
@dataclass(slots=True)
class ActRefused:
    """World -> robot (``robot/<id>/error``, 1.5): an Act of this robot was refused, and why.
    ``tick`` is the tick the world is playing; ``reason`` one of :data:`ACT_REFUSALS`, and
    ``detail`` says what was wrong. A refused Act counts as not sent: the robot may send a
    corrected one for the same tick."""

    tick: Annotated[int, wire("the tick the world is playing", ge=0)]
    robot: Annotated[int, wire("the robot of the key the Act came on", ge=0)]
    reason: Annotated[Literal[ACT_REFUSALS], wire("why (see Act above)")]  # type: ignore[valid-type]
    detail: Annotated[str, wire(
        "what was wrong, e.g. `` field 'speed_step': expected `int`, got `float` ``",
        name="error")]


@message()
@dataclass(slots=True)
class WorldTick:
    """World -> store (``world/tick``, 1.5): the tick the world is playing. The store refuses
    reads and deposits for later ticks (the world's batched read says the same)."""

    tick: Annotated[int, wire("the tick the world plays", ge=0)]


@message()
@dataclass(slots=True)
class PheromoneQuery:
    """Robot -> store (query on ``pheromone/read``): the pheromone sensor at (x, y) for ``tick``."""

    tick: Annotated[int, wire("the tick of the Sense being answered", ge=0)]
    robot: Annotated[int, wire("the robot asking (must equal the key's id)", ge=0)]
    x: Annotated[float, wire("where its sensor is", finite=True)]
    y: Annotated[float, wire("where its sensor is", finite=True)]


@message()
@dataclass(slots=True)
class PheromoneReading:
    """Store -> robot (reply): type and integer concentration of the cell under (x, y)."""

    tick: Annotated[int, wire("the query's tick", ge=0)]
    kind: Annotated[Kind, wire("the type of the cell under (x, y)")]
    concentration: Annotated[Concentration, wire("its concentration, 0..σmax (40)")]


def _one_length(*names: str) -> Callable[[Any], None]:
    quoted = ", ".join(f"'{n}'" for n in names)

    def check(message: Any) -> None:
        if len({len(getattr(message, n)) for n in names}) != 1:
            raise ProtocolError(f"{quoted} must be lists of one length")

    return check


@message(post=_one_length("robots", "x", "y"))
@dataclass(slots=True)
class PheromoneBatchQuery:
    """World -> store (query on ``pheromone/read_all``, 1.2): every robot's sensor of ``tick``
    at once, ``robots[i]`` at (``x[i]``, ``y[i]``)."""

    tick: Annotated[int, wire("the tick the world is about to play", ge=0)]
    robots: Annotated[list[Annotated[int, Meta(ge=0)]], wire(
        "the robots, in the order of the reply", max_length=MAX_BATCH_ROBOTS)]
    x: Annotated[list[FiniteNumber], wire("`x[i]`: where robot `robots[i]`'s sensor is",
                                          max_length=MAX_BATCH_ROBOTS)]
    y: Annotated[list[FiniteNumber], wire("`y[i]`: where robot `robots[i]`'s sensor is",
                                          max_length=MAX_BATCH_ROBOTS)]


@message(post=_one_length("kinds", "concentrations"))
@dataclass(slots=True)
class PheromoneBatchReading:
    """Store -> world (reply, 1.2): ``kinds[i]`` and ``concentrations[i]`` for ``robots[i]``."""

    tick: Annotated[int, wire("the query's tick", ge=0)]
    kinds: Annotated[list[Kind], wire("`kinds[i]`: the type of robot `robots[i]`'s cell")]
    concentrations: Annotated[list[Concentration], wire("`concentrations[i]`: its "
                                                        "concentration")]


def _points_to_wire(points: list[tuple[float, float]]) -> list[list[float]]:
    return [[float(x), float(y)] for x, y in points]


@message()
@dataclass(slots=True)
class Deposit:
    """Robot -> store (query on ``robot/<id>/deposit``): one marking action.

    Every distinct cell under ``points`` receives one deposit of ``kind``;
    ``seq`` numbers a robot's deposits from 0 so a resent batch is recognised.
    """

    tick: Annotated[int, wire("the tick of the Sense being answered", ge=0)]
    robot: Annotated[int, wire("the robot depositing (must equal the key's id)", ge=0)]
    seq: Annotated[int, wire("numbers the robot's batches from 0 upwards; a resent batch "
                             "keeps its number", ge=0)]
    kind: Annotated[Literal["attractive", "repulsive"], wire("what to deposit")]
    points: Annotated[list[tuple[FiniteNumber, FiniteNumber]], wire(
        "`[x, y]` points: every distinct cell under them receives one deposit",
        max_length=MAX_DEPOSIT_POINTS, encode=_points_to_wire)]


@message()
@dataclass(slots=True)
class DepositAck:
    """Store -> robot (reply to a deposit): the batch is applied (or was already)."""

    robot: Annotated[int, wire("the deposit's robot", ge=0)]
    seq: Annotated[int, wire("the deposit's seq", ge=0)]
    cells: Annotated[int, wire("distinct cells in the batch", ge=0)]
    duplicate: Annotated[bool, wire("true when this `(robot, seq)` had already been applied "
                                    "(a resent batch is never applied twice)")] = False


@message()
@dataclass(slots=True)
class Status:
    """World -> anyone (``world/status``): progress, published periodically and at the end."""

    tick: Annotated[int, wire("the tick being played", ge=0)]
    ticks: Annotated[int, wire("ticks the run lasts", ge=0)]
    state: Annotated[State, wire("`waiting` (for robots), `running` or `finished`")]
    ticks_per_s: Annotated[float, wire("the world's speed so far", finite=True)]
    robots: Annotated[list, wire("ids of the robots present")]
    totals: Annotated[dict, wire("counter names to ints, as summary.json's totals")]


CONTROL_COMMANDS = ("stop", "pause", "resume")


@message()
@dataclass(slots=True)
class Control:
    """Launcher or viewer -> world (``world/control``)."""

    command: Annotated[Literal[CONTROL_COMMANDS], wire(  # type: ignore[valid-type]
        "`stop`: finish after the current tick; `pause` (1.1): hold between two ticks until "
        "`resume`")]


def decode_control(payload: bytes | dict) -> str:
    """``world/control``: ``{"v": 1, "command": "stop"}`` ends the run after the current tick;
    ``"pause"`` holds the world between two ticks until ``"resume"`` (protocol 1.1)."""
    return Control.from_wire(payload).command


def encode_control(command: str) -> bytes:
    return encode(Control(command))


@message(versioned=False)
@dataclass(slots=True)
class ScenePose:
    """One robot of a :class:`Scene`: where it is and which target it is after."""

    robot: Annotated[int, wire("the robot", ge=0)]
    x: Annotated[float, wire("position of the centre", finite=True)]
    y: Annotated[float, wire("position of the centre", finite=True)]
    heading: Annotated[float, wire("heading, in [0, 360)", finite=True)]
    speed: Annotated[float, wire("speed, d.u. per tick", finite=True)]
    target: Annotated[int, wire("index of its current target", ge=0)]


@message()
@dataclass(slots=True)
class Scene:
    """World -> viewers (``world/scene``, protocol 1.1): the poses of every robot present and
    every robot's counters, published every few ticks and answered as a query."""

    tick: Annotated[int, wire("the tick whose Senses carry these poses", ge=0)]
    ticks: Annotated[int, wire("ticks the run lasts", ge=0)]
    state: Annotated[State, wire("as in Status")]
    paused: Annotated[bool, wire("whether a `pause` holds the world")]
    robots: Annotated[list[ScenePose], wire("every robot present")]
    per_robot: Annotated[list[dict], wire(
        "summary.json's `per_robot` rows, robots that left included")]
    totals: Annotated[dict, wire("summary.json's `totals`")]


def decode_map(payload: bytes | dict) -> dict:
    """A versioned map with no fixed schema (``world/info``, ``pheromone/field``)."""
    return _as_map(payload)


def encode(message: Any) -> bytes:
    return pack(message.to_wire())


# Every declared message, in the order docs/PROTOCOL.md presents them.
DECLARED = (Sense, Event, SenseReading, Act, ActRefused, WorldTick, PheromoneQuery,
            PheromoneReading, PheromoneBatchQuery, PheromoneBatchReading, Deposit, DepositAck,
            Status, Control, Scene, ScenePose)
