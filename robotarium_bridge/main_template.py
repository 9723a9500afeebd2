"""A pH-MARL team on the Robotarium: every robot runs its own policy on its own view of its neighbours.

Written by ``phmarl export`` (phmarl-testbed). Each iteration (one world tick of 0.033 s): the poses
(once per step), then every robot's step of controllers/robot_runtime.py: every PERIOD iterations
the three message rounds of the policy, each directed link through that robot's LinkReceiver with
the configured impairment (delays counted in iterations, as everywhere in the testbed), the
double-integrator velocity integrated and mapped to (v, w); on every iteration the robot's share
of the barrier certificate. Set, step. At the end the metrics go to metrics.json in the working
directory, then the closing debug call.
"""

import json
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import rps.robotarium as robotarium  # noqa: E402

from bus.impairment.layer import ImpairmentLayer  # noqa: E402
from bus.impairment.profile import profile_from_mapping  # noqa: E402
from bus.impairment.receiver import LinkReceiver, total_fates  # noqa: E402
from controllers.numpy_runtime import PolicyRuntime  # noqa: E402
from controllers.robot_runtime import CONTROL_PERIOD_S, GOAL_REACHED_M, BarrierRecord, TeamRuntime  # noqa: E402
from world.accounting import min_separation_m  # noqa: E402

with open(os.path.join(HERE, "policy_config.json")) as handle:
    CONFIG = json.load(handle)
N = int(CONFIG["robots"])
ITERATIONS = int(CONFIG["iterations"])
goals = np.array(CONFIG["goals"], dtype=float)

r = robotarium.Robotarium(number_of_robots=N, show_figure=True, sim_in_real_time=False,
                          initial_conditions=np.array(CONFIG["initial_conditions"], dtype=float))
layer = ImpairmentLayer(profile_from_mapping(CONFIG["profile"], "profile"), int(CONFIG["seed"]), float(CONFIG["r_comm_m"]))
links = [LinkReceiver(layer, i, keep_decisions=bool(CONFIG.get("log_links"))) for i in range(N)]
team = TeamRuntime(PolicyRuntime.load(os.path.join(HERE, "weights.npz")), links, control_period_s=CONTROL_PERIOD_S,
                   certificate=CONFIG.get("certificate", "joint"), r_comm_m=float(CONFIG["r_comm_m"]))
travelled, settled_at, min_separation = np.zeros(N), np.full(N, -1), np.inf
decisions = []
previous = None
for k in range(ITERATIONS):
    poses = r.get_poses().T
    if previous is not None:
        travelled += np.linalg.norm(poses[:, :2] - previous[:, :2], axis=1)
    previous = poses.copy()
    if N > 1:
        min_separation = min(min_separation, min_separation_m(poses[None]))
    within = np.linalg.norm(poses[:, :2] - goals, axis=1) < GOAL_REACHED_M
    settled_at = np.where(within, np.where(settled_at < 0, k, settled_at), -1)
    commands = team.tick(k, poses, goals)
    decisions += [[d.tick, d.round, d.sender, d.receiver, d.fate, d.delay_ticks, d.age_ticks]
                  for receiver in links for d in receiver.take_decisions()]
    r.set_velocities(np.arange(N), commands.T)
    r.step()

final = np.linalg.norm(previous[:, :2] - goals, axis=1)
metrics = {"robots": N, "iterations": ITERATIONS, "success_rate": float((final < GOAL_REACHED_M).mean()),
           "final_distance_m": final.tolist(), "travel_distance_m": travelled.tolist(),
           "time_to_goal_s": [None if s < 0 else float(s * CONTROL_PERIOD_S) for s in settled_at],
           "min_separation_m": float(min_separation) if N > 1 else None, "link_fates": total_fates(links),
           **BarrierRecord.total([robot.barrier for robot in team.robots]).as_metrics()}
if CONFIG.get("log_links"):
    metrics["link_decisions"] = decisions
with open("metrics.json", "w") as handle:
    json.dump(metrics, handle)
try:
    r.debug()
except AttributeError:  # the older API
    r.call_at_scripts_end()
