"""JSON schemas of the recorded channels: antnav's messages as JSON, and the two Foxglove
well-known types the recorder derives from them (``foxglove.SceneUpdate``, ``foxglove.Grid``),
so Foxglove and Lichtblick draw the arena in their 3D panel.

The schemas of antnav's declared messages come from their declarations in antnav/base/protocol.py
(:func:`antnav.protocol_docs.json_schema`), so a recording cannot describe a message otherwise than
the decoders check it. The rest is written here: the maps that have no declaration yet
(WorldInfo, Field), the recorder's own liveliness record, and Foxglove's types, which are not
ours. Binary fields are base64 strings (``contentEncoding: base64``, as Foxglove expects).
"""

from __future__ import annotations

from antnav.base import protocol
from antnav.base.protocol import Keys
from antnav.protocol_docs import json_schema

_INT, _NUM, _STR, _BOOL = ({"type": "integer"}, {"type": "number"}, {"type": "string"},
                           {"type": "boolean"})
_B64 = {"type": "string", "contentEncoding": "base64"}


def _obj(title: str, required: dict, optional: dict | None = None) -> dict:
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "title": title,
            "type": "object", "properties": {**required, **(optional or {})},
            "required": list(required)}


SCHEMAS: dict[str, dict] = {
    f"antnav.{cls.__name__}": json_schema(cls)
    for cls in protocol.DECLARED if issubclass(cls, protocol.Versioned)}
SCHEMAS.update({
    "antnav.Field": _obj("antnav.Field", {
        "v": _INT, "cell": _NUM, "width": _NUM, "height": _NUM, "rows": _INT, "cols": _INT,
        "sigma_max": _INT, "kinds": _B64, "conc": _B64}, {"stats": {"type": "object"}}),
    "antnav.WorldInfo": _obj("antnav.WorldInfo", {
        "v": _INT, "scenario": {"type": "object"}, "config": {"type": "object"},
        "body": {"type": "object"}, "tick": _INT, "robots": {"type": "array"}}),
    "antnav.Liveliness": _obj("antnav.Liveliness", {"key": _STR, "present": _BOOL}),
    "antnav.Map": {"title": "antnav.Map", "type": "object"},
})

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
        return {"sense": "antnav.Sense", "act": "antnav.Act", "leave": "antnav.Leave",
                "error": "antnav.ActRefused"}.get(leaf.rsplit("/", 1)[-1], "antnav.Map")
    return {"world/status": "antnav.Status", "world/scene": "antnav.Scene",
            "world/tick": "antnav.WorldTick",
            "world/control": "antnav.Control", "world/info": "antnav.WorldInfo",
            "pheromone/deposits": "antnav.Deposit",
            "pheromone/field": "antnav.Field"}.get(leaf, "antnav.Map")
