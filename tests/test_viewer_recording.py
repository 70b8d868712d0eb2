"""launch.py --record: the MCAP file holds every message of the run, and replays."""

from __future__ import annotations

import base64
import json
import subprocess
import sys
import urllib.request
from collections import Counter

import pytest
from mcap.reader import make_reader
from swarm_helpers import ROOT, Launch, kill_all, load_summary, start_module, wait_until

from antnav.base.protocol import Keys
from antnav.base.transport import free_port
from antnav.viewer.schemas import FOXGLOVE_GRID_TOPIC, FOXGLOVE_SCENE_TOPIC, SCHEMAS
from antnav.world.results import FIELD_FILE, comparable

K = Keys()
TICKS, ROBOTS = 300, 2


def run(*args: str) -> tuple[int, str]:
    launch = Launch(*args)
    try:
        code, _, err = launch.wait(timeout=120)
    finally:
        launch.close()
    return code, err


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """One recorded run and its twin without a recording."""
    tmp = tmp_path_factory.mktemp("rec")
    common = ("--robots", str(ROBOTS), "--ticks", str(TICKS), "--seed", "4")
    code, err = run(*common, "--record", str(tmp / "run.mcap"), "--out", str(tmp / "rec"))
    assert code == 0, err
    code, err = run(*common, "--inprocess", "--out", str(tmp / "plain"))  # the quicker twin
    assert code == 0, err
    return tmp


def read(path):
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        messages = [(channel.topic, schema.name, json.loads(m.data), m.log_time)
                    for schema, channel, m in reader.iter_messages(log_time_order=True)]
    return summary, messages


def test_recording_changes_nothing_in_the_results(recorded):
    a, b = load_summary(recorded / "rec"), load_summary(recorded / "plain")
    for s in (a, b):
        s.pop("rejections", None)
    assert comparable(a) == comparable(b)
    assert (recorded / "rec" / "events.csv").read_text() == \
        (recorded / "plain" / "events.csv").read_text()
    assert (recorded / "rec" / FIELD_FILE).read_text() == \
        (recorded / "plain" / FIELD_FILE).read_text()


