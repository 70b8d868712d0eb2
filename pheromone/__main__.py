"""``python -m antnav.pheromone``: run the pheromone store as its own process.

Example::

    python -m antnav.pheromone --connect tcp/127.0.0.1:7447 --width 1000 --height 800

Exits 0 on SIGTERM or SIGINT after closing its session; 2 on a bad command line or a
state folder that cannot be loaded; 1 when the session cannot be opened.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import signal
import sys
import threading
from pathlib import Path

from antnav.base.console import Parser, add_log_level, listening, no_world, run_main
from antnav.base.protocol import Keys
from antnav.base.security import STORE, load_credentials
from antnav.base.settings import ProfileError, config_from_dict, default_run_config
from antnav.base.settings.field_config import FieldConfig
from antnav.base.transport import (
    START_TIMEOUT_S,
    exit_with_parent,
    fetch_world_info,
    open_session,
    use_one_zenoh_thread,
    world_name,
)

from .field import PheromoneField
from .journal import FieldJournal, JournalError
from .store import PheromoneStore

log = logging.getLogger("pheromone")


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a positive finite number: {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    defaults = FieldConfig()
    p = Parser(prog="python -m antnav.pheromone",
               description="The antnav pheromone store (a Zenoh client).")
    p.add_argument("--connect", action="append", required=True, metavar="ENDPOINT",
                   help="Zenoh endpoint of the router, e.g. tcp/127.0.0.1:7447 (repeatable)")
    p.add_argument("--width", type=_positive, required=True, help="arena width, d.u.")
    p.add_argument("--height", type=_positive, required=True, help="arena height, d.u.")
    p.add_argument("--namespace", default="", help="run namespace (antnav/v1/<ns>/...)")
    p.add_argument("--credentials", type=Path, default=None, metavar="FILE",
                   help="the store's credentials for a secured world (launch.py --secure)")
    p.add_argument("--run-config", type=Path, default=None, metavar="FILE",
                   help="JSON whose 'pheromone' table gives every FieldConfig value, as "
                        "launch.py writes it (run_config.json); the flags below override it")
    # Flags default to None: "not given", so that they override --run-config only when given.
    p.add_argument("--cell-size", type=_positive, default=None,
                   help=f"cell side, d.u. (default {defaults.cell_size:g})")
    p.add_argument("--sigma-max", type=int, default=None,
                   help=f"maximum concentration (default {defaults.sigma_max}, paper)")
    p.add_argument("--evaporation-rate", type=float, default=None,
                   help="fraction lost per evaporation period, 0 = off (default, paper)")
    p.add_argument("--evaporation-every", type=int, default=None,
                   help=f"evaporation period, ticks (default {defaults.evaporation_every})")
    p.add_argument("--deposit-increment", choices=["cell", "point"], default=None,
                   help="+1 per cell a marking action covers, or per point of it "
                        f"(default {defaults.deposit_increment}; docs/CONFIG.md)")
    p.add_argument("--sense-radius", type=float, default=None,
                   help="the pheromone sensor reads the cells within this radius, d.u.; "
                        f"0 = the cell under the centre (default {defaults.sense_radius:g})")
    p.add_argument("--state-dir", type=Path, default=None,
                   help="folder where the field is persisted (snapshot + log); a store "
                        "started on a folder that holds a field resumes it (default: none)")
    p.add_argument("--rewind-every", type=int, default=0, metavar="TICKS",
                   help="the world's --checkpoint-every: keep the field of those ticks, so a "
                        "world resumed from its checkpoint finds the field of its tick "
                        "(launch.py gives it; 0: none)")
    p.add_argument("--run", default=None, metavar="RUN_ID",
                   help="serve only the world of this run (its id in world/info; launch.py "
                        "gives its own), so a store never joins another run's world")
    p.add_argument("--start-timeout", type=float, default=START_TIMEOUT_S,
                   help="seconds to wait for the hub (and, with --run, the world's answer)")
    add_log_level(p, "INFO")
    return p


def _field_config(args: argparse.Namespace) -> FieldConfig:
    values = default_run_config()["pheromone"]  # started by hand: the default profile's
    if args.run_config is not None:
        try:
            values = json.loads(args.run_config.read_text()).get("pheromone", {})
        except (OSError, ValueError, AttributeError) as exc:
            raise ValueError(f"--run-config {args.run_config}: {exc}") from None
    flags = {"cell_size": args.cell_size, "sigma_max": args.sigma_max,
             "evaporation_rate": args.evaporation_rate,
             "evaporation_every": args.evaporation_every,
             "deposit_increment": args.deposit_increment, "sense_radius": args.sense_radius}
    values = {**values, **{k: v for k, v in flags.items() if v is not None}}
    try:
        return config_from_dict(FieldConfig, values, str(args.run_config or "flags"),
                                "pheromone")
    except ProfileError as exc:
        raise ValueError(str(exc)) from None


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        config = _field_config(args)
        keys = Keys(args.namespace)
        field = PheromoneField(args.width, args.height, config)
        creds = load_credentials(args.credentials, STORE) if args.credentials else None
    except ValueError as exc:  # SecurityError is one too
        parser.error(str(exc))  # exits 2 with the message

    logging.basicConfig(level=args.log_level, stream=sys.stderr,
                        format="%(asctime)s %(name)s %(levelname)s %(message)s")
    stop = threading.Event()

    def on_signal(signum: int, _frame: object) -> None:
        log.info("received %s, stopping", signal.Signals(signum).name)
        stop.set()

    # Installed before the session opens, so a signal during start-up also ends cleanly.
    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    exit_with_parent(stop.set)  # started before the session opens: it may block connecting

    log.info("config %s, arena %g x %g, namespace %r", config.to_dict(), args.width,
             args.height, args.namespace)
    journal = None
    if args.state_dir is not None:
        journal = FieldJournal(args.state_dir, field)
        try:
            if journal.load():
                log.warning("resumed the field from %s: horizon %d, %d records replayed, "
                            "%d batches applied so far", args.state_dir, field.horizon,
                            journal.replayed, field.deposits_applied)
        except (JournalError, OSError) as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
    use_one_zenoh_thread()
    listened = listening(args.connect)  # a world that ends meanwhile was still there
    try:
        session = open_session("client", connect=args.connect,
                               settings=creds.zenoh_settings() if creds else None,
                               connect_timeout_s=args.start_timeout)
    except Exception as exc:  # zenoh.ZError and friends: nothing to serve without it
        log.debug("zenoh: %s", exc)
        reason = no_world(args.connect, args.start_timeout, args.credentials, listened)
        print(f"error: pheromone store: {reason}", file=sys.stderr)
        return 1
    with session:
        if args.run is not None:
            try:
                info = fetch_world_info(session, keys, args.start_timeout)
            except TimeoutError as exc:
                print(f"error: pheromone store: {exc}", file=sys.stderr)
                return 1
            if info.get("run") != args.run:
                print(f"error: pheromone store: the world at {', '.join(args.connect)} is "
                      f"{world_name(info)}, not run {args.run}", file=sys.stderr)
                return 1
        store = PheromoneStore(field, keys, journal=journal,
                               rewind_every=max(0, args.rewind_every))
        store.serve(session, stop)
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main, "pheromone"))
