"""The world server through its states: waiting, paused before the first tick, running,
paused, resumed, restarted from a checkpoint and finished, with peers sending anything at
any time (a peer once could crash the world)."""

from __future__ import annotations

import ast
import csv
import json
import queue
import shutil
import tempfile
import time
from pathlib import Path

import msgpack
import zenoh
from hypothesis import HealthCheck, event, settings
from hypothesis import strategies as st
from hypothesis.control import currently_in_test_context
from hypothesis.stateful import (
    RuleBasedStateMachine,
    initialize,
    invariant,
    precondition,
    rule,
)

from antnav.base.protocol import (
    Act,
    ActRefused,
    PheromoneBatchQuery,
    PheromoneBatchReading,
    ProtocolError,
    Scene,
    Sense,
    decode_control,
    encode,
    encode_control,
    pack,
)
from antnav.base.settings.world_config import WorldConfig
from antnav.base.transport import free_port, zenoh_config
from antnav.world import checkpoint
from antnav.world.checkpoint import CHECKPOINT_FILE, restore_world, world_state
from antnav.world.results import FIELD_FILE
from antnav.world.scenario import load_scenario
from antnav.world.server import ServerOptions, WorldServer
from antnav.world.sim import World
from antnav.world.wire import (
    ActArrived,
    ControlArrived,
    InfoAsked,
    JoinAsked,
    MemoryLink,
    MemoryQuery,
    RobotToken,
    SceneAsked,
    StoreToken,
)
from tests.fuzz_payloads import broken_message, msgpack_values, truncated
from tests.swarm_helpers import kill_all, start_module, wait_until
from tests.world_harness import KEYS, FakeTime, memory_server


def test_an_act_while_paused_before_the_first_tick_is_refused_and_the_run_goes_on(tmp_path):
    """As a new user found it: a "pause" (from the viewer) before tick 0, then an Act for
    tick 0 from robot 0. The world died of it (AttributeError: no ``_acts`` yet); it must
    refuse the Act (no Sense of tick 0 was sent), tell the robot why, and play the run once
    it is resumed."""
    port = free_port()
    out = tmp_path / "run"
    world = start_module("antnav.world", "--listen", f"tcp/127.0.0.1:{port}", "--robots", "1",
                         "--ticks", "5", "--pheromone", "off", "--out", str(out),
                         "--scenario", "fig6b", stderr=-1, text=True)
    conf = zenoh_config("client", connect=[f"tcp/127.0.0.1:{port}"])
    got: queue.SimpleQueue = queue.SimpleQueue()
    try:
        with zenoh.open(conf) as s:
            world_up = s.liveliness().declare_subscriber(KEYS.world_alive, history=True)
            assert wait_until(lambda: world_up.try_recv() is not None, 60), "no world"
            subs = [s.declare_subscriber(KEYS.world_scene, lambda smp: got.put(
                        ("scene", Scene.from_wire(smp.payload.to_bytes())))),
                    s.declare_subscriber(KEYS.sense(0), lambda smp: got.put(
                        ("sense", Sense.from_wire(smp.payload.to_bytes())))),
                    s.declare_subscriber(KEYS.error(0), lambda smp: got.put(
                        ("error", ActRefused.from_wire(smp.payload.to_bytes()))))]
            s.put(KEYS.world_control, encode_control("pause"))

            def paused() -> bool:  # the world has taken the pause (asked, not assumed)
                return any(r.ok is not None and Scene.from_wire(r.ok.payload.to_bytes()).paused
                           for r in s.get(KEYS.world_scene, timeout=2.0))

            assert wait_until(paused, 30), "the world did not take the pause"
            token = s.liveliness().declare_token(KEYS.robot_alive(0))

            def next_of(kind: str, timeout: float = 30.0):
                deadline = time.monotonic() + timeout
                while time.monotonic() < deadline:
                    assert world.poll() is None, f"the world died: {world.communicate()[1]}"
                    try:
                        what, message = got.get(timeout=0.2)
                    except queue.Empty:
                        continue
                    if what == kind:
                        return message
                raise AssertionError(f"no {kind} within {timeout} s")

            scene = next_of("scene")
            while not scene.paused:
                scene = next_of("scene")
            assert scene.tick == 0 and [p.robot for p in scene.robots] == [0]
            s.put(KEYS.act(0), encode(Act.coast(0, 0)))
            refused = next_of("error")
            assert refused.reason == "wrong_tick" and refused.tick == 0, refused
            assert world.poll() is None, world.communicate()[1]
            s.put(KEYS.world_control, encode_control("resume"))
            for tick in range(5):
                sense = next_of("sense")
                assert sense.tick == tick
                s.put(KEYS.act(0), encode(Act(tick=tick, robot=0, turn=1.0, speed_step=0,
                                              retrace=0, events=[])))
            code = world.wait(timeout=30)
            token.undeclare()
            for sub in subs:
                sub.undeclare()
        err = world.stderr.read()
        assert code == 0, err
        summary = json.loads((out / "summary.json").read_text())
        assert summary["complete"] and summary["ticks"] == 5
        assert summary["act_refusals"]["wrong_tick"] == 1, summary["act_refusals"]
    finally:
        kill_all([world])


