"""A pH-MARL team on the Robotarium: every robot runs its own policy on its own view of its neighbours.

Written by ``phmarl export`` (phmarl-testbed). Each iteration: the poses (once per step), every
PERIOD iterations the three message rounds of the policy per robot, with the configured impairment
applied to every directed link (the robot's own view), the double-integrator velocity integrated
and mapped to (v, w), then the barrier certificate (cvxopt) and the wheel limit, set, step. At the end
the metrics go to metrics.json in the working directory, then the closing debug call.
"""

import json
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import rps.robotarium as robotarium  # noqa: E402

from agents.impaired_delivery import ImpairedDelivery  # noqa: E402
from bus.impairment import ImpairmentLayer  # noqa: E402
from bus.impairment.profile import profile_from_mapping  # noqa: E402
from controllers.numpy_runtime import PolicyRuntime  # noqa: E402
from controllers.three_rounds import team_rounds  # noqa: E402
from robotarium_bridge.barrier_certificates import filter_commands  # noqa: E402
from robotarium_bridge.unicycle_mapping import PlanarModel, planar_to_unicycle  # noqa: E402

with open(os.path.join(HERE, "policy_config.json")) as handle:
    CONFIG = json.load(handle)
N = int(CONFIG["robots"])
ITERATIONS = int(CONFIG["iterations"])
PERIOD = int(CONFIG["period_iterations"])
GOAL_REACHED_M = float(CONFIG["goal_reached_m"])
goals = np.array(CONFIG["goals"], dtype=float)

r = robotarium.Robotarium(number_of_robots=N, show_figure=True, sim_in_real_time=False,
                          initial_conditions=np.array(CONFIG["initial_conditions"], dtype=float))
runtime = PolicyRuntime.load(os.path.join(HERE, "weights.npz"))
model = PlanarModel(runtime.mass_kg, runtime.drag_per_step, runtime.dt_s, runtime.max_speed_m_s)
layer = ImpairmentLayer(profile_from_mapping(CONFIG["profile"], "profile"), int(CONFIG["seed"]), float(CONFIG["r_comm_m"]))
delivery = ImpairedDelivery(layer, N, deadline_ms=float("inf"))
everyone = np.ones((N, N), dtype=bool)
velocity, desired = np.zeros((N, 2)), np.zeros((N, 2))
travelled, settled_at, failed_filters = np.zeros(N), np.full(N, -1), 0
previous = None
for k in range(ITERATIONS):
    x = r.get_poses()
    poses = x.T
    if previous is not None:
        travelled += np.linalg.norm(poses[:, :2] - previous[:, :2], axis=1)
    previous = poses.copy()
    within = np.linalg.norm(poses[:, :2] - goals, axis=1) < GOAL_REACHED_M
    settled_at = np.where(within, np.where(settled_at < 0, k, settled_at), -1)
    if k % PERIOD == 0:
        delivery.tick, delivery.positions = k // PERIOD, poses[:, :2]
        states = np.concatenate([poses[:, :2], runtime.mass_kg * velocity, goals, np.zeros((N, runtime.n_extra))], axis=1)
        velocity = model.integrate(velocity, team_rounds(runtime, states, everyone, deliver=delivery).action)
        desired = planar_to_unicycle(velocity, poses)
    safe = filter_commands(poses, desired, solver="cvxopt")
    failed_filters += 0 if safe.ok else 1
    r.set_velocities(np.arange(N), safe.commands.T)
    r.step()

final = np.linalg.norm(previous[:, :2] - goals, axis=1)
metrics = {"robots": N, "iterations": ITERATIONS, "success_rate": float((final < GOAL_REACHED_M).mean()),
           "final_distance_m": final.tolist(), "travel_distance_m": travelled.tolist(),
           "time_to_goal_s": [None if s < 0 else float(s * 0.033) for s in settled_at],
           "barrier_failures": failed_filters, "link_fates": dict(delivery.fates)}
with open("metrics.json", "w") as handle:
    json.dump(metrics, handle)
try:
    r.debug()
except AttributeError:  # the older API
    r.call_at_scripts_end()
