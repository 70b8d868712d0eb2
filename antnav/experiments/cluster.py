"""Runs as tasks of a Dask scheduler (``--cluster tcp://HOST:8786``), same results as the pool.

Each run is one task. The worker computes it with the function the local pool uses
(:func:`runner.run_to_data`) and returns its files as data; this process writes them under its
own OUT, so workers need no shared filesystem and a worker that dies loses nothing: the
scheduler gives its runs to another worker, and a run's numbers do not depend on where it ran.

What must hold for that, checked before the first run and again by every task (for workers
that join later): each worker runs the same antnav source (a hash of its files), the same
versions of the libraries that compute a run, the same Python and processor architecture, and
its floating-point functions give the same bits as this host's (:func:`environment`). A worker
that differs, cannot load antnav, or lacks a dependency stops the sweep with one line
(:class:`ClusterError`); every run finished until then is on disk.

The scheduler needs no antnav: a task is ``pickle.loads`` of bytes that only a worker unpickles
(:func:`_remote`), so any Dask scheduler of a compatible dask version takes the work.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import importlib.metadata
import importlib.util
import logging
import math
import pickle
import platform
import traceback
import uuid
from collections.abc import Generator, Iterator
from pathlib import Path
from typing import Any, TextIO

from .runner import Outcome, RunSpec, run_to_data, write_run_files

log = logging.getLogger(__name__)

INSTALL = "pip install 'antnav[cluster]'"
# The packages whose source decides a run, and the libraries that compute one.
SOURCES = ("antnav", "antnav.base", "antnav.world", "antnav.robot", "antnav.pheromone")
LIBRARIES = ("numpy", "numba", "llvmlite", "pymunk")


class ClusterError(Exception):
    """The cluster cannot take the runs: the message is one line for the user."""


# -- what a host computes with ---------------------------------------------------


@functools.lru_cache(maxsize=1)
def source_hash() -> str:
    """A digest of every .py and .toml file of antnav and its base and components as this
    process imports them: two hosts with the same digest run the same code and profiles."""
    digest = hashlib.sha256()
    for package in SOURCES:
        spec = importlib.util.find_spec(package)
        if spec is None or not spec.submodule_search_locations:
            digest.update(f"{package}: missing\n".encode())
            continue
        root = Path(next(iter(spec.submodule_search_locations)))
        for path in sorted(p for p in root.rglob("*") if p.suffix in (".py", ".toml")
                           and "__pycache__" not in p.parts and p.is_file()):
            digest.update(f"{package}/{path.relative_to(root).as_posix()}\n".encode())
            digest.update(hashlib.sha256(path.read_bytes()).digest())
    return digest.hexdigest()[:16]


def math_digest() -> str:
    """The bits of the floating-point functions a run calls (libm through ``math`` and
    numba, numpy's vectorised ones) on fixed inputs: hosts whose processors or libraries
    round differently give different digests, and would give different runs."""
    import numpy as np

    x = np.linspace(-7.0, 7.0, 2001)
    y = 3.0 - 0.37 * x
    digest = hashlib.sha256()
    for a in (np.sin(x), np.cos(x), np.exp(x), np.hypot(x, y), np.sqrt(np.abs(x)),
              np.radians(x * 40)):
        digest.update(a.tobytes())
    for v, w in zip(x.tolist()[::7], y.tolist()[::7]):
        digest.update(repr((math.sin(v), math.cos(v), math.exp(v), math.atan2(v, w),
                            math.hypot(v, w), math.sqrt(abs(v)))).encode())
    return digest.hexdigest()[:16]


def environment() -> dict[str, str]:
    """What decides a run's numbers on this host (compared between client and workers)."""
    env = {"antnav": _version("antnav"), "source": source_hash(),
           "python": ".".join(platform.python_version_tuple()[:2]),
           "machine": platform.machine()}
    for name in LIBRARIES:
        env[name] = _version(name)
    env["math"] = math_digest() if env["numpy"] != "missing" else "missing"
    return env


def _version(dist: str) -> str:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return "missing"


_WHAT = {"antnav": "antnav version", "source": "antnav source (hash of its files)",
         "python": "Python", "machine": "processor architecture",
         "math": "floating-point results (libm, numpy) on fixed inputs"}


def difference(theirs: dict[str, str], ours: dict[str, str]) -> str | None:
    """The first way a worker's environment differs from this host's, in words; None: none."""
    for key in ours:
        if theirs.get(key) != ours[key]:
            what = _WHAT.get(key, key)
            if theirs.get(key) == "missing":
                return f"lacks {key} (here: {ours[key]})"
            return f"has another {what}: {theirs.get(key)} (here: {ours[key]})"
    return None


# -- what runs on a worker ---------------------------------------------------------


def _remote(fn: Any, *args: Any) -> bytes:
    """``fn(*args)`` as bytes that call it when unpickled. Submitted as ``pickle.loads(bytes)``,
    a task is a standard-library function of bytes to the scheduler, which then needs no
    antnav (recent schedulers unpickle task graphs); only the worker imports antnav."""
    return pickle.dumps(_Call(fn, args))


class _Call:
    def __init__(self, fn: Any, args: tuple) -> None:
        self.fn, self.args = fn, args

    def __reduce__(self):
        return self.fn, self.args


def _worker() -> tuple[str, Path | None]:
    try:
        from distributed import get_worker

        worker = get_worker()
        return worker.address, Path(worker.local_directory)
    except (ImportError, ValueError):  # not inside a worker (a test calls it directly)
        return "this process", None


def probe() -> dict[str, str]:
    """A worker's environment (the check before the first run)."""
    return environment()


def run_task(expected: dict[str, str], payload: bytes) -> dict[str, Any]:
    """One run on a worker: its files as data, or why it could not run. The environment is
    compared before the run's spec (``payload``, a pickled :class:`RunSpec`) is even read,
    since another antnav may not read it. Errors come back as values: a worker that cannot run
    antnav's code at all says so, instead of failing each run in turn."""
    address, scratch = _worker()
    why = difference(environment(), expected)
    if why is not None:
        return {"worker": address, "refused": why}
    try:
        spec = pickle.loads(payload)
    except Exception as exc:
        return {"worker": address, "refused": f"cannot read a run's spec ({_one_line(exc)})"}
    try:
        data = run_to_data(spec, scratch)
    except ImportError as exc:
        return {"worker": address, "refused": f"cannot import what a run needs ({exc})"}
    except Exception as exc:
        log.exception("run %s failed", spec.label)
        # Pickled here: results pass through the scheduler, which must not need antnav's
        # exception classes to hold them.
        return {"worker": address, "error": _pickled(exc), "traceback": traceback.format_exc()}
    return {"worker": address, **data}


def _pickled(exc: Exception) -> bytes:
    try:
        data = pickle.dumps(exc)
        pickle.loads(data)
        return data
    except Exception:
        return pickle.dumps(RuntimeError(f"{type(exc).__name__}: {exc}"))


# -- the client's side -------------------------------------------------------------
# -- the client's side -------------------------------------------------------------


@contextlib.contextmanager
def dask_logs_to(path: Path | None) -> Iterator[None]:
    """Dask's own log lines (a lost connection's retries and their tracebacks) to ``path``
    instead of the terminal, for a command whose terminal shows progress and one error line;
    restored after. ``path`` None: left as they are."""
    try:
        import distributed  # noqa: F401  (its import sets up its handlers: replaced below)
    except ImportError:
        path = None
    if path is None:
        yield
        return
    # dask gives several of its loggers a terminal handler of their own (distributed,
    # distributed.client, ...): each gets the file instead.
    names = ["distributed", *(n for n in list(logging.root.manager.loggerDict)
                              if n.startswith(("distributed.", "tornado")))]
    loggers = [logging.getLogger(n) for n in names]
    loggers = [lg for lg in loggers if lg.handlers]
    path.parent.mkdir(parents=True, exist_ok=True)
    handler = logging.FileHandler(path)
    handler.setFormatter(logging.Formatter("%(asctime)s %(name)s %(levelname)s %(message)s"))
    saved = [(lg, lg.handlers[:], lg.propagate) for lg in loggers]
    for lg in loggers:
        lg.handlers, lg.propagate = [handler], False
    try:
        yield
    finally:
        for lg, handlers, propagate in saved:
            lg.handlers, lg.propagate = handlers, propagate
        handler.close()


class ClusterRunner:
    """A connection to a Dask scheduler that runs :class:`RunSpec` s as tasks.

    ``cluster``: the scheduler's address (``tcp://HOST:8786``), a ``distributed.Client``
    (left open), or a cluster object with a ``scheduler_address`` (dask-jobqueue's
    ``SLURMCluster``, ``distributed.LocalCluster``)."""

    def __init__(self, cluster: Any, stream: TextIO) -> None:
        try:
            import distributed
        except ImportError:
            raise ClusterError(f"--cluster needs dask.distributed, which is not installed "
                               f"here: {INSTALL} (pip install -e '.[cluster]' in a "
                               "checkout)") from None
        self.stream = stream
        self.owned = not isinstance(cluster, distributed.Client)
        self._futures: dict = {}
        if isinstance(cluster, distributed.Client):
            self.client = cluster
        else:
            address = cluster if isinstance(cluster, str) else getattr(
                cluster, "scheduler_address", None)
            if not isinstance(address, str):
                raise ClusterError(f"cluster: expected a scheduler address, a "
                                   f"distributed.Client or a cluster object, got {cluster!r}")
            import dask

            timeout = dask.config.get("distributed.comm.timeouts.connect")
            stream.write(f"cluster: connecting to {address} (waiting up to {timeout})\n")
            try:
                self.client = distributed.Client(address.strip(), timeout=timeout,
                                                 set_as_default=False)
            except (OSError, TimeoutError, ValueError) as exc:
                raise ClusterError(f"--cluster {address}: no Dask scheduler answers there "
                                   f"({_one_line(exc)}); start one with `dask scheduler` or "
                                   "check the address") from None
        self.address = self.client.scheduler.address
        self.expected = environment()
        try:
            self.threads = self._check_workers()
        except BaseException:
            self.close()
            raise

    def _check_workers(self) -> int:
        """Every worker present can run antnav as this host does; returns their threads."""
        info = self.client.scheduler_info(n_workers=-1)
        workers = info.get("workers", {})
        threads = sum(w.get("nthreads", 1) for w in workers.values())
        results = self.client.run(pickle.loads, _remote(probe), on_error="return") \
            if workers else {}
        for address, result in sorted(results.items()):
            if isinstance(result, BaseException):
                raise ClusterError(f"cluster: worker {address} cannot load antnav "
                                   f"({_one_line(result)}): install antnav and its "
                                   f"dependencies there ({INSTALL})")
            why = difference(result, self.expected)
            if why is not None:
                raise ClusterError(self._refusal(address, why))
        link = self._dashboard()
        self.stream.write(f"cluster: {self.address}, {len(workers)} workers, {threads} "
                          f"threads" + (f"; dashboard {link}" if link else "") + "\n")
        if not workers:
            self.stream.write(f"cluster: no worker yet; the runs wait for one (`dask worker "
                              f"{self.address} --nthreads 1`)\n")
        return max(threads, 1)

    def _refusal(self, worker: str, why: str) -> str:
        return (f"cluster: worker {worker} {why}: every worker needs the same antnav and "
                f"libraries as this host (the same commit, {INSTALL}) for the same results")

    def _dashboard(self) -> str | None:
        try:
            return self.client.dashboard_link
        except (KeyError, AttributeError):
            return None

    def run(self, todo: list[RunSpec]) -> Generator[Outcome, None, None]:
        """Submit every run (largest first), then yield each as it finishes, its files
        written under its folder; a worker that cannot run antnav raises ClusterError."""
        from distributed import as_completed

        for spec in todo:
            arm = "on" if spec.pheromone else "off"
            key = "-".join(p for p in ("antnav", spec.variant, spec.table, arm,
                                       f"seed{spec.seed}", uuid.uuid4().hex[:8]) if p)
            future = self.client.submit(pickle.loads, _remote(run_task, self.expected,
                                                                pickle.dumps(spec)),
                                        key=key, priority=spec.work, pure=False)
            self._futures[future] = spec
        for future in as_completed(list(self._futures), loop=self.client.loop):
            spec = self._futures.pop(future)
            try:
                result = future.result()
            except Exception as exc:  # the task itself broke: see _task_error
                yield spec, self._task_error(spec, exc)
                continue
            finally:
                future.release()
            if "refused" in result:
                raise ClusterError(self._refusal(result["worker"], result["refused"]))
            if "error" in result:
                log.debug("run %s failed on %s:\n%s", spec.label, result["worker"],
                          result["traceback"])
                yield spec, pickle.loads(result["error"])
                continue
            write_run_files(spec.out, result["files"])
            yield spec, (result["wall_s"], result["cpu_s"])

    def _task_error(self, spec: RunSpec, exc: Exception) -> Exception:
        """A task that failed outside the run: a lost scheduler or a worker that cannot
        unpickle it (no antnav) stops the sweep; a run that killed its workers again and
        again (KilledWorker: the scheduler's allowed-failures) is that run's failure."""
        from distributed.client import FutureCancelledError

        text = _one_line(exc)
        if isinstance(exc, FutureCancelledError):  # the scheduler went away, or cancelled it
            raise ClusterError(f"cluster: the scheduler {self.address} dropped the runs "
                               f"({text})")
        if isinstance(exc, ImportError) or "No module named" in text \
                or "deserializ" in text.lower():
            raise ClusterError(f"cluster: a worker cannot load antnav's task for "
                               f"{spec.label} ({text}): install antnav and its dependencies "
                               f"on every worker ({INSTALL})")
        return exc

    def close(self) -> None:
        """Cancel what has not run (a failure or Ctrl-C) and close our own connection."""
        if self._futures:
            try:
                self.client.cancel(list(self._futures))
            except Exception as exc:  # the scheduler may be gone already
                log.debug("cancel: %s", exc)
            self._futures.clear()
        if self.owned:
            self.client.close()


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= 200 else text[:197] + "..."
