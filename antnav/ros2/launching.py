"""``launch.py --ros2``, ``--ros2-domain N``, ``--ros2-drive ID[,ID...]``, ``--ros2-distro``:
the flags and the processes they start. Imports nothing heavy (the launcher loads it for every
run)."""

from __future__ import annotations

import argparse
from importlib.util import find_spec
from typing import TYPE_CHECKING

from .conventions import Ros2Config
from .rmw import Distro

if TYPE_CHECKING:
    from antnav.launcher.options import LaunchOptions

PUBLISHER = "antnav.ros2.publisher"
DRIVE = "antnav.ros2.drive"


def robot_ids(text: str) -> frozenset[int]:
    """``1,3`` as robot ids; argparse's error otherwise."""
    try:
        found = frozenset(int(part) for part in text.split(",") if part.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: robot ids are integers, as 0,2,5") \
            from None
    if not found or min(found) < 0:
        raise argparse.ArgumentTypeError(f"{text!r}: give one or more robot ids >= 0")
    return found


def add_arguments(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("ROS 2 (rmw_zenoh; docs/ROS2.md)")
    g.add_argument("--ros2", action="store_true",
                   help="publish the run as ROS 2 topics in rmw_zenoh's format")
    g.add_argument("--ros2-domain", type=int, default=None, metavar="N",
                   help=f"ROS_DOMAIN_ID of those topics (default {Ros2Config.domain}; "
                        "implies --ros2)")
    g.add_argument("--ros2-drive", type=robot_ids, default=frozenset(), metavar="ID[,ID...]",
                   help="these robots take geometry_msgs/Twist on /robot_N/cmd_vel instead "
                        "of a brain (implies --ros2)")
    g.add_argument("--ros2-distro", choices=[d.value for d in Distro], default=None,
                   help="the ROS 2 distribution on the other side, whose rmw_zenoh's keys "
                        f"and tokens to write (default {Ros2Config.distro.value}; implies "
                        "--ros2; docs/ROS2.md's table)")
    g.add_argument("--ros2-attachment", choices=("compact", "labelled"), default=None,
                   help="rmw_zenoh's attachment: compact (the default) for Jazzy 0.2.4 and "
                        "later, Humble 0.1.2 and later, Kilted, Rolling; labelled for Jazzy "
                        "0.2.0-0.2.3 and Humble 0.1.0-0.1.1")
    g.add_argument("--ros2-connect", default=None, metavar="ENDPOINT",
                   help="publish on this Zenoh router of the ROS 2 side (rmw_zenohd) "
                        "instead of the world's hub")


def wanted(args: argparse.Namespace | LaunchOptions) -> bool:
    return bool(args.ros2 or args.ros2_domain is not None or args.ros2_drive
                or args.ros2_connect or args.ros2_attachment or args.ros2_distro)


def check_arguments(p: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    if not wanted(args):
        return
    if args.inprocess:
        p.error("--ros2 listens to the distributed run's messages: not with --inprocess")
    if getattr(args, "secure", False):
        p.error("--ros2 does not run with --secure yet (docs/ROS2.md, pitfalls)")
    if args.ros2_domain is not None and not 0 <= args.ros2_domain <= 232:
        p.error("--ros2-domain must lie in 0..232")
    robots = args.robots
    if args.ros2_drive and robots is not None and max(args.ros2_drive) >= robots > 0:
        p.error(f"--ros2-drive {','.join(map(str, sorted(args.ros2_drive)))}: the run has "
                f"robots 0..{robots - 1}")
    if find_spec("rosbags") is None or find_spec("xxhash") is None:
        p.error('--ros2 needs its extra: pip install -e ".[ros2]"')


def driven(args: argparse.Namespace | LaunchOptions) -> frozenset[int]:
    """The robot ids the launcher must not start a brain for."""
    return args.ros2_drive if wanted(args) else frozenset()


def start(args: argparse.Namespace | LaunchOptions, procs, connect: str, level: list[str],
          run_id: str, message) -> list:
    """The ROS 2 publisher (and the drive, with --ros2-drive), started like the viewer."""
    if not wanted(args):
        return []
    domain = Ros2Config.domain if args.ros2_domain is None else args.ros2_domain
    tick_s = 1.0 / args.realtime if args.realtime else Ros2Config.tick_s
    common = ["--connect", connect, "--domain", str(domain), "--tick-s", repr(tick_s),
              "--exit-on-finish", *level]
    if args.ros2_connect:
        common += ["--ros2-connect", args.ros2_connect]
    if args.ros2_attachment:
        common += ["--attachment", args.ros2_attachment]
    if args.ros2_distro:
        common += ["--distro", args.ros2_distro]
    drive = sorted(args.ros2_drive)
    # The listener publishes every robot's topics, the driven ones' too: one publisher each.
    started = [procs.start("ros2", PUBLISHER, *common)]
    where = args.ros2_connect or connect
    message(f"ROS 2: domain {domain} on {where} (docs/ROS2.md)")
    if drive:
        started.append(procs.start("ros2-drive", DRIVE, "--robots", ",".join(map(str, drive)),
                                   "--run", run_id, *common))
        message("ROS 2 drives " + ", ".join(f"/robot_{r}/cmd_vel" for r in drive)
                + " (the run waits for their first Twist)")
    return started
