"""Hostile input everywhere: every key each process listens on, every file each one reads.

Handlers are fuzzed directly (fast, thousands of cases), then every key is fuzzed over Zenoh
while a real run goes on, and that run must end exactly as an undisturbed one.
"""

from __future__ import annotations

import json

import msgpack
import pytest
from fuzz_payloads import payloads
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from swarm_helpers import Launch, load_summary, start_module, wait_until
from world_harness import memory_server

from antnav.base.protocol import (
    Act,
    Deposit,
    Keys,
    Leave,
    PheromoneBatchQuery,
    PheromoneQuery,
    ProtocolError,
    Sense,
    Status,
    decode_control,
)
from antnav.base.settings.world_config import WorldConfig
from antnav.base.transport import free_port, open_session
from antnav.pheromone.field import PheromoneField
from antnav.pheromone.journal import FieldJournal, JournalError
from antnav.pheromone.store import PheromoneStore
from antnav.robot import persistence as robot_checkpoint
from antnav.robot.node import RobotNode
from antnav.world import checkpoint as world_checkpoint
from antnav.world.results import FIELD_FILE, comparable
from antnav.world.scenario import ScenarioError, load_scenario
from antnav.world.server import WorldServer
from antnav.world.sim import World
from antnav.world.wire import ActArrived, ControlArrived, LeaveArrived

INTS = st.integers(-2**63, 2**63 - 1)  # what msgpack can carry
FUZZ = settings(max_examples=400, deadline=None, database=None,
                suppress_health_check=list(HealthCheck))


def _decodes(decode, payload: bytes):
    try:
        return decode(payload)
    except ProtocolError:
        return None


# -- each handler, directly --------------------------------------------------------------


def _field_state(field: PheromoneField) -> tuple:
    s = field.state()
    return s["kinds"], s["conc"], len(s["pending"]), s["horizon"], str(s["seen"])


@FUZZ
@given(payloads(), st.sampled_from(["read", "deposit", "field"]))
def test_the_store_rejects_bad_queries_and_its_field_is_untouched(payload, which):
    store = PheromoneStore(PheromoneField(300, 200), Keys())
    store.handle_deposit(msgpack.packb({"v": 1, "tick": 0, "robot": 0, "seq": 0,
                                        "kind": "attractive", "points": [[5.0, 5.0]]}))
    before = _field_state(store.field)
    handler = {"read": store.handle_read, "deposit": store.handle_deposit,
               "field": store.handle_field}[which]
    try:
        handler(payload)
    except ValueError:  # ProtocolError included: what the store answers with reply_err
        assert _field_state(store.field) == before
        return
    if which == "field":
        assert _field_state(store.field) == before  # looking never changes the field


def _server() -> WorldServer:
    return memory_server(3, ticks=10)  # tick 0 in play: its Senses went out


@FUZZ
@given(payloads(), st.sampled_from([0, 1, 2, 77]))
def test_the_world_rejects_bad_commands_and_counts_each(payload, key_robot):
    server = _server()
    key = Keys().act(key_robot)
    server.link.arrive(ActArrived(key, payload))
    server.step()
    act = _decodes(Act.from_wire, payload)
    valid = (act is not None and act.robot == key_robot and act.tick == 0
             and act.robot in server.world.robots)
    assert server.intake.acts == ({act.robot: act} if valid else {})
    assert server.rejections.total == (0 if valid else 1)
    assert server.world.tick == 0


@FUZZ
@given(payloads())
def test_the_world_ignores_bad_control_messages(payload):
    server = _server()
    server.link.arrive(ControlArrived(payload))
    server.step()
    stop = _decodes(decode_control, payload) == "stop"
    assert server.stop_requested.is_set() == stop
    assert server.rejections.total == (0 if _decodes(decode_control, payload) else 1)


@FUZZ
@given(payloads(), st.sampled_from([0, 1, 77]))
def test_the_world_takes_a_leave_only_in_its_own_robots_name(payload, key_robot):
    server = _server()
    server.link.arrive(LeaveArrived(Keys().leave(key_robot), payload))
    server.step()
    leave = _decodes(Leave.from_wire, payload)
    valid = leave is not None and leave.robot == key_robot
    assert server.rejections.total == (0 if valid else 1)
    assert server.presence.leaving == ({key_robot} if valid and key_robot in (0, 1) else set())
    assert set(server.world.robots) == {0, 1, 2}  # tokens still up: nobody has left yet


