"""Live progress on the terminal: one line rewritten in place (or plain lines when piped)."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import TextIO

WIDTH = 79  # an 80-column terminal, with the cursor's column to spare: the line never wraps


def clock(seconds: float) -> str:
    """``m:ss`` (``h:mm:ss`` from an hour on)."""
    s = int(round(seconds))
    h, rest = divmod(s, 3600)
    return f"{h}:{rest // 60:02d}:{rest % 60:02d}" if h else f"{rest // 60}:{rest % 60:02d}"


def progress_line(tick: int, total: int, ticks_per_s: float, elapsed_s: float,
                  totals: dict) -> str:
    """``tick 1200/150000 1% 720/s 0:02 left 3:27 | capt 3 coll 41 mono 2 trails 0``,
    shortened to :data:`WIDTH` columns when the counts grow large."""
    pct = 100.0 * tick / total if total else 100.0
    left = clock((total - tick) / ticks_per_s) if ticks_per_s > 0 else "?"
    count = totals.get
    line = (f"tick {tick}/{total} {pct:.0f}% {ticks_per_s:.0f}/s {clock(elapsed_s)} "
            f"left {left} |")
    for name, key in (("capt", "captures"), ("coll", "collisions"), ("mono", "monotony"),
                      ("trails", "intact_trails")):
        more = f" {name} {count(key, 0)}"
        if len(line) + len(more) > WIDTH:
            break  # the counters that do not fit are left out, not cut in half
        line += more
    return line


class Progress:
    def __init__(self, total_ticks: int, stream: TextIO = sys.stderr,
                 interval_s: float = 0.5) -> None:
        self.total = total_ticks
        self.stream = stream
        self.tty = stream.isatty()
        # Piped output (CI, logs) gets a line every few seconds, not a flood.
        self.interval = interval_s if self.tty else 5.0
        self._last = 0.0
        self._width = 0
        self._started: float | None = None  # the first report: the run's first tick

    def update(self, tick: int, ticks_per_s: float, totals: dict, force: bool = False) -> None:
        now = time.monotonic()
        if self._started is None:
            self._started = now
        if not force and now - self._last < self.interval:
            return
        self._last = now
        line = progress_line(tick, self.total, ticks_per_s, now - self._started, totals)
        if self.tty:
            self.stream.write("\r" + line.ljust(self._width))
            self._width = len(line)
        else:
            self.stream.write(line + "\n")
        self.stream.flush()

    def message(self, text: str) -> None:
        if self.tty and self._width:
            self.stream.write("\n")
            self._width = 0
        self.stream.write(text + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self.tty and self._width:
            self.stream.write("\n")
            self.stream.flush()
            self._width = 0


class Silent:
    """No progress at all (``progress=False``)."""

    def update(self, tick: int, ticks_per_s: float, totals: dict, force: bool = False) -> None:
        pass

    def message(self, text: str) -> None:
        pass

    def close(self) -> None:
        pass


class Callback(Silent):
    """Progress handed to a caller's function: ``fn(tick, total_ticks, totals)`` at every
    report (every ``status_every`` ticks in-process, every status of a distributed world)."""

    def __init__(self, fn: Callable[[int, int, dict], None], total_ticks: int) -> None:
        self.fn, self.total = fn, total_ticks

    def update(self, tick: int, ticks_per_s: float, totals: dict, force: bool = False) -> None:
        self.fn(tick, self.total, totals)


# What a caller may pass as ``progress``: True (the progress line on the stream), False
# (nothing), or a function of (tick, total_ticks, totals).
ProgressArg = bool | Callable[[int, int, dict], None]


def progress_for(progress: ProgressArg, total_ticks: int,
                 stream: TextIO) -> Progress | Silent:
    """The progress reporter ``progress`` asks for."""
    if progress is True:
        return Progress(total_ticks, stream=stream)
    if progress is False or progress is None:
        return Silent()
    if callable(progress):
        return Callback(progress, total_ticks)
    raise TypeError(f"progress must be True, False or a function of (tick, total, totals), "
                    f"got {progress!r}")
