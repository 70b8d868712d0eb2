"""The wire protocol: every message round-trips, and bad payloads raise ProtocolError only."""

import math

import msgpack
import msgspec
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from antnav.base.protocol import (
    AHEAD,
    MONOTONY,
    PROTOCOL_VERSION,
    Act,
    ActRefused,
    Deposit,
    DepositAck,
    Event,
    Keys,
    PheromoneQuery,
    PheromoneReading,
    ProtocolError,
    Sense,
    Status,
    WorldTick,
    check_any_query,
    decode_control,
    decode_error,
    encode,
    encode_control,
    error_payload,
    pack,
)

SENSE = Sense(tick=7, robot=3, ir=[0, 10, 900, 1023, 5, 0, 0, 1], light=[0, 0, 20, 100, 350, 100,
                                                                        20, 0],
              x=101.5, y=-0.25, heading=359.5, speed=2.0, target=4,
              events=[Event("collision", [1023] * 8, [0] * 8, target=-1, other=-1),
                      Event("capture", [0] * 8, [500] * 8, target=4, other=-1),
                      Event("contact", [0] * 8, [0] * 8, target=-1, other=2)])
MESSAGES = [
    SENSE,
    Act(tick=7, robot=3, turn=-3.0, speed_step=1, retrace=10, events=["monotony"]),
    PheromoneQuery(tick=7, robot=3, x=1.0, y=2.0),
    PheromoneReading(tick=7, kind="repulsive", concentration=40),
    Deposit(tick=7, robot=3, seq=12, kind="attractive", points=[(1.0, 2.0), (3.5, 4.0)]),
    DepositAck(robot=3, seq=12, cells=2, duplicate=True),
    Status(tick=100, ticks=1000, state="running", ticks_per_s=712.5, robots=[0, 1],
           totals={"captures": 3}),
    ActRefused(tick=7, robot=3, reason="malformed", detail="field 'speed_step' must be ..."),
    WorldTick(tick=7),
]


@pytest.mark.parametrize("message", MESSAGES, ids=lambda m: type(m).__name__)
def test_every_message_round_trips_and_carries_the_version(message):
    payload = encode(message)
    assert msgpack.unpackb(payload)["v"] == PROTOCOL_VERSION
    assert type(message).from_wire(payload) == message


def test_control_round_trip():
    assert decode_control(encode_control("stop")) == "stop"


def test_floats_survive_exactly():
    """Lockstep reproducibility needs positions to cross the wire bit for bit."""
    sense = msgspec.structs.replace(SENSE, x=math.pi * 1e3, y=1 / 3)
    back = Sense.from_wire(encode(sense))
    assert back.x == math.pi * 1e3 and back.y == 1 / 3


def wire(message, **changes):
    d = message.to_wire()
    d.update(changes)
    return msgpack.packb(d)


@pytest.mark.parametrize("payload,reason", [
    (b"", "not msgpack"),
    (b"\xc1", "not msgpack"),
    (msgpack.packb([1, 2]), "must be a map"),
    (wire(MESSAGES[1], v=2), "schema version"),
    (wire(MESSAGES[1], turn=float("nan")), "finite"),
    (wire(MESSAGES[1], turn=float("inf")), "finite"),
    (wire(MESSAGES[1], turn="left"), "field 'turn': expected `float`, got `str`"),
    (wire(MESSAGES[1], speed_step=True), "field 'speed_step': expected `int`, got `bool`"),
    (wire(MESSAGES[1], speed_step=1.0), "field 'speed_step': expected `int`, got `float`"),
    (wire(MESSAGES[1], events=["dance"]), "events"),
    (wire(MESSAGES[1], tick=-1), "field 'tick': expected `int` >= 0"),
    # Exactly the integer 1, each brain event at most once.
    (wire(MESSAGES[1], v=1.0), "schema version"),
    (wire(MESSAGES[1], v=True), "schema version"),
    (wire(MESSAGES[1], events=["monotony", "monotony"]), "field 'events'"),
    (wire(MESSAGES[1], events=["monotony"] * 200_000), "field 'events'"),
    (wire(MESSAGES[1], events=[1]), "events"),
])
def test_bad_acts_are_rejected_with_a_reason(payload, reason):
    with pytest.raises(ProtocolError, match=reason):
        Act.from_wire(payload)


