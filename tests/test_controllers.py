"""Controllers of your own (antnav.robot.controller): in-process beside or instead of the LCS
(antnav.Swarm(brains=...)) and as their own robot processes over Zenoh (antnav.serve),
the same run both ways; and what a controller returns is checked."""

from __future__ import annotations

import copy
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from swarm_helpers import ROOT, kill_all, load_summary, start_module

import antnav
from antnav.base.protocol import Act
from antnav.base.transport import free_port
from antnav.robot.brain import Brain
from antnav.robot.controller import Command, Controller
from antnav.world.results import FIELD_FILE, comparable

sys.path.insert(0, str(ROOT / "examples"))
from braitenberg import Braitenberg  # noqa: E402

RUN = dict(scenario="fig6b", robots=2, seed=300, ticks=300)


def test_the_lcs_brain_and_the_example_keep_the_protocol():
    assert isinstance(Brain(0, 300), Controller)
    assert isinstance(Braitenberg(0, 300, Brain(0, 300).body), Controller)


def test_braitenberg_in_process_is_reproducible_and_recorded():
    a = antnav.Swarm(**RUN, brains=Braitenberg).run()
    b = antnav.Swarm(**RUN, brains=Braitenberg).run()
    assert a.same_results(b)
    assert a.summary["controllers"] == {"0": "braitenberg.Braitenberg",
                                        "1": "braitenberg.Braitenberg"}
    assert a.totals["captures"] > 0  # it seeks the light
    assert "controllers" not in antnav.Swarm(**RUN).summary()  # LCS runs: as they were


def test_one_lcs_robot_and_one_braitenberg_mix_and_reproduce():
    mixed = antnav.Swarm(**RUN, brains={1: Braitenberg})
    run = mixed.run()
    assert sorted(mixed.brains) == [0] and sorted(mixed.controllers) == [1]
    assert run.summary["controllers"] == {"1": "braitenberg.Braitenberg"}
    assert run.same_results(antnav.Swarm(**RUN, brains={1: Braitenberg}).run())
    # The LCS robot is the one of an all-LCS run until the robots first meet or share
    # pheromone: its first tick's command is the same.
    lcs = antnav.Swarm(**RUN).step(1)
    first = antnav.Swarm(**RUN, brains={1: Braitenberg}).step(1)
    assert first.acts[0] == lcs.acts[0]
    assert {r["robot"] for r in run.summary["per_robot"]} == {0, 1}
    # A mixed swarm copies as any: the copy goes on as the straight run.
    half = antnav.Swarm(**RUN, brains={1: Braitenberg}).step(150)
    assert copy.deepcopy(half).run().same_results(run)


class Spinner:
    """Returns what it is given to return, to test the checks."""

    returns: object = Command(0.0, 1)

    def __init__(self, robot, seed, body):
        self.robot = robot

    def observe(self, sense):
        return []

    def decide(self, reading):
        return self.returns


@pytest.mark.parametrize("returns, error, needle", [
    (Command(20.0, 1), ValueError, "turn 20.0 is outside ±15 degrees"),
    (Command(float("nan"), 1), ValueError, "outside ±15"),
    (Command(0.0, 2), ValueError, "speed_step must be -1, 0 or +1, got 2"),
    (Command(0.0, 1.0), TypeError, "speed_step must be an int"),  # type: ignore[arg-type]
    (Command("left", 1), TypeError, "turn must be a number"),  # type: ignore[arg-type]
    ((3.0, 1), TypeError, "not a Command or an Act"),
    (None, TypeError, "not a Command or an Act"),
])
def test_a_bad_command_is_refused_naming_controller_robot_and_tick(returns, error, needle):
    bad = type("Bad", (Spinner,), {"returns": returns})
    swarm = antnav.Swarm(**RUN, brains={0: Spinner, 1: bad})
    with pytest.raises(error, match="controller .*Bad \\(robot 1, tick 0\\)") as caught:
        swarm.step(1)
    assert needle in str(caught.value)


def test_an_act_for_another_tick_and_bad_deposits_are_refused():
    class WrongTick(Spinner):
        def decide(self, reading):
            return Act(tick=5, robot=self.robot, turn=0.0, speed_step=0, retrace=0, events=[])

    class BadDeposit(Spinner):
        def observe(self, sense):
            return [("sweet", [(1.0, 2.0)])]

    with pytest.raises(ValueError, match="an Act for robot 0, tick 5"):
        antnav.Swarm(**RUN, brains=WrongTick).step(1)
    with pytest.raises(ValueError, match="deposit kind must be one of"):
        antnav.Swarm(**RUN, brains=BadDeposit).step(1)


