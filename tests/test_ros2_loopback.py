"""The ROS 2 side against a real run, without ROS 2: a listener that reads the graph as
rmw_zenoh's graph cache does finds every publisher and subscription, decodes every sample and
attachment; a Twist published as rmw_zenoh publishes one drives a robot; and a run's results
are the same with --ros2 as without."""

from __future__ import annotations

import math
import queue
import threading
import time
from functools import partial

import pytest

pytest.importorskip("rosbags", reason='the ROS 2 side needs its extra: pip install -e ".[ros2]"')
pytest.importorskip("xxhash", reason='the ROS 2 side needs its extra: pip install -e ".[ros2]"')

import zenoh  # noqa: E402
import zenoh.ext  # noqa: E402
from swarm_helpers import Launch, alive, kill_all, load_summary, start_module  # noqa: E402

from antnav.base.transport import free_port, open_session  # noqa: E402
from antnav.ros2 import cdr, messages  # noqa: E402
from antnav.ros2.rmw import (  # noqa: E402
    ATTACHMENT_SIZE,
    NODE,
    PUBLISHER,
    SUBSCRIPTION,
    TRANSIENT_LOCAL,
    Attachment,
    WireError,
    parse_token,
)
from antnav.ros2.rmw_node import Context  # noqa: E402
from antnav.ros2.topics import LATCHED_QOS  # noqa: E402
from antnav.world.results import FIELD_FILE, comparable  # noqa: E402


class GraphCache:
    """What a ROS 2 machine's rmw_zenoh learns: every liveliness token of the domain, parsed
    and demangled as its graph cache does (a token it would refuse is counted), and every
    sample of every publisher found, with its attachment."""

    def __init__(self, session: zenoh.Session, domain: int = 0) -> None:
        self.session, self.lock = session, threading.Lock()
        self.entities, self.refused = {}, []
        self.samples: dict[str, list[tuple[bytes, bytes | None]]] = {}
        self._new: queue.SimpleQueue = queue.SimpleQueue()
        self._subscribers = []
        self._tokens = session.liveliness().declare_subscriber(
            f"@ros2_lv/{domain}/**", history=True,
            handler=lambda s: self._new.put((str(s.key_expr), s.kind)))

    def poll(self) -> None:
        """Take the tokens that arrived; subscribe each new publisher's key (not in a
        callback: docs/ZENOH.md)."""
        while True:
            try:
                token, kind = self._new.get_nowait()
            except queue.Empty:
                return
            if kind != zenoh.SampleKind.PUT:
                continue
            try:
                entity = parse_token(token)
            except WireError as exc:
                self.refused.append((token, str(exc)))
                continue
            self.entities[token] = entity
            if entity.kind == PUBLISHER and entity.key not in self.samples:
                self.samples[entity.key] = []
                handler = partial(self._sample, entity.key)
                if entity.qos.durability == TRANSIENT_LOCAL:
                    # As `ros2 topic echo` matches a latched publisher: transient local, so
                    # rmw_zenoh's subscriber asks the publisher's cache.
                    self._subscribers.append(zenoh.ext.declare_advanced_subscriber(
                        self.session, entity.key, handler, history=zenoh.ext.HistoryConfig(
                            detect_late_publishers=True, max_samples=entity.qos.depth)))
                else:
                    self._subscribers.append(self.session.declare_subscriber(entity.key,
                                                                             handler))

    def _sample(self, key: str, sample: zenoh.Sample) -> None:
        att = sample.attachment
        with self.lock:
            self.samples[key].append((sample.payload.to_bytes(),
                                      None if att is None else att.to_bytes()))

    def of(self, kind: str) -> dict[str, object]:
        return {e.topic or e.fqn: e for e in self.entities.values() if e.kind == kind}

    def wait_for(self, predicate, timeout: float = 60.0) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.poll()
            if predicate(self):
                return
            time.sleep(0.05)
        raise AssertionError(f"not seen in {timeout} s: {sorted(self.of(PUBLISHER))}")

    def close(self) -> None:
        for s in self._subscribers:
            s.undeclare()
        self._tokens.undeclare()


ROBOT_TOPICS = ("odom", "ir", "light", "events")
TYPES = {"odom": messages.ODOMETRY, "ir": messages.LASER_SCAN, "light": messages.LASER_SCAN,
         "events": messages.STRING}


