"""A new user's first contact: the main job works from a cold start, and every failure a
newcomer met is one clear line, a non-zero exit and no traceback."""

from __future__ import annotations

import json
import os
import re
import socket
import subprocess
import sys
import threading
import time

import pytest

from antnav.base.console import run_main, zenoh_reason
from antnav.base.protocol import Keys, Scene
from antnav.base.transport import free_port
from antnav.launcher.progress import WIDTH, progress_line
from antnav.viewer.model import ViewModel
from antnav.viewer.recorder import Recorder
from antnav.viewer.replay import ReplaySource
from antnav.world.scenario import load_scenario
from tests.swarm_helpers import ROOT, Launch, kill_all, start_module, wait_until

KEYS = Keys()

# What must never reach a user's terminal: Python's or zenoh's (Rust's) insides, or the
# old alarms of runs that went well.
NOISE = re.compile(r"traceback|\.rs:\d+|could not reach|timeout!", re.IGNORECASE)


def run(*args: str, timeout: float = 60.0, env: dict | None = None) -> tuple[int, str]:
    """``python <args>`` from the project folder; (exit code, stderr + stdout)."""
    proc = subprocess.run([sys.executable, *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=timeout, stdin=subprocess.DEVNULL,
                          env={**os.environ, "PYTHONPATH": str(ROOT), **(env or {})})
    return proc.returncode, proc.stderr + proc.stdout


def one_error_line(output: str) -> str:
    """The output's one ``error:`` line; fails on none, several, or any noise."""
    errors = [line for line in output.splitlines() if line.startswith("error:")]
    assert len(errors) == 1, output
    assert not NOISE.search(output), output
    return errors[0]


@pytest.fixture
def busy_port():
    """A loopback port something already listens on."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        yield s.getsockname()[1]


def test_a_short_run_from_empty_caches_under_load_works_with_no_error_line(tmp_path):
    """The README's first job on a fresh machine: an empty numba cache (the world compiles its
    kernels, seconds) on a machine two busy processes keep loaded."""
    busy = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(2)]
    try:
        code, output = run("launch.py", "--ticks", "300", "--out", str(tmp_path / "run"),
                           timeout=240, env={"NUMBA_CACHE_DIR": str(tmp_path / "numba")})
    finally:
        kill_all(busy)
    assert code == 0, output
    assert not re.search(r"error|could not|timeout|traceback", output, re.IGNORECASE), output
    assert "done: 300 ticks" in output
    assert any((tmp_path / "numba").rglob("*.nbi")), "the kernels were not compiled afresh"


def test_a_second_run_on_a_busy_port_says_so_and_starts_nothing(tmp_path, busy_port):
    code, output = run("launch.py", "--port", str(busy_port), "--robots", "2",
                       "--out", str(tmp_path))
    assert code == 2
    assert f"port {busy_port}" in one_error_line(output) and "in use" in output
    assert not (tmp_path / "logs").exists()  # no process was started


def a_file(tmp_path):
    path = tmp_path / "a-file"
    path.write_text("")
    return path


@pytest.mark.parametrize("make_out, needle", [
    (lambda tmp: "/proc/antnav-x", "cannot create the results folder"),
    (a_file, "a file of that name"),
])
def test_an_out_that_cannot_be_written_is_one_line(tmp_path, make_out, needle):
    code, output = run("launch.py", "--ticks", "10", "--out", str(make_out(tmp_path)))
    assert code == 2
    assert needle in one_error_line(output)


def test_an_unknown_log_level_names_the_levels():
    code, output = run("launch.py", "--log-level", "chatty")
    assert code == 2
    assert "chatty" in output and "DEBUG, INFO, WARNING" in output
    assert not NOISE.search(output)


@pytest.mark.parametrize("mode", [[], ["--inprocess"]])
def test_more_robots_than_the_arena_holds_is_refused_with_the_real_numbers(tmp_path, mode):
    code, output = run("launch.py", "--robots", "100", "--ticks", "10", *mode,
                       "--out", str(tmp_path))
    assert code == 2
    line = one_error_line(output)
    holds = int(re.search(r"holds (\d+) robots", line).group(1))
    assert 0 < holds < 100 and "not 100" in line
    assert not (tmp_path / "logs").exists()
    # The figure is the real one: that many fit, one more does not.
    assert run("launch.py", "--robots", str(holds + 1), "--ticks", "1", "--inprocess",
               "--out", str(tmp_path / "more"))[0] == 2


def test_a_recording_that_cannot_be_written_is_refused_before_the_run(tmp_path):
    code, output = run("launch.py", "--ticks", "10", "--record", "/proc/antnav-x.mcap",
                       "--out", str(tmp_path))
    assert code == 2
    assert "cannot write the recording" in one_error_line(output)


def test_a_viewer_that_fails_ends_the_run_with_its_reason(tmp_path, busy_port):
    """The page's port is taken: the viewer exits at once, and so does the run, with the
    viewer's own line rather than a wait and a world that 'exited with code 1'."""
    launch = Launch("--ticks", "100000", "--view", str(busy_port), "--out", str(tmp_path))
    try:
        code, _, err = launch.wait(timeout=60)
    finally:
        launch.close()
    assert code == 1
    line = one_error_line(err)
    assert "viewer" in line and str(busy_port) in line


