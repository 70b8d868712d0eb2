"""The world server: a thin Zenoh shell around :class:`world.sim.World`, in lockstep.

Each tick it publishes every robot's :class:`Sense`, waits for every live
robot's :class:`Act` of that tick, and steps the world. One thread does all of
it; Zenoh callbacks only push what arrives into a queue (ZENOH-NOTES: never
block inside a callback).
"""

from __future__ import annotations

import logging
import math
import queue
import threading
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import zenoh

from antnav.protocol import (
    ACT_REFUSALS,
    PROTOCOL_MINOR,
    Act,
    ActRefused,
    Keys,
    PheromoneBatchQuery,
    PheromoneBatchReading,
    PheromoneReading,
    ProtocolError,
    Scene,
    ScenePose,
    Status,
    WorldTick,
    check_any_query,
    decode_control,
    decode_map,
    encode,
    error_payload,
    pack,
)
from antnav.transport import LOCKSTEP_PRIORITY, Rejections

from . import checkpoint, results
from .checkpoint import CHECKPOINT_FILE, restore_world, world_state
from .sim import World, summarise_stats

log = logging.getLogger(__name__)

STALL_WARNING_S = 5.0
# chosen: how long a lockstep tick waits for a robot before it sends that robot its Sense
# again (one lost on a full link would stall the run for good; a slow robot just answers
# once, the repeat being taken as the same Sense).
SENSE_REPEAT_S = 2.0
# chosen: how long a resumed world waits for the robots of its checkpoint before it goes
# on without the missing ones (they left, or died with it); a restart takes ~1-2 s.
RESUME_GRACE_S = 10.0
# At most this many refusals a robot is told of per tick (robot/<id>/error): a robot's garbage
# must not turn the world into an amplifier.
ERRORS_PER_TICK = 3
# How often a tick whose Senses went without batched readings says its tick to the store
# again (world/tick) while it waits: a store that just came back learns where the world is.
TICK_REPEAT_S = 0.5
# chosen: how long a recording world stays up after the run for the recorder to fetch the
# final field and leave (it asks at most 3 times, 2 s each, then lingers 0.5 s).
RECORDER_GRACE_S = 10.0


@dataclass
class ServerOptions:
    ticks: int
    expected_robots: list[int]
    pheromone: bool
    out: Path | None = None
    run_config: dict = field(default_factory=dict)
    realtime_hz: float | None = None  # None: lockstep
    start_timeout_s: float = 60.0
    # chosen: a checkpoint (and the logs flushed, and a partial summary.json) every 1,000
    # ticks: ~4 s of a 5-robot run; writing one (fsynced) costs ~5 ms. 0 turns them off.
    checkpoint_every: int = 1000
    # Go on from ``out``/world-checkpoint.msgpack when there is one (a restarted world).
    resume: bool = False
    # Recording (launch.py --record): tick 0 also waits for the recorder's token, so the
    # recording holds the whole run. The world never waits for viewers once it ticks.
    wait_recorder: bool = False
    # chosen: a scene (poses and counters, for viewers) every 10 ticks: ~70 a second in a
    # 5-robot lockstep run, more than a page draws; in real time every ~1/30 s.
    scene_every: int = 10
    # chosen: how long a robot whose presence went (its link closed: killed, or a network gap
    # or freeze beyond the 10 s lease) stays in the world before it is declared gone. One that
    # comes back within it (zenoh clients reconnect by themselves in ~1-2 s) never left: it is
    # sent its Sense again and the run goes on as if nothing happened. 5 s covers a Wi-Fi
    # reconnection; a lockstep world waits for the robot meanwhile. 0: gone at once.
    presence_grace_s: float = 5.0
    # Lockstep: after this many seconds without a robot's Act the robot coasts for the tick
    # (turn 0, speed kept, no retrace) and the tick counts as missed for it; summary.json then
    # records the run as timed. None (the default): wait as long as it takes, so a run depends
    # on nothing but its seed.
    tick_deadline_s: float | None = None
    # The run's id in world/info; None: a new one. launch.py gives its own, which its robots,
    # store and viewer check, so they never join another run's world by mistake.
    run_id: str | None = None


