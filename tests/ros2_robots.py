"""The ROS 2 side of a driver test: robots behind zenoh-bridge-ros2dds, played with real CDR bytes.

    python -m tests.ros2_robots '{"endpoint": "tcp/127.0.0.1:7500", "robots": [...], "silence": {...}}'

It opens a Zenoh router on ``endpoint``, as the bridge does, and plays unicycle robots: each takes the
newest ``geometry_msgs/msg/Twist`` on its command key and publishes its pose at POSE_HZ, as a
``nav_msgs/msg/Odometry`` or a ``geometry_msgs/msg/PoseStamped``. Every message is encoded and decoded
with mcap-ros2-support's CDR serializer, an implementation the project did not write, from the
project's ``ros2msg`` definitions. ``silence``: robot ``robot`` stops publishing after ``after_s``
seconds (a robot whose mocap marker is lost). It prints ``{"ready": true}``, and on SIGTERM the Twists
each robot received and the last one.
"""

from __future__ import annotations

import json
import math
import signal
import sys
import threading
import time

import zenoh
from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic

from bus.ros2_messages import ODOMETRY, POSE_STAMPED, TWIST, schema_text

POSE_HZ = 30.0
STEP_S = 0.005


def _codecs(type_name: str):
    name = type_name.replace("/msg/", "/")
    text = schema_text(type_name)
    return generate_dynamic(name, text)[name], serialize_dynamic(name, text)[name]


def main(argv: list[str] | None = None) -> int:
    spec = json.loads((argv or sys.argv[1:])[0])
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
    lock = threading.Lock()
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    with zenoh.open(config) as session:
        def on_twist(index):
            def handle(sample):
                twist = decode_twist(sample.payload.to_bytes())
                with lock:
                    commands[index] = [twist.linear.x, twist.angular.z]
                    received[index] += 1
            return handle
        subscribers = [session.declare_subscriber(robot["cmd"], on_twist(i)) for i, robot in enumerate(robots)]
        publishers = [session.declare_publisher(robot["pose"]) for robot in robots]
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
            for i, (robot, publisher) in enumerate(zip(robots, publishers)):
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
                    publisher.put(encode_odometry(message))
                else:
                    publisher.put(encode_pose({"header": header, "pose": pose}))
        for subscriber in subscribers:
            subscriber.undeclare()
    print(json.dumps({"twists_received": received, "last_commands": commands, "final_poses": state}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
