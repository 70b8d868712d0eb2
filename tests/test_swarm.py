"""Real multi-process runs over Zenoh on loopback: launch, reproducibility, faults, bad input."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import msgpack
import pytest
from swarm_helpers import (
    ROOT,
    Launch,
    alive,
    cmdline,
    kill_all,
    load_summary,
    program_of,
    robot_id_of,
    start_module,
    wait_until,
)

from antnav.base.protocol import Keys
from antnav.base.transport import free_port, open_session
from antnav.robot import rulebase
from antnav.world.results import FIELD_FILE, comparable


def run_to_end(*args: str, timeout: float = 90.0,
               programs: list | None = None) -> tuple[int, str, int]:
    """Run launch.py to completion; return (exit code, stderr, most children seen at once).
    ``programs`` gets what those children run, as the tools that look for them see it
    (``program_of``, ``robot_id_of``: bench/ and tools/chaos.py use the same matchers)."""
    launch = Launch(*args)
    most = 0
    try:
        deadline = time.monotonic() + timeout
        while launch.proc.poll() is None and time.monotonic() < deadline:
            children = launch.children()
            if len(children) > most and programs is not None:
                lines = [cmdline(p) for p in children]
                programs[:] = sorted(((program_of(a), robot_id_of(a)) for a in lines), key=str)
            most = max(most, len(children))
            time.sleep(0.05)
        code, _, err = launch.wait(timeout=10)
    finally:
        launch.close()
    assert not [pid for pid in launch.seen_children if alive(pid)], "a child outlived the run"
    return code, err, most


def robot_pid(launch: Launch, robot: int) -> int:
    for pid in launch.children():
        if robot_id_of(cmdline(pid)) == robot:
            return pid
    raise AssertionError(f"no process for robot {robot}")


def same_results(a, b) -> None:
    sa, sb = load_summary(a), load_summary(b)
    for s in (sa, sb):
        s.pop("rejections", None)
    assert comparable(sa) == comparable(sb)
    assert (a / "events.csv").read_text() == (b / "events.csv").read_text()
    assert (a / FIELD_FILE).read_text() == (b / FIELD_FILE).read_text()


def test_five_robots_are_seven_processes_and_reproduce_the_inprocess_run(tmp_path):
    common = ("--robots", "5", "--ticks", "400", "--scenario", "fig4", "--seed", "3")
    programs: list = []
    code, err, most = run_to_end(*common, "--out", str(tmp_path / "dist"), programs=programs)
    assert code == 0, err
    assert most == 7  # world, pheromone store and five robots
    assert programs == [("pheromone", None), *(("robot", i) for i in range(5)), ("world", None)]
    summary = load_summary(tmp_path / "dist")
    assert summary["complete"] and summary["ticks"] == 400 and summary["mode"] == "distributed"
    assert [r["robot"] for r in summary["per_robot"]] == [0, 1, 2, 3, 4]
    assert (tmp_path / "dist" / "pheromone.png").stat().st_size > 1000
    # The world's diagnostics, compared with the in-process run below like every figure:
    # the robots stood on pheromone now and then (the world saw the store's batched reads).
    totals = summary["totals"]
    assert 0 < totals["pheromone_share"] < 1 and totals["pheromone_mean_concentration"] >= 1
    assert 0.5 <= totals["mean_speed"] <= 4.0
    assert all("pheromone_share" in r and "mean_speed" in r for r in summary["per_robot"])

    code, err, _ = run_to_end(*common, "--out", str(tmp_path / "again"))
    assert code == 0, err
    same_results(tmp_path / "dist", tmp_path / "again")

    code, err, most = run_to_end(*common, "--inprocess", "--out", str(tmp_path / "inproc"))
    assert code == 0, err
    assert most == 0
    same_results(tmp_path / "dist", tmp_path / "inproc")
    # The rule bases kept for the learning test: every robot at each quarter and at the end,
    # the same in both modes (robots write them beside their checkpoints).
    kept = {mode: rulebase.load_run(tmp_path / mode) for mode in ("dist", "inproc")}
    assert [(b.tick, b.robot) for b in kept["dist"]] == \
        [(t, r) for t in (100, 200, 300, 400) for r in range(5)]
    for a, b in zip(kept["dist"], kept["inproc"], strict=True):
        assert (a.tick, a.robot) == (b.tick, b.robot)
        assert all((getattr(a, g) == getattr(b, g)).all() for g in ("ro", "ra", "rd", "rv"))


def test_pheromone_off_runs_and_leaves_the_field_empty(tmp_path):
    code, err, _ = run_to_end("--robots", "2", "--ticks", "300", "--scenario", "fig6b",
                              "--pheromone", "off", "--out", str(tmp_path))
    assert code == 0, err
    summary = load_summary(tmp_path)
    assert summary["pheromone"] is False
    assert summary["totals"]["pheromone_share"] == 0.0
    assert summary["totals"]["pheromone_mean_concentration"] is None
    field = json.loads((tmp_path / FIELD_FILE).read_text())
    assert field["rows"] == 60 and field["cols"] == 60
    assert all(k == 0 for row in field["kinds"] for k in row)
    assert all(c == 0 for row in field["conc"] for c in row)


def test_ctrl_c_stops_every_process_and_writes_partial_results(tmp_path):
    launch = Launch("--robots", "3", "--ticks", "1000000", "--scenario", "fig6b",
                    "--out", str(tmp_path))
    try:
        assert wait_until(lambda: len(launch.children()) == 5, 30)
        # Interrupted once the run is under way (a fixed wait found no tick done on a loaded
        # machine, where the robots take longer to join).
        assert wait_until(lambda: launch.ticks_shown() > 0, 60)
        launch.proc.send_signal(signal.SIGINT)
        code, _, err = launch.wait(timeout=40)
    finally:
        launch.close()
    assert code == 130, err
    assert not [pid for pid in launch.seen_children if alive(pid)]
    summary = load_summary(tmp_path)
    assert summary["complete"] is False and 0 < summary["ticks"] < 1000000
    assert (tmp_path / "pheromone.png").exists()


def test_a_killed_robot_leaves_and_the_world_carries_on(tmp_path):
    # A robot whose presence went is waited for --presence-grace seconds (default 5) in case
    # it comes back; this one does not.
    launch = Launch("--robots", "3", "--ticks", "1000000", "--scenario", "fig6b",
                    "--presence-grace", "0.5", "--out", str(tmp_path))
    try:
        assert wait_until(lambda: len(launch.children()) == 5, 30)
        # The world has started ticking with every robot once it wrote its tick-0 checkpoint.
        assert wait_until(lambda: (tmp_path / "summary.json").exists(), 60)
        time.sleep(1.0)
        os.kill(robot_pid(launch, 1), signal.SIGKILL)
        time.sleep(3.0)
        launch.proc.send_signal(signal.SIGINT)
        code, _, err = launch.wait(timeout=40)
    finally:
        launch.close()
    assert code == 130, err
    per_robot = {r["robot"]: r for r in load_summary(tmp_path)["per_robot"]}
    assert sorted(per_robot) == [0, 1, 2]  # the dead robot's statistics stay
    # The world went on without robot 1 for about three seconds' worth of ticks.
    assert per_robot[0]["ticks"] > per_robot[1]["ticks"] + 100
    assert per_robot[0]["ticks"] == per_robot[2]["ticks"]


@pytest.mark.parametrize("args,needle", [
    (("--scenario", "nosuch"), "nosuch"),
    (("--robots", "-1"), "--robots"),
    (("--robots", "0", "--inprocess"), "--inprocess"),
    (("--pheromone", "maybe"), "--pheromone"),
    (("--ticks", "-5"), "--ticks"),
    (("--bogus",), "--bogus"),
    (("--presence-grace", "-1"), "--presence-grace"),
    (("--tick-deadline", "0"), "--tick-deadline"),
    (("--tick-deadline", "nan"), "--tick-deadline"),
])
def test_bad_flags_exit_non_zero_naming_the_problem(args, needle):
    launch = Launch(*args, "--ticks", "10") if "--ticks" not in args else Launch(*args)
    try:
        code, _, err = launch.wait(timeout=30)
    finally:
        launch.close()
    assert code != 0
    assert needle in err


def test_bad_scenario_file_exits_non_zero_naming_file_and_problem(tmp_path):
    bad = tmp_path / "broken.toml"
    bad.write_text('name = "x"\nwidth = 500\nheight = 500\n[[targets]]\nx = 900\ny = 100\n')
    launch = Launch("--scenario", str(bad), "--ticks", "10")
    try:
        code, _, err = launch.wait(timeout=30)
    finally:
        launch.close()
    assert code == 2
    assert "broken.toml" in err and "targets" in err


def test_killing_the_launcher_leaves_no_orphans(tmp_path):
    launch = Launch("--robots", "2", "--ticks", "1000000", "--scenario", "fig6b",
                    "--out", str(tmp_path))
    try:
        assert wait_until(lambda: len(launch.children()) == 4, 30)
        children = launch.children()
        launch.proc.kill()
        launch.proc.wait()
        assert wait_until(lambda: not any(alive(pid) for pid in children), 15)
    finally:
        launch.close()


def test_a_store_that_starts_late_changes_nothing(tmp_path):
    """The world waits for the store before tick 0, so start-up order cannot change a run."""
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    out = tmp_path / "late"
    procs = [start_module("antnav.world", "--listen", endpoint, "--scenario", "fig6b",
                          "--robots", "2", "--ticks", "300", "--seed", "4", "--out", str(out))]
    try:
        procs += [start_module("antnav.robot", "--connect", endpoint, "--id", str(i),
                               "--no-checkpoint") for i in (0, 1)]
        time.sleep(3.0)
        procs.append(start_module("antnav.pheromone", "--connect", endpoint, "--width", "600",
                                  "--height", "600"))
        assert procs[0].wait(timeout=60) == 0
    finally:
        kill_all(procs)
    code, err, _ = run_to_end("--robots", "2", "--ticks", "300", "--scenario", "fig6b",
                              "--seed", "4", "--inprocess", "--out", str(tmp_path / "twin"))
    assert code == 0, err
    late, twin = load_summary(out), load_summary(tmp_path / "twin")
    assert late["totals"] == twin["totals"] and late["per_robot"] == twin["per_robot"]
    assert (out / "events.csv").read_text() == (tmp_path / "twin" / "events.csv").read_text()


def test_robots_attach_to_a_running_world_and_get_ids(tmp_path):
    """launch.py --robots 0 runs a world with none; robots started by hand join it."""
    port = free_port()
    launch = Launch("--robots", "0", "--ticks", "1000000", "--scenario", "fig6b",
                    "--port", str(port), "--out", str(tmp_path))
    attached = []
    try:
        assert wait_until(lambda: len(launch.children()) == 2, 30)  # world and store
        attached = [start_module("antnav.robot", "--connect", f"tcp/127.0.0.1:{port}",
                                 "--checkpoint-dir", str(tmp_path / "robots"))
                    for _ in range(2)]
        # Watch the world's status until the attached robots have captured a target.
        captures = {"n": 0}
        with open_session("client", connect=[f"tcp/127.0.0.1:{port}"]) as session:
            sub = session.declare_subscriber(
                Keys().world_status,
                lambda s: captures.update(n=msgpack.unpackb(s.payload.to_bytes())
                                          ["totals"].get("captures", 0)))
            assert wait_until(lambda: captures["n"] >= 1, 60), "no capture in 60 s"
            sub.undeclare()
        launch.proc.send_signal(signal.SIGINT)
        code, _, err = launch.wait(timeout=40)
        for robot in attached:
            assert robot.wait(timeout=15) == 0  # they leave when the world finishes
    finally:
        kill_all(attached)
        launch.close()
    assert code == 130, err
    per_robot = {r["robot"]: r for r in load_summary(tmp_path)["per_robot"]}
    assert sorted(per_robot) == [0, 1]  # the world handed out ids 0 and 1
    assert all(r["ticks"] > 100 and r["distance"] > 10 for r in per_robot.values())
    assert sum(r["captures"] for r in per_robot.values()) >= 1


def test_a_robot_written_from_the_protocol_page_alone_joins(tmp_path):
    """examples/minimal_robot.py imports only zenoh and msgpack, not antnav."""
    example = ROOT / "examples" / "minimal_robot.py"
    assert "import antnav" not in example.read_text() and "from antnav" not in example.read_text()
    port = free_port()
    launch = Launch("--robots", "0", "--ticks", "1500", "--scenario", "fig6b",
                    "--port", str(port), "--out", str(tmp_path))
    robot = None
    try:
        assert wait_until(lambda: len(launch.children()) == 2, 30)
        # No PYTHONPATH and another working directory: the example cannot reach antnav's code.
        robot = subprocess.Popen([sys.executable, "-I", str(example), f"tcp/127.0.0.1:{port}"],
                                 cwd=tmp_path, stdout=subprocess.DEVNULL,
                                 stderr=subprocess.DEVNULL)
        code, _, err = launch.wait(timeout=60)
        assert robot.wait(timeout=15) == 0
    finally:
        kill_all([robot])
        launch.close()
    assert code == 0, err
    summary = load_summary(tmp_path)
    assert summary["complete"] and summary["ticks"] == 1500
    (only,) = summary["per_robot"]
    assert only["ticks"] == 1500 and only["distance"] > 100


def test_a_robot_that_comes_back_resumes_its_rule_base(tmp_path):
    port = free_port()
    launch = Launch("--robots", "0", "--ticks", "1000000", "--scenario", "fig6b",
                    "--port", str(port), "--out", str(tmp_path / "run"))
    store = tmp_path / "robots"
    log = tmp_path / "robot.log"

    def robot():
        with open(log, "a") as err:  # the child keeps its own descriptor
            return start_module("antnav.robot", "--connect", f"tcp/127.0.0.1:{port}", "--id", "7",
                                "--checkpoint-dir", str(store), "--log-level", "INFO",
                                stderr=err)

    first = second = None
    try:
        assert wait_until(lambda: len(launch.children()) == 2, 30)
        first = robot()
        path = store / "robot-7.json"
        # Two checkpoints: the second shows the robot has learnt something since the first.
        assert wait_until(lambda: path.exists() and json.loads(path.read_text())["tick"] >= 400,
                          40)
        saved = json.loads(path.read_text())
        first.kill()  # SIGKILL: no chance to save anything more
        first.wait()
        second = robot()
        assert wait_until(lambda: "resumed its rule base" in log.read_text(), 30)
        assert wait_until(lambda: json.loads(path.read_text())["tick"] > saved["tick"] + 200, 40)
        resumed = json.loads(path.read_text())["brain"]
        # The restarted robot went on from the saved counters, not from zero.
        for counter, value in saved["brain"]["stats"].items():
            assert resumed["stats"][counter] >= value, counter
        assert resumed["seq"] >= saved["brain"]["seq"]
        launch.proc.send_signal(signal.SIGINT)
        launch.wait(timeout=40)
    finally:
        kill_all([first, second])
        launch.close()
    per_robot = {r["robot"]: r for r in load_summary(tmp_path / "run")["per_robot"]}
    assert list(per_robot) == [7]  # one identity, whose statistics span both processes


def test_realtime_keeps_its_rate_with_a_slow_robot(tmp_path):
    """--realtime 40: ticks at 40 Hz whatever the robots do; a slow robot misses ticks."""
    port = free_port()
    launch = Launch("--robots", "1", "--ticks", "200", "--scenario", "fig6b", "--realtime", "40",
                    "--port", str(port), "--out", str(tmp_path))
    slow = None
    try:
        slow = start_module("antnav.robot", "--connect", f"tcp/127.0.0.1:{port}", "--id", "9",
                            "--think-ms", "60", "--no-checkpoint")
        code, _, err = launch.wait(timeout=60)
    finally:
        kill_all([slow])
        launch.close()
    assert code == 0, err
    summary = load_summary(tmp_path)
    assert summary["timing"] == "realtime 40 Hz"
    assert abs(summary["ticks_per_s"] - 40) <= 4  # within 10 %
    per_robot = {r["robot"]: r for r in summary["per_robot"]}
    # A normal robot answers in time (but for a few ticks on a loaded machine).
    assert per_robot[0]["missed_ticks"] <= per_robot[0]["ticks"] / 10
    slow_robot = per_robot[9]
    # A 60 ms decision every 25 ms tick: every answer comes after its tick has passed.
    assert slow_robot["missed_ticks"] > slow_robot["ticks"] / 2
    assert slow_robot["distance"] > 0             # it still moves, on its late commands
