"""What ROS users rely on of the run's topics, without ROS 2: every stamp at or before the
/clock it belongs to, /clock following a resumed world back, REP-105's transforms from one
publisher, late joiners served from rmw_zenoh's cache, and the distributions' forms (keys,
tokens, attachments) with a warning where a peer speaks another."""

from __future__ import annotations

import logging
import queue
import time

import pytest

pytest.importorskip("rosbags", reason='the ROS 2 side needs its extra: pip install -e ".[ros2]"')
pytest.importorskip("xxhash", reason='the ROS 2 side needs its extra: pip install -e ".[ros2]"')

import zenoh  # noqa: E402

from antnav.base.protocol import Sense  # noqa: E402
from antnav.base.settings.world_config import BodyConfig  # noqa: E402
from antnav.base.transport import free_port, zenoh_config  # noqa: E402
from antnav.ros2 import cdr, messages  # noqa: E402
from antnav.ros2.conventions import Ros2Config  # noqa: E402
from antnav.ros2.rmw import (  # noqa: E402
    PUBLISHER,
    TRANSIENT_LOCAL,
    TYPE_HASH_NOT_SUPPORTED,
    Attachment,
    AttachmentFormat,
    Distro,
    Entity,
    QoS,
    parse_token,
)
from antnav.ros2.rmw_node import Context  # noqa: E402
from antnav.ros2.topics import LATCHED_QOS, SwarmTopics  # noqa: E402

CONFIG = Ros2Config(publish_hz=0)  # every Sense, so each flush publishes
BODY = messages.Body.from_info({"config": {"body": dict(BodyConfig().__dict__)}})


class FakeNode:
    """A node that records what each of its publishers sends, in order."""

    def __init__(self) -> None:
        self.sent: list[tuple[str, object]] = []
        self.topics: list[str] = []

    def publisher(self, topic: str, ros_type: str, qos: QoS = QoS()):
        self.topics.append(topic)
        node = self

        class Pub:
            matched = True

            def publish(self, msg) -> None:
                node.sent.append((topic, msg))

        return Pub()


def _sense(tick: int, robot: int, y: float = 250.0) -> Sense:
    return Sense(tick=tick, robot=robot, ir=[0] * 8, light=[0] * 8, x=500.0, y=y, heading=90.0,
                 speed=2.0, target=0, events=[])


def _ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def _stamps(msg) -> list[int]:
    if hasattr(msg, "header"):
        return [_ns(msg.header.stamp)]
    return [_ns(t.header.stamp) for t in getattr(msg, "transforms", [])]


def _check_stamps_behind_clock(sent) -> list[int]:
    """Every stamp at or before the /clock last sent; the clocks, in order."""
    clock, clocks = -1, []
    for topic, msg in sent:
        if topic == "/clock":
            clock = _ns(msg.clock)
            clocks.append(clock)
        elif topic != "/tf_static":
            for s in _stamps(msg):
                assert s <= clock, f"{topic} stamped {s} ahead of /clock {clock}"
    return clocks


def test_every_stamp_goes_out_at_or_before_its_clock():
    node = FakeNode()
    topics = SwarmTopics(node, BODY, CONFIG)
    for tick in range(30):
        for robot in (0, 1, 2):  # Senses of one tick arrive robot by robot, flushes between
            topics.take(_sense(tick, robot, y=250.0 + 2 * tick))
            topics.flush(now=tick + robot / 10)
    clocks = _check_stamps_behind_clock(node.sent)
    assert clocks == sorted(clocks) and clocks[-1] == round(29 * 0.1 * 1e9)
    odoms = [msg for topic, msg in node.sent if topic == "/robot_1/odom"]
    assert len(odoms) == 30 and abs(odoms[-1].twist.twist.linear.x - 0.02) < 1e-12


