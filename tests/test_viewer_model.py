"""The viewer's pure parts: the scene and deposit messages, the view model, the recorder's
file."""

from __future__ import annotations

import base64
import json

import pytest

from antnav.base.protocol import (
    Keys,
    ProtocolError,
    Scene,
    ScenePose,
    decode_control,
    encode,
    encode_control,
    pack,
)
from antnav.viewer.config import ViewerConfig
from antnav.viewer.model import Series, ViewModel
from antnav.viewer.recorder import Recorder, _grid
from antnav.viewer.replay import read_messages, recorded_root
from antnav.viewer.schemas import FOXGLOVE_GRID_TOPIC, FOXGLOVE_SCENE_TOPIC, SCHEMAS, schema_for

K = Keys()


def scene(tick=10, paused=False, state="running", robots=((0, 100.0, 200.0),)) -> Scene:
    return Scene(tick=tick, ticks=1000, state=state, paused=paused,
                 robots=[ScenePose(robot=r, x=x, y=y, heading=90.0, speed=2.0, target=1)
                         for r, x, y in robots],
                 per_robot=[{"robot": r, "captures": 1, "collisions": 2} for r, *_ in robots],
                 totals={"captures": 1, "collisions": 2, "monotony": 0})


def field(kinds=(0, 1, 2, 0), conc=(0, 3, 5, 0)) -> dict:
    return {"v": 1, "cell": 10.0, "width": 20.0, "height": 20.0, "rows": 2, "cols": 2,
            "sigma_max": 40, "kinds": bytes(kinds), "conc": bytes(conc), "stats": {}}


def test_scene_round_trips_and_rejects_what_is_malformed():
    s = scene()
    assert Scene.from_wire(encode(s)) == s
    wire = s.to_wire()
    for broken, reason in ((dict(wire, paused=1), "paused"),
                           (dict(wire, robots={}), "robots"),
                           (dict(wire, robots=[dict(wire["robots"][0], x=float("nan"))]), "x"),
                           ({k: v for k, v in wire.items() if k != "totals"}, "totals"),
                           (dict(wire, v=2), "version")):
        with pytest.raises(ProtocolError, match=reason):
            Scene.from_wire(pack(broken))


def test_control_knows_pause_and_resume():
    assert [decode_control(encode_control(c)) for c in ("stop", "pause", "resume")] == \
        ["stop", "pause", "resume"]
    with pytest.raises(ProtocolError):
        decode_control(encode_control("rewind"))


def test_model_state_follows_the_world():
    m = ViewModel(K, mode="live", source="tcp/127.0.0.1:1")
    assert m.state == "unreachable"
    m.on_connected(True)
    assert m.state == "unreachable"  # connected, but no world token yet
    m.on_liveliness(K.world_alive, True)
    assert m.state == "waiting"
    m.ingest(K.world_scene, scene().to_wire())
    assert m.state == "running"
    m.ingest(K.world_scene, scene(tick=20, paused=True).to_wire())
    assert m.state == "paused"
    m.ingest(K.world_scene, scene(tick=30, state="finished").to_wire())
    m.on_liveliness(K.world_alive, False)
    assert m.state == "finished"  # the world is gone, but it finished: the last state stays
    texts = [line["text"] for line in m.log]
    assert "paused at tick 20" in texts and "world gone" in texts


def test_model_notes_robots_coming_and_going_and_counts_garbage():
    m = ViewModel(K)
    m.on_liveliness(K.robot_alive(3), True)
    m.on_liveliness(K.robot_alive(3), False)
    m.on_liveliness(f"{K.root}/alive/robot/x", True)
    m.ingest(K.world_scene, {"v": 1, "tick": "ten"})
    m.ingest(K.world_status, {"v": 7})
    m.ingest(K.pheromone_field, {"v": 1, "rows": 2, "cols": 2, "kinds": b"", "conc": b"",
                                 "cell": 1.0, "sigma_max": 40})
    assert [line["text"] for line in m.log] == ["robot 3 attached", "robot 3 left"]
    assert m.rejections.total == 4 and m.scene is None and m.field is None


