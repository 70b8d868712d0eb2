"""What the page shows, built from protocol messages: pure, no Zenoh, no web server.

A live session and a replayed recording feed the same :class:`ViewModel` with
:meth:`ViewModel.ingest` (key + decoded map); the web server asks it for
frames. Malformed messages are counted and logged (rate-limited), never raised.
"""

from __future__ import annotations

import base64
import logging
import time
from collections import Counter, deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from antnav.base.protocol import Deposit, Keys, ProtocolError, Scene, Status, decode_map
from antnav.base.transport import Rejections

from .config import ViewerConfig

log = logging.getLogger(__name__)

FIELD_BYTES = ("kinds", "conc")


@dataclass
class Series:
    """Totals over ticks for the plot, thinned by half whenever it is full."""

    limit: int
    ticks: list[int] = field(default_factory=list)
    captures: list[int] = field(default_factory=list)
    collisions: list[int] = field(default_factory=list)
    monotony: list[int] = field(default_factory=list)
    stride: int = 1  # keep one scene in this many
    seen: int = 0

    def add(self, tick: int, totals: dict) -> None:
        if self.ticks and tick < self.ticks[-1]:  # a new run on the same endpoint
            self.clear()
        if self.ticks and tick == self.ticks[-1]:
            self._set(-1, tick, totals)
            return
        self.seen += 1
        if (self.seen - 1) % self.stride:
            return
        self.ticks.append(tick)
        for name in ("captures", "collisions", "monotony"):
            getattr(self, name).append(int(totals.get(name, 0)))
        if len(self.ticks) >= self.limit:
            for name in ("ticks", "captures", "collisions", "monotony"):
                setattr(self, name, getattr(self, name)[::2])
            self.stride *= 2

    def _set(self, i: int, tick: int, totals: dict) -> None:
        for name in ("captures", "collisions", "monotony"):
            getattr(self, name)[i] = int(totals.get(name, 0))

    def clear(self) -> None:
        self.ticks, self.captures, self.collisions, self.monotony = [], [], [], []
        self.stride, self.seen = 1, 0

    def to_json(self) -> dict:
        return {"tick": self.ticks, "captures": self.captures,
                "collisions": self.collisions, "monotony": self.monotony}


