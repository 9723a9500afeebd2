"""The scene channels Foxglove's 3D panel opens: ``foxglove.SceneUpdate`` in protobuf, Foxglove's own schema.

The messages are built with Foxglove's published protobuf classes (the ``foxglove-schemas-protobuf``
package), and the channel's schema is their FileDescriptorSet, so every field and type is Foxglove's.
Robots are cylinders at their poses with an arrow along the heading and their id above them, goals
small spheres, and links line lists coloured by their fate (LINK_COLOURS), one entity per fate.
Entities are replaced by id with each update; a robot that is no longer alive turns grey.
"""

from __future__ import annotations

import numpy as np
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from google.protobuf.descriptor import FileDescriptor
from google.protobuf.descriptor_pb2 import FileDescriptorSet

SCENE_SCHEMA_NAME = "foxglove.SceneUpdate"
SCENE_ENCODING = "protobuf"
LINK_COLOURS = {
    "delivered": (0.2, 0.7, 0.2, 1.0),
    "dropped": (0.85, 0.1, 0.1, 1.0),
    "disturbed": (0.95, 0.6, 0.1, 1.0),
    "delayed": (0.2, 0.4, 0.95, 1.0),
    "delayed_disturbed": (0.6, 0.2, 0.8, 1.0),
    "stale": (0.5, 0.5, 0.5, 1.0),
}
ROBOT_DIAMETER_M = 0.11
ROBOT_HEIGHT_M = 0.07
FRAME = "arena"


def file_descriptor_set(message_class=SceneUpdate) -> bytes:
    """The serialized FileDescriptorSet of ``message_class``'s file and everything it imports (MCAP's protobuf
    schema encoding)."""
    files: dict[str, FileDescriptor] = {}
    pending = [message_class.DESCRIPTOR.file]
    while pending:
        descriptor = pending.pop()
        if descriptor.name not in files:
            files[descriptor.name] = descriptor
            pending.extend(descriptor.dependencies)
    out = FileDescriptorSet()
    for descriptor in files.values():
        descriptor.CopyToProto(out.file.add())
    return out.SerializeToString()


def _stamp(target, time_ns: int) -> None:
    target.seconds, target.nanos = int(time_ns // 1_000_000_000), int(time_ns % 1_000_000_000)


def _place(pose, x: float, y: float, z: float = 0.0, theta: float = 0.0) -> None:
    pose.position.x, pose.position.y, pose.position.z = float(x), float(y), float(z)
    pose.orientation.z, pose.orientation.w = float(np.sin(theta / 2)), float(np.cos(theta / 2))


def _paint(colour, rgba: tuple[float, ...]) -> None:
    colour.r, colour.g, colour.b, colour.a = map(float, rgba)


def _entity(update: SceneUpdate, time_ns: int, entity_id: str):
    entity = update.entities.add()
    _stamp(entity.timestamp, time_ns)
    entity.frame_id, entity.id = FRAME, entity_id
    return entity


def robots_scene(time_ns: int, poses: np.ndarray, goals: np.ndarray, alive: np.ndarray) -> bytes:
    """One entity per robot (``robot_<i>``): its body, heading, id and goal."""
    update = SceneUpdate()
    for i, (pose, goal, live) in enumerate(zip(poses, goals, alive)):
        entity = _entity(update, time_ns, f"robot_{i}")
        colour = (0.15, 0.35, 0.85, 1.0) if live else (0.4, 0.4, 0.4, 1.0)
        body = entity.cylinders.add()
        _place(body.pose, pose[0], pose[1], ROBOT_HEIGHT_M / 2, pose[2])
        body.size.x = body.size.y = ROBOT_DIAMETER_M
        body.size.z = ROBOT_HEIGHT_M
        body.bottom_scale = body.top_scale = 1.0
        _paint(body.color, colour)
        heading = entity.arrows.add()
        _place(heading.pose, pose[0], pose[1], ROBOT_HEIGHT_M + 0.005, pose[2])
        heading.shaft_length, heading.shaft_diameter = 0.06, 0.012
        heading.head_length, heading.head_diameter = 0.03, 0.03
        _paint(heading.color, (1.0, 1.0, 1.0, 1.0))
        label = entity.texts.add()
        _place(label.pose, pose[0], pose[1], ROBOT_HEIGHT_M + 0.05)
        label.billboard, label.font_size, label.scale_invariant, label.text = True, 14.0, True, str(i)
        _paint(label.color, (0.0, 0.0, 0.0, 1.0))
        target = entity.spheres.add()
        _place(target.pose, goal[0], goal[1], 0.02)
        target.size.x = target.size.y = target.size.z = 0.04
        _paint(target.color, (0.1, 0.1, 0.1, 0.8))
    return update.SerializeToString()


def links_scene(time_ns: int, positions: np.ndarray, decisions: np.ndarray, fate_names: dict[int, str]) -> bytes:
    """One entity per fate (``links_<fate>``) with its links as line segments, sender to receiver; a fate with no
    link this time is sent empty, so that the previous lines disappear."""
    by_fate: dict[str, list[tuple[int, int]]] = {fate: [] for fate in LINK_COLOURS}
    for decision in decisions:
        fate = fate_names.get(int(decision["fate"]))
        sender, receiver = int(decision["sender"]), int(decision["receiver"])
        if fate in by_fate and max(sender, receiver) < len(positions):
            by_fate[fate].append((sender, receiver))
    update = SceneUpdate()
    for fate, pairs in by_fate.items():
        entity = _entity(update, time_ns, f"links_{fate}")
        if not pairs:
            continue
        line = entity.lines.add()
        line.type = 2  # LINE_LIST
        _place(line.pose, 0.0, 0.0)
        line.thickness, line.scale_invariant = 0.01, False
        _paint(line.color, LINK_COLOURS[fate])
        for pair in pairs:
            for index in pair:
                point = line.points.add()
                point.x, point.y = float(positions[index, 0]), float(positions[index, 1])
    return update.SerializeToString()
