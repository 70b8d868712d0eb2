"""MCAP recordings of a run: every message as JSON on a channel named after its key.

Each antnav key becomes one channel (topic = the Zenoh key, encoding ``json``,
schema ``antnav.<Message>`` in JSON Schema, see :mod:`antnav.viewer.schemas`);
liveliness changes go on the channel of the token's key. Beside them, two
Foxglove well-known channels drawn from the same messages: ``/foxglove/scene``
(``foxglove.SceneUpdate``: arena, obstacles, targets, robots) and
``/foxglove/pheromone`` (``foxglove.Grid``: the field, + attractive − repulsive).
"""

from __future__ import annotations

import base64
import json
import math
import time
from collections import Counter
from pathlib import Path
from typing import Any

from mcap.writer import CompressionType, Writer

from antnav.base.protocol import PROTOCOL_MINOR, PROTOCOL_VERSION, Keys

from .schemas import FOXGLOVE_GRID_TOPIC, FOXGLOVE_SCENE_TOPIC, SCHEMAS, schema_for

MM = 1e-3  # d.u. are millimetres; Foxglove draws metres


def to_json(obj: Any) -> Any:
    """A decoded msgpack value as plain JSON data: bytes become base64 strings."""
    if isinstance(obj, (bytes, bytearray, memoryview)):
        return base64.b64encode(bytes(obj)).decode()
    if isinstance(obj, dict):
        return {str(k): to_json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_json(v) for v in obj]
    return obj


class Recorder:
    """Writes one MCAP file; ``close()`` writes its index (a killed recorder leaves a file
    that ``mcap recover`` can still read up to the last chunk)."""

    def __init__(self, path: Path, keys: Keys = Keys()) -> None:
        self.path = Path(path)
        self.keys = keys
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "wb")
        self._writer = Writer(self._file, compression=CompressionType.ZSTD)
        self._writer.start(profile="", library="antnav viewer")
        self._writer.add_metadata("antnav", {
            "protocol": f"{PROTOCOL_VERSION}.{PROTOCOL_MINOR}", "root": keys.root})
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self.counts: Counter[str] = Counter()
        self._info: dict | None = None
        self._robots_drawn: set[int] = set()
        self.closed = False

    def _channel(self, topic: str, schema: str) -> int:
        cid = self._channels.get(topic)
        if cid is None:
            sid = self._schemas.get(schema)
            if sid is None:
                sid = self._writer.register_schema(
                    name=schema, encoding="jsonschema",
                    data=json.dumps(SCHEMAS[schema]).encode())
                self._schemas[schema] = sid
            cid = self._writer.register_channel(topic=topic, message_encoding="json",
                                                schema_id=sid)
            self._channels[topic] = cid
        return cid

    def write(self, topic: str, schema: str, message: Any, at_ns: int | None = None) -> None:
        """One message; raises ValueError if it is not JSON (say, a non-finite number)."""
        data = json.dumps(to_json(message), allow_nan=False, separators=(",", ":")).encode()
        at = time.time_ns() if at_ns is None else at_ns
        self._writer.add_message(channel_id=self._channel(topic, schema), log_time=at,
                                 publish_time=at, data=data, sequence=self.counts[topic])
        self.counts[topic] += 1

    def record(self, key: str, message: dict, at_ns: int | None = None) -> None:
        """A decoded antnav message on ``key``, plus what Foxglove draws of it."""
        at = time.time_ns() if at_ns is None else at_ns
        self.write(key, schema_for(self.keys, key), message, at)
        if key == self.keys.world_info:
            self._info = message
        elif key == self.keys.world_scene and self._info is not None:
            self.write(FOXGLOVE_SCENE_TOPIC, "foxglove.SceneUpdate",
                       self._scene_update(self._info, message, at), at)
        elif key == self.keys.pheromone_field:
            self.write(FOXGLOVE_GRID_TOPIC, "foxglove.Grid", _grid(message, at), at)

    def liveliness(self, key: str, present: bool, at_ns: int | None = None) -> None:
        self.write(key, "antnav.Liveliness", {"key": key, "present": present}, at_ns)

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            self._writer.finish()
            self._file.close()

    # -- Foxglove ---------------------------------------------------------------

    def _scene_update(self, info: dict, scene: dict, at: int) -> dict:
        stamp = _stamp(at)
        scenario = info.get("scenario", {})
        radius = float(info.get("config", {}).get("body", {}).get("radius", 35.0))
        w, h = float(scenario.get("width", 0)), float(scenario.get("height", 0))
        cubes = [_cube(w / 2, h / 2, -1, w, h, 1, (0.93, 0.93, 0.9, 1))]
        for o in scenario.get("obstacles", []):
            cubes.append(_cube((o["x0"] + o["x1"]) / 2, (o["y0"] + o["y1"]) / 2, 25,
                               o["x1"] - o["x0"], o["y1"] - o["y0"], 50, (0.35, 0.35, 0.4, 1)))
        targets = scenario.get("targets", [])
        arena = _entity("arena", stamp, cubes=cubes,
                        cylinders=[_cylinder(t["x"], t["y"], 5, 60, 10, (1, 0.75, 0, 0.9))
                                   for t in targets],
                        texts=[_text(t["x"], t["y"], 40, f"T{i + 1}")
                               for i, t in enumerate(targets)])
        entities, present = [arena], set()
        for r in scene.get("robots", []):
            rid, x, y, heading = r["robot"], r["x"], r["y"], r["heading"]
            present.add(rid)
            tgt = targets[r["target"]] if 0 <= r["target"] < len(targets) else None
            entities.append(_entity(
                f"robot/{rid}", stamp,
                cylinders=[_cylinder(x, y, 15, 2 * radius, 30, (0.2, 0.5, 0.2, 1))],
                arrows=[{"pose": _pose(x, y, 32, heading), "shaft_length": 1.2 * radius * MM,
                         "shaft_diameter": 0.008, "head_length": 0.02, "head_diameter": 0.02,
                         "color": _rgba((0.05, 0.05, 0.05, 1))}],
                texts=[_text(x, y, 70, f"{rid} → T{r['target'] + 1}")],
                lines=[] if tgt is None else [_line(x, y, tgt["x"], tgt["y"])]))
        gone = self._robots_drawn - present
        self._robots_drawn = present
        return {"deletions": [{"timestamp": stamp, "type": 1, "id": f"robot/{rid}"}
                              for rid in sorted(gone)], "entities": entities}


