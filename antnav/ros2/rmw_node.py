"""A ROS 2 node on a Zenoh session, as rmw_zenoh makes one (the thin shell over :mod:`.wire`).

A :class:`Context` is rmw_zenoh's context: one Zenoh session, whose id names every entity, and
one counter numbering its nodes and their publishers and subscriptions. A node declares its
``NN`` liveliness token; a publisher its ``MP`` token and a Zenoh publisher on the topic's
key, and every sample carries the attachment; a subscription its ``MS`` token and a Zenoh
subscriber. A transient-local publisher is what rmw_zenoh makes of one (rmw_publisher_data.cpp):
a zenoh-ext AdvancedPublisher that keeps its last ``depth`` samples for late joiners, announces
itself for their detection and sends heartbeats so a reliable subscriber recovers what it
missed. ``ros2 node list``, ``ros2 topic list`` and ``ros2 topic echo`` on a ROS 2 machine
whose rmw_zenoh sessions reach the same Zenoh network find them (docs/ROS2.md).

Zenoh callbacks only hand what arrives to the handler given, which must not block
(docs/ZENOH.md: callbacks only queue work); publishing happens on the caller's thread.
"""

from __future__ import annotations

import itertools
import logging
import time
from collections.abc import Callable
from typing import Any

import zenoh
import zenoh.ext
from zenoh.handlers import RingChannel

from . import cdr
from .rmw import (
    ADMIN_SPACE,
    NODE,
    PUBLISHER,
    RELIABLE,
    SUBSCRIPTION,
    TRANSIENT_LOCAL,
    Attachment,
    AttachmentFormat,
    Distro,
    Entity,
    QoS,
    WireError,
    parse_token,
)

log = logging.getLogger(__name__)

# rmw_zenoh's heartbeat period of a reliable transient-local publisher
# (SAMPLE_MISS_DETECTION_HEARTBEAT_PERIOD, sporadic).
HEARTBEAT_S = 0.5

# (payload, attachment or None) of one sample, for a subscription's handler.
SampleHandler = Callable[[bytes, bytes | None], None]


class Context:
    def __init__(self, session: zenoh.Session, domain: int = 0, enclave: str = "/",
                 attachment: AttachmentFormat = AttachmentFormat.COMPACT,
                 distro: Distro = Distro.JAZZY) -> None:
        self.session, self.domain, self.enclave = session, domain, enclave
        self.attachment, self.distro = attachment, distro
        self.zid = str(session.zid())
        self._ids = itertools.count()  # rmw_zenoh numbers nodes and entities from one counter
        self.nodes: list[Node] = []
        self.peers = PeerWatch(self)

    def next_id(self) -> int:
        return next(self._ids)

    def node(self, name: str, namespace: str = "/") -> Node:
        node = Node(self, name, namespace)
        self.nodes.append(node)
        return node

    def close(self) -> None:
        self.peers.close()
        for node in self.nodes:
            node.close()
        self.nodes.clear()


class PeerWatch:
    """Warns, once per peer session, when the ROS 2 graph shows a form of rmw_zenoh we do not
    speak: its tokens' type hashes (Humble's ``TypeHashNotSupported`` against our ``RIHS01``
    or the other way round, where no data would flow) or its attachments (the labelled form
    of Jazzy 0.2.0-0.2.3 and Humble 0.1.0-0.1.1). Tokens arrive on a ring channel, read by
    :meth:`poll` on the caller's thread (a handful a second at most)."""

    def __init__(self, context: Context) -> None:
        self.context = context
        self.warned: set[str] = set()
        self._tokens: Any = None

    def start(self) -> None:
        if self._tokens is None:
            self._tokens = self.context.session.liveliness().declare_subscriber(
                f"{ADMIN_SPACE}/{self.context.domain}/**", RingChannel(256), history=True)

    def poll(self) -> None:
        if self._tokens is None:
            return
        while (sample := self._tokens.try_recv()) is not None:
            if sample.kind == zenoh.SampleKind.PUT:
                self.token(str(sample.key_expr))

    def token(self, token: str) -> None:
        try:
            entity = parse_token(token)
        except WireError:
            return
        if entity.kind == NODE or entity.zid == self.context.zid:
            return
        theirs, ours = Distro.hashes_of(entity.type_hash), self.context.distro.hash_form
        if theirs != ours:
            hint = ("--ros2-distro humble" if theirs == "none"
                    else "--ros2-distro jazzy, kilted or rolling")
            self._warn(entity.zid, f"ROS 2 peer {entity.fqn} (session {entity.zid}) writes "
                       f"type hashes of form {theirs!r}, we {ours!r} ({self.context.distro.value}"
                       f"): no data flows between us; start with {hint} (docs/ROS2.md)")

    def attachment(self, raw: bytes, topic: str) -> None:
        """A received sample's attachment: warn if its form is not the one we write."""
        form = AttachmentFormat.of(raw)
        if form is not self.context.attachment:
            self._warn(f"attachment:{topic}", f"a ROS 2 peer sends {form.value} attachments "
                       f"on {topic}, we write {self.context.attachment.value}: its rmw_zenoh "
                       f"cannot read ours; start with --ros2-attachment {form.value} "
                       "(docs/ROS2.md)")

    def _warn(self, key: str, text: str) -> None:
        if key not in self.warned:
            self.warned.add(key)
            log.warning("%s", text)

    def close(self) -> None:
        if self._tokens is not None:
            self._tokens.undeclare()
            self._tokens = None


