"""Our bytes against the real Jazzy message classes: every message the run publishes, as
antnav.ros2 serialises it, deserialised by rclpy (``rclpy.serialization.deserialize_message``
with the generated nav_msgs, sensor_msgs, geometry_msgs, std_msgs, rosgraph_msgs and
visualization_msgs classes), and a Twist and a TwistStamped serialised by rclpy read back
and driving a robot. tf2_msgs is not published on the package index: a TFMessage is checked
through its element, geometry_msgs/TransformStamped."""

from __future__ import annotations

import math
import time

import pytest

pytest.importorskip("rosbags", reason='the ROS 2 side needs its extra: pip install -e ".[ros2]"')
pytest.importorskip("xxhash", reason='the ROS 2 side needs its extra: pip install -e ".[ros2]"')
serialization = pytest.importorskip(
    "rclpy.serialization", reason='real ROS 2 message classes: pip install -e ".[ros2-real]"',
    exc_type=ImportError)

from geometry_msgs.msg import TransformStamped, Twist, TwistStamped  # noqa: E402
from nav_msgs.msg import OccupancyGrid, Odometry  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import Illuminance, LaserScan, Range  # noqa: E402
from std_msgs.msg import String  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

from antnav.base.protocol import Event, Sense  # noqa: E402
from antnav.base.settings.world_config import BodyConfig  # noqa: E402
from antnav.ros2 import cdr, messages  # noqa: E402
from antnav.ros2.conventions import Ros2Config  # noqa: E402

CONFIG = Ros2Config()
BODY = messages.Body.from_info({"config": {"body": dict(BodyConfig().__dict__)}})
INFO = {"scenario": {"name": "t", "width": 1000, "height": 500,
                     "obstacles": [{"x0": 100, "y0": 100, "x1": 300, "y1": 200}],
                     "targets": [{"x": 900, "y": 400}]},
        "config": {"capture_radius": 50.0, "body": dict(BodyConfig().__dict__)}, "tick": 0,
        "robots": [0]}


def _sense(tick: int, y: float, events=()) -> Sense:
    return Sense(tick=tick, robot=3, ir=[0, 40, 511, 1023, 0, 0, 7, 0],
                 light=[0, 10, 300, 500, 20, 0, 0, 0], x=1000.0, y=y, heading=90.0, speed=2.0,
                 target=1, events=list(events))


def _real(msg, ros_type: str, cls):
    return serialization.deserialize_message(cdr.serialize(msg, ros_type), cls)


def test_rclpy_reads_every_message_we_publish():
    sense, before = _sense(7, 252.0), _sense(6, 250.0)
    odom = _real(messages.odometry(sense, before, CONFIG), messages.ODOMETRY, Odometry)
    assert (odom.header.frame_id, odom.child_frame_id) == ("robot_3/odom", "robot_3/base_link")
    assert (odom.pose.pose.position.x, odom.pose.pose.position.y) == (1.0, 0.252)
    assert math.isclose(odom.twist.twist.linear.x, 0.02) and len(odom.pose.covariance) == 36
    assert (odom.header.stamp.sec, odom.header.stamp.nanosec) == (0, 700_000_000)

    bins = BODY.scan_bins()
    for scan in (messages.ir_scan(sense, BODY, CONFIG), messages.light_scan(sense, BODY, CONFIG)):
        real = _real(scan, messages.LASER_SCAN, LaserScan)
        assert len(real.ranges) == len(real.intensities) == messages.SCAN_BINS
        assert real.header.frame_id == "robot_3/base_link"
        drawn = [i for i, r in enumerate(real.ranges) if real.range_min <= r < real.range_max]
        assert set(drawn) <= set(bins) and drawn
    light = _real(messages.light_scan(sense, BODY, CONFIG), messages.LASER_SCAN, LaserScan)
    assert [light.intensities[b] for b in bins] == [0, 10, 300, 500, 20, 0, 0, 0]

    t = _real(messages.transform(sense, CONFIG), "geometry_msgs/msg/TransformStamped",
              TransformStamped)
    assert (t.header.frame_id, t.child_frame_id, t.transform.translation.y) == (
        "robot_3/odom", "robot_3/base_link", 0.252)
    static = _real(messages.static_transform(3, CONFIG), "geometry_msgs/msg/TransformStamped",
                   TransformStamped)
    assert (static.header.frame_id, static.child_frame_id, static.transform.rotation.w) == (
        "map", "robot_3/odom", 1.0)

    assert _real(messages.clock(25, CONFIG), messages.CLOCK, Clock).clock.sec == 2
    ev = Event("capture", [0] * 8, [0] * 8, target=1, other=-1)
    for s in (*messages.event_strings(_sense(7, 250.0, [ev])),
              messages.monotony_string(7, 3, "timeout"), messages.world_facts(INFO)):
        assert _real(s, messages.STRING, String).data == s.data

    field = {"cell": 10.0, "rows": 2, "cols": 3, "sigma_max": 40,
             "kinds": bytes([0, 1, 2, 1, 0, 2]), "conc": bytes([0, 40, 1, 20, 0, 40])}
    att, rep = (_real(g, messages.OCCUPANCY_GRID, OccupancyGrid)
                for g in messages.occupancy_grids(field, 3, CONFIG))
    assert list(att.data) == [0, 100, 0, 50, 0, 0] and list(rep.data) == [0, 0, 2, 0, 0, 100]
    assert (att.info.width, att.info.height, att.header.frame_id) == (3, 2, "map")

    markers = _real(messages.arena_markers(INFO, CONFIG), messages.MARKER_ARRAY,
                    MarkerArray).markers
    assert [(m.ns, m.type) for m in markers] == [("walls", 4), ("obstacles", 1),
                                                 ("targets", 3)]