def test_a_robot_with_no_world_gives_up_in_its_time_naming_the_cause():
    port = free_port()
    code, output = run("-m", "antnav.robot", "--connect", f"tcp/127.0.0.1:{port}",
                       "--start-timeout", "2")
    assert code == 1
    line = one_error_line(output)
    assert "nothing listens" in line and f"127.0.0.1:{port}" in line and "2 s" in line


def test_a_robot_let_in_by_nobody_names_credentials(busy_port):
    """Something listens but does not let the robot in (as a --secure world refuses a robot
    without credentials)."""
    code, output = run("-m", "antnav.robot", "--connect", f"tcp/127.0.0.1:{busy_port}",
                       "--start-timeout", "2")
    assert code == 1
    assert "--credentials" in one_error_line(output)


def test_a_robot_says_which_world_it_found(tmp_path):
    port = free_port()
    world = start_module("antnav.world", "--listen", f"tcp/127.0.0.1:{port}", "--robots", "0",
                         "--ticks", "5", "--run-id", "first-run", "--out", str(tmp_path),
                         "--pheromone", "off")
    try:
        code, output = run("-m", "antnav.robot", "--connect", f"tcp/127.0.0.1:{port}",
                           "--run", "second-run", "--no-checkpoint")
        assert code == 1
        line = one_error_line(output)
        assert "run first-run" in line and "scenario fig4" in line and "second-run" in line
    finally:
        kill_all([world])


def test_the_world_refuses_a_busy_port_and_an_open_address(busy_port):
    code, output = run("-m", "antnav.world", "--listen", f"tcp/127.0.0.1:{busy_port}")
    assert code == 2
    assert str(busy_port) in one_error_line(output)
    code, output = run("-m", "antnav.world", "--listen", f"tcp/0.0.0.0:{free_port()}")
    assert code == 2
    assert "--security" in output and "--insecure" in output and not NOISE.search(output)


def test_an_unexpected_failure_is_one_line_and_the_traceback_goes_to_a_log(capsys,
                                                                         monkeypatch):
    monkeypatch.delenv("ANTNAV_PARENT_PID", raising=False)

    def broken() -> int:
        raise RuntimeError("something nobody foresaw")

    assert run_main(broken, "demo") == 1
    err = capsys.readouterr().err
    line = one_error_line(err)
    assert "something nobody foresaw" in line
    log = re.search(r"details in (\S+)\)", line).group(1)
    with open(log) as f:
        assert "Traceback" in f.read()
    os.unlink(log)


def test_zenoh_errors_lose_their_rust_source_location():
    raw = ("Unable to connect to any of [Single(tcp/127.0.0.1:1)]. Timeout! at "
           "/root/.cargo/git/checkouts/zenoh-9c599d5ef3e0480e/cc83980/zenoh/src/net/"
           "runtime/orchestrator.rs:388.")
    assert zenoh_reason(RuntimeError(raw)) == \
        "Unable to connect to any of [Single(tcp/127.0.0.1:1)]. Timeout!"


@pytest.mark.parametrize("tick, total, tps, elapsed, n", [
    (0, 300, 0.0, 0.0, 0), (1200, 150_000, 720.4, 2.0, 41),
    (149_999, 150_000, 108.4, 3700.0, 10**7), (10**9 - 1, 10**9, 12345.6, 10**6, 10**9),
])
def test_the_progress_line_fits_80_columns_with_elapsed_and_time_left(tick, total, tps,
                                                                      elapsed, n):
    totals = {"captures": n, "collisions": n, "monotony": n, "intact_trails": n}
    line = progress_line(tick, total, tps, elapsed, totals)
    assert len(line) <= WIDTH < 80
    assert f"tick {tick}/{total}" in line and " left " in line


def test_time_left_comes_from_the_rate():
    line = progress_line(1000, 151_000, 1000.0, 1.0, {})
    assert " 0:01 left 2:30 " in line


