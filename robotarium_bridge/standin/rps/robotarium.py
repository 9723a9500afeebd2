"""The stand-in ``rps.robotarium.Robotarium``: the V2 API, its limits, its per-step checks, its report.

    r = Robotarium(number_of_robots=N, show_figure=True, initial_conditions=poses_3xN, sim_in_real_time=False)
    x = r.get_poses()              # 3 x N, exactly once per step()
    r.set_velocities(ids, vw_2xN)   # v (m/s), w (rad/s)
    r.step()
    r.debug()                      # the closing report (older API: call_at_scripts_end)

Per step: time step 0.033 s; |v| clipped to 0.2 m/s; each wheel clipped to 12.5 rad/s separately (which
bends the arc) and counted as an actuator overrun; counted: robot centres outside [-1.6, 1.6] x [-1, 1]
and pairs whose centres, each shifted 0.025 m forward, are within 0.135 m. Before the experiment the
robots are driven from charger slots to the initial conditions (``PHMARL_STANDIN_DRIVE_TO_START=1``;
the time counts against the 900 s limit). ``debug()`` prints the report and writes the verdict as
JSON to ``$PHMARL_STANDIN_VERDICT`` (default ``robotarium_verdict.json``). With
``PHMARL_STANDIN_BACKEND=pybullet`` robots move in the testbed's PyBullet world instead of by exact
unicycle kinematics. ``show_figure=True`` draws headless (matplotlib Agg), once every 30 steps.
"""

from __future__ import annotations

import json
import os

import numpy as np

TIME_STEP_S = 0.033
MAX_LINEAR_SPEED_M_S = 0.2
WHEEL_RADIUS_M = 0.016
BASE_LENGTH_M = 0.11
MAX_WHEEL_RAD_S = 12.5
BOUNDARIES = (-1.6, 1.6, -1.0, 1.0)
COLLISION_DIAMETER_M = 0.135
COLLISION_OFFSET_M = 0.025
MAX_ROBOTS = 20
TIME_LIMIT_S = 900.0


def _testbed_pybullet_world():
    """The testbed's PyBulletWorld class (``$PHMARL_TESTBED_ROOT``), imported past the package's own ``world/``.

    A package ships ``world/gternal.py`` only; for the PyBullet backend the testbed's ``world`` package
    takes its place while the class is imported (the two ``gternal.py`` are the same file).
    """
    import importlib
    import sys

    root = os.environ["PHMARL_TESTBED_ROOT"]
    shadowed = {name: module for name, module in sys.modules.items() if name == "world" or name.startswith("world.")}
    for name in shadowed:
        del sys.modules[name]
    sys.path.insert(0, root)
    try:
        return importlib.import_module("world.pybullet_world").PyBulletWorld
    finally:
        sys.path.remove(root)


