"""Every bus message decoded, as JSON with a JSON Schema: what a generic MCAP reader and Foxglove's Plot panel read.

The recorder keeps each sample raw on its key's channel (``phmarl-bus-v1``, for exact replay) and
writes beside it the decoded message on a channel of its own, message encoding ``json`` with schema
encoding ``jsonschema`` (draft 2020-12):

    /world/tick          phmarl.WorldTick     tick, time_s, every robot's pose, velocity, goal, alive
    /robot/<i>/pose      phmarl.RobotPose     robot i's row of the tick (plot /robot/3/pose.x_m)
    /robot/<i>/cmd       phmarl.Command       the command robot i sent (plot /robot/3/cmd.v_m_s)
    /robot/<i>/r<k>      phmarl.RoundMessage  robot i's message of round k, entry by receiver (-1: everyone)
    /net/links           phmarl.LinkReport    the impairment layer's decisions, fates by name
    /world/report        phmarl.Report        the world's accounting and final report
    /robot/<i>/report    phmarl.Report        an agent's report

Lengths in m, angles in rad, speeds in m/s and rad/s, times in s from the run's start.
"""

from __future__ import annotations

import numpy as np

from bus import codec

JSON_SCHEMA = "https://json-schema.org/draft/2020-12/schema"
_NUMBER, _INTEGER, _BOOLEAN = {"type": "number"}, {"type": "integer"}, {"type": "boolean"}
_ROBOT_FIELDS = {"robot": _INTEGER, "x_m": _NUMBER, "y_m": _NUMBER, "theta_rad": _NUMBER, "v_m_s": _NUMBER,
                 "w_rad_s": _NUMBER, "goal_x_m": _NUMBER, "goal_y_m": _NUMBER, "alive": _BOOLEAN}


def _object(title: str, description: str, properties: dict) -> dict:
    return {"$schema": JSON_SCHEMA, "title": title, "description": description, "type": "object",
            "properties": properties, "required": sorted(properties), "additionalProperties": False}


def _nested(properties: dict) -> dict:
    return {"type": "object", "properties": properties, "required": sorted(properties), "additionalProperties": False}


SCHEMAS = {
    "phmarl.WorldTick": _object("phmarl.WorldTick", "The world's state at a tick, every robot",
                                {"tick": _INTEGER, "time_s": _NUMBER,
                                 "robots": {"type": "array", "items": _nested(_ROBOT_FIELDS)}}),
    "phmarl.RobotPose": _object("phmarl.RobotPose", "One robot's row of a world tick",
                                {"tick": _INTEGER, "time_s": _NUMBER, **_ROBOT_FIELDS}),
    "phmarl.Command": _object("phmarl.Command", "A robot's unicycle command for a tick",
                              {"tick": _INTEGER, "robot": _INTEGER, "v_m_s": _NUMBER, "w_rad_s": _NUMBER}),
    "phmarl.RoundMessage": _object("phmarl.RoundMessage", "A robot's message of one of the policy's three rounds",
                                   {"tick": _INTEGER, "round": _INTEGER, "sender": _INTEGER,
                                    "entries": {"type": "array", "items": _nested(
                                        {"receiver": _INTEGER, "values": {"type": "array", "items": _NUMBER}})}}),
    "phmarl.LinkReport": _object("phmarl.LinkReport", "The impairment layer's decisions for a tick",
                                 {"tick": _INTEGER, "decisions": {"type": "array", "items": _nested(
                                     {"sender": _INTEGER, "receiver": _INTEGER, "round": _INTEGER,
                                      "fate": {"enum": sorted(codec.FATES.values())}, "delay_ticks": _INTEGER,
                                      "age_ticks": _INTEGER})}}),
    "phmarl.Report": _object("phmarl.Report", "A report: the world's accounting, or an agent's",
                             {"tick": _INTEGER, "sender": _INTEGER, "content": {"type": "object"}}),
}


def _robot_row(message: codec.WorldTick, i: int) -> dict:
    pose, velocity, goal = message.poses[i], message.velocities[i], message.goals[i]
    return {"robot": i, "x_m": float(pose[0]), "y_m": float(pose[1]), "theta_rad": float(pose[2]),
            "v_m_s": float(velocity[0]), "w_rad_s": float(velocity[1]), "goal_x_m": float(goal[0]),
            "goal_y_m": float(goal[1]), "alive": bool(message.alive[i])}


def _receiver(index: int) -> int:
    return -1 if index == codec.EVERYONE else int(index)


def decoded_messages(message: codec.Message, tick_s: float) -> list[tuple[str, str, dict]]:
    """(topic, schema name, JSON object) of each decoded channel ``message`` goes to (see the module docstring)."""
    if isinstance(message, codec.WorldTick):
        time_s = message.tick * tick_s
        rows = [_robot_row(message, i) for i in range(len(message.poses))]
        return [("/world/tick", "phmarl.WorldTick", {"tick": message.tick, "time_s": time_s, "robots": rows}),
                *((f"/robot/{row['robot']}/pose", "phmarl.RobotPose", {"tick": message.tick, "time_s": time_s, **row})
                  for row in rows)]
    if isinstance(message, codec.Command):
        return [(f"/robot/{message.robot}/cmd", "phmarl.Command",
                 {"tick": message.tick, "robot": message.robot, "v_m_s": float(message.v_m_s),
                  "w_rad_s": float(message.w_rad_s)})]
    if isinstance(message, codec.RoundMessage):
        entries = [{"receiver": _receiver(receiver), "values": np.asarray(values, dtype=float).ravel().tolist()}
                   for receiver, values in message.entries.items()]
        return [(f"/robot/{message.sender}/r{message.round}", "phmarl.RoundMessage",
                 {"tick": message.tick, "round": message.round, "sender": message.sender, "entries": entries})]
    if isinstance(message, codec.LinkReport):
        decisions = [{"sender": int(d["sender"]), "receiver": int(d["receiver"]), "round": int(d["round"]),
                      "fate": codec.FATES[int(d["fate"])], "delay_ticks": int(d["delay"]),
                      "age_ticks": int(d["age"])} for d in message.decisions if int(d["fate"]) in codec.FATES]
        return [("/net/links", "phmarl.LinkReport", {"tick": message.tick, "decisions": decisions})]
    if isinstance(message, codec.Report):
        topic = "/world/report" if message.sender == codec.WORLD_SENDER else f"/robot/{message.sender}/report"
        sender = -1 if message.sender == codec.WORLD_SENDER else int(message.sender)
        return [(topic, "phmarl.Report", {"tick": message.tick, "sender": sender, "content": message.content})]
    return []
