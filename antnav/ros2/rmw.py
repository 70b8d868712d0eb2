"""rmw_zenoh's wire, as its sources write it: data keys, liveliness tokens, QoS, attachments.

Pure functions and dataclasses, no Zenoh session: what :mod:`.node` puts on the wire and
what a graph cache reads back. Read from ros2/rmw_zenoh (docs/ROS2.md cites the files and
commits): ``docs/design.md``, ``rmw_zenoh_cpp/src/detail/liveliness_utils.cpp`` (keys, tokens,
mangling, the QoS chunk, the GID), ``attachment_helpers.cpp`` and ``rmw_publisher_data.cpp``
(the attachment, sequence numbers from 1), ``qos.cpp`` (the defaults the QoS chunk leaves out).

- Data key: ``<domain>/<topic without leading and trailing slash>/<dds type>/<type hash>``,
  e.g. ``0/chatter/std_msgs::msg::dds_::String_/RIHS01_df66...``.
- Liveliness token: ``@ros2_lv/<domain>/<zid>/<node id>/<entity id>/<kind>/<enclave>/
  <namespace>/<node name>`` and, for a publisher (MP) or subscription (MS),
  ``/<topic>/<dds type>/<type hash>/<qos>``; every name mangled (``/`` -> ``%``), so an
  empty namespace or the root enclave is ``%``.
- Attachment (rmw_zenoh Jazzy 0.2.4 and later, Humble 0.1.2 and later, Kilted, Rolling):
  int64 sequence number, int64 source timestamp (ns since the Unix epoch), both
  little-endian, then the 16-byte GID behind a one-byte length: 33 bytes. Jazzy 0.2.0-0.2.3
  and Humble 0.1.0-0.1.1 put a string label before each of the three (``LABELLED``).
- Type hash: Humble has none (REP-2016 came with Iron): its rmw_zenoh writes
  ``TypeHashNotSupported`` where later distros write ``RIHS01_...``, in keys and tokens alike,
  so the two never match (:class:`Distro`).
"""

from __future__ import annotations

import re
import struct
from dataclasses import dataclass, replace
from enum import Enum

ADMIN_SPACE = "@ros2_lv"
NODE, PUBLISHER, SUBSCRIPTION, SERVICE, CLIENT = "NN", "MP", "MS", "SS", "SC"
ENTITY_KINDS = (NODE, PUBLISHER, SUBSCRIPTION, SERVICE, CLIENT)
GID_SIZE = 16  # RMW_GID_STORAGE_SIZE
ATTACHMENT_SIZE = 8 + 8 + 1 + GID_SIZE

# rmw/types.h enumerations, as the QoS chunk writes them.
RELIABLE, BEST_EFFORT = 1, 2
TRANSIENT_LOCAL, VOLATILE = 1, 2
KEEP_LAST, KEEP_ALL = 1, 2
# rmw_zenoh's defaults (qos.cpp): a QoS chunk leaves out every value equal to one of these.
DEFAULT_RELIABILITY, DEFAULT_DURABILITY = RELIABLE, VOLATILE
DEFAULT_HISTORY, DEFAULT_DEPTH = KEEP_LAST, 42

_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]*")

# What Humble's rmw_zenoh (rmw_publisher_data.cpp and the others, 0.1.x) writes for every type.
TYPE_HASH_NOT_SUPPORTED = "TypeHashNotSupported"


class Distro(Enum):
    """The ROS 2 distribution whose rmw_zenoh we speak to: what its keys and tokens hold in
    the type hash's place. Jazzy 0.2.10, Kilted 0.6.7 and Rolling 0.12.0 write keys, tokens
    and attachments alike (Rolling adds an optional chunk for buffer types, none of ours)."""

    HUMBLE = "humble"
    JAZZY = "jazzy"
    KILTED = "kilted"
    ROLLING = "rolling"

    def type_hash(self, rihs01: str) -> str:
        """The type hash chunk for a type whose REP-2016 hash is ``rihs01``."""
        return TYPE_HASH_NOT_SUPPORTED if self is Distro.HUMBLE else rihs01

    @staticmethod
    def hashes_of(type_hash: str) -> str:
        """Which hash form a token's or key's type hash chunk shows: ``"RIHS01"`` (Iron and
        later) or ``"none"`` (Humble)."""
        return "none" if type_hash == TYPE_HASH_NOT_SUPPORTED else "RIHS01"

    @property
    def hash_form(self) -> str:
        return "none" if self is Distro.HUMBLE else "RIHS01"