@pytest.mark.parametrize("changes,reason", [
    ({"ir": [0] * 7}, "field 'ir': expected `array` of length >= 8"),
    ({"ir": [0] * 9}, "field 'ir': expected `array` of length <= 8"),
    ({"ir": [2000] + [0] * 7}, r"field 'ir\[0\]': expected `int` <= 1023"),
    ({"light": [0] * 7 + [501]}, r"field 'light\[7\]': expected `int` <= 500"),
    ({"events": [{"kind": "party"}]}, "kind"),
    ({"x": None}, "field 'x': expected `float`, got `None`"),
    ({"heading": float("nan")}, "field 'heading' must be finite"),
])
def test_bad_senses_are_rejected_with_a_reason(changes, reason):
    with pytest.raises(ProtocolError, match=reason):
        Sense.from_wire(wire(SENSE, **changes))


def test_an_act_takes_what_the_world_applies():
    """docs/PROTOCOL.md: speed_step -1, 0 or +1 (others clamped by the world), any finite turn
    and integer retrace (clamped), no events or "monotony" once."""
    for changes in ({"speed_step": 0}, {"speed_step": 7}, {"turn": 90}, {"retrace": 99},
                    {"events": []}):
        Act.from_wire(wire(MESSAGES[1], **changes))


def test_queries_that_take_any_payload_take_none_or_this_version():
    for ok in (None, b"", pack({"v": 1}), pack({"v": 1, "later": "addition"})):
        check_any_query(ok)
    for bad, reason in ((pack({"v": 2}), "schema version"), (pack({"v": 1.0}), "schema version"),
                        (b"\xc1", "not msgpack"), (pack([1]), "map")):
        with pytest.raises(ProtocolError, match=reason):
            check_any_query(bad)


def test_error_replies_carry_a_reason_and_maybe_a_code():
    assert decode_error(error_payload("late", AHEAD)) == ("late", AHEAD)
    assert decode_error(error_payload("bad")) == ("bad", None)
    assert decode_error(b"\xc1")[1] is None


def test_deposit_limits():
    with pytest.raises(ProtocolError, match=r"field 'points\[0\]': expected `array` of length 2"):
        Deposit.from_wire(wire(MESSAGES[4], points=[[1.0]]))
    with pytest.raises(ProtocolError, match="kind"):
        Deposit.from_wire(wire(MESSAGES[4], kind="none"))
    with pytest.raises(ProtocolError, match="finite"):
        Deposit.from_wire(wire(MESSAGES[4], points=[[float("nan"), 0.0]]))


def test_missing_field_is_named():
    d = MESSAGES[1].to_wire()
    del d["retrace"]
    with pytest.raises(ProtocolError, match="'retrace'"):
        Act.from_wire(msgpack.packb(d))


DECODERS = [Sense.from_wire, Act.from_wire, PheromoneQuery.from_wire, PheromoneReading.from_wire,
            Deposit.from_wire, DepositAck.from_wire, Status.from_wire, decode_control]


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=300))
def test_random_bytes_raise_protocol_error_or_nothing(data):
    for decode in DECODERS:
        try:
            decode(data)
        except ProtocolError:
            pass


msgpack_values = st.recursive(
    st.none() | st.booleans() | st.integers(-2**63, 2**64 - 1) | st.floats() | st.text(max_size=8)
    | st.binary(max_size=8),
    lambda children: st.lists(children, max_size=6)
    | st.dictionaries(st.text(max_size=8), children, max_size=6),
    max_leaves=20)


@settings(max_examples=300, deadline=None)
@given(st.dictionaries(st.sampled_from(["v", "tick", "robot", "ir", "light", "x", "y", "turn",
                                        "events", "points", "kind", "seq", "speed_step",
                                        "retrace", "heading", "speed", "target", "command"]),
                       msgpack_values, max_size=12))
def test_wrong_types_in_every_field_raise_protocol_error_only(d):
    payload = msgpack.packb({**d, "v": PROTOCOL_VERSION})
    for decode in DECODERS:
        try:
            decode(payload)
        except ProtocolError:
            pass


def test_keys_and_namespaces():
    keys = Keys("lab-1/run_2")
    assert keys.sense(4) == "antnav/v1/lab-1/run_2/robot/4/sense"
    assert Keys.robot_of(keys.act(12)) == 12
    assert Keys().act_all == "antnav/v1/robot/*/act"
    with pytest.raises(ProtocolError):
        Keys.robot_of("antnav/v1/robot/x/act")
    with pytest.raises(ValueError):
        Keys("bad namespace!")


def test_a_sense_may_bring_its_reading_and_a_bad_one_is_refused():
    from antnav.base.protocol import UNSET, SenseReading
    base = dict(tick=7, robot=2, ir=[0] * 8, light=[1] * 8, x=1.0, y=2.0, heading=3.0,
                speed=2.0, target=1, events=[])
    with_reading = Sense(**base, reading=SenseReading(kind="repulsive", concentration=12))
    assert Sense.from_wire(encode(with_reading)) == with_reading
    assert "reading" not in Sense(**base).to_wire()  # 1.1 robots see the Sense they know
    assert Sense.from_wire(encode(Sense(**base))).reading is UNSET
    wire = with_reading.to_wire()
    assert wire["reading"] == {"kind": "repulsive", "concentration": 12}  # no v, no tick
    for bad in ({"kind": "sticky", "concentration": 1}, {"kind": "none", "concentration": 300},
                "repulsive", None):
        with pytest.raises(ProtocolError, match="reading|kind|concentration"):
            Sense.from_wire(msgpack.packb({**wire, "reading": bad}))