def test_clock_follows_a_world_resumed_from_its_checkpoint():
    node = FakeNode()
    topics = SwarmTopics(node, BODY, CONFIG)
    for tick in range(50, 60):
        topics.take(_sense(tick, 0))
        topics.flush(now=float(tick))
    for tick in range(40, 45):  # the world restarted from its checkpoint of tick 40
        topics.take(_sense(tick, 0, y=260.0))
        topics.flush(now=float(100 + tick))
    clocks = _check_stamps_behind_clock(node.sent)
    ticks = [round(c / 1e8) for c in clocks]
    assert ticks == list(range(50, 60)) + list(range(40, 45))
    odoms = [msg for topic, msg in node.sent if topic == "/robot_0/odom"]
    # No velocity across the jump (the pose moved 10 d.u. "backwards in time").
    assert odoms[10].twist.twist.linear.x == 0.0 and _ns(odoms[10].header.stamp) == 4 * 10**9


def test_transforms_follow_rep_105_each_from_one_publisher():
    node = FakeNode()
    topics = SwarmTopics(node, BODY, CONFIG)
    for robot in (0, 1):
        topics.take(_sense(0, robot))
    topics.flush(now=0.0)
    assert node.topics.count("/tf") == 1 and node.topics.count("/tf_static") == 1
    static = [msg for topic, msg in node.sent if topic == "/tf_static"][-1]
    assert [(t.header.frame_id, t.child_frame_id) for t in static.transforms] == [
        ("map", "robot_0/odom"), ("map", "robot_1/odom")]  # the newest holds every robot's
    (moving,) = [msg for topic, msg in node.sent if topic == "/tf"]
    assert [(t.header.frame_id, t.child_frame_id) for t in moving.transforms] == [
        ("robot_0/odom", "robot_0/base_link"), ("robot_1/odom", "robot_1/base_link")]


def test_the_drive_publishes_nothing_the_listener_publishes():
    from antnav.base.protocol import Keys
    from antnav.ros2.drive import TwistDrive

    with zenoh.open(zenoh_config("peer", listen=["tcp/127.0.0.1:0"])) as session:
        context = Context(session)
        info = {"config": {"body": dict(BodyConfig().__dict__)}}
        drive = TwistDrive(session, context, Keys(), info, frozenset({0, 1}), CONFIG)
        assert [p.entity.topic for n in context.nodes for p in n.publishers] == []
        drive.stop_event.set()
        drive.run()


def _pair():
    """Two Zenoh sessions on loopback, the second a client of the first (as a ROS 2 machine
    joins a router), on a free port."""
    port = free_port()
    first = zenoh.open(zenoh_config("peer", listen=[f"tcp/127.0.0.1:{port}"]))
    second = zenoh.open(zenoh_config("client", connect=[f"tcp/127.0.0.1:{port}"]))
    return first, second


def test_a_late_transient_local_subscriber_gets_the_publishers_cache():
    first, second = _pair()
    try:
        ours = Context(first).node("antnav_swarm")
        grid = ours.publisher("/pheromone/attractive", messages.STRING, LATCHED_QOS)
        assert grid.entity.qos.durability == TRANSIENT_LOCAL
        assert grid.entity.token.endswith("/:1:,1:,:,:,,")  # as rmw_zenoh writes the QoS
        for n in range(3):
            grid.publish(cdr.message(messages.STRING, data=f"field {n}"))
        time.sleep(0.3)  # nobody listened: only the cache holds them
        got: queue.SimpleQueue = queue.SimpleQueue()
        theirs = Context(second).node("rviz2")
        theirs.subscription("/pheromone/attractive", messages.STRING,
                            lambda raw, att: got.put((raw, att)), LATCHED_QOS)
        raw, att = got.get(timeout=5)  # from the cache: nothing is published meanwhile
        assert cdr.deserialize(raw, messages.STRING).data == "field 2"  # depth 1: the newest
        assert Attachment.decode(att).source_gid == grid.gid
        with pytest.raises(queue.Empty):
            got.get(timeout=0.3)
    finally:
        second.close()
        first.close()


