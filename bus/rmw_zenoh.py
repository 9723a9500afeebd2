"""What a ROS 2 node on rmw_zenoh puts on Zenoh: topic keys, liveliness tokens, QoS text and sample attachments.

From rmw_zenoh's design document (docs/design.md of ros2/rmw_zenoh, the Jazzy/Kilted format):

- **Topic key**: ``<domain_id>/<fully qualified topic, without its leading slash>/<DDS type name>/<RIHS01 hash>``,
  e.g. ``0/robot1/chatter/std_msgs::msg::dds_::String_/RIHS01_df66...``. The DDS type name of
  ``geometry_msgs/msg/Twist`` is ``geometry_msgs::msg::dds_::Twist_``; the hash is bus/ros2_type_hash.py's.
- **Liveliness tokens** (the graph: ``ros2 node list``, ``ros2 topic info``, matched-publisher counts), one per
  node and one per publisher or subscription, held as long as the entity lives:
  ``@ros2_lv/<domain_id>/<session zid>/<node_id>/<node_id>/NN/<enclave>/<namespace>/<node name>`` and
  ``@ros2_lv/<domain_id>/<session zid>/<node_id>/<entity_id>/<MP|MS>/<enclave>/<namespace>/<node name>/
  <topic>/<DDS type name>/<RIHS01 hash>/<QoS>``, where ``enclave``, ``namespace`` and ``topic`` are mangled
  (each ``/`` replaced by ``%``; an empty one is ``%``).
- **QoS text**: ``<reliability>:<durability>:<history>,<depth>:<deadline s>,<deadline ns>:<lifespan s>,
  <lifespan ns>:<liveliness>,<lease s>,<lease ns>``, each value rmw's enum number and left empty where it
  equals rmw_zenoh's default (reliable, volatile, keep last, depth 42, infinite durations, automatic
  liveliness). rclcpp's ``QoS(10)`` is ``::,10:,:,:,,``.
- **Attachment** of every sample: the publisher's sequence number (int64, little endian), the source
  timestamp (int64 ns since the UNIX epoch, little endian), the GID's length (one byte, 16) and the
  16-byte publisher GID: 33 bytes, zenoh-ext's serialization of (int64, int64, bytes). Checked against
  eclipse-zenoh's own ``zenoh.ext`` serializer (tests/test_rmw_zenoh.py).

The GID: rmw_zenoh derives its 16 bytes from a hash of the entity's token; here they are the first 16 bytes of
the token's SHA-256. Receivers only compare GIDs (to tell publishers apart), so any stable 16 bytes will do.
This module knows nothing of robots; world/ros2_transport.py uses it.
"""

from __future__ import annotations

import hashlib
import struct
from dataclasses import dataclass

from bus.ros2_type_hash import rihs01

ADMIN_SPACE = "@ros2_lv"
NODE, PUBLISHER, SUBSCRIPTION = "NN", "MP", "MS"
ENTITY_KINDS = (NODE, PUBLISHER, SUBSCRIPTION, "SS", "SC")
GID_SIZE = 16
ATTACHMENT = struct.Struct("<qqB16s")
"""sequence number, source timestamp (ns), GID length (16), GID."""
RELIABLE, BEST_EFFORT = 1, 2
TRANSIENT_LOCAL, VOLATILE = 1, 2
KEEP_LAST, KEEP_ALL = 1, 2
AUTOMATIC_LIVELINESS = 1
INFINITE = (0x7FFFFFFFFFFFFFFF, 0x7FFFFFFFFFFFFFFF)
"""rmw's RMW_DURATION_INFINITE as (sec, nsec), the default of deadline, lifespan and lease in rmw_zenoh."""


def dds_type_name(type_name: str) -> str:
    """``geometry_msgs/msg/Twist`` -> ``geometry_msgs::msg::dds_::Twist_`` (the name DDS and rmw_zenoh use)."""
    package, kind, name = type_name.split("/")
    return f"{package}::{kind}::dds_::{name}_"


def mangle(name: str) -> str:
    """A name as one key chunk: every ``/`` replaced by ``%``; an empty name is ``%``."""
    return name.replace("/", "%") or "%"


def topic_key(domain_id: int, topic: str, type_name: str) -> str:
    """The key expression rmw_zenoh publishes ``topic`` (absolute, ``/robot0/cmd_vel``) of ``type_name`` on."""
    return f"{int(domain_id)}/{topic.strip('/')}/{dds_type_name(type_name)}/{rihs01(type_name)}"


