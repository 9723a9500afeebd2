"""Decoded channels that Foxglove opens: foxglove.SceneUpdate as JSON with a JSON schema.

Robots are cylinders at their poses, goals small spheres, and links lines coloured by their fate
(LINK_COLOURS). Only the fields used here are in the schema.
"""

from __future__ import annotations

import json

import numpy as np

SCENE_SCHEMA_NAME = "foxglove.SceneUpdate"
LINK_COLOURS = {
    "delivered": (0.2, 0.7, 0.2, 1.0),
    "dropped": (0.85, 0.1, 0.1, 1.0),
    "disturbed": (0.95, 0.6, 0.1, 1.0),
    "delayed": (0.2, 0.4, 0.95, 1.0),
    "delayed_disturbed": (0.6, 0.2, 0.8, 1.0),
}
_VECTOR3 = {"type": "object", "properties": {k: {"type": "number"} for k in "xyz"}}
_COLOR = {"type": "object", "properties": {k: {"type": "number"} for k in "rgba"}}
_POSE = {"type": "object", "properties": {"position": _VECTOR3, "orientation": {
    "type": "object", "properties": {k: {"type": "number"} for k in "xyzw"}}}}
SCENE_SCHEMA = {
    "title": SCENE_SCHEMA_NAME,
    "type": "object",
    "properties": {"entities": {"type": "array", "items": {"type": "object", "properties": {
        "timestamp": {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}},
        "frame_id": {"type": "string"}, "id": {"type": "string"},
        "cylinders": {"type": "array", "items": {"type": "object", "properties": {
            "pose": _POSE, "size": _VECTOR3, "color": _COLOR}}},
        "spheres": {"type": "array", "items": {"type": "object", "properties": {
            "pose": _POSE, "size": _VECTOR3, "color": _COLOR}}},
        "lines": {"type": "array", "items": {"type": "object", "properties": {
            "type": {"type": "integer"}, "pose": _POSE, "thickness": {"type": "number"},
            "scale_invariant": {"type": "boolean"}, "points": {"type": "array", "items": _VECTOR3}, "color": _COLOR}}},
    }}}},
}
ROBOT_DIAMETER_M = 0.11


def _timestamp(time_ns: int) -> dict:
    return {"sec": int(time_ns // 1_000_000_000), "nsec": int(time_ns % 1_000_000_000)}


def _pose(x: float, y: float, theta: float = 0.0) -> dict:
    return {"position": {"x": float(x), "y": float(y), "z": 0.0},
            "orientation": {"x": 0.0, "y": 0.0, "z": float(np.sin(theta / 2)), "w": float(np.cos(theta / 2))}}


def _colour(rgba: tuple[float, ...]) -> dict:
    return dict(zip("rgba", map(float, rgba)))


def robots_scene(time_ns: int, poses: np.ndarray, goals: np.ndarray, alive: np.ndarray) -> bytes:
    entities = []
    for i, (pose, goal, live) in enumerate(zip(poses, goals, alive)):
        colour = (0.15, 0.35, 0.85, 1.0) if live else (0.4, 0.4, 0.4, 1.0)
        entities.append({"timestamp": _timestamp(time_ns), "frame_id": "arena", "id": f"robot_{i}",
                         "cylinders": [{"pose": _pose(*pose), "size": {"x": ROBOT_DIAMETER_M, "y": ROBOT_DIAMETER_M, "z": 0.07},
                                        "color": _colour(colour)}],
                         "spheres": [{"pose": _pose(goal[0], goal[1]), "size": {"x": 0.04, "y": 0.04, "z": 0.04},
                                      "color": _colour((0.1, 0.1, 0.1, 0.8))}]})
    return json.dumps({"entities": entities}).encode()


def links_scene(time_ns: int, positions: np.ndarray, decisions: np.ndarray, fate_names: dict[int, str]) -> bytes:
    """One entity per fate with its links as line segments (LINE_LIST), from sender to receiver."""
    by_fate: dict[str, list[dict]] = {}
    for decision in decisions:
        fate = fate_names[int(decision["fate"])]
        if fate not in LINK_COLOURS:
            continue
        sender, receiver = int(decision["sender"]), int(decision["receiver"])
        if max(sender, receiver) >= len(positions):
            continue
        for index in (sender, receiver):
            by_fate.setdefault(fate, []).append({"x": float(positions[index, 0]), "y": float(positions[index, 1]), "z": 0.0})
    entities = [{"timestamp": _timestamp(time_ns), "frame_id": "arena", "id": f"links_{fate}",
                 "lines": [{"type": 2, "pose": _pose(0, 0), "thickness": 0.01, "scale_invariant": False,
                            "points": points, "color": _colour(LINK_COLOURS[fate])}]}
                for fate, points in by_fate.items()]
    return json.dumps({"entities": entities}).encode()
