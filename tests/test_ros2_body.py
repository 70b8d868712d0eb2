"""Our brain drives a ROS 2 robot: the body bridge over a ROS 2 robot's topics, against a
stand-in robot that is one of our own worlds published with --ros2 and driven with
--ros2-drive, in real time as a physical robot runs."""

from __future__ import annotations

import json
import math
import queue
import subprocess
from pathlib import Path

import pytest

pytest.importorskip("rosbags", reason='the ROS 2 side needs its extra: pip install -e ".[ros2]"')
pytest.importorskip("xxhash", reason='the ROS 2 side needs its extra: pip install -e ".[ros2]"')

import zenoh  # noqa: E402
from swarm_helpers import Launch, kill_all, start_module  # noqa: E402

from antnav.base.protocol import Sense  # noqa: E402
from antnav.base.settings.world_config import BodyConfig  # noqa: E402
from antnav.base.transport import free_port, zenoh_config  # noqa: E402
from antnav.ros2 import cdr, messages  # noqa: E402
from antnav.ros2.conventions import Ros2Config  # noqa: E402
from antnav.ros2.rmw_node import Context  # noqa: E402
from antnav.ros2.robot_bridge import RosRobot, SensorMap  # noqa: E402
from antnav.world.sensing import proximity_reading  # noqa: E402


def test_our_brain_drives_a_ros2_robot(tmp_path):
    world_port, bridge_port = free_port(), free_port()
    robot = Launch("--robots", "1", "--ros2-drive", "0", "--realtime", "20", "--ticks",
                   "100000", "--pheromone", "off", "--port", str(world_port),
                   "--out", str(tmp_path / "standin"))
    body = brain = None
    try:
        body = start_module("antnav.ros2.robot_bridge", "--ros2-connect",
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
    ranges = tmp_path / "ranges.json"
    ranges.write_text(json.dumps({"ir_ranges": [f"ir_{k}" for k in range(8)],
                                  "cmd_vel_type": "TwistStamped"}))
    loaded = SensorMap.load(ranges)
    assert loaded.topics()["ir3"] == ("ir_3", messages.RANGE) and "ir" not in loaded.topics()
    for bad in ({"ir_bins": [1, 2]}, {"ir_from": "colour"}, {"sonar": "x"},
                {"ir_ranges": ["a"]}, {"cmd_vel_type": "Twist3"}):
        path = Path(tmp_path / "bad.json")
        path.write_text(json.dumps(bad))
        with pytest.raises(ValueError):
            SensorMap.load(path)


def _vec(x=0.0, y=0.0, z=0.0):
    return cdr.message("geometry_msgs/msg/Vector3", x=x, y=y, z=z)


@pytest.mark.parametrize("form", ["scans and Twist", "Range, Illuminance and TwistStamped"])
def test_the_brain_reads_each_sensor_form_and_commands_in_each_twist_form(form):
    """A stand-in robot on its own node: odometry, its sensors in the form the map names, and
    a subscription to cmd_vel in the type the map names; what the brain's driver reads of
    them and the command it sends."""
    body = BodyConfig()
    gaps = [5.0, 30.0, 60.0, 85.0, None, None, None, None]  # d.u. from each IR sensor
    lux = [0, 10, 300, 500, 20, 0, 0, 900]  # the last beyond light_max: clamped
    ranged = form.startswith("Range")
    sensors = SensorMap(
        cmd_vel_type="TwistStamped" if ranged else "Twist",
        ir_ranges=tuple(f"ir_{k}" for k in range(8)) if ranged else (),
        light_topics=tuple(f"light_{k}" for k in range(8)) if ranged else ())
    config = Ros2Config(tick_s=0.05)
    with zenoh.open(zenoh_config("peer", listen=["tcp/127.0.0.1:0"])) as session:
        context = Context(session)
        bot = context.node("stand_in", "/bot")
        got: queue.SimpleQueue = queue.SimpleQueue()
        cmd_type = messages.TWIST_STAMPED if ranged else messages.TWIST
        bot.subscription("/bot/cmd_vel", cmd_type, lambda raw, _att: got.put(raw))
        robot = RosRobot(context, "/bot", body, sensors, config, update_timeout_s=0.05)
        stamp = cdr.message("builtin_interfaces/msg/Time", sec=12, nanosec=500)
        odom = messages.odometry(Sense(tick=0, robot=0, ir=[0] * 8, light=[0] * 8, x=100.0,
                                       y=200.0, heading=90.0, speed=2.0, target=0, events=[]),
                                 None, config)
        odom.header.stamp, odom.child_frame_id = stamp, "base_footprint"
        bot.publisher("/bot/odom", messages.ODOMETRY).publish(odom)
        readings = [int(r) if g is not None else 0 for r, g in
                    zip(proximity_reading([g or 0.0 for g in gaps], body), gaps)]
        if ranged:
            for k in range(8):
                head = cdr.message("std_msgs/msg/Header", stamp=stamp, frame_id=f"ir_{k}")
                r = (gaps[k] or 0.0) * 0.001 if gaps[k] is not None else math.inf
                bot.publisher(f"/bot/ir_{k}", messages.RANGE).publish(cdr.message(
                    messages.RANGE, header=head, radiation_type=1, field_of_view=0.3,
                    min_range=0.0, max_range=body.ir_range * 0.001, range=r, variance=0.0))
                bot.publisher(f"/bot/light_{k}", messages.ILLUMINANCE).publish(cdr.message(
                    messages.ILLUMINANCE, header=head, illuminance=float(lux[k]),
                    variance=0.0))
        else:
            sense = Sense(tick=0, robot=0, ir=readings, light=lux[:7] + [500], x=100.0,
                          y=200.0, heading=90.0, speed=2.0, target=0, events=[])
            geometry = messages.Body.from_info({"config": {"body": dict(body.__dict__)}})
            bot.publisher("/bot/ir", messages.LASER_SCAN).publish(
                messages.ir_scan(sense, geometry, config))
            bot.publisher("/bot/light", messages.LASER_SCAN).publish(
                messages.light_scan(sense, geometry, config))
        assert robot.wait_ready(5.0)
        ir = robot.proximity()
        for k in range(8):  # the world's own readings, to a count
            assert abs(ir[k] - readings[k]) <= 1, (k, ir, readings)
        assert robot.light((0.0, 0.0)) == [0, 10, 300, 500, 20, 0, 0, 500]
        assert robot.pose() == pytest.approx((100.0, 200.0, 90.0))
        robot.command(turn=-10.0, speed_step=1)  # 10 degrees left, one step faster
        msg = cdr.deserialize(got.get(timeout=5), cmd_type)
        twist = msg.twist if ranged else msg
        # From rest (the odometry says no motion) one step up is 0.5 d.u. a tick, the slowest.
        assert math.isclose(twist.linear.x, 0.5 * 0.001 / 0.05)
        assert math.isclose(twist.angular.z, math.radians(10) / 0.05)
        if ranged:  # the robot's own clock and base frame, from its newest odometry
            assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (12, 500)
            assert msg.header.frame_id == "base_footprint"
        robot.close()
