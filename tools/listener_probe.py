"""What a passive listener costs a lockstep run: ticks per second with and without one.

    python tools/listener_probe.py                                  # the figures of RELIABILITY.md
    python tools/listener_probe.py --listener none --listener 'live:antnav/**' --rounds 5
    python tools/listener_probe.py --listener 'frozen:antnav/**' --window 25

How it measures and what each listener is: antnav.reliability.listeners. Prints, per
listener, the ticks per second (median over rounds and its range), the ratio to ``none`` and
the longest gap between two status messages (a stall); exits 0.
"""

from __future__ import annotations

import argparse
import json
import os
import sys

from antnav.base import values
from antnav.base.console import Parser, checked
from antnav.reliability.listeners import (
    DEFAULT_LISTENERS,
    FROZEN_LEASE_ENV,
    parse_listener,
    probe,
    summarize,
)


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog="python tools/listener_probe.py", description=__doc__,
               formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--listener", action="append", default=None, metavar="KIND:KEY",
                   help="none, live:KEY, slow:KEY or frozen:KEY (repeatable; default: "
                        + ", ".join(DEFAULT_LISTENERS) + ")")
    p.add_argument("--window", type=float, default=8.0, metavar="S",
                   help="seconds each listener is measured (default %(default)s)")
    p.add_argument("--rounds", type=int, default=3, help="default %(default)s")
    p.add_argument("--robots", type=int, default=3)
    p.add_argument("--scenario", default="fig6b")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--frozen-lease-ms", type=int, default=None, metavar="MS",
                   help="a frozen listener's link lease (default zenoh's 10 s)")
    p.add_argument("--json", action="store_true", help="print the rows and summary as JSON")
    args = p.parse_args(argv)
    checked(p, values.seed, args.seed, "--seed")
    if args.frozen_lease_ms:
        os.environ[FROZEN_LEASE_ENV] = str(args.frozen_lease_ms)  # listeners inherit it
    listeners = args.listener or list(DEFAULT_LISTENERS)
    try:
        for text in listeners:
            parse_listener(text)
    except ValueError as exc:
        p.error(str(exc))
    if args.window < 2 or args.rounds < 1:
        p.error("--window must be >= 2 s and --rounds >= 1")
    rows = probe(listeners, args.window, args.rounds, args.robots, args.scenario, args.seed)
    table = summarize(rows)
    if args.json:
        print(json.dumps({"rows": rows, "summary": table}, indent=2))
    else:
        print(f"\n{'listener':24s} {'ticks/s':>8s} {'range':>13s} {'vs none':>8s} "
              f"{'longest gap':>12s}")
        for t in table:
            lo, hi = t["range"]
            print(f"{t['listener']:24s} {t['ticks_per_s']:8.0f} {lo:6.0f}-{hi:<6.0f} "
                  f"{t['vs_none'] if t['vs_none'] is not None else '-':>8} "
                  f"{t['longest_gap_s']:10.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
