"""A chaos run: a swarm that keeps losing processes, and whether the run survives it.

    python tools/chaos.py --robots 5 --ticks 20000 --every 3 --store-kills 2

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

from antnav.transport import free_port  # noqa: E402
from launcher.processes import children_of, cmdline  # noqa: E402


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
    args = p.parse_args(argv)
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
            cl = cmdline(pid)
            if "robot" in cl and "--id" in cl:
                pids[int(cl[cl.index("--id") + 1])] = pid
        return pids

    try:
        while launch.poll() is None:
            time.sleep(0.1)
            now = time.monotonic()
            for at, module in ((store_kill_at, "pheromone"), (world_kill_at, "world")):
                if at and ticks_done(out) >= at[0]:
                    for pid in children_of(launch.pid):
                        if cmdline(pid)[1:3] == ["-m", module]:  # none while it restarts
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
                            [sys.executable, "-m", "robot", "--connect", endpoint, "--id",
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
