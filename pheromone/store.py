"""The pheromone store: a thin Zenoh shell around :class:`~pheromone.field.PheromoneField`.

Queryables on ``Keys.pheromone_read``, ``deposit_all`` (each robot's own deposit key),
``pheromone_deposit`` (the shared deposit key of the first release) and ``pheromone_field``,
and a liveliness token (``Keys.pheromone_alive``). Zenoh callbacks do no work: they
only push the query into a queue (ZENOH-NOTES: never block or call Zenoh inside a
callback), and one loop thread answers every query. Single-threaded access to the
field is what keeps it deterministic, and it needs no lock.

A malformed payload is answered with ``reply_err`` carrying ``{"v": 1, "error":
reason}`` (msgpack), counted in :class:`antnav.transport.Rejections`, and never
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

from antnav.protocol import (
    PROTOCOL_VERSION,
    Deposit,
    DepositAck,
    Keys,
    PheromoneBatchQuery,
    PheromoneBatchReading,
    PheromoneQuery,
    PheromoneReading,
    ProtocolError,
    decode_map,
    encode,
    pack,
)
from antnav.transport import Rejections

from .field import KIND_NAMES, PheromoneField
from .journal import FieldJournal

log = logging.getLogger(__name__)

Handler = Callable[[bytes | None], bytes]

# Batched reads of up to this many robots go point by point in plain Python
# (PheromoneField.read_list), beyond it through numpy (read_many): measured equal at ~15
# points in a hot loop (5 points: 2.8 against 7.7 µs), and the store answers with cold
# caches, where numpy costs more.
SMALL_BATCH = 16


def error_payload(reason: str) -> bytes:
    """The payload of an error reply: a versioned map with the reason."""
    return pack({"v": PROTOCOL_VERSION, "error": reason})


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
                 journal: FieldJournal | None = None) -> None:
        self.field = field
        self.keys = keys
        self.journal = journal  # when set, every change is on disk before its reply
        self.rejections = rejections or Rejections(log)
        self.reads = 0
        self.deposits = 0
        self.field_queries = 0
        self.errors = 0  # internal errors (bugs), distinct from rejected input
        # Called with the payload of each deposit accepted (serve: pheromone/deposits).
        self.on_deposit: Callable[[bytes], None] | None = None
        self.handlers: dict[str, tuple[str, Handler]] = {
            keys.pheromone_read: ("read", self.handle_read),
            keys.pheromone_read_all: ("read_all", self.handle_read_all),
            keys.deposit_all: ("deposit", self.handle_deposit),
            keys.pheromone_deposit: ("deposit", self.handle_deposit),
            keys.pheromone_field: ("field", self.handle_field),
        }

    # ------------------------------------------------------------------ handlers

    def handle_read(self, payload: bytes | None) -> bytes:
        q = PheromoneQuery.from_wire(_require(payload))
        horizon = self.field.horizon
        kind, conc = self.field.read(q.x, q.y, q.tick)
        if self.journal is not None and self.field.horizon != horizon:
            self.journal.record_commit(q.tick)
        self.reads += 1
        return encode(PheromoneReading(tick=q.tick, kind=kind, concentration=conc))

    def handle_read_all(self, payload: bytes | None) -> bytes:
        """Every robot's reading of one tick (1.2): the same cells and commits as one
        ``handle_read`` per robot, in one message."""
        q = PheromoneBatchQuery.from_wire(_require(payload))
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

    def handle_deposit(self, payload: bytes | None) -> bytes:
        d = Deposit.from_wire(_require(payload))
        code, idx = self.field.resolve(d.kind, d.seq, d.points)
        cells, duplicate = self.field.deposit_cells(d.tick, d.robot, d.seq, code, idx)
        if self.journal is not None and not duplicate:
            self.journal.record_deposit(d.tick, d.robot, d.seq, code, idx)
        self.deposits += 1
        if self.on_deposit is not None and not duplicate:
            self.on_deposit(payload)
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
                payload = query.payload
                payload = None if payload is None else payload.to_bytes()
                if key == self.keys.deposit_all:  # the reply goes on the robot's own key
                    key = str(query.key_expr)
                    reply = self.handle_robot_deposit(key, payload)
                else:
                    reply = handler(payload)
            except ValueError as exc:  # ProtocolError is a ValueError, so is bad geometry
                self.rejections.reject(where, exc)
                query.reply_err(error_payload(str(exc)))
                return
            except Exception as exc:  # a bug must not take the store down
                self.errors += 1
                log.exception("internal error answering %s", where)
                query.reply_err(error_payload(f"internal error: {exc.__class__.__name__}"))
                return
            query.reply(key, reply)

    def serve(self, session: zenoh.Session, stop_event: threading.Event,
              ready_event: threading.Event | None = None, poll_s: float = 0.1) -> None:
        """Declare the token and queryables, answer queries until ``stop_event`` is set.

        Runs in the calling thread, which is the only one touching the field.
        """
        inbox: queue.SimpleQueue[tuple[str, zenoh.Query]] = queue.SimpleQueue()
        # The callbacks only enqueue: no work, no blocking, no Zenoh call inside them.
        queryables = [session.declare_queryable(key, lambda q, k=key: inbox.put((k, q)))
                      for key in self.handlers]
        token = session.liveliness().declare_token(self.keys.pheromone_alive)
        # Protocol 1.1: every accepted deposit, for viewers and recorders; nothing is sent
        # when nobody listens.
        relay = session.declare_publisher(self.keys.pheromone_deposits)
        self.on_deposit = lambda p: relay.put(p) if relay.matching_status.matching else None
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

    def _answer_logged(self, key: str, query: zenoh.Query) -> None:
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
