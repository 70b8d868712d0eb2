"""Ctrl-C during a run: the launcher's own handler for as long as the run goes on."""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable


def on_sigint(handler: Callable) -> Callable[[], None]:
    """Install ``handler`` for SIGINT (Ctrl-C) and return what puts the previous one back.
    Python lets only the main thread install handlers: elsewhere (a caller's thread) Ctrl-C
    keeps its meaning there, and this does nothing."""
    if threading.current_thread() is not threading.main_thread():
        return lambda: None
    previous = signal.signal(signal.SIGINT, handler)

    def restore() -> None:
        signal.signal(signal.SIGINT, previous)
    return restore
