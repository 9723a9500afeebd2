"""How the ROS 2 driver's messages reach the robots' ROS 2 graph over Zenoh: through zenoh-bridge-ros2dds, or as an
rmw_zenoh node (``[ros2] transport``).

Both carry the same CDR bytes (bus/ros2_messages.py); they differ in naming and in what goes with each sample:

- ``bridge``: robots on DDS behind ``zenoh-bridge-ros2dds``. A ROS topic ``/robot0/cmd_vel`` is the key
  ``robot0/cmd_vel`` (without its leading slash), after the bridge's ``namespace`` (``key_prefix``). Samples
  carry nothing else; the bridge does the DDS discovery.
- ``rmw_zenoh``: robots whose ROS 2 runs on rmw_zenoh (Tier 1 in Kilted, available for Jazzy and Humble) are on
  Zenoh already. The driver is then one ROS 2 node (``node_name``) in ``domain_id``, as rmw_zenoh names it
  (bus/rmw_zenoh.py): topic keys with the type's DDS name and RIHS01 hash, liveliness tokens for the node,
  each command publisher and each pose subscription (so that ``ros2 topic info`` lists them and the robots'
  subscriptions count the driver as matched), and on every command the attachment rmw_zenoh expects
  (sequence number, source timestamp, GID). A pose without a well-formed attachment is dropped and counted;
  gaps in a publisher's sequence numbers are counted as lost poses. The driver reads the graph back
  (the robots' tokens) and reports, per topic, the ROS 2 entities it was matched with.

A transport knows topics, types and bytes; nothing of robots or of the run.
"""

from __future__ import annotations

import threading
import time
from typing import Callable, Protocol

import zenoh

from bus import rmw_zenoh

TRANSPORTS = ("bridge", "rmw_zenoh")
OnMessage = Callable[[bytes], None]


class Ros2Transport(Protocol):
    def publisher(self, topic: str, type_name: str) -> Callable[[bytes], None]:
        """A function that publishes CDR bytes on ``topic`` (absolute)."""

    def subscribe(self, topic: str, type_name: str, on_message: OnMessage, on_malformed: Callable[[], None]) -> None:
        """Call ``on_message`` with each sample's CDR bytes, ``on_malformed`` for a sample the transport refuses."""

    def report(self) -> dict:
        """What the transport saw, for the driver's result."""

    def close(self) -> None: ...


class BridgeTransport:
    """Keys as zenoh-bridge-ros2dds routes ROS topics."""

    def __init__(self, session: zenoh.Session, key_prefix: str = ""):
        self.session, self.key_prefix = session, key_prefix
        self.subscribers: list = []

    def key(self, topic: str) -> str:
        return "/".join(part for part in (self.key_prefix.strip("/"), topic.strip("/")) if part)

    def publisher(self, topic: str, type_name: str) -> Callable[[bytes], None]:
        return self.session.declare_publisher(self.key(topic)).put

    def subscribe(self, topic: str, type_name: str, on_message: OnMessage, on_malformed: Callable[[], None]) -> None:
        self.subscribers.append(self.session.declare_subscriber(
            self.key(topic), lambda sample: on_message(sample.payload.to_bytes())))

    def report(self) -> dict:
        return {"transport": "bridge"}

    def close(self) -> None:
        for subscriber in self.subscribers:
            subscriber.undeclare()


