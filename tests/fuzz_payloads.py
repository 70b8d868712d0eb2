"""Hypothesis strategies for hostile payloads: what garbage on the wire looks like.

Random bytes, truncated and oversized payloads, msgpack of the wrong shape, and
protocol maps with one field broken: wrong types, NaN and infinities, the wrong schema
version, ids nobody holds.
"""

from __future__ import annotations

import math

import msgpack
from hypothesis import strategies as st

from antnav.base.protocol import (
    PROTOCOL_VERSION,
    Act,
    Deposit,
    Event,
    PheromoneQuery,
    Sense,
    Status,
    encode,
)

EVENT = Event(kind="collision", ir=[0] * 8, light=[0] * 8, target=-1, other=-1)
SAMPLES = [
    Sense(tick=5, robot=0, ir=[1] * 8, light=[2] * 8, x=10.0, y=20.0, heading=0.0, speed=2.0,
          target=0, events=[EVENT]),
    Act(tick=5, robot=0, turn=3.0, speed_step=1, retrace=0, events=[]),
    PheromoneQuery(tick=5, robot=0, x=10.0, y=20.0),
    Deposit(tick=5, robot=0, seq=1, kind="attractive", points=[(1.0, 2.0), (3.0, 4.0)]),
    Status(tick=5, ticks=10, state="running", ticks_per_s=1.0, robots=[0], totals={}),
]
WIRE = [s.to_wire() for s in SAMPLES]

msgpack_values = st.recursive(
    st.none() | st.booleans() | st.integers(-2**63, 2**64 - 1) | st.floats()
    | st.text(max_size=8) | st.binary(max_size=8),
    lambda children: st.lists(children, max_size=6)
    | st.dictionaries(st.text(max_size=8), children, max_size=6),
    max_leaves=20)

bad_numbers = st.sampled_from([math.nan, math.inf, -math.inf, 1e30, -2**63, -1, 2**64 - 1, 1e308,
                               "1", None, True, [], {}])


@st.composite
def broken_message(draw) -> bytes:
    """A real message with one field replaced by something it must not be."""
    d = dict(draw(st.sampled_from(WIRE)))
    key = draw(st.sampled_from(sorted(d)))
    how = draw(st.sampled_from(["value", "number", "drop", "version", "extra_id"]))
    if how == "value":
        d[key] = draw(msgpack_values)
    elif how == "number":
        d[key] = draw(bad_numbers)
    elif how == "drop":
        del d[key]
    elif how == "version":
        d["v"] = draw(st.integers(-5, 100).filter(lambda v: v != PROTOCOL_VERSION))
    else:
        d["robot"] = draw(st.sampled_from([77, -3, 2**40]))
    return msgpack.packb(d)


@st.composite
def truncated(draw) -> bytes:
    whole = encode(draw(st.sampled_from(SAMPLES)))
    return whole[:draw(st.integers(0, len(whole) - 1))]


def payloads() -> st.SearchStrategy[bytes]:
    return st.one_of(
        st.binary(max_size=200),
        truncated(),
        broken_message(),
        st.builds(msgpack.packb, msgpack_values),
        st.just(b"\x00" * (1 << 20)),  # oversized: a megabyte of nothing
        st.just(msgpack.packb({"v": PROTOCOL_VERSION, "points": [[0.0, 0.0]] * 50_000})),
    )
