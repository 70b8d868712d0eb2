"""The robot process: a thin Zenoh shell around :class:`robot.brain.Brain`, or around a
controller of your own (:mod:`antnav.robot.controller`, ``RobotNode(controller=...)``).

Per tick: receive ``Sense``, let the brain observe it, send its deposit batches
and (unless the Sense brought the reading) the pheromone reading query together, wait
for the acknowledgements and the reading, let the brain decide, publish ``Act``.
The brain never sees Zenoh.
"""

from __future__ import annotations

import logging
import math
import queue
import threading
import time
from collections.abc import Callable
from pathlib import Path

import zenoh

from antnav.base.protocol import (
    AHEAD,
    BEHIND,
    ActRefused,
    Deposit,
    DepositAck,
    Keys,
    Leave,
    PheromoneQuery,
    PheromoneReading,
    ProtocolError,
    Sense,
    SenseReading,
    Status,
    decode_error,
    encode,
)
from antnav.base.settings.brain_config import BodyInfo, BrainConfig
from antnav.base.settings.checks import config_from_dict
from antnav.base.transport import LOCKSTEP_PRIORITY, Rejections, ask_world, fetch_world_info

from . import persistence, rulebase
from .brain import Brain
from .controller import Controlled, ControllerFactory

log = logging.getLogger(__name__)

QUERY_TIMEOUT_S = 2.0
SEQ_PER_TICK = 8  # above the brain's at most 3 marking actions per tick
CHECKPOINT_EVERY = 200  # ticks between checkpoints of the rule base
# In real time: how long a robot keeps asking for a reading no store answers, resends a
# deposit no store acknowledges, and waits for a world that went away to come back. In
# lockstep it does each for as long as it takes (a partition of any length is a pause, and a
# reading or deposit given up would change the run): only an operator's --give-up-after, or
# the world's end, stops it.
READ_PATIENCE_S = 10.0
DEPOSIT_PATIENCE_S = 60.0
WORLD_PATIENCE_S = 30.0
SENSE_QUEUE = 100_000  # senses zenoh holds for the tick thread (a lockstep world sends one)


class Stopped(Exception):
    """The run ended (or the robot was stopped) while a tick waited for the store."""


def request_id(session: zenoh.Session, keys: Keys, timeout_s: float) -> int:
    """A free robot id from the world (``world/join``), for robots attaching without one."""
    answer = ask_world(session, keys.world_join, timeout_s,
                       lambda d: isinstance(d.get("robot"), int) and d["robot"] >= 0)
    return answer["robot"]