class RmwZenohTransport:
    """The driver as one rmw_zenoh node: its keys, tokens and attachments (bus/rmw_zenoh.py)."""

    NODE_ID = 0

    def __init__(self, session: zenoh.Session, domain_id: int, node_name: str, qos: rmw_zenoh.Qos = rmw_zenoh.Qos()):
        self.session, self.domain_id, self.node_name, self.qos = session, domain_id, node_name, qos
        self.zid = str(session.info.zid())
        self.lock = threading.Lock()
        self.tokens = [session.liveliness().declare_token(
            rmw_zenoh.node_token(domain_id, self.zid, self.NODE_ID, node_name))]
        self.next_entity_id = 1
        self.subscribers: list = []
        self.ours: list[tuple[str, str, str]] = []  # (kind, topic, type name) of every entity declared
        self.sequence_gaps: dict[str, int] = {}
        self.graph: dict[str, rmw_zenoh.Entity] = {}  # the other entities of the domain, by token
        self.graph_subscriber = session.liveliness().declare_subscriber(
            f"{rmw_zenoh.ADMIN_SPACE}/{domain_id}/**", self._on_token, history=True)

    def _on_token(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        entity = rmw_zenoh.parse_token(key)
        if entity is None or entity.zid == self.zid:
            return
        with self.lock:
            if sample.kind == zenoh.SampleKind.DELETE:
                self.graph.pop(key, None)
            else:
                self.graph[key] = entity

    def _declare(self, kind: str, topic: str, type_name: str) -> str:
        token = rmw_zenoh.entity_token(self.domain_id, self.zid, self.NODE_ID, self.next_entity_id, kind,
                                       self.node_name, topic, type_name, self.qos)
        self.next_entity_id += 1
        self.tokens.append(self.session.liveliness().declare_token(token))
        self.ours.append((kind, topic, type_name))
        return token

    def publisher(self, topic: str, type_name: str) -> Callable[[bytes], None]:
        token = self._declare(rmw_zenoh.PUBLISHER, topic, type_name)
        publisher = self.session.declare_publisher(rmw_zenoh.topic_key(self.domain_id, topic, type_name))
        gid, sequence = rmw_zenoh.gid_of(token), [0]

        def put(data: bytes) -> None:
            sequence[0] += 1  # rmw_zenoh's first sample is number 1
            publisher.put(data, attachment=rmw_zenoh.Attachment(sequence[0], time.time_ns(), gid).encode())
        return put

    def subscribe(self, topic: str, type_name: str, on_message: OnMessage, on_malformed: Callable[[], None]) -> None:
        self._declare(rmw_zenoh.SUBSCRIPTION, topic, type_name)
        last: dict[bytes, int] = {}
        self.sequence_gaps[topic] = 0

        def on_sample(sample: zenoh.Sample) -> None:
            try:
                attachment = rmw_zenoh.decode_attachment(
                    None if sample.attachment is None else sample.attachment.to_bytes())
            except ValueError:
                on_malformed()
                return
            previous = last.get(attachment.source_gid)
            if previous is not None and attachment.sequence_number > previous + 1:
                with self.lock:
                    self.sequence_gaps[topic] += attachment.sequence_number - previous - 1
            last[attachment.source_gid] = max(attachment.sequence_number, previous or 0)
            on_message(sample.payload.to_bytes())
        self.subscribers.append(self.session.declare_subscriber(
            rmw_zenoh.topic_key(self.domain_id, topic, type_name), on_sample))

    def matched(self) -> list[dict]:
        """Per entity of ours: the other nodes' entities of the opposite kind on its topic, with the same type hash
        (matched) and with another (a type mismatch: rmw_zenoh would not deliver between them)."""
        with self.lock:
            graph = list(self.graph.values())
        rows = []
        for kind, topic, type_name in self.ours:
            other = rmw_zenoh.SUBSCRIPTION if kind == rmw_zenoh.PUBLISHER else rmw_zenoh.PUBLISHER
            peers = [entity for entity in graph if entity.kind == other and entity.topic == topic]
            same = [entity for entity in peers if entity.type_hash == rmw_zenoh.rihs01(type_name)]
            rows.append({"kind": kind, "topic": topic, "type": type_name,
                         "matched": sorted(f"{e.namespace.rstrip('/')}/{e.node_name}" for e in same),
                         "type_mismatch": sorted(f"{e.namespace.rstrip('/')}/{e.node_name}: {e.dds_type} {e.type_hash}"
                                                 for e in peers if e not in same)})
        return rows

    def report(self) -> dict:
        with self.lock:
            gaps = dict(self.sequence_gaps)
        return {"transport": "rmw_zenoh", "domain_id": self.domain_id, "zid": self.zid, "node": self.node_name,
                "entities": self.matched(), "lost_poses": gaps}

    def close(self) -> None:
        for subscriber in self.subscribers:
            subscriber.undeclare()
        self.graph_subscriber.undeclare()
        for token in self.tokens:
            token.undeclare()
