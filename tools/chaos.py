"""A chaos run: a swarm that keeps losing processes, and whether the run survives it.

    python tools/chaos.py --robots 5 --ticks 20000 --every 3 --store-kills 2

With ``--peer`` it instead runs one lockstep run with one bad, slow or noisy peer
(tools/peers.py) and compares it with the clean in-process run of the seed:

    python tools/chaos.py --peer flood --seconds 10    # garbage on every key, >= 20 MB/s
    python tools/chaos.py --peer freeze --seconds 3    # robot 1 SIGSTOPped, then SIGCONTed
    python tools/chaos.py --peer bad-act               # a robot whose Acts are refused twice
    python tools/chaos.py --peer reads                 # reads for ticks out of order

Starts ``launch.py``, then every few seconds SIGKILLs a random robot process and starts it
again (it rejoins with its checkpointed rule base); the pheromone store is SIGKILLed
``--store-kills`` times and the world ``--world-kills`` times (launch.py restarts both).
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

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from antnav.base.protocol import Keys  # noqa: E402
from antnav.base.transport import free_port, open_session  # noqa: E402
from antnav.launcher.processes import (  # noqa: E402
    children_of,
    cmdline,
    program_of,
    robot_id_of,
)
from antnav.world.results import FIELD_FILE, comparable  # noqa: E402
from tools.peers import BadActor, Flooder, TickReader, freeze  # noqa: E402

PEERS = ("flood", "freeze", "bad-act", "reads")


def _launch(args: list[str], err) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.Popen([sys.executable, str(ROOT / "launch.py"), *args], cwd=ROOT,
                            env=env, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                            stderr=err, text=True)


def _wait(predicate, timeout: float, proc: subprocess.Popen) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        if predicate():
            return True
        time.sleep(0.05)
    return False


def _robot_pid(launcher: int, robot: int) -> int:
    for pid in children_of(launcher):
        cl = cmdline(pid)
        if robot_id_of(cl) == robot:
            return pid
    raise RuntimeError(f"no process for robot {robot}")


def _results(out: Path) -> tuple[dict, str, str]:
    return (json.loads((out / "summary.json").read_text()), (out / "events.csv").read_text(),
            (out / FIELD_FILE).read_text())


def peer_run(peer: str, out: Path, robots: int = 3, ticks: int = 3000, seed: int = 5,
             seconds: float = 10.0, extra: tuple[str, ...] = (), timeout: float = 180.0,
             rate_mb_s: float | None = None) -> dict:
    """One distributed lockstep run with ``peer`` misbehaving in it, and (but for bad-act,
    whose extra robot changes the run) the clean in-process run of the seed. Returns what
    happened: the summaries, whether the results are equal, the world's log, the peer."""
    out = Path(out).resolve()
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    common = ["--robots", str(robots), "--ticks", str(ticks), "--seed", str(seed),
              "--scenario", "fig6b"]
    report: dict = {"peer": peer}
    err = tempfile.TemporaryFile("w+")
    dist = out / "dist"
    launch = _launch([*common, "--port", str(port), "--out", str(dist),
                      "--checkpoint-every", "100", *extra], err)
    thing = None
    try:
        if not _wait(lambda: ticks_done(dist) >= 100, 60, launch):
            raise RuntimeError("the run did not reach tick 100")
        started = time.monotonic()
        if peer == "flood":
            thing = Flooder(endpoint, Keys(), range(robots + 1), seconds, rate_mb_s=rate_mb_s)
            first = ticks_done(dist)
            thing.start()
            thing.join(seconds + 30)
            report["flood"] = {"seconds": round(thing.elapsed, 2), "puts": thing.puts,
                               "queries": thing.queries,
                               "megabytes": round(thing.sent_bytes / 1e6, 1),
                               "mb_per_s": round(thing.rate_mb_s, 1),
                               # checkpointed ticks (every 100) as it began and ended
                               "ticks_during": [first, ticks_done(dist)]}
        elif peer == "freeze":
            pid = _robot_pid(launch.pid, 1)
            freeze(pid, seconds)
            report["frozen"] = {"pid": pid, "seconds": seconds}
        elif peer == "bad-act":
            thing = BadActor(endpoint, Keys(), robots)
            thing.start()
        elif peer == "reads":
            with open_session("client", connect=[endpoint]) as session:
                thing = TickReader(session, Keys())
                thing.out_of_order(ticks_done(dist))
            report["answers"] = thing.answers
        else:
            raise ValueError(f"no such peer {peer!r}: one of {PEERS}")
        report["peer_seconds"] = round(time.monotonic() - started, 2)
        launch.wait(timeout=timeout)
        if thing is not None and peer == "bad-act":
            thing.join(10)
            report["refusals"] = [(r.reason, r.detail) for r in thing.refusals]
    finally:
        if launch.poll() is None:
            launch.kill()
            launch.wait()
        for pid in children_of(launch.pid):
            os.kill(pid, signal.SIGKILL)
    err.seek(0)
    report["exit"] = launch.returncode
    report["launcher_err"] = err.read()
    report["world_log"] = (dist / "logs" / "world.log").read_text()
    report["summary"], events, field = _results(dist)
    if peer != "bad-act":
        clean = out / "clean"
        ref = _launch([*common, "--inprocess", "--out", str(clean)], subprocess.DEVNULL)
        ref.wait(timeout=timeout)
        report["clean"], clean_events, clean_field = _results(clean)
        report["same_totals"] = report["summary"]["totals"] == report["clean"]["totals"]
        report["same_results"] = (comparable(report["summary"]) == comparable(report["clean"])
                                  and events == clean_events and field == clean_field)
    report["departures"] = [line for line in report["world_log"].splitlines()
                            if " left at tick" in line or "presence went" in line]
    return report