def _node() -> RobotNode:
    info = {"seed": 1, "pheromone": True, "run_config": {},
            "body": WorldConfig().body.announce()}
    return RobotNode(None, 0, Keys(), info=info)


@FUZZ
@given(payloads())
def test_a_robot_rejects_bad_senses_and_status_and_its_brain_is_untouched(payload):
    node = _node()
    before = json.dumps(node.brain.state(), sort_keys=True, default=str)
    sense = node._decode_sense(payload)
    valid = _decodes(Sense.from_wire, payload)
    assert (sense is None) == (valid is None or valid.robot != 0)
    node._on_status(payload)
    status = _decodes(Status.from_wire, payload)
    assert node.finished == (status is not None and status.state == "finished")
    assert json.dumps(node.brain.state(), sort_keys=True, default=str) == before


# -- every file a process reads -----------------------------------------------------------


@FUZZ
@given(st.binary(max_size=300) | st.text(max_size=300).map(str.encode)
       | st.builds(lambda d: json.dumps(d).encode(),
                   st.dictionaries(st.sampled_from(["name", "width", "height", "obstacles",
                                                    "targets", "robots", "ticks", "starts"]),
                                   st.recursive(st.none() | st.floats() | st.integers()
                                                | st.text(max_size=5),
                                                lambda c: st.lists(c, max_size=4),
                                                max_leaves=8))),
       st.sampled_from([".json", ".toml"]))
def test_scenario_files_that_do_not_parse_name_the_file(tmp_path_factory, content, suffix):
    path = tmp_path_factory.mktemp("scn") / f"bad{suffix}"
    path.write_bytes(content)
    try:
        load_scenario(str(path))
    except ScenarioError as exc:
        assert path.name in str(exc)


@FUZZ
@given(st.binary(max_size=200) | st.builds(lambda d: json.dumps(d).encode(),
                                          st.dictionaries(st.sampled_from(
                                              ["format", "robot", "tick", "brain"]),
                                              st.integers() | st.text(max_size=4)
                                              | st.lists(st.integers(), max_size=3))))
def test_robot_checkpoints_that_do_not_parse_name_the_file(tmp_path_factory, content):
    path = tmp_path_factory.mktemp("ckpt") / "robot-0.json"
    path.write_bytes(content)
    node = _node()
    with pytest.raises(robot_checkpoint.CheckpointError, match="robot-0.json"):
        robot_checkpoint.load(node.brain, path)


@FUZZ
@given(st.binary(max_size=200) | st.builds(msgpack.packb, st.dictionaries(
    st.sampled_from(["v", "tick", "robots", "seed", "scenario"]),
    INTS | st.text(max_size=4) | st.lists(INTS, max_size=3))))
@example(b"\x81\x90\x00")  # a map whose key is a list: msgpack raises TypeError
def test_world_checkpoints_that_do_not_parse_are_refused(tmp_path_factory, content):
    path = tmp_path_factory.mktemp("wck") / world_checkpoint.CHECKPOINT_FILE
    path.write_bytes(content)
    try:
        state = world_checkpoint.load(path)
    except world_checkpoint.CheckpointError as exc:
        assert path.name in str(exc)
        return
    with pytest.raises(ValueError):  # loads as msgpack, but is no state of this world
        world_checkpoint.restore_world(World(load_scenario("fig4"), WorldConfig()), state)


@FUZZ
@given(st.binary(max_size=200), st.binary(max_size=200))
def test_store_state_folders_that_do_not_parse_name_the_file(tmp_path_factory, snap, log):
    folder = tmp_path_factory.mktemp("state")
    good = FieldJournal(folder, PheromoneField(300, 200))
    good.load()
    good.close()
    (folder / "field-snapshot.msgpack").write_bytes(snap)
    try:
        FieldJournal(folder, PheromoneField(300, 200)).load()
    except JournalError as exc:
        assert "field-snapshot.msgpack" in str(exc) or "field-log" in str(exc)


# -- every key over Zenoh, during a run ---------------------------------------------------


