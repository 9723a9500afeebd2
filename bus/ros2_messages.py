"""The ROS 2 messages a robot is driven by, in CDR as ROS 2 puts them on the wire, and their ``ros2msg`` schemas.

``geometry_msgs/msg/Twist`` (commands), ``geometry_msgs/msg/PoseStamped`` (a motion-capture pose) and
``nav_msgs/msg/Odometry`` (a robot's own estimate). The bytes are what DDS, ``zenoh-bridge-ros2dds``
and rmw_zenoh carry: a 4-byte encapsulation header (``00 01 00 00``: plain CDR, little endian) and
then the fields in order, each aligned to its own size (8 at most) counted from the end of the header;
a string is a uint32 length counting its terminating NUL, the bytes and the NUL. Both byte orders are
read; little endian is written. Checked against an implementation we did not write (mcap-ros2-support's
serializer and deserializer, tests/test_ros2_driver.py).

``SCHEMAS`` holds each type's definition in the concatenated form MCAP's ``ros2msg`` encoding and
Foxglove expect: the type's own fields, then every type it uses after a line of 80 ``=`` and
``MSG: package/Type``.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

ENCAPSULATION_LITTLE = b"\x00\x01\x00\x00"
ENCAPSULATION_BIG = b"\x00\x00\x00\x00"
SEPARATOR = "=" * 80


class CdrError(ValueError):
    """Bytes that are not a well-formed CDR message of the expected type."""


class CdrWriter:
    def __init__(self) -> None:
        self.body = bytearray()

    def _align(self, size: int) -> None:
        self.body.extend(b"\x00" * ((-len(self.body)) % size))

    def float64(self, *values: float) -> None:
        self._align(8)
        self.body.extend(struct.pack(f"<{len(values)}d", *values))

    def int32(self, value: int) -> None:
        self._align(4)
        self.body.extend(struct.pack("<i", value))

    def uint32(self, value: int) -> None:
        self._align(4)
        self.body.extend(struct.pack("<I", value))

    def string(self, text: str) -> None:
        data = text.encode() + b"\x00"
        self.uint32(len(data))
        self.body.extend(data)

    def message(self) -> bytes:
        return ENCAPSULATION_LITTLE + bytes(self.body)


class CdrReader:
    def __init__(self, data: bytes) -> None:
        if len(data) < 4 or data[:4] not in (ENCAPSULATION_LITTLE, ENCAPSULATION_BIG):
            raise CdrError("not plain CDR: the encapsulation header must be 00 01 00 00 or 00 00 00 00")
        self.order = "<" if data[:4] == ENCAPSULATION_LITTLE else ">"
        self.body, self.offset = memoryview(data)[4:], 0

    def _take(self, size: int, count: int, code: str) -> tuple:
        self.offset += (-self.offset) % size
        end = self.offset + size * count
        if end > len(self.body):
            raise CdrError(f"message ends after {len(self.body)} bytes, needs {end}")
        values = struct.unpack_from(f"{self.order}{count}{code}", self.body, self.offset)
        self.offset = end
        return values

    def float64(self, count: int = 1) -> tuple[float, ...]:
        return self._take(8, count, "d")

    def int32(self) -> int:
        return self._take(4, 1, "i")[0]

    def uint32(self) -> int:
        return self._take(4, 1, "I")[0]

    def string(self) -> str:
        length = self.uint32()
        if length == 0 or self.offset + length > len(self.body):
            raise CdrError(f"string of length {length} does not fit the message")
        data = bytes(self.body[self.offset:self.offset + length])
        self.offset += length
        if data[-1:] != b"\x00":
            raise CdrError("string without its terminating NUL")
        return data[:-1].decode(errors="replace")


@dataclass(frozen=True)
class PoseSample:
    """A robot's pose from a PoseStamped or an Odometry: the message's stamp (s), x, y (m), yaw (rad) and, from an
    Odometry, its body velocity v (m/s) and w (rad/s) (None from a PoseStamped)."""

    stamp_s: float
    x_m: float
    y_m: float
    yaw_rad: float
    v_m_s: float | None = None
    w_rad_s: float | None = None


def yaw_of(qx: float, qy: float, qz: float, qw: float) -> float:
    """The rotation about z of a unit quaternion (the heading of a robot on the floor)."""
    return math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


def _header(writer: CdrWriter, stamp_s: float, frame_id: str) -> None:
    seconds = math.floor(stamp_s)
    writer.int32(int(seconds))
    writer.uint32(min(int(round((stamp_s - seconds) * 1e9)), 999_999_999))
    writer.string(frame_id)


def _read_header(reader: CdrReader) -> float:
    seconds, nanoseconds = reader.int32(), reader.uint32()
    reader.string()
    return seconds + nanoseconds * 1e-9


def _pose(writer: CdrWriter, x_m: float, y_m: float, yaw_rad: float) -> None:
    writer.float64(x_m, y_m, 0.0, 0.0, 0.0, math.sin(yaw_rad / 2), math.cos(yaw_rad / 2))


def encode_twist(v_m_s: float, w_rad_s: float) -> bytes:
    """``geometry_msgs/msg/Twist``: linear (v, 0, 0), angular (0, 0, w): a unicycle command in the robot's frame."""
    writer = CdrWriter()
    writer.float64(v_m_s, 0.0, 0.0, 0.0, 0.0, w_rad_s)
    return writer.message()


def decode_twist(data: bytes) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """(linear, angular) of a ``geometry_msgs/msg/Twist``."""
    values = CdrReader(data).float64(6)
    return values[:3], values[3:]


