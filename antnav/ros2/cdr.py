"""CDR payloads and REP-2016 type hashes, from rosbags' type store (never hand-written tables).

rmw_zenoh sends a message as its type support serializes it: XCDR1, little-endian, behind the
4-byte encapsulation header ``00 01 00 00`` (CDR_LE). rosbags' ``serialize_cdr`` writes exactly
that, and its ``hash_rihs01`` computes the RIHS01 hash rosidl generates for the type (both for
the Jazzy definitions of common_interfaces: ``Stores.ROS2_JAZZY``). rosbags is the optional
extra ``pip install -e ".[ros2]"`` (0.11 is the first release with the Jazzy store).
"""

from __future__ import annotations

from functools import cache
from typing import Any

INSTALL_HINT = 'the ROS 2 side needs rosbags and xxhash: pip install -e ".[ros2]"'
CDR_LE_HEADER = b"\x00\x01\x00\x00"


class Ros2Unavailable(RuntimeError):
    """The ros2 extra is not installed."""


@cache
def typestore() -> Any:
    """The Jazzy type store (one per process: building it parses every definition)."""
    try:
        from rosbags.typesys import Stores, get_typestore
    except ImportError as exc:
        raise Ros2Unavailable(INSTALL_HINT) from exc
    return get_typestore(Stores.ROS2_JAZZY)


def message(ros_type: str, **fields: Any) -> Any:
    """A message object of ``ros_type`` (``pkg/msg/Type``)."""
    return typestore().types[ros_type](**fields)


def serialize(msg: Any, ros_type: str) -> bytes:
    """``msg`` as rmw_zenoh's payload: the CDR_LE header and the little-endian XCDR1 body."""
    return bytes(typestore().serialize_cdr(msg, ros_type))


def deserialize(raw: bytes, ros_type: str) -> Any:
    """A payload back as a message; ValueError when it is not one of ``ros_type``."""
    if raw[:4] != CDR_LE_HEADER:
        raise ValueError(f"not a little-endian CDR payload (header {raw[:4].hex()})")
    try:
        return typestore().deserialize_cdr(raw, ros_type)
    except Exception as exc:  # rosbags raises struct, index and its own errors on garbage
        raise ValueError(f"not a {ros_type}: {exc}") from exc


@cache
def type_hash(ros_type: str) -> str:
    """The type's RIHS01 hash (``RIHS01_`` and 64 hex digits), as rosidl generates it."""
    return typestore().hash_rihs01(ros_type)
