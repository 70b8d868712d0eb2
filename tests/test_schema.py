"""The declared messages (antnav/base/protocol.py): they accept and refuse what the hand-written
checks they replaced did, say why in words that name the field, encode to the same bytes,
and docs/PROTOCOL.md's field tables and the recordings' JSON schemas are the ones their
declarations give (antnav/protocol_docs.py)."""

from __future__ import annotations

import dataclasses
import math
import re
import subprocess
import sys
import types
from pathlib import Path
from typing import Annotated, get_type_hints

import msgpack
import msgspec
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from antnav import protocol_docs
from antnav.base import protocol
from antnav.base.protocol import PROTOCOL_VERSION, Finite, ProtocolError

ROOT = Path(__file__).resolve().parents[1]


# The decoders before the declarations: the protocol module as it was at this commit (then
# antnav/protocol.py; revision 1.5, hand-written checks and fast paths), read from the
# repository's history: the oracle the declared decoders are held to. A checkout without that
# history skips these tests.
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


def _reading(reading):
    """A Sense's reading as kind and concentration: the hand-written decoders gave a
    PheromoneReading with the Sense's tick (or None), the declared ones what the wire holds, a
    SenseReading (or UNSET)."""
    return None if reading is None or reading is protocol.UNSET else \
        (reading.kind, reading.concentration)


# Optional fields added after the oracle's revision (1.5): left out, as the oracle's messages
# had them, when they hold their default.
NEWER_FIELDS = {("Status", "missing"): []}


def _value(message):
    """A decoded message as comparable plain values, with their exact types."""
    if isinstance(message, msgspec.Struct) or dataclasses.is_dataclass(message):
        names = message.__struct_fields__ if isinstance(message, msgspec.Struct) else \
            [f.name for f in dataclasses.fields(message)]
        cls = type(message).__name__
        names = [n for n in names if (cls, n) not in NEWER_FIELDS
                 or getattr(message, n) != NEWER_FIELDS[cls, n]]
        return (type(message).__name__,
                tuple(_reading(getattr(message, n)) if n == "reading" else
                      _value(getattr(message, n)) for n in names))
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


# -- the reasons come from our own check, which refuses exactly what msgspec refuses ---------


def _reason(cls, payload):
    try:
        cls.from_wire(payload)
    except ProtocolError as exc:
        return str(exc)
    return None


@FUZZ
@given(st.sampled_from(sorted(BASES)), st.data())
def test_every_refusal_has_our_own_reason_and_our_check_passes_what_msgspec_takes(name, data):
    """A refusal's reason is never msgspec's message: protocol._wrong, the check of a map
    against the declaration, finds what msgspec refused (and nothing in what it takes)."""
    import msgspec.inspect

    base = BASES[name]
    d = {**base, **data.draw(st.dictionaries(st.sampled_from(sorted(base) + ["extra"]), EDGE,
                                             max_size=3))}
    for key in data.draw(st.lists(st.sampled_from(sorted(base)), max_size=2)):
        d.pop(key, None)
    key = data.draw(st.sampled_from(sorted(base)))
    if isinstance(d.get(key), list) and d[key] and isinstance(d[key][0], dict) and d[key][0]:
        d[key] = [{**d[key][0], **data.draw(st.dictionaries(st.sampled_from(sorted(d[key][0])),
                                                            EDGE, max_size=2))}]
    cls = getattr(protocol, name)
    reason = _reason(cls, d if name in NESTED else msgpack.packb(d))
    assert reason is None or "not a valid" not in reason, reason
    wrong = protocol._wrong(msgspec.inspect.type_info(cls), d, "")
    if reason is None:
        assert wrong is None, d
    elif not reason.startswith(("schema version", "field 'cause'", "'")):  # envelope, rules
        assert wrong == reason


# -- the same bytes on the wire ----------------------------------------------------------


def _samples(p):
    """One message of each kind, built with module ``p``'s classes."""
    event = p.Event("contact", [0, 1, 2, 3, 4, 5, 6, 1023], [500] * 8, target=-1, other=2)
    reading = p.SenseReading("attractive", 3) if hasattr(p, "SenseReading") else \
        p.PheromoneReading(tick=7, kind="attractive", concentration=3)
    sense = dict(tick=7, robot=2, ir=[0] * 8, light=[1] * 8, x=-1.25, y=1e9, heading=359.9,
                 speed=0.5, target=3)
    return [
        p.Sense(**sense, events=[]), p.Sense(**sense, events=[event], reading=reading),
        p.Act(tick=7, robot=2, turn=-15.0, speed_step=-1, retrace=10, events=[]),
        p.Act(tick=7, robot=2, turn=0.5, speed_step=1, retrace=0, events=["monotony"],
              cause="circling"),
        p.ActRefused(tick=7, robot=2, reason="wrong_tick", detail="for tick 6"),
        p.WorldTick(tick=2**40), p.PheromoneQuery(tick=7, robot=2, x=1.0, y=2.5),
        p.PheromoneReading(tick=7, kind="none", concentration=0),
        p.PheromoneBatchQuery(tick=7, robots=[0, 300], x=[1.5, 2.0], y=[-3.0, 4.0]),
        p.PheromoneBatchReading(tick=7, kinds=["repulsive", "none"], concentrations=[40, 0]),
        p.Deposit(tick=7, robot=2, seq=70000, kind="repulsive",
                  points=[(1.0, 2.0), (-3.5, 4.0)]),
        p.DepositAck(robot=2, seq=3, cells=2, duplicate=True),
        p.Status(tick=7, ticks=100, state="finished", ticks_per_s=512.25, robots=[0, 1],
                 totals={"captures": 1}),
        p.Scene(tick=7, ticks=100, state="running", paused=True,
                robots=[p.ScenePose(robot=1, x=1.5, y=2.0, heading=3.0, speed=2.0, target=0)],
                per_robot=[{"robot": 1}], totals={}),
    ]


