"""Live progress: on a terminal one line rewritten in place (plain lines when piped), in a
Jupyter notebook a bar and that line in the cell's output, rewritten in place too."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Sequence
from html import escape
from typing import TextIO

from antnav.base.protocol import Missing

WIDTH = 79  # an 80-column terminal, with the cursor's column to spare: the line never wraps


def clock(seconds: float) -> str:
    """``m:ss`` (``h:mm:ss`` from an hour on)."""
    s = int(round(seconds))
    h, rest = divmod(s, 3600)
    return f"{h}:{rest // 60:02d}:{rest % 60:02d}" if h else f"{rest // 60}:{rest % 60:02d}"


def waiting_text(missing: Sequence[Missing]) -> str:
    """``waiting 0:23 for robot 1 (gone), robot 2``: whom a lockstep world's tick waits for
    (a Status's ``missing``), "" when it waits for no one."""
    if not missing:
        return ""
    who = ", ".join(f"robot {m.robot}" + ("" if m.present else " (gone)") for m in missing)
    return f"waiting {clock(max(m.seconds for m in missing))} for {who}"


def progress_line(tick: int, total: int, ticks_per_s: float, elapsed_s: float,
                  totals: dict, waiting: str = "") -> str:
    """``tick 1200/150000 1% 720/s 0:02 left 3:27 | capt 3 coll 41 mono 2 trails 0``,
    shortened to :data:`WIDTH` columns when the counts grow large; while the world waits for
    robots, ``waiting`` (:func:`waiting_text`) in place of the counts."""
    pct = 100.0 * tick / total if total else 100.0
    left = clock((total - tick) / ticks_per_s) if ticks_per_s > 0 else "?"
    count = totals.get
    line = (f"tick {tick}/{total} {pct:.0f}% {ticks_per_s:.0f}/s {clock(elapsed_s)} "
            f"left {left} |")
    if waiting:
        return f"{line} {waiting}"[:WIDTH]
    for name, key in (("capt", "captures"), ("coll", "collisions"), ("mono", "monotony"),
                      ("trails", "intact_trails")):
        more = f" {name} {count(key, 0)}"
        if len(line) + len(more) > WIDTH:
            break  # the counters that do not fit are left out, not cut in half
        line += more
    return line


class Progress:
    """The progress line on a stream: rewritten in place on a terminal, a plain line every
    few seconds when the stream is piped (CI, logs)."""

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

    def update(self, tick: int, ticks_per_s: float, totals: dict, force: bool = False,
               waiting: str = "") -> None:
        """Show the run at ``tick`` (at most every ``interval_s`` unless ``force``), and
        whom it waits for (``waiting``)."""
        now = time.monotonic()
        if self._started is None:
            self._started = now
        if not force and now - self._last < self.interval:
            return
        self._last = now
        line = progress_line(tick, self.total, ticks_per_s, now - self._started, totals,
                             waiting)
        if self.tty:
            self.stream.write("\r" + line.ljust(self._width))
            self._width = len(line)
        else:
            self.stream.write(line + "\n")
        self.stream.flush()

    def message(self, text: str) -> None:
        """A line of its own (a process restarted, a viewer's address) below the progress."""
        if self.tty and self._width:
            self.stream.write("\n")
            self._width = 0
        self.stream.write(text + "\n")
        self.stream.flush()

    def close(self) -> None:
        """The run is over: the cursor leaves the progress line."""
        if self.tty and self._width:
            self.stream.write("\n")
            self.stream.flush()
            self._width = 0


class Notebook:
    """Progress in a Jupyter notebook's output cell: a bar and the progress line, one
    display updated in place by its id (IPython's display; no widgets needed). What stderr
    shows a notebook is appended, never rewritten, hence this."""

    def __init__(self, total_ticks: int, interval_s: float = 0.5) -> None:
        from IPython.display import display

        self.total = total_ticks
        self.interval = interval_s
        self._last = 0.0
        self._started: float | None = None
        self._shown: tuple | None = None  # the last report: shown once more by close()
        self._handle = display(self._html(0, 0.0, 0.0, {}), display_id=True)

    def _html(self, tick: int, ticks_per_s: float, elapsed_s: float, totals: dict,
              waiting: str = ""):
        from IPython.display import HTML

        line = progress_line(tick, self.total, ticks_per_s, elapsed_s, totals, waiting)
        return HTML(f"<progress value='{tick}' max='{max(self.total, 1)}' "
                    f"style='width:40ex'></progress> <code>{escape(line)}</code>")

    def update(self, tick: int, ticks_per_s: float, totals: dict, force: bool = False,
               waiting: str = "") -> None:
        """Show the run at ``tick`` (at most every ``interval_s`` unless ``force``)."""
        now = time.monotonic()
        if self._started is None:
            self._started = now
        self._shown = (tick, ticks_per_s, now - self._started, dict(totals), waiting)
        if force or now - self._last >= self.interval:
            self._last = now
            self._handle.update(self._html(*self._shown))

    def message(self, text: str) -> None:
        """A line of its own, below the bar."""
        print(text, file=sys.stderr)

    def close(self) -> None:
        """The run is over: the bar shows its last report."""
        if self._shown is not None:
            self._handle.update(self._html(*self._shown))


class NotebookLines:
    """A text stream for a sweep's progress in a Jupyter notebook: its latest line ("[ 12/40]
    ... about 3:10 to go") is one display rewritten in place; any other line (a failed run,
    "resuming ...") also stays, on stderr. A sweep of 600 runs is then one line, not 600."""

    def __init__(self) -> None:
        from IPython.display import display

        self._partial = ""
        self._handle = display(self._html(""), display_id=True)

    @staticmethod
    def _html(line: str):
        from IPython.display import HTML

        return HTML(f"<code>{escape(line)}</code>")

    def write(self, text: str) -> int:
        """Take ``text``; each line it completes is shown."""
        *lines, self._partial = (self._partial + text).split("\n")
        for line in lines:
            self._handle.update(self._html(line))
            if not line.startswith("["):
                print(line, file=sys.stderr)
        return len(text)

    def flush(self) -> None:
        """Nothing to flush: each line is shown when it is complete."""


def in_notebook() -> bool:
    """Whether this process is a Jupyter kernel (IPython with a kernel, not IPython in a
    terminal), where the progress is a display rewritten in place."""
    ipython = sys.modules.get("IPython")
    if ipython is None:  # a kernel has imported IPython long before any run
        return False
    try:
        shell = ipython.get_ipython()
    except AttributeError:
        return False
    return shell is not None and getattr(shell, "kernel", None) is not None


class Silent:
    """No progress at all (``progress=False``)."""

    def update(self, tick: int, ticks_per_s: float, totals: dict, force: bool = False,
               waiting: str = "") -> None:
        """Nothing."""

    def message(self, text: str) -> None:
        """Nothing."""

    def close(self) -> None:
        """Nothing."""


class Callback(Silent):
    """Progress handed to a caller's function: ``fn(tick, total_ticks, totals)`` at every
    report (every ``status_every`` ticks in-process, every status of a distributed world)."""

    def __init__(self, fn: Callable[[int, int, dict], None], total_ticks: int) -> None:
        self.fn, self.total = fn, total_ticks

    def update(self, tick: int, ticks_per_s: float, totals: dict, force: bool = False,
               waiting: str = "") -> None:
        """``fn(tick, total_ticks, totals)``."""
        self.fn(tick, self.total, totals)


# What a caller may pass as ``progress``: True (the progress line on the stream), False
# (nothing), or a function of (tick, total_ticks, totals).
ProgressArg = bool | Callable[[int, int, dict], None]


def _isatty(stream: TextIO) -> bool:
    try:
        return stream.isatty()
    except (AttributeError, ValueError):
        return False


# What shows a run's progress (progress_for's answer).
Reporter = Progress | Notebook | Silent


def progress_for(progress: ProgressArg, total_ticks: int, stream: TextIO) -> Reporter:
    """The progress reporter ``progress`` asks for: with True, the line on ``stream`` (a
    terminal's or a log's), or the notebook's bar when this is a Jupyter kernel and the
    stream is not a terminal."""
    if progress is True:
        if not _isatty(stream) and in_notebook():
            return Notebook(total_ticks)
        return Progress(total_ticks, stream=stream)
    if progress is False or progress is None:
        return Silent()
    if callable(progress):
        return Callback(progress, total_ticks)
    raise TypeError(f"progress must be True, False or a function of (tick, total, totals), "
                    f"got {progress!r}")
