"""Peers that misbehave, for tools/chaos.py and tests/test_peers.py: each connects to a running
world as one more Zenoh client and does one bad thing.

- :class:`Flooder`: garbage of every size up to ``max_size`` on every key of the run, as fast
  as the hub takes it, plus garbage queries to ``<root>/**``.
- :class:`BadActor`: robot ``robot`` that answers its Senses with valid Acts, but with a
  malformed one on chosen ticks; after the world's refusal it corrects itself, or stays silent.
- :class:`TickReader`: asks the store for readings and deposits the world has not reached, for
  a tick already read, and in another robot's name; records what each got.
- :func:`freeze`: SIGSTOP a process for a while, then SIGCONT.

Each is a thread (or a call) that a caller starts while a ``launch.py`` run goes on.
"""

from __future__ import annotations

import os
import random
import signal
import threading
import time

import msgpack
import zenoh

from antnav.base.protocol import (
    Act,
    ActRefused,
    Deposit,
    Keys,
    PheromoneQuery,
    ProtocolError,
    Sense,
    Status,
    decode_error,
    decode_map,
    encode,
    pack,
)
from antnav.base.transport import open_session


def every_key(keys: Keys, robots: range) -> list[str]:
    """Every key a run uses that one can put on, for ``robots`` ids."""
    per_robot = [f(r) for r in robots for f in (keys.sense, keys.act, keys.deposit, keys.read,
                                                keys.error)]
    return per_robot + [keys.world_status, keys.world_control, keys.world_scene,
                        keys.world_tick, keys.world_info, keys.world_join, keys.pheromone_read,
                        keys.pheromone_read_all, keys.pheromone_deposit, keys.pheromone_field,
                        keys.pheromone_deposits, f"{keys.root}/robot/x/act"]


class Flooder(threading.Thread):
    """Garbage on every key for ``seconds``: random bytes of 1 byte to ``max_size``, put with
    congestion control BLOCK, so ``sent_bytes`` counts what the hub actually took in, at most
    ``rate_mb_s`` (None: as fast as it goes). Every ``query_every`` puts, a garbage query to
    ``<root>/**`` (not waited for)."""

    def __init__(self, endpoint: str, keys: Keys, robots: range, seconds: float,
                 max_size: int = 200_000, query_every: int = 20, seed: int = 0,
                 rate_mb_s: float | None = None) -> None:
        super().__init__(name="flooder", daemon=True)
        self.endpoint, self.keys, self.robots = endpoint, keys, robots
        self.seconds, self.max_size, self.query_every = seconds, max_size, query_every
        self.limit = rate_mb_s
        self.rng = random.Random(seed)
        self.sent_bytes = self.puts = self.queries = 0
        self.elapsed = 0.0
        self.started = threading.Event()

    @property
    def rate_mb_s(self) -> float:
        return self.sent_bytes / 1e6 / self.elapsed if self.elapsed else 0.0

    def run(self) -> None:
        sizes = [1, 10, 100, 1000, 10_000, 100_000, self.max_size]
        pool = [os.urandom(self.rng.choice(sizes[:-1]) if i % 2 else
                           self.rng.randint(sizes[-2], self.max_size)) for i in range(64)]
        with open_session("client", connect=[self.endpoint]) as s:
            pubs = [s.declare_publisher(k, congestion_control=zenoh.CongestionControl.BLOCK)
                    for k in every_key(self.keys, self.robots)]
            everything = f"{self.keys.root}/**"
            self.started.set()
            start = time.monotonic()
            end = start + self.seconds
            i = 0
            while time.monotonic() < end:
                payload = pool[i % len(pool)]
                pubs[i % len(pubs)].put(payload)
                self.sent_bytes += len(payload)
                self.puts += 1
                i += 1
                if self.limit:  # ahead of the rate: wait until it is due
                    delay = start + self.sent_bytes / (self.limit * 1e6) - time.monotonic()
                    if delay > 0:
                        time.sleep(delay)
                if i % self.query_every == 0:
                    s.get(everything, handler=lambda _reply: None, payload=pool[i % 7],
                          timeout=0.5)
                    self.queries += 1
            self.elapsed = time.monotonic() - start
            for pub in pubs:
                pub.undeclare()


def freeze(pid: int, seconds: float) -> None:
    """SIGSTOP ``pid`` for ``seconds``, then SIGCONT (also when interrupted)."""
    os.kill(pid, signal.SIGSTOP)
    try:
        time.sleep(seconds)
    finally:
        os.kill(pid, signal.SIGCONT)


