"""ROS 2 robots on rmw_zenoh: type hashes, keys, tokens and attachments against what we did not write, then end to end.

Held against: the ``rosbags`` package's RIHS01 hashes; the literal example keys and tokens of rmw_zenoh's design
document (ros2/rmw_zenoh docs/design.md); eclipse-zenoh's ``zenoh.ext`` serializer for the attachment. The
end-to-end test runs the driver with ``transport = "rmw_zenoh"`` against tests/ros2_robots.py playing rmw_zenoh
nodes (hashes from rosbags, attachments from zenoh.ext), as the bridge path is tested in tests/test_ros2_driver.py.
"""

from __future__ import annotations

import struct

import numpy as np
import pytest

rosbags_typesys = pytest.importorskip("rosbags.typesys", reason="rosbags is the independent RIHS01 implementation")
import zenoh  # noqa: E402
from zenoh.ext import Int64, z_deserialize, z_serialize  # noqa: E402

from bus import rmw_zenoh  # noqa: E402
from bus.ros2_messages import ODOMETRY, POSE_STAMPED, TWIST  # noqa: E402
from bus.ros2_type_hash import rihs01  # noqa: E402
from configuration import ConfigError, from_mapping  # noqa: E402
from tests.test_ros2_driver import GOALS, ROBOTS, SILENT_ROBOT, STARTS, TICKS, drive_ros2_robots  # noqa: E402
from world.ros2_driver import Ros2Config  # noqa: E402

STRING_HASH = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
"""std_msgs/msg/String's hash, as printed in rmw_zenoh's design document."""
DOMAIN = 7


@pytest.mark.parametrize("type_name", [TWIST, POSE_STAMPED, ODOMETRY, "std_msgs/msg/String"])
def test_our_rihs01_hashes_equal_rosbags(type_name):
    theirs = rosbags_typesys.get_typestore(rosbags_typesys.Stores.ROS2_JAZZY).hash_rihs01(type_name)
    assert rihs01(type_name) == theirs


def test_topic_keys_are_rmw_zenohs_documented_examples():
    assert rmw_zenoh.topic_key(0, "/chatter", "std_msgs/msg/String") == \
        f"0/chatter/std_msgs::msg::dds_::String_/{STRING_HASH}"
    assert rmw_zenoh.topic_key(0, "/robot1/chatter", "std_msgs/msg/String") == \
        f"0/robot1/chatter/std_msgs::msg::dds_::String_/{STRING_HASH}"


def test_liveliness_tokens_are_rmw_zenohs_documented_examples():
    assert rmw_zenoh.node_token(2, "aac3178e146ba6f1fc6e6a4085e77f21", 0, "listener") == \
        "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%/listener"
    assert rmw_zenoh.entity_token(2, "aac3178e146ba6f1fc6e6a4085e77f21", 0, 10, "MS", "listener", "/chatter",
                                  "std_msgs/msg/String") == \
        f"@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/10/MS/%/%/listener/%chatter/std_msgs::msg::dds_::String_/" \
        f"{STRING_HASH}/::,10:,:,:,,"
    assert rmw_zenoh.entity_token(2, "8b20917502ee955ac4476e0266340d5c", 0, 10, "MP", "talker", "/chatter",
                                  "std_msgs/msg/String", rmw_zenoh.Qos(depth=7)) == \
        f"@ros2_lv/2/8b20917502ee955ac4476e0266340d5c/0/10/MP/%/%/talker/%chatter/std_msgs::msg::dds_::String_/" \
        f"{STRING_HASH}/::,7:,:,:,,"


def test_qos_text_leaves_out_only_rmw_zenohs_defaults():
    assert rmw_zenoh.Qos(depth=42).text() == "::,:,:,:,,"
    assert rmw_zenoh.Qos(reliability=rmw_zenoh.BEST_EFFORT, depth=5).text() == "2::,5:,:,:,,"
    assert rmw_zenoh.Qos(durability=rmw_zenoh.TRANSIENT_LOCAL, deadline=(1, 500)).text() == ":1:,10:1,500:,:,,"


def test_a_token_reads_back_as_the_entity_it_names():
    token = rmw_zenoh.entity_token(DOMAIN, "ab12", 3, 11, "MP", "base", "/robot0/odom", ODOMETRY,
                                   namespace="/robot0")
    entity = rmw_zenoh.parse_token(token)
    assert (entity.domain_id, entity.zid, entity.node_id, entity.entity_id, entity.kind) == (DOMAIN, "ab12", 3, 11, "MP")
    assert (entity.namespace, entity.node_name, entity.topic) == ("/robot0", "base", "/robot0/odom")
    assert (entity.dds_type, entity.type_hash) == ("nav_msgs::msg::dds_::Odometry_", rihs01(ODOMETRY))


@pytest.mark.parametrize("key", ["@ros2_lv/0/ab/0/0/XX/%/%/n", "other/0/ab/0/0/NN/%/%/n", "@ros2_lv/0/ab/0/0/NN/%/%",
                                 "@ros2_lv/x/ab/0/0/NN/%/%/n", "@ros2_lv/0/ab/0/1/MP/%/%/n"])
