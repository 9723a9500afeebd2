"""The stand-in ``rps.robotarium.Robotarium``: the real V2 simulator's API and behaviour (REFERENCE.md 4, 4b).

    r = Robotarium(number_of_robots=N, show_figure=True, initial_conditions=poses_3xN, sim_in_real_time=False)
    x = r.get_poses()              # 3 x N, exactly once per step()
    r.set_velocities(ids, vw_2xN)   # v (m/s), w (rad/s)
    r.step()
    r.debug()                      # the closing report

As the real one:
- **Constructor**: keywords only, read with defaults (``show_figure`` False, ``sim_in_real_time`` True,
  ``initial_conditions`` empty: random poses 0.5 m apart in 2.75 x 1.75 m); AssertionError unless
  ``number_of_robots`` is an int in 0..50, the flags are bools and ``initial_conditions`` an ndarray.
  Unknown keywords are ignored (the verdict lists them).
- **Initialization**: robots start on charger slots (misc.generate_initial_poses: N of 22, so N > 22 raises
  ValueError) and are driven to the initial conditions by the hybrid pose controller behind the unicycle
  barrier certificate, until all are within 0.05 m and 0.2 rad; a robot that has not moved 0.1 m in 150
  steps drives to a random waypoint until it has. Those steps go through ``step()`` and count as
  iterations; errors are not counted while initializing. ``skip_initialization=True`` places the robots
  directly (the verifier never does: rehearsal forces the phase, ``PHMARL_STANDIN_FORCE_INITIALIZATION=1``).
- **Counting**, at the start of ``step()``, on the poses before integration and the command as set: boundary
  +1 per step if any centre is outside [-1.6, 1.6] x [-1, 1]; too close +1 per pair whose centres, each
  shifted 0.025 m along its heading, are <= 0.135 m apart; actuator +1 per step if any wheel speed
  (1/(2r))(2v -/+ l w) is strictly above 12.5 rad/s. Keys in ``_errors`` appear once non-zero. Then each
  wheel is clipped to 12.5 rad/s separately (no separate clip on v) and the unicycle integrated over 0.033 s.
- ``debug()`` prints the closing verdict; its time is iterations x 0.033 s, the initialization included.
- Importing it sets cvxopt's global options (rps.utilities.barrier_certificates).

Only the stand-in: the real simulator's random draws are unseeded; here ``PHMARL_STANDIN_SEED`` seeds the
global ``random`` and ``np.random`` it draws from, so that a rehearsal repeats. The initialization is cut
off at the 900 s limit (the real one would go on for ever) and the package rejected. Sensors (encoders,
IMU, distance) are not simulated; the figure is drawn headless every 30 steps. ``debug()`` also writes
the verdict as JSON to ``$PHMARL_STANDIN_VERDICT`` when set, with the Python and library versions that
ran it; ``$PHMARL_STANDIN_PROGRESS`` gets the phase and its iterations as it goes. ``PHMARL_STANDIN_BACKEND=pybullet`` moves the robots in the testbed's PyBullet world
(``$PHMARL_TESTBED_ROOT``) instead of by exact unicycle kinematics.
"""

from __future__ import annotations

import json
import os
import platform
import random
import time
import warnings

import numpy as np

from .utilities.barrier_certificates import create_uni_barrier_certificate
from .utilities.controllers import create_pose_controller_hybrid
from .utilities.misc import create_at_pose, generate_initial_poses, generate_random_poses

TIME_LIMIT_S = 900.0
KEYWORDS = ("number_of_robots", "show_figure", "initial_conditions", "use_distance_sensors", "obstacles",
            "sim_in_real_time", "skip_initialization", "show_arena_boundaries", "show_robot_patches",
            "show_distance_endpoints", "show_distance_rays", "show_obstacles")
DEADLOCK_STEPS = 150
DEADLOCK_DISTANCE_M = 0.1
WAYPOINT_REACH_M = 0.25
LIBRARIES = ("numpy", "scipy", "cvxopt", "matplotlib")
PROGRESS_EVERY = 50
"""With ``PHMARL_STANDIN_PROGRESS`` set, every this many steps the phase and its iterations go to that file."""


def _testbed_pybullet_world():
    """The testbed's PyBulletWorld class (``$PHMARL_TESTBED_ROOT``): only for the PyBullet backend, which runs
    with the testbed's own Python (the servers have no PyBullet)."""
    import importlib
    import sys

    sys.path.insert(0, os.environ["PHMARL_TESTBED_ROOT"])
    try:
        return importlib.import_module("world.pybullet_world").PyBulletWorld
    finally:
        sys.path.pop(0)


def library_versions() -> dict[str, str | None]:
    """The versions of the servers' libraries in the Python that runs this (None: not installed)."""
    from importlib import metadata

    versions = {}
    for name in LIBRARIES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return versions