def test_humble_writes_no_type_hash_in_keys_and_tokens():
    jazzy = Distro.JAZZY.type_hash(cdr.type_hash(messages.ODOMETRY))
    assert jazzy.startswith("RIHS01_")
    assert Distro.HUMBLE.type_hash(jazzy) == TYPE_HASH_NOT_SUPPORTED
    with zenoh.open(zenoh_config("peer", listen=["tcp/127.0.0.1:0"])) as session:
        odom = Context(session, distro=Distro.HUMBLE).node("antnav_swarm").publisher(
            "/robot_0/odom", messages.ODOMETRY)
        assert odom.entity.key == \
            "0/robot_0/odom/nav_msgs::msg::dds_::Odometry_/TypeHashNotSupported"
        assert parse_token(odom.entity.token).type_hash == TYPE_HASH_NOT_SUPPORTED
        kilted = Context(session, distro=Distro.KILTED).node("k").publisher(
            "/robot_0/odom", messages.ODOMETRY)
        assert kilted.entity.key.endswith("/" + jazzy)


def _token(zid: str, type_hash: str) -> str:
    return Entity(domain=0, zid=zid, node_id=0, entity_id=3, kind=PUBLISHER, enclave="/",
                  namespace="/", node_name="talker", topic="/chatter",
                  ros_type="std_msgs/msg/String", type_hash=type_hash, qos=QoS()).token


def test_a_peer_speaking_another_form_is_warned_of_once(caplog):
    with zenoh.open(zenoh_config("peer", listen=["tcp/127.0.0.1:0"])) as session:
        peers = Context(session).peers  # we speak Jazzy
        humble = "aac3178e146ba6f1fc6e6a4085e77f21"
        with caplog.at_level(logging.WARNING):
            peers.token(_token("8b20917502ee955ac4476e0266340d5c",
                               cdr.type_hash("std_msgs/msg/String")))  # Jazzy: fine
            for _ in range(2):
                peers.token(_token(humble, TYPE_HASH_NOT_SUPPORTED))
            peers.attachment(Attachment(1, 0, bytes(16)).encode(AttachmentFormat.LABELLED),
                             "/robot_0/cmd_vel")
            peers.attachment(Attachment(1, 0, bytes(16)).encode(), "/robot_0/cmd_vel")
        warnings = [r.getMessage() for r in caplog.records]
        assert len(warnings) == 2
        assert humble in warnings[0] and "--ros2-distro humble" in warnings[0]
        assert "--ros2-attachment labelled" in warnings[1]
        # A Humble speaker is warned of a Jazzy peer, and its own tokens are not peers.
        ours = Context(session, distro=Distro.HUMBLE)
        caplog.clear()
        with caplog.at_level(logging.WARNING):
            ours.peers.token(_token(ours.zid, TYPE_HASH_NOT_SUPPORTED))
            ours.peers.token(_token(humble, cdr.type_hash("std_msgs/msg/String")))
        (warning,) = [r.getMessage() for r in caplog.records]
        assert "--ros2-distro jazzy" in warning


def test_the_peer_watch_reads_the_graphs_tokens():
    first, second = _pair()
    try:
        peers = Context(first).peers
        peers.start()
        humble = Context(second, distro=Distro.HUMBLE)
        humble.node("talker").publisher("/chatter", messages.STRING)
        deadline = time.monotonic() + 5
        while not peers.warned and time.monotonic() < deadline:
            peers.poll()
            time.sleep(0.05)
        assert peers.warned == {humble.zid}
        peers.close()
    finally:
        second.close()
        first.close()


def test_launch_passes_the_distro_to_both_processes():
    from antnav.launcher.command_line import parse_args
    from antnav.ros2 import launching

    args = parse_args(["--robots", "2", "--ros2-distro", "humble", "--ros2-drive", "1"])
    assert launching.wanted(args)

    class Procs:
        def __init__(self) -> None:
            self.argv: dict[str, tuple[str, ...]] = {}

        def start(self, name: str, module: str, *argv: str) -> str:
            self.argv[name] = argv
            return name

    procs = Procs()
    launching.start(args, procs, "tcp/127.0.0.1:7447", [], "run", lambda _: None)
    for name in ("ros2", "ros2-drive"):
        argv = procs.argv[name]
        assert argv[argv.index("--distro") + 1] == "humble"
    assert "--skip" not in procs.argv["ros2"]  # the listener publishes the driven robot too
    with pytest.raises(SystemExit):
        parse_args(["--ros2-distro", "iron"])
