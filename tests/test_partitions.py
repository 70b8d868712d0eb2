"""A lockstep run cut off from a robot, or a robot from its world, for any length: a pause.

SIGSTOP stands in for a cut link: the stopped robot's link lease (10 s) lapses and its
presence goes, as a robot behind a partition's does; SIGCONT heals it."""

from __future__ import annotations

import os
import re
import signal
import time

from swarm_helpers import (
    Launch,
    kill_all,
    load_summary,
    start_module,
    ticks_done,
    wait_until,
)

from antnav.base.transport import GAVE_UP, free_port
from antnav.world.results import FIELD_FILE, comparable

# Longer than every limit lockstep had: a robot declared gone 15 s after it froze (the lease
# and the presence grace), and robots that gave up on a world gone for 30 s.
OLD_DEPARTURE_S = 15.0





def test_a_robot_cut_off_for_longer_than_any_old_limit_resumes_the_undisturbed_run(tmp_path):
    """The world keeps the frozen robot's seat and waits, saying whom for; back, the robot
    goes on from the tick it left, and the run is the in-process run of the seed, byte for
    byte."""
    common = ("--robots", "2", "--scenario", "fig6b", "--ticks", "3000", "--seed", "17",
              "--checkpoint-every", "500")
    dist = tmp_path / "dist"
    launch = Launch(*common, "--out", str(dist))
    try:
        assert wait_until(lambda: ticks_done(dist) >= 500, 90)
        pid = launch.pid_of("robot", 1)
        assert pid is not None
        os.kill(pid, signal.SIGSTOP)
        stopped = time.monotonic()
        try:
            # Its presence goes when its lease lapses (~10 s); the world keeps its seat and the
            # progress line names it, with how long the tick has waited.
            assert wait_until(lambda: "for robot 1 (gone)" in launch.stderr_so_far(), 30)
            time.sleep(max(0.0, OLD_DEPARTURE_S + 5.0 - (time.monotonic() - stopped)))
            waited = re.findall(r"waiting (\d+):(\d\d) for robot 1 \(gone\)",
                                launch.stderr_so_far())
            assert waited and 60 * int(waited[-1][0]) + int(waited[-1][1]) >= 12
        finally:
            os.kill(pid, signal.SIGCONT)
        code, err = launch.finish()
    finally:
        launch.close()
    assert code == 0, err
    world_log = (dist / "logs" / "world.log").read_text()
    assert "robot 1's presence went" in world_log and "its seat is kept" in world_log
    assert "robot 1 is back after" in world_log
    assert " left at tick" not in world_log

    inproc = tmp_path / "inproc"
    code, err = Launch(*common, "--inprocess", "--out", str(inproc)).finish()
    assert code == 0, err
    a, b = load_summary(dist), load_summary(inproc)
    assert a["complete"] and a["ticks"] == 3000
    for s in (a, b):
        s.pop("rejections", None)  # counted by the world server only
    assert comparable(a) == comparable(b)
    for name in ("events.csv", "trails.csv", FIELD_FILE):
        assert (dist / name).read_bytes() == (inproc / name).read_bytes(), name


def test_give_up_after_ends_a_run_with_a_stopped_robot_as_partial(tmp_path):
    out = tmp_path / "run"
    launch = Launch("--robots", "2", "--scenario", "fig6b", "--ticks", "1000000", "--seed", "17",
                    "--give-up-after", "3", "--out", str(out))
    try:
        # Ticking, past tick 0 (its checkpoint alone says only that the run has started).
        assert wait_until(lambda: launch.ticks_shown() > 0, 90)
        pid = launch.pid_of("robot", 1)
        assert pid is not None
        os.kill(pid, signal.SIGSTOP)  # never continued: the launcher must end it
        code, err = launch.finish(timeout=60)
    finally:
        launch.close()
    assert code == GAVE_UP, err
    assert "the world gave up at tick" in err and "partial results up to tick" in err
    summary = load_summary(out)
    assert not summary["complete"] and 0 < summary["ticks"] < 1_000_000
    assert summary["gave_up"] == {"after_s": 3.0, "tick": summary["ticks"], "waiting_for": [1]}
    assert (out / FIELD_FILE).exists()


def test_a_robot_waits_for_its_world_past_the_old_limit_unless_given_one(tmp_path):
    """A world that went away (killed here, and not restarted) is waited for: for ever by
    default, a physical robot does not give up on its world; with --give-up-after S for S
    seconds, then the robot exits non-zero."""
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    logs = {name: open(tmp_path / f"{name}.log", "w") for name in ("world", "r0", "r1")}
    world = robots = None
    try:
        world = start_module("antnav.world", "--listen", endpoint, "--robots", "2",
                             "--ticks", "1000000", "--pheromone", "off", "--out",
                             str(tmp_path / "run"), stderr=logs["world"])
        common = ("antnav.robot", "--connect", endpoint, "--no-checkpoint",
                  "--log-level", "WARNING")
        robots = [start_module(*common, "--id", "0", stderr=logs["r0"]),
                  start_module(*common, "--id", "1", "--give-up-after", "2",
                               stderr=logs["r1"])]
        assert wait_until(lambda: ticks_done(tmp_path / "run") >= 0, 90)
        world.kill()
        world.wait()
        assert robots[1].wait(timeout=20) == GAVE_UP
        limit = 30.0  # what a robot once waited before it stopped, exiting 0
        time.sleep(limit + 2.0)
        assert robots[0].poll() is None  # still waiting
        said = (tmp_path / "r0.log").read_text()
        assert "the world went away at tick" in said and "giving up" not in said
        assert "gave up" in (tmp_path / "r1.log").read_text()
    finally:
        kill_all([world, *(robots or [])])
        for f in logs.values():
            f.close()


def test_a_robot_its_operator_stops_leaves_for_good_and_the_run_goes_on(tmp_path):
    """Ctrl-C on an attached robot: it says it leaves (Leave), so the lockstep world frees
    its seat at once instead of waiting for it as for a cut link, and the run ends."""
    port = free_port()
    launch = Launch("--robots", "1", "--ticks", "2500", "--scenario", "fig6b", "--port",
                    str(port), "--checkpoint-every", "500", "--out", str(tmp_path / "run"))
    robot = None
    try:
        assert wait_until(lambda: len(launch.children()) == 3, 30)
        robot = start_module("antnav.robot", "--connect", f"tcp/127.0.0.1:{port}", "--id", "5",
                             "--no-checkpoint")
        assert wait_until(lambda: ticks_done(tmp_path / "run") >= 500, 90)
        robot.send_signal(signal.SIGINT)
        assert robot.wait(timeout=30) == 0
        code, err = launch.finish(timeout=120)
    finally:
        kill_all([robot])
        launch.close()
    assert code == 0, err
    summary = load_summary(tmp_path / "run")
    assert summary["complete"] and summary["ticks"] == 2500
    per_robot = {r["robot"]: r for r in summary["per_robot"]}
    assert 0 < per_robot[5]["ticks"] < per_robot[0]["ticks"] == 2500
