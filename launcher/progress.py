"""Live progress on the terminal: one line rewritten in place (or plain lines when piped)."""

from __future__ import annotations

import sys
import time
from typing import TextIO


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

    def update(self, tick: int, ticks_per_s: float, totals: dict, force: bool = False) -> None:
        now = time.monotonic()
        if not force and now - self._last < self.interval:
            return
        self._last = now
        pct = 100.0 * tick / self.total if self.total else 100.0
        count = totals.get
        line = (f"tick {tick:>7}/{self.total} ({pct:5.1f}%)  {ticks_per_s:8.1f} ticks/s  "
                f"captures {count('captures', 0):>5}  collisions {count('collisions', 0):>5}  "
                f"monotony {count('monotony', 0):>4}  intact {count('intact_trails', 0):>4}")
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
