"""The pheromone store: pure handlers, the Zenoh shell in-process, and the real
``python -m antnav.pheromone`` process against a router opened by the test."""

from __future__ import annotations

import math
import signal
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

import numpy as np
import pytest
import zenoh

from antnav.base.protocol import (
    AHEAD,
    BEHIND,
    Deposit,
    DepositAck,
    Keys,
    PheromoneBatchQuery,
    PheromoneQuery,
    PheromoneReading,
    ProtocolError,
    TickRefused,
    WorldTick,
    decode_map,
    encode,
    pack,
)
from antnav.base.settings.field_config import FieldConfig
from antnav.base.transport import free_port, open_session
from antnav.pheromone.field import KIND_ATTRACTIVE, KIND_REPULSIVE, PheromoneField
from antnav.pheromone.store import PheromoneStore, decode_field

ROOT = Path(__file__).parents[1]
TIMEOUT = 5.0  # seconds, for every get


def query(x: float, y: float, tick: int, robot: int = 0) -> bytes:
    return encode(PheromoneQuery(tick=tick, robot=robot, x=x, y=y))


def deposit(tick: int, robot: int, seq: int, kind: str, points) -> bytes:
    return encode(Deposit(tick=tick, robot=robot, seq=seq, kind=kind, points=points))


NAN_READ = pack({"v": 1, "tick": 0, "robot": 0, "x": math.nan, "y": 1.0})
MALFORMED = {
    "read": [b"\x93\xc1garbage\xff", b"", pack({"v": 2, "tick": 0, "robot": 0, "x": 1.0,
                                                "y": 1.0}),
             NAN_READ, pack({"v": 1, "tick": -1, "robot": 0, "x": 1.0, "y": 1.0}),
             pack([1, 2, 3]), pack({"v": 1, "tick": 0, "robot": 0, "x": "1", "y": 1.0})],
    "deposit": [bytes(range(256)),
                pack({"v": 1, "tick": 0, "robot": 0, "seq": 0, "kind": "attractive",
                      "points": [[math.nan, 1.0]]}),
                pack({"v": 1, "tick": 0, "robot": 0, "seq": 0, "kind": "none",
                      "points": [[1.0, 1.0]]}),
                pack({"v": 1, "tick": 0, "robot": 0, "seq": 0, "kind": "attractive",
                      "points": [[1.0]]}),
                pack({"v": 0, "tick": 0, "robot": 0, "seq": 0, "kind": "attractive",
                      "points": []})],
}


# ---------------------------------------------------------------------------
# Handlers, no Zenoh


# The concentrations below count a marking action once per cell (legacy's reading).
CELL = FieldConfig(deposit_increment="cell")


@pytest.fixture
def store() -> PheromoneStore:
    return PheromoneStore(PheromoneField(100.0, 50.0, CELL), Keys("unit"))


def test_handlers_round_trip(store):
    store.world_at(3)
    ack = DepositAck.from_wire(store.handle_deposit(deposit(2, 1, 0, "repulsive",
                                                            [(5.0, 5.0), (6.0, 6.0)])))
    assert (ack.robot, ack.seq, ack.cells, ack.duplicate) == (1, 0, 1, False)
    assert PheromoneReading.from_wire(store.handle_read(query(5.0, 5.0, 2))) == \
        PheromoneReading(tick=2, kind="none", concentration=0)
    assert PheromoneReading.from_wire(store.handle_read(query(5.0, 5.0, 3))) == \
        PheromoneReading(tick=3, kind="repulsive", concentration=1)
    ack = DepositAck.from_wire(store.handle_deposit(deposit(2, 1, 0, "repulsive", [(5.0, 5.0)])))
    assert ack.duplicate and ack.cells == 1
    d = decode_field(store.handle_field(None))
    assert (d["rows"], d["cols"], d["cell"], d["sigma_max"]) == (5, 10, 10.0, 40)
    assert d["kinds"][0, 0] == KIND_REPULSIVE and d["conc"][0, 0] == 1
    assert d["stats"]["duplicates"] == 1 and d["stats"]["reads"] == 2


