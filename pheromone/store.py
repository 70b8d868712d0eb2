"""The pheromone store: a thin Zenoh shell around :class:`~pheromone.field.PheromoneField`.

Queryables on ``Keys.pheromone_read``, ``deposit_all`` (each robot's own deposit key),
``pheromone_deposit`` (the shared deposit key of the first release) and ``pheromone_field``,
and a liveliness token (``Keys.pheromone_alive``). Zenoh callbacks do no work: they
only push the query into a queue (docs/ZENOH.md: never block or call Zenoh inside a
callback), and one loop thread answers every query. Single-threaded access to the
field is what keeps it deterministic, and it needs no lock.

A malformed payload is answered with ``reply_err`` carrying ``{"v": 1, "error":
reason}`` (msgpack), counted in :class:`antnav.base.transport.Rejections`, and never
stops the store.
"""

from __future__ import annotations

import logging
import queue
import threading
from collections.abc import Callable
from typing import Any

import numpy as np
import zenoh

from antnav.base.protocol import (
    AHEAD,
    BEHIND,
    PROTOCOL_VERSION,
    Deposit,
    DepositAck,
    Keys,
    PheromoneBatchQuery,
    PheromoneBatchReading,
    PheromoneQuery,
    PheromoneReading,
    ProtocolError,
    TickRefused,
    WorldTick,
    check_any_query,
    decode_map,
    encode,
    error_payload,
    pack,
)
from antnav.base.transport import Rejections

from .field import KIND_NAMES, PheromoneField
from .journal import FieldJournal

log = logging.getLogger(__name__)

Handler = Callable[[bytes | None], bytes]

# Batched reads of up to this many robots go point by point in plain Python
# (PheromoneField.read_list), beyond it through numpy (read_many): measured equal at ~15
# points in a hot loop (5 points: 2.8 against 7.7 µs), and the store answers with cold
# caches, where numpy costs more.
SMALL_BATCH = 16
TICK = "world/tick"  # the inbox's tag for the world's tick announcements (not a queryable)


def _require(payload: bytes | None) -> bytes:
    if payload is None:
        raise ProtocolError("empty payload")
    return payload