class WireError(ValueError):
    """Something rmw_zenoh would not accept (or did not write)."""


def mangle(name: str) -> str:
    """A name as a single key chunk: every ``/`` becomes ``%`` (liveliness_utils mangle_name)."""
    return name.replace("/", "%")


def demangle(chunk: str) -> str:
    return chunk.replace("%", "/")


def strip_slashes(name: str) -> str:
    """The topic name as a data key holds it: one leading and one trailing slash dropped."""
    if name.startswith("/"):
        name = name[1:]
    if name.endswith("/"):
        name = name[:-1]
    return name


def check_topic(name: str) -> str:
    """``name`` if it is a fully qualified ROS 2 topic name (``/a/b_c``), else WireError."""
    parts = name.split("/")
    if not name.startswith("/") or not all(_NAME.fullmatch(p) for p in parts[1:]):
        raise WireError(f"{name!r} is not a fully qualified topic name "
                        "(/name or /namespace/name: letters, digits, _)")
    return name


def check_namespace(namespace: str) -> str:
    """``namespace`` if it is a ROS 2 namespace (``/`` or ``/robot_1``), else WireError."""
    if namespace != "/":
        check_topic(namespace)
    return namespace


def dds_type_name(ros_type: str) -> str:
    """``pkg/msg/Type`` as DDS and rmw_zenoh's keys name it: ``pkg::msg::dds_::Type_``."""
    parts = ros_type.split("/")
    if len(parts) != 3 or not all(parts):
        raise WireError(f"{ros_type!r} is not a ROS 2 type name (pkg/msg/Type)")
    pkg, kind, name = parts
    return f"{pkg}::{kind}::dds_::{name}_"


def ros_type_name(dds_type: str) -> str:
    """The inverse of :func:`dds_type_name`."""
    m = re.fullmatch(r"([^:]+)::([^:]+)::dds_::(.+)_", dds_type)
    if not m:
        raise WireError(f"{dds_type!r} is not a DDS type name (pkg::msg::dds_::Type_)")
    return "/".join(m.groups())


def topic_key(domain: int, topic: str, ros_type: str, type_hash: str) -> str:
    """The key rmw_zenoh publishes ``topic``'s samples on (TopicInfo's topic_keyexpr_)."""
    return f"{domain}/{strip_slashes(topic)}/{dds_type_name(ros_type)}/{type_hash}"


# -- QoS --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class QoS:
    """The QoS policies a token carries. Deadline, lifespan and liveliness are rmw_zenoh's
    defaults (infinite, automatic): it implements no others, and neither do we."""

    reliability: int = RELIABLE
    durability: int = VOLATILE
    history: int = KEEP_LAST
    depth: int = 10  # rclcpp's default depth (rclcpp::QoS(10)), what ros2 tools use

    def to_keyexpr(self) -> str:
        """The QoS chunk (liveliness_utils qos_to_keyexpr): each value equal to rmw_zenoh's
        default is left out; ``::,10:,:,:,,`` is a reliable, volatile, keep-last 10."""
        def part(value: int, default: int) -> str:
            return "" if value == default else str(value)

        return (f"{part(self.reliability, DEFAULT_RELIABILITY)}:"
                f"{part(self.durability, DEFAULT_DURABILITY)}:"
                f"{part(self.history, DEFAULT_HISTORY)},{part(self.depth, DEFAULT_DEPTH)}:"
                ",:,:,,")

    @classmethod
    def from_keyexpr(cls, chunk: str) -> QoS:
        """Parse a QoS chunk as keyexpr_to_qos does (six ``:`` parts; history 2, deadline 2,
        lifespan 2, liveliness 3 ``,`` parts; empty = default), else WireError."""
        parts = chunk.split(":")
        sizes = [1, 1, 2, 2, 2, 3]
        if len(parts) < 6:
            raise WireError(f"QoS {chunk!r}: {len(parts)} ':' parts, expected 6")
        fields = [p.split(",") for p in parts[:6]]
        for f, n, p in zip(fields, sizes, parts):
            if len(f) < n:
                raise WireError(f"QoS {chunk!r}: part {p!r} has too few ',' fields")
        def num(text: str, default: int) -> int:
            if text == "":
                return default
            if not text.isdigit():
                raise WireError(f"QoS {chunk!r}: {text!r} is not a number")
            return int(text)

        for text in (*fields[3][:2], *fields[4][:2], *fields[5][:3]):
            num(text, 0)  # deadline, lifespan and liveliness must parse, though we keep none
        return cls(reliability=num(fields[0][0], DEFAULT_RELIABILITY),
                   durability=num(fields[1][0], DEFAULT_DURABILITY),
                   history=num(fields[2][0], DEFAULT_HISTORY),
                   depth=num(fields[2][1], DEFAULT_DEPTH))