class Robotarium:
    def __init__(self, *, number_of_robots: int = -1, show_figure: bool = True, sim_in_real_time: bool = False,
                 initial_conditions: np.ndarray | None = None):
        if not isinstance(number_of_robots, int) or isinstance(number_of_robots, bool):
            raise TypeError(f"number_of_robots must be a plain int, got {type(number_of_robots).__name__}")
        if not 0 < number_of_robots <= MAX_ROBOTS:
            raise ValueError(f"number_of_robots must be in 1..{MAX_ROBOTS}, got {number_of_robots}")
        self.number_of_robots = number_of_robots
        self.show_figure = show_figure
        if initial_conditions is None:
            raise ValueError("give explicit initial_conditions (3 x N): the drive to random ones can take minutes")
        initial_conditions = np.asarray(initial_conditions, dtype=float)
        if initial_conditions.shape != (3, number_of_robots):
            raise ValueError(f"initial_conditions must be 3 x {number_of_robots}, got {initial_conditions.shape}")
        self.poses = initial_conditions.copy()
        self.velocities = np.zeros((2, number_of_robots))
        self._called_step, self._checked_poses = True, False
        self.steps = 0
        self.errors = {"boundary": 0, "collision": 0, "actuator": 0}
        self.start_phase_s = self._drive_to_start() if os.environ.get("PHMARL_STANDIN_DRIVE_TO_START") == "1" else 0.0
        self.backend = None
        if os.environ.get("PHMARL_STANDIN_BACKEND") == "pybullet":
            self.backend = _testbed_pybullet_world()(number_of_robots, TIME_STEP_S)
            self.poses = self.backend.reset(self.poses.T).poses.T.copy()
        self._figure = None

    def _drive_to_start(self) -> float:
        """Charger slots along the bottom wall to the initial conditions at 0.1 m/s, one after the other."""
        slots = np.column_stack([np.linspace(-1.4, 1.4, self.number_of_robots), np.full(self.number_of_robots, -0.9)])
        distances = np.linalg.norm(self.poses[:2].T - slots, axis=1)
        return float(distances.sum() / 0.1)

    def get_poses(self) -> np.ndarray:
        if self._checked_poses:
            raise RuntimeError("get_poses() may be called only once per step()")
        self._checked_poses, self._called_step = True, False
        return self.poses.copy()

    def set_velocities(self, ids, velocities: np.ndarray) -> None:
        velocities = np.asarray(velocities, dtype=float)
        ids = np.arange(self.number_of_robots) if ids is None else np.asarray(ids)
        if velocities.shape != (2, len(ids)):
            raise ValueError(f"velocities must be 2 x {len(ids)}, got {velocities.shape}")
        if not np.isfinite(velocities).all():
            raise ValueError("velocities must be finite")
        self.velocities[:, ids] = velocities

    def _limited(self) -> np.ndarray:
        v = np.clip(self.velocities[0], -MAX_LINEAR_SPEED_M_S, MAX_LINEAR_SPEED_M_S)
        w = self.velocities[1]
        left = (v - w * BASE_LENGTH_M / 2) / WHEEL_RADIUS_M
        right = (v + w * BASE_LENGTH_M / 2) / WHEEL_RADIUS_M
        over = (np.abs(left) > MAX_WHEEL_RAD_S + 1e-9) | (np.abs(right) > MAX_WHEEL_RAD_S + 1e-9)
        self.errors["actuator"] += int(over.sum())
        left, right = np.clip(left, -MAX_WHEEL_RAD_S, MAX_WHEEL_RAD_S), np.clip(right, -MAX_WHEEL_RAD_S, MAX_WHEEL_RAD_S)
        return np.vstack([WHEEL_RADIUS_M * (left + right) / 2, WHEEL_RADIUS_M * (right - left) / BASE_LENGTH_M])

    def step(self) -> None:
        if not self._checked_poses:
            raise RuntimeError("call get_poses() before each step()")
        command = self._limited()
        if self.backend is not None:
            self.poses = self.backend.step(command.T).poses.T.copy()
        else:
            theta = self.poses[2]
            self.poses[0] += TIME_STEP_S * np.cos(theta) * command[0]
            self.poses[1] += TIME_STEP_S * np.sin(theta) * command[0]
            self.poses[2] = np.arctan2(np.sin(theta + TIME_STEP_S * command[1]), np.cos(theta + TIME_STEP_S * command[1]))
        self._count_errors()
        self._checked_poses, self._called_step = False, True
        self.steps += 1
        if self.show_figure and self.steps % 30 == 0:
            self._draw()

    def _count_errors(self) -> None:
        x, y, theta = self.poses
        outside = (x < BOUNDARIES[0]) | (x > BOUNDARIES[1]) | (y < BOUNDARIES[2]) | (y > BOUNDARIES[3])
        self.errors["boundary"] += int(outside.sum())
        ahead = np.vstack([x + COLLISION_OFFSET_M * np.cos(theta), y + COLLISION_OFFSET_M * np.sin(theta)]).T
        distance = np.linalg.norm(ahead[:, None] - ahead[None], axis=-1)
        self.errors["collision"] += int(np.triu(distance < COLLISION_DIAMETER_M, k=1).sum())

    def _draw(self) -> None:
        import matplotlib

        matplotlib.use("Agg")
        from matplotlib import pyplot

        if self._figure is None:
            self._figure, self._axis = pyplot.subplots(figsize=(6, 4))
        self._axis.clear()
        self._axis.set_xlim(BOUNDARIES[0], BOUNDARIES[1])
        self._axis.set_ylim(BOUNDARIES[2], BOUNDARIES[3])
        self._axis.plot(self.poses[0], self.poses[1], "o")

    def verdict(self) -> dict:
        duration = self.start_phase_s + self.steps * TIME_STEP_S
        accepted = self.errors["boundary"] == 0 and self.errors["collision"] == 0 and duration <= TIME_LIMIT_S
        return {"accepted": accepted, "robots_too_close": self.errors["collision"],
                "robots_outside_boundaries": self.errors["boundary"], "exceeded_actuator_limits": self.errors["actuator"],
                "duration_s": duration, "iterations": self.steps, "drive_to_start_s": self.start_phase_s}

    def debug(self) -> None:
        verdict = self.verdict()
        print("##### DEBUG OUTPUT #####")
        print(f"Your simulation will take approximately {verdict['duration_s']:.1f} real seconds when deployed.")
        if verdict["robots_outside_boundaries"]:
            print(f"\tSimulation had {verdict['robots_outside_boundaries']} state boundary errors.")
        if verdict["robots_too_close"]:
            print(f"\tSimulation had {verdict['robots_too_close']} collision errors.")
        if verdict["exceeded_actuator_limits"]:
            print(f"\tSimulation had {verdict['exceeded_actuator_limits']} actuator limit errors (warning).")
        print("Your simulation will " + ("" if verdict["accepted"] else "NOT ") + "run on the Robotarium.")
        with open(os.environ.get("PHMARL_STANDIN_VERDICT", "robotarium_verdict.json"), "w") as handle:
            json.dump(verdict, handle)
        if self.backend is not None:
            self.backend.close()
