"""One lockstep run with one bad, slow or noisy peer in it (:mod:`.peers`), against the
clean in-process run of the same seed: whether the peer stalls, splits or reshapes the run."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import tempfile
import time
from pathlib import Path

from antnav.base.protocol import Keys
from antnav.base.transport import free_port, open_session
from antnav.launcher.processes import children_of
from antnav.world.results import FIELD_FILE, comparable

from .launched import launch as launch_run
from .launched import robot_pid, ticks_done
from .peers import BadActor, Flooder, TickReader, freeze

PEERS = ("flood", "freeze", "bad-act", "reads")


def _wait(predicate, timeout: float, proc: subprocess.Popen) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        if predicate():
            return True
        time.sleep(0.05)
    return False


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
    launch = launch_run([*common, "--port", str(port), "--out", str(dist),
                      "--checkpoint-every", "100", *extra], err)
    actor: BadActor | None = None  # bad-act's, joined once the run ended
    try:
        if not _wait(lambda: ticks_done(dist) >= 100, 60, launch):
            raise RuntimeError("the run did not reach tick 100")
        started = time.monotonic()
        if peer == "flood":
            flooder = Flooder(endpoint, Keys(), range(robots + 1), seconds, rate_mb_s=rate_mb_s)
            first = ticks_done(dist)
            flooder.start()
            flooder.join(seconds + 30)
            report["flood"] = {"seconds": round(flooder.elapsed, 2), "puts": flooder.puts,
                               "queries": flooder.queries,
                               "megabytes": round(flooder.sent_bytes / 1e6, 1),
                               "mb_per_s": round(flooder.rate_mb_s, 1),
                               # checkpointed ticks (every 100) as it began and ended
                               "ticks_during": [first, ticks_done(dist)]}
        elif peer == "freeze":
            pid = robot_pid(launch.pid, 1)
            freeze(pid, seconds)
            report["frozen"] = {"pid": pid, "seconds": seconds}
        elif peer == "bad-act":
            actor = BadActor(endpoint, Keys(), robots)
            actor.start()
        elif peer == "reads":
            with open_session("client", connect=[endpoint]) as session:
                reader = TickReader(session, Keys())
                reader.out_of_order(ticks_done(dist))
            report["answers"] = reader.answers
        else:
            raise ValueError(f"no such peer {peer!r}: one of {PEERS}")
        report["peer_seconds"] = round(time.monotonic() - started, 2)
        launch.wait(timeout=timeout)
        if actor is not None:
            actor.join(10)
            report["refusals"] = [(r.reason, r.detail) for r in actor.refusals]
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
        ref = launch_run([*common, "--inprocess", "--out", str(clean)], subprocess.DEVNULL)
        ref.wait(timeout=timeout)
        report["clean"], clean_events, clean_field = _results(clean)
        report["same_totals"] = report["summary"]["totals"] == report["clean"]["totals"]
        report["same_results"] = (comparable(report["summary"]) == comparable(report["clean"])
                                  and events == clean_events and field == clean_field)
    report["departures"] = [line for line in report["world_log"].splitlines()
                            if " left at tick" in line or "presence went" in line]
    return report