def test_fuzzing_every_key_during_a_run_changes_nothing(tmp_path):
    port = free_port()
    common = ("--robots", "3", "--ticks", "2500", "--scenario", "fig6b", "--seed", "5")
    keys = Keys()
    sent = {"put": 0, "get": 0, "errors": 0}
    real = (0, 1, 2)

    def key_robot(key: str) -> int | None:
        try:
            return Keys.robot_of(key)
        except ProtocolError:
            return None

    def harmless(key: str, payload: bytes) -> bool:
        """Only input a process must refuse: a valid command would rightly change the run."""
        if "/act" in key:
            act = _decodes(Act.from_wire, payload)
            return act is None or act.robot not in real or key_robot(key) != act.robot
        if "/sense" in key:
            sense = _decodes(Sense.from_wire, payload)
            return sense is None or key_robot(key) != sense.robot
        if key == keys.world_status:
            return _decodes(Status.from_wire, payload) is None
        if key == keys.world_control:
            return _decodes(decode_control, payload) is None
        if key == keys.pheromone_read:
            return _decodes(PheromoneQuery.from_wire, payload) is None
        if key == keys.pheromone_read_all:
            return _decodes(PheromoneBatchQuery.from_wire, payload) is None
        if key == keys.pheromone_deposit or key.endswith("/deposit"):
            deposit = _decodes(Deposit.from_wire, payload)
            return deposit is None or (key != keys.pheromone_deposit
                                       and key_robot(key) != deposit.robot)
        return True

    put_keys = [keys.act(0), keys.act(2), keys.act(77), keys.sense(1), keys.world_status,
                keys.world_control, "antnav/v1/robot/x/act", "antnav/v1/robot/1/act/extra"]
    get_keys = [keys.pheromone_read, keys.pheromone_read_all, keys.pheromone_deposit,
                keys.deposit(0), keys.deposit(2), keys.pheromone_field, keys.world_info]
    # Drawn before the run, so hypothesis's own work does not compete with it for the CPU;
    # sent over and over while the run lasts.
    cases: list[tuple[str, bytes]] = []

    @settings(max_examples=1500, deadline=None, database=None, derandomize=True,
              suppress_health_check=list(HealthCheck))
    @given(st.sampled_from(put_keys + get_keys), payloads())
    def draw(key, payload):
        if harmless(key, payload):
            cases.append((key, payload))

    draw()
    assert len(cases) > 1000
    launch = Launch(*common, "--port", str(port), "--out", str(tmp_path / "fuzzed"))
    try:
        with open_session("client", connect=[f"tcp/127.0.0.1:{port}"]) as session:
            assert wait_until(lambda: (tmp_path / "fuzzed" / "summary.json").exists(), 60)
            # A presence under a key that names no robot id must be refused too.
            token = session.liveliness().declare_token(keys.robot_alive("nobody"))
            while launch.proc.poll() is None:
                for key, payload in cases:
                    if key in get_keys:
                        for reply in session.get(key, payload=payload, timeout=2.0):
                            sent["errors"] += reply.err is not None
                        sent["get"] += 1
                    else:
                        session.put(key, payload)
                        sent["put"] += 1
                    if launch.proc.poll() is not None:
                        break
            token.undeclare()
        code, _, err = launch.wait(timeout=120)
    finally:
        launch.close()
    assert code == 0, err
    assert sent["put"] + sent["get"] > 2000 and sent["errors"] > 100, sent
    fuzzed = load_summary(tmp_path / "fuzzed")
    assert fuzzed["ticks"] == 2500
    rejections = fuzzed.pop("rejections")
    assert rejections["robot/act"] > 100 and rejections["world/control"] > 10
    assert rejections["alive"] >= 1
    # Each rejection is logged at most once per 5 s and place, with its count, not once each.
    for name in ("world", "pheromone", "robot-1"):
        log = (tmp_path / "fuzzed" / "logs" / f"{name}.log").read_text()
        assert 0 < log.count("rejected on") < 60, name

    clean = Launch(*common, "--inprocess", "--out", str(tmp_path / "clean"))
    code, _, err = clean.wait(timeout=120)
    clean.close()
    assert code == 0, err
    reference = load_summary(tmp_path / "clean")
    reference.pop("rejections", None)
    assert comparable(fuzzed) == comparable(reference)
    for name in ("events.csv", FIELD_FILE):
        assert (tmp_path / "fuzzed" / name).read_text() == (tmp_path / "clean" / name).read_text()


def test_a_run_config_that_does_not_parse_is_named(tmp_path):
    bad = tmp_path / "run_config.json"
    bad.write_text("{not json")
    proc = start_module("antnav.world", "--listen", "tcp/127.0.0.1:0", "--run-config", str(bad),
                        stderr=-1, text=True)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 2 and "run_config.json" in err
