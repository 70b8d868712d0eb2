"""rmw_zenoh's wire without a ROS 2 installation: keys and tokens against the examples of
rmw_zenoh's docs/design.md, the QoS chunk, the attachment against zenoh's own serializer,
known RIHS01 hashes, byte-exact CDR, and the conversions of antnav.ros2.messages."""

from __future__ import annotations

import json
import math
import struct
import time

import pytest

pytest.importorskip("rosbags", reason='the ROS 2 side needs its extra: pip install -e ".[ros2]"')
pytest.importorskip("xxhash", reason='the ROS 2 side needs its extra: pip install -e ".[ros2]"')

from zenoh.ext import Int64, z_serialize  # noqa: E402

from antnav.base.protocol import Event, Sense  # noqa: E402
from antnav.base.settings.world_config import BodyConfig  # noqa: E402
from antnav.ros2 import cdr, messages  # noqa: E402
from antnav.ros2.conventions import Ros2Config  # noqa: E402
from antnav.ros2.rmw import (  # noqa: E402
    ATTACHMENT_SIZE,
    NODE,
    PUBLISHER,
    SUBSCRIPTION,
    TRANSIENT_LOCAL,
    Attachment,
    AttachmentFormat,
    Entity,
    QoS,
    WireError,
    dds_type_name,
    parse_token,
    topic_key,
)
from antnav.world.sensing import proximity_reading  # noqa: E402

STRING_HASH = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
ADD_TWO_INTS_HASH = "RIHS01_e118de6bf5eeb66a2491b5bda11202e7b68f198d6f67922cf30364858239c81a"

# rmw_zenoh docs/design.md ("Topic and Service name mapping", "Graph Cache"), verbatim.
DESIGN_KEYS = [
    (0, "/chatter", "std_msgs/msg/String", STRING_HASH,
     "0/chatter/std_msgs::msg::dds_::String_/" + STRING_HASH),
    (0, "/robot1/chatter", "std_msgs/msg/String", STRING_HASH,
     "0/robot1/chatter/std_msgs::msg::dds_::String_/" + STRING_HASH),
    (2, "/add_two_ints", "example_interfaces/srv/AddTwoInts", ADD_TWO_INTS_HASH,
     "2/add_two_ints/example_interfaces::srv::dds_::AddTwoInts_/" + ADD_TWO_INTS_HASH),
]
LISTENER_NODE = "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%/listener"
LISTENER_SUB = ("@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/10/MS/%/%/listener/%chatter/"
                f"std_msgs::msg::dds_::String_/{STRING_HASH}/::,10:,:,:,,")
TALKER_PUB = ("@ros2_lv/2/8b20917502ee955ac4476e0266340d5c/0/10/MP/%/%/talker/%chatter/"
              f"std_msgs::msg::dds_::String_/{STRING_HASH}/::,7:,:,:,,")
SERVER = ("@ros2_lv/2/f9980ee0495eaafb3e38f0d19e2eae12/0/10/SS/%/%/add_two_ints_server/"
          f"%add_two_ints/example_interfaces::srv::dds_::AddTwoInts_/{ADD_TWO_INTS_HASH}/"
          "::,10:,:,:,,")


@pytest.mark.parametrize("domain,topic,ros_type,type_hash,expected", DESIGN_KEYS)
def test_data_keys_are_the_design_documents(domain, topic, ros_type, type_hash, expected):
    assert topic_key(domain, topic, ros_type, type_hash) == expected


def test_tokens_are_the_design_documents_and_parse_back():
    node = Entity(domain=2, zid="aac3178e146ba6f1fc6e6a4085e77f21", node_id=0, entity_id=0,
                  kind=NODE, enclave="/", namespace="/", node_name="listener")
    assert node.token == LISTENER_NODE
    sub = Entity(domain=2, zid="aac3178e146ba6f1fc6e6a4085e77f21", node_id=0, entity_id=10,
                 kind=SUBSCRIPTION, enclave="/", namespace="/", node_name="listener",
                 topic="/chatter", ros_type="std_msgs/msg/String", type_hash=STRING_HASH,
                 qos=QoS(depth=10))
    assert sub.token == LISTENER_SUB
    pub = Entity(domain=2, zid="8b20917502ee955ac4476e0266340d5c", node_id=0, entity_id=10,
                 kind=PUBLISHER, enclave="/", namespace="/", node_name="talker",
                 topic="/chatter", ros_type="std_msgs/msg/String", type_hash=STRING_HASH,
                 qos=QoS(depth=7))
    assert pub.token == TALKER_PUB
    for entity in (node, sub, pub):
        assert parse_token(entity.token) == entity
    server = parse_token(SERVER)
    assert (server.kind, server.topic, server.ros_type) == (
        "SS", "/add_two_ints", "example_interfaces/srv/AddTwoInts")
    assert server.key == DESIGN_KEYS[2][4]


