"""What a caller gives, checked by one rule for every entry point (antnav.run, antnav.Swarm,
antnav.sweep, launch.py, the world process): a wrong type is a TypeError, a bad value a
ValueError, each naming the parameter as its caller spells it (``--robots`` on a command
line, ``robots`` in Python) and the value, so that a mistake is one line at the call rather
than a traceback from inside numpy. NumPy integers count as integers (``for seed in
np.arange(5)``)."""

from __future__ import annotations

import numbers
from dataclasses import dataclass
from pathlib import Path
from typing import Any


@dataclass(frozen=True)
class Spelling:
    """How a caller spells a parameter: :data:`FLAG` (``--robots 7``, a command line) or
    :data:`KEYWORD` (``robots=7``, Python)."""

    flags: bool

    def name(self, param: str) -> str:
        return f"--{param.replace('_', '-')}" if self.flags else param

    def __call__(self, param: str, value: object) -> str:
        """The parameter with its value, as the caller wrote it."""
        if self.flags:
            return f"{self.name(param)} {value}"
        return f"{param}={str(value)!r}" if isinstance(value, Path) else f"{param}={value!r}"


FLAG = Spelling(flags=True)
KEYWORD = Spelling(flags=False)


def integer(name: str, value: Any, *, minimum: int | None = None) -> int:
    """``value`` as a plain int: any integer (Python's or NumPy's, never a bool), at least
    ``minimum`` when one is given."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer, got {_show(value)}")
    value = int(value)
    if minimum is not None and value < minimum:
        raise ValueError(f"{name} must be at least {minimum}, got {value}")
    return value


def optional_integer(name: str, value: Any, *, minimum: int | None = None) -> int | None:
    """None, or :func:`integer`."""
    return None if value is None else integer(name, value, minimum=minimum)


def seed(value: Any, name: str = "seed") -> int:
    """A run's seed: an integer of at least 0 (numpy's generators refuse negative seeds)."""
    return integer(name, value, minimum=0)


ARMS = {"on": True, "off": False}


def pheromone(value: Any, name: str = "pheromone") -> bool:
    """The pheromone arm: True or False, or "on" or "off" as the command line says it. Any
    other value is refused: a non-empty string is truthy, and "off" must never mean on."""
    if _is_bool(value):
        return bool(value)
    if isinstance(value, str):
        if value.lower() in ARMS:
            return ARMS[value.lower()]
        raise ValueError(f"{name} must be True, False, 'on' or 'off', got {value!r}")
    raise TypeError(f"{name} must be True, False, 'on' or 'off', got {_show(value)}")


def flag(name: str, value: Any) -> bool:
    """A yes/no switch: True or False (a NumPy bool too), never a truthy string or number."""
    if _is_bool(value):
        return bool(value)
    raise TypeError(f"{name} must be True or False, got {_show(value)}")


def _is_bool(value: Any) -> bool:
    """Python's bool, or a NumPy bool scalar."""
    return isinstance(value, bool) or (hasattr(value, "dtype") and
                                       getattr(value, "shape", None) == () and
                                       value.dtype.kind == "b")


def _show(value: Any) -> str:
    return f"{value!r} ({type(value).__name__})"


__all__ = ["FLAG", "KEYWORD", "Spelling", "flag", "integer", "optional_integer", "pheromone",
           "seed"]