class Node:
    def __init__(self, context: Context, name: str, namespace: str = "/") -> None:
        self.context = context
        node_id = context.next_id()
        self.entity = Entity(domain=context.domain, zid=context.zid, node_id=node_id,
                             entity_id=node_id, kind=NODE, enclave=context.enclave,
                             namespace=namespace, node_name=name)
        self._declared: list[Any] = [
            context.session.liveliness().declare_token(self.entity.token)]
        self.publishers: list[Publisher] = []

    def _endpoint(self, kind: str, topic: str, ros_type: str, qos: QoS) -> Entity:
        e = self.entity
        return Entity(domain=e.domain, zid=e.zid, node_id=e.node_id,
                      entity_id=self.context.next_id(), kind=kind, enclave=e.enclave,
                      namespace=e.namespace, node_name=e.node_name, topic=topic,
                      ros_type=ros_type,
                      type_hash=self.context.distro.type_hash(cdr.type_hash(ros_type)), qos=qos)

    def publisher(self, topic: str, ros_type: str, qos: QoS = QoS()) -> Publisher:
        entity = self._endpoint(PUBLISHER, topic, ros_type, qos)
        publisher = Publisher(self.context, entity)
        self.publishers.append(publisher)
        return publisher

    def subscription(self, topic: str, ros_type: str, handler: SampleHandler,
                     qos: QoS = QoS()) -> Entity:
        """Subscribe ``topic``; ``handler`` gets each sample's payload and attachment."""
        entity = self._endpoint(SUBSCRIPTION, topic, ros_type, qos)
        session = self.context.session

        def on_sample(sample: zenoh.Sample) -> None:
            att = sample.attachment
            handler(sample.payload.to_bytes(), None if att is None else att.to_bytes())

        if qos.durability == TRANSIENT_LOCAL:
            # rmw_subscription_data.cpp: ask late-detected publishers' caches for their last
            # ``depth`` samples, and recover missed ones from a reliable publisher's heartbeats.
            # zenoh's stub makes periodic_queries required; at run time it defaults to None.
            recovery = (zenoh.ext.RecoveryConfig(heartbeat=True)  # type: ignore[call-arg]
                        if qos.reliability == RELIABLE else None)
            self._declared.append(zenoh.ext.declare_advanced_subscriber(
                session, entity.key, on_sample, recovery=recovery,
                history=zenoh.ext.HistoryConfig(detect_late_publishers=True,
                                                max_samples=qos.depth)))
        else:
            self._declared.append(session.declare_subscriber(entity.key, on_sample))
        self._declared.append(session.liveliness().declare_token(entity.token))
        return entity

    def close(self) -> None:
        for publisher in self.publishers:
            publisher.close()
        self.publishers.clear()
        for declared in reversed(self._declared):
            declared.undeclare()
        self._declared.clear()


class Publisher:
    """One topic's publisher: sequence numbers from 1, the GID of its token, a put per sample.
    Congestion control DROP, as rmw_zenoh's (a slow ROS 2 subscriber never holds us).
    Transient-local: an AdvancedPublisher with rmw_zenoh's options (the module's docstring)."""

    def __init__(self, context: Context, entity: Entity) -> None:
        self.entity, self.ros_type = entity, entity.ros_type
        self.gid = entity.gid
        self.format = context.attachment
        self.sequence_number = 1
        session = context.session
        qos = entity.qos or QoS()
        self.latched = qos.durability == TRANSIENT_LOCAL
        if self.latched:
            # zenoh's stub makes heartbeat required; at run time it defaults to None.
            miss = (zenoh.ext.MissDetectionConfig(  # type: ignore[call-arg]
                sporadic_heartbeat=HEARTBEAT_S) if qos.reliability == RELIABLE else None)
            self._publisher: Any = zenoh.ext.declare_advanced_publisher(
                session, entity.key, congestion_control=zenoh.CongestionControl.DROP,
                cache=zenoh.ext.CacheConfig(max_samples=qos.depth), publisher_detection=True,
                sample_miss_detection=miss)
        else:
            self._publisher = session.declare_publisher(
                entity.key, congestion_control=zenoh.CongestionControl.DROP)
        self._token = session.liveliness().declare_token(entity.token)

    @property
    def matched(self) -> bool:
        """Whether any subscriber anywhere matches this topic's key (zenoh's matching status):
        with none, there is nothing to build, serialize or send. Always for a transient-local
        one: its cache must hold the newest samples for whoever joins later."""
        # zenoh's stub types matching_status as bool; it is a MatchingStatus (zenoh 1.x):
        # hence _publisher is Any.
        return self.latched or self._publisher.matching_status.matching

    def publish(self, msg: Any) -> None:
        self.publish_raw(cdr.serialize(msg, self.ros_type))

    def publish_raw(self, payload: bytes) -> None:
        attachment = Attachment(self.sequence_number, time.time_ns(), self.gid)
        self._publisher.put(payload, attachment=attachment.encode(self.format))
        self.sequence_number += 1

    def close(self) -> None:
        self._token.undeclare()
        self._publisher.undeclare()