# -- liveliness tokens ------------------------------------------------------------------------


@dataclass(frozen=True)
class Entity:
    """One entity of the ROS 2 graph, as a liveliness token describes it."""

    domain: int
    zid: str
    node_id: int
    entity_id: int
    kind: str
    enclave: str
    namespace: str
    node_name: str
    topic: str = ""
    ros_type: str = ""  # pkg/msg/Type
    type_hash: str = ""
    qos: QoS | None = None

    @property
    def token(self) -> str:
        """The liveliness key expression (liveliness_utils Entity::Entity)."""
        parts = [ADMIN_SPACE, str(self.domain), self.zid, str(self.node_id),
                 str(self.entity_id), self.kind, mangle(self.enclave), mangle(self.namespace),
                 mangle(self.node_name)]
        if self.kind != NODE:
            if self.qos is None or not self.topic:
                raise WireError(f"a {self.kind} token needs a topic, a type and a QoS")
            parts += [mangle(self.topic), mangle(dds_type_name(self.ros_type)),
                      mangle(self.type_hash), self.qos.to_keyexpr()]
        return "/".join(parts)

    @property
    def key(self) -> str:
        """The data key of a publisher's or subscription's topic."""
        return topic_key(self.domain, self.topic, self.ros_type, self.type_hash)

    @property
    def gid(self) -> bytes:
        """The entity's GID as rmw_zenoh derives it: XXH3-128 of the token, low 64 bits then
        high 64 bits, each little-endian (needs xxhash, part of the ros2 extra)."""
        return gid_of(self.token)

    @property
    def fqn(self) -> str:
        """The node's fully qualified name (``/ns/name``)."""
        return f"{self.namespace.rstrip('/')}/{self.node_name}"


def gid_of(token: str) -> bytes:
    try:
        import xxhash
    except ImportError as exc:  # pragma: no cover - the ros2 extra installs it
        raise RuntimeError('GIDs need xxhash: pip install -e ".[ros2]"') from exc
    return xxhash.xxh3_128_intdigest(token.encode()).to_bytes(GID_SIZE, "little")


