"""The world server's Zenoh shell: every key it declares, and callbacks that only queue.

Zenoh callbacks push what arrives, as a :mod:`world.wire` message, onto a queue that the
server's one thread takes from (docs/ZENOH.md: never block inside a callback); everything
the server sends goes out through the publishers and queriers declared here.
"""

from __future__ import annotations

import queue
from collections.abc import Iterable, Iterator

import zenoh

from antnav.base.protocol import Keys
from antnav.base.transport import LOCKSTEP_PRIORITY

from .wire import (
    ActArrived,
    Arrival,
    ControlArrived,
    InfoAsked,
    JoinAsked,
    LeaveArrived,
    RecorderToken,
    RobotToken,
    SceneAsked,
    StoreToken,
)


class ZenohQuery:
    """A zenoh query as :class:`world.wire.Query`."""

    __slots__ = ("_query",)

    def __init__(self, query: zenoh.Query) -> None:
        self._query = query

    @property
    def payload(self) -> bytes | None:
        asked = self._query.payload
        return None if asked is None else asked.to_bytes()

    def reply(self, payload: bytes) -> None:
        self._query.reply(self._query.key_expr, payload)

    def reply_err(self, payload: bytes) -> None:
        self._query.reply_err(payload)

    def finish(self) -> None:
        self._query.drop()  # the asker stops waiting for more replies


def _payloads(replies: Iterable[zenoh.Reply]) -> Iterator[bytes | None]:
    for reply in replies:
        yield None if reply.ok is None else reply.ok.payload.to_bytes()


class ZenohLink:
    """:class:`world.wire.Link` over an open zenoh session (the hub's, as a rule)."""

    def __init__(self, session: zenoh.Session, keys: Keys = Keys(),
                 wait_recorder: bool = False) -> None:
        self.session = session
        self.keys = keys
        self.wait_recorder = wait_recorder
        self._inbox: queue.SimpleQueue[Arrival] = queue.SimpleQueue()
        self._declared: list = []
        self._senses: dict[int, zenoh.Publisher] = {}
        # Declared by open(), which the world calls before it sends anything.
        self._status: zenoh.Publisher
        self._scene: zenoh.Publisher
        self._tick: zenoh.Publisher
        self._read_all: zenoh.Querier

    def open(self) -> None:
        s, k, put = self.session, self.keys, self._inbox.put
        present = zenoh.SampleKind.PUT
        new = tuple.__new__  # ActArrived(...) without the Python frame of a named tuple's
        self._declared += [
            s.declare_subscriber(k.act_all, lambda smp: put(new(ActArrived, (
                str(smp.key_expr), smp.payload.to_bytes())))),
            s.declare_subscriber(k.leave_all, lambda smp: put(LeaveArrived(
                str(smp.key_expr), smp.payload.to_bytes()))),
            s.declare_subscriber(k.world_control, lambda smp: put(ControlArrived(
                smp.payload.to_bytes()))),
            s.liveliness().declare_subscriber(
                k.robot_alive_all, history=True,
                handler=lambda smp: put(RobotToken(str(smp.key_expr), smp.kind == present))),
            s.liveliness().declare_subscriber(
                k.pheromone_alive, history=True,
                handler=lambda smp: put(StoreToken(smp.kind == present))),
            s.declare_queryable(k.world_info, lambda q: put(InfoAsked(ZenohQuery(q)))),
            s.declare_queryable(k.world_join, lambda q: put(JoinAsked(ZenohQuery(q)))),
            s.declare_queryable(k.world_scene, lambda q: put(SceneAsked(ZenohQuery(q)))),
            s.liveliness().declare_token(k.world_alive),
        ]
        if self.wait_recorder:
            self._declared.append(s.liveliness().declare_subscriber(
                k.recorder_alive, history=True,
                handler=lambda smp: put(RecorderToken(smp.kind == present))))
        self._status = s.declare_publisher(k.world_status)
        self._read_all = s.declare_querier(k.pheromone_read_all, timeout=2.0,
                                           consolidation=zenoh.ConsolidationMode.NONE,
                                           priority=LOCKSTEP_PRIORITY)
        # Express as the Senses are: sent at once, so it reaches the store before the reads
        # and deposits the Senses cause (a batched put came after them now and then).
        self._tick = s.declare_publisher(k.world_tick, priority=LOCKSTEP_PRIORITY,
                                         express=True,
                                         congestion_control=zenoh.CongestionControl.BLOCK)
        self._scene = s.declare_publisher(k.world_scene)

    def close(self) -> None:
        for entity in self._declared:
            try:
                entity.undeclare()
            except Exception:  # already gone with the session
                pass

    def receive(self, timeout: float) -> Arrival | None:
        try:
            return self._inbox.get(timeout=timeout)
        except queue.Empty:
            return None

    def send_sense(self, robot: int, payload: bytes) -> None:
        pub = self._senses.get(robot)
        if pub is None:
            # BLOCK: with the default DROP a sense that waits more than ~1 ms for the link
            # (a loaded machine, a router in between) is dropped, and the tick never ends.
            pub = self._senses[robot] = self.session.declare_publisher(
                self.keys.sense(robot), express=True, priority=LOCKSTEP_PRIORITY,
                congestion_control=zenoh.CongestionControl.BLOCK)
        pub.put(payload)

    def send_error(self, robot: int, payload: bytes) -> None:
        self.session.put(self.keys.error(robot), payload)

    def say_tick(self, payload: bytes) -> None:
        self._tick.put(payload)

    def publish_status(self, payload: bytes) -> None:
        self._status.put(payload)

    def publish_scene(self, payload: bytes) -> None:
        self._scene.put(payload)

    def scene_wanted(self) -> bool:
        # zenoh's stub types matching_status as bool; it is a MatchingStatus (zenoh 1.x).
        return self._scene.matching_status.matching  # type: ignore[attr-defined]

    def ask_readings(self, payload: bytes) -> Iterable[bytes | None]:
        return _payloads(self._read_all.get(payload=payload))  # asked now, read later

    def fetch_field(self) -> Iterable[bytes | None]:
        return _payloads(self.session.get(self.keys.pheromone_field, timeout=5.0))
