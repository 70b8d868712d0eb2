"""The antnav wire protocol: key expressions and message schemas, version 1.

This module is the single source of truth for what travels between processes;
``docs/PROTOCOL.md`` documents the same content for implementers in other
languages. Every payload is a msgpack map carrying ``"v": PROTOCOL_VERSION``.

Each message is a :class:`msgspec.Struct`, declared once below: its field types and
``Meta`` constraints are what msgspec checks when it decodes (in C), a field with a default
is one a peer may leave out (and is left out at its default when encoding), and the
``Meta`` descriptions are the meanings docs/PROTOCOL.md shows (its field tables and the
recordings' JSON schemas are generated from these classes by antnav/protocol_docs.py).

Decoding is strict: a payload that is not valid msgpack, is not a map, has the wrong
version, misses a field, has a field of the wrong type, or carries a non-finite number
raises :class:`ProtocolError` with a reason that names the field. Receivers count and log
those rejections; they never crash on them.
"""

from __future__ import annotations

import functools
import math
import re
import sys
from typing import Annotated, Any, ClassVar, Literal, Self, get_args

import msgpack
import msgspec
import msgspec.inspect as mi
from msgspec import UNSET, Meta, UnsetType

PROTOCOL_VERSION = 1
# The minor revision, which world/info announces as ``minor``: a revision only adds what old
# peers may ignore (new keys, new optional fields). docs/PROTOCOL.md, "Changelog", lists what
# each one added; raise this with an entry there (tests/test_schema.py holds the two equal).
PROTOCOL_MINOR = 8
PREFIX = f"antnav/v{PROTOCOL_VERSION}"

# Every enumeration is written once, as the Literal the messages use; the tuples of its
# values (and the names of single values) are read from it.
DepositKind = Literal["attractive", "repulsive"]
Kind = Literal["none", DepositKind]  # the pheromone kinds as they appear on the wire
PHEROMONE_KINDS: tuple[Kind, ...] = get_args(Kind)
DEPOSIT_KINDS: tuple[DepositKind, ...] = get_args(DepositKind)  # PHEROMONE_KINDS[1:]
NONE = PHEROMONE_KINDS[0]
ATTRACTIVE, REPULSIVE = DEPOSIT_KINDS
# Events the world reports in a sense message, and the one the brain reports back.
WorldEvent = Literal["collision", "capture", "contact"]
WORLD_EVENTS: tuple[WorldEvent, ...] = get_args(WorldEvent)
COLLISION, CAPTURE, CONTACT = WORLD_EVENTS
BrainEvent = Literal["monotony"]
BRAIN_EVENTS: tuple[BrainEvent, ...] = get_args(BrainEvent)
(MONOTONY,) = BRAIN_EVENTS
# Why the brain declared monotony: no capture for long, or turning in circles.
MonotonyCause = Literal["timeout", "circling"]
MONOTONY_CAUSES: tuple[MonotonyCause, ...] = get_args(MonotonyCause)
# Why the world refuses an Act (summary.json: act_refusals): "malformed" (not a valid Act:
# the detail names the field), "wrong_key" (its robot is not the key's), "unknown_robot" (not
# in the world), "wrong_tick" (not the tick being played), "duplicate" (a second Act of the
# tick).
ActRefusal = Literal["malformed", "wrong_key", "unknown_robot", "wrong_tick", "duplicate"]
ACT_REFUSALS: tuple[ActRefusal, ...] = get_args(ActRefusal)
ControlCommand = Literal["stop", "pause", "resume"]
CONTROL_COMMANDS: tuple[ControlCommand, ...] = get_args(ControlCommand)
State = Literal["waiting", "running", "finished"]

MAX_DEPOSIT_POINTS = 100_000
MAX_BATCH_ROBOTS = 100_000
# An Act's events: each brain event at most once a tick (the world counts one per Act).
MAX_ACT_EVENTS = len(BRAIN_EVENTS)
_NAMESPACE = re.compile(r"[A-Za-z0-9_-]+(/[A-Za-z0-9_-]+)*")


