"""Hardware in the loop: ROS 2 robots, reached through Zenoh, as the run's world (world/contract.py).

    phmarl ros2-driver exp.toml            # exp.toml: [world] backend = "external", a [bus] and a [ros2] table

The driver is the run's ``world`` member. It runs the world server (world/server.py) in real-time mode
with this backend in place of physics: every control period it sends each robot's command as a
``geometry_msgs/msg/Twist`` on its ``cmd_vel`` and takes the newest pose each robot sent, as
``geometry_msgs/msg/PoseStamped`` (a motion-capture topic) or ``nav_msgs/msg/Odometry`` (the robot's own
estimate), chosen per robot. A robot whose poses stop for ``pose_timeout_s`` is failed, as a dead agent
is: it is sent a zero Twist, reported not alive, and the others go on. At the end every robot is sent
a zero Twist.

**Wire format.** CDR payloads (bus/ros2_messages.py) over one of two transports (world/ros2_transport.py,
``[ros2] transport``): ``bridge``, the key expressions of ``zenoh-bridge-ros2dds`` (a ROS topic
``/robot0/cmd_vel`` is the key ``robot0/cmd_vel``, after the bridge's ``namespace``, ``key_prefix`` here), for
robots on DDS (TurtleBots, Gazebo models); or ``rmw_zenoh``, for robots whose ROS 2 runs on rmw_zenoh: the
driver is then a ROS 2 node of ``domain_id`` with rmw_zenoh's keys (type name and RIHS01 hash), liveliness
tokens and attachments (bus/rmw_zenoh.py). Either way the driver talks to the robots' Zenoh network
(``[ros2] connect``: the bridge, or an rmw_zenoh router ``rmw_zenohd``), not the run's router, so the run's
access control stays as it is.

**Recording.** Each Twist sent and each pose received is also put, as the same CDR bytes, on the run's
bus (``bus.ros2_messages.mirror_key``: ``phmarl/<run>/world/ros2/<i>/<type>/<topic>``); the recorder
writes them to the MCAP under their ROS topic names with ``ros2msg`` schemas and ``cdr`` encoding, which
ROS 2 tools and Foxglove read. ``phmarl ros2-driver`` (agents/hosts.py) starts the driver.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field

import numpy as np
import zenoh

from configuration import ConfigError, bounds, choices
from world.backend import BackendStep, wrap_angle
from bus.ros2_messages import POSE_DECODERS, TWIST, CdrError, PoseSample, encode_twist, mirror_key
from world.ros2_transport import TRANSPORTS, BridgeTransport, Ros2Transport, RmwZenohTransport

POSE_TYPES = ("odometry", "pose_stamped")


@dataclass(frozen=True)
class Ros2Config:
    """The ``[ros2]`` table: where the robots' ROS 2 topics are on Zenoh."""

    connect: tuple[str, ...] = ("tcp/127.0.0.1:7447",)
    """The Zenoh endpoints of the ROS 2 side (zenoh-bridge-ros2dds and rmw_zenohd both listen on 7447 by default)."""
    transport: str = field(default="bridge", metadata=choices(*TRANSPORTS))
    """``bridge``: robots on DDS behind zenoh-bridge-ros2dds; ``rmw_zenoh``: robots on ROS 2's Zenoh RMW."""
    key_prefix: str = ""
    """``bridge`` only: the bridge's ``namespace`` setting, prepended to every key; empty: none."""
    domain_id: int = field(default=0, metadata=bounds(0, 232))
    """``rmw_zenoh`` only: the robots' ``ROS_DOMAIN_ID``."""
    node_name: str = "phmarl_driver"
    """``rmw_zenoh`` only: the driver's ROS 2 node name (``ros2 node list`` shows ``/phmarl_driver``)."""
    namespace: str = "robot{i}"
    """Robot i's ROS namespace; ``{i}`` is replaced by its index in the run."""
    cmd_topic: str = "cmd_vel"
    """Relative to the namespace, or absolute (``/...``)."""
    pose_topic: str = "odom"
    pose_type: str = field(default="odometry", metadata=choices(*POSE_TYPES))
    pose_topics: tuple[str, ...] = ()
    """Per robot, its pose topic (e.g. ``/mocap/robot3/pose``); empty: ``pose_topic`` in every namespace."""
    pose_types: tuple[str, ...] = ()
    """Per robot, ``odometry`` or ``pose_stamped``; empty: ``pose_type`` for every robot."""
    pose_timeout_s: float = field(default=0.5, metadata=bounds(0.01, 60.0))
    """A robot without a new pose for this long is failed."""
    frame_id: str = "arena"
    """The frame the poses are expected in: the arena's, origin at its centre, x along its 3.2 m side."""

    def validate(self) -> None:
        for kind in self.pose_types:
            if kind not in POSE_TYPES:
                raise ConfigError(f"ros2.pose_types: {kind!r} is not one of {', '.join(POSE_TYPES)}")
        if not self.node_name or not self.node_name.replace("_", "a").isalnum() or self.node_name[0].isdigit():
            raise ConfigError(f"ros2.node_name: {self.node_name!r} is not a ROS 2 node name (letters, digits and _, "
                              f"not starting with a digit)")
        if self.key_prefix and self.transport != "bridge":
            raise ConfigError(f"ros2.key_prefix: the bridge's namespace; transport = {self.transport!r} has none")
        for endpoint in self.connect:
            if "/" not in endpoint:
                raise ConfigError(f"ros2.connect: {endpoint!r} is not a Zenoh endpoint like tcp/192.168.1.10:7447")

    def topic(self, robot: int, topic: str) -> str:
        """The absolute ROS topic name of robot ``robot``'s ``topic``."""
        return topic if topic.startswith("/") else f"/{self.namespace.format(i=robot).strip('/')}/{topic}"

    def open_transport(self, ros: zenoh.Session) -> Ros2Transport:
        if self.transport == "rmw_zenoh":
            return RmwZenohTransport(ros, self.domain_id, self.node_name)
        return BridgeTransport(ros, self.key_prefix)

    def robot_topics(self, n_robots: int) -> list[tuple[str, str, str]]:
        """Per robot: (command topic, pose topic, pose type)."""
        for name, values in (("pose_topics", self.pose_topics), ("pose_types", self.pose_types)):
            if values and len(values) != n_robots:
                raise ConfigError(f"ros2.{name}: needs one entry per robot ({n_robots}), got {len(values)}")
        return [(self.topic(i, self.cmd_topic), self.pose_topics[i] if self.pose_topics else self.topic(i, self.pose_topic),
                 self.pose_types[i] if self.pose_types else self.pose_type) for i in range(n_robots)]


