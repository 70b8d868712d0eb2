"""The bridge process: the world's side of the protocol for one robot, over a :class:`Driver`.

Per tick it reads the driver's sensors and the tracker's pose, detects the events the world
would (collision, capture of the current target), sends the robot's brain its ``Sense``, waits
for its ``Act`` (coasting if none comes in time) and hands it to the driver. To the brain it
looks exactly like a world: it answers ``world/info`` and ``world/join``, holds the world's
liveliness token and publishes ``world/status``.
"""

from __future__ import annotations

import logging
import math
import queue
import threading
import time
from dataclasses import asdict, dataclass

import zenoh

from antnav.base.protocol import (
    CAPTURE,
    COLLISION,
    Act,
    Event,
    Keys,
    ProtocolError,
    Sense,
    Status,
    WorldTick,
    check_any_query,
    encode,
    error_payload,
    pack,
)
from antnav.base.settings.world_config import WorldConfig
from antnav.base.transport import LOCKSTEP_PRIORITY, Rejections
from antnav.world.scenario import Scenario

from .driver import Driver

log = logging.getLogger(__name__)


@dataclass
class BridgeStats:
    ticks: int = 0
    acts: int = 0
    missed: int = 0
    collisions: int = 0
    captures: int = 0
    monotony: int = 0
    distance: float = 0.0