def test_a_malformed_token_is_not_an_entity(key):
    assert rmw_zenoh.parse_token(key) is None


def test_our_attachment_is_zenoh_exts_serialization_of_sequence_timestamp_and_gid():
    gid = bytes(range(16))
    ours = rmw_zenoh.Attachment(41, 1_734_567_890_123_456_789, gid).encode()
    assert ours == z_serialize((Int64(41), Int64(1_734_567_890_123_456_789), gid)).to_bytes()
    assert z_deserialize(tuple[Int64, Int64, bytes], zenoh.ZBytes(ours)) == (41, 1_734_567_890_123_456_789, gid)
    assert rmw_zenoh.decode_attachment(ours) == rmw_zenoh.Attachment(41, 1_734_567_890_123_456_789, gid)


@pytest.mark.parametrize("data", [None, b"", bytes(32), struct.pack("<qqB16s", 1, 2, 15, bytes(16))])
def test_a_missing_or_malformed_attachment_is_an_error(data):
    with pytest.raises(ValueError):
        rmw_zenoh.decode_attachment(data)


def test_an_unknown_transport_is_refused_naming_the_key():
    with pytest.raises(ConfigError, match="ros2.transport"):
        from_mapping(Ros2Config, {"transport": "dds"}, prefix="ros2.")


def test_a_bridge_namespace_with_rmw_zenoh_is_refused():
    with pytest.raises(ConfigError, match="ros2.key_prefix"):
        from_mapping(Ros2Config, {"transport": "rmw_zenoh", "key_prefix": "fleet"}, prefix="ros2.")


# ----- end to end ---------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def rmw_run(tmp_path_factory):
    return drive_ros2_robots(tmp_path_factory.mktemp("rmw_zenoh"), transport="rmw_zenoh", domain_id=DOMAIN)


@pytest.mark.integration
def test_the_driver_drives_rmw_zenoh_robots_towards_their_goals(rmw_run):
    final = np.array(rmw_run["ros_side"]["final_poses"])[:, :2]
    start_distance = np.linalg.norm(np.array(STARTS)[:, :2] - np.array(GOALS), axis=1)
    final_distance = np.linalg.norm(final - np.array(GOALS), axis=1)
    for robot in (0, 1):
        assert final_distance[robot] < 0.5 * start_distance[robot], (final_distance, start_distance)
    assert min(rmw_run["ros_side"]["twists_received"]) > 50


@pytest.mark.integration
def test_every_twist_carried_an_attachment_the_robots_deserialized(rmw_run):
    assert rmw_run["ros_side"]["twists_refused"] == [0] * ROBOTS


@pytest.mark.integration
def test_a_silent_rmw_zenoh_robot_is_failed_and_the_others_go_on(rmw_run):
    assert rmw_run["driver"]["failed_robots"] == [SILENT_ROBOT]
    assert rmw_run["metrics"]["ticks"] == TICKS
    assert rmw_run["ros_side"]["last_commands"][SILENT_ROBOT] == [0.0, 0.0]


@pytest.mark.integration
def test_every_pose_came_with_an_attachment_and_none_was_lost(rmw_run):
    assert rmw_run["driver"]["undecodable_poses"] == [0] * ROBOTS
    assert set(rmw_run["driver"]["ros2"]["lost_poses"].values()) == {0}


@pytest.mark.integration
def test_the_drivers_node_and_entities_are_in_the_robots_graph(rmw_run):
    entities = [rmw_zenoh.parse_token(key) for key in rmw_run["ros_side"]["driver_tokens"]]
    assert all(entity is not None for entity in entities), rmw_run["ros_side"]["driver_tokens"]
    nodes = [entity for entity in entities if entity.kind == "NN"]
    assert [(node.node_name, node.domain_id) for node in nodes] == [("phmarl_driver", DOMAIN)]
    publishers = {entity.topic: entity for entity in entities if entity.kind == "MP"}
    assert sorted(publishers) == [f"/robot{i}/cmd_vel" for i in range(ROBOTS)]
    assert {entity.type_hash for entity in publishers.values()} == {rihs01(TWIST)}
    subscriptions = {entity.topic for entity in entities if entity.kind == "MS"}
    assert subscriptions == {"/robot0/odom", "/robot1/odom", "/mocap/robot2/pose"}


@pytest.mark.integration
def test_each_robots_command_subscription_matched_the_drivers_publisher(rmw_run):
    assert rmw_run["ros_side"]["matched_publishers"] == [1] * ROBOTS


@pytest.mark.integration
def test_the_driver_reports_which_ros2_nodes_it_was_matched_with(rmw_run):
    rows = {(row["kind"], row["topic"]): row for row in rmw_run["driver"]["ros2"]["entities"]}
    assert rows[("MP", "/robot0/cmd_vel")]["matched"] == ["/robot0/base"]
    assert rows[("MS", "/robot1/odom")]["matched"] == ["/robot1/base"]
    assert rows[("MS", "/mocap/robot2/pose")]["matched"] == ["/mocap"]
    assert all(not row["type_mismatch"] for row in rows.values())
