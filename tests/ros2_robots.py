"""The ROS 2 side of a driver test: robots behind zenoh-bridge-ros2dds or on rmw_zenoh, played with real CDR bytes.

    python -m tests.ros2_robots '{"endpoint": "tcp/127.0.0.1:7500", "robots": [...], "silence": {...}}'
    python -m tests.ros2_robots '{..., "transport": "rmw_zenoh", "domain_id": 7}'

It opens a Zenoh router on ``endpoint``, as the bridge (or rmw_zenohd) does, and plays unicycle robots: each takes the
newest ``geometry_msgs/msg/Twist`` on its command key and publishes its pose at POSE_HZ, as a
``nav_msgs/msg/Odometry`` or a ``geometry_msgs/msg/PoseStamped``. Every message is encoded and decoded
with mcap-ros2-support's CDR serializer, an implementation the project did not write, from the
project's ``ros2msg`` definitions. ``silence``: robot ``robot`` stops publishing after ``after_s``
seconds (a robot whose mocap marker is lost). It prints ``{"ready": true}``, and on SIGTERM the Twists
each robot received and the last one.

With ``"transport": "rmw_zenoh"`` the robots are ROS 2 nodes on rmw_zenoh, written from its design document
and from implementations the project did not write: the keys ``<domain>/<topic>/<DDS type>/<RIHS01 hash>`` with
the hashes of the ``rosbags`` package, each pose sent with the attachment serialized by eclipse-zenoh's
``zenoh.ext`` (int64 sequence number, int64 timestamp, 16-byte GID), and each robot's node, command
subscription and pose publisher announced by liveliness tokens. A Twist is obeyed only if its attachment
deserializes (``zenoh.ext``) with a sequence number above the last; the driver's liveliness tokens are
collected and printed at the end, with, per robot, how many publishers its command subscription matched.
"""

from __future__ import annotations

import json
import math
import signal
import sys
import threading
import time

import zenoh
from zenoh.ext import Int64, ZDeserializeError, z_deserialize, z_serialize
from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic

from bus.ros2_messages import ODOMETRY, POSE_STAMPED, TWIST, schema_text

POSE_HZ = 30.0
STEP_S = 0.005


def _codecs(type_name: str):
    name = type_name.replace("/msg/", "/")
    text = schema_text(type_name)
    return generate_dynamic(name, text)[name], serialize_dynamic(name, text)[name]


class RmwZenohSide:
    """What rmw_zenoh would put on Zenoh for the robots' nodes (docs/design.md of ros2/rmw_zenoh)."""

    def __init__(self, session, domain_id: int):
        from rosbags.typesys import Stores, get_typestore

        self.session, self.domain_id, self.zid = session, domain_id, str(session.info.zid())
        self.hash = get_typestore(Stores.ROS2_JAZZY).hash_rihs01
        self.tokens, self.seen, self.lock = [], set(), threading.Lock()
        self.graph = session.liveliness().declare_subscriber(f"@ros2_lv/{domain_id}/**", self._seen, history=True)

    def _seen(self, sample) -> None:
        with self.lock:
            self.seen.add(str(sample.key_expr))

    @staticmethod
    def dds(type_name: str) -> str:
        package, kind, name = type_name.split("/")
        return f"{package}::{kind}::dds_::{name}_"

    def key(self, topic: str, type_name: str) -> str:
        return f"{self.domain_id}/{topic.strip('/')}/{self.dds(type_name)}/{self.hash(type_name)}"

    def announce(self, node_id: int, namespace: str, node: str, entities: list[tuple[str, str, str]]) -> None:
        """A node's token and, per (kind, topic, type), its entity's, with rclcpp's default QoS(10)."""
        mangled = namespace.replace("/", "%") or "%"
        prefix = f"@ros2_lv/{self.domain_id}/{self.zid}/{node_id}"
        self.tokens.append(self.session.liveliness().declare_token(f"{prefix}/{node_id}/NN/%/{mangled}/{node}"))
        for entity_id, (kind, topic, type_name) in enumerate(entities, start=10):
            qualified = "/" + topic.strip("/")
            self.tokens.append(self.session.liveliness().declare_token(
                f"{prefix}/{entity_id}/{kind}/%/{mangled}/{node}/{qualified.replace('/', '%')}/{self.dds(type_name)}/"
                f"{self.hash(type_name)}/::,10:,:,:,,"))

    def driver_tokens(self) -> list[str]:
        with self.lock:
            return sorted(key for key in self.seen if f"/{self.zid}/" not in key)

    def matched_publishers(self, topic: str, type_name: str) -> int:
        return sum(1 for key in self.driver_tokens() if "/MP/%/%/" in key
                   and key.endswith(f"/{topic.replace('/', '%')}/{self.dds(type_name)}/{self.hash(type_name)}/::,10:,:,:,,"))


