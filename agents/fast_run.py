"""A co-simulation run in one process: the sweep's fast mode.

The same world backend and accounting as the world server, the same per-robot step
(controllers/robot_runtime.py, every robot through its own bus/impairment/receiver.LinkReceiver,
as the agents), and the same metrics; only the bus and the processes are gone. With the kinematic
world the result equals the multi-process run's to 1e-6 (tests/test_sweep.py), because every
decision in either is a pure function of (seed, tick, round, sender, receiver) and the poses.
"""

from __future__ import annotations

import numpy as np

from agents.experiment import ExperimentConfig
from agents.metrics import team_metrics
from bus.impairment import ImpairmentLayer, LinkDecision, load_profile
from bus.impairment.receiver import LinkReceiver, total_fates
from controllers.robot_runtime import BarrierRecord, TeamRuntime, load_checkpoint_policy
from controllers.unicycle_mapping import DEFAULT_PROJECTION_M
from world.accounting import Accounting
from world.contract import initial_layout
from world.server import advance_world, make_backend


def team_links(profile: str, seed: int, r_comm_m: float, n_robots: int, deadline_ms: float | None,
               keep_decisions: bool = False) -> list[LinkReceiver]:
    """Every robot's receiving end, as its agent process would have it."""
    layer = ImpairmentLayer(load_profile(profile), seed, r_comm_m)
    return [LinkReceiver(layer, i, deadline_ms=deadline_ms, keep_decisions=keep_decisions) for i in range(n_robots)]


def run_fast(config: ExperimentConfig, projection_m: float = DEFAULT_PROJECTION_M,
             link_log: list[LinkDecision] | None = None, pose_log: list[np.ndarray] | None = None) -> dict:
    """The team metrics of the experiment (the same keys as the co-simulation's metrics.json); every link decision
    is appended to ``link_log`` when one is given, and the poses (n, 3) of every tick, the start first, to
    ``pose_log``."""
    world_config = config.world_config()
    n = config.robots
    starts, goals = initial_layout(world_config)
    links = team_links(config.profile, config.seed, config.r_comm_m, n, 1000 * config.round_deadline_s,
                       keep_decisions=link_log is not None)
    team = TeamRuntime(load_checkpoint_policy(config.checkpoint), links,
                       control_period_s=world_config.control_period_s, projection_m=projection_m,
                       certificate="shares" if config.barrier_certificate else None, r_comm_m=config.r_comm_m)
    backend = make_backend(world_config)
    accounting = Accounting(n)
    alive = np.ones(n, dtype=bool)
    try:
        step = backend.reset(starts)
        poses = [step.poses]
        for tick in range(world_config.ticks):
            commands = team.tick(tick, step.poses, goals)
            step, _, _ = advance_world(backend, accounting, commands, alive)
            poses.append(step.poses)
        team.tick(world_config.ticks, step.poses, goals)  # the agents also run the rounds on the world's final tick
        if link_log is not None:
            link_log += [d for receiver in links for d in receiver.take_decisions()]
    finally:
        backend.close()
    barrier = held_s = None
    if config.barrier_certificate:
        barrier = BarrierRecord.total([robot.barrier for robot in team.robots]).as_metrics()
        held_s = np.array([robot.barrier.held_for_s(world_config.control_period_s) for robot in team.robots])
    if pose_log is not None:
        pose_log += poses
    metrics = team_metrics(np.array(poses), goals, world_config.control_period_s, accounting.as_dict(), [],
                           total_fates(links), barrier, held_s)
    metrics["mode"] = "fast"
    return metrics