def parse_token(token: str) -> Entity:
    """An entity from its liveliness token, checked as rmw_zenoh's graph cache checks it
    (liveliness_utils Entity::make): at least the chunks up to the node name, none empty,
    the admin space, a known kind, and for all but a node the topic, type, hash and a QoS
    that parses. Else WireError."""
    parts = token.split("/")
    if len(parts) < 9:
        raise WireError(f"token {token!r}: {len(parts)} chunks, expected at least 9")
    if any(p == "" for p in parts):
        raise WireError(f"token {token!r} has an empty chunk")
    if parts[0] != ADMIN_SPACE:
        raise WireError(f"token {token!r}: admin space {parts[0]!r}, expected {ADMIN_SPACE}")
    kind = parts[5]
    if kind not in ENTITY_KINDS:
        raise WireError(f"token {token!r}: unknown entity kind {kind!r}")
    try:
        domain, node_id, entity_id = int(parts[1]), int(parts[3]), int(parts[4])
    except ValueError:
        raise WireError(f"token {token!r}: domain and ids must be numbers") from None
    common = Entity(domain=domain, zid=parts[2], node_id=node_id, entity_id=entity_id,
                    kind=kind, enclave=demangle(parts[6]), namespace=demangle(parts[7]),
                    node_name=demangle(parts[8]))
    if kind == NODE:
        return common
    if len(parts) < 13:
        raise WireError(f"token {token!r}: a {kind} token needs 13 chunks, has {len(parts)}")
    return replace(common, topic=demangle(parts[9]),
                   ros_type=ros_type_name(demangle(parts[10])), type_hash=demangle(parts[11]),
                   qos=QoS.from_keyexpr(parts[12]))


# -- the attachment ---------------------------------------------------------------------------


class AttachmentFormat(Enum):
    COMPACT = "compact"    # rmw_zenoh Jazzy >= 0.2.4, Humble >= 0.1.2, Kilted, Rolling
    LABELLED = "labelled"  # rmw_zenoh Jazzy 0.2.0-0.2.3, Humble 0.1.0-0.1.1

    @classmethod
    def of(cls, raw: bytes) -> AttachmentFormat:
        """Which form an attachment is in (by its length and first label; :meth:`Attachment.
        decode` checks the rest)."""
        label = _LABELS[0]
        if raw[:1 + len(label)] == bytes([len(label)]) + label:
            return cls.LABELLED
        return cls.COMPACT


_LABELS = (b"sequence_number", b"source_timestamp", b"source_gid")


@dataclass(frozen=True)
class Attachment:
    """What rmw_zenoh attaches to every sample: the publisher's sequence number (from 1),
    the source timestamp (ns since the Unix epoch) and the publisher's 16-byte GID."""

    sequence_number: int
    source_timestamp: int
    source_gid: bytes

    def encode(self, fmt: AttachmentFormat = AttachmentFormat.COMPACT) -> bytes:
        """zenoh-ext serialization: int64 little-endian, a byte array as LEB128 length (16 fits
        in one byte) and bytes; the labelled format puts each field's name, serialized as a
        string (length and UTF-8), before it."""
        if len(self.source_gid) != GID_SIZE:
            raise WireError(f"a GID is {GID_SIZE} bytes, not {len(self.source_gid)}")
        seq, ts = struct.pack("<q", self.sequence_number), struct.pack("<q", self.source_timestamp)
        gid = bytes([GID_SIZE]) + self.source_gid
        if fmt is AttachmentFormat.COMPACT:
            return seq + ts + gid
        return b"".join(bytes([len(label)]) + label + value
                        for label, value in zip(_LABELS, (seq, ts, gid)))

    @classmethod
    def decode(cls, raw: bytes) -> Attachment:
        """Either format (told apart by length and labels), else WireError."""
        if len(raw) == ATTACHMENT_SIZE:
            seq, ts = struct.unpack_from("<qq", raw)
            if raw[16] != GID_SIZE:
                raise WireError(f"attachment: GID length {raw[16]}, expected {GID_SIZE}")
            return cls(seq, ts, bytes(raw[17:]))
        values, at = [], 0
        for label, size in zip(_LABELS, (8, 8, 1 + GID_SIZE)):
            n = len(label)
            if raw[at:at + 1 + n] != bytes([n]) + label:
                raise WireError(f"attachment of {len(raw)} bytes is neither the {ATTACHMENT_SIZE}"
                                "-byte format nor the labelled one")
            at += 1 + n
            values.append(raw[at:at + size])
            at += size
        if at != len(raw) or values[2][:1] != bytes([GID_SIZE]):
            raise WireError("labelled attachment: wrong length or GID size")
        return cls(struct.unpack("<q", values[0])[0], struct.unpack("<q", values[1])[0],
                   bytes(values[2][1:]))