class BodyBridge:
    def __init__(self, session: zenoh.Session, driver: Driver, robot: int, scenario: Scenario,
                 *, ticks: int, seed: int, pheromone: bool, keys: Keys = Keys(),
                 config: WorldConfig = WorldConfig(), act_timeout_s: float = 1.0,
                 run_config: dict | None = None) -> None:
        self.session, self.driver, self.robot, self.keys = session, driver, robot, keys
        self.scenario, self.ticks, self.seed, self.pheromone = scenario, ticks, seed, pheromone
        self.config = config
        self.run_config = run_config or {}  # what the brain takes from world/info
        self.act_timeout_s = act_timeout_s
        self.stats = BridgeStats()
        self.rejections = Rejections(log)
        self.stop_requested = threading.Event()
        self._inbox: queue.SimpleQueue = queue.SimpleQueue()
        self._target = 0
        self._in_collision = False
        self._robot_alive = self._store_alive = False
        self._act: Act | None = None  # the Act of the tick being waited for
        # A reading at or above this is a gap under collision_gap (the world's rule).
        body = config.body
        self._collision_ir = body.ir_max * (1 - config.collision_gap / body.ir_range) ** \
            body.ir_exponent

    def info(self) -> dict:
        return {"v": 1, "scenario": self.scenario.to_dict(), "config": self.config.to_dict(),
                "body": self.config.body.announce(),
                "tick": self.stats.ticks, "robots": [self.robot], "seed": self.seed,
                "pheromone": self.pheromone, "ticks": self.ticks, "run_config": self.run_config}

    def run(self) -> BridgeStats:
        s, k, put = self.session, self.keys, self._inbox.put
        declared: list[zenoh.Subscriber[None] | zenoh.Queryable[None] | zenoh.LivelinessToken] = [
            s.declare_subscriber(k.act(self.robot),
                                 lambda smp: put(("act", smp.payload.to_bytes()))),
            s.liveliness().declare_subscriber(k.robot_alive(self.robot), history=True,
                                              handler=lambda smp: put(("alive", smp.kind))),
            s.liveliness().declare_subscriber(k.pheromone_alive, history=True,
                                              handler=lambda smp: put(("store", smp.kind))),
            s.declare_queryable(k.world_info, lambda q: put(("info", q))),
            s.declare_queryable(k.world_join, lambda q: put(("join", q))),
            s.liveliness().declare_token(k.world_alive),
        ]
        sense_pub = s.declare_publisher(k.sense(self.robot), express=True,  # BLOCK: as the world
                                        congestion_control=zenoh.CongestionControl.BLOCK)
        status_pub = s.declare_publisher(k.world_status)
        # The store answers reads and deposits only up to the tick the world
        # says it plays; express, as the Senses, so it reaches the store before their reads.
        self._tick_pub = s.declare_publisher(k.world_tick, express=True,
                                             priority=LOCKSTEP_PRIORITY,
                                             congestion_control=zenoh.CongestionControl.BLOCK)
        try:
            self._wait_until_ready()
            started = time.perf_counter()
            status_pub.put(encode(Status(tick=0, ticks=self.ticks, state="running",
                                         ticks_per_s=0.0, robots=[self.robot], totals={})))
            while self.stats.ticks < self.ticks and not self.stop_requested.is_set():
                if not self._robot_alive:  # the brain went away: hold the body still
                    log.warning("robot %d's brain is gone; waiting for it", self.robot)
                    self._wait_until_ready()
                    continue
                self._tick(sense_pub)
            elapsed = time.perf_counter() - started
            status_pub.put(encode(Status(
                tick=self.stats.ticks, ticks=self.ticks, state="finished",
                ticks_per_s=round(self.stats.ticks / elapsed, 1) if elapsed > 0 else 0.0,
                robots=[self.robot], totals={k_: v for k_, v in asdict(self.stats).items()
                                             if isinstance(v, int)})))
        finally:
            try:
                self.driver.close()  # first: the motors stop whatever else fails
            finally:
                for entity in declared:
                    entity.undeclare()
        return self.stats

    # -- the loop -----------------------------------------------------------

    def _wait_until_ready(self) -> None:
        while not self.stop_requested.is_set() and not (
                self._robot_alive and (self._store_alive or not self.pheromone)):
            self._handle(0.5)

    def _tick(self, sense_pub: zenoh.Publisher) -> None:
        tick = self.stats.ticks
        ir = self.driver.proximity()
        x, y, heading = self.driver.pose()
        target = self.scenario.targets[self._target]
        light = self.driver.light((target.x, target.y))
        events = []
        colliding = max(ir[:6]) >= self._collision_ir
        if colliding and not self._in_collision:
            events.append(Event(COLLISION, ir, light, target=-1, other=-1))
            self.stats.collisions += 1
        self._in_collision = colliding
        if self.config.capture_mode == "light":  # a light sensor detects it (the world's rule)
            reached = max(light) >= self.config.capture_light_threshold
        else:
            reached = math.hypot(x - target.x, y - target.y) < self.config.capture_radius
        if reached:
            events.append(Event(CAPTURE, ir, light, target=self._target, other=-1))
            self.stats.captures += 1
            self._target = (self._target + 1) % len(self.scenario.targets)
            target = self.scenario.targets[self._target]
            light = self.driver.light((target.x, target.y))
        if self.pheromone:
            self._tick_pub.put(encode(WorldTick(tick=tick)))
        sense_pub.put(encode(Sense(tick=tick, robot=self.robot, ir=ir, light=light, x=x, y=y,
                                   heading=heading, speed=self.driver.speed(),
                                   target=self._target, events=events)))
        act = self._wait_for_act(tick)
        if act is None:
            self.stats.missed += 1
            act = Act.coast(tick, self.robot)
        else:
            self.stats.acts += 1
        self.stats.monotony += act.events.count("monotony")
        # Clamp as the world does: the hardware only ever sees commands within its limits.
        body = self.config.body
        retrace = min(body.max_retrace, max(0, act.retrace))
        if retrace:
            self.driver.retrace(retrace)
        self.driver.command(min(body.max_turn, max(-body.max_turn, act.turn)),
                            min(1, max(-1, act.speed_step)))
        nx, ny, _ = self.driver.pose()
        self.stats.distance += math.hypot(nx - x, ny - y)
        self.stats.ticks += 1

    def _wait_for_act(self, tick: int) -> Act | None:
        deadline = time.monotonic() + self.act_timeout_s
        self._act = None
        while self._act is None and not self.stop_requested.is_set():
            remaining = deadline - time.monotonic()
            if remaining <= 0 or not self._robot_alive:
                break
            self._handle(remaining, tick)
        return self._act

    def _handle(self, timeout: float, tick: int = -1) -> None:
        try:
            kind, payload = self._inbox.get(timeout=timeout)
        except queue.Empty:
            return
        if kind == "act":
            try:
                act = Act.from_wire(payload)
            except ProtocolError as exc:
                self.rejections.reject("robot/act", exc)
                return
            if act.tick == tick and act.robot == self.robot:
                self._act = act
            else:
                self.rejections.reject("robot/act", f"act for tick {act.tick} during {tick}")
        elif kind == "alive":
            self._robot_alive = payload == zenoh.SampleKind.PUT
        elif kind == "store":
            self._store_alive = payload == zenoh.SampleKind.PUT
        elif kind in ("info", "join"):
            with payload as query:
                try:  # no payload or one of this version
                    asked = query.payload
                    check_any_query(None if asked is None else asked.to_bytes())
                except ProtocolError as exc:
                    self.rejections.reject(f"world/{kind}", exc)
                    query.reply_err(error_payload(str(exc)))
                    return
                reply = self.info() if kind == "info" else {"v": 1, "robot": self.robot}
                query.reply(query.key_expr, pack(reply))