def test_frames_carry_the_arena_and_field_only_when_new():
    m = ViewModel(K)
    m.ingest(K.world_info, {"v": 1, "scenario": {"name": "fig4"}, "config": {}})
    m.ingest(K.pheromone_field, field())
    m.ingest(K.world_scene, scene().to_wire())
    m.ingest(K.pheromone_deposits, {"v": 1, "tick": 3, "robot": 0, "seq": 0,
                                    "kind": "repulsive", "points": [[1.0, 2.0]]})
    first = m.frame()
    assert first["info"]["scenario"]["name"] == "fig4"
    assert base64.b64decode(first["field"]["kinds"]) == bytes((0, 1, 2, 0))
    assert first["field"]["attractive"] == 1 and first["field"]["repulsive"] == 1
    assert first["per_robot"][0]["repulsive_deposits"] == 1
    again = m.frame(first["info_version"], first["field_version"])
    assert "info" not in again and "field" not in again
    m.ingest(K.pheromone_field, field())  # the same field: nothing to redraw
    assert m.field_version == first["field_version"]
    json.dumps(again)  # a frame is plain JSON


def test_series_thins_itself_and_starts_over_for_a_new_run():
    s = Series(limit=8)
    for tick in range(0, 1000, 10):
        s.add(tick, {"captures": tick // 100})
    assert len(s.ticks) < 8 and s.ticks[0] == 0
    assert s.ticks == sorted(s.ticks) and s.captures[-1] == s.ticks[-1] // 100
    s.add(0, {})
    assert s.ticks == [0]


def test_recording_round_trip_and_the_foxglove_views(tmp_path):
    path = tmp_path / "r.mcap"
    rec = Recorder(path, Keys("lab/a"))
    k = rec.keys
    info = {"v": 1, "scenario": {"width": 100.0, "height": 100.0, "targets": [{"x": 1, "y": 2}],
                                 "obstacles": [{"x0": 0, "y0": 0, "x1": 5, "y1": 5}]},
            "config": {"body": {"radius": 35.0}}}
    rec.record(k.world_info, info, at_ns=1_000)
    rec.record(k.world_scene, scene().to_wire(), at_ns=2_000)
    rec.record(k.world_scene, scene(robots=()).to_wire(), at_ns=2_500)
    rec.record(k.pheromone_field, field(), at_ns=3_000)
    rec.liveliness(k.robot_alive(0), True, at_ns=4_000)
    with pytest.raises(ValueError):
        rec.record(k.sense(0), {"v": 1, "x": float("inf")})
    rec.close()
    assert recorded_root(path) == "antnav/v1/lab/a"
    got = read_messages(path)
    assert [t for t, *_ in got] == [k.world_info, k.world_scene, k.world_scene,
                                    k.pheromone_field, k.robot_alive(0)]
    assert got[1][2] == json.loads(json.dumps(scene().to_wire()))
    assert base64.b64decode(got[3][2]["conc"]) == bytes((0, 3, 5, 0))
    grid = _grid(field(), 0)
    assert grid["data"] == bytes((0, 3, 251, 0))  # + attractive, - repulsive, as int8
    assert rec.counts[FOXGLOVE_SCENE_TOPIC] == 2 and rec.counts[FOXGLOVE_GRID_TOPIC] == 1


def test_every_recorded_key_has_a_schema():
    for key, name in ((K.sense(3), "antnav.Sense"), (K.act(3), "antnav.Act"),
                      (K.world_status, "antnav.Status"), (K.world_scene, "antnav.Scene"),
                      (K.world_control, "antnav.Control"), (K.pheromone_deposits,
                                                            "antnav.Deposit"),
                      (K.pheromone_field, "antnav.Field"), (K.world_info, "antnav.WorldInfo"),
                      (K.robot_alive(1), "antnav.Liveliness"), (f"{K.root}/other", "antnav.Map")):
        assert schema_for(K, key) == name
        assert SCHEMAS[name]["title"] == name
    assert ViewerConfig().frame_hz > 0