def test_ros2_sees_every_topic_and_a_twist_drives_robot_1(tmp_path):
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    launch = Launch("--robots", "2", "--ticks", "150", "--scenario", "fig4", "--seed", "301",
                    "--port", str(port), "--ros2-drive", "1", "--out", str(tmp_path / "run"))
    session = cache = controller = None
    try:
        session = open_session("client", connect=[endpoint])
        cache = GraphCache(session)
        want = {f"/robot_{r}/{t}" for r in (0, 1) for t in ROBOT_TOPICS} | {
            "/tf", "/tf_static", "/clock", "/pheromone/attractive", "/pheromone/repulsive",
            "/arena", "/world_info"}
        # The run waits for robot 1's first Twist, so everything is declared by then.
        cache.wait_for(lambda c: want <= set(c.of(PUBLISHER)) and
                       "/robot_1/cmd_vel" in c.of(SUBSCRIPTION))
        assert {"/antnav_swarm", "/antnav_drive"} <= set(cache.of(NODE))
        assert cache.refused == []
        sub = cache.of(SUBSCRIPTION)["/robot_1/cmd_vel"]
        assert (sub.ros_type, sub.node_name) == (messages.TWIST, "antnav_drive")
        odom1 = cache.of(PUBLISHER)["/robot_1/odom"]
        assert odom1.ros_type == messages.ODOMETRY and odom1.type_hash.startswith("RIHS01_")
        time.sleep(0.5)
        assert not cache.samples[odom1.key][1:]  # at most tick 0's: robot 1 has no command yet
        # A display joining late, as rviz2's Map and MarkerArray displays subscribe
        # (transient local): the arena, published once at the start, and the static
        # transforms come from the publishers' caches.
        late: queue.SimpleQueue = queue.SimpleQueue()
        controller = Context(session)
        rviz = controller.node("rviz2")
        for topic, ros_type in (("/arena", messages.MARKER_ARRAY),
                                ("/tf_static", messages.TF_MESSAGE),
                                ("/pheromone/attractive", messages.OCCUPANCY_GRID)):
            rviz.subscription(topic, ros_type, lambda raw, att, t=topic, r=ros_type:
                              late.put((t, cdr.deserialize(raw, r))), LATCHED_QOS)
        served: dict[str, object] = {}
        while len(served) < 3:  # the field may be published meanwhile as well
            topic, msg = late.get(timeout=5)
            served.setdefault(topic, msg)
        assert {"walls", "targets"} <= {m.ns for m in served["/arena"].markers}
        assert [(t.header.frame_id, t.child_frame_id) for t in
                served["/tf_static"].transforms] == [("map", "robot_0/odom"),
                                                     ("map", "robot_1/odom")]
        assert served["/pheromone/attractive"].header.frame_id == "map"

        # A ROS 2 controller: its own node, a Twist as rmw_zenoh sends one (attachment too).
        cmd = controller.node("teleop").publisher("/robot_1/cmd_vel", messages.TWIST)
        assert cmd.entity.key == sub.key  # the key the drive subscribes
        cmd.publish(cdr.message(messages.TWIST,
                                linear=cdr.message("geometry_msgs/msg/Vector3", x=1.0, y=0.0,
                                                   z=0.0),
                                angular=cdr.message("geometry_msgs/msg/Vector3", x=0.0, y=0.0,
                                                    z=1.0)))
        code, out, err = launch.wait(timeout=120)
        assert code == 0, err
        cache.poll()
    finally:
        for thing in (controller, cache, session):
            if thing is not None:
                thing.close()
        launch.close()
    assert not [pid for pid in launch.seen_children if alive(pid)]

    publishers = cache.of(PUBLISHER)
    by_key: dict[str, dict[bytes, object]] = {}
    for entity in cache.entities.values():
        if entity.kind == PUBLISHER and entity.topic != "/robot_1/cmd_vel":
            by_key.setdefault(entity.key, {})[entity.gid] = entity
    # One publisher of each topic, the listener (the drive only subscribes cmd_vel).
    assert all(len(entities) == 1 for entities in by_key.values())
    assert {e.node_name for es in by_key.values() for e in es.values()} == {"antnav_swarm"}
    for key, entities in by_key.items():
        samples = cache.samples[key]
        if key.split("/")[2] == "events" and not samples:
            continue  # a robot may have met nothing
        assert samples, f"no sample on {key}"
        seqs: dict[bytes, list[int]] = {}
        for payload, raw in samples:
            att = Attachment.decode(raw)
            entity = entities[att.source_gid]  # the GID of a publisher on this key
            assert abs(att.source_timestamp - time.time_ns()) < 600e9
            seqs.setdefault(att.source_gid, []).append(att.sequence_number)
            cdr.deserialize(payload, entity.ros_type)  # every sample decodes
        for numbers in seqs.values():  # each publisher's numbers: from 1, one by one
            assert numbers == list(range(numbers[0], numbers[0] + len(numbers))), key
            assert numbers[0] >= 1

    odoms = [cdr.deserialize(p, messages.ODOMETRY)
             for p, _ in cache.samples[publishers["/robot_1/odom"].key]]
    assert {(o.header.frame_id, o.child_frame_id) for o in odoms} == {
        ("robot_1/odom", "robot_1/base_link")}
    # 1 m/s asks for more than the body's top speed: it reached 4 d.u. a tick (4 cm/s),
    # which the motion shows while no wall holds it; +1 rad/s counter-clockwise is a turn
    # of -5.7 degrees a tick, the heading growing.
    speeds = [o.twist.twist.linear.x for o in odoms]
    assert max(speeds) < 4 * 0.001 / 0.1 * 1.001  # a collision's push may add a hair
    # Moving near it: the twist is the mean velocity since the listener's last Sense, and a
    # loaded listener misses some (the hub drops what its full link cannot take), so over a
    # turn it measures chords, not the arc of one tick (sin(k/20)/(k/20) of it over k ticks).
    assert max(speeds) > 0.75 * 4 * 0.001 / 0.1, speeds
    turning = [o.twist.twist.angular.z for o in odoms[1:] if o.twist.twist.angular.z]
    assert turning and all(math.isclose(w, 1.0, rel_tol=1e-6) for w in turning[-3:])
    clocks = [cdr.deserialize(p, messages.CLOCK).clock
              for p, _ in cache.samples[publishers["/clock"].key]]
    ticks = [c.sec * 10 + round(c.nanosec / 1e8) for c in clocks]
    assert ticks == sorted(ticks) and ticks[-1] >= 100
    summary = load_summary(tmp_path / "run")
    assert summary["complete"] and summary["ticks"] == 150


