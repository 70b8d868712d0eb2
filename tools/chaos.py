"""A chaos run: a swarm that keeps losing processes, and whether the run survives it.

    python tools/chaos.py --robots 5 --ticks 20000 --every 3 --store-kills 2

With ``--peer`` it instead runs one lockstep run with one bad, slow or noisy peer
(antnav.reliability.peers) and compares it with the clean in-process run of the seed:

    python tools/chaos.py --peer flood --seconds 10    # garbage on every key, >= 20 MB/s
    python tools/chaos.py --peer freeze --seconds 3    # robot 1 SIGSTOPped, then SIGCONTed
    python tools/chaos.py --peer bad-act               # a robot whose Acts are refused twice
    python tools/chaos.py --peer reads                 # reads for ticks out of order

Starts a distributed run (``antnav run``, as ``python launch.py``), then every few seconds
SIGKILLs a random robot process, which the launcher restarts (it replays its journal and
goes on from the tick it died in); the pheromone store is SIGKILLed ``--store-kills`` times
and the world ``--world-kills`` times (the launcher restarts them too).
At the end it prints what it did and what the run's summary says, and exits 0 when the run
completed.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from antnav.base import values
from antnav.base.console import Parser, checked
from antnav.base.transport import free_port
from antnav.launcher.distributed import MAX_RESTARTS
from antnav.launcher.processes import children_of, cmdline, program_of, robot_id_of
from antnav.reliability.launched import launch, ticks_done
from antnav.reliability.peer_runs import PEERS, peer_run


def parser() -> argparse.ArgumentParser:
    p = Parser(prog="python tools/chaos.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--robots", type=int, default=5)
    p.add_argument("--ticks", type=int, default=20_000)
    p.add_argument("--every", type=float, default=3.0, help="seconds between robot kills")
    p.add_argument("--store-kills", type=int, default=2)
    p.add_argument("--world-kills", type=int, default=0,
                   help="times the world is SIGKILLed (the launcher restarts it from its "
                        "checkpoint)")
    p.add_argument("--seed", type=int, default=1, help="seed of the run and of the chaos")
    p.add_argument("--out", type=Path,
                   default=Path(__file__).resolve().parents[1] / "runs" / "chaos")
    p.add_argument("--peer", choices=PEERS, default=None,
                   help="instead: one run with this misbehaving peer, against the clean run")
    p.add_argument("--seconds", type=float, default=None,
                   help="--peer flood: how long it floods (default 10); freeze: how long "
                        "robot 1 stays stopped (default 3)")
    p.add_argument("--rate", type=float, default=None, metavar="MB/S",
                   help="--peer flood: at most this many MB/s (default: as fast as it goes)")
    return p


def main(argv: list[str] | None = None) -> int:
    p = parser()
    args = p.parse_args(argv)
    checked(p, values.seed, args.seed, "--seed")
    if args.peer is None:
        return ChaosRun(args).run()
    if args.seconds is None:
        args.seconds = 3.0 if args.peer == "freeze" else 10.0
    if args.robots == p.get_default("robots"):
        args.robots = 3
    if args.ticks == p.get_default("ticks"):
        args.ticks = 6000 if args.peer == "flood" else 3000
    return peer_main(args)


def peer_main(args: argparse.Namespace) -> int:
    """One run with ``args.peer`` in it, its report printed; 0 when it changed nothing."""
    report = peer_run(args.peer, args.out, robots=args.robots, ticks=args.ticks,
                      seed=args.seed, seconds=args.seconds, rate_mb_s=args.rate)
    summary = report["summary"]
    print(f"--- {args.peer} report ---")
    for key in ("flood", "frozen", "answers", "refusals", "peer_seconds"):
        if key in report:
            print(f"{key}: {json.dumps(report[key], default=str)}")
    print(f"launcher exit {report['exit']}; ticks {summary['ticks']}/"
          f"{summary['ticks_requested']}, complete {summary['complete']}")
    print("departures seen by the world:", report["departures"] or "none")
    print("totals:", json.dumps(summary["totals"]))
    print("act refusals:", json.dumps(summary.get("act_refusals", {})))
    if "clean" in report:
        print("clean in-process totals:", json.dumps(report["clean"]["totals"]))
        print(f"same totals: {report['same_totals']}; same results (summary, events, field): "
              f"{report['same_results']}")
    ok = report["exit"] == 0 and summary["complete"] and report.get("same_results", True)
    return 0 if ok else 1


class ChaosRun:
    """A run whose robots, store and world are SIGKILLed on a schedule while it goes on."""

    def __init__(self, args: argparse.Namespace) -> None:
        self.args = args
        self.rng = random.Random(args.seed)
        self.endpoint = f"tcp/127.0.0.1:{free_port()}"
        self.out = args.out.resolve()
        ticks = args.ticks
        # The ticks at which the store and the world die (drawn in this order, store first).
        self.kill_at = {module: sorted(self.rng.uniform(0.2, 0.8) * ticks for _ in range(n))
                        for module, n in (("pheromone", args.store_kills),
                                          ("world", args.world_kills))}
        self.kills = {"robot": 0, "pheromone": 0, "world": 0}
        self.robot_kills: dict[int, int] = {}
        self.log: list[str] = []
        self.launcher_err = tempfile.TemporaryFile("w+")  # a pipe nobody reads would block it
        self.launch: subprocess.Popen | None = None
        self.started = 0.0

    def say(self, text: str) -> None:
        line = f"{time.monotonic() - self.started:7.1f} s  tick {ticks_done(self.out):>6}  {text}"
        self.log.append(line)
        print(line, flush=True)

    def robot_pids(self) -> dict[int, int]:
        pids = {}
        for pid in children_of(self.launch.pid):
            rid = robot_id_of(cmdline(pid))
            if rid is not None:
                pids[rid] = pid
        return pids

    def kill_services(self) -> None:
        """SIGKILL the store or the world once the run reaches its next scheduled tick."""
        for module, at in self.kill_at.items():
            if at and ticks_done(self.out) >= at[0]:
                for pid in children_of(self.launch.pid):
                    if program_of(cmdline(pid)) == module:  # none while it restarts
                        os.kill(pid, signal.SIGKILL)
                        at.pop(0)
                        self.kills[module] += 1
                        self.say(f"killed the {module} process (pid {pid})")
                        break

    def kill_robot(self) -> None:
        """SIGKILL a random robot, which the launcher restarts (at most MAX_RESTARTS times a
        robot, so a robot killed that often is spared)."""
        pids = {rid: pid for rid, pid in self.robot_pids().items()
                if self.robot_kills.get(rid, 0) < MAX_RESTARTS}
        if not pids:
            return
        rid = self.rng.choice(sorted(pids))
        os.kill(pids[rid], signal.SIGKILL)
        self.kills["robot"] += 1
        self.robot_kills[rid] = self.robot_kills.get(rid, 0) + 1
        self.say(f"killed robot {rid} (pid {pids[rid]})")

    def run(self) -> int:
        """The run with its kills, then the report; 0 when the run completed."""
        a = self.args
        self.launch = launch(["--robots", str(a.robots), "--ticks", str(a.ticks), "--seed",
                              str(a.seed), "--port", self.endpoint.rsplit(":", 1)[1],
                              "--out", str(self.out)], self.launcher_err)
        self.started = time.monotonic()
        next_kill = self.started + a.every
        try:
            while self.launch.poll() is None:
                time.sleep(0.1)
                now = time.monotonic()
                self.kill_services()
                if now >= next_kill:
                    next_kill = now + a.every
                    self.kill_robot()
            self.launcher_err.seek(0)
            err = self.launcher_err.read()
        finally:
            self.stop()
        return self.report(err, time.monotonic() - self.started)

    def stop(self) -> None:
        if self.launch.poll() is None:
            self.launch.kill()

    def report(self, err: str, wall: float) -> int:
        summary = json.loads((self.out / "summary.json").read_text())
        print("\n--- chaos report ---")
        print(f"launcher exit {self.launch.returncode}, {wall:.0f} s wall; "
              f"{self.kills['robot']} robot kills (each restarted by the launcher), "
              f"{self.kills['pheromone']} store kills, {self.kills['world']} world kills")
        print("launcher said:", *[line for line in err.replace("\r", "\n").splitlines()
                                  if line and not line.startswith("tick")], sep="\n  ")
        print(f"summary: ticks {summary['ticks']}/{summary['ticks_requested']}, complete "
              f"{summary['complete']}, robots {summary['robots']}, resumed from tick "
              f"{summary.get('resumed_from_tick', '-')}")
        print("totals:", json.dumps(summary["totals"]))
        print("ticks per robot:", [r["ticks"] for r in summary["per_robot"]])
        print("rejections:", json.dumps(summary.get("rejections", {})))
        (self.out / "chaos.log").write_text("\n".join(self.log) + "\n")
        return 0 if self.launch.returncode == 0 and summary["complete"] else 1


if __name__ == "__main__":
    sys.exit(main())
