"""The declared messages (antnav/protocol.py, antnav/schema.py): they accept and refuse what
the hand-written checks they replaced did, and docs/PROTOCOL.md's field tables and the
recordings' JSON schemas are the ones their declarations give."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys
import types
from pathlib import Path
from typing import Annotated

import msgpack
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from antnav import protocol, schema
from antnav.protocol import PROTOCOL_VERSION, ProtocolError

ROOT = Path(__file__).resolve().parents[1]


# The decoders before the declarations: antnav/protocol.py as it was at this commit (revision
# 1.5, hand-written checks and fast paths), read from the repository's history: the oracle
# the declared decoders are held to. A checkout without that history skips these tests.
HANDWRITTEN_AT = "dbcc97b"


def _load_handwritten():
    try:
        source = subprocess.run(["git", "show", f"{HANDWRITTEN_AT}:antnav/protocol.py"],
                                cwd=ROOT, capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return None
    module = types.ModuleType("handwritten_protocol")
    sys.modules[module.__name__] = module  # dataclasses look their module up
    exec(compile(source, f"{HANDWRITTEN_AT}:antnav/protocol.py", "exec"), module.__dict__)
    return module


OLD = _load_handwritten()
needs_oracle = pytest.mark.skipif(OLD is None, reason=f"no git history with {HANDWRITTEN_AT}")

EVENT = {"kind": "capture", "ir": [0, 5, 1023, 0, 0, 0, 0, 9], "light": [1, 0, 500, 3, 0, 0, 0, 0],
         "target": 2, "other": -1}
POSE = {"robot": 1, "x": 1.5, "y": 2.0, "heading": 3.0, "speed": 2.0, "target": 0}
V = {"v": PROTOCOL_VERSION}
NESTED = ("Event", "ScenePose")  # no version of their own: decoded from a map
# One valid map of each message, the base every case below edits.
BASES = {
    "Sense": {**V, "tick": 7, "robot": 2, "ir": [0, 5, 1023, 0, 0, 0, 0, 9],
              "light": [1, 0, 500, 3, 0, 0, 0, 0], "x": 1.5, "y": 2.0, "heading": 3.0,
              "speed": 2.0, "target": 1, "events": [EVENT],
              "reading": {"kind": "attractive", "concentration": 12}},
    "Act": {**V, "tick": 7, "robot": 2, "turn": -3.0, "speed_step": 1, "retrace": 0,
            "events": ["monotony"], "cause": "timeout"},
    "ActRefused": {**V, "tick": 7, "robot": 2, "reason": "malformed", "error": "why"},
    "WorldTick": {**V, "tick": 7},
    "PheromoneQuery": {**V, "tick": 7, "robot": 2, "x": 1.0, "y": 2.0},
    "PheromoneReading": {**V, "tick": 7, "kind": "repulsive", "concentration": 40},
    "PheromoneBatchQuery": {**V, "tick": 7, "robots": [0, 3], "x": [1.0, 2.5], "y": [0.0, 1]},
    "PheromoneBatchReading": {**V, "tick": 7, "kinds": ["none", "attractive"],
                              "concentrations": [0, 3]},
    "Deposit": {**V, "tick": 7, "robot": 2, "seq": 3, "kind": "attractive",
                "points": [[1.0, 2.0], [3.5, 4]]},
    "DepositAck": {**V, "robot": 2, "seq": 3, "cells": 2, "duplicate": False},
    "Status": {**V, "tick": 7, "ticks": 100, "state": "running", "ticks_per_s": 5.5,
               "robots": [0, 1], "totals": {"captures": 1}},
    "Scene": {**V, "tick": 7, "ticks": 100, "state": "running", "paused": False,
              "robots": [POSE], "per_robot": [{"robot": 1}], "totals": {"captures": 1}},
    "Event": dict(EVENT),
    "ScenePose": dict(POSE),
}
EDGE = st.sampled_from([
    0, -1, 1, 2, 255, 256, 500, 501, 1023, 1024, 2**63 - 1, 2**64 - 1, -2**63, True, False,
    0.0, 1.0, 1.5, -0.0, math.inf, -math.inf, math.nan, 1e308, -1e308, None, "", "x",
    "monotony", "timeout", "circling", "none", "attractive", "stop", "running", "malformed",
    b"bin", [], [0] * 8, [0.0] * 8, [True] * 8, [0] * 7, [1024] * 8, [1.0, 2.0], [[1.0, 2.0]],
    [[1.0]], [[math.nan, 0.0]], ["monotony"], ["monotony", "monotony"], ["capture"], [0, 1],
    [-1], [1.5, 2.5], ["none", "attractive"], [EVENT], [POSE], [{}], [{"kind": "party"}],
    {}, {"kind": "none", "concentration": 0}, {"kind": "attractive", "concentration": 256},
    {"kind": 1, "concentration": 0}, {"a": 1}, {1: 2}])
FUZZ = settings(max_examples=300, deadline=None, database=None,
                suppress_health_check=list(HealthCheck))


def _value(message):
    """A decoded message as comparable plain values, with their exact types."""
    if dataclasses.is_dataclass(message):
        return (type(message).__name__,
                tuple(_value(getattr(message, f.name)) for f in dataclasses.fields(message)))
    if isinstance(message, (list, tuple)):
        return (type(message).__name__, tuple(_value(v) for v in message))
    if isinstance(message, dict):
        return ("dict", tuple((_value(k), _value(v)) for k, v in message.items()))
    if isinstance(message, float) and math.isnan(message):
        return ("float", "nan")  # a NaN inside an untyped list: equal to itself here
    return (type(message).__name__, message)


def _outcome(decode, payload):
    try:
        return _value(decode(payload))
    except (ProtocolError, OLD.ProtocolError):
        return "refused"


def _decoders(name):
    return getattr(OLD, name).from_wire, getattr(protocol, name).from_wire


@needs_oracle
@pytest.mark.parametrize("name", sorted(BASES))
def test_every_base_is_valid_for_both(name):
    old, new = _decoders(name)
    payload = BASES[name] if name in NESTED else msgpack.packb(BASES[name])
    assert _outcome(old, payload) != "refused"
    assert _outcome(new, payload) == _outcome(old, payload)


@needs_oracle
@FUZZ
@given(st.sampled_from(sorted(BASES)), st.data())
def test_the_declared_decoders_accept_and_refuse_what_the_hand_written_ones_did(name, data):
    base = BASES[name]
    fields = sorted(base) + ["extra"]
    changes = data.draw(st.dictionaries(st.sampled_from(fields), EDGE, max_size=3))
    dropped = data.draw(st.lists(st.sampled_from(sorted(base)), max_size=2))
    d = {**base, **changes}
    for key in dropped:
        d.pop(key, None)
    old, new = _decoders(name)
    if name in NESTED:  # nested messages: from a decoded map
        assert _outcome(new, d) == _outcome(old, d), d
    else:
        payload = msgpack.packb(d)
        assert _outcome(new, payload) == _outcome(old, payload), d


@needs_oracle
@FUZZ
@given(st.sampled_from(sorted(BASES)), st.sampled_from(["events", "reading", "robots",
                                                         "points", "ir"]), st.data())
def test_they_agree_inside_nested_values_too(name, key, data):
    base = BASES[name]
    if key not in base or not isinstance(base[key], (list, dict)) or not base[key]:
        return
    inner = base[key]
    if isinstance(inner, list):
        item = data.draw(st.integers(0, len(inner) - 1))
        value = inner[item]
        if isinstance(value, dict):
            value = {**value, **data.draw(st.dictionaries(st.sampled_from(sorted(value)),
                                                          EDGE, min_size=1, max_size=2))}
        else:
            value = data.draw(EDGE)
        edited = [*inner[:item], value, *inner[item + 1:]]
    else:
        edited = {**inner, **data.draw(st.dictionaries(st.sampled_from(sorted(inner)), EDGE,
                                                       min_size=1, max_size=2))}
    d = {**base, key: edited}
    old, new = _decoders(name)
    payload = d if name in NESTED else msgpack.packb(d)
    assert _outcome(new, payload) == _outcome(old, payload), d


@needs_oracle
@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=200))
def test_they_agree_on_random_bytes(data):
    for name in BASES:
        if name not in NESTED:
            old, new = _decoders(name)
            assert _outcome(new, data) == _outcome(old, data)


@needs_oracle
def test_control_agrees():
    for command in ("stop", "pause", "resume", "dance", 1, None):
        payload = msgpack.packb({"v": 1, "command": command})
        assert _outcome(protocol.decode_control, payload) == \
            _outcome(OLD.decode_control, payload)


def test_what_differs_from_the_hand_written_checks():
    """The one difference: a map key that is not a string (PROTOCOL.md: maps with string
    keys) is refused; before, it was ignored as an unknown key."""
    payload = msgpack.packb({**BASES["Act"], 5: "x"})
    if OLD is not None:
        assert _outcome(OLD.Act.from_wire, payload) != "refused"
    with pytest.raises(ProtocolError, match="str"):
        protocol.Act.from_wire(payload)


def test_rejections_name_the_field():
    act, sense = BASES["Act"], BASES["Sense"]
    cases = [
        (protocol.Act, {**act, "speed_step": 1.0},
         "field 'speed_step': expected `int`, got `float`"),
        (protocol.Act, {**act, "turn": math.nan}, "field 'turn' must be finite"),
        (protocol.Act, {k: v for k, v in act.items() if k != "retrace"},
         "missing field 'retrace'"),
        (protocol.Act, {**act, "events": ["monotony", "monotony"]}, "field 'events'"),
        (protocol.Act, {**act, "v": 2}, "schema version 2, expected 1"),
        (protocol.Sense, {**sense, "events": [{**EVENT, "ir": [0] * 7}]}, "field 'events[0].ir'"),
    ]
    for cls, d, text in cases:
        with pytest.raises(ProtocolError) as info:
            cls.from_wire(msgpack.packb(d))
        assert text in str(info.value)


# -- docs/PROTOCOL.md and the recordings come from the declarations ------------------------


def test_protocol_md_field_tables_are_the_declared_ones():
    """Run `python -m antnav.schema markdown --write docs/PROTOCOL.md` when this fails."""
    text = (ROOT / "docs" / "PROTOCOL.md").read_text(encoding="utf-8")
    specs = {m.__wire__.name: m.__wire__ for m in protocol.DECLARED}
    assert schema.documented(text) == set(specs), "every declared message has its table"
    assert schema.render_markdown(text, specs) == text
    assert schema.main(["markdown", "--check", str(ROOT / "docs" / "PROTOCOL.md")]) == 0


def _declare_act_with_a_new_field():
    @protocol.message()
    @dataclasses.dataclass(slots=True)
    class Act(protocol.Act):  # noqa: F811 (the same message with one field more)
        grip: Annotated[float, schema.wire("gripper opening", optional=True, since="1.6",
                                           finite=True)] = 0.0
    return Act


def test_a_field_added_to_a_declaration_appears_in_decoding_docs_and_json_schemas():
    from antnav.viewer.schemas import message_schema

    act = _declare_act_with_a_new_field()
    spec = act.__wire__
    assert "| `grip` | finite number (int or float) (optional, 1.6) | gripper opening |" in \
        schema.table(spec).splitlines()
    js = message_schema(act)
    assert js["properties"]["grip"] == {"type": "number", "description": "gripper opening",
                                        "default": 0.0}
    assert "grip" not in js["required"] and "retrace" in js["required"]
    decoded = act.from_wire(msgpack.packb({**BASES["Act"], "grip": 3}))
    assert decoded.grip == 3.0 and type(decoded.grip) is float
    with pytest.raises(ProtocolError, match="'grip' must be finite"):
        act.from_wire(msgpack.packb({**BASES["Act"], "grip": math.inf}))
    assert act.to_wire(decoded)["grip"] == 3.0 and "grip" not in act.to_wire(
        act(tick=1, robot=1, turn=0.0, speed_step=0))


def test_the_recorded_json_schemas_are_the_declared_ones():
    from antnav.viewer.schemas import SCHEMAS, message_schema

    for cls in protocol.DECLARED:
        if cls.__wire__.versioned:
            assert SCHEMAS[f"antnav.{cls.__name__}"] == message_schema(cls)
    sense = SCHEMAS["antnav.Sense"]
    assert sense["required"] == ["v", "tick", "robot", "ir", "light", "x", "y", "heading",
                                 "speed", "target", "events"]
    assert sense["properties"]["ir"]["maxItems"] == 8
    assert sense["properties"]["events"]["items"]["required"] == ["kind", "ir", "light",
                                                                   "target", "other"]
    assert "$ref" not in str(SCHEMAS) and "$defs" not in str(SCHEMAS)