def _stamp(ns: int) -> dict:
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _rgba(c: tuple) -> dict:
    return dict(zip("rgba", (float(v) for v in c)))


def _pose(x: float, y: float, z: float, heading: float = 0.0) -> dict:
    half = math.radians(heading) / 2
    return {"position": {"x": x * MM, "y": y * MM, "z": z * MM},
            "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(half), "w": math.cos(half)}}


def _cube(x, y, z, sx, sy, sz, color) -> dict:
    return {"pose": _pose(x, y, z), "size": {"x": sx * MM, "y": sy * MM, "z": sz * MM},
            "color": _rgba(color)}


def _cylinder(x, y, z, d, hgt, color) -> dict:
    return {"pose": _pose(x, y, z), "size": {"x": d * MM, "y": d * MM, "z": hgt * MM},
            "bottom_scale": 1.0, "top_scale": 1.0, "color": _rgba(color)}


def _text(x, y, z, text: str) -> dict:
    return {"pose": _pose(x, y, z), "billboard": True, "font_size": 14.0,
            "scale_invariant": True, "color": _rgba((0, 0, 0, 1)), "text": text}


def _line(x0, y0, x1, y1) -> dict:
    return {"type": 0, "pose": _pose(0, 0, 0), "thickness": 1.0, "scale_invariant": True,
            "points": [{"x": x0 * MM, "y": y0 * MM, "z": 0.01}, {"x": x1 * MM, "y": y1 * MM,
                                                               "z": 0.01}],
            "color": _rgba((0.2, 0.5, 0.2, 0.5)), "colors": [], "indices": []}


def _entity(eid: str, stamp: dict, **primitives) -> dict:
    out = {"timestamp": stamp, "frame_id": "arena", "id": eid,
           "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": False, "metadata": []}
    for name in ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts",
                 "models"):
        out[name] = primitives.get(name, [])
    return out


def _grid(field: dict, at: int) -> dict:
    """The field as one signed byte a cell: + concentration attractive, − repulsive."""
    rows, cols = int(field["rows"]), int(field["cols"])
    kinds, conc = bytes(field["kinds"]), bytes(field["conc"])
    signed = bytes((c if k == 1 else (256 - c) % 256 if k == 2 else 0)
                   for k, c in zip(kinds, conc))
    cell = float(field["cell"])
    return {"timestamp": _stamp(at), "frame_id": "arena", "pose": _pose(0, 0, 1),
            "column_count": cols, "cell_size": {"x": cell * MM, "y": cell * MM},
            "row_stride": cols, "cell_stride": 1,
            "fields": [{"name": "pheromone", "offset": 0, "type": 2}],  # 2: INT8
            "data": signed[:rows * cols]}