# -- the same states, in-process: a hypothesis state machine -------------------------------

ROBOTS = (0, 1)
TICKS = 14
CHECKPOINT_EVERY = 4
SCENARIO = "fig6b"
SEED = 3
GRACE_S = 5.0
# Garbage as it reaches the world: the hub drops what is over 4 KiB on robot/*/act,
# world/control and the world's queryables before any process sees it (Keys.size_limits).
GARBAGE = st.one_of(st.binary(max_size=200), truncated(), broken_message(),
                    st.builds(msgpack.packb, msgpack_values))


def honest_act(tick: int, rid: int) -> Act:
    """What robot ``rid`` answers to the Sense of ``tick``: a function of both alone, so a
    Sense answered twice (a resend, a restarted world) gets the same Act."""
    h = tick * 7 + rid * 3
    return Act(tick=tick, robot=rid, turn=float(h % 31 - 15), speed_step=h % 3 - 1,
               retrace=3 if h % 13 == 0 else 0, events=["monotony"] if h % 17 == 0 else [],
               cause="timeout" if h % 17 == 0 else "")


def concentration(tick: int, rid: int) -> int:
    return (tick + rid) % 4


def fake_store(junk: list):
    """A store that answers every batched read (after whatever ``junk`` holds: garbage or
    error replies, which the world must pass over)."""
    def answer(payload: bytes) -> list:
        query = PheromoneBatchQuery.from_wire(payload)
        concs = [concentration(query.tick, r) for r in query.robots]
        return [*junk, encode(PheromoneBatchReading(
            tick=query.tick, kinds=["attractive" if c else "none" for c in concs],
            concentrations=concs))]
    return answer


def fake_field() -> list:
    return [pack({"v": 1, "cell": 10.0, "width": 600.0, "height": 600.0, "rows": 60,
                  "cols": 60, "sigma_max": 40, "kinds": bytes(3600), "conc": bytes(3600),
                  "stats": {}})]


def comparable_state(world: World) -> dict:
    state = world_state(world)
    del state["events_logged"], state["trails_logged"]  # a resumed world loads old rows
    return state


def csv_rows(path: Path) -> list[list[str]]:
    with open(path, newline="") as f:
        return list(csv.reader(f))[1:]


