"""``python -m antnav.bridge``: bridge one robot's brain to a body (here, a simulated stand-in)."""

from __future__ import annotations

import argparse
import json
import logging
import signal
import sys
from dataclasses import asdict

import zenoh

from antnav.base import values
from antnav.base.console import Parser, add_log_level, checked, run_main, zenoh_reason
from antnav.base.protocol import Keys
from antnav.base.settings import DEFAULT, ProfileError, load_profile
from antnav.base.transport import open_session
from antnav.world.scenario import ScenarioError, free_start_poses, load_scenario

from .body import BodyBridge
from .simulated import simulated_robot


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = Parser(prog="python -m antnav.bridge", description=__doc__)
    p.add_argument("--listen", action="append", default=None,
                   help="endpoint the bridge listens on as the hub (default tcp/127.0.0.1:7447)")
    p.add_argument("--connect", action="append", default=None,
                   help="join an existing hub (router) instead")
    p.add_argument("--robot-id", type=int, default=0)
    p.add_argument("--scenario", default="fig6b",
                   help="where the targets are (and, for the simulated body, the arena)")
    p.add_argument("--ticks", type=int, default=10_000)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--pheromone", choices=("on", "off"), default="on")
    p.add_argument("--profile", default=DEFAULT, metavar="NAME|FILE",
                   help="the run's values (docs/CONFIG.md): the body's world rules, the "
                        "simulated body, and the brain config robots take (default %(default)s)")
    p.add_argument("--driver", choices=("simulated",), default="simulated",
                   help="the body; add yours in antnav/bridge/__main__.py (see docs/HIL.md)")
    p.add_argument("--act-timeout", type=float, default=1.0,
                   help="seconds to wait for the brain's command before coasting")
    p.add_argument("--namespace", default="")
    add_log_level(p, "WARNING")
    args = p.parse_args(argv)
    if args.robot_id < 0 or args.ticks < 1:
        p.error("--robot-id must be >= 0 and --ticks >= 1")
    checked(p, values.seed, args.seed, "--seed")
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    logging.basicConfig(level=args.log_level.upper(),
                        format="%(asctime)s bridge %(levelname)s %(message)s")
    try:
        scenario = load_scenario(args.scenario)
    except ScenarioError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    try:
        profile = load_profile(args.profile)
    except ProfileError as exc:
        print(f"error: --profile {exc}", file=sys.stderr)
        return 2
    # Your hardware goes here: a driver object with the methods of antnav.bridge.driver.Driver.
    start = free_start_poses(scenario, args.robot_id + 1, seed=args.seed)[args.robot_id]
    driver = simulated_robot(scenario, start, profile.body)
    listen = args.listen if args.listen or args.connect else ["tcp/127.0.0.1:7447"]
    try:
        session = open_session("router" if listen else "client", listen=listen,
                               connect=args.connect)
    except zenoh.ZError as exc:  # a busy port, or no hub to join
        where = ", ".join(listen or args.connect)
        print(f"error: the bridge cannot {'listen on' if listen else 'connect to'} {where}: "
              f"{zenoh_reason(exc)}", file=sys.stderr)
        return 2 if listen else 1
    with session:
        bridge = BodyBridge(session, driver, args.robot_id, scenario, ticks=args.ticks,
                            seed=args.seed, pheromone=args.pheromone == "on",
                            keys=Keys(args.namespace), act_timeout_s=args.act_timeout,
                            config=profile.world, run_config=profile.run_config())
        for sig in (signal.SIGTERM, signal.SIGINT):
            signal.signal(sig, lambda *_: bridge.stop_requested.set())
        stats = bridge.run()
    print(json.dumps(asdict(stats)))
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main, "bridge"))
