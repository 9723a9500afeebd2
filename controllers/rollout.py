"""In-process rollout of a team on the open-loop model, each robot running the three rounds itself.

The robots run :func:`controllers.three_rounds.team_rounds` (the numpy runtime, as agent processes
will) on the damped double integrator of :mod:`controllers.dynamics`, with the graph from r_comm.
It stands in for the co-simulation until that exists, and is the reference an in-process check of
the co-simulation compares against. No torch here.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from controllers.dynamics import DampedDoubleIntegrator
from controllers.numpy_runtime import PolicyRuntime
from controllers.three_rounds import team_rounds



def adjacency_within(positions_m: np.ndarray, r_comm_m: float) -> np.ndarray:
    """(n, 2) -> (n, n) bool: pairs closer than r_comm_m, self included (the graph of :mod:`controllers.neighbourhood`)."""
    distance = np.linalg.norm(positions_m[:, None, :] - positions_m[None, :, :], axis=-1)
    return (distance < r_comm_m) | np.eye(len(positions_m), dtype=bool)


def random_team(n_robots: int, seed: int, half_width_m: float = 1.0, min_separation_m: float = 0.25) -> np.ndarray:
    """States (n, 6) at rest: positions and goals uniform in the square, each set at least min_separation_m apart."""
    rng = np.random.default_rng(seed)

    def spread() -> np.ndarray:
        points: list[np.ndarray] = []
        while len(points) < n_robots:
            candidate = rng.uniform(-half_width_m, half_width_m, size=2)
            if all(np.linalg.norm(candidate - p) >= min_separation_m for p in points):
                points.append(candidate)
        return np.array(points)

    return np.concatenate([spread(), np.zeros((n_robots, 2)), spread()], axis=1)


@dataclass
class Rollout:
    states: np.ndarray  # (T + 1, n, 6): x^i every step, momentum p = m v
    actions: np.ndarray  # (T, n, 2)
    hamiltonian_gradients: np.ndarray  # (T, n, 4)

    def goal_distances_m(self) -> np.ndarray:
        """(T + 1, n) distance of every robot to its goal."""
        return np.linalg.norm(self.states[:, :, 0:2] - self.states[:, :, 4:6], axis=-1)


def rollout(runtime: PolicyRuntime, initial_states: np.ndarray, steps: int, r_comm_m: float,
            model: DampedDoubleIntegrator | None = None,
            on_step: Callable[[int, np.ndarray], None] | None = None) -> Rollout:
    """Roll the team forward ``steps`` steps with the deterministic (mean) action.

    ``model`` defaults to the open-loop model the policy was built for (its architecture's mass, drag, dt, speed cap).
    """
    model = model or DampedDoubleIntegrator(runtime.mass_kg, runtime.drag_per_step, runtime.dt_s, runtime.max_speed_m_s)
    states = [np.asarray(initial_states, dtype=np.float64).copy()]
    actions, gradients = [], []
    for step in range(steps):
        x = states[-1]
        adjacency = adjacency_within(x[:, 0:2], r_comm_m)
        result = team_rounds(runtime, x, adjacency, r_comm_m=r_comm_m)
        position, velocity = model.step(x[:, 0:2], x[:, 2:4] / model.mass_kg, result.action)
        following = x.copy()
        following[:, 0:2], following[:, 2:4] = position, velocity * model.mass_kg
        states.append(following)
        actions.append(result.action)
        gradients.append(result.dH_dx)
        if on_step is not None:
            on_step(step, following)
    return Rollout(states=np.array(states), actions=np.array(actions), hamiltonian_gradients=np.array(gradients))