class WorldStates(RuleBasedStateMachine):
    """A world in memory through waiting, paused before the first tick, running, paused,
    resumed, restarted from its checkpoint and finished, while honest robots answer their
    Senses and peers send Acts, controls, queries and garbage at any time. The world never
    raises, and a shadow World stepped with the honest robots' Acts alone stays equal to
    it, tick for tick: what it refused changed nothing."""

    def __init__(self) -> None:
        super().__init__()
        # In memory where there is a tmpfs: a checkpoint is fsynced.
        shm = Path("/dev/shm")
        self.dir = Path(tempfile.mkdtemp(prefix="world-states-",
                                         dir=shm if shm.is_dir() else None))
        self.now = FakeTime()
        self.junk: list = []
        self.server: WorldServer | None = None
        self.link: MemoryLink | None = None
        self.shadow: World | None = None
        self.events: list[tuple[int, int, str]] = []  # every row events.csv must hold
        self.trails: list[tuple[int, int, float]] = []
        self._events_before = 0  # rows logged before the shadow started (a resumed world's)
        self._trails_before = 0
        self._noted: int | None = None  # the tick whose readings the shadow has noted
        self.read = 0  # how many of link.senses the robots have seen
        self.newest: dict[int, int] = {}  # robot -> the tick of the newest Sense it got
        self.queries: list[MemoryQuery] = []
        self.finished = False
        self.restarts = 0
        self.turns = 0  # messages sent: the run ends only after a few states were visited

    def teardown(self) -> None:
        shutil.rmtree(self.dir, ignore_errors=True)

    # -- driving ------------------------------------------------------------------

    def _new_world(self) -> World:
        return World(load_scenario(SCENARIO), WorldConfig(), seed=SEED)

    def _start(self, resume: bool) -> None:
        self.link = MemoryLink(store=fake_store(self.junk), field=fake_field)
        options = ServerOptions(ticks=TICKS, expected_robots=list(ROBOTS), pheromone=True,
                                out=self.dir, checkpoint_every=CHECKPOINT_EVERY,
                                resume=resume, start_timeout_s=1e9, presence_grace_s=GRACE_S,
                                run_id="states")
        self.server = WorldServer(self.link, self._new_world(), options, now=self.now)
        self.read = 0
        self.server.open()

    def _drain(self, extra: int = 1) -> None:
        """The world takes everything that arrived, then does what is due."""
        while self.link.arrivals:
            self._step()
        for _ in range(extra):
            self._step()

    def _step(self) -> None:
        if self.finished:
            self.server.take(0.0)  # after the run: the recorder's wait, still answering
        else:
            self.server.step()
        self._follow()

    def _follow(self) -> None:
        """Keep the shadow at the world's tick, stepping it with the honest Acts."""
        server = self.server
        if server.holding:  # the states reached (pytest --hypothesis-show-statistics)
            _event("paused before the first tick" if server.world.tick == 0 and
                  not self.restarts else "paused")
        if self.shadow is None and server.phase != "waiting":
            self.shadow = self._new_world()
            for rid in sorted(server.world.robots):
                self.shadow.add_robot(rid)
        if self.shadow is None or server.phase == "waiting":  # (a restarted one restores)
            return
        shadow = self.shadow
        while shadow.tick < server.world.tick:
            tick = shadow.tick
            self._note_readings(tick)
            shadow.step({r: honest_act(tick, r) for r in shadow.robots})
            self.events += shadow.event_log[len(self.events) - self._events_before:]
            self.trails += shadow.trail_log[len(self.trails) - self._trails_before:]
        assert shadow.tick == server.world.tick
        if server.clock.tick == shadow.tick:
            self._note_readings(shadow.tick)  # the world notes them as the tick opens
        assert comparable_state(server.world) == comparable_state(shadow)

    def _note_readings(self, tick: int) -> None:
        if self._noted != tick:
            self.shadow.note_readings({r: concentration(tick, r) for r in self.shadow.robots})
            self._noted = tick

    def _senses(self) -> None:
        for rid, payload in self.link.senses[self.read:]:
            self.newest[rid] = Sense.from_wire(payload).tick
        self.read = len(self.link.senses)

    def _send(self, *arrivals) -> None:
        self.turns += 1
        self.link.arrive(*arrivals)
        self._drain()

    def _open(self) -> int | None:
        return self.server.clock.tick

    def _takes(self, key_robot: int, payload: bytes) -> bool:
        """Would the world take this as robot ``key_robot``'s Act of the tick in play?"""
        try:
            act = Act.from_wire(payload)
        except ProtocolError:
            return False
        return (act.robot == key_robot and act.tick == self._open()
                and act.robot in self.server.world.robots
                and act.robot not in self.server.intake.acts)

    # -- rules: the robots and the store ---------------------------------------------

    @initialize(pause=st.booleans(), up=st.sampled_from(["all", "all", "some", "none"]))
    def open_a_world(self, pause, up) -> None:
        """Waiting; paused before its first tick (a viewer's pause) when ``pause``; running
        at once when everyone is ``up``."""
        self._start(resume=False)
        if pause:
            self.control("pause")
        if up != "none":
            self.robots_come_up(list(ROBOTS) if up == "all" else [ROBOTS[0]], up == "all")

    @rule(robots=st.lists(st.sampled_from(ROBOTS), min_size=1, max_size=2, unique=True),
          store=st.booleans())
    def robots_come_up(self, robots, store) -> None:
        self._send(*(RobotToken(KEYS.robot_alive(r), True) for r in robots),
                   *([StoreToken(True)] if store else []))

    @rule(ticks=st.integers(1, 5))
    def robots_play(self, ticks) -> None:
        for _ in range(ticks):
            self.robots_answer(list(ROBOTS))

    @rule(robots=st.lists(st.sampled_from(ROBOTS), min_size=1, max_size=2, unique=True))
    def robots_answer(self, robots) -> None:
        self._senses()
        self._send(*(ActArrived(KEYS.act(r), encode(honest_act(self.newest[r], r)))
                     for r in robots if r in self.newest))

    @rule(rid=st.sampled_from(ROBOTS), away=st.floats(0.0, GRACE_S * 0.8))
    def a_robot_is_away_within_its_grace(self, rid, away) -> None:
        self._send(RobotToken(KEYS.robot_alive(rid), False))
        self.now.advance(away)
        self._send(RobotToken(KEYS.robot_alive(rid), True))

    @rule(present=st.booleans())
    def the_store_comes_and_goes(self, present) -> None:
        self._send(StoreToken(present))

    @rule(junk=st.lists(st.none() | GARBAGE, max_size=2))
    def the_store_answers_with_garbage_first(self, junk) -> None:
        self.junk[:] = junk

    @rule(seconds=st.sampled_from([0.1, 0.6, 2.1, 5.5]))
    def time_passes(self, seconds) -> None:
        self.now.advance(seconds)
        self._drain()

    # -- rules: peers and controls -------------------------------------------------

    @rule(command=st.sampled_from(["pause", "resume"]))
    def control(self, command) -> None:
        self._send(ControlArrived(encode_control(command)))

    @rule()
    def pause_between_two_ticks(self) -> None:
        """A pause, and the robots' answers that end the tick in play: the world holds."""
        self.control("pause")
        self.robots_answer(list(ROBOTS))

    @rule(payload=GARBAGE)
    def garbage_control(self, payload) -> None:
        if _decodes(decode_control, payload) is None:  # a valid one is no garbage
            self._send(ControlArrived(payload))

    @rule(key_robot=st.sampled_from([*ROBOTS, 9]), payload=GARBAGE)
    def garbage_act(self, key_robot, payload) -> None:
        if not self._takes(key_robot, payload):  # one the world takes is no garbage
            self._send(ActArrived(KEYS.act(key_robot), payload))

    @rule(rid=st.sampled_from(ROBOTS), shift=st.integers(-3, 5),
          key_robot=st.sampled_from([*ROBOTS, 7]))
    def an_act_for_another_tick_or_key(self, rid, shift, key_robot) -> None:
        tick = self._open() if self._open() is not None else self.server.world.tick
        act = dict(honest_act(max(0, tick + shift), rid).to_wire(), turn=9.5)
        payload = pack(act)
        if not self._takes(key_robot, payload):  # one the world takes is no garbage
            self._send(ActArrived(KEYS.act(key_robot), payload))

    @rule(rid=st.sampled_from(ROBOTS))
    def a_second_process_with_the_same_id(self, rid) -> None:
        tick = self._open()
        if tick is None or rid not in self.server.intake.acts:
            return  # only after the robot's own Act: before it, the impostor's would count
        self._send(ActArrived(KEYS.act(rid), encode(Act(tick=tick, robot=rid, turn=-7.0,
                                                        speed_step=1, retrace=0, events=[]))))

    @rule(name=st.sampled_from(["x", "-1", "1.5", "", "0x1"]), present=st.booleans())
    def a_token_that_names_no_robot(self, name, present) -> None:
        self._send(RobotToken(KEYS.robot_alive(name), present))

    @rule(kind=st.sampled_from([InfoAsked, JoinAsked, SceneAsked]),
          payload=st.none() | st.just(pack({"v": 1})) | GARBAGE)
    def a_query(self, kind, payload) -> None:
        query = MemoryQuery(payload=payload)
        self.queries.append(query)
        self._send(kind(query))

    # -- rules: a crash, and the end -------------------------------------------------

    @precondition(lambda self: not self.finished and self.server.phase == "running"
                  and self.restarts < 2)
    @rule()
    def the_world_is_killed_and_restarted(self) -> None:
        path = self.dir / CHECKPOINT_FILE
        state = checkpoint.load(path)
        self.restarts += 1
        _event("restarted from a checkpoint")
        self._start(resume=True)  # the old server is dropped as a killed process is
        shadow = self.shadow = self._new_world()
        restore_world(shadow, state)
        self._noted = None
        n_events, n_trails = int(state["events_logged"]), int(state["trails_logged"])
        assert len(self.events) >= n_events and len(self.trails) >= n_trails
        del self.events[n_events:], self.trails[n_trails:]
        self._events_before, self._trails_before = n_events, n_trails
        self._send(*(RobotToken(KEYS.robot_alive(r), True) for r in ROBOTS), StoreToken(True))
        assert self.server.phase == "running" and self.server.world.tick == state["tick"]

    @precondition(lambda self: not self.finished and self.turns >= 20)
    @rule()
    def stop(self) -> None:
        self._send(ControlArrived(encode_control("stop")))
        self._finish()

    @precondition(lambda self: not self.finished and self.turns >= 20)
    @rule()
    def play_to_the_end(self) -> None:
        self._send(*(RobotToken(KEYS.robot_alive(r), True) for r in ROBOTS), StoreToken(True),
                   ControlArrived(encode_control("resume")))
        for _ in range(4 * TICKS):
            if self.server.done:
                break
            self.robots_answer(list(ROBOTS))
        assert self.server.done and self.server.world.tick == TICKS
        self._finish()

    def _finish(self) -> None:
        if not self.server.done:
            return
        complete = self.server.world.tick >= TICKS
        summary = self.server.finish(complete)
        self.finished = True
        _event("finished" if complete else "stopped early")
        written = json.loads((self.dir / "summary.json").read_text())
        assert written["complete"] == complete and written["ticks"] == self.server.world.tick
        assert written["totals"] == summary["totals"]
        assert csv_rows(self.dir / "events.csv") == [[str(t), str(r), e]
                                                     for t, r, e in self.events]
        assert csv_rows(self.dir / "trails.csv") == [[str(t), str(r), str(round(length, 6))]
                                                     for t, r, length in self.trails]
        assert (self.dir / FIELD_FILE).exists()

    # -- what must always hold -----------------------------------------------------

    @invariant()
    def every_query_was_answered_once(self) -> None:
        for q in self.queries:
            assert q.finished and len(q.replies) + len(q.errors) == 1, q


