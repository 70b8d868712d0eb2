"""Our brain drives a ROS 2 robot: the body bridge over a ROS 2 robot's topics, against a
stand-in robot that is one of our own worlds published with --ros2 and driven with
--ros2-drive, in real time as a physical robot runs."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

pytest.importorskip("rosbags", reason='the ROS 2 side needs its extra: pip install -e ".[ros2]"')
pytest.importorskip("xxhash", reason='the ROS 2 side needs its extra: pip install -e ".[ros2]"')

from swarm_helpers import Launch, kill_all, start_module  # noqa: E402

from antnav.base.transport import free_port  # noqa: E402
from antnav.ros2.body import SensorMap  # noqa: E402


def test_our_brain_drives_a_ros2_robot(tmp_path):
    world_port, bridge_port = free_port(), free_port()
    robot = Launch("--robots", "1", "--ros2-drive", "0", "--realtime", "20", "--ticks",
                   "100000", "--pheromone", "off", "--port", str(world_port),
                   "--out", str(tmp_path / "standin"))
    body = brain = None
    try:
        body = start_module("antnav.ros2.body", "--ros2-connect",
                            f"tcp/127.0.0.1:{world_port}", "--namespace", "/robot_0",
                            "--listen", f"tcp/127.0.0.1:{bridge_port}", "--tick-s", "0.05",
                            "--pheromone", "off", "--ticks", "40", stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
        brain = start_module("antnav.robot", "--connect", f"tcp/127.0.0.1:{bridge_port}",
                             "--id", "0", "--no-checkpoint")
        out, err = body.communicate(timeout=120)
        assert body.returncode == 0, err
        assert brain.wait(timeout=20) == 0  # the brain stops when the bridge finishes
    finally:
        kill_all([body, brain])
        robot.close()
    stats = json.loads(out.strip().splitlines()[-1])
    assert stats["ticks"] == 40 and stats["acts"] >= 38  # the brain answered its Senses
    # It moved on the brain's commands: the stand-in's body goes 0.5..4 d.u. a tick.
    assert stats["distance"] > 20


def test_a_sensor_map_file_is_checked(tmp_path):
    good = tmp_path / "map.json"
    good.write_text(json.dumps({"ir": "scan", "ir_from": "range",
                                "ir_bins": [0, 1, 2, 3, 4, 5, 6, 7]}))
    loaded = SensorMap.load(good)
    assert (loaded.ir, loaded.ir_from, loaded.ir_bins) == ("scan", "range", tuple(range(8)))
    for bad in ({"ir_bins": [1, 2]}, {"ir_from": "colour"}, {"sonar": "x"}):
        path = Path(tmp_path / "bad.json")
        path.write_text(json.dumps(bad))
        with pytest.raises(ValueError):
            SensorMap.load(path)