class WorldServer:
    def __init__(self, session: zenoh.Session, world: World, options: ServerOptions,
                 keys: Keys = Keys(), stop_requested: threading.Event | None = None) -> None:
        self.session = session
        self.world = world
        self.options = options
        self.keys = keys
        self.rejections = Rejections(log)
        self.alive: set[int] = set()
        self.store_alive = False
        self.stop_requested = stop_requested or threading.Event()
        self._inbox: queue.SimpleQueue = queue.SimpleQueue()
        self._publishers: dict[int, zenoh.Publisher] = {}
        self._declared = []
        self._started_ticking = False  # before tick 0, arrivals are only noted
        self._joining: set[int] = set()  # came up during a tick; enter at the next one
        self._waiting: set[int] = set()  # robots sent this tick's sense
        self._acts: dict[int, Act] = {}  # the Acts of the tick in play
        # The tick whose Senses are out and whose Acts are taken (None between ticks: before
        # the first, while paused, while a played tick is written; in real time the newest
        # sent): an Act can only answer a Sense that went out.
        self._open_tick: int | None = None
        self._reserved: set[int] = set()  # ids handed out by world/join
        self._latest: dict[int, Act] = {}  # real time: each robot's newest unapplied command
        self._next_deadline: float | None = None
        self._results: results.ResultsLog | None = None
        self.reading_fallbacks = 0  # ticks whose readings robots had to ask for themselves
        self.act_refusals: dict[str, int] = dict.fromkeys(ACT_REFUSALS, 0)
        self._errors_told: dict[int, tuple[int, int]] = {}  # robot -> (tick, refusals told)
        self._gone: dict[int, float] = {}  # robot -> when its presence went (in the grace)
        self._sent: dict[int, bytes] = {}  # this tick's Senses, for a robot that comes back
        self.deadline_misses = 0  # (robot, tick) pairs that coasted past tick_deadline_s
        # The batched read of the next tick, asked as soon as the bodies have moved (so the
        # store answers while the world senses): (query, replies).
        self._next_reads: tuple[PheromoneBatchQuery, Any] | None = None
        # A tick whose batched read went unanswered, asked again for the world's own
        # diagnostics (time on pheromone) once the robots have acted.
        self._late_query: PheromoneBatchQuery | None = None
        self.readings_unseen = 0  # ticks whose readings the diagnostics never got
        self._resume_state: dict | None = None
        self.resumed_from: int | None = None  # the checkpoint's tick, when resumed
        if options.resume and options.out is not None:
            path = options.out / CHECKPOINT_FILE
            if path.exists():
                self._resume_state = checkpoint.load(path)  # CheckpointError: caller reports
            else:
                log.warning("no checkpoint in %s: starting from tick 0", options.out)
        # Names this run in world/info (1.3), so a robot's saved rule base is resumed only in
        # the run it was learnt in, never in a later run that reuses the robot's folder. A
        # world resumed from a checkpoint is the same run.
        saved_run = (self._resume_state or {}).get("run")
        self.run_id = (saved_run if isinstance(saved_run, str) and saved_run
                       else options.run_id or uuid.uuid4().hex)
        self.paused = False  # world/control "pause": hold between two ticks until "resume"
        self.recorder_alive = False
        self.senses_resent = 0  # Senses sent again to robots silent for SENSE_REPEAT_S
        self._state = "waiting"
        hz = options.realtime_hz
        self._scene_every = max(1, int(hz // 30)) if hz else max(1, options.scene_every)

    # -- wiring -------------------------------------------------------------

    def _declare(self) -> None:
        s, k, put = self.session, self.keys, self._inbox.put
        self._declared += [
            s.declare_subscriber(k.act_all, lambda smp: put(("act", str(smp.key_expr),
                                                            smp.payload.to_bytes()))),
            s.declare_subscriber(k.world_control, lambda smp: put(("control", "",
                                                                  smp.payload.to_bytes()))),
            s.liveliness().declare_subscriber(
                k.robot_alive_all, history=True,
                handler=lambda smp: put(("alive", str(smp.key_expr), smp.kind))),
            s.liveliness().declare_subscriber(
                k.pheromone_alive, history=True,
                handler=lambda smp: put(("store", "", smp.kind))),
            s.declare_queryable(k.world_info, lambda q: put(("info", "", q))),
            s.declare_queryable(k.world_join, lambda q: put(("join", "", q))),
            s.declare_queryable(k.world_scene, lambda q: put(("scene", "", q))),
            s.liveliness().declare_token(k.world_alive),
        ]
        if self.options.wait_recorder:
            self._declared.append(s.liveliness().declare_subscriber(
                k.recorder_alive, history=True,
                handler=lambda smp: put(("recorder", "", smp.kind))))
        self._status = s.declare_publisher(k.world_status)
        self._read_all = s.declare_querier(k.pheromone_read_all, timeout=2.0,
                                           consolidation=zenoh.ConsolidationMode.NONE,
                                           priority=LOCKSTEP_PRIORITY)
        # Express as the Senses are: sent at once, so it reaches the store before the reads
        # and deposits the Senses cause (a batched put came after them now and then).
        self._tick_pub = s.declare_publisher(k.world_tick, priority=LOCKSTEP_PRIORITY,
                                             express=True,
                                             congestion_control=zenoh.CongestionControl.BLOCK)
        self._scene = s.declare_publisher(k.world_scene)

    def close(self) -> None:
        for entity in self._declared:
            try:
                entity.undeclare()
            except Exception:  # already gone with the session
                pass

    # -- the loop -----------------------------------------------------------

    def run(self) -> dict:
        self._declare()
        started = self._started = time.perf_counter()
        complete = False
        try:
            self._wait_for_robots()
            started = time.perf_counter()
            self._started = started
            self._publish_status("running", 0.0)
            self._publish_scene()
            while self.world.tick < self.options.ticks and not self.stop_requested.is_set():
                if self.paused:
                    self._hold()
                    continue
                self._tick()
            complete = self.world.tick >= self.options.ticks
        finally:
            wall = time.perf_counter() - started
            summary = self._finish(wall, complete)
        self._let_the_recorder_finish()
        return summary

    def _let_the_recorder_finish(self) -> None:
        """Stay up until the recorder has taken the final field and left: the store (and the
        recorder) reach each other through this process, so a world that exits at once makes
        the recording end on an older field."""
        if not self.options.wait_recorder:
            return
        deadline = time.monotonic() + RECORDER_GRACE_S
        while self.recorder_alive and time.monotonic() < deadline:
            self._handle(timeout=0.05)
        if self.recorder_alive:
            log.warning("the recorder was still there %.0f s after the run finished",
                        RECORDER_GRACE_S)

    def _wait_for_robots(self) -> None:
        state = self._resume_state
        if state is not None:
            self._wait_for_checkpointed_robots(state)
        else:
            self._wait_for_expected_robots()
        self._started_ticking = True
        out = self.options.out
        if out is not None:
            self._results = results.ResultsLog(out, self.world, fresh=state is None)
            if state is None and self.options.checkpoint_every:
                self._checkpoint()

    def _wait_for_checkpointed_robots(self, state: dict) -> None:
        """A restarted world: back to the checkpoint's tick, with the robots that are there."""
        path = self.options.out / CHECKPOINT_FILE
        try:
            ids = {int(d["id"]) for d in state["robots"]}
        except (KeyError, TypeError, ValueError) as exc:
            raise checkpoint.CheckpointError(f"{path}: no robot list ({exc!r})") from None
        deadline = time.monotonic() + RESUME_GRACE_S
        self._publish_status("waiting", 0.0)
        while (not self._ready(ids) and time.monotonic() < deadline
               and not self.stop_requested.is_set()):
            self._handle(timeout=0.2)
        try:
            restore_world(self.world, state)
            if self.options.out is not None:
                results.ResultsLog.resume(self.options.out, self.world,
                                          int(state["events_logged"]),
                                          int(state["trails_logged"]))
            self._reserved.update(int(r) for r in state.get("reserved", []))
        except (KeyError, TypeError, ValueError, OSError) as exc:
            raise checkpoint.CheckpointError(f"{path}: {exc}") from None
        for rid in sorted(ids - self.alive):
            self.world.remove_robot(rid)
            log.warning("robot %d of the checkpoint is not back; going on without it", rid)
        self._joining.update(self.alive - ids)
        self.resumed_from = self.world.tick
        log.warning("resumed from the checkpoint of tick %d with robots %s", self.world.tick,
                    sorted(self.world.robots))

    def _ready(self, robots: set[int]) -> bool:
        """Everyone the first tick needs is up. With pheromone on that includes the store: a
        read that finds no store would give a robot no reading, and the run would depend on
        start-up order; with a recording, the recorder."""
        return (robots <= self.alive and (self.store_alive or not self.options.pheromone)
                and (self.recorder_alive or not self.options.wait_recorder))

    def _wait_for_expected_robots(self) -> None:
        expected = set(self.options.expected_robots)
        deadline = time.monotonic() + self.options.start_timeout_s
        self._publish_status("waiting", 0.0)

        while not self._ready(expected) and not self.stop_requested.is_set():
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                missing = [f"robot {r}" for r in sorted(expected - self.alive)]
                if self.options.pheromone and not self.store_alive:
                    missing.append("the pheromone store")
                if self.options.wait_recorder and not self.recorder_alive:
                    missing.append("the recorder")
                raise TimeoutError(f"{', '.join(missing)} did not come up within "
                                   f"{self.options.start_timeout_s:.0f} s")
            self._handle(timeout=min(remaining, 0.5))
        # Bodies enter the physics in id order, whatever order the robots came up in:
        # pymunk's results depend on insertion order, and runs must not.
        for rid in sorted(self.alive):
            self.world.add_robot(rid)
        log.info("all %d robots present, starting", len(expected))

    def _tick(self) -> None:
        world = self.world
        tick = world.tick
        # Robots that came up since the last tick enter now, in id order, so a joiner never
        # stalls a tick it was not sent.
        for rid in sorted(self._joining):
            world.add_robot(rid)
            log.info("robot %d joined at tick %d", rid, tick)
        self._joining.clear()
        if not world.robots:  # nobody to tick for (launch.py --robots 0): wait for robots
            self._handle(timeout=0.2)
            return
        senses = world.senses()
        batched = self._batch_reads() and self._attach_readings(senses)
        if self.options.pheromone and not batched:
            self._say_tick()  # the store then accepts this tick's reads and deposits (1.5)
        self._sent = {rid: encode(sense) for rid, sense in senses.items()}
        for rid, payload in self._sent.items():
            self._publisher(rid).put(payload)
        self._waiting = set(senses)
        self._acts = {}
        self._open_tick = tick
        if self.options.realtime_hz:
            self._realtime_wait(tick)
            return
        started = warned = said = resent = time.monotonic()
        deadline = self.options.tick_deadline_s
        while self._waiting - self._acts.keys() and not self.stop_requested.is_set():
            self._handle(timeout=0.5 if deadline is None else
                         max(0.0, min(0.5, started + deadline - time.monotonic())))
            now = time.monotonic()
            if deadline is not None and now - started >= deadline:
                self._coast_missing(tick)
                break
            if self.options.pheromone and not batched and now - said > TICK_REPEAT_S:
                self._say_tick()
                said = now
            if now - resent > SENSE_REPEAT_S:
                self._send_again(tick)
                resent = now
            if now - warned > STALL_WARNING_S:
                log.warning("tick %d: still waiting for robots %s%s", tick,
                            sorted(self._waiting - self._acts.keys()),
                            "" if deadline is not None else
                            " (python -m world --tick-deadline S ends such waits)")
                warned = now
        self._open_tick = None
        if self.stop_requested.is_set():
            return  # a stop during the wait leaves the tick unplayed rather than half-played
        self._note_late_readings()
        world.step(self._acts, on_moved=self._ask_readings if self._batch_reads() else None)
        self._after_step()

    def _send_again(self, tick: int) -> None:
        """The Senses of robots still silent, again: the hub drops what a full link cannot
        take (antnav.transport.listener_qos), and a robot whose Sense was lost would
        otherwise be waited for forever. A robot that had it answers with the same Act,
        which is a resend, not a duplicate."""
        for rid in sorted(self._waiting - self._acts.keys()):
            if rid in self.alive and rid not in self._gone and rid in self._sent:
                self._publisher(rid).put(self._sent[rid])
                self.senses_resent += 1

    def _coast_missing(self, tick: int) -> None:
        """The tick deadline passed: every robot still silent coasts and misses the tick."""
        for rid in sorted(self._waiting - self._acts.keys()):
            if rid in self.world.robots:
                self.world.robots[rid].stats.missed_ticks += 1
                self._acts[rid] = Act(tick=tick, robot=rid, turn=0.0, speed_step=0)
                self.deadline_misses += 1
                log.warning("tick %d: no act from robot %d within the %g s deadline; it "
                            "coasts", tick, rid, self.options.tick_deadline_s)

    def _say_tick(self) -> None:
        self._tick_pub.put(encode(WorldTick(tick=self.world.tick)))

    def _batch_reads(self) -> bool:
        return self.options.pheromone and not self.options.realtime_hz

    def _ask_readings(self, robots: list[int], xs: list[float], ys: list[float]) -> None:
        """Ask the store for every reading of the coming tick (protocol 1.2). Positions are
        final once the bodies have moved, and every deposit of this tick is acknowledged
        (robots act only after their acks), so the answer is what the robots would get
        asking themselves at the start of the next tick."""
        tick = self.world.tick + 1
        if tick >= self.options.ticks:
            return  # the last tick was played: no reads left to ask
        query = PheromoneBatchQuery(tick=tick, robots=list(robots), x=xs, y=ys)
        self._next_reads = (query, self._read_all.get(payload=encode(query)))

    def _attach_readings(self, senses: dict) -> bool:
        """Every robot's pheromone reading of this tick in one query (protocol 1.2), sent
        inside its Sense: one round trip a tick instead of one per robot. Every deposit of
        earlier ticks is acknowledged by now (robots act only after their acks), so the
        readings are those the robots would get asking themselves. Without an answer (no
        store, one restarting, one older than 1.2) the senses go without, and each robot
        asks pheromone/read itself, with its own patience."""
        order = list(senses)
        asked, self._next_reads = self._next_reads, None
        if asked is not None and asked[0].tick == self.world.tick and asked[0].robots == order:
            query, replies = asked  # asked while the world sensed (_ask_readings)
        else:  # the first tick, or robots joined or left since: ask now
            query = PheromoneBatchQuery(tick=self.world.tick, robots=order,
                                        x=[senses[r].x for r in order],
                                        y=[senses[r].y for r in order])
            replies = self._read_all.get(payload=encode(query))
        batch = self._batch_reply(query, replies)
        if batch is None:
            self.reading_fallbacks += 1
            self._late_query = query
            return False
        for rid, kind, conc in zip(order, batch.kinds, batch.concentrations):
            senses[rid].reading = PheromoneReading(tick=query.tick, kind=kind,
                                                   concentration=conc)
        # The world's diagnostics (time on pheromone) from the readings the robots get.
        self.world.note_readings(dict(zip(order, batch.concentrations)))
        return True

    def _batch_reply(self, query: PheromoneBatchQuery, replies) -> PheromoneBatchReading | None:
        """The store's answer to ``query`` among ``replies``, or None."""
        for reply in replies:
            if reply.ok is None:
                continue
            try:
                batch = PheromoneBatchReading.from_wire(reply.ok.payload.to_bytes())
                if batch.tick != query.tick or len(batch.kinds) != len(query.robots):
                    raise ProtocolError(f"a batch of {len(batch.kinds)} readings for tick "
                                        f"{batch.tick}, asked {len(query.robots)} for "
                                        f"{query.tick}")
            except ProtocolError as exc:
                self.rejections.reject("pheromone/read_all reply", exc)
                continue
            return batch
        return None

    def _note_late_readings(self) -> None:
        """The readings of a tick whose batched read the robots did without, asked again
        now that they have acted: the store that answered them is up (one restarted
        meanwhile included), and nothing has read the next tick yet, so the answer is what
        the robots got. Rare (a store away or restarting), so a blocking round trip."""
        query, self._late_query = self._late_query, None
        if query is None:
            return
        batch = self._batch_reply(query, self._read_all.get(payload=encode(query)))
        if batch is None:
            self.readings_unseen += 1
            return
        self.world.note_readings(dict(zip(query.robots, batch.concentrations)))

    def _realtime_wait(self, tick: int) -> None:
        """Real time: the tick lasts its period whatever the robots do; each robot's latest
        command is applied, as a physical body keeps obeying its last one."""
        period = 1.0 / self.options.realtime_hz
        if self._next_deadline is None:
            self._next_deadline = time.monotonic()
        self._next_deadline += period
        while not self.stop_requested.is_set():
            remaining = self._next_deadline - time.monotonic()
            if remaining <= 0:
                break
            self._handle(timeout=remaining)
        if time.monotonic() - self._next_deadline > period:
            self._next_deadline = time.monotonic()  # fell behind: do not race to catch up
        acts = {}
        for rid in self._waiting:
            if rid not in self.world.robots:
                continue
            if rid not in self._acts:
                self.world.robots[rid].stats.missed_ticks += 1
            # A command is applied once; a robot with nothing new coasts on, keeping its
            # heading and speed, as a body whose motors run on.
            acts[rid] = self._latest.pop(rid, None) or Act(tick=self.world.tick, robot=rid,
                                                           turn=0.0, speed_step=0)
        self.world.step(acts)
        self._after_step()

    def _after_step(self) -> None:
        world = self.world
        every = self.options.checkpoint_every
        if every and world.tick % every == 0 and self._results is not None:
            self._checkpoint()
        if world.tick % world.config.status_every == 0:
            elapsed = time.perf_counter() - self._started
            self._publish_status("running", world.tick / elapsed if elapsed > 0 else 0.0)
        if world.tick % self._scene_every == 0:
            self._publish_scene()

    def _hold(self) -> None:
        """Paused between two ticks: answer queries and notice robots, tick nothing."""
        log.info("paused at tick %d", self.world.tick)
        self._publish_scene(force=True)
        while self.paused and not self.stop_requested.is_set():
            self._handle(timeout=0.2)
        self._next_deadline = None  # real time: the pause is no missed period
        log.info("resumed at tick %d", self.world.tick)
        self._publish_scene(force=True)

    def _scene_now(self) -> Scene:
        stats = summarise_stats(self.world.all_stats())
        return Scene(tick=self.world.tick, ticks=self.options.ticks, state=self._state,
                     paused=self.paused,
                     robots=[ScenePose(**pose) for pose in self.world.snapshot()],
                     per_robot=stats["per_robot"], totals=stats["totals"])

    def _publish_scene(self, force: bool = False) -> None:
        # Built only for someone listening: without a viewer a run pays nothing for it.
        if force or self._scene.matching_status.matching:
            self._scene.put(encode(self._scene_now()))

    def _checkpoint(self) -> None:
        """Logs flushed, then the checkpoint, then a partial summary: a crash at any point
        leaves a checkpoint whose log rows are all on disk."""
        out = self.options.out
        self._results.flush()
        checkpoint.save(out / CHECKPOINT_FILE,
                        world_state(self.world, extra={"reserved": sorted(self._reserved),
                                                     "run": self.run_id}))
        results.write_summary(out, self._summary(time.perf_counter() - self._started,
                                                 complete=False, partial=True))

    def _handle(self, timeout: float) -> None:
        """Take one message from the inbox (waiting at most ``timeout``) and act on it."""
        if self._gone:
            self._expire_gone()
        try:
            kind, key, payload = self._inbox.get(timeout=timeout)
        except queue.Empty:
            return
        if kind == "act":
            self._on_act(key, payload)
        elif kind == "alive":
            self._on_alive(key, payload)
        elif kind in ("info", "join", "scene"):
            with payload as query:
                try:
                    asked = query.payload
                    check_any_query(None if asked is None else asked.to_bytes())
                except ProtocolError as exc:  # another version (or garbage): say so
                    self.rejections.reject(f"world/{kind}", exc)
                    query.reply_err(error_payload(str(exc)))
                    return
                try:
                    answer = {"info": self._info, "join": self._join,
                              "scene": lambda: self._scene_now().to_wire()}[kind]()
                    query.reply(query.key_expr, pack(answer))
                except Exception as exc:  # a peer gone mid-reply must not stop the world
                    self.rejections.reject(f"world/{kind}", exc)
        elif kind == "store":
            self.store_alive = payload == zenoh.SampleKind.PUT
            if self.store_alive and self._started_ticking and self.options.pheromone:
                self._say_tick()  # a store that comes back learns where the world is
            if not self.store_alive:
                log.warning("the pheromone store went away at tick %d", self.world.tick)
        elif kind == "recorder":
            self.recorder_alive = payload == zenoh.SampleKind.PUT
        elif kind == "control":
            try:
                command = decode_control(payload)
                if command == "stop":
                    log.info("stop requested at tick %d", self.world.tick)
                    self.stop_requested.set()
                else:
                    self.paused = command == "pause"
            except ProtocolError as exc:
                self.rejections.reject("world/control", exc)

    def _info(self) -> dict:
        return {"v": 1, "minor": PROTOCOL_MINOR, **self.world.info(), "run": self.run_id,
                "seed": self.world.seed,
                "pheromone": self.options.pheromone, "run_config": self.options.run_config,
                "ticks": self.options.ticks}

    def _join(self) -> dict:
        rid = self._free_id()
        self._reserved.add(rid)
        log.info("robot id %d handed out", rid)
        return {"v": 1, "robot": rid}

    def _free_id(self) -> int:
        """The smallest robot id nobody holds, has held in this run, or was promised."""
        taken = (self.alive | set(self.world.all_stats()) | self._reserved
                 | set(self.options.expected_robots))
        return next(i for i in range(len(taken) + 1) if i not in taken)

    def _refuse_act(self, key: str, reason: str, detail: str) -> None:
        """Count a refused Act by reason and tell the robot of the key why (1.5), at most
        ERRORS_PER_TICK times a tick; a key that names no robot gets no answer."""
        self.act_refusals[reason] += 1
        self.rejections.reject("robot/act", detail)
        if self.session is None:  # a server driven without zenoh (tests): only counted
            return
        try:
            rid = Keys.robot_of(key)
        except ProtocolError:
            return
        tick = self.world.tick
        told_tick, told = self._errors_told.get(rid, (tick, 0))
        told = told if told_tick == tick else 0
        if told >= ERRORS_PER_TICK:
            return
        self._errors_told[rid] = (tick, told + 1)
        self.session.put(self.keys.error(rid), encode(ActRefused(tick=tick, robot=rid,
                                                                 reason=reason,
                                                                 detail=detail)))

    def _on_act(self, key: str, payload: bytes) -> None:
        try:
            act = Act.from_wire(payload)
        except ProtocolError as exc:
            self._refuse_act(key, "malformed", str(exc))
            return
        try:
            wrong_key = Keys.robot_of(key) != act.robot
        except ProtocolError:
            wrong_key = True
        if wrong_key:
            self._refuse_act(key, "wrong_key", f"act for robot {act.robot} published on {key}")
        elif act.robot not in self.world.robots:
            self._refuse_act(key, "unknown_robot", f"unknown robot {act.robot}")
        elif self._open_tick is None or act.tick > self._open_tick:
            # Between two ticks (before the first, paused) no Sense is out to answer.
            self._refuse_act(key, "wrong_tick",
                             f"robot {act.robot} answered tick {act.tick} during tick "
                             f"{self.world.tick}" + (", before its Senses went out"
                                                     if self._open_tick is None else ""))
        elif self.options.realtime_hz:
            # Real time: a late answer is still the robot's latest command.
            if act.tick == self.world.tick:
                self._acts[act.robot] = act
            previous = self._latest.get(act.robot)
            if previous is None or act.tick >= previous.tick:
                self._latest[act.robot] = act
        elif act.tick != self.world.tick:
            self._refuse_act(key, "wrong_tick", f"robot {act.robot} answered tick {act.tick} "
                                                f"during tick {self.world.tick}")
        elif act.robot in self._acts:
            if act == self._acts[act.robot]:
                return  # the same Act again (resent for a Sense sent twice): nothing new
            self._refuse_act(key, "duplicate", f"second act from robot {act.robot} this tick "
                                               f"(two processes with the same id?)")
        else:
            self._acts[act.robot] = act

    def _on_alive(self, key: str, kind: zenoh.SampleKind) -> None:
        try:
            rid = Keys.robot_of(key)
        except ProtocolError as exc:
            self.rejections.reject("alive", exc)
            return
        if kind == zenoh.SampleKind.PUT:
            self.alive.add(rid)
            if rid in self._gone:  # back within the grace: it never left
                gone_for = time.monotonic() - self._gone.pop(rid)
                log.warning("robot %d is back after %.1f s at tick %d", rid, gone_for,
                            self.world.tick)
                if rid in self._waiting and rid not in self._acts and rid in self._sent:
                    # What was sent while its link was down is lost: send it again (a robot
                    # that had answered it answers with the same Act, which is no duplicate).
                    self._publisher(rid).put(self._sent[rid])
            elif self._started_ticking and rid not in self.world.robots:
                self._joining.add(rid)
        else:
            self.alive.discard(rid)
            self._joining.discard(rid)
            if rid in self.world.robots:
                grace = self.options.presence_grace_s
                if grace > 0:
                    self._gone[rid] = time.monotonic()
                    log.warning("robot %d's presence went at tick %d; it leaves unless it is "
                                "back within %g s", rid, self.world.tick, grace)
                else:
                    self._depart(rid)

    def _expire_gone(self) -> None:
        now, grace = time.monotonic(), self.options.presence_grace_s
        for rid, since in list(self._gone.items()):
            if now - since >= grace:
                del self._gone[rid]
                self._depart(rid)

    def _depart(self, rid: int) -> None:
        self._waiting.discard(rid)
        if rid in self.world.robots:
            self.world.remove_robot(rid)
            log.warning("robot %d left at tick %d", rid, self.world.tick)
            self._publish_scene()  # the last robot's leaving stops the ticks (and scenes)

    def _publisher(self, rid: int) -> zenoh.Publisher:
        pub = self._publishers.get(rid)
        if pub is None:
            # BLOCK: with the default DROP a sense that waits more than ~1 ms for the link
            # (a loaded machine, a router in between) is dropped, and the tick never ends.
            pub = self.session.declare_publisher(
                self.keys.sense(rid), express=True, priority=LOCKSTEP_PRIORITY,
                congestion_control=zenoh.CongestionControl.BLOCK)
            self._publishers[rid] = pub
        return pub

    def _publish_status(self, state: str, ticks_per_s: float) -> None:
        self._state = state
        self._status.put(encode(Status(tick=self.world.tick, ticks=self.options.ticks,
                                       state=state, ticks_per_s=round(ticks_per_s, 1),
                                       robots=sorted(self.world.robots),
                                       totals=_int_totals(self.world.totals()))))

    def _summary(self, wall: float, complete: bool, partial: bool = False) -> dict:
        extra = {"rejections": dict(self.rejections.counts),
                 "act_refusals": dict(self.act_refusals),
                 "presence_grace_s": self.options.presence_grace_s,
                 "timing": (f"realtime {self.options.realtime_hz:g} Hz"
                            if self.options.realtime_hz else "lockstep")}
        if self.options.tick_deadline_s is not None and not self.options.realtime_hz:
            # A run where the deadline fired depends on timing, not only on its seed.
            extra["tick_deadline"] = {"seconds": self.options.tick_deadline_s,
                                      "missed": self.deadline_misses,
                                      "fired": self.deadline_misses > 0}
        if self.resumed_from is not None:
            extra["resumed_from_tick"] = self.resumed_from
        if self.senses_resent:  # how the transport went, not what the robots did
            extra["senses_resent"] = self.senses_resent
        if self.readings_unseen:  # pheromone_share and its concentration miss these ticks
            extra["pheromone_readings_unseen"] = self.readings_unseen
        return results.summary(
            self.world, ticks_requested=self.options.ticks, pheromone=self.options.pheromone,
            run_config=self.options.run_config, wall_time_s=wall, mode="distributed",
            complete=complete, partial=partial, extra=extra)

    def _finish(self, wall: float, complete: bool) -> dict:
        summary = self._summary(wall, complete)
        out = self.options.out
        if out is not None:
            field = self._fetch_field() if self.options.pheromone or self.store_alive else None
            if field is None and not self.options.pheromone:
                field = self._empty_field()  # nothing was deposited: no store needed to say so
            if field is not None:
                results.write_field(out, field)
            if self._results is not None:
                self._results.close()
                results.write_summary(out, summary)  # last: the final one means all is whole
            else:  # stopped before tick 0
                results.write_results(out, summary, self.world)
        self.paused, self._state = False, "finished"
        self._publish_scene(force=True)  # before the status: a viewer may leave on that
        self._publish_status("finished", summary["ticks_per_s"] or 0.0)
        if self.reading_fallbacks:
            log.warning("%d ticks went without batched readings (no store answered "
                        "pheromone/read_all); robots asked for theirs", self.reading_fallbacks)
        if self.readings_unseen:
            log.warning("%d ticks' pheromone readings are missing from pheromone_share (the "
                        "store answered neither batched read)", self.readings_unseen)
        log.info("finished at tick %d (%s)", self.world.tick,
                 "complete" if complete else "stopped early")
        return summary


    def _empty_field(self) -> dict:
        cell = float(self.options.run_config.get("pheromone", {}).get("cell_size", 10.0))
        w, h = self.world.scenario.width, self.world.scenario.height
        rows, cols = math.ceil(h / cell), math.ceil(w / cell)
        sigma = int(self.options.run_config.get("pheromone", {}).get("sigma_max", 40))
        return {"cell": cell, "width": w, "height": h, "rows": rows, "cols": cols,
                "sigma_max": sigma, "kinds": bytes(rows * cols), "conc": bytes(rows * cols)}

    def _fetch_field(self) -> dict | None:
        """The store's final field; in lockstep every deposit is acknowledged by now."""
        for reply in self.session.get(self.keys.pheromone_field, timeout=5.0):
            if reply.ok is not None:
                try:
                    return decode_map(reply.ok.payload.to_bytes())
                except ProtocolError as exc:
                    self.rejections.reject("pheromone/field reply", exc)
        log.warning("no pheromone field from the store; %s not written", results.FIELD_FILE)
        return None


def _int_totals(totals: dict) -> dict[str, int]:
    return {k: v for k, v in totals.items() if isinstance(v, int)}