def test_namespaces_and_topics_are_mangled():
    pub = Entity(domain=0, zid="1", node_id=3, entity_id=4, kind=PUBLISHER, enclave="/",
                 namespace="/robot_1", node_name="drive", topic="/robot_1/odom",
                 ros_type="nav_msgs/msg/Odometry", type_hash="RIHS01_x", qos=QoS())
    chunks = pub.token.split("/")
    assert chunks[6:10] == ["%", "%robot_1", "drive", "%robot_1%odom"]
    assert pub.key == "0/robot_1/odom/nav_msgs::msg::dds_::Odometry_/RIHS01_x"
    assert parse_token(pub.token).namespace == "/robot_1"


@pytest.mark.parametrize("bad", [
    LISTENER_NODE.replace("@ros2_lv", "@ros3_lv"),    # admin space
    LISTENER_NODE.replace("/NN/", "/XX/"),            # kind
    LISTENER_NODE.replace("/0/0/", "/0//"),           # an empty chunk
    LISTENER_NODE.rsplit("/", 1)[0],                  # too few chunks
    TALKER_PUB.rsplit("/", 1)[0],                     # a publisher without its QoS
    TALKER_PUB.replace("::,7:,:,:,,", "::,7:,:,:"),   # a QoS of five parts
    TALKER_PUB.replace("::,7:", "::,seven:"),         # a depth that is no number
    TALKER_PUB.replace("std_msgs::msg::dds_::String_", "String"),  # not a DDS type name
])
def test_tokens_the_graph_cache_would_refuse_are_refused(bad):
    with pytest.raises(WireError):
        parse_token(bad)


def test_qos_chunk_leaves_out_rmw_zenohs_defaults():
    assert QoS().to_keyexpr() == "::,10:,:,:,,"
    assert QoS(depth=42).to_keyexpr() == "::,:,:,:,,"
    latched = QoS(durability=TRANSIENT_LOCAL, depth=1)
    assert latched.to_keyexpr() == ":1:,1:,:,:,,"
    assert QoS.from_keyexpr(latched.to_keyexpr()) == latched
    assert QoS.from_keyexpr("::,:,:,:,,") == QoS(depth=42)


def test_the_attachment_is_zenohs_own_serialization_of_the_three_fields():
    gid = bytes(range(16))
    att = Attachment(sequence_number=1, source_timestamp=1_700_000_000_123_456_789,
                     source_gid=gid)
    compact = att.encode()
    assert len(compact) == ATTACHMENT_SIZE == 33
    assert compact == z_serialize((Int64(1), Int64(att.source_timestamp), gid)).to_bytes()
    labelled = att.encode(AttachmentFormat.LABELLED)
    assert labelled == z_serialize(("sequence_number", Int64(1), "source_timestamp",
                                    Int64(att.source_timestamp), "source_gid",
                                    gid)).to_bytes()
    assert Attachment.decode(compact) == att == Attachment.decode(labelled)
    for garbage in (b"", compact[:-1], compact[:16] + b"\x0f" + gid, labelled[:-1],
                    b"\x00" * 40):
        with pytest.raises(WireError):
            Attachment.decode(garbage)


def test_type_hashes_are_the_known_ones():
    assert cdr.type_hash("std_msgs/msg/String") == STRING_HASH  # rmw_zenoh's design.md
    # `ros2 topic info /turtle1/cmd_vel --verbose` in the Jazzy tutorial "Understanding topics"
    assert cdr.type_hash("geometry_msgs/msg/Twist") == (
        "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a")
    assert dds_type_name("geometry_msgs/msg/Twist") == "geometry_msgs::msg::dds_::Twist_"


def test_cdr_is_little_endian_xcdr1_behind_the_encapsulation_header():
    raw = cdr.serialize(cdr.message("std_msgs/msg/String", data="hi"), "std_msgs/msg/String")
    # CDR_LE, then the string: uint32 length counting its NUL, the bytes, the NUL.
    assert raw == bytes.fromhex("00010000" "03000000" "686900")
    twist = cdr.message("geometry_msgs/msg/Twist",
                        linear=cdr.message("geometry_msgs/msg/Vector3", x=1.0, y=0.0, z=0.0),
                        angular=cdr.message("geometry_msgs/msg/Vector3", x=0.0, y=0.0, z=-0.5))
    raw = cdr.serialize(twist, "geometry_msgs/msg/Twist")
    assert len(raw) == 4 + 6 * 8 and raw[:4] == b"\x00\x01\x00\x00"
    assert struct.unpack("<6d", raw[4:]) == (1.0, 0.0, 0.0, 0.0, 0.0, -0.5)
    back = cdr.deserialize(raw, "geometry_msgs/msg/Twist")
    assert back.angular.z == -0.5
    with pytest.raises(ValueError):
        cdr.deserialize(b"\x00\x00" + raw[2:], "geometry_msgs/msg/Twist")  # big-endian header
    with pytest.raises(ValueError):
        cdr.deserialize(raw[:20], "geometry_msgs/msg/Twist")