# -- the per-tick decoders give exact values --------------------------------------------
# (tests/test_schema.py checks that they accept and refuse what the hand-written checks did)


def _outcome(decode, d):
    try:
        return decode(d)
    except ProtocolError:
        return "rejected"


def test_the_per_tick_decoders_give_exact_values():
    assert Sense.from_wire(encode(SENSE)) == SENSE
    act = Act(tick=3, robot=1, turn=2.0, speed_step=-1, retrace=2, events=["monotony"])
    assert Act.from_wire(encode(act)) == act
    ints = Act.from_wire(pack({**act.to_wire(), "turn": 2}))
    assert type(ints.turn) is float and ints.turn == 2.0  # a number may come as an int


@settings(max_examples=300, deadline=None)
@given(st.lists(st.sampled_from([0, 3, -1, True, 1.0, 2**64 - 1]), max_size=4),
       st.lists(st.sampled_from([0.0, 1.5, 1e308, math.inf, math.nan, 1, True, "x"]),
                max_size=4))
def test_the_batch_read_decoder_takes_exact_ints_and_finite_numbers(robots, xs):
    from antnav.base.protocol import PheromoneBatchQuery
    ys = list(reversed(xs))
    payload = msgpack.packb({"v": PROTOCOL_VERSION, "tick": 3, "robots": robots[:len(xs)],
                             "x": xs, "y": ys})
    got = _outcome(PheromoneBatchQuery.from_wire, payload)
    n = len(xs)
    ok = len(robots) >= n and all(type(r) is int and r >= 0 for r in robots[:n]) \
        and all(type(v) in (int, float) and math.isfinite(v) for v in xs)
    assert (got != "rejected") == ok
    if ok:
        assert got.x == [float(v) for v in xs] and got.robots == robots[:n]


def test_the_size_limits_in_protocol_md_are_those_the_hub_applies():
    """docs/PROTOCOL.md's table and Keys.size_limits cannot drift apart."""
    import re
    from pathlib import Path

    text = (Path(__file__).parents[1] / "docs" / "PROTOCOL.md").read_text()
    table = text[text.index("| key | message | limit |"):]
    documented = set()
    units = {"B": 1, "KiB": 1024, "MiB": 1024 * 1024}
    for row in table.splitlines()[2:]:
        if not row.strip().startswith("|"):
            break
        keys_cell, message, limit = (c.strip() for c in row.strip().strip("|").split("|"))
        m = re.match(r"(\d+)\s*(B|KiB|MiB)?", limit)
        size = int(m.group(1)) * units[m.group(2) or "B"]
        for key in re.findall(r"`([^`]+)`", keys_cell):
            documented.add((f"antnav/v1/{key}", message, size))
    applied = {(key, message, size) for key, messages, size in Keys().size_limits()
               for message in messages}
    assert documented == applied


def test_act_monotony_cause_round_trips_and_is_checked():
    act = Act(tick=3, robot=1, turn=2.0, speed_step=1, retrace=0, events=[MONOTONY],
              cause="circling")
    wire = act.to_wire()
    assert wire["cause"] == "circling"
    assert Act.from_wire(pack(wire)) == act
    plain = Act.coast(3, 1)
    assert "cause" not in plain.to_wire() and Act.from_wire(pack(plain.to_wire())).cause == ""
    for bad in ({**wire, "cause": "boredom"}, {**wire, "events": [], "cause": "timeout"},
                {**wire, "cause": 1}):
        with pytest.raises(ProtocolError, match="cause"):
            Act.from_wire(pack(bad))


def test_the_version_may_come_anywhere_in_the_map_and_is_never_optional():
    act = Act.coast(1, 2).to_wire()
    without = {k: v for k, v in act.items() if k != "v"}
    padded = {f"later{i}": i for i in range(20)}  # more than 15 keys: not a small map
    assert Act.from_wire(pack({**without, "v": 1})) == Act.coast(1, 2)
    assert Act.from_wire(pack({**padded, **act})) == Act.coast(1, 2)
    for bad in (without, {**padded, **without}, {**without, "v": 2}):
        with pytest.raises(ProtocolError, match="schema version"):
            Act.from_wire(pack(bad))
