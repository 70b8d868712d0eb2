"""What a process tells its user: one clear line per failure, the details in the logs.

Every entry point (``launch.py``, ``python -m antnav.world|robot|pheromone|viewer|bridge``) runs its
``main`` through :func:`run_main`: a failure nobody foresaw still ends in one ``error:`` line
and a non-zero exit, and its traceback goes to the log (a file, never the terminal).
"""

from __future__ import annotations

import argparse
import logging
import os
import re
import socket
import sys
import tempfile
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any, NoReturn, TypeVar

from .transport import PARENT_ENV, check_zid

LOG_LEVELS = ("DEBUG", "INFO", "WARNING", "ERROR", "CRITICAL")
T = TypeVar("T")

# zenoh's errors end with the place in its Rust sources that raised them
# (" at /root/.cargo/.../orchestrator.rs:388."): of no use to a user.
_RUST_LOCATION = re.compile(r"\s+at \S+\.rs:\d+\.?")


class Parser(argparse.ArgumentParser):
    """An argument parser whose every refusal is one ``error:`` line, as every other failure
    of a program is, naming how to see the options (argparse would print the usage first)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"error: {message} ({self.prog} --help lists the options)\n")


def checked(p: argparse.ArgumentParser, check: Callable[..., T], *args: Any) -> T:
    """``check(*args)`` (antnav.base.values: ``values.seed, args.seed, "--seed"``), its
    ValueError a refusal of the command line: with :class:`Parser`, one line and exit 2."""
    try:
        return check(*args)
    except ValueError as exc:
        p.error(str(exc))


def log_level(text: str) -> str:
    """argparse type for ``--log-level``: one of :data:`LOG_LEVELS`, any case."""
    level = text.upper()
    if level not in LOG_LEVELS:
        raise argparse.ArgumentTypeError(f"{text!r} is not one of {', '.join(LOG_LEVELS)}")
    return level


def zid(text: str) -> str:
    """argparse type for a zenoh id (``--recorder-zid``, ``--zid``)."""
    try:
        return check_zid(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_log_level(p: argparse.ArgumentParser, default: str) -> None:
    p.add_argument("--log-level", type=log_level, default=default, metavar="LEVEL",
                   help=f"{', '.join(LOG_LEVELS)} (default {default})")


def zenoh_reason(exc: BaseException) -> str:
    """A zenoh error's message without the Rust source location it carries."""
    return _RUST_LOCATION.sub("", str(exc)).strip().rstrip(".")


def endpoint_address(endpoint: str) -> tuple[str, int] | None:
    """(host, port) of ``proto/host:port``, or None when it is not of that shape."""
    _, _, address = endpoint.partition("/")
    host, _, port = address.split("#")[0].rpartition(":")
    if not host or not port.isdigit():
        return None
    return host.strip("[]"), int(port)


def port_accepts(endpoint: str, timeout_s: float = 1.0) -> bool | None:
    """Whether something accepts TCP connections at ``endpoint`` (None: cannot tell)."""
    address = endpoint_address(endpoint)
    if address is None:
        return None
    try:
        with socket.create_connection(address, timeout=timeout_s):
            return True
    except OSError:
        return False


def listening(endpoints: list[str]) -> bool:
    """Whether something accepts connections at any of ``endpoints`` now."""
    return any(port_accepts(e) for e in endpoints)


def no_world(endpoints: list[str], waited_s: float, credentials: Path | None,
             listened: bool = False) -> str:
    """The one line a client says when no world let it in within ``waited_s``: what was
    found at the address (``listened``: something did when the client began), and the
    likely causes."""
    where = ", ".join(endpoints)
    if not (listened or listening(endpoints)):
        return (f"no world at {where} after {waited_s:.0f} s: nothing listens there. Start "
                f"one (python launch.py --robots 0 --port PORT), or check the address")
    if credentials is None:
        return (f"the world at {where} did not let this process in within {waited_s:.0f} s: "
                f"a --secure world needs --credentials (OUT/security/robot-<id>.json of "
                f"launch.py --secure), or it is not an antnav world")
    tls = " or, on tls/, a certificate they do not trust;" if "tls/" in where else ""
    return (f"the world at {where} did not let this process in with the credentials in "
            f"{credentials} within {waited_s:.0f} s: another run's credentials (each --secure "
            f"run makes new ones),{tls} or a wrong file")


def _crash_log(prog: str) -> Path:
    return Path(tempfile.gettempdir()) / f"antnav-{prog}-{os.getpid()}.log"


def run_main(main: Callable[[], int], prog: str) -> int:
    """``main()``, with Ctrl-C ending quietly (130) and any unexpected exception ending in
    one line. A launcher's child (``ANTNAV_PARENT_PID`` set) has its stderr in its log file,
    so the traceback goes there; anywhere else it goes to a file the line names."""
    try:
        return main()
    except KeyboardInterrupt:
        return 130
    except Exception as exc:  # the last resort: one line, the traceback to a log
        logging.getLogger(prog).debug("unexpected failure", exc_info=True)
        text = "".join(traceback.format_exception(exc))
        if not os.environ.get(PARENT_ENV):
            path = _crash_log(prog)
            try:
                path.write_text(text)
                where = f"details in {path}"
            except OSError:
                where = "no log could be written"
        else:
            sys.stderr.write(text)
            where = "traceback above, in this log"
        reason = type(exc).__name__ + (f": {zenoh_reason(exc)}" if str(exc) else "")
        print(f"error: {prog} failed: {reason} ({where})", file=sys.stderr)
        return 1