CONFIG = Ros2Config()
BODY = messages.Body.from_info({"config": {"body": {
    k: v for k, v in BodyConfig().__dict__.items()}}})


def _sense(tick=7, robot=2, heading=90.0, ir=None, events=(), y=250.0):
    return Sense(tick=tick, robot=robot, ir=ir or [0, 0, 511, 1023, 0, 0, 0, 0],
                 light=[0, 10, 300, 500, 20, 0, 0, 0], x=1000.0, y=y, heading=heading,
                 speed=2.0, target=1, events=list(events))


def _round_trip(msg, ros_type):
    raw = cdr.serialize(msg, ros_type)
    assert cdr.serialize(cdr.deserialize(raw, ros_type), ros_type) == raw
    return cdr.deserialize(raw, ros_type)


def test_odometry_is_the_pose_in_its_odom_frame_and_the_motion_the_body_made():
    # From tick 6 to 7 the body turned 10 degrees left and moved 2 d.u. along its heading (90).
    before = _sense(tick=6, heading=80.0, y=248.0)
    odom = _round_trip(messages.odometry(_sense(heading=90.0), before, CONFIG),
                       messages.ODOMETRY)
    assert (odom.pose.pose.position.x, odom.pose.pose.position.y) == (1.0, 0.25)
    q = odom.pose.pose.orientation
    assert math.isclose(2 * math.atan2(q.z, q.w), math.pi / 2)
    v = odom.twist.twist
    assert math.isclose(v.linear.x, 2.0 * 0.001 / 0.1)  # 2 d.u. a tick = 2 cm/s, forward
    assert abs(v.linear.y) < 1e-12
    assert math.isclose(v.angular.z, math.radians(10) / 0.1)
    assert odom.header.stamp.sec == 0 and odom.header.stamp.nanosec == 700_000_000
    # REP-105: the pose of base_link in the robot's odom frame.
    assert (odom.header.frame_id, odom.child_frame_id) == ("robot_2/odom", "robot_2/base_link")


def test_odometry_reads_still_against_a_wall_and_backwards_in_a_retrace():
    # Held by a wall: the Sense says speed 2 (what the body tries), the pose did not move.
    wall = messages.odometry(_sense(), _sense(tick=6), CONFIG).twist.twist
    assert (wall.linear.x, wall.linear.y, wall.angular.z) == (0.0, 0.0, 0.0)
    ahead = _sense(tick=6, y=253.0)  # it was 3 d.u. further on
    back = messages.odometry(_sense(), ahead, CONFIG).twist.twist
    assert math.isclose(back.linear.x, -0.03)
    # Senses lost in between: the motion over the ticks that passed, not over one.
    far = _sense(tick=5, y=246.0)
    assert math.isclose(messages.odometry(_sense(), far, CONFIG).twist.twist.linear.x, 0.02)
    # No earlier Sense, or one from after a rewind: no motion known.
    assert messages.body_velocity(_sense(), None, CONFIG) == (0.0, 0.0, 0.0)
    assert messages.body_velocity(_sense(tick=3), _sense(tick=9), CONFIG) == (0.0, 0.0, 0.0)


def test_tf_is_odom_to_base_link_and_a_static_map_to_odom():
    t = messages.transform(_sense(), CONFIG)
    assert (t.header.frame_id, t.child_frame_id) == ("robot_2/odom", "robot_2/base_link")
    assert (t.transform.translation.x, t.transform.translation.y) == (1.0, 0.25)
    static = _round_trip(messages.tf([messages.static_transform(2, CONFIG)]),
                         messages.TF_MESSAGE).transforms[0]
    assert (static.header.frame_id, static.child_frame_id) == ("map", "robot_2/odom")
    assert (static.header.stamp.sec, static.header.stamp.nanosec) == (0, 0)
    r, d = static.transform.rotation, static.transform.translation
    assert (r.x, r.y, r.z, r.w, d.x, d.y, d.z) == (0, 0, 0, 1, 0, 0, 0)


