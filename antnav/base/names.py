"""One import name per module: a component's folder refuses every name but its own.

``world/``, ``robot/`` and ``pheromone/`` sit at the repository's top and are linked into
``antnav/``; from the repository's root Python would also import them as plain ``world`` and
so on, a second copy of every module with classes unequal to the first. Their ``__init__``
calls :func:`refuse_other_names` so that never happens silently.
"""

from __future__ import annotations

import sys


def refuse_other_names(name: str, package: str) -> None:
    """Refuse importing ``package`` as ``name``: one error line for ``python -m name``, an
    ImportError naming the right import for ``import name``."""
    if name == package:
        return
    command = package.rpartition(".")[2]
    hint = f"python -m {package} (or antnav {command})"
    if sys.argv[:1] == ["-m"]:  # python -m NAME: runpy sets argv[0] while finding the module
        print(f"error: {name} is {package}: run {hint}", file=sys.stderr)
        raise SystemExit(2)
    raise ImportError(f"{name} is {package}: import {package}, and run it as {hint}")