class BadActor(threading.Thread):
    """Robot ``robot``: a plain Act (turn 0, speed up) for every Sense, but for its
    ``fix_at``-th and ``silent_at``-th Senses first an Act with a float where an integer
    belongs. After the world's refusal it sends the correct Act for the first; for the second
    it stays silent (a broken robot: only a tick deadline ends that wait)."""

    def __init__(self, endpoint: str, keys: Keys, robot: int, fix_at: int = 50,
                 silent_at: int | None = 100) -> None:
        super().__init__(name=f"bad-actor-{robot}", daemon=True)
        self.endpoint, self.keys, self.robot = endpoint, keys, robot
        self.fix_at, self.silent_at = fix_at, silent_at
        self.refusals: list[ActRefused] = []
        self.senses = 0
        self.stop = threading.Event()

    def run(self) -> None:
        k, rid = self.keys, self.robot
        with open_session("client", connect=[self.endpoint]) as s:
            senses = s.declare_subscriber(k.sense(rid), zenoh.handlers.FifoChannel(1000))
            errors = s.declare_subscriber(k.error(rid), zenoh.handlers.FifoChannel(1000))
            status = s.declare_subscriber(k.world_status, zenoh.handlers.FifoChannel(1000))
            act = s.declare_publisher(k.act(rid), express=True,
                                      congestion_control=zenoh.CongestionControl.BLOCK)
            token = s.liveliness().declare_token(k.robot_alive(rid))
            try:
                while not self.stop.is_set() and not self._finished(status):
                    sample = senses.try_recv()
                    if sample is None:
                        time.sleep(0.001)
                        continue
                    sense = Sense.from_wire(sample.payload.to_bytes())
                    good = encode(Act(tick=sense.tick, robot=rid, turn=0.0, speed_step=1,
                                      retrace=0, events=[]))
                    self.senses += 1
                    if self.senses in (self.fix_at, self.silent_at):
                        bad = msgpack.unpackb(good)
                        bad["speed_step"] = 1.0
                        act.put(pack(bad))
                        refusal = self._wait_refusal(errors, 5.0)
                        if refusal is not None:
                            self.refusals.append(refusal)
                        if self.senses == self.silent_at:
                            continue  # silent for this tick
                    act.put(good)
            finally:
                token.undeclare()

    @staticmethod
    def _finished(status) -> bool:
        while (sample := status.try_recv()) is not None:
            try:
                if Status.from_wire(sample.payload.to_bytes()).state == "finished":
                    return True
            except ProtocolError:
                pass
        return False

    @staticmethod
    def _wait_refusal(errors, timeout: float) -> ActRefused | None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            sample = errors.try_recv()
            if sample is not None:
                return ActRefused.from_wire(sample.payload.to_bytes())
            time.sleep(0.005)
        return None


class TickReader:
    """Asks the store what a robot may not: reads and a deposit for ticks the world has not
    reached, a read for a tick already read, a read in another robot's name. ``answers``
    maps each request's name to ("ok", reply map) or ("error", reason, code)."""

    def __init__(self, session: zenoh.Session, keys: Keys, robot: int = 9) -> None:
        self.s, self.keys, self.robot = session, keys, robot
        self.answers: dict[str, tuple] = {}

    def _ask(self, name: str, key: str, payload: bytes) -> None:
        for reply in self.s.get(key, payload=payload, timeout=5.0):
            if reply.ok is not None:
                self.answers[name] = ("ok", decode_map(reply.ok.payload.to_bytes()))
            else:
                assert reply.err is not None  # a reply not ok is an error
                self.answers[name] = ("error", *decode_error(reply.err.payload.to_bytes()))
            return
        self.answers[name] = ("no reply",)

    def read(self, name: str, tick: int, robot: int | None = None, key: str | None = None
             ) -> None:
        body = PheromoneQuery(tick=tick, robot=self.robot if robot is None else robot,
                              x=100.0, y=100.0)
        self._ask(name, key or self.keys.read(self.robot), encode(body))

    def deposit(self, name: str, tick: int) -> None:
        body = Deposit(tick=tick, robot=self.robot, seq=10**9, kind="repulsive",
                       points=[(100.0, 100.0)])
        self._ask(name, self.keys.deposit(self.robot), encode(body))

    def out_of_order(self, now: int) -> None:
        """Requests out of turn, around tick ``now`` (one the world has passed)."""
        self.read("ahead", now + 1000)
        self.read("far ahead", 10**12)
        self.read("far ahead, shared key", 10**12, key=self.keys.pheromone_read)
        self.read("behind", 0)
        self.read("another robot's name", now, robot=self.robot + 1)
        self.deposit("deposit ahead", 10**12)