def _twist(vx: float, wz: float):
    vec = "geometry_msgs/msg/Vector3"
    return cdr.message(messages.TWIST, linear=cdr.message(vec, x=vx, y=0.0, z=0.0),
                       angular=cdr.message(vec, x=0.0, y=0.0, z=wz))


def test_ros2_connect_publishes_on_the_ros2_sides_own_router_in_the_labelled_form(tmp_path):
    router_port, port = free_port(), free_port()
    ros_side = f"tcp/127.0.0.1:{router_port}"  # standing in for rmw_zenohd
    router = start_module("antnav.router", "--listen", ros_side)
    launch = Launch("--robots", "1", "--ticks", "300", "--port", str(port), "--ros2-drive", "0",
                    "--ros2-connect", ros_side, "--ros2-attachment", "labelled",
                    "--out", str(tmp_path / "run"))
    session = cache = controller = None
    try:
        session = open_session("client", connect=[ros_side])
        cache = GraphCache(session)
        cache.wait_for(lambda c: "/robot_0/cmd_vel" in c.of(SUBSCRIPTION)
                       and "/robot_0/odom" in c.of(PUBLISHER) and "/clock" in c.of(PUBLISHER))
        controller = Context(session)
        controller.node("teleop").publisher("/robot_0/cmd_vel", messages.TWIST).publish(
            _twist(0.02, 0.0))
        code, _, err = launch.wait(timeout=120)
        assert code == 0, err
        cache.poll()
    finally:
        for thing in (controller, cache, session):
            if thing is not None:
                thing.close()
        launch.close()
        kill_all([router])
    publishers = cache.of(PUBLISHER)
    for topic in ("/robot_0/odom", "/clock"):
        entity = publishers[topic]
        samples = cache.samples[entity.key]
        assert samples, topic
        for payload, raw in samples:  # Jazzy 0.2.0-0.2.3's form, as asked
            assert len(raw) > ATTACHMENT_SIZE and Attachment.decode(raw).source_gid == entity.gid
            cdr.deserialize(payload, entity.ros_type)


def test_a_runs_results_are_the_same_with_ros2_as_without(tmp_path):
    common = ("--robots", "3", "--ticks", "300", "--scenario", "fig4", "--seed", "302")
    for name, extra in (("plain", ()), ("ros2", ("--ros2", "--ros2-domain", "7"))):
        launch = Launch(*common, *extra, "--out", str(tmp_path / name))
        try:
            code, _, err = launch.wait(timeout=120)
        finally:
            launch.close()
        assert code == 0, err
    assert (tmp_path / "ros2" / "logs" / "ros2.log").exists()
    a, b = load_summary(tmp_path / "plain"), load_summary(tmp_path / "ros2")
    for s in (a, b):
        s.pop("rejections", None)
    assert comparable(a) == comparable(b)
    for name in ("events.csv", FIELD_FILE):
        assert (tmp_path / "plain" / name).read_text() == (tmp_path / "ros2" / name).read_text()