WorldStates.TestCase.settings = settings(max_examples=50, stateful_step_count=40,
                                         deadline=None, database=None,
                                         suppress_health_check=list(HealthCheck))
test_world_states = WorldStates.TestCase


def test_the_states_in_order():
    """Every state once, whatever hypothesis draws: paused before the first tick with an Act
    refused, running, paused, resumed, restarted from the checkpoint of tick 4, finished."""
    m = WorldStates()
    try:
        m.open_a_world(pause=True, up="all")
        assert m.server.phase == "running" and m.server.holding and m.server.clock.tick is None
        m.an_act_for_another_tick_or_key(0, 0, 0)  # once a crash of the world: now refused
        assert m.server.intake.refusals["wrong_tick"] == 1 and m.link.senses == []
        m.control("resume")
        assert m.server.clock.tick == 0 and not m.server.holding
        m.robots_play(5)
        m.pause_between_two_ticks()
        assert m.server.holding and m.server.world.tick == 6
        m.garbage_act(0, b"\x93")
        m.a_query(SceneAsked, None)
        m.control("resume")
        m.robots_play(1)
        m.the_world_is_killed_and_restarted()
        assert m.server.world.tick == 4 and m.server.startup.resumed_from == 4
        m.turns = 99
        m.play_to_the_end()
        assert m.finished and m.server.phase == "finished"
        m.a_query(InfoAsked, None)  # still answered after the run
        m.every_query_was_answered_once()
    finally:
        m.teardown()


