"""``python launch.py`` (and ``antnav run``): the command line of a swarm's run. It parses
the flags, plans the run (:func:`antnav.launcher.plan.plan_run`) and hands it to the engine
(:func:`antnav.launcher.execute.execute`), as ``antnav.run`` does from Python; every check
of a value is the plan's, so a bad one reads the same here and there."""

from __future__ import annotations

import argparse
import logging
import sys
from dataclasses import fields
from pathlib import Path

from antnav.base.console import Parser, add_log_level
from antnav.base.settings import DEFAULT, ProfileError
from antnav.base.settings.files import builtin_names
from antnav.ros2 import launching as ros2
from antnav.world.scenario import ScenarioError

from . import exposure
from .execute import execute
from .options import LaunchOptions
from .plan import LaunchError, plan_run


def parse_args(argv: list[str] | None = None, prog: str = "python launch.py"
               ) -> argparse.Namespace:
    p = Parser(prog=prog, description=__doc__)
    p.add_argument("--robots", type=int, default=None,
                   help="number of robot processes (default: the scenario's)")
    p.add_argument("--scenario", default="fig4",
                   help="built-in scenario (fig4, fig6a, fig6a-small-obstacle, fig6b) or a "
                        "scenario file")
    p.add_argument("--ticks", type=int, default=None,
                   help="ticks (iterations) to run (default: the scenario's)")
    p.add_argument("--seed", type=int, default=1, help="run seed (default 1)")
    p.add_argument("--profile", default=DEFAULT, metavar="NAME|FILE",
                   help="the reconstruction's values: a built-in profile ("
                        f"{', '.join(builtin_names())}) or a profile file (docs/CONFIG.md; "
                        "default %(default)s)")
    p.add_argument("--pheromone", choices=("on", "off"), default="on")
    p.add_argument("--out", type=Path, default=None,
                   help="results folder (default: a new folder under runs/)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace the run a --out folder holds (default: refuse it)")
    p.add_argument("--every", type=int, default=0, metavar="N",
                   help="write series.csv: each robot's pose, speed, current target and "
                        "counters every N ticks (default: none)")
    p.add_argument("--inprocess", action="store_true",
                   help="run every component in this process, without Zenoh")
    p.add_argument("--realtime", type=float, default=None, metavar="HZ",
                   help="tick at a fixed wall-clock rate, applying each robot's latest command "
                        "(default: lockstep)")
    p.add_argument("--checkpoint-every", type=int, default=LaunchOptions.checkpoint_every,
                   metavar="TICKS",
                   help="ticks between the world's checkpoints, from which a crashed world "
                        "is restarted (default 1000; 0: never)")
    p.add_argument("--presence-grace", type=float, default=None, metavar="S",
                   help="seconds a robot whose presence went may take to come back before it "
                        "is declared gone (python -m antnav.world --presence-grace; default: "
                        "lockstep keeps its seat for as long as it takes, real time 5)")
    p.add_argument("--tick-deadline", type=float, default=None, metavar="S",
                   help="lockstep: a robot silent for S seconds coasts for that tick "
                        "(python -m antnav.world --tick-deadline; default: wait for every act)")
    p.add_argument("--give-up-after", type=float, default=None, metavar="S",
                   help="end the run as partial (exit code 3) when a tick has waited S seconds "
                        "for a robot, and let robots give up on a world gone that long "
                        "(default: a lockstep run waits as long as it takes)")
    p.add_argument("--port", type=int, default=LaunchOptions.port,
                   help="loopback port the world listens on (default: a free one)")
    add_log_level(p, LaunchOptions.log_level)
    exposure.add_arguments(p)
    p.add_argument("--view", type=int, nargs="?", const=0, default=None, metavar="PORT",
                   help="watch the run in the browser (page on 127.0.0.1, port PORT or a "
                        "free one; docs/VIEWER.md)")
    p.add_argument("--record", type=Path, default=None, metavar="FILE.mcap",
                   help="record every message of the run to an MCAP file (docs/VIEWER.md)")
    ros2.add_arguments(p)
    args = p.parse_args(argv)
    exposure.check_arguments(p, args)
    ros2.check_arguments(p, args)
    if args.realtime is not None and (args.inprocess or not 0 < args.realtime <= 10_000):
        p.error("--realtime needs the distributed mode and a rate in (0, 10000] Hz")
    if args.presence_grace is not None and not 0 <= args.presence_grace < float("inf"):
        p.error("--presence-grace must be a finite number of seconds >= 0")
    if args.tick_deadline is not None and not 0 < args.tick_deadline < float("inf"):
        p.error("--tick-deadline must be a finite number of seconds > 0")
    if args.give_up_after is not None and not 0 < args.give_up_after < float("inf"):
        p.error("--give-up-after must be a finite number of seconds > 0")
    if args.checkpoint_every < 0:
        p.error("--checkpoint-every must be >= 0")
    if not 0 <= args.port <= 65535:
        p.error("--port must lie in 0..65535")
    if (args.view is not None or args.record is not None) and args.inprocess:
        p.error("--view and --record watch the distributed run's messages: not with --inprocess")
    if args.view is not None and not 0 <= args.view <= 65535:
        p.error("--view PORT must lie in 0..65535")
    if args.record is not None and args.record.suffix != ".mcap":
        p.error(f"--record {args.record}: the file name must end in .mcap")
    return args


def options_of(args: argparse.Namespace) -> LaunchOptions:
    """The distributed run's options from launch.py's flags."""
    return LaunchOptions(**{f.name: getattr(args, f.name) for f in fields(LaunchOptions)})


def main(argv: list[str] | None = None, prog: str = "python launch.py") -> int:
    """``python launch.py``, or ``antnav run`` (``prog``: how the usage names it)."""
    args = parse_args(argv, prog)
    logging.basicConfig(level=args.log_level,
                        format="%(asctime)s launch %(levelname)s %(message)s")
    try:
        plan = plan_run(scenario=args.scenario, profile=args.profile, robots=args.robots,
                        ticks=args.ticks, seed=args.seed, pheromone=args.pheromone == "on",
                        inprocess=args.inprocess, out=args.out, every=args.every,
                        auto_out=True, overwrite=args.overwrite, record=args.record)
    except ScenarioError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except ProfileError as exc:
        print(f"error: --profile {exc}", file=sys.stderr)
        return 2
    except LaunchError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return exc.code
    except (TypeError, ValueError) as exc:  # a value the plan refuses, named as a flag
        print(f"error: {exc}", file=sys.stderr)
        return 2
    try:
        code, _ = execute(options_of(args), plan)
    except LaunchError as exc:
        print(f"error: {exc}", file=sys.stderr)
        if exc.note:
            print(exc.note, file=sys.stderr)
        return exc.code
    return code