def encode_pose_stamped(stamp_s: float, frame_id: str, x_m: float, y_m: float, yaw_rad: float) -> bytes:
    writer = CdrWriter()
    _header(writer, stamp_s, frame_id)
    _pose(writer, x_m, y_m, yaw_rad)
    return writer.message()


def decode_pose_stamped(data: bytes) -> PoseSample:
    reader = CdrReader(data)
    stamp = _read_header(reader)
    x, y, _, qx, qy, qz, qw = reader.float64(7)
    return PoseSample(stamp, x, y, yaw_of(qx, qy, qz, qw))


def encode_odometry(stamp_s: float, frame_id: str, child_frame_id: str, x_m: float, y_m: float, yaw_rad: float,
                    v_m_s: float, w_rad_s: float) -> bytes:
    writer = CdrWriter()
    _header(writer, stamp_s, frame_id)
    writer.string(child_frame_id)
    _pose(writer, x_m, y_m, yaw_rad)
    writer.float64(*([0.0] * 36))
    writer.float64(v_m_s, 0.0, 0.0, 0.0, 0.0, w_rad_s)
    writer.float64(*([0.0] * 36))
    return writer.message()


def decode_odometry(data: bytes) -> PoseSample:
    reader = CdrReader(data)
    stamp = _read_header(reader)
    reader.string()
    x, y, _, qx, qy, qz, qw = reader.float64(7)
    reader.float64(36)
    linear_x, _, _, _, _, angular_z = reader.float64(6)
    reader.float64(36)
    return PoseSample(stamp, x, y, yaw_of(qx, qy, qz, qw), linear_x, angular_z)


DEFINITIONS = {
    "std_msgs/String": "string data",
    "builtin_interfaces/Time": "int32 sec\nuint32 nanosec",
    "std_msgs/Header": "builtin_interfaces/Time stamp\nstring frame_id",
    "geometry_msgs/Vector3": "float64 x\nfloat64 y\nfloat64 z",
    "geometry_msgs/Point": "float64 x\nfloat64 y\nfloat64 z",
    "geometry_msgs/Quaternion": "float64 x\nfloat64 y\nfloat64 z\nfloat64 w",
    "geometry_msgs/Twist": "Vector3 linear\nVector3 angular",
    "geometry_msgs/Pose": "Point position\nQuaternion orientation",
    "geometry_msgs/PoseStamped": "std_msgs/Header header\nPose pose",
    "geometry_msgs/PoseWithCovariance": "Pose pose\nfloat64[36] covariance",
    "geometry_msgs/TwistWithCovariance": "Twist twist\nfloat64[36] covariance",
    "nav_msgs/Odometry": ("std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\n"
                          "geometry_msgs/TwistWithCovariance twist"),
}
"""Each type's own fields, in ``.msg`` syntax (a type of the same package is named without its package)."""
_USES = {
    "std_msgs/String": [],
    "geometry_msgs/Twist": ["geometry_msgs/Vector3"],
    "geometry_msgs/PoseStamped": ["std_msgs/Header", "builtin_interfaces/Time", "geometry_msgs/Pose",
                                  "geometry_msgs/Point", "geometry_msgs/Quaternion"],
    "nav_msgs/Odometry": ["std_msgs/Header", "builtin_interfaces/Time", "geometry_msgs/PoseWithCovariance",
                          "geometry_msgs/Pose", "geometry_msgs/Point", "geometry_msgs/Quaternion",
                          "geometry_msgs/TwistWithCovariance", "geometry_msgs/Twist", "geometry_msgs/Vector3"],
}


def schema_text(type_name: str) -> str:
    """The concatenated ``ros2msg`` definition of ``type_name`` (``geometry_msgs/msg/Twist`` or ``.../Twist``)."""
    short = type_name.replace("/msg/", "/")
    parts = [DEFINITIONS[short]] + [f"{SEPARATOR}\nMSG: {used}\n{DEFINITIONS[used]}" for used in _USES[short]]
    return "\n".join(parts) + "\n"


TWIST, POSE_STAMPED, ODOMETRY = "geometry_msgs/msg/Twist", "geometry_msgs/msg/PoseStamped", "nav_msgs/msg/Odometry"
POSE_DECODERS = {"pose_stamped": (POSE_STAMPED, decode_pose_stamped), "odometry": (ODOMETRY, decode_odometry)}
MIRROR = "world/ros2"


def mirror_key(run: str, robot: int, type_name: str, topic: str) -> str:
    """Where the ROS 2 driver puts a copy of robot ``robot``'s traffic on the run's bus, for the recorder:
    ``phmarl/<run>/world/ros2/<i>/<package>.<Type>/<topic without its leading slash>``."""
    package, _, name = type_name.split("/")
    return f"phmarl/{run}/{MIRROR}/{int(robot)}/{package}.{name}/{topic.strip('/')}"


def parse_mirror_key(run: str, key: str) -> tuple[str, str] | None:
    """(ROS topic, ROS type) of a mirror key of ``run``; None for any other key or an unknown type."""
    prefix = f"phmarl/{run}/{MIRROR}/"
    if not key.startswith(prefix):
        return None
    parts = key[len(prefix):].split("/", 2)
    if len(parts) != 3 or not parts[0].isdigit() or "." not in parts[1] or not parts[2]:
        return None
    package, name = parts[1].split(".", 1)
    type_name = f"{package}/msg/{name}"
    if type_name not in (TWIST, POSE_STAMPED, ODOMETRY):
        return None
    return "/" + parts[2], type_name