def test_handlers_reject_malformed(store):
    for payload in MALFORMED["read"] + [None]:
        with pytest.raises(ProtocolError):
            store.handle_read(payload)
    for payload in MALFORMED["deposit"]:
        with pytest.raises(ProtocolError):
            store.handle_deposit(payload)


def test_field_query_does_not_commit(store):
    store.world_at(4)
    store.handle_deposit(deposit(4, 0, 0, "attractive", [(5.0, 5.0)]))
    d = decode_field(store.handle_field(None))
    assert d["kinds"][0, 0] == KIND_ATTRACTIVE  # shown...
    # ...but a reading of tick 4 still does not see a deposit of tick 4.
    assert PheromoneReading.from_wire(store.handle_read(query(5.0, 5.0, 4))).kind == "none"


# ---------------------------------------------------------------------------
# Zenoh


def ask(session: zenoh.Session, key: str, payload: bytes | None) -> tuple[bool, bytes]:
    """One get with an explicit timeout; (ok, payload) of its single reply."""
    replies = list(session.get(key, payload=payload, timeout=TIMEOUT))
    assert len(replies) == 1, f"expected one reply on {key}, got {len(replies)}"
    reply = replies[0]
    if reply.ok is not None:
        return True, reply.ok.payload.to_bytes()
    return False, reply.err.payload.to_bytes()


def wait_for(predicate, timeout: float = TIMEOUT) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.02)
    return False


def ask_ok(session: zenoh.Session, key: str, payload: bytes | None) -> bytes:
    ok, data = ask(session, key, payload)
    assert ok, f"error reply: {data!r}"
    return data


@pytest.fixture
def router():
    port = free_port()
    session = open_session("router", listen=[f"tcp/127.0.0.1:{port}"])
    try:
        yield session, port
    finally:
        session.close()


def watch_alive(session: zenoh.Session,
                key: str) -> tuple[threading.Event, threading.Event, object]:
    """Events set when the token at ``key`` appears and when it goes."""
    alive, gone = threading.Event(), threading.Event()

    def on_sample(sample: zenoh.Sample) -> None:  # sets an event only: no work here
        (alive if sample.kind == zenoh.SampleKind.PUT else gone).set()

    sub = session.liveliness().declare_subscriber(key, on_sample, history=True)
    return alive, gone, sub


def exercise(session: zenoh.Session, keys: Keys) -> None:
    """The same checks against an in-process or a subprocess store."""
    r = PheromoneReading.from_wire(ask_ok(session, keys.pheromone_read, query(15.0, 5.0, 0)))
    assert (r.tick, r.kind, r.concentration) == (0, "none", 0)

    ack = DepositAck.from_wire(ask_ok(session, keys.pheromone_deposit, deposit(
        0, 3, 0, "attractive", [(15.0, 5.0), (16.0, 6.0), (25.0, 5.0)])))
    assert (ack.robot, ack.seq, ack.cells, ack.duplicate) == (3, 0, 2, False)
    # Lockstep: not visible at its own tick, visible at the next.
    r = PheromoneReading.from_wire(ask_ok(session, keys.pheromone_read, query(15.0, 5.0, 0)))
    assert r.kind == "none"
    # Tick 1 is refused until the world says it plays it: a put, which may reach the
    # store after a query sent later (a robot asks again, as this does).
    ok, data = ask(session, keys.pheromone_read, query(15.0, 5.0, 1))
    assert not ok and decode_map(data)["code"] == "ahead"
    session.put(keys.world_tick, encode(WorldTick(tick=1)))
    assert wait_for(lambda: ask(session, keys.pheromone_read, query(15.0, 5.0, 1))[0])
    r = PheromoneReading.from_wire(ask_ok(session, keys.pheromone_read, query(15.0, 5.0, 1)))
    assert (r.tick, r.kind, r.concentration) == (1, "attractive", 1)
    ack = DepositAck.from_wire(ask_ok(session, keys.pheromone_deposit, deposit(
        0, 3, 0, "attractive", [(15.0, 5.0), (16.0, 6.0), (25.0, 5.0)])))
    assert ack.duplicate

    # Malformed payloads: an error reply with a reason each, and the store keeps answering.
    for name, key in (("read", keys.pheromone_read), ("deposit", keys.pheromone_deposit)):
        for payload in MALFORMED[name] + [None]:
            ok, data = ask(session, key, payload)
            assert not ok, f"{name} accepted {payload!r}"
            reason = decode_map(data)["error"]
            assert isinstance(reason, str) and reason
        assert ask(session, keys.pheromone_read, query(15.0, 5.0, 1))[0]
    ok, data = ask(session, keys.pheromone_read, NAN_READ)
    assert not ok and "finite" in decode_map(data)["error"]

    d = decode_field(ask_ok(session, keys.pheromone_field, None))
    assert (d["rows"], d["cols"], d["width"], d["height"]) == (30, 40, 400.0, 300.0)
    assert d["kinds"].shape == d["conc"].shape == (30, 40)
    assert d["kinds"][0, 1] == d["kinds"][0, 2] == KIND_ATTRACTIVE
    assert int(np.count_nonzero(d["kinds"])) == 2
    stats = d["stats"]
    refused_ahead = stats["refused_ahead"]
    assert refused_ahead >= 1 and stats["world_tick"] == 1
    rejected = len(MALFORMED["read"]) + len(MALFORMED["deposit"]) + 3 + refused_ahead
    assert stats["rejected"] == rejected and stats["duplicates"] == 1
    assert stats["rejections"] == {"read": len(MALFORMED["read"]) + 2 + refused_ahead,
                                   "deposit": len(MALFORMED["deposit"]) + 1}
    # The field takes no payload or one of this version; anything else is refused.
    assert ask(session, keys.pheromone_field, pack({"v": 1}))[0]
    for payload in (b"\xff\x00", pack({"v": 2}), pack({"v": 1.0})):
        ok, data = ask(session, keys.pheromone_field, payload)
        assert not ok and "version" in decode_map(data)["error"] or "msgpack" in data.decode(
            errors="replace")


