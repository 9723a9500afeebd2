"""A run's recording as tools the project did not write read it: Foxglove's schemas, a bare MCAP reader."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from google.protobuf import descriptor_pb2
from mcap.reader import make_reader

from agents.launcher import replay, run_cosim

ROOT = Path(__file__).resolve().parents[1]
TICKS = 120
TICK_S = 0.033
RECORDED_TICKS = TICKS + 1
"""The world publishes its state before the first step and after every step."""


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory) -> Path:
    metrics = run_cosim(None, {"robots": 4, "backend": "kinematic", "ticks": TICKS, "profile": "paper", "run": "interop",
                              "r_comm_m": 4.0},
                        out=open(os.devnull, "w"), runs_root=tmp_path_factory.mktemp("cosim"))
    return Path(metrics["run_dir"]) / "run.mcap"


def messages(path: Path, topic_prefix: str = ""):
    with path.open("rb") as stream:
        for schema, channel, message in make_reader(stream).iter_messages():
            if channel.topic.startswith(topic_prefix):
                yield schema, channel, message


def test_every_scene_message_is_a_valid_foxglove_scene_update_by_foxgloves_own_protobuf_schema(demo_run):
    official = descriptor_pb2.FileDescriptorProto()
    SceneUpdate.DESCRIPTOR.file.CopyToProto(official)
    scene = list(messages(demo_run, "/scene/"))
    assert {channel.topic for _, channel, _ in scene} == {"/scene/robots", "/scene/links"}
    assert len([1 for _, c, _ in scene if c.topic == "/scene/robots"]) == RECORDED_TICKS
    for schema, channel, message in scene:
        assert (schema.name, schema.encoding, channel.message_encoding) == ("foxglove.SceneUpdate", "protobuf", "protobuf")
        files = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
        shipped = {f.name: f for f in files.file}
        assert shipped["foxglove/SceneUpdate.proto"] == official  # Foxglove's schema, field for field
        update = SceneUpdate.FromString(message.data)
        assert update.SerializeToString() == message.data  # nothing the official schema does not know
        assert update.entities and all(e.frame_id == "arena" and e.id for e in update.entities)
    robots = SceneUpdate.FromString(next(m.data for _, c, m in scene if c.topic == "/scene/robots"))
    assert sorted(e.id for e in robots.entities) == [f"robot_{i}" for i in range(4)]
    assert all(len(e.cylinders) == len(e.arrows) == len(e.texts) == len(e.spheres) == 1 for e in robots.entities)


def test_log_times_are_the_runs_simulated_time(demo_run):
    ticks = [(json.loads(m.data)["tick"], m.log_time, m.publish_time) for _, _, m in messages(demo_run, "/world/tick")]
    assert len(ticks) == RECORDED_TICKS
    assert all(log == round(tick * TICK_S * 1e9) for tick, log, _ in ticks)
    with demo_run.open("rb") as stream:
        statistics = make_reader(stream).get_summary().statistics
    span_s = (statistics.message_end_time - statistics.message_start_time) / 1e9
    assert span_s == pytest.approx(TICKS * TICK_S, abs=1e-6)  # 3.96 s of robot time
    assert min(p for *_, p in ticks) > 1.7e18  # publish times are the wall clock (ns since 1970)


def test_chunks_are_compressed(demo_run):
    with demo_run.open("rb") as stream:
        summary = make_reader(stream).get_summary()
    assert summary.chunk_indexes and {c.compression for c in summary.chunk_indexes} == {"zstd"}


GENERIC_READER = r"""
import json, sys
import jsonschema
from mcap.reader import make_reader
found = {}
with open(sys.argv[1], "rb") as stream:
    for schema, channel, message in make_reader(stream).iter_messages(topics=["/robot/1/pose", "/robot/1/cmd", "/net/links"]):
        assert channel.message_encoding == "json" and schema.encoding == "jsonschema"
        value = json.loads(message.data)
        jsonschema.validate(value, json.loads(schema.data))
        found.setdefault(channel.topic, value)
ours = sorted(name for name in sys.modules if name.split(".")[0] in ("bus", "agents", "controllers", "world", "configuration"))
print(json.dumps({"found": found, "project_modules": ours}))
"""


def test_a_bare_mcap_reader_decodes_a_pose_a_command_and_a_link_decision_from_their_schemas(demo_run, tmp_path):
    done = subprocess.run([sys.executable, "-c", GENERIC_READER, str(demo_run)], capture_output=True, text=True,
                          timeout=120, cwd=tmp_path, env={**os.environ, "PYTHONPATH": ""})
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout)
    assert result["project_modules"] == []
    pose, command, links = (result["found"][topic] for topic in ("/robot/1/pose", "/robot/1/cmd", "/net/links"))
    assert pose["robot"] == 1 and np.isfinite([pose["x_m"], pose["y_m"], pose["theta_rad"]]).all()
    assert command["robot"] == 1 and abs(command["v_m_s"]) <= 0.2
    assert links["decisions"] and {"sender", "receiver", "round", "fate", "delay_ticks", "age_ticks"} <= set(links["decisions"][0])


def test_the_decoded_pose_is_the_replayed_pose(demo_run):
    poses = [json.loads(m.data) for _, _, m in messages(demo_run, "/robot/2/pose")]
    replayed = replay(demo_run, run="interop")
    world = np.load(demo_run.parent / "world.npz")["poses"]
    assert len(poses) == len(world) == RECORDED_TICKS and replayed["ticks"] in (TICKS, RECORDED_TICKS)
    assert [p["x_m"] for p in poses] == pytest.approx(world[:, 2, 0].tolist())
