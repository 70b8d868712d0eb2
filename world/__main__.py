"""``python -m antnav.world``: run the world server."""

from __future__ import annotations

import argparse
import json
import logging
import math
import signal
import sys
import threading
from pathlib import Path

import zenoh

from antnav.base import values
from antnav.base.console import Parser, add_log_level, endpoint_address, run_main, zenoh_reason, zid
from antnav.base.protocol import Keys
from antnav.base.security import SecurityError, load_router_settings
from antnav.base.settings import ProfileError, default_run_config
from antnav.base.transport import (
    GAVE_UP,
    START_TIMEOUT_S,
    exit_with_parent,
    is_loopback,
    large_payload_qos,
    listener_qos,
    size_filters,
    use_one_zenoh_thread,
    zenoh_config,
)

from .checkpoint import CheckpointError
from .run_config import field_shape_of, world_config_of
from .scenario import ScenarioError, load_scenario, robot_count
from .server import REALTIME_GRACE_S, ServerOptions, WorldServer
from .sim import World
from .zenoh_link import ZenohLink


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = Parser(prog="python -m antnav.world", description=__doc__)
    p.add_argument("--listen", action="append", default=None,
                   help="Zenoh endpoint to listen on (default tcp/127.0.0.1:7447); repeatable")
    p.add_argument("--connect", action="append", default=None,
                   help="Zenoh endpoint of a router to connect to instead; repeatable")
    p.add_argument("--scenario", default="fig4", help="built-in name or scenario file")
    p.add_argument("--robots", type=int, default=None,
                   help="robots 0..N-1 the run waits for (default: the scenario's count)")
    p.add_argument("--ticks", type=int, default=None,
                   help="ticks to run (default: the scenario's)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--every", type=int, default=0, metavar="N",
                   help="write series.csv: each robot's pose, speed, target and counters "
                        "every N ticks (default 0: none)")
    p.add_argument("--pheromone", choices=("on", "off"), default="on")
    p.add_argument("--out", type=Path, default=None, help="folder for summary.json and events")
    p.add_argument("--run-config", type=Path, default=None,
                   help="JSON file with the configuration robots and store use (recorded)")
    p.add_argument("--realtime", type=float, default=None, metavar="HZ",
                   help="tick at this wall-clock rate with each robot's latest command "
                        "(default: lockstep)")
    p.add_argument("--checkpoint-every", type=int, default=ServerOptions.checkpoint_every,
                   metavar="TICKS", help="write a checkpoint, the logs and a partial "
                   "summary.json to --out every this many ticks (0: never; default %(default)s)")
    p.add_argument("--resume", action="store_true",
                   help="go on from the checkpoint in --out (a restarted world)")
    p.add_argument("--namespace", default="")
    p.add_argument("--security", type=Path, default=None, metavar="FILE",
                   help="the router's users, access control and TLS settings, as written by "
                        "launch.py --secure (docs/SECURITY.md)")
    p.add_argument("--wait-recorder", action="store_true",
                   help="tick 0 also waits for a recorder (python -m antnav.viewer --record)")
    p.add_argument("--recorder-zid", action="append", default=[], metavar="ZID",
                   type=zid, help="zenoh id of a recorder (python -m antnav.viewer --zid ZID; "
                   "launch.py --record gives both): the world waits for its link when it is "
                   "full, so it gets every message; any other listener's full link drops "
                   "what does not fit (docs/RELIABILITY.md; repeatable)")
    p.add_argument("--presence-grace", type=float, default=None,
                   metavar="S", help="seconds a robot whose presence went stays in the world "
                   "before it is declared gone; back within it, it never left (default: "
                   f"lockstep keeps its seat for as long as it takes, real time "
                   f"{REALTIME_GRACE_S:g} s; 0: at once)")
    p.add_argument("--give-up-after", type=float, default=None, metavar="S",
                   help="lockstep: end the run, as partial and with exit code "
                        f"{GAVE_UP}, when a tick has waited S seconds for its robots "
                        "(default: wait as long as it takes)")
    p.add_argument("--tick-deadline", type=float, default=None, metavar="S",
                   help="lockstep: a robot with no act after S seconds coasts for the tick and "
                        "misses it; summary.json then marks the run (default: wait for every "
                        "act, so the run depends only on its seed)")
    p.add_argument("--insecure", action="store_true",
                   help="allow --listen on a non-loopback address without --security: "
                        "anyone who reaches the port can drive any robot")
    p.add_argument("--start-timeout", type=float, default=START_TIMEOUT_S,
                   help="seconds to wait for the robots, store and recorder "
                        "(default %(default)g)")
    p.add_argument("--run-id", default=None,
                   help="this run's id in world/info (default: a new one; launch.py gives "
                        "its own, so only its processes join this world)")
    add_log_level(p, "INFO")
    args = p.parse_args(argv)
    for endpoint in args.listen or ():
        address = endpoint_address(endpoint)
        if address is None:
            p.error(f"--listen {endpoint!r} is not proto/host:port")
        if not is_loopback(address[0]) and args.security is None and not args.insecure:
            p.error(f"--listen {endpoint} exposes the world beyond this host: add --security "
                    f"(launch.py --secure writes one), or --insecure to accept that anyone "
                    f"who reaches the port can drive any robot")
    if args.checkpoint_every < 0:
        p.error("--checkpoint-every must be >= 0")
    if args.resume and args.out is None:
        p.error("--resume needs --out, the folder that holds the checkpoint")
    if args.presence_grace is not None and not (math.isfinite(args.presence_grace)
                                                and args.presence_grace >= 0):
        p.error("--presence-grace must be a finite number of seconds >= 0")
    if args.give_up_after is not None and not (math.isfinite(args.give_up_after)
                                               and args.give_up_after > 0):
        p.error("--give-up-after must be a finite number of seconds > 0")
    if args.tick_deadline is not None and not (math.isfinite(args.tick_deadline)
                                               and args.tick_deadline > 0):
        p.error("--tick-deadline must be a finite number of seconds > 0")
    if args.realtime is not None and not 0 < args.realtime <= 10_000:
        p.error("--realtime must lie in (0, 10000] ticks per second")
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    logging.basicConfig(level=args.log_level.upper(),
                        format="%(asctime)s world %(levelname)s %(message)s")
    try:
        scenario = load_scenario(args.scenario)
    except ScenarioError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    try:
        settings = load_router_settings(args.security) if args.security else None
    except SecurityError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    try:
        # Started by hand without one: the default profile, which robots then take from
        # world/info as they would from a launcher's run.
        run_config = json.loads(args.run_config.read_text()) if args.run_config \
            else default_run_config()
        if not isinstance(run_config, dict):
            raise ValueError("not a JSON object")
    except (OSError, ValueError) as exc:
        print(f"error: {args.run_config}: {exc}", file=sys.stderr)
        return 2
    try:
        # The world's own values, checked as the store and robots check theirs; what the file
        # leaves out takes the default profile's.
        where = str(args.run_config or "the default profile")
        world_config = world_config_of(run_config, where)
        field = field_shape_of(run_config, where)
    except ProfileError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    try:  # by the rules every entry point checks these with (antnav.base.values)
        seed = values.seed(args.seed, "--seed")
        every = values.integer("--every", args.every, minimum=0)
        ticks = values.optional_integer("--ticks", args.ticks, minimum=0)
        robots = robot_count(scenario, args.robots, seed=seed, radius=world_config.body.radius,
                             minimum=0, spell=values.FLAG)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    ticks = scenario.ticks if ticks is None else ticks
    options = ServerOptions(ticks=ticks, expected_robots=list(range(robots)),
                            pheromone=args.pheromone == "on", out=args.out,
                            run_config=run_config, field=field,
                            start_timeout_s=args.start_timeout,
                            realtime_hz=args.realtime, checkpoint_every=args.checkpoint_every,
                            resume=args.resume, wait_recorder=args.wait_recorder,
                            run_id=args.run_id,
                            presence_grace_s=args.presence_grace,
                            tick_deadline_s=args.tick_deadline,
                            give_up_after_s=args.give_up_after)
    listen = args.listen if args.listen or args.connect else ["tcp/127.0.0.1:7447"]
    stop_requested = threading.Event()
    # From the start: a stop during start-up (compiling) still ends in results, not a kill.
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop_requested.set())
    exit_with_parent(stop_requested.set)
    conf = zenoh_config("router" if listen else "client", listen=listen, connect=args.connect,
                        settings=settings)
    # Oversize payloads on the run's keys are dropped as they come in (Keys.size_limits).
    conf.insert_json5("low_pass_filter",
                      json.dumps(size_filters(Keys(args.namespace).size_limits())))
    # What the hub sends on is waited for only on a recorder's link; any other listener's
    # full link drops what does not fit (antnav.base.transport.listener_qos). Only a hub routes.
    conf.insert_json5("qos/network", json.dumps(
        large_payload_qos() + (listener_qos(args.recorder_zid) if listen else [])))
    if args.wait_recorder or args.recorder_zid:
        # A recorder takes every message at zenoh's own pace: 16 batches instead of 2 ride
        # out a recorder descheduled for a few ms on a busy machine (2 lost a status now and
        # then, measured), so the world seldom waits for it.
        conf.insert_json5("transport/link/tx/queue/size/data", "16")
    # The lockstep messages (Sense, Act, world/tick) go at their own priority,
    # each express, so one batch apiece: room for 16 on every link (a secured recorded run
    # lost a tick's two Senses with 2, on a busy machine; a robot's or the store's link holds
    # one or two a tick, so a full one is only ever a listener's). Batches are allocated
    # when used: an idle queue costs nothing.
    conf.insert_json5("transport/link/tx/queue/size/interactive_high", "16")
    if not listen:
        # A world that is a client of another router routes for nobody: one zenoh thread
        # costs it ~20 % less CPU per tick (docs/PERFORMANCE.md). A hub keeps zenoh's own
        # runtimes: closing the link of a listener that stopped reading blocks the closing
        # thread for up to zenoh's 10 s TCP linger, on one thread every robot's link with it
        # (measured: a SIGSTOPped `antnav/**` listener stalled the run for 10 s at its lease
        # and the robots' leases lapsed; docs/RELIABILITY.md, "A listener").
        use_one_zenoh_thread()
    try:
        session = zenoh.open(conf)
    except zenoh.ZError as exc:  # a busy port, most often: another world listens there
        where, reason = ", ".join(listen or args.connect), zenoh_reason(exc)
        hint = "; another run may be using it: pick another port" if "in use" in reason else ""
        print(f"error: the world cannot {'listen on' if listen else 'connect to'} {where}: "
              f"{reason}{hint}", file=sys.stderr)
        return 2
    with session:
        # Listening first, compiling second: the kernels' first compilation (an empty numba
        # cache) takes seconds, during which robots can already connect.
        # copyable: its checkpoints carry the physics log, so a resumed world replays the
        # space it had (16 bytes per robot and tick; world/checkpoint.py).
        world = World(scenario, world_config, seed=seed, series_every=every, copyable=True)
        link = ZenohLink(session, Keys(args.namespace), wait_recorder=args.wait_recorder)
        try:
            server = WorldServer(link, world, options, stop_requested)
        except CheckpointError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        try:
            server.run()
        except TimeoutError as exc:
            print(f"error: {exc}: are they running, and pointed at this world? (launch.py "
                  f"logs its own in OUT/logs)", file=sys.stderr)
            return 1
        except CheckpointError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        finally:
            server.close()
    if server.gave_up is not None:
        print(f"error: gave up at tick {server.gave_up['tick']}: waited "
              f"{server.gave_up['after_s']:g} s for robots {server.gave_up['waiting_for']} "
              f"(--give-up-after); the results written are partial", file=sys.stderr)
        return GAVE_UP
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main, "world"))