def test_store_in_process(router):
    session, port = router
    keys = Keys(f"inproc{uuid.uuid4().hex[:8]}")
    store = PheromoneStore(PheromoneField(400.0, 300.0, CELL), keys)
    stop, ready = threading.Event(), threading.Event()
    with open_session("client", connect=[f"tcp/127.0.0.1:{port}"]) as client:
        alive, gone, sub = watch_alive(session, keys.pheromone_alive)
        thread = threading.Thread(target=store.serve, args=(client, stop, ready), daemon=True)
        thread.start()
        try:
            assert ready.wait(TIMEOUT) and alive.wait(TIMEOUT)
            exercise(session, keys)
        finally:
            stop.set()
            thread.join(TIMEOUT)
        assert not thread.is_alive()
        assert gone.wait(TIMEOUT)
        sub.undeclare()


def start_store(port: int, keys_ns: str, log_path: Path, *extra: str) -> subprocess.Popen:
    log = log_path.open("wb")
    try:
        return subprocess.Popen(
            [sys.executable, "-m", "antnav.pheromone", "--connect", f"tcp/127.0.0.1:{port}",
             "--width", "400", "--height", "300", "--namespace", keys_ns, *extra],
            cwd=ROOT, stdout=log, stderr=subprocess.STDOUT)
    finally:
        log.close()  # the child holds its own descriptor


