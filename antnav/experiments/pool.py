"""The local pool of a sweep: worker processes started as ``python -m antnav.experiments.worker``.

Each worker is a fresh interpreter that imports antnav and nothing of the caller. No copy of
the caller's process runs Python (subprocess execs the interpreter at once, so what the caller
has opened, a Zenoh session among them, stays its own), and the caller's script is not
imported again (multiprocessing's spawn runs the main script again in every worker as
``__mp_main__``, so a sweep from a script without an ``if __name__ == "__main__":`` guard ran
the whole script once per worker and then broke the pool). A worker takes one
:class:`~antnav.experiments.runner.RunSpec` at a time on its stdin and answers on its stdout,
each message a pickle with its length in front; it computes the run with the same
:func:`~antnav.experiments.runner.run_one` as before, so the results are the same to the
last digit.

A worker ends with the sweep: when its stdin closes (the sweep is done), when the sweep stops
it (an error, Ctrl-C), and when the sweep's process dies (``PR_SET_PDEATHSIG`` on Linux,
elsewhere a watch on its parent).
"""

from __future__ import annotations

import contextlib
import os
import pickle
import queue
import struct
import subprocess
import sys
import threading
from collections.abc import Generator
from typing import IO, Any, Protocol, TypeVar


class Job(Protocol):
    """What the pool hands a worker (a run's spec): picklable, with a label for errors."""

    @property
    def label(self) -> str: ...


J = TypeVar("J", bound=Job)

WORKER_MODULE = "antnav.experiments.worker"
_HEADER = struct.Struct("!Q")  # a message's length in bytes, before its pickle
STOP_S = 5.0  # how long a stopped worker gets to end before it is killed


class WorkerError(RuntimeError):
    """A worker process ended before it answered (killed, out of memory, a crash)."""


def send(stream: IO[bytes], message: Any) -> None:
    """One message: its length, then its pickle."""
    data = pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL)
    stream.write(_HEADER.pack(len(data)) + data)
    stream.flush()


def receive(stream: IO[bytes]) -> Any:
    """The next message, or None when the other end has closed the pipe."""
    header = _read_exactly(stream, _HEADER.size)
    if header is None:
        return None
    body = _read_exactly(stream, _HEADER.unpack(header)[0])
    if body is None:
        return None
    return pickle.loads(body)


def _read_exactly(stream: IO[bytes], n: int) -> bytes | None:
    chunks, left = [], n
    while left:
        chunk = stream.read(left)
        if not chunk:
            return None
        chunks.append(chunk)
        left -= len(chunk)
    return b"".join(chunks)


class _Worker:
    """One worker process and the thread that reads its answers into the pool's queue."""

    def __init__(self, answers: queue.Queue) -> None:
        # -P: the caller's folder is not put on the worker's path, so a robot.py or
        # antnav.py beside the caller's script shadows nothing. stderr is the caller's: a
        # run's warnings and a worker's crash show where the sweep's own would.
        self.proc = subprocess.Popen(
            [sys.executable, "-P", "-m", WORKER_MODULE, str(os.getpid())],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, bufsize=0)
        assert self.proc.stdin is not None and self.proc.stdout is not None  # both PIPE
        self.stdin, self.stdout = self.proc.stdin, self.proc.stdout
        self.spec: Job | None = None
        self._reader = threading.Thread(target=self._read, args=(answers,), daemon=True,
                                        name=f"antnav-pool-{self.proc.pid}")
        self._reader.start()

    def _read(self, answers: queue.Queue) -> None:
        while True:
            try:
                message = receive(self.stdout)
            except Exception as exc:  # a garbled answer: the worker is of no more use
                message = ("lost", f"{type(exc).__name__}: {exc}")
            answers.put((self, message))
            if message is None or message[0] == "lost":
                return

    def give(self, spec: Job) -> None:
        self.spec = spec
        try:
            send(self.stdin, spec)
        except OSError:  # it has just died: its reader reports the end, which fails the run
            pass

    def finish(self) -> None:
        """No more runs: the worker ends at the end of its stdin."""
        with contextlib.suppress(OSError):
            self.stdin.close()
        self._end(terminate=False)

    def stop(self) -> None:
        """End now, in the middle of a run if need be."""
        with contextlib.suppress(OSError):
            self.stdin.close()
        self._end(terminate=True)

    def _end(self, terminate: bool) -> None:
        if terminate and self.proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                self.proc.terminate()
        try:
            self.proc.wait(timeout=STOP_S)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        with contextlib.suppress(OSError):
            self.stdout.close()


def local_pool(todo: list[J], jobs: int) -> Generator[tuple[J, Any], None, None]:
    """Run ``todo`` on ``jobs`` worker processes (fewer when there are fewer runs), handing
    out the runs in their order; yield each run's spec and (wall s, CPU s) or its exception as
    it finishes. A worker that dies fails its run with :class:`WorkerError` and another takes
    its place. Closing the iterator early (an error, Ctrl-C) stops every worker at once."""
    answers: queue.Queue = queue.Queue()
    waiting = list(reversed(todo))  # popped from the end: todo's order
    workers: list[_Worker] = []
    try:
        # Started from the caller's thread, the one PR_SET_PDEATHSIG watches (it fires when
        # the thread that started the worker ends), and the one that outlives the sweep.
        for _ in range(min(jobs, len(todo))):
            worker = _Worker(answers)
            workers.append(worker)
            worker.give(waiting.pop())
        busy = len(workers)
        while busy:
            worker, message = answers.get()
            spec = worker.spec
            worker.spec = None
            if spec is None:  # an idle worker ended (killed between runs): nothing was lost
                workers.remove(worker)
                worker.stop()
                continue
            if message is None or message[0] == "lost":
                why = "its answer was unreadable: " + message[1] if message else \
                    _exit_reason(worker.proc.wait())
                outcome: Any = WorkerError(f"the worker computing {spec.label} {why}")
                workers.remove(worker)
                worker.stop()
                busy -= 1
                if waiting:  # its replacement takes the next run
                    worker = _Worker(answers)
                    workers.append(worker)
                    worker.give(waiting.pop())
                    busy += 1
            else:
                outcome = message[1] if message[0] == "done" else _failure(message)
                if waiting:  # the next run starts before this one's result is handled
                    worker.give(waiting.pop())
                else:
                    busy -= 1
            yield spec, outcome
        for worker in workers:
            worker.finish()
        workers.clear()
    finally:
        for worker in workers:
            worker.stop()


def _failure(message: tuple) -> Exception:
    """The exception a run raised in its worker, with the worker's traceback as a note."""
    _, exc, trace = message
    exc.add_note(f"raised in a sweep worker:\n{trace.rstrip()}")
    return exc


def _exit_reason(code: int) -> str:
    if code < 0:
        return f"was killed by signal {-code}"
    return f"ended with exit code {code} (its error, if any, is on stderr above)"