def peer_main(args: argparse.Namespace) -> int:
    report = peer_run(args.peer, args.out, robots=args.robots, ticks=args.ticks,
                      seed=args.seed, seconds=args.seconds, rate_mb_s=args.rate)
    summary = report["summary"]
    print(f"--- {args.peer} report ---")
    for key in ("flood", "frozen", "answers", "refusals", "peer_seconds"):
        if key in report:
            print(f"{key}: {json.dumps(report[key], default=str)}")
    print(f"launch.py exit {report['exit']}; ticks {summary['ticks']}/"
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


def ticks_done(out: Path) -> int:
    try:
        return json.loads((out / "summary.json").read_text())["ticks"]
    except (OSError, ValueError, KeyError):
        return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--robots", type=int, default=5)
    p.add_argument("--ticks", type=int, default=20_000)
    p.add_argument("--every", type=float, default=3.0, help="seconds between robot kills")
    p.add_argument("--down", type=float, default=1.0, help="seconds a killed robot stays down")
    p.add_argument("--store-kills", type=int, default=2)
    p.add_argument("--world-kills", type=int, default=0,
                   help="times the world is SIGKILLed (launch.py restarts it from its checkpoint)")
    p.add_argument("--seed", type=int, default=1, help="seed of the run and of the chaos")
    p.add_argument("--out", type=Path, default=ROOT / "runs" / "chaos")
    p.add_argument("--peer", choices=PEERS, default=None,
                   help="instead: one run with this misbehaving peer, against the clean run")
    p.add_argument("--seconds", type=float, default=None,
                   help="--peer flood: how long it floods (default 10); freeze: how long "
                        "robot 1 stays stopped (default 3)")
    p.add_argument("--rate", type=float, default=None, metavar="MB/S",
                   help="--peer flood: at most this many MB/s (default: as fast as it goes)")
    args = p.parse_args(argv)
    if args.peer is not None:
        if args.seconds is None:
            args.seconds = 3.0 if args.peer == "freeze" else 10.0
        if args.robots == p.get_default("robots"):
            args.robots = 3
        if args.ticks == p.get_default("ticks"):
            args.ticks = 6000 if args.peer == "flood" else 3000
        return peer_main(args)
    rng = random.Random(args.seed)
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    out = args.out.resolve()
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    launcher_err = tempfile.TemporaryFile("w+")  # a pipe nobody reads would block it
    launch = subprocess.Popen([sys.executable, str(ROOT / "launch.py"), "--robots",
                               str(args.robots), "--ticks", str(args.ticks), "--seed",
                               str(args.seed), "--port", str(port), "--out", str(out)],
                              cwd=ROOT, env=env, stdin=subprocess.DEVNULL,
                              stdout=subprocess.DEVNULL, stderr=launcher_err, text=True)
    store_kill_at = sorted(rng.uniform(0.2, 0.8) * args.ticks for _ in range(args.store_kills))
    world_kill_at = sorted(rng.uniform(0.2, 0.8) * args.ticks for _ in range(args.world_kills))
    mine: dict[int, subprocess.Popen] = {}  # robots this script restarted
    log: list[str] = []
    robot_kills = store_kills = world_kills = 0
    started = time.monotonic()
    next_kill = started + args.every

    def say(text: str) -> None:
        line = f"{time.monotonic() - started:7.1f} s  tick {ticks_done(out):>6}  {text}"
        log.append(line)
        print(line, flush=True)

    def robot_pids() -> dict[int, int]:
        pids = {}
        candidates = children_of(launch.pid) + [p.pid for p in mine.values() if p.poll() is None]
        for pid in candidates:
            rid = robot_id_of(cmdline(pid))
            if rid is not None:
                pids[rid] = pid
        return pids

    try:
        while launch.poll() is None:
            time.sleep(0.1)
            now = time.monotonic()
            for at, module in ((store_kill_at, "pheromone"), (world_kill_at, "world")):
                if at and ticks_done(out) >= at[0]:
                    for pid in children_of(launch.pid):
                        # none while it restarts
                        if program_of(cmdline(pid)) == module:
                            os.kill(pid, signal.SIGKILL)
                            at.pop(0)
                            store_kills += module == "pheromone"
                            world_kills += module == "world"
                            say(f"killed the {module} process (pid {pid})")
                            break
            if now >= next_kill:
                next_kill = now + args.every
                pids = robot_pids()
                if pids:
                    rid = rng.choice(sorted(pids))
                    os.kill(pids[rid], signal.SIGKILL)
                    robot_kills += 1
                    say(f"killed robot {rid} (pid {pids[rid]})")
                    time.sleep(args.down)
                    if launch.poll() is None:
                        mine[rid] = subprocess.Popen(
                            [sys.executable, "-m", "antnav.robot", "--connect", endpoint, "--id",
                             str(rid), "--checkpoint-dir", str(out / "robots"),
                             "--log-level", "WARNING"],
                            cwd=ROOT, env=env, stdin=subprocess.DEVNULL,
                            stdout=subprocess.DEVNULL,
                            stderr=open(out / "logs" / f"robot-{rid}.log", "ab"))
                        say(f"restarted robot {rid}")
        launcher_err.seek(0)
        err = launcher_err.read()
    finally:
        if launch.poll() is None:
            launch.kill()
        for proc in mine.values():
            if proc.poll() is None:
                proc.terminate()
        for proc in mine.values():
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
    wall = time.monotonic() - started
    summary = json.loads((out / "summary.json").read_text())
    print("\n--- chaos report ---")
    print(f"launch.py exit {launch.returncode}, {wall:.0f} s wall; {robot_kills} robot kills "
          f"(each restarted after {args.down:g} s), {store_kills} store kills, "
          f"{world_kills} world kills")
    print("launcher said:", *[line for line in err.replace("\r", "\n").splitlines()
                              if line and not line.startswith("tick")], sep="\n  ")
    print(f"summary: ticks {summary['ticks']}/{summary['ticks_requested']}, complete "
          f"{summary['complete']}, robots {summary['robots']}, resumed from tick "
          f"{summary.get('resumed_from_tick', '-')}")
    print("totals:", json.dumps(summary["totals"]))
    print("ticks per robot:", [r["ticks"] for r in summary["per_robot"]])
    print("rejections:", json.dumps(summary.get("rejections", {})))
    (out / "chaos.log").write_text("\n".join(log) + "\n")
    return 0 if launch.returncode == 0 and summary["complete"] else 1


if __name__ == "__main__":
    sys.exit(main())
