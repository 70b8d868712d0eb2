"""``python -m antnav.router``: a Zenoh router and nothing else.

No zenoh router binary installs from the package registries (docs/ZENOH.md), but a Python
session opened in ``router`` mode routes for its clients. Run one per host in a multi-host
deployment: local robots connect to it, it connects to the world's host (docs/DEPLOY.md)::

    python -m antnav.router --listen tcp/127.0.0.1:7448 --connect tcp/10.0.0.1:7447

Exits 0 on SIGTERM or SIGINT, 1 when the session cannot be opened, 2 on a bad command line.
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import threading

from antnav.base.console import Parser, add_log_level, run_main, zenoh_reason
from antnav.base.transport import exit_with_parent, open_session

log = logging.getLogger("router")


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = Parser(prog="python -m antnav.router", description=__doc__,
               formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--listen", action="append", required=True, metavar="ENDPOINT",
                   help="endpoint local processes connect to, e.g. tcp/127.0.0.1:7448 "
                        "(repeatable)")
    p.add_argument("--connect", action="append", default=None, metavar="ENDPOINT",
                   help="another router (or the world) to link to (repeatable)")
    add_log_level(p, "INFO")
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    logging.basicConfig(level=args.log_level.upper(),
                        format="%(asctime)s router %(levelname)s %(message)s")
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    exit_with_parent(stop.set)
    try:
        session = open_session("router", listen=args.listen, connect=args.connect)
    except Exception as exc:  # zenoh.ZError and friends: a bad or busy endpoint
        print(f"error: cannot open a router on {', '.join(args.listen)}: {zenoh_reason(exc)}",
              file=sys.stderr)
        return 1
    with session:
        log.info("routing on %s%s", args.listen,
                 f", linked to {args.connect}" if args.connect else "")
        while not stop.wait(0.5):
            pass
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main, "router"))
