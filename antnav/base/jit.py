"""numba's ``njit`` with an on-disk cache, for antnav's compiled loops.

Used by world/kernels.py (sensing and event geometry) and robot/compiled.py (the in-process
runner's competition). Importing this imports numba: robot processes never do (they stay
small), only the world and the in-process runner.
"""

from __future__ import annotations

import contextlib
import functools
import logging
import sys
from collections.abc import Callable, Iterator

import numba

log = logging.getLogger(__name__)


def njit_cached(fn: Callable) -> Callable:
    """``numba.njit(cache=True, nogil=True)``: machine code kept next to the source (or in
    numba's user-wide cache when that is read-only), so a process compiles once per
    installation, not at every start. Without any writable cache directory numba refuses
    ``cache=True``; the function then compiles at every start (seconds), with one warning.
    nogil: a caller may compute in one thread while another waits on the network."""
    try:
        return numba.njit(cache=True, nogil=True)(fn)
    except RuntimeError as exc:  # "cannot cache function ...: no locator available"
        log.debug("%s", exc)
        _warn_uncached()
        return numba.njit(nogil=True)(fn)


@functools.lru_cache(maxsize=1)
def _warn_uncached() -> None:  # once per process, not once per function
    log.warning("no writable numba cache directory: compiled loops compile at every start "
                "(a few seconds); set NUMBA_CACHE_DIR to a writable directory")


@contextlib.contextmanager
def no_blas_probe() -> Iterator[None]:
    """Run the first compile or cache load of a process without numba's BLAS probe.

    On its first compilation numba imports ``numba.np.arraymath``, which checks for a BLAS by
    importing ``scipy.linalg`` (0.2 s of a world's 0.8 s start, on the critical path of every
    run). antnav's loops use no linear algebra, so the probe is made to fail at once; numba
    then only picks its own loop for ``np.correlate``/``np.convolve``, and ``np.dot`` and
    ``np.linalg`` still compile later (they import scipy themselves). A process that has
    imported either module already is left as it is."""
    if "scipy.linalg" in sys.modules or "numba.np.arraymath" in sys.modules:
        yield
        return
    sys.modules["scipy.linalg"] = None  # type: ignore[assignment]  # "import ... halted"
    try:
        yield
    finally:
        if "scipy.linalg" in sys.modules and sys.modules["scipy.linalg"] is None:
            del sys.modules["scipy.linalg"]