class RobotNode:
    def __init__(self, session: zenoh.Session, robot: int, keys: Keys = Keys(),
                 info: dict | None = None, start_timeout_s: float = 60.0,
                 checkpoint_dir: Path | None = None, think_s: float = 0.0,
                 give_up_s: float | None = None,
                 controller: ControllerFactory | None = None) -> None:
        """``give_up_s``: how long to wait for a world that went away before giving up (exit
        with :attr:`gave_up` set); None: for as long as it takes in lockstep, and
        WORLD_PATIENCE_S in real time. ``controller``: a controller factory of your own
        (``factory(robot, seed, body)``, :mod:`antnav.robot.controller`) in place of the
        learning classifier system; such a robot keeps no checkpoint nor rule-base snapshots
        (``checkpoint_dir`` is ignored) and starts afresh when it comes back."""
        self.session = session
        self.robot = robot
        self.keys = keys
        self.rejections = Rejections(log)
        info = info if info is not None else fetch_world_info(session, keys, start_timeout_s)
        # The run's brain config (the launcher's profile), checked key by key: a world that
        # sends a key this robot does not know is a clear error, not a silent default.
        brain_config = config_from_dict(BrainConfig, info.get("run_config", {}).get("brain", {}),
                                        "world/info run_config", "brain")
        body = BodyInfo.from_wire(info["body"])
        #: The LCS brain (None when a controller of your own drives this robot).
        self.brain: Brain | None = None
        #: What the ticks drive: the brain, or the controller behind its checks.
        self.controller: Brain | Controlled
        if controller is None:
            self.brain = self.controller = Brain(robot, int(info["seed"]), brain_config, body,
                                                 pheromone=bool(info["pheromone"]))
        else:
            self.controller = Controlled(controller(robot, int(info["seed"]), body), robot,
                                         body, pheromone=bool(info["pheromone"]))
            checkpoint_dir = None
        self.missed_readings = 0
        lockstep = not info.get("realtime_hz")
        self.world_patience_s = give_up_s if give_up_s is not None else \
            (math.inf if lockstep else WORLD_PATIENCE_S)
        self.read_patience_s = math.inf if lockstep else READ_PATIENCE_S
        self.deposit_patience_s = math.inf if lockstep else DEPOSIT_PATIENCE_S
        self.gave_up = False  # the world went away for longer than world_patience_s
        self.think_s = think_s  # an artificial delay per decision, to test timing
        self.checkpoint = None if checkpoint_dir is None else persistence.path_for(checkpoint_dir,
                                                                                  robot)
        # The rule base at each quarter of the run, beside the checkpoint, for the learning
        # test (robot/rulebase.py): taken at the start of those ticks, as the in-process runner
        # takes them, and at the end.
        self.snapshot_dir = checkpoint_dir
        # A lockstep world's checkpoint interval (WorldInfo ``checkpoint_every``): the brain
        # before each of those ticks is kept (robot-<id>.at-<tick>.json, the newest two), so
        # a world that goes back to its checkpoint finds the robot as it was then (_rewind).
        every = info.get("checkpoint_every")
        self.rewind_every = every if lockstep and isinstance(every, int) and every > 0 \
            and self.checkpoint is not None else 0
        ticks = info.get("ticks")
        self.run_ticks = ticks if isinstance(ticks, int) and ticks > 0 else None
        self._snapshots = set(rulebase.snapshot_ticks(self.run_ticks)) \
            if checkpoint_dir is not None and self.run_ticks else set()
        # Reads on the robot's own key, which the store checks; a world whose ``minor`` is
        # below 5 has a store that knows only the shared one (docs/PROTOCOL.md, "Changelog").
        minor = info.get("minor")
        self._read_key = keys.read(robot) if isinstance(minor, int) and minor >= 5 \
            else keys.pheromone_read
        self.acts_refused = 0  # Acts the world refused (it said why on robot/<id>/error)
        # The last Sense answered and the Act it got: a Sense sent again (the world does after
        # our link came back) is answered with the same Act, not decided a second time.
        self._answered: tuple[Sense, bytes] | None = None
        run = info.get("run")
        self.run_id = run if isinstance(run, str) else None
        self._last_tick = -1
        # The journal of the ticks played since the last checkpoint (robot/persistence.py),
        # its generation, and the tick a restarted robot goes on from (None: not restarted
        # from a journal, or already gone on).
        self._journal: persistence.Journal | None = None
        self._journal_gen = 0
        self._resume_tick: int | None = None
        if self.checkpoint is not None and self.checkpoint.exists():
            try:
                header = persistence.load(self._brain, self.checkpoint, run=self.run_id)
                log.warning("robot %d resumed its rule base from %s (saved at tick %s, %d "
                            "evolutions so far)", robot, self.checkpoint, header["tick"],
                            self._brain.stats.evolutions)
                if header["journal"] is not None:
                    self._replay(header["journal"], header["next_tick"])
            except persistence.OtherRunCheckpoint as exc:
                # A folder reused across runs: this run starts from nothing, as the paper's
                # robots do; the old file is replaced at the first save.
                log.warning("robot %d starts with a fresh rule base: %s", robot, exc)
        self.finished = False
        self.stopped = False  # stop() was asked: it leaves the run rather than vanishing
        self._inbox: queue.SimpleQueue = queue.SimpleQueue()
        self._tick_error: Exception | None = None

    def run(self) -> None:
        """Serve ticks until the world finishes (or goes for good) or :meth:`stop`.

        Senses wait in zenoh's own channel and a tick thread takes them from there: one
        thread hand-off per tick instead of two (a Python callback thread, then a queue),
        about 10 % of a robot's CPU per tick (docs/PERFORMANCE.md). This thread keeps the
        rare events (status, the world's presence, stop) and signals, and ends the tick
        thread by undeclaring the sense subscriber, which closes that channel."""
        s, k, put = self.session, self.keys, self._inbox.put
        senses = s.declare_subscriber(k.sense(self.robot),
                                      zenoh.handlers.FifoChannel(SENSE_QUEUE))
        subs = [
            s.declare_subscriber(k.world_status,
                                 lambda smp: put(("status", smp.payload.to_bytes()))),
            s.liveliness().declare_subscriber(k.world_alive, history=True,
                                              handler=lambda smp: put(("world", smp.kind))),
            s.declare_subscriber(k.error(self.robot),
                                 lambda smp: put(("error", smp.payload.to_bytes()))),
        ]
        # BLOCK, not the default DROP: a dropped act would stall the world's tick for good.
        self._act = s.declare_publisher(k.act(self.robot), express=True,
                                        priority=LOCKSTEP_PRIORITY,
                                        congestion_control=zenoh.CongestionControl.BLOCK)
        # No consolidation: one store answers, and its reply is handed over as it arrives
        # (docs/ZENOH.md; bench/floor.py --consolidation none measured ~6 % more ticks/s).
        none = zenoh.ConsolidationMode.NONE
        self._read = s.declare_querier(self._read_key, timeout=QUERY_TIMEOUT_S,
                                       consolidation=none, priority=LOCKSTEP_PRIORITY)
        self._deposit = s.declare_querier(k.deposit(self.robot), timeout=QUERY_TIMEOUT_S,
                                          consolidation=none, priority=LOCKSTEP_PRIORITY)
        ticker = threading.Thread(target=self._tick_loop, args=(senses.handler,),
                                  name=f"robot-{self.robot}-ticks", daemon=True)
        ticker.start()
        # Presence last: the world starts sending only once our subscriber exists.
        token = s.liveliness().declare_token(k.robot_alive(self.robot))
        world_gone_at, said_gone = None, False
        try:
            while not self.finished:
                try:
                    kind, payload = self._inbox.get(timeout=0.5)
                except queue.Empty:
                    gone_for = 0.0 if world_gone_at is None else time.monotonic() - world_gone_at
                    if gone_for > self.world_patience_s:
                        log.error("robot %d: the world did not come back in %.0f s; giving "
                                  "up", self.robot, self.world_patience_s)
                        self.gave_up = self.finished = True
                    elif gone_for > 0 and not said_gone:
                        # Said only now: a world that finished goes away as its last status
                        # arrives (not always in that order), and that is no news.
                        log.warning("robot %d: the world went away at tick %d; waiting for "
                                    "it%s", self.robot, self._last_tick,
                                    "" if math.isinf(self.world_patience_s) else
                                    f" up to {self.world_patience_s:g} s")
                        said_gone = True
                    continue
                if kind == "status":
                    self._on_status(payload)
                elif kind == "error":
                    self._on_refusal(payload)
                elif kind == "world" and payload == zenoh.SampleKind.DELETE:
                    # It may be restarting from a checkpoint (launch.py does that): wait.
                    world_gone_at = time.monotonic()
                elif kind == "world" and payload == zenoh.SampleKind.PUT:
                    if said_gone:
                        log.warning("robot %d: the world is back", self.robot)
                    world_gone_at, said_gone = None, False
        finally:
            senses.undeclare()  # the tick thread finishes the tick it is in, then returns
            ticker.join()
            self.save_checkpoint()
            # The run's last tick was answered (snapshots are taken only with a folder).
            if self.snapshot_dir is not None and self._last_tick + 1 in self._snapshots:
                rulebase.save_snapshot(self.snapshot_dir, self.robot, self._last_tick + 1,
                                       self._brain.rules)
            # For good: no seat to keep for it. A user's controller that failed is gone for good
            # too (nothing restarts it); an LCS robot that crashed is restarted by launch.py and
            # keeps its seat.
            failed = self._tick_error is not None and self.brain is None
            if self.stopped or self.gave_up or failed:
                s.put(k.leave(self.robot), encode(Leave(self.robot)))
            token.undeclare()
            for sub in subs:
                sub.undeclare()
        if self._tick_error is not None:
            raise self._tick_error

    def _tick_loop(self, senses: zenoh.handlers.Handler) -> None:
        """The tick thread: the only one touching the brain while :meth:`run` runs."""
        def more() -> bytes | None:
            try:
                sample = senses.try_recv()
            except zenoh.ZError:  # undeclared: nothing more
                return None
            return None if sample is None else sample.payload.to_bytes()

        try:
            while True:
                try:
                    sample = senses.recv()
                except zenoh.ZError:  # run() undeclared the subscriber: the run is over
                    return
                self._on_sense(self._newest_sense(sample.payload.to_bytes(), more))
        except Stopped:
            return  # the tick is left unanswered: the run is over
        except Exception as exc:  # a bug: end the run as an exception in run() would have
            self._tick_error = exc
            self.finished = True
            self._inbox.put(("ticks", b""))

    def _newest_sense(self, payload: bytes,
                      more: Callable[[], bytes | None] = lambda: None) -> Sense | None:
        """The latest valid sense waiting (``more`` gives the next one waiting, or None): a
        robot that fell behind a real-time world acts on the present, not on a backlog (in
        lockstep there is never more than one valid one). Latest by arrival, not by tick: a
        world restarted from a checkpoint counts from an earlier tick than the senses its
        previous run left queued."""
        newest = self._decode_sense(payload)
        while (other := more()) is not None:
            sense = self._decode_sense(other)
            if sense is not None:
                if newest is not None:  # events are sent once: the dropped ones' go along
                    sense.events = newest.events + sense.events
                newest = sense
        return newest

    def _decode_sense(self, payload: bytes) -> Sense | None:
        try:
            sense = Sense.from_wire(payload)
            if sense.robot != self.robot:
                raise ProtocolError(f"sense for robot {sense.robot} on robot {self.robot}'s key")
        except ProtocolError as exc:
            self.rejections.reject("robot/sense", exc)
            return None
        return sense

    def _replay(self, gen: int, next_tick: int) -> None:
        """Play the checkpoint's journal through the brain again, as it was played: the brain
        ends as it was after the journal's last tick, which a robot killed mid-run then goes
        on from. Nothing is sent: those ticks' deposits were acknowledged and their Acts sent
        before they were journaled; the last one's Act is kept for the world's resend."""
        assert self.checkpoint is not None
        path = persistence.journal_path(self.checkpoint, gen)
        records = persistence.read_journal(path)
        for sense, reading in records:
            self._brain.observe(sense)
            act = encode(self._brain.decide(reading if self._brain.pheromone else None))
            self._answered = (sense, act)
            self._last_tick = sense.tick
        self._journal_gen = gen
        self._journal = persistence.Journal(path, fresh=False)
        self._resume_tick = records[-1][0].tick + 1 if records else next_tick
        log.warning("robot %d replayed %d ticks from its journal; going on from tick %d",
                    self.robot, len(records), self._resume_tick)

    def save_checkpoint(self, next_tick: int | None = None) -> None:
        """The brain as it is now, which is the state before tick ``next_tick`` (the tick
        after the last one played, unless told), and a new, empty journal going on from it."""
        if self.checkpoint is None or self._last_tick < 0:
            return
        gen = self._journal_gen + 1
        journal = persistence.Journal(persistence.journal_path(self.checkpoint, gen), fresh=True)
        persistence.save(self._brain, self.checkpoint, self._last_tick, run=self.run_id,
                         journal=gen,
                         next_tick=self._last_tick + 1 if next_tick is None else next_tick)
        old, self._journal, self._journal_gen = self._journal, journal, gen
        if old is not None:
            old.close()
            old.path.unlink(missing_ok=True)

    def _rewind_path(self, tick: int) -> Path:
        assert self.checkpoint is not None
        return self.checkpoint.with_name(f"{self.checkpoint.stem}.at-{tick}.json")

    def _keep_rewind_point(self, tick: int) -> None:
        """The brain before ``tick``, a tick the world checkpoints at (its checkpoint of that
        tick was written before this Sense was sent); the older ones but the last are removed."""
        persistence.save(self._brain, self._rewind_path(tick), tick, run=self.run_id)
        assert self.checkpoint is not None
        prefix = f"{self.checkpoint.stem}.at-"
        kept = sorted((int(p.name[len(prefix):-len(".json")]), p)
                      for p in self.checkpoint.parent.glob(f"{prefix}*.json")
                      if p.name[len(prefix):-len(".json")].isdigit())
        for t, p in kept[:-2]:
            if t < tick:
                p.unlink(missing_ok=True)

    def _rewind(self, tick: int) -> None:
        """A Sense of a tick already played, not the one answered last: the world went back
        to its checkpoint of ``tick`` (a restarted world, ``--resume``). The brain goes back
        to what it was before that tick, so it decides the ticks played again as it did
        (its deposit numbers too: the store, gone back to the same tick, takes them anew),
        and a new journal starts there. Without that tick's brain it goes on as it is."""
        path = self._rewind_path(tick)
        if not path.exists():
            log.warning("robot %d: the world went back to tick %d, and no brain of that tick "
                        "is kept; going on as it is", self.robot, tick)
            return
        played = self._last_tick
        persistence.load(self._brain, path, run=self.run_id)
        self._answered, self._resume_tick = None, None
        self._last_tick = tick
        self.save_checkpoint(next_tick=tick)
        log.warning("robot %d: the world went back to its checkpoint of tick %d; so does its "
                    "brain (it had played up to tick %d)", self.robot, tick, played)

    @property
    def _brain(self) -> Brain:
        """The LCS brain, for what only it has (checkpoints, rule-base snapshots): a robot
        with a controller of its own has neither (its checkpoint_dir is None)."""
        assert self.brain is not None, "only the LCS brain keeps checkpoints"
        return self.brain

    def stop(self) -> None:
        """Leave the run for good (its operator's Ctrl-C): the world is told, so it frees the
        seat a robot that only vanished would keep."""
        self.stopped = True
        self._inbox.put(("stop", b""))
        self.finished = True

    def _on_sense(self, sense: Sense | None) -> None:
        if sense is None:
            return
        answered = self._answered
        if answered is not None and sense.tick == answered[0].tick and sense == answered[0]:
            self._act.put(answered[1])  # sent again: our Act may have been lost on the way
            return
        if sense.tick <= self._last_tick and self.rewind_every:
            self._rewind(sense.tick)
        if self._resume_tick is not None:
            # Restarted from its journal: on the tick it died in (its deposits, if any went
            # out, have the same numbers and contents, so the store takes them as duplicates)
            # it is the robot that died. On any other (a world that went on without it, or
            # went back to its own checkpoint) it numbers its deposits as below.
            if sense.tick != self._resume_tick:
                self.controller.skip_deposit_numbers(SEQ_PER_TICK * (sense.tick + 1))
            self._resume_tick = None
        elif self._last_tick < 0:
            # A robot that (re)starts mid-run numbers its deposits above any its earlier
            # incarnation can have used (at most 3 batches a tick, and that incarnation may
            # have deposited for this very tick), so none is a "duplicate".
            self.controller.skip_deposit_numbers(SEQ_PER_TICK * (sense.tick + 1))
        self._last_tick = sense.tick
        if self.checkpoint is not None and (sense.tick % CHECKPOINT_EVERY == 0
                                            or self._journal is None):
            self.save_checkpoint(next_tick=sense.tick)
        if self.rewind_every and sense.tick % self.rewind_every == 0:
            self._keep_rewind_point(sense.tick)
        if self.snapshot_dir is not None and sense.tick in self._snapshots:
            rulebase.save_snapshot(self.snapshot_dir, self.robot, sense.tick,
                                   self._brain.rules)
        brain = self.controller
        deposits = brain.observe(sense)
        query = reading_replies = None
        reading: PheromoneReading | SenseReading | None = \
            (sense.reading or None) if brain.pheromone else None  # UNSET: none sent
        if brain.pheromone and reading is None:  # else the world brought it
            query = PheromoneQuery(tick=sense.tick, robot=self.robot, x=sense.x, y=sense.y)
            reading_replies = self._read.get(payload=encode(query))
        pending = [(d, self._deposit.get(payload=encode(d))) for d in deposits]
        if query is not None:
            reading = self._collect_reading(reading_replies, query)
        for batch, replies in pending:
            self._confirm_deposit(batch, replies)
        if self.think_s:
            time.sleep(self.think_s)
        act = encode(brain.decide(reading))
        self._answered = (sense, act)
        if self._journal is not None:  # before the Act goes: the world may move on with it
            self._journal.append(encode(sense), None if reading is None
                                 else (reading.kind, reading.concentration))
        self._act.put(act)

    def _collect_reading(self, replies, query: PheromoneQuery) -> PheromoneReading | None:
        """The store's reading; asked again while no store answers (it may be restarting, or
        the link be down), for up to ``read_patience_s``, since a missing reading would
        change the run. Raises Stopped when the run ends meanwhile."""
        deadline = time.monotonic() + self.read_patience_s
        while True:
            pause = 0.05  # no store answered: it may be restarting
            for reply in replies:
                if reply.ok is not None:
                    try:
                        return PheromoneReading.from_wire(reply.ok.payload.to_bytes())
                    except ProtocolError as exc:
                        self.rejections.reject("pheromone/read reply", exc)
                elif reply.err is not None:
                    reason, code = decode_error(reply.err.payload.to_bytes())
                    if code == BEHIND:  # that tick is over for the store: asking again won't do
                        self.missed_readings += 1
                        log.warning("robot %d: no pheromone reading at tick %d: %s", self.robot,
                                    query.tick, reason)
                        return None
                    if code == AHEAD:  # our Sense overtook the world's word to the store
                        pause = 0.002
                    else:
                        self.rejections.reject("pheromone/read", reason)
            if time.monotonic() > deadline:
                break
            if self.finished:
                raise Stopped
            time.sleep(pause)
            replies = self._read.get(payload=encode(query))
        self.missed_readings += 1
        log.warning("robot %d: no pheromone reading at tick %d (%d missed)", self.robot,
                    query.tick, self.missed_readings)
        return None

    def _confirm_deposit(self, batch: Deposit, replies) -> None:
        """Wait for the store's acknowledgement, resending the batch if none comes, for up
        to ``deposit_patience_s``. Raises Stopped when the run ends meanwhile."""
        deadline = time.monotonic() + self.deposit_patience_s
        attempt = 0
        while True:
            for reply in replies:
                if reply.ok is not None:
                    try:
                        DepositAck.from_wire(reply.ok.payload.to_bytes())
                        return
                    except ProtocolError as exc:
                        self.rejections.reject("pheromone/deposit reply", exc)
            if time.monotonic() > deadline:
                break
            if self.finished:
                raise Stopped
            attempt += 1
            if attempt == 1 or attempt % 60 == 0:  # about once a minute while it lasts
                log.warning("robot %d: deposit %d not acknowledged, resending (attempt %d)",
                            self.robot, batch.seq, attempt)
            time.sleep(min(1.0, 0.1 * attempt))  # no store may be there: let it come back
            replies = self._deposit.get(payload=encode(batch))
        log.error("robot %d: deposit %d lost: no store acknowledged it in %.0f s", self.robot,
                  batch.seq, self.deposit_patience_s)

    def _on_refusal(self, payload: bytes) -> None:
        """The world refused one of our Acts and says why: a bug on our side, logged
        (at most once per 5 s, with the count) rather than silently stalling the tick."""
        try:
            refused = ActRefused.from_wire(payload)
        except ProtocolError as exc:
            self.rejections.reject("robot/error", exc)
            return
        self.acts_refused += 1
        self.rejections.reject("act refused by the world",
                               f"{refused.reason} at tick {refused.tick}: {refused.detail}")

    def _on_status(self, payload: bytes) -> None:
        try:
            status = Status.from_wire(payload)
        except ProtocolError as exc:
            self.rejections.reject("world/status", exc)
            return
        if status.state == "finished":
            self.finished = True