def _event(name: str) -> None:
    """Count a state reached (pytest --hypothesis-show-statistics); the machine also runs
    outside hypothesis, by hand."""
    if currently_in_test_context():
        event(name)


def _decodes(decode, payload: bytes):
    try:
        return decode(payload)
    except ProtocolError:
        return None


def test_real_time_takes_late_acts_refuses_early_ones_and_a_pause_misses_nothing():
    """Real time in-process: a tick lasts its period; a late Act is still the robot's latest
    command, an Act for a tick whose Senses have not gone out is refused, and the paused
    period counts as no missed tick."""
    now = FakeTime()
    server = memory_server(2, pheromone=False, realtime_hz=10.0, now=now)  # tick 0 open
    link, stats = server.link, lambda rid: server.world.robots[rid].stats

    def act(tick: int, rid: int, turn: float = 5.0) -> None:
        link.arrive(ActArrived(KEYS.act(rid), encode(Act(tick=tick, robot=rid, turn=turn,
                                                         speed_step=0, retrace=0, events=[]))))
        server.step()

    act(0, 0)
    now.advance(0.1)
    server.step()  # tick 0 ends: robot 1 sent nothing; tick 1 opens
    assert server.world.tick == 1 and server.clock.tick == 1
    assert (stats(0).missed_ticks, stats(1).missed_ticks) == (0, 1)
    link.arrive(ControlArrived(encode_control("pause")))
    act(0, 1)  # late, for tick 0: its latest command all the same
    now.advance(0.1)
    server.step()  # tick 1 ends (nobody answered it) and the world holds
    assert server.holding and server.world.tick == 2
    assert (stats(0).missed_ticks, stats(1).missed_ticks) == (1, 2)
    act(2, 0)  # tick 2's Senses have not gone out
    assert server.intake.refusals["wrong_tick"] == 1
    now.advance(30.0)  # a long pause
    link.arrive(ControlArrived(encode_control("resume")))
    server.step()
    assert server.clock.tick == 2 and not server.holding
    act(2, 0)
    act(2, 1)
    now.advance(0.1)
    server.step()
    assert server.world.tick == 3
    assert (stats(0).missed_ticks, stats(1).missed_ticks) == (1, 2)  # the pause missed none