class Robotarium:
    TIME_STEP = 0.033
    MAX_LINEAR_VELOCITY = 0.2
    ROBOT_DIAMETER = 0.11
    WHEEL_RADIUS = 0.016
    BASE_LENGTH = 0.11
    COLLISION_DIAMETER = 0.135
    COLLISION_OFFSET = 0.025
    BOUNDARIES = np.array([-1.6, 1.6, -1.0, 1.0])
    MAX_WHEEL_VELOCITY = MAX_LINEAR_VELOCITY / WHEEL_RADIUS

    def __init__(self, **kwargs):
        number_of_robots = kwargs.get("number_of_robots", -1)
        show_figure = kwargs.get("show_figure", False)
        initial_conditions = kwargs.get("initial_conditions", np.array([]))
        use_distance_sensors = kwargs.get("use_distance_sensors", False)
        sim_in_real_time = kwargs.get("sim_in_real_time", True)
        skip_initialization = kwargs.get("skip_initialization", False)
        assert isinstance(number_of_robots, int), f"NumberOfRobots must be an integer. Received type {type(number_of_robots).__name__}."
        assert isinstance(show_figure, bool), f"ShowFigure must be a boolean. Received type {type(show_figure).__name__}."
        assert isinstance(sim_in_real_time, bool), f"SimInRealTime must be a boolean. Received type {type(sim_in_real_time).__name__}."
        assert isinstance(use_distance_sensors, bool), f"UseDistanceSensors must be a boolean. Received type {type(use_distance_sensors).__name__}."
        assert isinstance(initial_conditions, np.ndarray), f"InitialConditions must be a numpy ndarray. Received type {type(initial_conditions).__name__}."
        assert 0 <= number_of_robots <= 50, "Number of robots must be >= 0 and <= 50"
        self.number_of_robots = number_of_robots
        self.show_figure = show_figure
        self.ignored_keywords = sorted(set(kwargs) - set(KEYWORDS))
        self.seed = int(os.environ.get("PHMARL_STANDIN_SEED", "0"))
        random.seed(self.seed)
        np.random.seed(self.seed)

        n = number_of_robots
        chargers = generate_initial_poses(n, width=3.2 - self.ROBOT_DIAMETER, height=2.0 - self.ROBOT_DIAMETER)
        if initial_conditions.size == 0:
            initial_conditions = generate_random_poses(n, spacing=0.5, width=2.75, height=1.75)
        initial_conditions = np.asarray(initial_conditions, dtype=float)
        self._poses, self._poses_at_chargers = chargers.copy(), chargers.copy()
        self._velocities = np.zeros((2, n))
        self._errors: dict[str, int] = {}
        self._iteration = 0
        self._called_step_already, self._checked_poses_already = True, False
        self._sim_in_real_time = sim_in_real_time
        self._previous_step_time = time.time()
        self._figure = None
        self.non_finite_commands = 0
        self.backend = None
        if os.environ.get("PHMARL_STANDIN_BACKEND") == "pybullet":
            self.backend = _testbed_pybullet_world()(n, self.TIME_STEP)
        self.skip_initialization_requested = bool(skip_initialization)
        if os.environ.get("PHMARL_STANDIN_FORCE_INITIALIZATION") == "1":
            skip_initialization = False
        self.initializing = True
        self.initialization_reached = True
        if skip_initialization:
            self._poses = initial_conditions.copy()
            self._reset_backend()
        else:
            self._reset_backend()
            self.initialize(initial_conditions)
        self.initializing = False
        self.initialization_iterations = self._iteration

    def _reset_backend(self) -> None:
        if self.backend is not None:
            self._poses = self.backend.reset(self._poses.T).poses.T.copy()

    def initialize(self, initial_conditions: np.ndarray) -> None:
        """Drive from the charger slots to ``initial_conditions`` (the module docstring), cut off at TIME_LIMIT_S."""
        print(f"Initializing {self.number_of_robots} robots to initial conditions...")
        n = self.number_of_robots
        barrier = create_uni_barrier_certificate()
        controller = create_pose_controller_hybrid(angular_velocity_limit=np.pi / 3, position_epsilon=0.03,
                                                   position_error=0.05, rotation_error=0.1)
        at_pose = create_at_pose(position_error=0.05, rotation_error=0.2)
        limit_iterations = int(TIME_LIMIT_S / self.TIME_STEP)
        x = self.get_poses()
        anchors, anchor_steps = x.copy(), np.zeros(n, dtype=int)
        waypointing = np.zeros(n, dtype=bool)
        waypoints = generate_random_poses(n, spacing=0.4, width=2.75, height=1.75) if n else np.zeros((3, 0))
        step = 0
        self.step()
        while not at_pose(x, initial_conditions)[0]:
            if self._iteration >= limit_iterations:
                self.initialization_reached = False
                print("The robots did not reach the initial conditions within the time limit.")
                return
            x = self.get_poses()
            dxu = controller(x, initial_conditions)
            arrived = at_pose(x, initial_conditions)[1]
            for i in np.flatnonzero(~arrived):
                moved = np.linalg.norm(anchors[:2, i] - x[:2, i])
                stalled_long = step - anchor_steps[i] > DEADLOCK_STEPS
                if waypointing[i]:
                    dxu[:, i] = controller(x[:, i:i + 1], waypoints[:, i:i + 1])[:, 0]
                    if moved > DEADLOCK_DISTANCE_M:
                        waypointing[i] = False
                    elif stalled_long:
                        waypoints[:, i], anchor_steps[i] = self._random_waypoint(x[:, i]), step
                elif stalled_long and moved < DEADLOCK_DISTANCE_M:
                    waypointing[i] = True
                    waypoints[:, i], anchor_steps[i] = self._random_waypoint(x[:, i]), step
                elif moved > DEADLOCK_DISTANCE_M or np.linalg.norm(controller(x[:, i:i + 1], initial_conditions[:, i:i + 1])) <= 0.1:
                    anchor_steps[i], anchors[:, i] = step, x[:, i]
            step += 1
            self.set_velocities(np.arange(n), barrier(dxu, x))
            self.step()
        print("At initial conditions... Starting Experiment")

    def _random_waypoint(self, pose: np.ndarray) -> np.ndarray:
        """A waypoint within WAYPOINT_REACH_M of ``pose`` in each axis (clamped to the arena), any heading."""
        b = self.BOUNDARIES
        return np.array([np.random.uniform(min(pose[0] + WAYPOINT_REACH_M, b[1]), max(pose[0] - WAYPOINT_REACH_M, b[0])),
                         np.random.uniform(min(pose[1] + WAYPOINT_REACH_M, b[3]), max(pose[1] - WAYPOINT_REACH_M, b[2])),
                         np.random.uniform(-np.pi, np.pi)])

    def get_poses(self) -> np.ndarray:
        assert not self._checked_poses_already, "Can only call get_poses() once per call of step()!"
        self._called_step_already, self._checked_poses_already = False, True
        return self._poses.copy()

    def set_velocities(self, ids, velocities: np.ndarray) -> None:
        """No check of shape or finiteness beyond the column count, as the real one (non-finite ones are counted
        for the verdict's warnings)."""
        assert velocities.shape[1] <= self.number_of_robots, (
            f"Column count of velocities ({velocities.shape[1]}) must be <= number_of_robots ({self.number_of_robots})")
        self.non_finite_commands += int((~np.isfinite(velocities)).any(axis=0).sum())
        self._velocities[:, ids] = velocities

    def wheel_speeds(self, dxu: np.ndarray) -> np.ndarray:
        """2 x N [v; w] -> 2 x N wheel speeds (rad/s), in the real simulator's arithmetic."""
        r, l = self.WHEEL_RADIUS, self.BASE_LENGTH
        return np.vstack([(1 / (2 * r)) * (2 * dxu[0, :] - l * dxu[1, :]), (1 / (2 * r)) * (2 * dxu[0, :] + l * dxu[1, :])])

    def _count_errors(self) -> None:
        if self.initializing:
            return
        x, y, theta = self._poses
        b = self.BOUNDARIES
        if np.any((x < b[0]) | (x > b[1]) | (y < b[2]) | (y > b[3])):
            self._errors["robots_outside_boundaries"] = self._errors.get("robots_outside_boundaries", 0) + 1
        centres = self._poses[:2] + self.COLLISION_OFFSET * np.vstack([np.cos(theta), np.sin(theta)])
        i, j = np.triu_indices(self.number_of_robots, k=1)
        close = int((np.linalg.norm(centres[:, i] - centres[:, j], axis=0) <= self.COLLISION_DIAMETER).sum())
        if close:
            self._errors["robots_too_close"] = self._errors.get("robots_too_close", 0) + close
        if np.any(np.abs(self.wheel_speeds(self._velocities)) > self.MAX_WHEEL_VELOCITY):
            self._errors["exceeded_actuator_limits"] = self._errors.get("exceeded_actuator_limits", 0) + 1

    def _threshold(self, dxu: np.ndarray) -> np.ndarray:
        wheels = np.clip(self.wheel_speeds(dxu), -self.MAX_WHEEL_VELOCITY, self.MAX_WHEEL_VELOCITY)
        r, l = self.WHEEL_RADIUS, self.BASE_LENGTH
        return np.vstack([(r / 2) * (wheels[0] + wheels[1]), (r / l) * (wheels[1] - wheels[0])])

    def step(self) -> None:
        assert not self._called_step_already, "Make sure you call get_poses before calling step()!"
        self._called_step_already, self._checked_poses_already = True, False
        self._count_errors()
        self._iteration += 1
        self._velocities = self._threshold(self._velocities)
        if self.backend is not None:
            self._poses = self.backend.step(self._velocities.T).poses.T.copy()
        else:
            theta = self._poses[2].copy()
            self._poses[0] += self.TIME_STEP * self._velocities[0] * np.cos(theta)
            self._poses[1] += self.TIME_STEP * self._velocities[0] * np.sin(theta)
            heading = theta + self.TIME_STEP * self._velocities[1]
            self._poses[2] = np.arctan2(np.sin(heading), np.cos(heading))
        if self.show_figure and self._iteration % 30 == 0:
            self._draw()
        if self._iteration % PROGRESS_EVERY == 0 and os.environ.get("PHMARL_STANDIN_PROGRESS"):
            started = getattr(self, "initialization_iterations", None)
            with open(os.environ["PHMARL_STANDIN_PROGRESS"], "w") as handle:
                handle.write("initializing {}\n".format(self._iteration) if started is None else
                             "experiment {}\n".format(self._iteration - started))
        if self._sim_in_real_time:
            time.sleep(max(0.0, self.TIME_STEP - (time.time() - self._previous_step_time)))
            self._previous_step_time = time.time()

    def get_distances(self) -> np.ndarray:
        raise NotImplementedError("the stand-in does not simulate the distance sensors")

    def _draw(self) -> None:
        import matplotlib

        matplotlib.use("Agg")
        from matplotlib import pyplot

        if self._figure is None:
            self._figure, self._axis = pyplot.subplots(figsize=(6, 4))
        self._axis.clear()
        self._axis.set_xlim(self.BOUNDARIES[0], self.BOUNDARIES[1])
        self._axis.set_ylim(self.BOUNDARIES[2], self.BOUNDARIES[3])
        self._axis.plot(self._poses[0], self._poses[1], "o")

    def verdict(self) -> dict:
        """What the verifier would conclude, and what ran it."""
        too_close = self._errors.get("robots_too_close", 0)
        outside = self._errors.get("robots_outside_boundaries", 0)
        actuator = self._errors.get("exceeded_actuator_limits", 0)
        duration_s = self._iteration * self.TIME_STEP
        warnings_ = []
        if self.ignored_keywords:
            warnings_.append(f"the constructor ignored unknown keywords: {', '.join(self.ignored_keywords)}")
        if self.skip_initialization_requested:
            warnings_.append("skip_initialization=True: the verifier runs the initialization regardless")
        if self.non_finite_commands:
            warnings_.append(f"{self.non_finite_commands} non-finite velocity commands (the real simulator accepts them)")
        if not self.initialization_reached:
            warnings_.append("the initial conditions were not reached within the time limit")
        accepted = too_close == 0 and outside == 0 and duration_s <= TIME_LIMIT_S and self.initialization_reached
        return {"accepted": accepted, "robots_too_close": too_close, "robots_outside_boundaries": outside,
                "exceeded_actuator_limits": actuator, "errors": dict(self._errors),
                "duration_s": duration_s, "total_iterations": self._iteration,
                "initialization_iterations": self.initialization_iterations,
                "initialization_s": self.initialization_iterations * self.TIME_STEP,
                "iterations": self._iteration - self.initialization_iterations,
                "initialization_reached": self.initialization_reached, "warnings": warnings_, "seed": self.seed,
                "python": platform.python_version(), "libraries": library_versions()}

    def debug(self) -> None:
        verdict = self.verdict()
        print(f"Your simulation took approximately {verdict['duration_s']:.2f} real seconds to execute.\n")
        hard = verdict["robots_too_close"] + verdict["robots_outside_boundaries"]
        actuator = verdict["exceeded_actuator_limits"]
        if hard == 0 and actuator == 0:
            print("No errors or warnings in your simulation!  Your script will run on the Robotarium!\n")
        elif hard == 0:
            print("No hard errors detected, your script will run on the Robotarium!\n")
            print(f"WARNING: {actuator} out of {self._iteration} timesteps had velocity command(s) exceed actuator limits.")
        else:
            print("Errors detected, your script will NOT run on the Robotarium!\n")
            if verdict["robots_too_close"]:
                print(f"\t Simulation had {verdict['robots_too_close']} time steps where robots were too close (potential collision).")
            if verdict["robots_outside_boundaries"]:
                print(f"\t Simulation had {verdict['robots_outside_boundaries']} time steps where robots were outside boundaries.")
        for line in verdict["warnings"]:
            warnings.warn(f"stand-in: {line}")
        path = os.environ.get("PHMARL_STANDIN_VERDICT")
        if path:
            with open(path, "w") as handle:
                json.dump(verdict, handle)
        if self.backend is not None:
            self.backend.close()