def _drawn(scan) -> list[int]:
    """The bins laser_geometry (rviz2's LaserScan display) turns into points: a range
    below range_max and at least range_min."""
    return [i for i, r in enumerate(scan.ranges) if scan.range_min <= r < scan.range_max]


def test_rviz2_draws_every_light_sensor_and_every_ir_sensor_that_sees_something():
    readings = [1, 100, 511, 1023, 0, 0, 0, 0]
    ir = _round_trip(messages.ir_scan(_sense(ir=readings), BODY, CONFIG), messages.LASER_SCAN)
    bins = BODY.scan_bins()
    assert _drawn(ir) == sorted(bins[:4])  # a reading of 0 is +inf: nothing there
    light = _round_trip(messages.light_scan(_sense(), BODY, CONFIG), messages.LASER_SCAN)
    assert _drawn(light) == sorted(bins)  # on the rim, coloured by intensity
    assert [light.intensities[b] for b in bins] == [0, 10, 300, 500, 20, 0, 0, 0]


def test_the_arena_and_the_worlds_facts_are_messages_rviz2_and_ros2_topic_echo_read():
    info = {"scenario": {"name": "t", "width": 1000, "height": 500,
                         "obstacles": [{"x0": 100, "y0": 100, "x1": 300, "y1": 200}],
                         "targets": [{"x": 900, "y": 400}, {"x": 100, "y": 400}]},
            "config": {"capture_radius": 50.0}, "tick": 7, "robots": [0, 1]}
    markers = _round_trip(messages.arena_markers(info, CONFIG), messages.MARKER_ARRAY).markers
    assert [(mk.ns, mk.id) for mk in markers] == [("walls", 0), ("obstacles", 0),
                                                   ("targets", 0), ("targets", 1)]
    assert {mk.header.frame_id for mk in markers} == {"map"}
    box = markers[1]
    got = (box.pose.position.x, box.pose.position.y, box.scale.x, box.scale.y)
    assert all(math.isclose(a, b) for a, b in zip(got, (0.2, 0.15, 0.2, 0.1)))
    assert math.isclose(markers[2].scale.x, 0.1) and markers[2].text == "0"
    facts = json.loads(_round_trip(messages.world_facts(info), messages.STRING).data)
    assert facts["scenario"]["name"] == "t" and "tick" not in facts and "robots" not in facts


def test_ir_scan_puts_each_sensor_at_its_mount_and_inverts_the_worlds_model():
    body = BodyConfig()
    gaps = [5.0, 30.0, 60.0, 85.0]
    readings = [int(r) for r in proximity_reading(gaps, body)]
    scan = _round_trip(messages.ir_scan(_sense(ir=readings + [0, 0, 0, 0]), BODY, CONFIG),
                       messages.LASER_SCAN)
    bins = BODY.scan_bins()
    for k, gap in enumerate(gaps):
        angle = scan.angle_min + bins[k] * scan.angle_increment
        assert math.isclose(math.degrees(angle), body.sensor_mounts[k], abs_tol=1e-4)  # float32
        assert scan.intensities[bins[k]] == readings[k]
        assert abs(scan.ranges[bins[k]] / 0.001 - (body.radius + gap)) < 1.0  # readings are rounded
    assert math.isinf(scan.ranges[bins[4]])  # reading 0: nothing within range
    assert sum(not math.isnan(r) for r in scan.ranges) == 8


def test_events_and_grids_and_clock():
    ev = Event("capture", [0] * 8, [0] * 8, target=1, other=-1)
    (s,) = messages.event_strings(_sense(events=[ev]))
    assert _round_trip(s, messages.STRING).data == (
        '{"tick":7,"robot":2,"kind":"capture","target":1,"other":-1}')
    field = {"cell": 10.0, "rows": 2, "cols": 3, "sigma_max": 40,
             "kinds": bytes([0, 1, 2, 1, 0, 2]), "conc": bytes([0, 40, 1, 20, 0, 40])}
    att, rep = messages.occupancy_grids(field, 3, CONFIG)
    att, rep = _round_trip(att, messages.OCCUPANCY_GRID), _round_trip(rep, messages.OCCUPANCY_GRID)
    assert list(att.data) == [0, 100, 0, 50, 0, 0] and list(rep.data) == [0, 0, 2, 0, 0, 100]
    assert (att.info.width, att.info.height) == (3, 2)
    assert math.isclose(att.info.resolution, 0.01, rel_tol=1e-6)  # float32
    assert _round_trip(messages.clock(25, CONFIG), messages.CLOCK).clock.sec == 2