def stop_process(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.kill()
        proc.wait(TIMEOUT)


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_store_process(router, tmp_path, signum):
    session, port = router
    ns = f"proc{uuid.uuid4().hex[:8]}"
    keys = Keys(ns)
    alive, gone, sub = watch_alive(session, keys.pheromone_alive)
    log_path = tmp_path / "store.log"
    # One marking action adds 1 to each cell (the legacy reading; the default profile's adds 1
    # per point): the concentrations below count batches.
    proc = start_store(port, ns, log_path, "--log-level", "info", "--deposit-increment", "cell")
    try:
        deadline = time.monotonic() + 20.0
        while not alive.wait(0.1):
            assert proc.poll() is None, log_path.read_text()
            assert time.monotonic() < deadline, "store never declared its token"
        if signum == signal.SIGTERM:
            exercise(session, keys)
        else:
            assert ask(session, keys.pheromone_read, query(1.0, 1.0, 0))[0]
        proc.send_signal(signum)
        assert proc.wait(10.0) == 0, log_path.read_text()
        assert gone.wait(TIMEOUT)
        assert "stopped" in log_path.read_text()
    finally:
        stop_process(proc)
        sub.undeclare()


@pytest.mark.parametrize("argv", [
    [],
    ["--connect", "tcp/127.0.0.1:1", "--width", "100"],
    ["--connect", "tcp/127.0.0.1:1", "--width", "-1", "--height", "10"],
    ["--connect", "tcp/127.0.0.1:1", "--width", "10", "--height", "10", "--sigma-max", "0"],
    ["--connect", "tcp/127.0.0.1:1", "--width", "10", "--height", "10", "--namespace", "a b"],
    ["--connect", "tcp/127.0.0.1:1", "--width", "10", "--height", "10", "--bogus"],
])
def test_bad_command_line_exits_non_zero(argv):
    result = subprocess.run([sys.executable, "-m", "antnav.pheromone", *argv], cwd=ROOT,
                            capture_output=True, text=True, timeout=30)
    assert result.returncode != 0
    assert "error" in result.stderr


# ---------------------------------------------------------------------------
# The store's tick guarantee (docs/PROTOCOL.md), whatever the order of requests


def _refused(code: str, handler, *args) -> str:
    with pytest.raises(TickRefused) as info:
        handler(*args)
    assert info.value.code == code
    return str(info.value)


def test_the_store_answers_a_tick_only_as_that_tick(store):
    store.world_at(5)
    store.handle_deposit(deposit(4, 0, 0, "attractive", [(5.0, 5.0)]))
    # Ahead of the world: a read would commit deposits of ticks nobody has finished.
    assert "the world is at tick 5" in _refused(AHEAD, store.handle_read, query(5.0, 5.0, 6))
    assert store.field.pending == 1  # nothing was pulled forward
    _refused(AHEAD, store.handle_read, query(5.0, 5.0, 10**12))
    _refused(AHEAD, store.handle_deposit, deposit(6, 0, 1, "attractive", [(5.0, 5.0)]))
    assert PheromoneReading.from_wire(store.handle_read(query(5.0, 5.0, 5))).kind == \
        "attractive"
    # Behind the horizon: the answer would hold deposits of later ticks.
    assert "after a read for tick 5" in _refused(BEHIND, store.handle_read,
                                                  query(5.0, 5.0, 4))
    # A robot's read on its own key names that robot.
    with pytest.raises(ProtocolError, match="read for robot 0 asked on robot 2's key"):
        store.handle_read(query(5.0, 5.0, 5, robot=0), 2)
    store.handle_read(query(5.0, 5.0, 5, robot=2), 2)
    stats = store.stats()
    assert (stats["refused_ahead"], stats["refused_behind"], stats["world_tick"]) == (3, 1, 5)


def test_the_worlds_batched_read_moves_the_store_on_and_may_go_back(store):
    """read_all is the world's: its tick is the world's (a world resumed from a checkpoint
    reads ticks the store has passed; counted as late reads)."""
    ask = encode(PheromoneBatchQuery(tick=7, robots=[0], x=[5.0], y=[5.0]))
    store.handle_read_all(ask)
    assert store.world_tick == 7
    store.handle_deposit(deposit(7, 0, 0, "attractive", [(5.0, 5.0)]))
    store.handle_read_all(encode(PheromoneBatchQuery(tick=3, robots=[0], x=[5.0], y=[5.0])))
    assert store.world_tick == 7 and store.field.late_reads == 1
    store.handle_world_tick(encode(WorldTick(tick=9)))
    assert store.world_tick == 9
    store.handle_world_tick(encode(WorldTick(tick=2)))  # never backwards
    assert store.world_tick == 9
    with pytest.raises(ProtocolError):
        store.handle_world_tick(b"\x00garbage")


def test_the_field_query_refuses_another_version(store):
    for bad in (pack({"v": 2}), b"\xc1", pack({"v": 1.0})):
        with pytest.raises(ProtocolError):
            store.handle_field(bad)
    decode_field(store.handle_field(pack({"v": 1})))