class Ros2Robots:
    """A world backend whose robots are real: commands out as Twists, poses in (world/backend.py)."""

    def __init__(self, n_robots: int, control_period_s: float, config: Ros2Config, ros: zenoh.Session,
                 run_bus: zenoh.Session | None = None, run: str = "", start_timeout_s: float = 30.0):
        self.n_robots, self.control_period_s, self.config = n_robots, control_period_s, config
        self.ros, self.start_timeout_s = ros, start_timeout_s
        self.topics = config.robot_topics(n_robots)
        self.latest: list[PoseSample | None] = [None] * n_robots
        self.received_at = np.full(n_robots, -np.inf)
        self.velocity = np.zeros((n_robots, 2))
        self.lost = np.zeros(n_robots, dtype=bool)
        self.undecodable = np.zeros(n_robots, dtype=int)
        self.lock = threading.Lock()
        self.transport = config.open_transport(ros)
        self.transport_report: dict = {}
        self.command_publishers = [self.transport.publisher(cmd, TWIST) for cmd, _, _ in self.topics]
        for i, (_, pose, kind) in enumerate(self.topics):
            self.transport.subscribe(pose, POSE_DECODERS[kind][0], self._receiver(i), self._malformed(i))
        self.mirror = None
        if run_bus is not None:
            self.mirror = {}
            for i, (cmd, pose, kind) in enumerate(self.topics):
                self.mirror[(i, "cmd")] = run_bus.declare_publisher(mirror_key(run, i, TWIST, cmd))
                self.mirror[(i, "pose")] = run_bus.declare_publisher(mirror_key(run, i, POSE_DECODERS[kind][0], pose))

    def _malformed(self, robot: int):
        def count() -> None:
            with self.lock:
                self.undecodable[robot] += 1
        return count

    def _receiver(self, robot: int):
        kind = self.topics[robot][2]
        decode = POSE_DECODERS[kind][1]

        def on_pose(data: bytes) -> None:
            try:
                pose = decode(data)
            except (CdrError, ValueError, UnicodeError):
                with self.lock:
                    self.undecodable[robot] += 1
                return
            if not all(math.isfinite(v) for v in (pose.x_m, pose.y_m, pose.yaw_rad)):
                with self.lock:
                    self.undecodable[robot] += 1
                return
            now = time.monotonic()
            with self.lock:
                previous, previous_at = self.latest[robot], self.received_at[robot]
                if pose.v_m_s is not None:
                    self.velocity[robot] = (pose.v_m_s, pose.w_rad_s)
                elif previous is not None and now > previous_at:
                    dt = max(pose.stamp_s - previous.stamp_s, 1e-6) if pose.stamp_s > previous.stamp_s else now - previous_at
                    along = np.array([math.cos(previous.yaw_rad), math.sin(previous.yaw_rad)])
                    displacement = np.array([pose.x_m - previous.x_m, pose.y_m - previous.y_m])
                    self.velocity[robot] = (float(along @ displacement) / dt,
                                            float(wrap_angle(pose.yaw_rad - previous.yaw_rad)) / dt)
                self.latest[robot], self.received_at[robot] = pose, now
            if self.mirror is not None:
                self.mirror[(robot, "pose")].put(data)
        return on_pose

    def _step(self) -> BackendStep:
        now = time.monotonic()
        with self.lock:
            stale = (now - self.received_at) > self.config.pose_timeout_s
            newly_lost = stale & ~self.lost
            self.lost |= stale
            poses = np.array([(p.x_m, p.y_m, p.yaw_rad) if p is not None else (np.nan, np.nan, 0.0) for p in self.latest])
            velocities = np.where(self.lost[:, None], 0.0, self.velocity)
        for robot in np.flatnonzero(newly_lost):
            self._send(int(robot), 0.0, 0.0)
        poses = np.where(np.isnan(poses), 0.0, poses)  # a robot never heard from: failed, shown at the centre
        return BackendStep(poses=poses, velocities=velocities, lost=self.lost.copy())

    def _send(self, robot: int, v_m_s: float, w_rad_s: float) -> None:
        data = encode_twist(v_m_s, w_rad_s)
        self.command_publishers[robot](data)
        if self.mirror is not None:
            self.mirror[(robot, "cmd")].put(data)

    def reset(self, poses: np.ndarray) -> BackendStep:
        """Real robots cannot be placed: wait for every robot's first pose (``start_timeout_s``) and take the
        poses as they are; a robot that sends none is failed."""
        deadline = time.monotonic() + self.start_timeout_s
        while time.monotonic() < deadline:
            with self.lock:
                if all(p is not None for p in self.latest):
                    break
            time.sleep(0.01)
        return self._step()

    def step(self, commands: np.ndarray) -> BackendStep:
        """Send the commands (the server holds the control period); the newest poses are the step's result."""
        for robot in range(self.n_robots):
            if not self.lost[robot]:
                self._send(robot, float(commands[robot, 0]), float(commands[robot, 1]))
        return self._step()

    def close(self) -> None:
        for robot in range(self.n_robots):
            self._send(robot, 0.0, 0.0)
        self.transport_report = self.transport.report()  # the graph as it was at the end, before leaving it
        self.transport.close()
