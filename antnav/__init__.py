"""antnav: a distributed robot-swarm simulator reproducing Cazangi et al. (GECCO 2005).

``import antnav`` stays light (no numpy, numba or dask): the helpers below load what they
need when first used.

- :func:`antnav.sweep`: many in-process runs over tables or scenarios, seeds, arms and
  profiles, on a local pool or a Dask cluster, resumable (antnav/experiments/sweep.py).
"""

from __future__ import annotations

from typing import Any

__all__ = ["sweep"]


def __getattr__(name: str) -> Any:
    if name == "sweep":
        from antnav.experiments.sweep import sweep

        return sweep
    raise AttributeError(f"module 'antnav' has no attribute {name!r}")