def test_deposits_of_a_controller_reach_the_field():
    class Marker(Spinner):
        def observe(self, sense):
            return [("attractive", [(sense.x, sense.y)])]

    swarm = antnav.Swarm(**RUN, brains=Marker).step(50)
    assert "attractive" in repr(swarm.field) and swarm.field.kinds.any()


def test_bad_brains_arguments_are_refused():
    with pytest.raises(ValueError, match="robot 5 is not in this swarm of 2"):
        antnav.Swarm(**RUN, brains={5: Braitenberg})
    with pytest.raises(TypeError, match="brains must be a controller class or factory"):
        antnav.Swarm(**RUN, brains=3)
    with pytest.raises(TypeError, match="builtins.object for robot 0 has no observe\\(\\) method"):
        antnav.Swarm(**RUN, brains=lambda robot, seed, body: object())


def _world_and_store(out: Path) -> tuple[str, list[subprocess.Popen]]:
    """A lockstep fig6b world of 2 robots, 300 ticks, seed 300, writing to ``out``, and its
    store: the endpoint robots connect to, and the processes."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    procs = [start_module("antnav.world", "--listen", endpoint, "--scenario", "fig6b",
                          "--robots", "2", "--ticks", "300", "--seed", "300",
                          "--out", str(out))]
    try:
        procs.append(start_module("antnav.pheromone", "--connect", endpoint, "--width", "600",
                                  "--height", "600"))
    except BaseException:
        kill_all(procs)
        raise
    return endpoint, procs


def _python(*args: str, stderr=subprocess.DEVNULL) -> subprocess.Popen:
    """A Python process of this checkout (examples/ import antnav from it)."""
    return subprocess.Popen([sys.executable, *args], cwd=ROOT,
                            env={**os.environ, "PYTHONPATH": str(ROOT)},
                            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                            stderr=stderr, text=True)


def test_served_braitenberg_robots_make_the_in_process_run(tmp_path):
    """examples/braitenberg.py --connect: two robot processes (antnav.serve) joined to
    a world and store started apart give the run Swarm(brains=Braitenberg) makes."""
    out = tmp_path / "served"
    endpoint, procs = _world_and_store(out)
    try:
        procs += [_python(str(ROOT / "examples" / "braitenberg.py"), "--connect", endpoint,
                          "--id", str(i), stderr=subprocess.PIPE) for i in (0, 1)]
        assert procs[0].wait(timeout=90) == 0
        for robot in procs[2:]:
            assert robot.wait(timeout=20) == 0, robot.stderr.read() if robot.stderr else ""
    finally:
        kill_all(procs)
    inproc = antnav.Swarm(**RUN, brains=Braitenberg)
    inproc.run()
    here = inproc.write(tmp_path / "inproc", render=False)
    served, twin = load_summary(out), load_summary(here)
    assert served["complete"] and served["ticks"] == 300
    # A world cannot know what drives a robot process: only the in-process summary says.
    assert twin.pop("controllers") == {"0": "braitenberg.Braitenberg",
                                       "1": "braitenberg.Braitenberg"}
    for s in (served, twin):
        s.pop("rejections", None)
    assert comparable(served) == comparable(twin)
    for name in ("events.csv", "trails.csv", FIELD_FILE):
        assert (out / name).read_text() == (here / name).read_text(), name
    assert json.loads((out / FIELD_FILE).read_text())  # (a field, even an empty one)


FAILING = """
import sys
import antnav
from antnav.robot.controller import Command


class FailsAtTick50:
    def __init__(self, robot, seed, body):
        self.tick = 0

    def observe(self, sense):
        self.tick = sense.tick
        return []

    def decide(self, reading):
        return Command(turn=99.0 if self.tick >= 50 else 0.0, speed_step=0)


try:
    antnav.serve(FailsAtTick50, robot=1, connect=sys.argv[1])
except ValueError as exc:
    print(exc, file=sys.stderr)
    sys.exit(1)
"""


def test_a_served_controller_that_fails_leaves_and_the_run_goes_on(tmp_path):
    out = tmp_path / "run"
    endpoint, procs = _world_and_store(out)
    try:
        procs.append(_python(str(ROOT / "examples" / "braitenberg.py"), "--connect", endpoint,
                             "--id", "0"))
        failing = _python("-c", FAILING, endpoint, stderr=subprocess.PIPE)
        procs.append(failing)
        assert failing.wait(timeout=60) == 1
        assert "turn 99.0 is outside" in failing.stderr.read()
        # The world was told the robot left, so it finishes the run with the other one rather
        # than waiting for a seat nobody will take again.
        assert procs[0].wait(timeout=60) == 0
    finally:
        kill_all(procs)
    summary = load_summary(out)
    assert summary["ticks"] == 300
