"""JSON schemas of the recorded channels: antnav's messages (docs/PROTOCOL.md) as JSON, and
the two Foxglove well-known types the recorder derives from them (``foxglove.SceneUpdate``,
``foxglove.Grid``), so Foxglove and Lichtblick draw the arena in their 3D panel.

Binary fields are base64 strings (``contentEncoding: base64``, as Foxglove expects).
"""

from __future__ import annotations

from antnav.protocol import Keys

_INT, _NUM, _STR, _BOOL = ({"type": "integer"}, {"type": "number"}, {"type": "string"},
                           {"type": "boolean"})
_B64 = {"type": "string", "contentEncoding": "base64"}
_INTS8 = {"type": "array", "items": _INT, "minItems": 8, "maxItems": 8}


def _obj(title: str, required: dict, optional: dict | None = None) -> dict:
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "title": title,
            "type": "object", "properties": {**required, **(optional or {})},
            "required": list(required)}


_EVENT = _obj("antnav.Event", {"kind": _STR, "ir": _INTS8, "light": _INTS8, "target": _INT,
                               "other": _INT})
_POSE = _obj("antnav.ScenePose", {"robot": _INT, "x": _NUM, "y": _NUM, "heading": _NUM,
                                  "speed": _NUM, "target": _INT})

SCHEMAS: dict[str, dict] = {
    "antnav.Sense": _obj("antnav.Sense", {
        "v": _INT, "tick": _INT, "robot": _INT, "ir": _INTS8, "light": _INTS8, "x": _NUM,
        "y": _NUM, "heading": _NUM, "speed": _NUM, "target": _INT,
        "events": {"type": "array", "items": _EVENT}},
        {"reading": {"type": "object", "properties": {"kind": _STR, "concentration": _INT}}}),
    "antnav.Act": _obj("antnav.Act", {
        "v": _INT, "tick": _INT, "robot": _INT, "turn": _NUM, "speed_step": _INT,
        "retrace": _INT, "events": {"type": "array", "items": _STR}},
        {"cause": _STR}),
    "antnav.Status": _obj("antnav.Status", {
        "v": _INT, "tick": _INT, "ticks": _INT, "state": _STR, "ticks_per_s": _NUM,
        "robots": {"type": "array", "items": _INT}, "totals": {"type": "object"}}),
    "antnav.Scene": _obj("antnav.Scene", {
        "v": _INT, "tick": _INT, "ticks": _INT, "state": _STR, "paused": _BOOL,
        "robots": {"type": "array", "items": _POSE},
        "per_robot": {"type": "array", "items": {"type": "object"}},
        "totals": {"type": "object"}}),
    "antnav.Deposit": _obj("antnav.Deposit", {
        "v": _INT, "tick": _INT, "robot": _INT, "seq": _INT, "kind": _STR,
        "points": {"type": "array", "items": {"type": "array", "items": _NUM}}}),
    "antnav.Control": _obj("antnav.Control", {"v": _INT, "command": _STR}),
    "antnav.Field": _obj("antnav.Field", {
        "v": _INT, "cell": _NUM, "width": _NUM, "height": _NUM, "rows": _INT, "cols": _INT,
        "sigma_max": _INT, "kinds": _B64, "conc": _B64}, {"stats": {"type": "object"}}),
    "antnav.WorldInfo": _obj("antnav.WorldInfo", {
        "v": _INT, "scenario": {"type": "object"}, "config": {"type": "object"},
        "body": {"type": "object"}, "tick": _INT, "robots": {"type": "array"}}),
    "antnav.Liveliness": _obj("antnav.Liveliness", {"key": _STR, "present": _BOOL}),
    "antnav.Map": {"title": "antnav.Map", "type": "object"},
}

_TIME = _obj("time", {"sec": _INT, "nsec": _INT})
_VEC3 = _obj("foxglove.Vector3", {"x": _NUM, "y": _NUM, "z": _NUM})
_QUAT = _obj("foxglove.Quaternion", {"x": _NUM, "y": _NUM, "z": _NUM, "w": _NUM})
_POSE3 = _obj("foxglove.Pose", {"position": _VEC3, "orientation": _QUAT})
_ARRAY = {"type": "array", "items": {"type": "object"}}

SCHEMAS["foxglove.SceneUpdate"] = _obj("foxglove.SceneUpdate", {
    "deletions": _ARRAY,
    "entities": {"type": "array", "items": _obj("foxglove.SceneEntity", {
        "timestamp": _TIME, "frame_id": _STR, "id": _STR, "lifetime": _TIME,
        "frame_locked": _BOOL, "metadata": _ARRAY, "arrows": _ARRAY, "cubes": _ARRAY,
        "spheres": _ARRAY, "cylinders": _ARRAY, "lines": _ARRAY, "triangles": _ARRAY,
        "texts": _ARRAY, "models": _ARRAY})}})
SCHEMAS["foxglove.Grid"] = _obj("foxglove.Grid", {
    "timestamp": _TIME, "frame_id": _STR, "pose": _POSE3, "column_count": _INT,
    "cell_size": _obj("foxglove.Vector2", {"x": _NUM, "y": _NUM}), "row_stride": _INT,
    "cell_stride": _INT,
    "fields": {"type": "array", "items": _obj("foxglove.PackedElementField",
                                              {"name": _STR, "offset": _INT, "type": _INT})},
    "data": _B64})

FOXGLOVE_SCENE_TOPIC = "/foxglove/scene"
FOXGLOVE_GRID_TOPIC = "/foxglove/pheromone"


def schema_for(keys: Keys, key: str) -> str:
    """The schema name of a recorded antnav key."""
    if key.startswith(keys.root + "/alive/"):
        return "antnav.Liveliness"
    leaf = key[len(keys.root) + 1:] if key.startswith(keys.root + "/") else key
    if leaf.startswith("robot/"):
        return {"sense": "antnav.Sense", "act": "antnav.Act"}.get(leaf.rsplit("/", 1)[-1],
                                                                  "antnav.Map")
    return {"world/status": "antnav.Status", "world/scene": "antnav.Scene",
            "world/control": "antnav.Control", "world/info": "antnav.WorldInfo",
            "pheromone/deposits": "antnav.Deposit",
            "pheromone/field": "antnav.Field"}.get(leaf, "antnav.Map")
