"""``python -m antnav.robot``: one robot's navigation system, attached to a world over Zenoh."""

from __future__ import annotations

import argparse
import logging
import signal
import sys
from pathlib import Path

import zenoh

from antnav.base.console import Parser, add_log_level, listening, no_world, run_main
from antnav.base.protocol import Keys
from antnav.base.security import ROBOT, SecurityError, load_credentials
from antnav.base.settings.checks import ProfileError
from antnav.base.transport import (
    GAVE_UP,
    START_TIMEOUT_S,
    exit_with_parent,
    fetch_world_info,
    open_session,
    use_one_zenoh_thread,
    world_name,
)

from .controller import ControllerFactory
from .node import WORLD_PATIENCE_S, RobotNode, request_id
from .persistence import CheckpointError


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = Parser(prog="python -m antnav.robot", description=__doc__)
    p.add_argument("--connect", action="append", required=True,
                   help="Zenoh endpoint of the world, e.g. tcp/127.0.0.1:7447; repeatable")
    p.add_argument("--id", type=int, default=None,
                   help="this robot's id (>= 0); by default the world hands out a free one")
    p.add_argument("--namespace", default=None, help="run namespace (default: none, or the "
                   "credentials file's)")
    p.add_argument("--credentials", type=Path, default=None, metavar="FILE",
                   help="this robot's credentials for a secured world (written by launch.py "
                        "--secure); they fix its id")
    p.add_argument("--start-timeout", type=float, default=START_TIMEOUT_S,
                   help="seconds to wait for the world to let this robot in and answer; "
                        "then it gives up with the likely cause (default %(default)g)")
    p.add_argument("--run", default=None, metavar="RUN_ID",
                   help="join only the world of this run (its id in world/info; launch.py "
                        "gives it to its own robots)")
    p.add_argument("--checkpoint-dir", type=Path, default=Path("runs/robots"),
                   help="where the robot keeps its rule base (robot-<id>.json); a robot that "
                        "comes back with the same id resumes from it (default runs/robots)")
    p.add_argument("--no-checkpoint", action="store_true", help="neither load nor save one")
    p.add_argument("--give-up-after", type=float, default=None, metavar="S",
                   help=f"give up (exit code {GAVE_UP}) on a world gone for S seconds "
                        "(default: wait as long as it takes for a lockstep world, "
                        f"{WORLD_PATIENCE_S:g} s for a real-time one)")
    p.add_argument("--think-ms", type=float, default=0.0,
                   help="an artificial delay per decision, to emulate a slow robot (testing)")
    add_log_level(p, "WARNING")
    args = p.parse_args(argv)
    if args.start_timeout <= 0:
        p.error("--start-timeout must be > 0")
    if args.id is not None and args.id < 0:
        p.error("--id must be >= 0")
    if args.give_up_after is not None and not 0 < args.give_up_after < float("inf"):
        p.error("--give-up-after must be a finite number of seconds > 0")
    if args.think_ms < 0:
        p.error("--think-ms must be >= 0")
    return args


def main(argv: list[str] | None = None, controller: ControllerFactory | None = None) -> int:
    """The robot process; ``controller``: a controller factory of your own in place of the
    LCS brain (:func:`antnav.serve`)."""
    args = parse_args(argv)
    logging.basicConfig(level=args.log_level.upper(),
                        format="%(asctime)s robot %(levelname)s %(message)s")
    log = logging.getLogger("robot")
    try:
        creds = load_credentials(args.credentials, ROBOT) if args.credentials else None
    except SecurityError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if creds is not None:
        if args.id is not None and args.id != creds.robot:
            print(f"error: --id {args.id} but {args.credentials} is robot {creds.robot}'s",
                  file=sys.stderr)
            return 2
        if args.namespace is not None and args.namespace != creds.namespace:
            print(f"error: --namespace {args.namespace!r} but {args.credentials} is for "
                  f"namespace {creds.namespace!r}", file=sys.stderr)
            return 2
        args.id, args.namespace = creds.robot, creds.namespace
    running: dict[str, RobotNode] = {}
    # Watch the launcher from the start: connecting to a hub that died can block.
    exit_with_parent(lambda: running["node"].stop() if "node" in running else None)
    use_one_zenoh_thread()
    listened = listening(args.connect)  # a world that ends meanwhile was still there
    try:
        session = open_session("client", connect=args.connect,
                               settings=creds.zenoh_settings() if creds else None,
                               connect_timeout_s=args.start_timeout)
    except zenoh.ZError as exc:
        log.debug("zenoh: %s", exc)
        reason = no_world(args.connect, args.start_timeout, args.credentials, listened)
        print(f"error: {reason}", file=sys.stderr)
        return 1
    where = ", ".join(args.connect)
    try:
        with session:
            keys = Keys(args.namespace or "")
            try:
                info = fetch_world_info(session, keys, args.start_timeout)
            except TimeoutError:
                print(f"error: connected to {where}, but no world answered within "
                      f"{args.start_timeout:g} s: a router with no world behind it, or a "
                      f"world in another --namespace?", file=sys.stderr)
                return 1
            if args.run is not None and info.get("run") != args.run:
                print(f"error: the world at {where} is {world_name(info)}, not run "
                      f"{args.run}: another run is using this address", file=sys.stderr)
                return 1
            rid = args.id if args.id is not None else request_id(session, keys,
                                                                  args.start_timeout)
            print(f"robot {rid}: joined {world_name(info)} at {where}", file=sys.stderr,
                  flush=True)
            node = RobotNode(session, rid, keys, info=info,
                             start_timeout_s=args.start_timeout,
                             checkpoint_dir=None if args.no_checkpoint else args.checkpoint_dir,
                             think_s=args.think_ms / 1000.0,
                             give_up_s=args.give_up_after, controller=controller)
            running["node"] = node
            for sig in (signal.SIGTERM, signal.SIGINT):
                signal.signal(sig, lambda *_: node.stop())
            node.run()
    except (TimeoutError, CheckpointError) as exc:
        print(f"error: robot: {exc}", file=sys.stderr)
        return 1
    except ProfileError as exc:  # the world's run config holds values this robot refuses
        log.error("%s", exc)
        return 2
    except KeyboardInterrupt:
        return 0
    if node.gave_up:
        print(f"error: robot {rid}: the world did not come back in "
              f"{node.world_patience_s:g} s; gave up", file=sys.stderr)
        return GAVE_UP
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main, "robot"))
