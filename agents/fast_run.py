"""A co-simulation run in one process: the sweep's fast mode.

The same world backend and accounting as the world server, the same per-robot three rounds on the
numpy runtime, the same impairment layer applied per directed link on receive with each receiver's
own message history, the same integration and unicycle mapping as the agent processes, and the
same metrics; only the bus and the processes are gone. With the kinematic world the result equals
the multi-process run's to 1e-6 (tests/test_sweep.py), because every decision in either is a pure
function of (seed, tick, round, sender, receiver) and the poses.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from agents.agent import policy_period_ticks
from agents.experiment import ExperimentConfig
from agents.metrics import team_metrics
from agents.impaired_delivery import ImpairedDelivery
from bus.impairment import ImpairmentLayer, load_profile
from controllers.numpy_runtime import PolicyRuntime
from controllers.three_rounds import team_rounds
from robotarium_bridge.barrier_certificates import filter_each_robot
from robotarium_bridge.unicycle_mapping import DEFAULT_PROJECTION_M, PlanarModel, planar_to_unicycle
from world.accounting import Accounting
from world.contract import initial_layout
from world.server import advance_world, make_backend


def run_fast(config: ExperimentConfig, projection_m: float = DEFAULT_PROJECTION_M) -> dict:
    """The team metrics of the experiment (the same keys as the co-simulation's metrics.json)."""
    world_config = config.world_config()
    n = config.robots
    starts, goals = initial_layout(world_config)
    runtime = PolicyRuntime.load(Path(config.checkpoint) / "weights.npz")
    model = PlanarModel(runtime.mass_kg, runtime.drag_per_step, runtime.dt_s, runtime.max_speed_m_s)
    period = policy_period_ticks(runtime.dt_s, world_config.control_period_s)
    delivery = ImpairedDelivery(ImpairmentLayer(load_profile(config.profile), config.seed, config.r_comm_m), n,
                                deadline_ms=1000 * config.round_deadline_s)
    everyone = np.ones((n, n), dtype=bool)
    backend = make_backend(world_config)
    accounting = Accounting(n)
    alive = np.ones(n, dtype=bool)
    try:
        step = backend.reset(starts)
        poses = [step.poses]
        velocity, commands = np.zeros((n, 2)), np.zeros((n, 2))
        for tick in range(world_config.ticks + 1):  # the agents also run the rounds on the world's final tick
            if tick % period == 0:
                delivery.tick, delivery.positions = tick, step.poses[:, :2]
                states = np.concatenate([step.poses[:, :2], runtime.mass_kg * velocity, goals,
                                         np.zeros((n, runtime.n_extra))], axis=1)
                result = team_rounds(runtime, states, everyone, deliver=delivery)
                velocity = model.integrate(velocity, result.action)
                commands = planar_to_unicycle(velocity, step.poses, projection_m)
            if tick == world_config.ticks:
                break
            sent = (np.concatenate([safe.commands for safe in filter_each_robot(step.poses, commands)])
                    if config.barrier_certificate else commands)  # each agent's share of the certificate
            step, _, _ = advance_world(backend, accounting, sent, alive)
            poses.append(step.poses)
    finally:
        backend.close()
    metrics = team_metrics(np.array(poses), goals, world_config.control_period_s, accounting.as_dict(), [],
                           dict(delivery.fates))
    metrics["mode"] = "fast"
    return metrics
