"""A ROS 2 node on a Zenoh session, as rmw_zenoh makes one (the thin shell over :mod:`.wire`).

A :class:`Context` is rmw_zenoh's context: one Zenoh session, whose id names every entity, and
one counter numbering its nodes and their publishers and subscriptions. A node declares its
``NN`` liveliness token; a publisher its ``MP`` token and a Zenoh publisher on the topic's
key, and every sample carries the attachment; a subscription its ``MS`` token and a Zenoh
subscriber. ``ros2 node list``, ``ros2 topic list`` and ``ros2 topic echo`` on a ROS 2 machine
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

from . import cdr
from .wire import NODE, PUBLISHER, SUBSCRIPTION, Attachment, AttachmentFormat, Entity, QoS

log = logging.getLogger(__name__)

# (payload, attachment or None) of one sample, for a subscription's handler.
SampleHandler = Callable[[bytes, bytes | None], None]


class Context:
    def __init__(self, session: zenoh.Session, domain: int = 0, enclave: str = "/",
                 attachment: AttachmentFormat = AttachmentFormat.COMPACT) -> None:
        self.session, self.domain, self.enclave = session, domain, enclave
        self.attachment = attachment
        self.zid = str(session.zid())
        self._ids = itertools.count()  # rmw_zenoh numbers nodes and entities from one counter
        self.nodes: list[Node] = []

    def next_id(self) -> int:
        return next(self._ids)

    def node(self, name: str, namespace: str = "/") -> Node:
        node = Node(self, name, namespace)
        self.nodes.append(node)
        return node

    def close(self) -> None:
        for node in self.nodes:
            node.close()
        self.nodes.clear()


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
                      ros_type=ros_type, type_hash=cdr.type_hash(ros_type), qos=qos)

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
    Congestion control DROP, as rmw_zenoh's (a slow ROS 2 subscriber never holds us)."""

    def __init__(self, context: Context, entity: Entity) -> None:
        self.entity, self.ros_type = entity, entity.ros_type
        self.gid = entity.gid
        self.format = context.attachment
        self.sequence_number = 1
        session = context.session
        self._publisher = session.declare_publisher(
            entity.key, congestion_control=zenoh.CongestionControl.DROP)
        self._token = session.liveliness().declare_token(entity.token)

    @property
    def matched(self) -> bool:
        """Whether any subscriber anywhere matches this topic's key (zenoh's matching status):
        with none, there is nothing to build, serialize or send."""
        # zenoh's stub types matching_status as bool; it is a MatchingStatus (zenoh 1.x).
        return self._publisher.matching_status.matching  # type: ignore[attr-defined]

    def publish(self, msg: Any) -> None:
        self.publish_raw(cdr.serialize(msg, self.ros_type))

    def publish_raw(self, payload: bytes) -> None:
        attachment = Attachment(self.sequence_number, time.time_ns(), self.gid)
        self._publisher.put(payload, attachment=attachment.encode(self.format))
        self.sequence_number += 1

    def close(self) -> None:
        self._token.undeclare()
        self._publisher.undeclare()