@needs_oracle
def test_every_message_goes_on_the_wire_as_the_same_bytes_as_before():
    for old, new in zip(_samples(OLD), _samples(protocol)):
        assert protocol.encode(new) == OLD.encode(old), type(new).__name__
        assert protocol.pack(new.to_wire()) == OLD.encode(old), type(new).__name__
    assert protocol.encode_control("pause") == OLD.encode_control("pause")


# -- docs/PROTOCOL.md and the recordings come from the declarations ------------------------


def test_protocol_md_field_tables_are_the_declared_ones():
    """Run `python -m antnav.protocol_docs markdown --write docs/PROTOCOL.md` when this fails."""
    page = ROOT / "docs" / "PROTOCOL.md"
    text = page.read_text(encoding="utf-8")
    assert protocol_docs.documented(text) == set(protocol_docs.MESSAGES), \
        "every declared message has its table"
    assert protocol_docs.render_markdown(text) == text
    assert protocol_docs.main(["markdown", "--check", str(page)]) == 0
    drifted = text.replace("| `retrace` | int |", "| `retrace` | int ≥ 0 |")
    assert protocol_docs.render_markdown(drifted) == text


def changelog_revisions(text: str) -> list[str]:
    """The revisions docs/PROTOCOL.md's "Changelog" section lists, in the page's order."""
    section = text.split("\n## Changelog\n", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"^### (\d+\.\d+)$", section, re.M)


def test_protocol_md_changelog_has_every_revision_up_to_the_current_one_in_order():
    """Raising PROTOCOL_MINOR, or marking a field with a new revision, needs its entry."""
    text = (ROOT / "docs" / "PROTOCOL.md").read_text(encoding="utf-8")
    revisions = changelog_revisions(text)
    assert revisions == [f"{PROTOCOL_VERSION}.{minor}"
                         for minor in range(protocol.PROTOCOL_MINOR + 1)]
    assert text.splitlines()[0].endswith(f"(revision {revisions[-1]})")
    marked = {meta.extra["since"] for cls in protocol.DECLARED
              for hint in get_type_hints(cls, include_extras=True).values()
              for meta in protocol_docs._metas(hint)[1] if meta.extra and "since" in meta.extra}
    assert marked and marked <= set(revisions)
    # The check can fail: an entry left out is found.
    assert changelog_revisions(text.replace("### 1.3\n", "")) != revisions


class ActWithGrip(protocol.Act):
    """The same message with one field more, as a later revision would add it."""

    grip: Annotated[Finite, msgspec.Meta(description="gripper opening",
                                         extra={"since": "1.6"})] = 0.0


def test_a_field_added_to_a_declaration_appears_in_decoding_docs_and_json_schemas():
    assert "| `grip` | finite number (int or float) (optional, 1.6) | gripper opening |" in \
        protocol_docs.table(ActWithGrip).splitlines()
    js = protocol_docs.json_schema(ActWithGrip)
    assert js["properties"]["grip"] == {"type": "number", "description": "gripper opening",
                                        "default": 0.0}
    assert "grip" not in js["required"] and "retrace" in js["required"]
    decoded = ActWithGrip.from_wire(msgpack.packb({**BASES["Act"], "grip": 3}))
    assert decoded.grip == 3.0 and type(decoded.grip) is float
    with pytest.raises(ProtocolError, match="'grip' must be finite"):
        ActWithGrip.from_wire(msgpack.packb({**BASES["Act"], "grip": math.inf}))
    assert decoded.to_wire()["grip"] == 3.0
    assert "grip" not in ActWithGrip(tick=1, robot=1, turn=0.0, speed_step=0, retrace=0,
                                     events=[]).to_wire()


def test_the_recorded_json_schemas_are_the_declared_ones():
    from antnav.viewer.schemas import SCHEMAS

    for cls in protocol.DECLARED:
        if issubclass(cls, protocol.Versioned):
            assert SCHEMAS[f"antnav.{cls.__name__}"] == protocol_docs.json_schema(cls)
    sense = SCHEMAS["antnav.Sense"]
    assert sense["title"] == "antnav.Sense"
    assert sense["required"] == ["v", "tick", "robot", "ir", "light", "x", "y", "heading",
                                 "speed", "target", "events"]
    assert sense["properties"]["ir"]["maxItems"] == 8
    assert sense["properties"]["events"]["items"]["required"] == ["kind", "ir", "light",
                                                                   "target", "other"]
    assert "$ref" not in str(SCHEMAS) and "$defs" not in str(SCHEMAS)


def test_the_runtime_codec_imports_no_generator():
    """antnav/base/protocol.py stands alone: the docs generator imports it, never the reverse."""
    code = "import sys, antnav.base.protocol; sys.exit('antnav.protocol_docs' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], cwd=ROOT).returncode == 0
