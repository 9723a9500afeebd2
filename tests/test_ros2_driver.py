"""ROS 2 robots in the loop: CDR checked against mcap-ros2-support, and the driver end to end.

The CDR tests hold our encoder and decoder against mcap-ros2-support's serializer (an implementation
we did not write), driven by our ``ros2msg`` definitions. The end-to-end test runs ``phmarl cosim`` with
``backend = "external"``, ``phmarl ros2-driver`` and tests/ros2_robots.py (the bridge's side, real CDR
bytes from mcap-ros2-support) as three processes: the robots must be driven towards their goals, the one
whose poses stop must be failed while the others go on, and the MCAP must hold the ROS 2 traffic under
ros2msg schemas that mcap-ros2-support's reader decodes.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

mcap_ros2 = pytest.importorskip("mcap_ros2", reason="mcap-ros2-support is the independent CDR implementation")
from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic  # noqa: E402

from bus.credentials import make_credentials  # noqa: E402
from bus.ros2_messages import (ODOMETRY, POSE_STAMPED, TWIST, CdrError, decode_odometry, decode_pose_stamped,  # noqa: E402
                               decode_twist, encode_odometry, encode_pose_stamped, encode_twist, mirror_key,
                               parse_mirror_key, schema_text)
from bus.session import free_tcp_endpoint  # noqa: E402

REPO = Path(__file__).resolve().parents[1]


def theirs(type_name: str):
    name = type_name.replace("/msg/", "/")
    return generate_dynamic(name, schema_text(type_name))[name], serialize_dynamic(name, schema_text(type_name))[name]


def test_our_twist_bytes_are_the_independent_serializers_bytes():
    decode, encode = theirs(TWIST)
    ours = encode_twist(0.125, -0.75)
    assert ours == encode({"linear": {"x": 0.125, "y": 0.0, "z": 0.0}, "angular": {"x": 0.0, "y": 0.0, "z": -0.75}})
    message = decode(ours)
    assert (message.linear.x, message.angular.z) == (0.125, -0.75)


def test_a_pose_stamped_round_trips_through_the_independent_implementation():
    decode, encode = theirs(POSE_STAMPED)
    ours = encode_pose_stamped(1234.5, "mocap_world", 0.4, -0.6, 2.5)
    message = decode(ours)
    assert message.header.frame_id == "mocap_world" and message.header.stamp.sec == 1234
    assert message.header.stamp.nanosec == 500_000_000
    again = decode_pose_stamped(encode(message))
    assert (again.x_m, again.y_m) == (0.4, -0.6) and math.isclose(again.yaw_rad, 2.5, abs_tol=1e-12)


def test_an_odometry_from_the_independent_serializer_decodes_to_its_pose_and_velocity():
    _, encode = theirs(ODOMETRY)
    yaw = -1.2
    data = encode({"header": {"stamp": {"sec": 7, "nanosec": 250_000_000}, "frame_id": "odom"},
                   "child_frame_id": "tb3_0/base_footprint",  # a string whose length shifts every field after it
                   "pose": {"pose": {"position": {"x": 1.5, "y": 0.25, "z": 0.0},
                                     "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2), "w": math.cos(yaw / 2)}},
                            "covariance": [0.01 * k for k in range(36)]},
                   "twist": {"twist": {"linear": {"x": 0.11, "y": 0.0, "z": 0.0}, "angular": {"x": 0.0, "y": 0.0, "z": 0.4}},
                             "covariance": [0.0] * 36}})
    pose = decode_odometry(data)
    assert (pose.x_m, pose.y_m, pose.v_m_s, pose.w_rad_s) == (1.5, 0.25, 0.11, 0.4)
    assert math.isclose(pose.yaw_rad, yaw, abs_tol=1e-12) and pose.stamp_s == 7.25
    assert encode_odometry(7.25, "odom", "tb3_0/base_footprint", 1.5, 0.25, yaw, 0.11, 0.4) != data  # covariance differs
    assert theirs(ODOMETRY)[0](encode_odometry(7.25, "odom", "c", 1.5, 0.25, yaw, 0.11, 0.4)).twist.twist.linear.x == 0.11


def test_big_endian_cdr_is_read_too():
    import struct

    data = b"\x00\x00\x00\x00" + struct.pack(">6d", 0.2, 0, 0, 0, 0, 0.3)
    assert decode_twist(data) == ((0.2, 0.0, 0.0), (0.0, 0.0, 0.3))


@pytest.mark.parametrize("data", [b"", b"\x00\x01", b"\x01\x01\x00\x00" + bytes(48), b"\x00\x01\x00\x00" + bytes(20)])
def test_malformed_cdr_is_an_error_not_a_crash(data):
    with pytest.raises(CdrError):
        decode_twist(data)


def test_a_string_running_past_the_message_is_an_error():
    data = bytearray(encode_pose_stamped(1.0, "frame", 0, 0, 0))
    data[12:16] = (1000).to_bytes(4, "little")  # frame_id's length
    with pytest.raises(CdrError):
        decode_pose_stamped(bytes(data))


def test_mirror_keys_name_the_ros_topic_and_type():
    key = mirror_key("demo", 3, ODOMETRY, "/tb3_3/odom")
    assert key == "phmarl/demo/world/ros2/3/nav_msgs.Odometry/tb3_3/odom"
    assert parse_mirror_key("demo", key) == ("/tb3_3/odom", ODOMETRY)
    assert parse_mirror_key("other", key) is None
    assert parse_mirror_key("demo", "phmarl/demo/world/ros2/3/std_msgs.String/chatter") is None


# ----- end to end ---------------------------------------------------------------------------------------------
ROBOTS, TICKS, SILENT_ROBOT = 3, 240, 2
STARTS = [(-0.8, -0.3, 0.0), (0.6, 0.4, math.pi), (0.0, -0.5, math.pi / 2)]
GOALS = [(-0.2, -0.3), (0.1, 0.4), (0.0, 0.2)]


def drive_ros2_robots(folder: Path, driver_python: str = sys.executable, ticks: int = TICKS,
                      transport: str = "bridge", domain_id: int = 0) -> dict:
    """``phmarl cosim`` (external world), the simulated robots and ``phmarl ros2-driver`` run by ``driver_python`` (this
    Python, or a core install's: tests/test_light_install.py), each a process, the robots behind the bridge or on
    rmw_zenoh (``transport``, tests/test_rmw_zenoh.py); what each ended with."""
    make_credentials(folder / "creds", ROBOTS, ["127.0.0.1"])
    ros_endpoint, router = free_tcp_endpoint(), free_tcp_endpoint()
    starts = ", ".join(str(v) for pose in STARTS for v in pose)
    goals = ", ".join(str(v) for goal in GOALS for v in goal)
    (folder / "exp.toml").write_text(f"""run = "ros2"
robots = {ROBOTS}
profile = "perfect"
r_comm_m = 0.75
[world]
backend = "external"
ticks = {ticks}
starts = [{starts}]
goals = [{goals}]
start_deadline_s = 20
[bus]
router = "{router}"
credentials = "creds"
join_timeout_s = 60
[ros2]
connect = ["{ros_endpoint}"]
pose_topics = ["/robot0/odom", "/robot1/odom", "/mocap/robot2/pose"]
pose_types = ["odometry", "odometry", "pose_stamped"]
pose_timeout_s = 1.0
transport = "{transport}"
domain_id = {domain_id}
""")
    environment = {**os.environ, "PYTHONPATH": str(REPO), "PHMARL_RUNS": str(folder / "runs")}
    spec = {"endpoint": ros_endpoint, "transport": transport, "domain_id": domain_id, "silence": {"robot": SILENT_ROBOT, "after_s": 5.0},
            "robots": [{"cmd": f"robot{i}/cmd_vel", "pose": pose, "type": kind, "start": STARTS[i]}
                       for i, (pose, kind) in enumerate([("robot0/odom", "odometry"), ("robot1/odom", "odometry"),
                                                         ("mocap/robot2/pose", "pose_stamped")])]}
    robots = subprocess.Popen([sys.executable, "-m", "tests.ros2_robots", json.dumps(spec)], cwd=folder,
                              stdout=subprocess.PIPE, text=True, env=environment)
    assert json.loads(robots.stdout.readline())["ready"]
    cosim = subprocess.Popen([sys.executable, "-m", "agents.cli", "cosim", "exp.toml", "--json"], cwd=folder,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=environment)
    driver = None
    try:
        driver = subprocess.run([driver_python, "-m", "agents.cli", "ros2-driver", "exp.toml"], cwd=folder,
                                capture_output=True, text=True, env=environment, timeout=120)
        out, err = cosim.communicate(timeout=120)
    finally:
        robots.terminate()
        ros_side = json.loads(robots.communicate(timeout=20)[0].strip().splitlines()[-1])
        cosim.kill() if cosim.poll() is None else None
    assert driver.returncode == 0, driver.stderr[-2000:]
    summary = json.loads(out.strip().splitlines()[-1])
    metrics = json.loads((Path(summary["run_dir"]) / "metrics.json").read_text())
    return {"metrics": metrics, "driver": json.loads(driver.stdout.strip().splitlines()[-1]), "ros_side": ros_side,
            "cosim_code": cosim.returncode, "cosim_err": err}


@pytest.fixture(scope="module")
def driven_run(tmp_path_factory):
    return drive_ros2_robots(tmp_path_factory.mktemp("ros2"))


@pytest.mark.integration
def test_the_driver_drives_the_ros2_robots_towards_their_goals(driven_run):
    final = np.array(driven_run["ros_side"]["final_poses"])[:, :2]
    start_distance = np.linalg.norm(np.array(STARTS)[:, :2] - np.array(GOALS), axis=1)
    final_distance = np.linalg.norm(final - np.array(GOALS), axis=1)
    for robot in (0, 1):
        assert final_distance[robot] < 0.5 * start_distance[robot], (final_distance, start_distance)
    assert min(driven_run["ros_side"]["twists_received"]) > 50


@pytest.mark.integration
def test_a_robot_whose_poses_stop_is_failed_and_the_others_go_on(driven_run):
    assert driven_run["driver"]["failed_robots"] == [SILENT_ROBOT]
    assert driven_run["metrics"]["failed_robots"] == [SILENT_ROBOT]
    assert driven_run["metrics"]["ticks"] == TICKS
    assert driven_run["ros_side"]["last_commands"][SILENT_ROBOT] == [0.0, 0.0]  # stopped, not left driving


@pytest.mark.integration
def test_every_pose_the_robots_sent_decoded(driven_run):
    assert driven_run["driver"]["undecodable_poses"] == [0] * ROBOTS


@pytest.mark.integration
def test_the_recording_holds_the_ros2_traffic_as_ros2msg_that_ros2_tools_decode(driven_run):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    path = Path(driven_run["metrics"]["run_dir"]) / "run.mcap"
    seen: dict[str, int] = {}
    with path.open("rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages(
                topics=["/robot0/cmd_vel", "/robot0/odom", "/mocap/robot2/pose"]):
            assert schema.encoding == "ros2msg" and channel.message_encoding == "cdr"
            seen[channel.topic] = seen.get(channel.topic, 0) + 1
            if channel.topic == "/robot0/cmd_vel":
                assert math.isfinite(decoded.linear.x)
            elif channel.topic == "/mocap/robot2/pose":
                assert decoded.header.frame_id == "arena"
    assert seen.get("/robot0/cmd_vel", 0) > 50 and seen.get("/robot0/odom", 0) > 50 and seen.get("/mocap/robot2/pose", 0) > 10
