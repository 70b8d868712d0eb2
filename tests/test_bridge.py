"""The brain, unchanged, against a body bridge with the simulated stand-in for a real robot."""

import json
import subprocess

from swarm_helpers import kill_all, start_module

from antnav.base.transport import free_port
from antnav.bridge.simulated import SerialDriver, SimulatedDevice, simulated_robot
from antnav.world.scenario import Pose, load_scenario


def test_simulated_robot_speaks_its_line_protocol():
    scenario = load_scenario("fig6b")
    driver = simulated_robot(scenario, Pose(300.0, 300.0, 0.0))
    try:
        assert driver.pose() == (300.0, 300.0, 0.0)
        driver.command(turn=15.0, speed_step=1)   # + is clockwise: heading 0 -> 345
        x, y, heading = driver.pose()
        assert heading == 345.0 and x > 300.0 and y < 300.0
        assert driver.speed() == 2.5
        driver.retrace(1)
        assert driver.pose()[:2] == (300.0, 300.0)
        assert len(driver.proximity()) == 8 and len(driver.light((400.0, 200.0))) == 8
    finally:
        driver.close()


def test_simulated_body_stops_at_walls():
    device = SimulatedDevice(load_scenario("fig6b"), Pose(560.0, 300.0, 0.0))
    for _ in range(50):
        device.handle("D,0,1")
    assert device.x <= 600.0 - 35.0


def test_unknown_command_gets_an_error_line_and_the_driver_refuses_it():
    device = SimulatedDevice(load_scenario("fig6b"), Pose(300.0, 300.0, 0.0))
    assert device.handle("Z,1") == "e,unknown command"

    class Port:  # a port whose robot answers nonsense
        def write(self, line):
            pass

        def flush(self):
            pass

        def readline(self):
            return "e,unknown command\n"

    try:
        SerialDriver(Port()).pose()
    except OSError as exc:
        assert "answered" in str(exc)
    else:
        raise AssertionError("a wrong answer must not pass as a pose")


def test_brain_runs_unchanged_against_the_bridge():
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    bridge = start_module("antnav.bridge", "--listen", endpoint, "--ticks", "400",
                          "--scenario", "fig6b", stdout=subprocess.PIPE, text=True)
    others = [start_module("antnav.pheromone", "--connect", endpoint, "--width", "600",
                           "--height", "600"),
              start_module("antnav.robot", "--connect", endpoint, "--id", "0", "--no-checkpoint")]
    try:
        out, _ = bridge.communicate(timeout=60)
        assert bridge.returncode == 0
        assert others[1].wait(timeout=15) == 0  # the brain stops when the bridge finishes
    finally:
        kill_all([bridge, *others])
    stats = json.loads(out.strip().splitlines()[-1])
    assert stats["ticks"] == 400 and stats["acts"] == 400 and stats["missed"] == 0
    assert stats["distance"] > 100  # it received readings and moved on its commands
