"""What reaches the world server and what it sends, without Zenoh.

Whatever arrives (a robot's Act, a control, a presence token, a query) is one of the
small typed messages below (named tuples: a zenoh callback builds one per message, so
they must cost next to nothing); the server's loop dispatches on their type. Everything the
server's parts send goes through a :class:`Link`: :class:`world.zenoh_link.ZenohLink` is
the Zenoh one (the process's thin shell), :class:`MemoryLink` keeps it all in memory, so
the parts and the loop can be driven in-process (tests) with no session.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import NamedTuple, Protocol


class ActArrived(NamedTuple):
    """A put on ``robot/<id>/act``: ``key`` is the key it came on."""
    key: str
    payload: bytes


class LeaveArrived(NamedTuple):
    """A put on ``robot/<id>/leave``: ``key`` is the key it came on."""
    key: str
    payload: bytes


class ControlArrived(NamedTuple):
    """A put on ``world/control``."""
    payload: bytes


class RobotToken(NamedTuple):
    """A robot's liveliness token (``alive/robot/<id>``, the key it came on) appeared or went."""
    key: str
    present: bool


class StoreToken(NamedTuple):
    """The pheromone store's token appeared or went."""
    present: bool


class RecorderToken(NamedTuple):
    """A recorder's token appeared or went (declared only for ``--wait-recorder``)."""
    present: bool


class Query(Protocol):
    """A query to answer once: ``reply`` or ``reply_err``, then ``finish``."""

    @property
    def payload(self) -> bytes | None: ...

    def reply(self, payload: bytes) -> None: ...

    def reply_err(self, payload: bytes) -> None: ...

    def finish(self) -> None: ...


class InfoAsked(NamedTuple):
    """A query on ``world/info``."""
    query: Query


class JoinAsked(NamedTuple):
    """A query on ``world/join``."""
    query: Query


class SceneAsked(NamedTuple):
    """A query on ``world/scene``."""
    query: Query


Arrival = (ActArrived | LeaveArrived | ControlArrived | RobotToken | StoreToken | RecorderToken
           | InfoAsked | JoinAsked | SceneAsked)


class Link(Protocol):
    """The world server's side of the medium. ``receive`` gives what arrived, in order;
    the rest sends. Nothing here blocks longer than the medium makes it, except
    ``receive`` (at most ``timeout``)."""

    def open(self) -> None: ...

    def close(self) -> None: ...

    def receive(self, timeout: float) -> Arrival | None: ...

    def send_sense(self, robot: int, payload: bytes) -> None: ...

    def send_error(self, robot: int, payload: bytes) -> None: ...

    def say_tick(self, payload: bytes) -> None: ...

    def publish_status(self, payload: bytes) -> None: ...

    def publish_scene(self, payload: bytes) -> None: ...

    def scene_wanted(self) -> bool: ...

    def ask_readings(self, payload: bytes) -> Iterable[bytes | None]:
        """Ask ``pheromone/read_all`` now; the replies come when iterated (None: an error
        reply), so the world can do other work while the store answers."""
        ...

    def fetch_field(self) -> Iterable[bytes | None]:
        """Ask ``pheromone/field``; its replies as above."""
        ...


@dataclass
class MemoryQuery:
    """A query held in memory: what it was answered is kept."""
    payload: bytes | None = None
    replies: list[bytes] = field(default_factory=list)
    errors: list[bytes] = field(default_factory=list)
    finished: bool = False

    def reply(self, payload: bytes) -> None:
        self.replies.append(payload)

    def reply_err(self, payload: bytes) -> None:
        self.errors.append(payload)

    def finish(self) -> None:
        self.finished = True


class MemoryLink:
    """A :class:`Link` in memory. Peers :meth:`arrive`; what the world sends is appended to
    the lists below. ``store`` answers a batched read (its payload -> reply payloads) and
    ``field`` the final field's query; None: no store answers."""

    def __init__(self, store: Callable[[bytes], list[bytes | None]] | None = None,
                 field: Callable[[], list[bytes | None]] | None = None) -> None:
        self.store = store
        self.field = field
        self.arrivals: deque[Arrival] = deque()
        self.senses: list[tuple[int, bytes]] = []
        self.errors: list[tuple[int, bytes]] = []
        self.ticks: list[bytes] = []
        self.statuses: list[bytes] = []
        self.scenes: list[bytes] = []
        self.reads: list[bytes] = []
        self.scene_listeners = False
        self.opened = False
        self.closed = False

    def arrive(self, *arrivals: Arrival) -> None:
        self.arrivals.extend(arrivals)

    def open(self) -> None:
        self.opened = True

    def close(self) -> None:
        self.closed = True

    def receive(self, timeout: float) -> Arrival | None:
        # Never waits: a test moves time on itself.
        return self.arrivals.popleft() if self.arrivals else None

    def send_sense(self, robot: int, payload: bytes) -> None:
        self.senses.append((robot, payload))

    def send_error(self, robot: int, payload: bytes) -> None:
        self.errors.append((robot, payload))

    def say_tick(self, payload: bytes) -> None:
        self.ticks.append(payload)

    def publish_status(self, payload: bytes) -> None:
        self.statuses.append(payload)

    def publish_scene(self, payload: bytes) -> None:
        self.scenes.append(payload)

    def scene_wanted(self) -> bool:
        return self.scene_listeners

    def ask_readings(self, payload: bytes) -> Iterable[bytes | None]:
        self.reads.append(payload)
        return list(self.store(payload)) if self.store is not None else []

    def fetch_field(self) -> Iterable[bytes | None]:
        return list(self.field()) if self.field is not None else []