def test_a_twist_serialised_by_rclpy_drives_a_robot():
    import zenoh

    from antnav.base.protocol import Act, Keys, encode
    from antnav.base.transport import zenoh_config
    from antnav.ros2.drive import TwistDrive
    from antnav.ros2.rmw import Attachment
    from antnav.ros2.rmw_node import Context

    twist = Twist()
    twist.linear.x, twist.angular.z = 0.04, 1.0
    raw = bytes(serialization.serialize_message(twist))
    ours = cdr.deserialize(raw, messages.TWIST)
    assert (ours.linear.x, ours.angular.z) == (0.04, 1.0)
    stamped = TwistStamped()
    stamped.header.frame_id, stamped.twist.linear.x = "base_link", 0.5
    back = cdr.deserialize(bytes(serialization.serialize_message(stamped)),
                           messages.TWIST_STAMPED)
    assert (back.header.frame_id, back.twist.linear.x) == ("base_link", 0.5)
    # What a small robot publishes, read as body.py reads it (rclpy's padding bytes are not
    # zeroed, so values are compared, not bytes).
    r = cdr.deserialize(bytes(serialization.serialize_message(
        Range(radiation_type=1, range=0.05, max_range=0.1))), messages.RANGE)
    assert (r.radiation_type, r.range, r.max_range) == (1, pytest.approx(0.05), pytest.approx(0.1))
    lux = cdr.deserialize(bytes(serialization.serialize_message(
        Illuminance(illuminance=300.0))), messages.ILLUMINANCE)
    assert lux.illuminance == 300.0

    with zenoh.open(zenoh_config("peer", listen=["tcp/127.0.0.1:0"])) as session:
        keys = Keys()
        acts = session.declare_subscriber(keys.act(1), zenoh.handlers.FifoChannel(10))
        info = {"config": {"body": dict(BodyConfig().__dict__)}}
        drive = TwistDrive(session, Context(session), keys, info, frozenset({1}), CONFIG)
        sense = Sense(tick=0, robot=1, ir=[0] * 8, light=[0] * 8, x=500.0, y=250.0,
                      heading=0.0, speed=2.0, target=0, events=[])
        drive._apply("sense", 1, encode(sense), None)
        drive._apply("twist", 1, raw, Attachment(1, 0, bytes(16)).encode())
        deadline = time.monotonic() + 5
        while (sample := acts.try_recv()) is None and time.monotonic() < deadline:
            time.sleep(0.01)
        assert sample is not None
        act = Act.from_wire(sample.payload.to_bytes())
        assert (act.tick, act.speed_step) == (0, 1)  # 4 cm/s from 2 d.u. a tick: faster
        assert math.isclose(act.turn, -math.degrees(0.1))  # +1 rad/s: to the left
        drive.stop_event.set()
        drive.run()
        acts.undeclare()