def test_recording_holds_every_message_the_run_sent(recorded):
    summary, messages = read(recorded / "run.mcap")
    counts = Counter(topic for topic, *_ in messages)
    # The file's own statistics agree with what is in it.
    stats = summary.statistics.channel_message_counts
    assert {summary.channels[c].topic: n for c, n in stats.items()} == dict(counts)
    for channel in summary.channels.values():
        assert channel.message_encoding == "json"
        assert summary.schemas[channel.schema_id].encoding == "jsonschema"
    for topic, schema, message, _ in messages:  # every message has its schema's fields
        assert set(SCHEMAS[schema].get("required", [])) <= set(message), (topic, schema)

    run_summary = load_summary(recorded / "rec")
    for rid in range(ROBOTS):
        # One sense and one act per robot and tick, all of them, each once.
        senses = [m for t, _, m, _ in messages if t == K.sense(rid)]
        acts = [m for t, _, m, _ in messages if t == K.act(rid)]
        assert sorted(m["tick"] for m in senses) == list(range(TICKS))
        assert sorted(m["tick"] for m in acts) == list(range(TICKS))
    statuses = [m for t, _, m, _ in messages if t == K.world_status]
    states = Counter(m["state"] for m in statuses)
    # Published at 0 (running), every 100 ticks and at the end; "waiting" came before us.
    assert states["running"] == 1 + TICKS // 100 and states["finished"] == 1
    assert states["waiting"] <= 1
    all_scenes = [m for t, _, m, _ in messages if t == K.world_scene]
    # The recorder asked for one as it connected, before the run started ...
    assert [s["state"] for s in all_scenes].count("waiting") == 1
    # ... and the world published one at tick 0, every 10 ticks, and as the run finished.
    scenes = [s for s in all_scenes if s["state"] != "waiting"]
    assert [s["tick"] for s in scenes] == [0, *range(10, TICKS + 1, 10), TICKS]
    assert scenes[-1]["state"] == "finished"
    assert scenes[-1]["per_robot"] == json.loads(json.dumps(run_summary["per_robot"]))
    # A scene's poses are those the same tick's senses carried.
    by_tick = {(m["tick"], m["robot"]): m for t, _, m, _ in messages if t.endswith("/sense")}
    for scene in scenes[:-1]:
        for pose in scene["robots"]:
            sense = by_tick.get((scene["tick"], pose["robot"]))
            if sense is not None:
                assert (pose["x"], pose["y"], pose["heading"]) == \
                    (sense["x"], sense["y"], sense["heading"])
    # Every deposit the store accepted, once; the final field as the world wrote it.
    fields = [m for t, _, m, _ in messages if t == K.pheromone_field]
    final = fields[-1]
    deposits = [m for t, _, m, _ in messages if t == K.pheromone_deposits]
    assert len(deposits) == final["stats"]["deposits"] - final["stats"]["duplicates"] > 0
    assert len({(d["robot"], d["seq"]) for d in deposits}) == len(deposits)
    written = json.loads((recorded / "rec" / FIELD_FILE).read_text())
    cols = written["cols"]
    kinds = base64.b64decode(final["kinds"])
    assert [list(kinds[r * cols:(r + 1) * cols]) for r in range(written["rows"])] == \
        written["kinds"]
    assert counts[K.world_info] >= 1
    assert counts[K.world_control] == 0  # nobody sent one
    for key in (K.world_alive, K.pheromone_alive, K.robot_alive(0), K.robot_alive(1)):
        assert counts[key] >= 1
    # What Foxglove draws: one scene update per scene, one grid per field snapshot.
    assert counts[FOXGLOVE_SCENE_TOPIC] == len(all_scenes)
    assert counts[FOXGLOVE_GRID_TOPIC] == len(fields)
    update = [m for t, _, m, _ in messages if t == FOXGLOVE_SCENE_TOPIC][-1]
    assert {e["id"] for e in update["entities"]} == {"arena", "robot/0", "robot/1"}


def test_replay_serves_the_recorded_run(recorded):
    port = free_port()
    url = f"http://127.0.0.1:{port}/state.json"
    viewer = start_module("antnav.viewer", "--replay", str(recorded / "run.mcap"), "--speed", "20",
                          "--port", str(port))

    def state():
        try:
            with urllib.request.urlopen(url, timeout=1.0) as resp:
                return json.loads(resp.read())
        except OSError:
            return None

    try:
        assert wait_until(lambda: (s := state()) is not None and s["replay"]["done"],
                          timeout=30), state()
        frame = state()
        _, messages = read(recorded / "run.mcap")
        last = [m for t, _, m, _ in messages if t == K.world_scene][-1]
        assert frame["mode"] == "replay" and frame["state"] == "finished"
        assert frame["tick"] == TICKS and frame["robots"] == last["robots"]
        assert frame["info"]["scenario"]["name"] == "fig4"
        assert frame["field"]["kinds"] == [m for t, _, m, _ in messages
                                           if t == K.pheromone_field][-1]["kinds"]
        assert len(frame["series"]["tick"]) > 10
    finally:
        kill_all([viewer])


@pytest.mark.parametrize("content", [None, b"not an mcap file"])
def test_replay_of_a_bad_file_says_what_is_wrong(tmp_path, content):
    path = tmp_path / "bad.mcap"
    if content is not None:
        path.write_bytes(content)
    proc = subprocess.run([sys.executable, "-m", "antnav.viewer", "--replay", str(path)], cwd=ROOT,
                          capture_output=True, text=True, timeout=30)
    assert proc.returncode == 2
    assert "bad.mcap" in proc.stderr and "Traceback" not in proc.stderr
