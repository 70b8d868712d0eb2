"""Config dataclasses from plain data (TOML, JSON, msgpack), checked field by field; and the
default of every config field, read from the built-in ``default`` profile.

Works over a dataclass's fields and type hints (bool, int, float, str, Literal, tuples,
optionals), so a field added to a config class is checked with no change here. The type
checks are msgspec's (``msgspec.convert``, the engine that decodes the protocol's messages):
profiles, run configs and scenario files are checked by it alike. Errors are
:class:`ProfileError`, one line naming where, the table and the key. No component imports:
the world, the store and the robots each use it on their own config class.

The defaults: a config class is declared under :func:`profile_defaults`, which gives each of
its fields the value of the built-in ``default`` profile (``antnav/profiles/default.toml``),
so a bare ``BrainConfig()`` is that profile's brain, and every value is written once, there.
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import functools
import json
import math
import tomllib
import types
import typing
from collections.abc import Callable
from importlib import resources
from typing import Any

import msgspec

DEFAULT = "default"          # the built-in profile every config field takes its default from
PROFILE_FOLDER = "profiles"  # built-in profiles: antnav/profiles/NAME.toml
PROFILE_SUFFIX = ".toml"
# Old names of built-in profiles, so that recorded commands still run: old name -> file name.
PROFILE_ALIASES = {"issue12": "first-search"}


class ProfileError(ValueError):
    """A profile (or an override of one, or a run config) that cannot be used; one line."""


# -- the built-in default profile, read without importing any component --------------------


@functools.cache
def builtin_profile_text(name: str) -> str | None:
    """The text of built-in profile ``name`` (None: there is none). Cached: the package's
    files do not change while a process runs, and every config module reads the default."""
    name = PROFILE_ALIASES.get(name, name)
    resource = resources.files("antnav") / PROFILE_FOLDER / f"{name}{PROFILE_SUFFIX}"
    return resource.read_text(encoding="utf-8") if resource.is_file() else None


def default_tables() -> dict[str, Any]:
    """The built-in ``default`` profile as TOML gives it (a fresh copy: the caller may change
    it)."""
    return copy.deepcopy(_parsed_default())


@functools.cache
def _parsed_default() -> dict[str, Any]:
    return tomllib.loads(builtin_profile_text(DEFAULT) or "")


def default_run_config() -> dict[str, Any]:
    """The built-in ``default`` profile as a run config (``world`` holding ``body``), read from
    its TOML without importing any component: what a world or store started by hand, with no
    ``--run-config``, runs (the launcher always passes one)."""
    tables = default_tables()
    return {"profile": {"name": tables.get("name", DEFAULT), "source": f"built-in {DEFAULT}"},
            "world": {**tables.get("world", {}), "body": tables.get("body", {})},
            "brain": tables.get("brain", {}), "pheromone": tables.get("pheromone", {})}


def profile_defaults(table: str) -> Callable[[type], type]:
    """Class decorator, placed under ``@dataclass``: each field's default is the value of
    ``[table]`` in the built-in default profile, checked against the field's type as any
    profile value is. A field declares no default of its own (its value has one home, the
    profile), except a nested config (a dataclass-typed field such as WorldConfig's body,
    which takes its own table); the profile must give every other field a value, and no
    more::

        @dataclass(frozen=True)
        @profile_defaults("brain")
        class BrainConfig:
            population: int       # the comment says paper or chosen, and why
    """
    def apply(cls: type) -> type:
        where = f"built-in {DEFAULT} (the defaults of {cls.__name__})"
        values = default_tables().get(table, {})
        hints = typing.get_type_hints(cls)
        names = list(cls.__dict__.get("__annotations__", {}))
        nested = tuple(n for n in names if dataclasses.is_dataclass(hints[n]))
        for name in names:
            if name in cls.__dict__ and name not in nested:
                raise ProfileError(f"{cls.__name__}.{name} has a default of its own; write "
                                   f"its value in antnav/profiles/{DEFAULT}.toml [{table}]")
        check_names(where, table, values, names, nested)
        for name in names:
            if name in nested:
                continue
            if name not in values:
                raise ProfileError(f"{where}: [{table}] has no value for {name!r}; every "
                                   f"field of {cls.__name__} takes its default from there")
            setattr(cls, name, _coerce(values[name], hints[name], where, table, name))
        return cls
    return apply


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