class ProtocolError(ValueError):
    """A payload that does not follow this protocol; the message says why."""


# Why a well-formed request for a tick was refused, as the ``code`` of its error reply:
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

    def leave(self, robot: int | str) -> str:
        return f"{self.root}/robot/{robot}/leave"

    @property
    def leave_all(self) -> str:
        return f"{self.root}/robot/*/leave"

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
        """Every robot's reading of one tick in one query (the world asks it)."""
        return f"{self.root}/pheromone/read_all"

    def read(self, robot: int | str) -> str:
        """Robot ``robot``'s pheromone reads: the store checks the body's robot against
        the key, and access control can give each robot its own."""
        return f"{self.root}/robot/{robot}/read"

    @property
    def read_all_robots(self) -> str:
        """Every robot's read key (the store's queryable)."""
        return f"{self.root}/robot/*/read"

    def error(self, robot: int | str) -> str:
        """Where the world tells robot ``robot`` why it refused one of its Acts."""
        return f"{self.root}/robot/{robot}/error"

    @property
    def world_tick(self) -> str:
        """The tick the world is playing, put when its Senses go out without batched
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
        """The shared deposit key, still answered for robots that use it (deprecated); no
        per-robot access rule can cover it, so ``--secure`` denies it."""
        return f"{self.root}/pheromone/deposit"

    @property
    def pheromone_field(self) -> str:
        return f"{self.root}/pheromone/field"

    def size_limits(self) -> list[tuple[str, tuple[str, ...], int]]:
        """The largest payload the hub lets in on each key: (key expression, message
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
# Envelope: msgpack, a map, this version.


def _unpack(payload: bytes) -> Any:
    try:
        return msgpack.unpackb(bytes(payload), raw=False, strict_map_key=False)
    except Exception as exc:  # msgpack raises several unrelated types
        raise ProtocolError(f"not msgpack: {exc.__class__.__name__}: {exc}") from exc


def _as_map(payload: bytes | dict) -> dict:
    obj = payload if isinstance(payload, dict) else _unpack(payload)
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
    """The payload of an error reply: a versioned map with the reason, and the ``code`` of a
    :class:`TickRefused`."""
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


def decode_map(payload: bytes | dict) -> dict:
    """A versioned map with no fixed schema (``world/info``, ``pheromone/field``)."""
    return _as_map(payload)


# ---------------------------------------------------------------------------
# Messages: msgspec Structs. msgspec decodes and checks them; when it refuses a payload,
# :func:`_wrong` finds what is wrong from the same declaration and says it in our words
# (msgspec's messages are English for people, not a format to read).


class Message(msgspec.Struct, omit_defaults=True):
    """A message's fields, as msgspec decodes and encodes them: a field without a default is
    required on the wire; one with a default may be left out, and is left out at its
    default. A map inside another message (an Event, a ScenePose) is a Message; a message
    sent on its own is a :class:`Versioned` one."""

    versioned: ClassVar[bool] = False

    @classmethod
    def from_wire(cls, payload: bytes | dict) -> Self:
        """The message of a payload (msgpack bytes or a decoded map); ProtocolError says what
        is wrong with any other."""
        if isinstance(payload, dict):
            try:
                payload = pack(payload)
            except Exception as exc:  # not something msgpack can carry
                raise ProtocolError(f"not msgpack: {exc}") from None
        decoder = _DECODERS.get(cls) or _DECODERS.setdefault(cls, msgspec.msgpack.Decoder(cls))
        try:
            message = decoder.decode(payload)
            # msgspec takes a map without its tag; we do not. A small map (0x8N) whose first
            # key is "v" (0xa1 "v"), as every one we send, has it; any other is looked through.
            if cls.versioned and not (payload[0] >> 4 == 8 and payload[1:3] == b"\xa1v"):
                _VERSION.decode(payload)
        except (msgspec.ValidationError, msgspec.DecodeError) as exc:
            raise ProtocolError(_refusal(cls, payload, exc)) from None
        reason = message.invalid()
        if reason is not None:
            raise ProtocolError(reason)
        return message

    def to_wire(self) -> dict:
        """This message as the map that goes on the wire."""
        return msgspec.to_builtins(self)

    def invalid(self) -> str | None:
        """What a decoded message breaks that its field types cannot say (a rule across
        fields), or None."""
        return None


class Versioned(Message, tag_field="v", tag=PROTOCOL_VERSION):
    """A message sent on its own: msgspec writes ``"v": 1`` first, and refuses another."""

    versioned: ClassVar[bool] = True


class _Version(msgspec.Struct):
    v: Literal[PROTOCOL_VERSION]  # type: ignore[valid-type]


_VERSION = msgspec.msgpack.Decoder(_Version)
_DECODERS: dict[type, msgspec.msgpack.Decoder] = {}
_ENCODER = msgspec.msgpack.Encoder()


def encode(message: Message) -> bytes:
    return _ENCODER.encode(message)


# Refusal reasons: the first thing wrong with a payload, checked against the declaration.
_FLOAT_MAX = sys.float_info.max
_NAMES = {type(None): "None", bool: "bool", int: "int", float: "float", str: "str",
          bytes: "bytes", list: "array", dict: "object"}
_TYPES = {mi.IntType: (int,), mi.FloatType: (int, float), mi.StrType: (str,),
          mi.BoolType: (bool,), mi.DictType: (dict,), mi.ListType: (list,),
          mi.TupleType: (list,), mi.StructType: (dict,), mi.NoneType: (type(None),)}


def _refusal(cls: type[Message], payload: bytes, exc: Exception) -> str:
    try:  # not msgpack, not a map, another version: the envelope says so
        obj = _as_map(payload) if cls.versioned else _unpack(payload)
    except ProtocolError as err:
        return str(err)
    if not isinstance(obj, dict):
        return f"payload must be a map, got {type(obj).__name__}"
    # Only if our check and msgspec's ever disagreed (a test holds them equal): its words.
    return _wrong(_info(cls), obj, "") or f"not a valid {cls.__name__} ({exc})"


_info = functools.cache(mi.type_info)


def _got(value: Any) -> str:
    return _NAMES.get(type(value), type(value).__name__)


def _wrong(t: mi.Type, value: Any, path: str) -> str | None:
    """What is wrong with ``value`` as a ``t`` at ``path`` (``events[0].ir``), or None."""
    if isinstance(t, mi.Metadata):
        t = t.type
    if isinstance(t, mi.UnionType):  # one that fits will do (type_info leaves UnsetType out)
        reasons = [_wrong(u, value, path) for u in t.types]
        return None if None in reasons else reasons[0]
    where = f"field {path!r}"
    if isinstance(t, mi.LiteralType):
        kinds = tuple({type(v) for v in t.values})
        if type(value) not in kinds:
            return f"{where}: expected `{_NAMES[kinds[0]]}`, got `{_got(value)}`"
        return None if value in t.values else f"{where}: invalid enum value {value!r}"
    expected = _TYPES.get(type(t))
    if expected is not None and type(value) not in expected:
        return f"{where}: expected `{_NAMES[expected[-1]]}`, got `{_got(value)}`"
    if isinstance(t, mi.StructType):
        for key in value:
            if type(key) is not str:
                inside = f" in {where}" if path else ""
                return f"map keys must be strings{inside}: expected `str`, got `{_got(key)}`"
        for f in t.fields:
            at = f"{path}.{f.encode_name}" if path else f.encode_name
            if f.encode_name in value:
                reason = _wrong(f.type, value[f.encode_name], at)
                if reason is not None:
                    return reason
            elif f.required:
                return f"missing field {at!r}"
    elif isinstance(t, (mi.IntType, mi.FloatType)):
        name = "int" if isinstance(t, mi.IntType) else "float"
        if t.ge == -_FLOAT_MAX and not math.isfinite(value):
            return f"{where} must be finite"
        if t.ge is not None and value < t.ge:
            return f"{where}: expected `{name}` >= {t.ge}"
        if t.le is not None and value > t.le:
            return f"{where}: expected `{name}` <= {t.le}"
    elif isinstance(t, mi.TupleType):
        if len(value) != len(t.item_types):
            return f"{where}: expected `array` of length {len(t.item_types)}"
        for i, (item_type, item) in enumerate(zip(t.item_types, value)):
            reason = _wrong(item_type, item, f"{path}[{i}]")
            if reason is not None:
                return reason
    elif isinstance(t, mi.ListType):
        if t.min_length is not None and len(value) < t.min_length:
            return f"{where}: expected `array` of length >= {t.min_length}"
        if t.max_length is not None and len(value) > t.max_length:
            return f"{where}: expected `array` of length <= {t.max_length}"
        for i, item in enumerate(value):
            reason = _wrong(t.item_type, item, f"{path}[{i}]")
            if reason is not None:
                return reason
    return None


# ---------------------------------------------------------------------------
# The messages, in the order docs/PROTOCOL.md presents them. A ``Meta``'s description is the
# meaning its table shows; ``extra={"since": ...}`` the revision that added an optional
# field, which its table shows beside the type (docs/PROTOCOL.md, "Changelog").

IR_MAX = 1023
LIGHT_MAX = 500
# One reading of each sensor type, in the Sense's sensor order (docs/PROTOCOL.md).
IrReadings = Annotated[list[Annotated[int, Meta(ge=0, le=IR_MAX)]],
                       Meta(min_length=8, max_length=8)]
LightReadings = Annotated[list[Annotated[int, Meta(ge=0, le=LIGHT_MAX)]],
                          Meta(min_length=8, max_length=8)]
Concentration = Annotated[int, Meta(ge=0, le=255)]
Count = Annotated[int, Meta(ge=0)]  # ticks, robot ids, sequence numbers, cells
# A finite number, as the range msgspec checks in C: NaN fails both bounds, ±inf one of them
# (an integer is taken as a float).
Finite = Annotated[float, Meta(ge=-_FLOAT_MAX, le=_FLOAT_MAX)]



class Event(Message):
    """Something the world detected after the last movement.

    ``ir`` and ``light`` are the readings at the instant of the event (for a capture, the
    light of the target just captured). ``target`` is the captured target's index and
    ``other`` the other robot of a contact, -1 otherwise.
    """

    kind: Annotated[WorldEvent, Meta(description=(
        "`collision`: with a wall or obstacle; `capture`: of the current target, after which "
        "the Sense's `target` has advanced; `contact`: with another robot, which is not a "
        "collision"))]
    ir: Annotated[IrReadings, Meta(description="the proximity readings at the instant of the "
                                               "event")]
    light: Annotated[LightReadings, Meta(description=(
        "the light readings at the instant of the event (for a capture, of the target just "
        "captured)"))]
    target: Annotated[int, Meta(ge=-1, description="the captured target's index, else −1")]
    other: Annotated[int, Meta(ge=-1, description="the other robot of a contact, else −1")]


class SenseReading(Message):
    """The pheromone reading a Sense brings: a PheromoneReading without ``tick``, which is
    the Sense's."""

    kind: Annotated[Kind, Meta(description="the type of the cell under the robot")]
    concentration: Annotated[Concentration, Meta(description="its concentration, 0..σmax")]


class Sense(Versioned):
    """World -> robot, once per tick: what the body feels at the start of ``tick``."""

    tick: Annotated[Count, Meta(description="the tick this reading opens")]
    robot: Annotated[Count, Meta(description="the addressee (must equal the id in the key)")]
    ir: Annotated[IrReadings, Meta(description=(
        f"proximity sensors 0..7 (0..`ir_max`, {IR_MAX}): 0 = left (90°), 1 = 45° left, "
        "2 = 10° left, 3 = 10° right, 4 = 45° right, 5 = right (90°), 6 and 7 rear; "
        f"0 = nothing within range, {IR_MAX} = touching"))]
    light: Annotated[LightReadings, Meta(description=(
        f"light sensors (0..`light_max`, {LIGHT_MAX}), same directions, reading only this "
        "robot's **current** target"))]
    x: Annotated[Finite, Meta(description="position of the centre")]
    y: Annotated[Finite, Meta(description="position of the centre")]
    heading: Annotated[Finite, Meta(description="heading, in [0, 360)")]
    speed: Annotated[Finite, Meta(description="current speed, d.u. per tick")]
    target: Annotated[Count, Meta(description="index of the current target in the scenario's "
                                              "capture order")]
    events: Annotated[list[Event], Meta(description="what the last movement caused (empty "
                                                    "most ticks)")]
    # Left out when the world did not fetch the reading: the robot asks for it itself.
    reading: Annotated[SenseReading | UnsetType, Meta(description=(
        "the pheromone reading of this tick, when the world fetched it; absent: ask "
        "`robot/<id>/read`"), extra={"since": "1.2"})] = UNSET


class Leave(Versioned):
    """Robot -> world (``robot/<id>/leave``, 1.7): the robot leaves the run for good.

    Sent by a robot told to stop (its operator's Ctrl-C) before it closes its link: a
    lockstep world keeps the seat of a robot whose presence goes without one (a partition
    or a crash is a pause), and frees this one's seat at once instead.
    """

    robot: Annotated[Count, Meta(description="the sender (must equal the id in the key)")]


class Act(Versioned):
    """Robot -> world, once per tick: the actuator command answering ``Sense`` of ``tick``.

    ``turn`` is degrees, positive clockwise, in [-15, 15]; ``speed_step`` is -1
    (slow down one step) or +1 (speed up one step); ``retrace`` is how many of
    the last movements the body undoes, backwards, before anything else (0 for
    none); ``events`` lists brain-side events of this tick (``"monotony"``), and
    ``cause`` (optional: sent only with a monotony event) says why: ``"timeout"``
    or ``"circling"``. Out-of-range numbers are clamped by the world and counted, not
    rejected. :meth:`coast` is the command of a robot that sent none.
    """

    tick: Annotated[Count, Meta(description="must equal the tick of the Sense it answers")]
    robot: Annotated[Count, Meta(description="the sender (must equal the id in the key)")]
    turn: Annotated[Finite, Meta(description=(
        "direction adjustment in degrees, + clockwise; applied within [−15, 15]"))]
    speed_step: Annotated[int, Meta(description=(
        "−1 slow down, 0 keep, +1 speed up by one step (0.5 d.u./tick; speed stays in "
        "0.5..4); applied within −1..1"))]
    retrace: Annotated[int, Meta(description=(
        "undo this many of the body's last movements, backwards, before turning; applied "
        "within 0..10; a body that retraced does not move forward this tick (one with no "
        "movement left to undo moves as usual). How depends on the world's `retrace_mode` "
        "(in WorldInfo `config.retrace_mode`; see below)"))]
    # At most one of each brain event (there is one): a list of at most that many.
    events: Annotated[list[BrainEvent], Meta(max_length=MAX_ACT_EVENTS, description=(
        "brain-side events of this tick: `[]` or `[\"monotony\"]`"))]
    cause: Annotated[Literal["", MonotonyCause], Meta(description=(
        "only with a `\"monotony\"` event: why — `\"timeout\"` (no capture for the brain's "
        "monotony period) or `\"circling\"` (its turns over a window summed past a "
        "threshold); the world counts both in `monotony_timeout` / `monotony_circling`. "
        "Absent or `\"\"` otherwise"), extra={"since": "1.4"})] = ""

    @classmethod
    def coast(cls, tick: int, robot: int) -> Act:
        """What the world applies for a robot with no Act of its own: turn 0, speed kept,
        no retrace."""
        return cls(tick=tick, robot=robot, turn=0.0, speed_step=0, retrace=0, events=[])

    def invalid(self) -> str | None:
        if self.cause and MONOTONY not in self.events:
            return (f"field 'cause' must be one of {MONOTONY_CAUSES}, and only with a "
                    "monotony event")
        return None


class ActRefused(Versioned):
    """World -> robot (``robot/<id>/error``): an Act of this robot was refused, and why.
    ``tick`` is the tick the world is playing; ``reason`` one of :data:`ACT_REFUSALS`, and
    ``detail`` says what was wrong. A refused Act counts as not sent: the robot may send a
    corrected one for the same tick."""

    tick: Annotated[Count, Meta(description="the tick the world is playing")]
    robot: Annotated[Count, Meta(description="the robot of the key the Act came on")]
    reason: Annotated[ActRefusal, Meta(description="why (see Act above)")]
    detail: Annotated[str, Meta(description=(
        "what was wrong, e.g. `` field 'speed_step': expected `int`, got `float` ``"))] = \
        msgspec.field(name="error")


class WorldTick(Versioned):
    """World -> store (``world/tick``): the tick the world is playing. The store refuses
    reads and deposits for later ticks (the world's batched read says the same)."""

    tick: Annotated[Count, Meta(description="the tick the world plays")]


class PheromoneQuery(Versioned):
    """Robot -> store (query on ``robot/<id>/read``): the pheromone sensor at (x, y) for
    ``tick``."""

    tick: Annotated[Count, Meta(description="the tick of the Sense being answered")]
    robot: Annotated[Count, Meta(description="the robot asking (must equal the key's id)")]
    x: Annotated[Finite, Meta(description="where its sensor is")]
    y: Annotated[Finite, Meta(description="where its sensor is")]


class PheromoneReading(Versioned):
    """Store -> robot (reply): type and integer concentration of the cell under (x, y)."""

    tick: Annotated[Count, Meta(description="the query's tick")]
    kind: Annotated[Kind, Meta(description="the type of the cell under (x, y)")]
    concentration: Annotated[Concentration, Meta(description="its concentration, 0..σmax (40)")]


class PheromoneBatchQuery(Versioned):
    """World -> store (query on ``pheromone/read_all``): every robot's sensor of ``tick``
    at once, ``robots[i]`` at (``x[i]``, ``y[i]``)."""

    tick: Annotated[Count, Meta(description="the tick the world is about to play")]
    robots: Annotated[list[Count], Meta(max_length=MAX_BATCH_ROBOTS,
                                        description="the robots, in the order of the reply")]
    x: Annotated[list[Finite], Meta(max_length=MAX_BATCH_ROBOTS,
                                    description="`x[i]`: where robot `robots[i]`'s sensor is")]
    y: Annotated[list[Finite], Meta(max_length=MAX_BATCH_ROBOTS,
                                    description="`y[i]`: where robot `robots[i]`'s sensor is")]

    def invalid(self) -> str | None:
        if len(self.robots) == len(self.x) == len(self.y):
            return None
        return "'robots', 'x', 'y' must be lists of one length"


class PheromoneBatchReading(Versioned):
    """Store -> world (reply): ``kinds[i]`` and ``concentrations[i]`` for ``robots[i]``."""

    tick: Annotated[Count, Meta(description="the query's tick")]
    kinds: Annotated[list[Kind], Meta(description="`kinds[i]`: the type of robot `robots[i]`'s "
                                                  "cell")]
    concentrations: Annotated[list[Concentration], Meta(description="`concentrations[i]`: its "
                                                                    "concentration")]

    def invalid(self) -> str | None:
        if len(self.kinds) == len(self.concentrations):
            return None
        return "'kinds', 'concentrations' must be lists of one length"


class Deposit(Versioned):
    """Robot -> store (query on ``robot/<id>/deposit``): one marking action.

    Every distinct cell under ``points`` receives one deposit of ``kind``;
    ``seq`` numbers a robot's deposits from 0 so a resent batch is recognised.
    """

    tick: Annotated[Count, Meta(description="the tick of the Sense being answered")]
    robot: Annotated[Count, Meta(description="the robot depositing (must equal the key's id)")]
    seq: Annotated[Count, Meta(description="numbers the robot's batches from 0 upwards; a "
                                           "resent batch keeps its number")]
    kind: Annotated[DepositKind, Meta(description="what to deposit")]
    points: Annotated[list[tuple[Finite, Finite]], Meta(max_length=MAX_DEPOSIT_POINTS, description=(
        "`[x, y]` points: every distinct cell under them receives one deposit"))]


class DepositAck(Versioned):
    """Store -> robot (reply to a deposit): the batch is applied (or was already)."""

    robot: Annotated[Count, Meta(description="the deposit's robot")]
    seq: Annotated[Count, Meta(description="the deposit's seq")]
    cells: Annotated[Count, Meta(description="distinct cells in the batch")]
    duplicate: Annotated[bool, Meta(description=(
        "true when this `(robot, seq)` had already been applied (a resent batch is never "
        "applied twice)"))]


class Missing(Message):
    """One robot of a :class:`Status`'s ``missing``: a lockstep tick waits for its Act."""

    robot: Annotated[Count, Meta(description="the robot")]
    seconds: Annotated[Finite, Meta(description="how long the tick has waited for it")]
    present: Annotated[bool, Meta(description=(
        "whether its presence is up (it is slow, frozen, or its link not yet timed out); "
        "false: its presence went, and the world keeps its seat"))]


class Status(Versioned):
    """World -> anyone (``world/status``): progress, published periodically and at the end."""

    tick: Annotated[Count, Meta(description="the tick being played")]
    ticks: Annotated[Count, Meta(description="ticks the run lasts")]
    state: Annotated[State, Meta(description="`waiting` (for robots), `running` or `finished`")]
    ticks_per_s: Annotated[Finite, Meta(description="the world's speed so far")]
    robots: Annotated[list, Meta(description="ids of the robots present")]
    totals: Annotated[dict, Meta(description="counter names to ints, as summary.json's totals")]
    missing: Annotated[list[Missing], Meta(description=(
        "the robots a lockstep tick has waited for at least a second, sent while it waits "
        "(absent: none)"), extra={"since": "1.6"})] = []


class Control(Versioned):
    """Launcher or viewer -> world (``world/control``)."""

    command: Annotated[ControlCommand, Meta(description=(
        "`stop`: finish after the current tick; `pause`: hold between two ticks until "
        "`resume`"))]


def decode_control(payload: bytes | dict) -> ControlCommand:
    """``world/control``: ``{"v": 1, "command": "stop"}`` ends the run after the current tick;
    ``"pause"`` holds the world between two ticks until ``"resume"``."""
    return Control.from_wire(payload).command


def encode_control(command: ControlCommand) -> bytes:
    return encode(Control(command))


class ScenePose(Message):
    """One robot of a :class:`Scene`: where it is and which target it is after."""

    robot: Annotated[Count, Meta(description="the robot")]
    x: Annotated[Finite, Meta(description="position of the centre")]
    y: Annotated[Finite, Meta(description="position of the centre")]
    heading: Annotated[Finite, Meta(description="heading, in [0, 360)")]
    speed: Annotated[Finite, Meta(description="speed, d.u. per tick")]
    target: Annotated[Count, Meta(description="index of its current target")]


class Scene(Versioned):
    """World -> viewers (``world/scene``): the poses of every robot present and
    every robot's counters, published every few ticks and answered as a query."""

    tick: Annotated[Count, Meta(description="the tick whose Senses carry these poses")]
    ticks: Annotated[Count, Meta(description="ticks the run lasts")]
    state: Annotated[State, Meta(description="as in Status")]
    paused: Annotated[bool, Meta(description="whether a `pause` holds the world")]
    robots: Annotated[list[ScenePose], Meta(description="every robot present")]
    per_robot: Annotated[list[dict], Meta(description=(
        "summary.json's `per_robot` rows, robots that left included"))]
    totals: Annotated[dict, Meta(description="summary.json's `totals`")]


# Every declared message, in the order docs/PROTOCOL.md presents them.
DECLARED = (Sense, Event, SenseReading, Act, Leave, ActRefused, WorldTick, PheromoneQuery,
            PheromoneReading, PheromoneBatchQuery, PheromoneBatchReading, Deposit, DepositAck,
            Status, Missing, Control, Scene, ScenePose)