class PheromoneStore:
    """Answers the three pheromone queries against one field.

    The ``handle_*`` methods are pure (bytes in, bytes out, ProtocolError or
    ValueError on bad input) so they can be tested without Zenoh; :meth:`serve`
    connects them to a session.
    """

    def __init__(self, field: PheromoneField, keys: Keys,
                 rejections: Rejections | None = None,
                 journal: FieldJournal | None = None, rewind_every: int = 0) -> None:
        """``rewind_every``: the world's checkpoint interval (launch.py gives its
        ``--checkpoint-every``); the field as it was before each such tick's batched read
        is kept (the newest two), so a world resumed from its checkpoint of that tick finds
        the field it had then (:meth:`handle_read_all`). 0: none kept."""
        self.field = field
        self.rewind_every = rewind_every
        # tick -> the field's state just before the world's batched read of that tick.
        self._rewind_points: dict[int, dict] = {}
        self.rewinds = 0
        self.keys = keys
        self.journal = journal  # when set, every change is on disk before its reply
        self.rejections = rejections or Rejections(log)
        self.reads = 0
        self.deposits = 0
        # The newest tick a world said it plays (world/tick, or its batched read): reads
        # and deposits for later ticks are refused, so nobody can pull anyone's held-back
        # deposits forward. A field resumed from its journal was read up to its horizon.
        self.world_tick = field.horizon
        self.refusals: dict[str, int] = {AHEAD: 0, BEHIND: 0}
        self.field_queries = 0
        self.errors = 0  # internal errors (bugs), distinct from rejected input
        # Called with the payload of each deposit accepted (serve: pheromone/deposits).
        self.on_deposit: Callable[[bytes], None] | None = None
        self.handlers: dict[str, tuple[str, Handler]] = {
            keys.read_all_robots: ("read", self.handle_read),
            keys.pheromone_read: ("read", self.handle_read),
            keys.pheromone_read_all: ("read_all", self.handle_read_all),
            keys.deposit_all: ("deposit", self.handle_deposit),
            keys.pheromone_deposit: ("deposit", self.handle_deposit),
            keys.pheromone_field: ("field", self.handle_field),
        }

    # ------------------------------------------------------------------ handlers

    def world_at(self, tick: int) -> None:
        """A world plays ``tick`` (world/tick): reads and deposits up to it are allowed."""
        if tick > self.world_tick:
            self.world_tick = tick

    def handle_world_tick(self, payload: bytes) -> None:
        self.world_at(WorldTick.from_wire(payload).tick)

    def _refuse(self, reason: str, code: str) -> None:
        self.refusals[code] += 1
        raise TickRefused(reason, code)

    def _check_read(self, tick: int) -> None:
        """A robot's read for ``tick`` is answered as that tick, or refused."""
        if tick > self.world_tick:
            self._refuse(f"read for tick {tick}: the world is at tick {self.world_tick}", AHEAD)
        if tick < self.field.horizon:
            self._refuse(f"read for tick {tick} after a read for tick {self.field.horizon}: "
                         f"it would see deposits of later ticks", BEHIND)

    def handle_read(self, payload: bytes | None, robot: int | None = None) -> bytes:
        """A robot's read; ``robot`` is the id of the key it came on (robot/<id>/read), None
        on the shared key of earlier releases."""
        q = PheromoneQuery.from_wire(_require(payload))
        if robot is not None and q.robot != robot:
            raise ProtocolError(f"read for robot {q.robot} asked on robot {robot}'s key")
        self._check_read(q.tick)
        horizon = self.field.horizon
        kind, conc = self.field.read(q.x, q.y, q.tick)
        if self.journal is not None and self.field.horizon != horizon:
            self.journal.record_commit(q.tick)
        self.reads += 1
        return encode(PheromoneReading(tick=q.tick, kind=kind, concentration=conc))

    def handle_read_all(self, payload: bytes | None) -> bytes:
        """Every robot's reading of one tick: the same cells and commits as one
        ``handle_read`` per robot, in one message. The world asks it (under ``--secure`` nobody
        else may), so its tick is the world's: it may be behind the horizon (a world resumed
        from a checkpoint; counted in ``late_reads``), and it moves the world's tick on."""
        q = PheromoneBatchQuery.from_wire(_require(payload))
        if self.rewind_every and q.tick % self.rewind_every == 0:
            self._rewind_point(q.tick)
        self.world_at(q.tick)
        horizon = self.field.horizon
        if len(q.x) <= SMALL_BATCH:
            kind_names, concentrations = self.field.read_list(q.x, q.y, q.tick)
        else:
            kinds, conc = self.field.read_many(q.x, q.y, q.tick)
            kind_names = [KIND_NAMES[k] for k in kinds.tolist()]
            concentrations = conc.tolist()
        if self.journal is not None and self.field.horizon != horizon:
            self.journal.record_commit(q.tick)
        self.reads += len(q.robots)
        return encode(PheromoneBatchReading(tick=q.tick, kinds=kind_names,
                                            concentrations=concentrations))

    def _rewind_point(self, tick: int) -> None:
        """The world reads ``tick``, one of its checkpoint ticks. Read for the first time:
        keep the field as it is (what the world's checkpoint of ``tick`` goes with). Read
        again after a later tick was read: the world went back to its checkpoint of
        ``tick`` (a restarted world, ``--resume``): the field goes back to what it was then,
        deposits, pending batches, the ``(robot, seq)`` seen and counters alike, so the
        robots' deposits of the ticks played again are taken anew."""
        f = self.field
        if tick >= f.horizon:
            if tick not in self._rewind_points:
                self._rewind_points[tick] = f.state()
                for old in sorted(self._rewind_points)[:-2]:
                    del self._rewind_points[old]
            return
        state = self._rewind_points.get(tick)
        if state is None:  # e.g. this store was restarted since: the field stays
            log.warning("the world reads tick %d again, behind the field's horizon %d; no "
                        "field of that tick is kept, so it stays as it is", tick, f.horizon)
            return
        horizon = f.horizon
        f.restore(state)
        self.world_tick = tick
        self._rewind_points = {t: s for t, s in self._rewind_points.items() if t <= tick}
        self.rewinds += 1
        if self.journal is not None:  # a restart from here on finds the rewound field
            self.journal.snapshot()
        log.warning("the world went back to its checkpoint of tick %d: the field is back "
                    "to that tick (it was at tick %d)", tick, horizon)

    def handle_deposit(self, payload: bytes | None) -> bytes:
        raw = _require(payload)
        d = Deposit.from_wire(raw)
        if d.tick > self.world_tick:
            self._refuse(f"deposit for tick {d.tick}: the world is at tick {self.world_tick}",
                         AHEAD)
        code, idx = self.field.resolve(d.kind, d.seq, d.points)
        cells, duplicate = self.field.deposit_cells(d.tick, d.robot, d.seq, code, idx)
        if self.journal is not None and not duplicate:
            self.journal.record_deposit(d.tick, d.robot, d.seq, code, idx)
        self.deposits += 1
        if self.on_deposit is not None and not duplicate:
            self.on_deposit(raw)
        return encode(DepositAck(robot=d.robot, seq=d.seq, cells=cells, duplicate=duplicate))

    def handle_robot_deposit(self, key: str, payload: bytes | None) -> bytes:
        """A deposit asked on robot ``<id>``'s own key: the body must name that robot, or it
        is someone depositing in another robot's name."""
        d = Deposit.from_wire(_require(payload))
        if Keys.robot_of(key) != d.robot:
            raise ProtocolError(f"deposit for robot {d.robot} asked on {key}")
        # Decoded again, but every deposit goes through the one method that applies them.
        return self.handle_deposit(payload)

    def handle_field(self, payload: bytes | None) -> bytes:
        """The whole field, any payload. Pending batches are shown but not committed,
        so looking at the field mid-run does not change what the current tick reads."""
        check_any_query(payload)
        self.field_queries += 1
        return pack(self.field_map())

    def field_map(self) -> dict[str, Any]:
        f = self.field
        kinds, conc = f.snapshot(commit=False)
        return {"v": PROTOCOL_VERSION, "cell": f.cell_size, "width": f.width,
                "height": f.height, "rows": f.rows, "cols": f.cols,
                "sigma_max": f.sigma_max,
                "kinds": np.ascontiguousarray(kinds).tobytes(),
                "conc": np.ascontiguousarray(conc).tobytes(),
                "stats": self.stats()}

    def stats(self) -> dict[str, Any]:
        return {**self.field.stats(), "reads": self.reads, "deposits": self.deposits,
                "field_queries": self.field_queries, "errors": self.errors,
                "world_tick": self.world_tick, "refused_ahead": self.refusals[AHEAD],
                "refused_behind": self.refusals[BEHIND],
                "rejected": self.rejections.total,
                "rejections": dict(self.rejections.counts)}

    # ------------------------------------------------------------------ serving

    def answer(self, key: str, query: zenoh.Query) -> None:
        """Finish one query that reached the queryable on ``key``: a reply, or an error
        reply with the reason. Replies carry ``key`` itself, since the asker may have
        used a wildcard, which is no valid key for a reply; a deposit's reply carries the
        robot's own key, which it must have asked on."""
        with query:
            where, handler = self.handlers[key]
            try:
                body = query.payload
                payload = None if body is None else body.to_bytes()
                if key == self.keys.deposit_all:  # the reply goes on the robot's own key
                    key = str(query.key_expr)
                    reply = self.handle_robot_deposit(key, payload)
                elif key == self.keys.read_all_robots:
                    key = str(query.key_expr)
                    reply = self.handle_read(payload, robot=Keys.robot_of(key))
                else:
                    reply = handler(payload)
            except ValueError as exc:  # ProtocolError is a ValueError, so is bad geometry
                self.rejections.reject(where, exc)
                query.reply_err(error_payload(str(exc), getattr(exc, "code", None)))
                return
            except Exception as exc:  # a bug must not take the store down
                self.errors += 1
                log.exception("internal error answering %s", where)
                query.reply_err(error_payload(f"internal error: {exc.__class__.__name__}"))
                return
            query.reply(key, reply)  # at the query's priority (zenoh gives replies that)

    def serve(self, session: zenoh.Session, stop_event: threading.Event,
              ready_event: threading.Event | None = None, poll_s: float = 0.1) -> None:
        """Declare the token and queryables, answer queries until ``stop_event`` is set.

        Runs in the calling thread, which is the only one touching the field.
        """
        inbox: queue.SimpleQueue[tuple[str, zenoh.Query | bytes]] = queue.SimpleQueue()

        # The callbacks only enqueue: no work, no blocking, no Zenoh call inside them.
        def enqueue(key: str) -> Callable[[zenoh.Query], None]:
            return lambda q: inbox.put((key, q))
        queryables: list[zenoh.Queryable[None] | zenoh.Subscriber[None]] = [
            session.declare_queryable(key, enqueue(key)) for key in self.handlers]
        # The world's tick, through the same inbox, so it is taken in arrival order with
        # the queries. Declared before the token: a world that sees the store can pace it.
        queryables.append(session.declare_subscriber(
            self.keys.world_tick, lambda smp: inbox.put((TICK, smp.payload.to_bytes()))))
        token = session.liveliness().declare_token(self.keys.pheromone_alive)
        # Every accepted deposit (pheromone/deposits), for viewers and recorders; nothing is sent
        # when nobody listens.
        relay = session.declare_publisher(self.keys.pheromone_deposits)

        def relay_deposit(p: bytes) -> None:
            # zenoh's stub types matching_status as bool; it is a MatchingStatus (zenoh 1.x).
            if relay.matching_status.matching:  # type: ignore[attr-defined]
                relay.put(p)
        self.on_deposit = relay_deposit
        log.info("serving %s (%d x %d cells of %g d.u.)", self.keys.root,
                 self.field.cols, self.field.rows, self.field.cell_size)
        if ready_event is not None:
            ready_event.set()
        try:
            while not stop_event.is_set():
                try:
                    key, query = inbox.get(timeout=poll_s)
                except queue.Empty:
                    continue
                self._answer_logged(key, query)
        finally:
            token.undeclare()
            relay.undeclare()
            self.on_deposit = None
            for q in queryables:
                q.undeclare()
            # Finish what is still queued, so no asker waits for its timeout.
            while True:
                try:
                    key, query = inbox.get_nowait()
                except queue.Empty:
                    break
                self._answer_logged(key, query)
            if self.journal is not None:
                self.journal.close()
            log.info("stopped: %s", self.stats())

    def _answer_logged(self, key: str, query: zenoh.Query | bytes) -> None:
        if isinstance(query, bytes):  # TICK's: the world's tick, no query
            try:
                self.handle_world_tick(query)
            except ProtocolError as exc:
                self.rejections.reject("world/tick", exc)
            return
        try:
            self.answer(key, query)
        except Exception:  # e.g. the session closing under a reply
            self.errors += 1
            log.exception("could not answer a query")


def serve(session: zenoh.Session, field: PheromoneField, keys: Keys,
          stop_event: threading.Event, ready_event: threading.Event | None = None
          ) -> PheromoneStore:
    """Run a store on ``session`` until ``stop_event`` is set; returns it (for its stats)."""
    store = PheromoneStore(field, keys)
    store.serve(session, stop_event, ready_event)
    return store


def decode_field(payload: bytes | dict) -> dict[str, Any]:
    """Decode a ``pheromone/field`` reply; ``kinds`` and ``conc`` become (rows, cols) arrays.

    Raises ProtocolError when the map is not a consistent field.
    """
    d = decode_map(payload)
    try:
        rows, cols = int(d["rows"]), int(d["cols"])
        kinds = np.frombuffer(d["kinds"], dtype=np.uint8)
        conc = np.frombuffer(d["conc"], dtype=np.uint8)
        out = dict(d)
        out["kinds"] = kinds.reshape(rows, cols)
        out["conc"] = conc.reshape(rows, cols)
    except (KeyError, TypeError, ValueError) as exc:
        raise ProtocolError(f"not a pheromone field: {exc}") from exc
    return out
