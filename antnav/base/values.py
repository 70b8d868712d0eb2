"""What a caller gives, checked by one rule for every entry point (antnav.run, antnav.Swarm,
antnav.sweep, launch.py, the world process): a wrong type is a TypeError, a bad value a
ValueError, each naming the parameter as its caller spells it (``--robots`` on a command
line, ``robots`` in Python) and the value, so that a mistake is one line at the call rather
than a traceback from inside numpy. NumPy integers count as integers (``for seed in
np.arange(5)``)."""

from __future__ import annotations

import numbers
import os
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


# Seeds kept for the independent checks of what is reported: never run, tuned on or reported
# by anything else (docs/EXPERIMENTS.md, at the top). New experiments take seeds from 300 up.
RESERVED_SEEDS = range(100, 300)
ALLOW_RESERVED_SEEDS = "ANTNAV_ALLOW_RESERVED_SEEDS"  # =1: the independent check itself


def seed(value: Any, name: str = "seed") -> int:
    """A run's seed: an integer of at least 0 (numpy's generators refuse negative seeds), and
    none of :data:`RESERVED_SEEDS` unless ``ANTNAV_ALLOW_RESERVED_SEEDS=1``."""
    number = integer(name, value, minimum=0)
    if _reserved(range(number, number + 1)):
        raise ValueError(f"{name} {number} is reserved: {_RESERVED_WHY}")
    return number


def seed_range(first: Any, count: Any, spell: Spelling = KEYWORD) -> range:
    """``count`` seeds from ``first`` (``first_seed`` and ``seeds``, as ``spell`` spells them:
    ``--first-seed N --seeds K`` on a command line), refused when any of them is reserved, as
    :func:`seed` refuses one."""
    start = integer(spell.name("first_seed"), first, minimum=0)
    seeds = range(start, start + integer(spell.name("seeds"), count, minimum=1))
    hit = _reserved(seeds)
    if hit:
        given = ("{} {}" if spell.flags else "{}, {}").format(
            spell("first_seed", start), spell("seeds", len(seeds)))
        which = ":" if hit == seeds else f" runs {_named(seeds)}, of which"
        raise ValueError(f"{given}{which} {_are(hit)} reserved: {_RESERVED_WHY}")
    return seeds


def seed_list(text: str, name: str = "--seeds") -> list[int]:
    """The seeds of a command line's ``310-313``, ``300,302`` or ``5`` (ranges and seeds,
    comma-separated, in any mix), in order and each once; refused when any is reserved, as
    :func:`seed` refuses one."""
    seeds: set[int] = set()
    for part in (p.strip() for p in text.split(",")):
        first, dash, last = part.partition("-")
        try:
            low, high = int(first), int(last if dash else first)
        except ValueError:
            raise ValueError(f"{name} {text!r}: expected seeds like 310-313 or 300,302") \
                from None
        if low < 0 or low > high:
            raise ValueError(f"{name} {text!r}: {part} is not a range of seeds (from 0 up)")
        hit = _reserved(range(low, high + 1))
        if hit:
            raise ValueError(f"{name} {text!r}: {_are(hit)} reserved: {_RESERVED_WHY}")
        seeds.update(range(low, high + 1))
    return sorted(seeds)


def reserved_seeds_allowed() -> bool:
    """Whether this process runs the independent check (``ANTNAV_ALLOW_RESERVED_SEEDS=1``),
    read at each call, so that setting or unsetting it later counts."""
    return os.environ.get(ALLOW_RESERVED_SEEDS) == "1"


def _reserved(seeds: range) -> range:
    """The reserved seeds among ``seeds`` (none when the independent check runs)."""
    if reserved_seeds_allowed():
        return range(0)
    return range(max(seeds.start, RESERVED_SEEDS.start), min(seeds.stop, RESERVED_SEEDS.stop))


def _named(seeds: range) -> str:
    return f"seeds {seeds.start}-{seeds.stop - 1}" if len(seeds) > 1 else f"seed {seeds.start}"


def _are(seeds: range) -> str:
    return _named(seeds) + (" are" if len(seeds) > 1 else " is")


_RESERVED_WHY = (f"seeds {RESERVED_SEEDS.start}-{RESERVED_SEEDS.stop - 1} are kept for "
                 f"independent checks (new experiments take seeds from {RESERVED_SEEDS.stop} "
                 f"up; the check itself runs them with {ALLOW_RESERVED_SEEDS}=1)")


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


__all__ = ["ALLOW_RESERVED_SEEDS", "FLAG", "KEYWORD", "RESERVED_SEEDS", "Spelling", "flag",
           "integer", "optional_integer", "pheromone", "reserved_seeds_allowed", "seed",
           "seed_list", "seed_range"]