PARTS = ("server", "wire", "zenoh_link", "presence", "intake", "readings", "clock",
         "broadcast", "outputs", "startup")


def test_the_server_parts_create_every_attribute_in_init():
    """World state born inside a method was the root of the crash (``_acts``): every part
    of the server sets each of its attributes in ``__init__`` (or declares it as a
    dataclass field, or inherits it from a base class of the same module)."""
    root = Path(__file__).resolve().parents[1] / "world"
    born_late = []
    for name in PARTS:
        tree = ast.parse((root / f"{name}.py").read_text())
        classes = {c.name: c for c in tree.body if isinstance(c, ast.ClassDef)}
        for cls in classes.values():
            known = _declared(cls, classes)
            for fn in cls.body:
                if isinstance(fn, ast.FunctionDef) and fn.name != "__init__":
                    born_late += [f"{name}.py {cls.name}.{fn.name}: self.{attr}"
                                  for attr in sorted(_self_stores(fn) - known)]
    assert born_late == []


def _declared(cls: ast.ClassDef, classes: dict[str, ast.ClassDef]) -> set[str]:
    """The attributes ``cls`` declares: dataclass fields, what ``__init__`` (or
    ``__post_init__``) sets, and what its bases in ``classes`` declare."""
    names = {n.target.id for n in cls.body
             if isinstance(n, ast.AnnAssign) and isinstance(n.target, ast.Name)}
    for fn in cls.body:
        if isinstance(fn, ast.FunctionDef) and fn.name in ("__init__", "__post_init__"):
            names |= _self_stores(fn)
    for base in cls.bases:
        if isinstance(base, ast.Name) and base.id in classes:
            names |= _declared(classes[base.id], classes)
    return names


def _self_stores(fn: ast.FunctionDef) -> set[str]:
    return {n.attr for n in ast.walk(fn) if isinstance(n, ast.Attribute)
            and isinstance(n.ctx, ast.Store) and isinstance(n.value, ast.Name)
            and n.value.id == "self"}


def test_a_robot_that_says_it_leaves_has_no_seat_kept_whichever_arrives_first():
    from antnav.world.presence import Presence

    presence = Presence(None, now=lambda: 0.0)  # lockstep: a vanished robot keeps its seat
    for rid in (1, 2, 3):
        presence.robot_up(rid, in_world=True, ticking=True)
    assert presence.robot_down(1, in_world=True, tick=7) is False  # vanished: seat kept
    assert presence.robot_leaves(2, in_world=True) is False  # said so; its token is still up
    assert presence.robot_down(2, in_world=True, tick=7) is True  # ... and goes: it leaves
    assert presence.robot_down(3, in_world=True, tick=7) is False  # token first ...
    assert presence.robot_leaves(3, in_world=True) is True  # ... then its Leave: it leaves now
    assert presence.expired() == []  # robot 1 is waited for, as long as it takes
    presence.robot_leaves(1, in_world=False)  # not in the world: nothing to free
    presence.robot_up(4, in_world=True, ticking=True)
    presence.robot_leaves(4, in_world=True)
    presence.robot_up(4, in_world=True, ticking=True)  # up again: it has not left
    assert presence.robot_down(4, in_world=True, tick=8) is False
