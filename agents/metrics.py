"""Team and robot metrics of a co-simulation, from what the run recorded (so ``phmarl replay`` agrees).

Per robot: travel distance (m, path length of its centre), time to goal (s, the first tick from
which it stays within 0.075 m of its goal to the end; None if it never settles), success (within
0.075 m at the end), how it ended (``end``: settled, held by the certificate, stuck beside a robot, at a wall or
alone, or still moving:
agents/unsettled.py), boundary errors and deadline misses (the world's accounting). Per team: the
success rate, the mean time to goal censored at the horizon (a robot that never settles counts the run's
length, so that a team that leaves robots behind does not look fast), how many were censored, the
mean over the robots that settled, and how many of those that never settled ended stuck beside another robot or
alone (``robots_stuck_beside_a_robot``, ``robots_stuck_alone``, ``robots_stuck_at_a_wall``); collisions (the Robotarium's too-close pair-ticks:
pairs whose centres, shifted 0.025 m forward, are within 0.135 m, counted per tick) and the longest time one pair
stayed too close without a break (``longest_too_close_s``, from the poses after each tick, every robot counted: a
jam, which the count cannot tell from many brief passes), the same pair-ticks split by encounter
(``too_close_at_goal``, ``_head_on``, ``_same_way``, ``_crossing``, ``_stalled``: agents/encounters.py), the minimum
separation (the smallest distance between two robots' centres over the run), boundary errors, deadline misses,
failed robots, the links' fates (counts per fate from every agent's link reports) and what the barrier certificates did
(controllers/robot_runtime.BarrierRecord: interventions, their mean size, stops, holds; None where the run
does not know, as in a replay).
"""

from __future__ import annotations

import numpy as np

from agents.encounters import too_close_encounters
from agents.unsettled import robot_ends, stuck_counts
from bus import codec
from bus.recording import Recording
from controllers.robot_runtime import GOAL_REACHED_M
from world.accounting import longest_too_close_ticks, min_separation_m, settled_steps


def robot_metrics(poses: np.ndarray, goals: np.ndarray, control_period_s: float,
                  held_s: np.ndarray | None = None) -> list[dict]:
    """poses (T + 1, n, 3) and goals (n, 2) -> one dict per robot; ``held_s``: agents/unsettled.robot_ends's."""
    steps = np.linalg.norm(np.diff(poses[:, :, :2], axis=0), axis=-1)
    distance = np.linalg.norm(poses[:, :, :2] - goals[None], axis=-1)
    within = distance < GOAL_REACHED_M
    settled = settled_steps(within)
    ends = robot_ends(poses, settled >= 0, control_period_s, held_s)
    rows = []
    for i in range(poses.shape[1]):
        rows.append({"robot": i, "travel_distance_m": float(steps[:, i].sum()),
                     "time_to_goal_s": None if settled[i] < 0 else int(settled[i]) * control_period_s,
                     "final_distance_m": float(distance[-1, i]), "success": bool(within[-1, i]), "end": ends[i]})
    return rows


def team_metrics(poses: np.ndarray, goals: np.ndarray, control_period_s: float, accounting: dict,
                 failed_robots: list[int], link_fates: dict[str, int], barrier: dict | None = None,
                 held_s: np.ndarray | None = None) -> dict:
    """``barrier``: BarrierRecord.as_metrics() of the whole team, None when unknown; ``held_s`` (n,): how long the
    certificate had held each robot at the end (BarrierRecord.held_for_s), None when no certificate ran."""
    robots = robot_metrics(poses, goals, control_period_s, held_s)
    for row in robots:
        i = row["robot"]
        row["boundary_errors"] = accounting.get("per_robot_boundary", [0] * len(robots))[i]
        row["deadline_misses"] = accounting.get("per_robot_deadline_misses", [0] * len(robots))[i]
        row["failed"] = i in failed_robots
    horizon_s = (poses.shape[0] - 1) * control_period_s
    times = [r["time_to_goal_s"] for r in robots if r["time_to_goal_s"] is not None]
    censored = [horizon_s if r["time_to_goal_s"] is None else r["time_to_goal_s"] for r in robots]
    return {
        "robots": len(robots),
        "ticks": int(poses.shape[0] - 1),
        "success_rate": float(np.mean([r["success"] for r in robots])),
        "collisions": int(accounting.get("too_close", 0)),
        "longest_too_close_s": longest_too_close_ticks(poses[1:]) * control_period_s,
        **too_close_encounters(poses, goals, control_period_s),
        "min_separation_m": min_separation_m(poses),
        "boundary_errors": int(accounting.get("boundary_violations", 0)),
        "actuator_overruns": int(accounting.get("actuator_overruns", 0)),
        "physics_contacts": int(accounting.get("robot_contacts", 0)),
        "deadline_misses": int(accounting.get("deadline_misses", 0)),
        "failed_robots": sorted(failed_robots),
        "travel_distance_mean_m": float(np.mean([r["travel_distance_m"] for r in robots])),
        "time_to_goal_mean_s": float(np.mean(censored)) if censored else None,
        "time_to_goal_censored": len(robots) - len(times),
        "time_to_goal_arrived_mean_s": float(np.mean(times)) if times else None,
        **stuck_counts([r["end"] for r in robots]),
        "final_distance_mean_m": float(np.mean([r["final_distance_m"] for r in robots])),
        "link_fates": dict(sorted(link_fates.items())),
        **(barrier or {"barrier_interventions": None, "barrier_mean_change_m_s": None, "barrier_stops": None,
                       "barrier_holds": None}),
        "per_robot": robots,
    }


def metrics_from_recording(recording: Recording, run: str, control_period_s: float) -> dict:
    """The team metrics of a run from its MCAP recording alone."""
    rid = codec.run_id(run)
    ticks = recording.ticks(rid)
    if len(ticks["tick"]) == 0:
        raise ValueError("the recording holds no world ticks of this run")
    final = [m for _, m in recording.messages(rid) if codec.is_the_worlds_final_report(m)]
    accounting = final[-1].content["accounting"] if final else {}
    failed = final[-1].content.get("failed_robots", []) if final else []
    decisions = recording.link_decisions(rid)
    fates = {codec.FATES[int(code)]: int(count) for code, count in zip(*np.unique(decisions["fate"], return_counts=True))}
    order = np.argsort(ticks["tick"], kind="stable")
    _, first = np.unique(ticks["tick"][order], return_index=True)
    poses = ticks["poses"][order][first]
    metrics = team_metrics(poses, ticks["goals"][-1], control_period_s, accounting, failed, fates)
    metrics["recording_complete"] = bool(final)
    return metrics
