"""The world server: a small loop over parts that each own their state.

One thread does everything. Each turn of the loop takes one message the link received
(:mod:`world.wire`; the Zenoh shell, :mod:`world.zenoh_link`, only queues in its
callbacks: docs/ZENOH.md, never block inside a callback), hands it to the part it is for by
its type, and then does what became due: start the run, end the tick in play and step the
world, hold while paused, open the next tick. The parts:

- :mod:`world.startup`: who tick 0 waits for; resuming from a checkpoint;
- :mod:`world.presence`: robots' liveliness, their grace, joiners, ids handed out;
- :mod:`world.intake`: Acts decoded, taken or refused, refusals told;
- :mod:`world.readings`: batched pheromone reads, the fallback, world/tick;
- :mod:`world.clock`: when a tick ends, lockstep or real time (resend, deadline);
- :mod:`world.broadcast`: Status, Scene, WorldInfo and query answers;
- :mod:`world.outputs`: logs, checkpoints, the final field and summary, the recorder's wait.

Driven without Zenoh (a :class:`world.wire.MemoryLink` and a clock of one's own), the
whole world runs in-process: ``open``, then ``step`` until ``done``, then ``finish``.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Final

from antnav.base.protocol import (
    Keys,
    Leave,
    Missing,
    ProtocolError,
    State,
    decode_control,
    encode,
)
from antnav.base.transport import Rejections

from . import results
from .broadcast import Broadcast, answer
from .clock import LockstepClock, RealtimeClock
from .intake import ActIntake
from .outputs import Outputs, let_the_recorder_finish
from .presence import Presence
from .readings import Readings
from .run_config import FieldShape, field_shape_of
from .scenario import ScenarioError
from .sim import World
from .startup import Startup
from .wire import (
    ActArrived,
    ControlArrived,
    InfoAsked,
    JoinAsked,
    LeaveArrived,
    Link,
    RecorderToken,
    RobotToken,
    SceneAsked,
    StoreToken,
)

log = logging.getLogger(__name__)

WAITING: Final = "waiting"
RUNNING: Final = "running"
FINISHED: Final = "finished"
# How long the loop waits for a message while nothing else can become due: paused, or no
# robot to tick for.
IDLE_S = 0.2
# chosen: in real time a robot whose presence went leaves after this long unless given
# another grace (5 s covers a Wi-Fi reconnection); a lockstep world keeps its seat instead.
REALTIME_GRACE_S = 5.0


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
    # How long a robot whose presence went (its link closed: killed, or a network gap or
    # freeze beyond the 10 s lease) stays in the world before it is declared gone. One that
    # comes back within it (zenoh clients reconnect by themselves in ~1-2 s) never left: it is
    # sent its Sense again and the run goes on as if nothing happened. None (the default): a
    # lockstep world keeps its seat for as long as it takes, so a partition of any length is
    # a pause; real time gives REALTIME_GRACE_S. 0: gone at once.
    presence_grace_s: float | None = None
    # Lockstep: a tick that has waited this many seconds for its robots ends the run, as
    # partial (summary.json's ``gave_up``), instead of waiting on. None (the default): wait as
    # long as it takes.
    give_up_after_s: float | None = None
    # Lockstep: after this many seconds without a robot's Act the robot coasts for the tick
    # (turn 0, speed kept, no retrace) and the tick counts as missed for it; summary.json then
    # records the run as timed. None (the default): wait as long as it takes, so a run depends
    # on nothing but its seed.
    tick_deadline_s: float | None = None
    # The run's id in world/info; None: a new one. launch.py gives its own, which its robots,
    # store and viewer check, so they never join another run's world by mistake.
    run_id: str | None = None
    # The store's field as the world needs it (an empty final field when pheromone is off);
    # None: as run_config gives it (world.run_config.field_shape_of), as python -m antnav.world
    # does.
    field: FieldShape | None = None

    def __post_init__(self) -> None:
        if self.field is None:
            self.field = field_shape_of(self.run_config, "the run config")




class WorldServer:
    def __init__(self, link: Link, world: World, options: ServerOptions,
                 stop_requested: threading.Event | None = None,
                 now: Callable[[], float] = time.monotonic) -> None:
        """Raises CheckpointError for a ``resume`` whose checkpoint cannot be used."""
        self.link = link
        self.world = world
        self.options = options
        self.stop_requested = stop_requested or threading.Event()
        self._now = now
        hz = options.realtime_hz
        self.rejections = Rejections(log)
        self.startup = Startup(expected_robots=options.expected_robots,
                               pheromone=options.pheromone, wait_recorder=options.wait_recorder,
                               out=options.out, resume=options.resume, run_id=options.run_id,
                               start_timeout_s=options.start_timeout_s, now=now)
        self.presence = Presence(self.presence_grace_s, now)
        self.intake = ActIntake(world, link, self.rejections, realtime=bool(hz))
        self.readings = Readings(world, link, self.rejections, pheromone=options.pheromone,
                                 batched=not hz, ticks=options.ticks)
        self.clock = (RealtimeClock(world, link, self.intake, hz, now) if hz else
                      LockstepClock(world, link, self.intake, self.presence, self.readings,
                                    options.tick_deadline_s, now, on_wait=self._waiting))
        self.broadcast = Broadcast(world, link, ticks=options.ticks,
                                   pheromone=options.pheromone, run_config=options.run_config,
                                   run_id=self.startup.run_id, realtime_hz=hz,
                                   scene_every=options.scene_every,
                                   checkpoint_every=(options.checkpoint_every
                                                     if options.out is not None else 0))
        assert options.field is not None  # ServerOptions.__post_init__ fills it in
        self.outputs = Outputs(world, link, self.rejections, out=options.out,
                               checkpoint_every=options.checkpoint_every,
                               pheromone=options.pheromone, field=options.field)
        self.phase: State = WAITING
        self.paused = False  # world/control "pause": hold between two ticks until "resume"
        self.holding = False  # a pause has begun between two ticks (and been announced)
        self._started = time.perf_counter()  # for ticks/s: from the start of tick 0
        # Why the run was ended before its last tick by the give-up limit, if it was.
        self.gave_up: dict | None = None
        self._handlers: dict[type, Callable] = {
            ActArrived: self.intake.take, LeaveArrived: self._on_leave,
            ControlArrived: self._on_control,
            RobotToken: self._on_robot, StoreToken: self._on_store,
            RecorderToken: self._on_recorder, InfoAsked: self._on_info,
            JoinAsked: self._on_join, SceneAsked: self._on_scene_query}

    @property
    def run_id(self) -> str:
        return self.startup.run_id

    @property
    def presence_grace_s(self) -> float | None:
        """The grace in force: None keeps a vanished robot's seat for as long as it takes."""
        grace = self.options.presence_grace_s
        if grace is None and self.options.realtime_hz:
            return REALTIME_GRACE_S
        return grace

    # -- the loop -----------------------------------------------------------

    def run(self) -> dict:
        self.open()
        complete = False
        try:
            while self.step():
                pass
            complete = self.world.tick >= self.options.ticks
        finally:
            summary = self.finish(complete)
        if self.options.wait_recorder:
            let_the_recorder_finish(lambda: self.presence.recorder_alive, self.take, self._now)
        return summary

    def open(self) -> None:
        """Declare everything and announce the wait for robots."""
        self.link.open()
        self._started = time.perf_counter()
        self.startup.open()
        self.broadcast.status(WAITING, 0.0)

    def close(self) -> None:
        self.link.close()

    @property
    def done(self) -> bool:
        """The run is over (all ticks played, or a stop): :meth:`finish` writes it."""
        return self.phase != WAITING and (self.world.tick >= self.options.ticks
                                          or self.stop_requested.is_set())

    def step(self) -> bool:
        """Take one message (waiting at most until something can be due), then do what is.
        False once the run is :attr:`done`."""
        clock = self.clock
        if clock.tick is not None and self.phase == RUNNING:
            # The hot path, once per Act: take() and _advance() written out.
            if self.presence.gone:
                for rid in self.presence.expired():
                    self._depart(rid)
            arrival = self.link.receive(clock.fixed_patience or clock.patience())
            if arrival is not None:
                self._handlers[arrival.__class__](arrival)
            if not self.stop_requested.is_set():
                acts = clock.poll()
                if acts is None:
                    return True  # the tick still waits, so the run is not done
                self._next(acts)
                return not self.done
        elif self.phase == WAITING:
            self.take(self.startup.patience())
        else:  # between two ticks: paused, no robot to tick for, or finished
            self.take(IDLE_S)
        self._advance()
        return not self.done

    def take(self, timeout: float) -> None:
        """Handle one message, waiting at most ``timeout`` for it; robots whose grace ran
        out leave first."""
        if self.presence.gone:
            for rid in self.presence.expired():
                self._depart(rid)
        arrival = self.link.receive(timeout)
        if arrival is not None:
            self._handlers[arrival.__class__](arrival)

    def _advance(self) -> None:
        stop = self.stop_requested.is_set()
        if self.phase != RUNNING:
            if self.phase != WAITING or not (stop or self.startup.due(self.presence)):
                return
            self._begin()
        clock = self.clock
        if clock.tick is None:
            self._next(None)
            return
        acts = clock.stop() if stop else clock.poll()
        if acts is not None:
            self._next(acts)

    def _next(self, acts: dict | None) -> None:
        """The tick in play is over (``acts``: what it plays; None: there was none): play it,
        then hold, or open the next one."""
        if acts is not None:
            self._play(acts)
        if self.stop_requested.is_set() or self.world.tick >= self.options.ticks:
            return  # done: the loop finishes
        if self.paused:
            if not self.holding:
                self._hold()
            return
        if self.holding:
            self._unhold()
        self._open_tick()

    def _begin(self) -> None:
        """Everyone tick 0 needs is up (or a stop came first): into the world, and go."""
        self.startup.enter(self.world, self.presence, self._admit)
        self.phase = RUNNING
        self.outputs.open(fresh=not self.startup.resuming)
        if not self.startup.resuming and self.outputs.checkpoint_due():
            self._checkpoint()
        self._started = time.perf_counter()
        self.broadcast.status(RUNNING, 0.0)
        self._scene()

    def _open_tick(self) -> None:
        world = self.world
        # Robots that came up since the last tick enter now, in id order, so a joiner never
        # stalls a tick it was not sent.
        for rid in self.presence.take_joining():
            if self._admit(rid):
                log.info("robot %d joined at tick %d", rid, world.tick)
        if not world.robots:  # nobody to tick for (launch.py --robots 0): wait for robots
            return
        senses = world.senses()
        repeat_tick = self.readings.for_tick(senses)
        self.clock.open(world.tick, {rid: encode(s) for rid, s in senses.items()},
                        repeat_tick)

    def _admit(self, rid: int) -> bool:
        """Robot ``rid`` enters the world; one the arena has no start pose for (its id is
        beyond what the arena holds) is refused and counted, and never sent a Sense."""
        try:
            self.world.add_robot(rid)
        except ScenarioError as exc:
            self.rejections.reject("alive", f"robot {rid} cannot enter the world: {exc}")
            return False
        return True

    def _play(self, acts: dict) -> None:
        """Step the world with the tick's Acts; then what falls due at the new tick."""
        world = self.world
        self.readings.note_late()
        world.step(acts, on_moved=self.readings.on_moved)
        if self.outputs.checkpoint_due():
            self._checkpoint()
        if world.tick % world.config.status_every == 0:
            elapsed = time.perf_counter() - self._started
            self.broadcast.status(RUNNING, world.tick / elapsed if elapsed > 0 else 0.0)
        if world.tick % self.broadcast.scene_every == 0:
            self._scene()

    def _hold(self) -> None:
        """Paused between two ticks: queries are answered and robots noticed, no tick."""
        self.holding = True
        log.info("paused at tick %d", self.world.tick)
        self._scene(force=True)

    def _unhold(self) -> None:
        self.holding = False
        self.clock.resumed()  # real time: the pause is no missed period
        log.info("resumed at tick %d", self.world.tick)
        self._scene(force=True)

    def _scene(self, force: bool = False) -> None:
        self.broadcast.scene(self.phase, self.paused, force)

    def _checkpoint(self) -> None:
        extra = {"reserved": sorted(self.presence.reserved), "run": self.run_id}
        self.outputs.checkpoint(extra, self.summary(time.perf_counter() - self._started,
                                                    complete=False, partial=True))

    def _waiting(self, waited: float) -> None:
        """A lockstep tick has waited ``waited`` seconds: say whom for, and end the run if
        that is beyond the operator's limit."""
        gone = self.presence.gone
        missing = [Missing(robot=rid, seconds=round(waited, 1), present=rid not in gone)
                   for rid in sorted(self.clock.missing())]
        elapsed = time.perf_counter() - self._started
        self.broadcast.status(RUNNING, self.world.tick / elapsed if elapsed > 0 else 0.0,
                              missing)
        limit = self.options.give_up_after_s
        if limit is None or waited < limit or self.stop_requested.is_set():
            return
        robots = [m.robot for m in missing]
        self.gave_up = {"after_s": limit, "tick": self.world.tick, "waiting_for": robots}
        log.error("gave up at tick %d: waited %.0f s for robots %s (--give-up-after %g); "
                  "ending the run as partial", self.world.tick, waited, robots, limit)
        self.stop_requested.set()

    def _depart(self, rid: int) -> None:
        self.clock.forget(rid)
        if rid in self.world.robots:
            self.world.remove_robot(rid)
            log.warning("robot %d left at tick %d", rid, self.world.tick)
            self._scene()  # the last robot's leaving stops the ticks (and scenes)

    # -- what arrives -------------------------------------------------------

    def _on_control(self, arrival: ControlArrived) -> None:
        try:
            command = decode_control(arrival.payload)
        except ProtocolError as exc:
            self.rejections.reject("world/control", exc)
            return
        if command == "stop":
            log.info("stop requested at tick %d", self.world.tick)
            self.stop_requested.set()
        else:
            self.paused = command == "pause"

    def _on_leave(self, arrival: LeaveArrived) -> None:
        """A robot leaving for good (its operator stopped it): no seat is kept for it."""
        try:
            rid = Keys.robot_of(arrival.key)
            leave = Leave.from_wire(arrival.payload)
            if leave.robot != rid:
                raise ProtocolError(f"leave for robot {leave.robot} on robot {rid}'s key")
        except ProtocolError as exc:
            self.rejections.reject("robot/leave", exc)
            return
        log.info("robot %d leaves the run at tick %d", rid, self.world.tick)
        if self.presence.robot_leaves(rid, rid in self.world.robots):
            self._depart(rid)

    def _on_robot(self, arrival: RobotToken) -> None:
        try:
            rid = Keys.robot_of(arrival.key)
            if rid < 0:  # int() reads "-1"; an id is a non-negative integer
                raise ProtocolError(f"no robot id in key {arrival.key!r}")
        except ProtocolError as exc:
            self.rejections.reject("alive", exc)
            return
        in_world = rid in self.world.robots
        if not arrival.present:
            if self.presence.robot_down(rid, in_world, self.world.tick):
                self._depart(rid)
            return
        away = self.presence.robot_up(rid, in_world, ticking=self.phase != WAITING)
        if away is not None:  # back within the grace: it never left
            log.warning("robot %d is back after %.1f s at tick %d", rid, away, self.world.tick)
            self.clock.send_again_to(rid)

    def _on_store(self, arrival: StoreToken) -> None:
        self.presence.note_store(arrival.present)
        if not arrival.present:
            log.warning("the pheromone store went away at tick %d", self.world.tick)
        elif self.phase != WAITING and self.options.pheromone:
            self.readings.say_tick()  # a store that comes back learns where the world is

    def _on_recorder(self, arrival: RecorderToken) -> None:
        self.presence.note_recorder(arrival.present)

    def _on_info(self, arrival: InfoAsked) -> None:
        answer(arrival.query, "world/info", self.broadcast.info, self.rejections)

    def _on_join(self, arrival: JoinAsked) -> None:
        answer(arrival.query, "world/join", self._join, self.rejections)

    def _on_scene_query(self, arrival: SceneAsked) -> None:
        answer(arrival.query, "world/scene",
               lambda: self.broadcast.scene_now(self.phase, self.paused).to_wire(),
               self.rejections)

    def _join(self) -> dict:
        rid = self.presence.hand_out(set(self.world.all_stats())
                                     | set(self.options.expected_robots))
        log.info("robot id %d handed out", rid)
        return {"v": 1, "robot": rid}

    # -- the end --------------------------------------------------------------

    def summary(self, wall: float, complete: bool, partial: bool = False) -> dict:
        options = self.options
        extra: dict[str, object] = {"rejections": dict(self.rejections.counts),
                                    "act_refusals": dict(self.intake.refusals),
                                    "presence_grace_s": self.presence_grace_s,
                                    "timing": (f"realtime {options.realtime_hz:g} Hz"
                                               if options.realtime_hz else "lockstep")}
        if options.tick_deadline_s is not None and not options.realtime_hz:
            # A run where the deadline fired depends on timing, not only on its seed.
            misses = self.clock.deadline_misses
            extra["tick_deadline"] = {"seconds": options.tick_deadline_s, "missed": misses,
                                      "fired": misses > 0}
        if self.world.series_every:
            extra["series_every"] = self.world.series_every
        if self.startup.resumed_from is not None:
            extra["resumed_from_tick"] = self.startup.resumed_from
        if self.gave_up is not None:
            extra["gave_up"] = self.gave_up
        if self.clock.senses_resent:  # how the transport went, not what the robots did
            extra["senses_resent"] = self.clock.senses_resent
        if self.readings.unseen:  # pheromone_share and its concentration miss these ticks
            extra["pheromone_readings_unseen"] = self.readings.unseen
        return results.summary(
            self.world, ticks_requested=options.ticks, pheromone=options.pheromone,
            run_config=options.run_config, wall_time_s=wall, mode="distributed",
            complete=complete, partial=partial, extra=extra)

    def finish(self, complete: bool) -> dict:
        """Write the results, say the run is finished, and give its summary."""
        summary = self.summary(time.perf_counter() - self._started, complete)
        if self.phase == WAITING and self.startup.resuming:
            # A resumed world that could not restore: its folder holds the crashed run's
            # results up to the checkpoint, which nothing must overwrite.
            log.warning("not resumed: the results in %s are left as they were",
                        self.options.out)
        else:
            self.outputs.finish(summary, self.presence.store_alive)
        self.paused, self.phase = False, FINISHED
        self._scene(force=True)  # before the status: a viewer may leave on that
        self.broadcast.status(FINISHED, summary["ticks_per_s"] or 0.0)
        self.readings.report()
        log.info("finished at tick %d (%s)", self.world.tick,
                 "complete" if complete else "stopped early")
        return summary