@dataclass(frozen=True)
class Qos:
    """A ROS 2 QoS profile as rmw's enums; the defaults are rclcpp's ``QoS(10)``."""

    reliability: int = RELIABLE
    durability: int = VOLATILE
    history: int = KEEP_LAST
    depth: int = 10
    deadline: tuple[int, int] = INFINITE
    lifespan: tuple[int, int] = INFINITE
    liveliness: int = AUTOMATIC_LIVELINESS
    lease: tuple[int, int] = INFINITE

    def text(self) -> str:
        """The token's QoS chunk: each value, or nothing where it is rmw_zenoh's default."""
        default = RMW_ZENOH_DEFAULT_QOS

        def value(mine, theirs) -> str:
            return "" if mine == theirs else str(mine)

        return ":".join([
            value(self.reliability, default.reliability),
            value(self.durability, default.durability),
            f"{value(self.history, default.history)},{value(self.depth, default.depth)}",
            ",".join(value(a, b) for a, b in zip(self.deadline, default.deadline)),
            ",".join(value(a, b) for a, b in zip(self.lifespan, default.lifespan)),
            ",".join([value(self.liveliness, default.liveliness)]
                     + [value(a, b) for a, b in zip(self.lease, default.lease)]),
        ])


RMW_ZENOH_DEFAULT_QOS = Qos(depth=42)
"""What rmw_zenoh leaves out of a token's QoS text (its defaults: depth 42, otherwise as ``Qos``)."""


def node_token(domain_id: int, zid: str, node_id: int, node_name: str, namespace: str = "", enclave: str = "") -> str:
    """The liveliness token of a node."""
    return (f"{ADMIN_SPACE}/{int(domain_id)}/{zid}/{node_id}/{node_id}/{NODE}/{mangle(enclave)}/{mangle(namespace)}/"
            f"{node_name}")


def entity_token(domain_id: int, zid: str, node_id: int, entity_id: int, kind: str, node_name: str, topic: str,
                 type_name: str, qos: Qos = Qos(), namespace: str = "", enclave: str = "") -> str:
    """The liveliness token of a publisher (``MP``) or a subscription (``MS``) of ``topic`` (absolute)."""
    if kind not in (PUBLISHER, SUBSCRIPTION):
        raise ValueError(f"kind: {kind!r} is not {PUBLISHER} or {SUBSCRIPTION}")
    return (f"{ADMIN_SPACE}/{int(domain_id)}/{zid}/{node_id}/{entity_id}/{kind}/{mangle(enclave)}/{mangle(namespace)}/"
            f"{node_name}/{mangle(topic)}/{dds_type_name(type_name)}/{rihs01(type_name)}/{qos.text()}")


@dataclass(frozen=True)
class Entity:
    """A liveliness token read back: who declared what."""

    domain_id: int
    zid: str
    node_id: int
    entity_id: int
    kind: str
    namespace: str
    node_name: str
    topic: str = ""
    dds_type: str = ""
    type_hash: str = ""
    qos: str = ""


def parse_token(key: str) -> Entity | None:
    """The entity a liveliness token names; None for a key that is not a well-formed rmw_zenoh token."""
    parts = key.split("/")
    if len(parts) not in (9, 13) or parts[0] != ADMIN_SPACE or parts[5] not in ENTITY_KINDS:
        return None
    if not (parts[1].isdigit() and parts[3].isdigit() and parts[4].isdigit()) or (len(parts) == 9) != (parts[5] == NODE):
        return None
    namespace = "" if parts[7] == "%" else parts[7].replace("%", "/")
    topic = dict(topic=parts[9].replace("%", "/"), dds_type=parts[10], type_hash=parts[11], qos=parts[12]) \
        if len(parts) == 13 else {}
    return Entity(int(parts[1]), parts[2], int(parts[3]), int(parts[4]), parts[5], namespace, parts[8], **topic)


def gid_of(token: str) -> bytes:
    """A stable 16-byte GID of the entity whose liveliness token is ``token``."""
    return hashlib.sha256(token.encode()).digest()[:GID_SIZE]


@dataclass(frozen=True)
class Attachment:
    sequence_number: int
    source_timestamp_ns: int
    source_gid: bytes

    def encode(self) -> bytes:
        if len(self.source_gid) != GID_SIZE:
            raise ValueError(f"source_gid: {len(self.source_gid)} bytes, a GID has {GID_SIZE}")
        return ATTACHMENT.pack(self.sequence_number, self.source_timestamp_ns, GID_SIZE, self.source_gid)


def decode_attachment(data: bytes | None) -> Attachment:
    """The attachment of an rmw_zenoh sample; ValueError when it is missing or malformed."""
    if data is None or len(data) != ATTACHMENT.size:
        raise ValueError(f"an rmw_zenoh attachment has {ATTACHMENT.size} bytes, got "
                         f"{'none' if data is None else len(data)}")
    sequence, stamp, length, gid = ATTACHMENT.unpack(data)
    if length != GID_SIZE:
        raise ValueError(f"GID length {length}, rmw_zenoh's is {GID_SIZE}")
    return Attachment(sequence, stamp, gid)