class ViewModel:
    """The state of one run as seen from outside. Not thread-safe: callers hold a lock."""

    def __init__(self, keys: Keys = Keys(), config: ViewerConfig = ViewerConfig(),
                 mode: str = "live", source: str = "") -> None:
        self.keys = keys
        self.config = config
        self.mode = mode  # "live" | "replay"
        self.source = source  # endpoint or file
        self.rejections = Rejections(log)
        self.connected = False
        self.world_alive = False
        self.store_alive = False
        self.info: dict | None = None
        self.info_version = 0
        self.scene: Scene | None = None
        self.status: Status | None = None
        self.field: dict | None = None
        self.field_version = 0
        self.series = Series(config.series_points)
        self.log: deque[dict] = deque(maxlen=config.log_lines)
        self.alive_robots: set[int] = set()
        self.deposits: Counter[tuple[int, str]] = Counter()
        self.last_deposits: deque[dict] = deque(maxlen=8)
        self.replay: dict | None = None  # set by the replay source
        self.messages = 0
        self._sense = keys.root + "/robot/"

    def reset(self) -> None:
        """Back to having seen nothing (a replay that restarts). The versions go on rising,
        so pages take the info and field again."""
        info_version, field_version = self.info_version, self.field_version
        ViewModel.__init__(self, self.keys, self.config, self.mode, self.source)
        self.info_version, self.field_version = info_version + 1, field_version + 1

    # -- input ----------------------------------------------------------------

    def ingest(self, key: str, message: dict) -> None:
        """One published message (``message`` is the decoded map of ``key``)."""
        self.messages += 1
        k = self.keys
        try:
            if key == k.world_scene:
                self.on_scene(Scene.from_wire(message))
            elif key == k.world_status:
                self.on_status(Status.from_wire(message))
            elif key == k.pheromone_deposits:
                self.on_deposit(Deposit.from_wire(message))
            elif key == k.world_info:
                self.on_info(decode_map(message))
            elif key == k.pheromone_field:
                self.on_field(decode_map(message))
        except ProtocolError as exc:
            self.rejections.reject(key, exc)

    def on_liveliness(self, key: str, present: bool) -> None:
        k = self.keys
        if key == k.world_alive:
            if present != self.world_alive:
                self._note("world " + ("reachable" if present else "gone"))
            self.world_alive = present
        elif key == k.pheromone_alive:
            self.store_alive = present
        elif key.startswith(k.root + "/alive/robot/"):
            try:
                rid = Keys.robot_of(key)
            except ProtocolError as exc:
                self.rejections.reject("alive", exc)
                return
            if present and rid not in self.alive_robots:
                self._note(f"robot {rid} attached")
                self.alive_robots.add(rid)
            elif not present and rid in self.alive_robots:
                self._note(f"robot {rid} left")
                self.alive_robots.discard(rid)

    def on_connected(self, connected: bool) -> None:
        if connected != self.connected:
            self._note("connected to " + self.source if connected
                       else "cannot reach " + self.source)
        self.connected = connected
        if not connected:
            self.world_alive = self.store_alive = False
            self.alive_robots.clear()

    def on_info(self, info: dict) -> None:
        self.info = info
        self.info_version += 1

    def on_scene(self, scene: Scene) -> None:
        if self.scene is not None and scene.tick < self.scene.tick:
            self.deposits.clear()  # another run on the same endpoint
        if self.scene is not None and scene.paused != self.scene.paused:
            self._note(("paused" if scene.paused else "resumed") + f" at tick {scene.tick}")
        self.scene = scene
        self.series.add(scene.tick, scene.totals)

    def on_status(self, status: Status) -> None:
        self.status = status
        if status.state == "finished":
            self._note(f"run finished at tick {status.tick}")

    def on_deposit(self, deposit: Deposit) -> None:
        self.deposits[(deposit.robot, deposit.kind)] += 1
        self.last_deposits.append({"tick": deposit.tick, "robot": deposit.robot,
                                   "kind": deposit.kind, "points": len(deposit.points)})

    def on_field(self, fld: dict) -> None:
        try:
            rows, cols = int(fld["rows"]), int(fld["cols"])
            kinds, conc = (bytes(fld[name]) for name in FIELD_BYTES)
            if len(kinds) != rows * cols or len(conc) != rows * cols:
                raise ValueError(f"{len(kinds)} kinds and {len(conc)} conc for {rows} x {cols}")
            cell, sigma = float(fld["cell"]), int(fld["sigma_max"])
        except (KeyError, TypeError, ValueError) as exc:
            self.rejections.reject("pheromone/field", exc)
            return
        if self.field is not None and (self.field["kinds"], self.field["conc"]) == (kinds, conc):
            return  # unchanged: the page need not redraw it
        k = np.frombuffer(kinds, dtype=np.uint8)
        self.field = {"rows": rows, "cols": cols, "cell": cell, "sigma_max": sigma,
                      "kinds": kinds, "conc": conc,
                      "attractive": int((k == 1).sum()), "repulsive": int((k == 2).sum())}
        self.field_version += 1

    def _note(self, text: str) -> None:
        tick = self.scene.tick if self.scene is not None else None
        self.log.append({"time": time.strftime("%H:%M:%S"), "tick": tick, "text": text})

    # -- output ---------------------------------------------------------------

    @property
    def state(self) -> str:
        """``unreachable``, ``waiting``, ``running``, ``paused`` or ``finished``."""
        finished = (self.status is not None and self.status.state == "finished") or (
            self.scene is not None and self.scene.state == "finished")
        if self.mode == "live" and not (self.connected and self.world_alive):
            return "finished" if finished and self.scene is not None else "unreachable"
        if finished:
            return "finished"
        if self.scene is not None and self.scene.paused:
            return "paused"
        if self.scene is not None and self.scene.state == "running":
            return "running"
        return self.status.state if self.status is not None else "waiting"

    def frame(self, info_version: int = -1, field_version: int = -1) -> dict:
        """What a page needs now; ``info`` and ``field`` only when newer than it has."""
        scene, status = self.scene, self.status
        per_robot = []
        if scene is not None:
            present = {p.robot for p in scene.robots}
            for row in scene.per_robot:
                rid: Any = row.get("robot")  # a summary row's, as the wire brought it
                per_robot.append({**row, "present": rid in present,
                                  "attractive_deposits": self.deposits[(rid, "attractive")],
                                  "repulsive_deposits": self.deposits[(rid, "repulsive")]})
        out: dict[str, Any] = {
            "type": "frame", "mode": self.mode, "source": self.source, "state": self.state,
            "reachable": self.connected and self.world_alive,
            "tick": scene.tick if scene else (status.tick if status else 0),
            "ticks": scene.ticks if scene else (status.ticks if status else 0),
            "ticks_per_s": status.ticks_per_s if status else 0.0,
            "robots": [p.to_wire() for p in scene.robots] if scene else [],
            "per_robot": per_robot,
            "totals": scene.totals if scene else (status.totals if status else {}),
            "series": self.series.to_json(), "log": list(self.log),
            "deposits": list(self.last_deposits), "replay": self.replay,
            "info_version": self.info_version, "field_version": self.field_version,
        }
        if self.info is not None and self.info_version != info_version:
            out["info"] = {k: self.info.get(k) for k in
                           ("scenario", "body", "config", "seed", "pheromone", "ticks", "minor")}
        if self.field is not None and self.field_version != field_version:
            out["field"] = {**{k: v for k, v in self.field.items() if k not in FIELD_BYTES},
                            **{k: base64.b64encode(self.field[k]).decode()
                               for k in FIELD_BYTES}}
        return out
