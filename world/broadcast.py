"""What the world tells anyone who listens or asks: Status (on entering each state and every
``status_every`` ticks), Scene (poses and counters for viewers, only while someone listens,
and on a query), WorldInfo (``world/info``), and the answer to any of its queries.
"""

from __future__ import annotations

from collections.abc import Callable

from antnav.base.protocol import (
    PROTOCOL_MINOR,
    Missing,
    ProtocolError,
    Scene,
    ScenePose,
    State,
    Status,
    check_any_query,
    encode,
    error_payload,
    pack,
)
from antnav.base.transport import Rejections

from .sim import World, summarise_stats
from .wire import Link, Query


class Broadcast:
    def __init__(self, world: World, link: Link, *, ticks: int, pheromone: bool,
                 run_config: dict, run_id: str, realtime_hz: float | None,
                 scene_every: int, checkpoint_every: int = 0) -> None:
        self.world = world
        self.checkpoint_every = checkpoint_every
        self.link = link
        self.ticks = ticks
        self.pheromone = pheromone
        self.run_config = run_config
        self.run_id = run_id
        self.realtime_hz = realtime_hz
        # A scene every scene_every ticks in lockstep; in real time about every 1/30 s.
        self.scene_every = (max(1, int(realtime_hz // 30)) if realtime_hz
                            else max(1, scene_every))

    def status(self, state: State, ticks_per_s: float, missing: list[Missing] | None = None
               ) -> None:
        """``missing``: the robots a lockstep tick is waiting for, while it waits."""
        world = self.world
        totals = {k: v for k, v in world.totals().items() if isinstance(v, int)}
        self.link.publish_status(encode(Status(
            tick=world.tick, ticks=self.ticks, state=state, ticks_per_s=round(ticks_per_s, 1),
            robots=sorted(world.robots), totals=totals, missing=missing or [])))

    def scene_now(self, state: State, paused: bool) -> Scene:
        stats = summarise_stats(self.world.all_stats())
        return Scene(tick=self.world.tick, ticks=self.ticks, state=state, paused=paused,
                     robots=[ScenePose(**pose) for pose in self.world.snapshot()],
                     per_robot=stats["per_robot"], totals=stats["totals"])

    def scene(self, state: State, paused: bool, force: bool = False) -> None:
        # Built only for someone listening: without a viewer a run pays nothing for it.
        if force or self.link.scene_wanted():
            self.link.publish_scene(encode(self.scene_now(state, paused)))

    def info(self) -> dict:
        return {"v": 1, "minor": PROTOCOL_MINOR, **self.world.info(), "run": self.run_id,
                "seed": self.world.seed, "pheromone": self.pheromone,
                "run_config": self.run_config, "ticks": self.ticks,
                # A robot waits for a lockstep world for as long as it takes (1.6).
                **({"realtime_hz": self.realtime_hz} if self.realtime_hz else {}),
                # Lockstep with checkpoints: robots keep their brain of those ticks, so a
                # world resumed from one goes on with robots as they were then.
                **({"checkpoint_every": self.checkpoint_every}
                   if self.checkpoint_every and not self.realtime_hz else {})}


def answer(query: Query, where: str, make: Callable[[], dict], rejections: Rejections) -> None:
    """Answer ``query`` (which takes no payload, or a v1 map) with ``make()``; another
    version or garbage gets an error reply, and is counted under ``where``."""
    try:
        try:
            check_any_query(query.payload)
        except ProtocolError as exc:
            rejections.reject(where, exc)
            query.reply_err(error_payload(str(exc)))
            return
        query.reply(pack(make()))
    except Exception as exc:  # a peer gone mid-reply must not stop the world
        rejections.reject(where, exc)
    finally:
        try:
            query.finish()
        except Exception as exc:
            rejections.reject(where, exc)
