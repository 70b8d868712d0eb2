"""Settings from plain data (TOML, JSON, msgpack), checked field by field.

Works over a dataclass's fields and type hints (bool, int, float, str, Literal, tuples,
optionals), so a field added to a config class is checked with no change here. The type
checks are msgspec's (``msgspec.convert``, the engine that decodes the protocol's messages):
profiles, run configs and scenario files are checked by it alike. Errors are
:class:`ProfileError`, one line naming where, the table and the key.
"""

from __future__ import annotations

import dataclasses
import difflib
import json
import math
import types
import typing
from typing import Any

import msgspec


class ProfileError(ValueError):
    """A profile (or an override of one, or a run config) that cannot be used; one line."""


# -- checking plain data against a config class ----------------------------------------


def config_from_dict(cls: type, data: dict, where: str, table: str) -> Any:
    """An instance of the config dataclass ``cls`` from ``data`` (TOML, JSON, msgpack), each
    value checked against the field's type. A nested config field (WorldConfig's body) is
    given as an instance, built from its own table."""
    if not isinstance(data, dict):
        raise ProfileError(f"{where}: [{table}] must be a table of keys, got {data!r}")
    hints = typing.get_type_hints(cls)
    known = [f.name for f in dataclasses.fields(cls)]
    nested = tuple(k for k in known if dataclasses.is_dataclass(hints[k]))
    check_names(where, table, {k: v for k, v in data.items()
                               if not (k in nested and dataclasses.is_dataclass(v))},
                known, nested)
    kwargs = {key: value if key in nested else _coerce(value, hints[key], where, table, key)
              for key, value in data.items()}
    try:
        return cls(**kwargs)
    except (ValueError, TypeError) as exc:
        raise ProfileError(_rejected(cls, kwargs, data, where, table, exc)) from None


def check_names(where: str, table: str, data: dict, known, nested: tuple[str, ...] = ()
                ) -> None:
    """Every key of ``data`` is one of ``known``; ``nested`` are known names that are tables of
    their own (WorldConfig's body is the [body] table, not a key of [world])."""
    for key in data:
        if key in known and key not in nested:
            continue
        allowed = [k for k in known if k not in nested]
        near = difflib.get_close_matches(str(key), allowed, n=1)
        hint = f"did you mean {near[0]!r}?" if near else f"known: {', '.join(allowed)}"
        if key in nested:
            hint = f"it is the [{key}] table"
        raise ProfileError(f"{where}: [{table}] unknown key {key!r}; {hint}")


def check_value(value: Any, hint: Any) -> tuple[bool, Any]:
    """(True, ``value`` as the type ``hint`` wants it) or (False, ``value``): msgspec's strict
    conversion, so an integer passes for a number, ``true`` never for an integer, an array
    becomes a tuple, and text is never read as a number. A hint msgspec cannot convert to
    lets the value through unchanged (the dataclass's own validation decides)."""
    try:
        return True, msgspec.convert(value, hint)
    except msgspec.ValidationError:
        return False, value
    except TypeError:  # msgspec: "Type ... is not supported"
        return True, value


def type_name(hint) -> str:
    """What a value of type ``hint`` is, in an error message: "an integer", "one of 'a', 'b'"."""
    origin = typing.get_origin(hint)
    if origin is typing.Literal:
        return "one of " + ", ".join(repr(a) for a in typing.get_args(hint))
    if origin is tuple:
        item = typing.get_args(hint)[0]
        plural = {bool: "booleans", int: "integers", float: "numbers", str: "strings"}
        return f"an array of {plural.get(item, type_name(item))}"
    if origin in (typing.Union, types.UnionType):
        return " or ".join(type_name(a) for a in typing.get_args(hint) if a is not type(None))
    return {bool: "true or false", int: "an integer", float: "a number", str: "a string"}.get(
        hint, getattr(hint, "__name__", str(hint)))


def _coerce(value, hint, where: str, table: str, key: str):
    """``value`` as the field's type wants it, or a ProfileError naming what is allowed."""
    ok, result = check_value(value, hint)
    if not ok:
        raise ProfileError(f"{where}: [{table}] {key} = {_show(value)}: expected "
                           f"{type_name(hint)}")
    return result


def _rejected(cls: type, kwargs: dict, given: dict, where: str, table: str,
              exc: Exception) -> str:
    """The one-line message for values the dataclass's own validation refused: name the key
    that fails alone over the defaults, or every key set when only their combination does."""
    for key, value in kwargs.items():
        if dataclasses.is_dataclass(value):
            continue
        try:
            cls(**{key: value, **{k: v for k, v in kwargs.items()
                                  if dataclasses.is_dataclass(v)}})
        except (ValueError, TypeError) as alone:
            return f"{where}: [{table}] {key} = {_show(given[key])}: {_one_line(alone)}"
    keys = ", ".join(k for k, v in kwargs.items() if not dataclasses.is_dataclass(v))
    return f"{where}: [{table}] ({keys}): {_one_line(exc)}"


def _one_line(exc: Exception) -> str:
    return " ".join(str(exc).split())


def _show(value) -> str:
    return toml_value(value) if _toml_ok(value) else repr(value)


def _toml_ok(value) -> bool:
    if isinstance(value, bool | int | float | str):
        return True
    return isinstance(value, list | tuple) and all(_toml_ok(v) for v in value)


def toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    raise ProfileError(f"{value!r} cannot be written to a profile file")
