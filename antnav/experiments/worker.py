"""A sweep's worker process: ``python -m antnav.experiments.worker PARENT_PID``.

Started by the local pool (antnav/experiments/pool.py): it reads one RunSpec at a time from
stdin, computes it with :func:`antnav.experiments.runner.run_one` and answers on stdout with
``("done", (wall_s, cpu_s))`` or ``("failed", exception, traceback_text)``; at the end of
stdin it exits. Nothing else may write to the answers' pipe, so whatever a run prints goes to
stderr.
"""

from __future__ import annotations

import ctypes
import os
import pickle
import signal
import sys
import threading
import time
import traceback

from .pool import receive, send


def die_with(parent: int) -> None:
    """End when the process that started this one ends. Without it a sweep killed with
    SIGTERM (a job scheduler, ``kill``) leaves its workers computing runs whose results
    nobody collects. Linux: PR_SET_PDEATHSIG; elsewhere a thread that watches the parent."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        threading.Thread(target=_watch, args=(parent,), daemon=True).start()
    if os.getppid() != parent:  # the parent ended before prctl took hold
        os._exit(1)


def _watch(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(1.0)
    os._exit(1)


def portable(exc: BaseException) -> Exception:
    """``exc`` if it crosses a pipe intact, else a RuntimeError with its type and text."""
    try:
        pickle.loads(pickle.dumps(exc))
        return exc  # type: ignore[return-value]
    except Exception:
        return RuntimeError(f"{type(exc).__name__}: {exc}")


def main(argv: list[str]) -> int:
    if len(argv) != 1 or not argv[0].isdigit():
        sys.stderr.write("usage: python -m antnav.experiments.worker PARENT_PID (started by "
                         "antnav.sweep's local pool, not by hand)\n")
        return 2
    die_with(int(argv[0]))
    # Ctrl-C reaches the whole process group: the sweep stops its workers itself, so a
    # worker does not print a traceback of its own.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    requests = os.fdopen(os.dup(0), "rb", buffering=0)
    answers = os.fdopen(os.dup(1), "wb", buffering=0)
    os.dup2(2, 1)  # a print in a run lands on stderr, never inside an answer
    sys.stdout = sys.stderr

    from .runner import run_one  # after the guard: a mistaken start costs no imports

    while (spec := receive(requests)) is not None:
        try:
            _, wall, cpu = run_one(spec)
        except Exception as exc:
            send(answers, ("failed", portable(exc), traceback.format_exc()))
        else:
            send(answers, ("done", (wall, cpu)))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
