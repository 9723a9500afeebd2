"""``phmarl classical``: a checkpoint folder of a classical baseline (controllers/classical_policy.py).

It is a checkpoint like a trained policy's (weights.npz with no tensors, only its ``__meta__``, and checkpoint.json),
for a deployment scenario's robot model, time scale and radius, so that everything that takes a checkpoint runs it:
agents, fast mode, studies, packages and ``phmarl eval``. Its record says it is hand-set and with which gains.
"""

from __future__ import annotations

from pathlib import Path

from controllers.actor import SquashedGaussianActor
from controllers.checkpoint import save_checkpoint
from controllers.classical_policy import goal_damping
from controllers.transfer import check_deployed_step, checked_architecture, scenario_dynamics, transfer_record


def write_classical_checkpoint(out: Path, scenario: str = "robotarium_navigation_native", goal_stiffness_n_per_m: float = 8.0,
                               goal_damping_n_s_per_m: float | None = None, separation_gain: float = 0.0,
                               separation_distance_m: float = 0.3, time_scale: float = 2.64, r_comm_m: float | None = 0.75,
                               interaction_graph: str = "disk", deployable: bool = True, observed_point_m: float = 0.0) -> Path:
    """A PD (``separation_gain`` 0) or PD + separation controller for ``scenario``'s robots, deployed like the shipped
    policies (``time_scale`` 2.64 and r_comm 0.75 m: the Robotarium's speed limit, docs/training.md); returns the folder.
    ``deployable=False``: a baseline for ``scenario``'s own evaluation only (``phmarl eval``, the paper's tables), whose
    step need not be a whole number of the world's ticks (VMAS navigation's 0.1 s is not)."""
    values = {"kind": "classical", **scenario_dynamics(scenario), "goal_stiffness_n_per_m": goal_stiffness_n_per_m,
              "goal_damping_n_s_per_m": goal_damping_n_s_per_m, "separation_gain": separation_gain,
              "separation_distance_m": separation_distance_m, "time_scale": time_scale,
              "interconnection": "own", "interaction_graph": interaction_graph, "observed_point_m": observed_point_m}
    architecture = checked_architecture(values)
    if deployable:
        check_deployed_step(architecture)
    gains = {"goal_stiffness_n_per_m": goal_stiffness_n_per_m, "goal_damping_n_s_per_m": goal_damping(architecture),
             "separation_gain": separation_gain, "separation_distance_m": separation_distance_m}
    record = transfer_record(scenario, r_comm_m, {"hand_set": gains}, architecture)
    return save_checkpoint(out, SquashedGaussianActor(architecture), config=record)