def main(argv: list[str] | None = None) -> int:
    spec = json.loads((argv or sys.argv[1:])[0])
    rmw = spec.get("transport", "bridge") == "rmw_zenoh"
    decode_twist, _ = _codecs(TWIST)
    _, encode_odometry = _codecs(ODOMETRY)
    _, encode_pose = _codecs(POSE_STAMPED)
    config = zenoh.Config()
    config.insert_json5("mode", '"router"')
    config.insert_json5("listen/endpoints", json.dumps([spec["endpoint"]]))
    config.insert_json5("scouting/multicast/enabled", "false")
    robots = spec["robots"]
    state = [list(map(float, robot["start"])) for robot in robots]
    commands = [[0.0, 0.0] for _ in robots]
    received = [0] * len(robots)
    refused = [0] * len(robots)  # rmw_zenoh: Twists whose attachment did not deserialize or went backwards
    last_sequence = [0] * len(robots)
    lock = threading.Lock()
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    with zenoh.open(config) as session:
        side = RmwZenohSide(session, int(spec.get("domain_id", 0))) if rmw else None

        def on_twist(index):
            def handle(sample):
                if side is not None:
                    try:
                        sequence, _, gid = z_deserialize(tuple[Int64, Int64, bytes], sample.attachment)
                    except (ZDeserializeError, TypeError):
                        sequence, gid = -1, b""
                    with lock:
                        if len(gid) != 16 or sequence <= last_sequence[index]:
                            refused[index] += 1
                            return
                        last_sequence[index] = sequence
                twist = decode_twist(sample.payload.to_bytes())
                with lock:
                    commands[index] = [twist.linear.x, twist.angular.z]
                    received[index] += 1
            return handle
        pose_types = [POSE_STAMPED if robot["type"] != "odometry" else ODOMETRY for robot in robots]
        if side is not None:  # each robot a node in its namespace; a mocap pose comes from the mocap's node
            for i, robot in enumerate(robots):
                entities = [("MS", robot["cmd"], TWIST)]
                if robot["type"] == "odometry":
                    entities.append(("MP", robot["pose"], ODOMETRY))
                side.announce(i, f"/robot{i}", "base", entities)
            side.announce(len(robots), "", "mocap", [("MP", robot["pose"], POSE_STAMPED) for robot in robots
                                                     if robot["type"] != "odometry"])
        cmd_keys = [side.key(robot["cmd"], TWIST) if side else robot["cmd"] for robot in robots]
        pose_keys = [side.key(robot["pose"], kind) if side else robot["pose"] for robot, kind in zip(robots, pose_types)]
        subscribers = [session.declare_subscriber(key, on_twist(i)) for i, key in enumerate(cmd_keys)]
        publishers = [session.declare_publisher(key) for key in pose_keys]
        pose_gids = [bytes([i + 1] * 16) for i in range(len(robots))]
        pose_sequence = [0] * len(robots)

        def publish(i: int, data: bytes) -> None:
            if side is None:
                publishers[i].put(data)
                return
            pose_sequence[i] += 1
            publishers[i].put(data, attachment=z_serialize((Int64(pose_sequence[i]), Int64(time.time_ns()),
                                                             pose_gids[i])))
        print(json.dumps({"ready": True}), flush=True)
        started = last_pose = time.monotonic()
        silence = spec.get("silence") or {}
        while not stop.is_set():
            time.sleep(STEP_S)
            with lock:
                for pose, (v, w) in zip(state, commands):
                    pose[0] += STEP_S * v * math.cos(pose[2])
                    pose[1] += STEP_S * v * math.sin(pose[2])
                    pose[2] = math.atan2(math.sin(pose[2] + STEP_S * w), math.cos(pose[2] + STEP_S * w))
            now = time.monotonic()
            if now - last_pose < 1.0 / POSE_HZ:
                continue
            last_pose = now
            stamp = time.time()
            header = {"stamp": {"sec": int(stamp), "nanosec": int((stamp % 1) * 1e9)}, "frame_id": "arena"}
            for i, robot in enumerate(robots):
                if silence.get("robot") == i and now - started > silence["after_s"]:
                    continue
                with lock:
                    x, y, theta = state[i]
                    v, w = commands[i]
                pose = {"position": {"x": x, "y": y, "z": 0.0},
                        "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(theta / 2), "w": math.cos(theta / 2)}}
                if robot["type"] == "odometry":
                    message = {"header": header, "child_frame_id": f"robot{i}/base_link",
                               "pose": {"pose": pose, "covariance": [0.0] * 36},
                               "twist": {"twist": {"linear": {"x": v, "y": 0.0, "z": 0.0},
                                                   "angular": {"x": 0.0, "y": 0.0, "z": w}}, "covariance": [0.0] * 36}}
                    publish(i, encode_odometry(message))
                else:
                    publish(i, encode_pose({"header": header, "pose": pose}))
        for subscriber in subscribers:
            subscriber.undeclare()
        result = {"twists_received": received, "last_commands": commands, "final_poses": state}
        if side is not None:
            result.update(twists_refused=refused, driver_tokens=side.driver_tokens(),
                          matched_publishers=[side.matched_publishers("/" + robot["cmd"].strip("/"), TWIST)
                                              for robot in robots])
    print(json.dumps(result), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