def _twist(vx, wz):
    return cdr.message(messages.TWIST, linear=cdr.message("geometry_msgs/msg/Vector3", x=vx,
                                                          y=0.0, z=0.0),
                       angular=cdr.message("geometry_msgs/msg/Vector3", x=0.0, y=0.0, z=wz))


@pytest.mark.parametrize("vx,wz,speed,expected", [
    (0.02, 0.0, 2.0, (0.0, 0)),          # 2 cm/s is 2 d.u. a tick: keep
    (0.04, 0.0, 2.0, (0.0, 1)),          # faster: one step up
    (0.0, 0.0, 2.0, (0.0, -1)),          # stop: slow down towards the slowest speed
    (0.0, 0.0, 0.5, (0.0, 0)),           # already the slowest: the body cannot stop
    (1.0, 0.0, 4.0, (0.0, 0)),           # beyond max_speed: clamped, keep
    (0.02, 1.0, 2.0, (-math.degrees(0.1), 0)),  # counter-clockwise is a negative turn
    (0.02, -10.0, 2.0, (15.0, 0)),       # clamped to max_turn
    (0.02, float("nan"), 2.0, (0.0, 0)),
])
def test_twist_maps_to_a_clamped_turn_and_speed_step(vx, wz, speed, expected):
    turn, step = messages.twist_command(_twist(vx, wz), speed, BODY, CONFIG)
    assert math.isclose(turn, expected[0], abs_tol=1e-9) and step == expected[1]


@pytest.mark.parametrize("argv,says", [
    (["--ros2", "--inprocess"], "not with --inprocess"),
    (["--robots", "2", "--ros2-drive", "2"], "robots 0..1"),
    (["--ros2-drive", "a"], "robot ids are integers"),
    (["--ros2-domain", "300"], "0..232"),
])
def test_launch_refuses_ros2_flags_it_cannot_run(argv, says, capsys):
    from antnav.launcher.command_line import parse_args
    with pytest.raises(SystemExit):
        parse_args(argv)
    assert says in capsys.readouterr().err


def test_launch_drives_the_robots_it_is_told_and_starts_no_brain_for_them():
    from antnav.launcher.command_line import parse_args
    from antnav.ros2 import launching
    assert launching.driven(parse_args(["--robots", "3", "--ros2-drive", "0,2"])) == {0, 2}
    assert launching.wanted(parse_args(["--ros2-domain", "3"]))
    assert not launching.wanted(parse_args([])) and launching.driven(parse_args([])) == set()


def test_the_drive_stands_still_until_a_twist_then_holds_it_and_refuses_garbage():
    import zenoh

    from antnav.base.protocol import Act, Keys, encode
    from antnav.base.transport import zenoh_config
    from antnav.ros2.drive import TwistDrive
    from antnav.ros2.rmw_node import Context

    # One session on loopback, no peers: its own puts reach its own subscribers.
    with zenoh.open(zenoh_config("peer", listen=["tcp/127.0.0.1:0"])) as session:
        keys = Keys()
        acts = session.declare_subscriber(keys.act(1), zenoh.handlers.FifoChannel(100))
        info = {"config": {"body": dict(BodyConfig().__dict__)}}
        drive = TwistDrive(session, Context(session), keys, info, frozenset({1}), CONFIG)

        def got() -> list[Act]:
            out = []
            for _ in range(50):  # local delivery is quick but not instant
                while (s := acts.try_recv()) is not None:
                    out.append(Act.from_wire(s.payload.to_bytes()))
                if out:
                    break
                time.sleep(0.01)
            return out

        sense = _sense(tick=0, robot=1)
        drive._apply("sense", 1, encode(sense), None)
        assert got() == []  # no Twist yet: no answer, the world waits
        drive._apply("twist", 1, b"garbage", None)
        drive._apply("twist", 1, cdr.serialize(_twist(0.04, 0.0), messages.TWIST), b"\x01\x02")
        assert drive.rejections.total == 2 and got() == []  # bad CDR, bad attachment
        att = Attachment(1, 0, bytes(16)).encode()
        drive._apply("twist", 1, cdr.serialize(_twist(0.04, 1.0), messages.TWIST), att)
        (first,) = got()  # the held Sense is answered on the first Twist
        assert (first.tick, first.speed_step) == (0, 1)
        assert math.isclose(first.turn, -math.degrees(0.1))
        drive._apply("sense", 1, encode(sense), None)  # the world resends it
        assert got() == [first]
        drive._apply("sense", 1, encode(_sense(tick=1, robot=1)), None)
        (second,) = got()  # the Twist holds
        assert (second.tick, second.turn) == (1, first.turn)
        drive.stop_event.set()
        drive.run()  # undeclares everything
        acts.undeclare()