def test_an_interrupted_inprocess_run_says_it_stopped_early(tmp_path):
    launch = Launch("--inprocess", "--ticks", "10000000", "--out", str(tmp_path))
    try:
        summary = tmp_path / "summary.json"
        deadline = time.monotonic() + 60
        # Wait until it ticks (its first progress line; pread leaves the child's offset
        # alone), then Ctrl-C.
        while time.monotonic() < deadline and b"tick " not in os.pread(
                launch._err.fileno(), 1 << 16, 0):
            time.sleep(0.2)
        launch.proc.send_signal(2)
        code, _, err = launch.wait(timeout=60)
    finally:
        launch.close()
    assert code == 130
    assert "stopped early at tick" in err and "done:" not in err
    assert json.loads(summary.read_text())["complete"] is False


def _recording(path, scenes: int = 50):
    rec = Recorder(path)
    rec.record(KEYS.world_info, {"v": 1, "scenario": load_scenario("fig6b").to_dict()}, at_ns=0)
    for i in range(scenes):  # a scene every 0.1 s of recording
        scene = Scene(tick=10 * i, ticks=10 * scenes, state="running", paused=False, robots=[],
                      per_robot=[], totals={})
        rec.record(KEYS.world_scene, scene.to_wire(), at_ns=i * 100_000_000)
    rec.close()
    return path


def _replay(path, **kw):
    lock = threading.Lock()
    model = ViewModel(KEYS, mode="replay", source=str(path))
    source = ReplaySource(path, model, lock, KEYS, speed=1000.0, **kw)
    source.start()
    return source, model, lock


def _state(model, lock) -> dict:
    with lock:
        return dict(model.replay)


def test_a_replay_waits_for_a_page_then_plays_and_restarts(tmp_path):
    source, model, lock = _replay(_recording(tmp_path / "r.mcap"))
    try:
        time.sleep(0.5)  # at speed 1000 the whole file would be over by now
        state = _state(model, lock)  # only what lies at its first instant is shown
        assert state["position_s"] == 0 and state["messages"] == 2 and state["waiting"]
        source.command("page")
        assert wait_until(lambda: _state(model, lock)["done"], timeout=10)
        with lock:
            assert model.scene.tick == 490
        source.command("pause")  # a restart keeps the pause: the page's Play goes on
        source.command("restart")
        assert wait_until(lambda: _state(model, lock)["position_s"] == 0, timeout=10)
        time.sleep(0.3)
        state = _state(model, lock)
        assert state["position_s"] == 0 and state["messages"] == 2 and not state["done"]
        with lock:
            assert model.scene.tick == 0
        source.command("resume")
        assert wait_until(lambda: _state(model, lock)["done"], timeout=10)
    finally:
        source.stop()
        assert source.done.wait(10)


def test_a_replay_started_paused_plays_only_on_play(tmp_path):
    source, model, lock = _replay(_recording(tmp_path / "r.mcap"), start_paused=True)
    try:
        source.command("page")
        time.sleep(0.5)
        state = _state(model, lock)
        assert state["paused"] and state["position_s"] == 0 and state["messages"] == 2
        source.command("resume")
        assert wait_until(lambda: _state(model, lock)["done"], timeout=10)
    finally:
        source.stop()
        assert source.done.wait(10)


def test_more_robot_processes_than_the_memory_holds_is_refused_before_the_start(tmp_path):
    code, output = run("launch.py", "--robots", "100000", "--out", str(tmp_path))
    assert code == 2
    line = one_error_line(output)
    assert "100000 robot processes need" in line and "GB available" in line
    assert "--inprocess" in line and not (tmp_path / "logs").exists()


def test_a_world_without_robots_says_it_waits_and_announces_who_attaches(tmp_path):
    port = free_port()
    launch = Launch("--robots", "0", "--ticks", "20", "--port", str(port),
                    "--pheromone", "off", "--out", str(tmp_path))
    robot = None
    try:
        err = lambda: os.pread(launch._err.fileno(), 1 << 16, 0).decode()  # noqa: E731
        hint = "waiting for robots: python -m antnav.robot --connect"
        assert wait_until(lambda: hint in err(), 60)
        robot = start_module("antnav.robot", "--connect", f"tcp/127.0.0.1:{port}",
                             "--no-checkpoint", stderr=subprocess.PIPE, text=True)
        code, _, out = launch.wait(timeout=60)
        _, robot_err = robot.communicate(timeout=30)
    finally:
        kill_all([robot])
        launch.close()
    assert code == 0, out
    assert "robot 0 attached" in out and "done: 20 ticks" in out
    assert "robot 0: joined run" in robot_err and "scenario fig4" in robot_err


def test_a_bridge_on_a_busy_port_is_one_line(busy_port):
    code, output = run("-m", "antnav.bridge", "--listen", f"tcp/127.0.0.1:{busy_port}")
    assert code == 2
    assert "the bridge cannot listen on" in one_error_line(output)
