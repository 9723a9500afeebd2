"""The PyBullet backend: GTernal-like differential-drive robots in the Robotarium's walled arena.

Each robot is a URDF made here: a chassis disc of the GTernal's 0.11 m diameter, two wheels of
radius 0.016 m on an axle of 0.11 m, driven by PyBullet's velocity motors, and two frictionless
caster spheres fore and aft. Robots touch each other only with their chassis (the wheels touch only
the ground and the walls). A unicycle command (v, w) becomes wheel speeds (world/gternal.py),
already scaled to the 12.5 rad/s limit. Physics runs in PHYSICS_SUBSTEPS substeps per control
period: 8 x 0.033 / 8 s = 242.4 Hz, the nearest rate to 240 Hz that divides the Robotarium's 0.033 s
step exactly. The arena [-1.6, 1.6] x [-1, 1] has walls 0.1 m high. DIRECT (headless) by default;
``gui=True`` opens the viewer, and ``render_frame`` returns an RGB image for videos.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pybullet
from pybullet_utils.bullet_client import BulletClient

from world.backend import BackendStep
from world.gternal import (ARENA_HALF_EXTENT_M, AXLE_LENGTH_M, CONTROL_PERIOD_S, ROBOT_RADIUS_M, WHEEL_RADIUS_M,
                           wheel_speeds)

PHYSICS_SUBSTEPS = 8
SOLVER_ITERATIONS = 50
"""PyBullet's constraint solver iterations per substep. With its default 10, the wheels' velocity motors did not
converge against the chassis resting tilted on a caster: a robot told to stand still rolled forward at about
2.5 mm/s (7.6 cm in 30 s), so robots crept off goals they had reached. 50 leaves 3 mm in 30 s (100: 1.3 mm) at
1.8 times the physics' cost (benchmarks/pybullet_rest_drift.py)."""
WHEEL_TORQUE_N_M = 0.5
CASTER_RADIUS_M = 0.006
CASTER_CLEARANCE_M = 0.002
"""Casters sit this much above the wheels' contact plane: the wheels carry the weight (with casters
level with the wheels, the casters took most of it and the wheels slipped for ~0.1 s after every
change of command, 9 cm off the ideal unicycle over 10 s; with 2 mm, 1.6 cm)."""
CHASSIS_COM_HEIGHT_M = 0.012
SETTLE_SUBSTEPS = 40
WALL_HEIGHT_M = 0.1
WALL_THICKNESS_M = 0.05

def _sphere_link(name: str, radius_m: float, mass_kg: float, inertia: float) -> str:
    return (f'  <link name="{name}">\n    <inertial><mass value="{mass_kg}"/><inertia ixx="{inertia}" iyy="{inertia}" '
            f'izz="{inertia}" ixy="0" ixz="0" iyz="0"/></inertial>\n'
            f'    <collision><geometry><sphere radius="{radius_m}"/></geometry></collision>\n  </link>\n')


def _joint(name: str, kind: str, child: str, xyz: str, axis: str = "") -> str:
    return (f'  <joint name="{name}" type="{kind}"><parent link="chassis"/><child link="{child}"/>\n'
            f'    <origin xyz="{xyz}"/>{axis}</joint>\n')


CASTER_Z_M = CASTER_RADIUS_M - WHEEL_RADIUS_M + CASTER_CLEARANCE_M
ROBOT_URDF = (
    '<?xml version="1.0"?>\n<robot name="gternal">\n  <link name="chassis">\n'
    f'    <inertial><origin xyz="0 0 {CHASSIS_COM_HEIGHT_M}"/><mass value="0.25"/>'
    '<inertia ixx="2e-4" iyy="2e-4" izz="4e-4" ixy="0" ixz="0" iyz="0"/></inertial>\n'
    f'    <visual><origin xyz="0 0 0.012"/><geometry><cylinder radius="{ROBOT_RADIUS_M}" length="0.03"/></geometry>\n'
    '      <material name="blue"><color rgba="0.15 0.35 0.85 1"/></material></visual>\n'
    f'    <collision><origin xyz="0 0 0.012"/><geometry><cylinder radius="{ROBOT_RADIUS_M}" length="0.03"/></geometry></collision>\n'
    '  </link>\n'
    + _sphere_link("left_wheel", WHEEL_RADIUS_M, 0.02, 3e-6) + _sphere_link("right_wheel", WHEEL_RADIUS_M, 0.02, 3e-6)
    + _sphere_link("front_caster", CASTER_RADIUS_M, 0.005, 1e-7) + _sphere_link("rear_caster", CASTER_RADIUS_M, 0.005, 1e-7)
    + _joint("left_axle", "continuous", "left_wheel", f"0 {AXLE_LENGTH_M / 2} 0", '<axis xyz="0 1 0"/>')
    + _joint("right_axle", "continuous", "right_wheel", f"0 {-AXLE_LENGTH_M / 2} 0", '<axis xyz="0 1 0"/>')
    + _joint("front_mount", "fixed", "front_caster", f"0.04 0 {CASTER_Z_M}")
    + _joint("rear_mount", "fixed", "rear_caster", f"-0.04 0 {CASTER_Z_M}")
    + "</robot>\n"
)
LEFT, RIGHT, FRONT_CASTER, REAR_CASTER = 0, 1, 2, 3
ARENA_GROUP, BODY_GROUP, WHEEL_GROUP = 1, 2, 4
"""Collision groups: the ground and walls touch everything; a robot's chassis and casters touch the arena and other
robots' chassis; its wheels touch only the arena. The wheels sit on the chassis' rim and stick out of the GTernal's
0.11 m disc by most of their 0.016 m radius; a real GTernal's shell covers them. When they could touch, two robots
passing side by side in opposite directions met wheel against wheel with centres up to 0.142 m apart, the wheels'
friction of 1.0 against each other's turning, and stayed locked to the end of the run
(docs/findings/world-fidelity.md, "Robots locked by their wheels")."""


class PyBulletWorld:
    def __init__(self, n_robots: int, control_period_s: float = CONTROL_PERIOD_S, gui: bool = False):
        self.n_robots, self.control_period_s = n_robots, control_period_s
        self.client = BulletClient(connection_mode=pybullet.GUI if gui else pybullet.DIRECT)
        self.client.setGravity(0, 0, -9.81)
        self.client.setPhysicsEngineParameter(fixedTimeStep=control_period_s / PHYSICS_SUBSTEPS,
                                               numSolverIterations=SOLVER_ITERATIONS)
        self._urdf_dir = tempfile.TemporaryDirectory(prefix="phmarl-urdf-")
        urdf = Path(self._urdf_dir.name) / "gternal.urdf"
        urdf.write_text(ROBOT_URDF)
        self.ground = self._ground()
        self.walls = self._walls()
        self.robots = [self.client.loadURDF(str(urdf), [0, 2 * i, WHEEL_RADIUS_M]) for i in range(n_robots)]
        for body in (self.ground, *self.walls):
            self.client.setCollisionFilterGroupMask(body, -1, ARENA_GROUP, ARENA_GROUP | BODY_GROUP | WHEEL_GROUP)
        for robot in self.robots:
            for link in (-1, FRONT_CASTER, REAR_CASTER):
                self.client.setCollisionFilterGroupMask(robot, link, BODY_GROUP, ARENA_GROUP | BODY_GROUP)
            for caster in (FRONT_CASTER, REAR_CASTER):
                self.client.changeDynamics(robot, caster, lateralFriction=0.0, rollingFriction=0.0, spinningFriction=0.0)
            for wheel in (LEFT, RIGHT):
                self.client.setCollisionFilterGroupMask(robot, wheel, WHEEL_GROUP, ARENA_GROUP)
                self.client.changeDynamics(robot, wheel, lateralFriction=1.0, rollingFriction=0.0, spinningFriction=0.0)
        self.robot_index = {body: i for i, body in enumerate(self.robots)}

    def _ground(self) -> int:
        shape = self.client.createCollisionShape(pybullet.GEOM_PLANE)
        ground = self.client.createMultiBody(0, shape)
        self.client.changeDynamics(ground, -1, lateralFriction=1.0)
        return ground

    def _walls(self) -> list[int]:
        hx, hy = ARENA_HALF_EXTENT_M
        t, h = WALL_THICKNESS_M / 2, WALL_HEIGHT_M / 2
        walls = []
        for centre, half in (((hx + t, 0), (t, hy + 2 * t)), ((-hx - t, 0), (t, hy + 2 * t)),
                             ((0, hy + t), (hx + 2 * t, t)), ((0, -hy - t), (hx + 2 * t, t))):
            shape = self.client.createCollisionShape(pybullet.GEOM_BOX, halfExtents=[half[0], half[1], h])
            visual = self.client.createVisualShape(pybullet.GEOM_BOX, halfExtents=[half[0], half[1], h], rgbaColor=[0.5] * 3 + [1])
            walls.append(self.client.createMultiBody(0, shape, visual, [centre[0], centre[1], h]))
        return walls

    def show_goals(self, goals: np.ndarray) -> None:
        """Goal markers: small visual-only discs (no collision) at the (n, 2) goals."""
        for marker in getattr(self, "_goal_markers", []):
            self.client.removeBody(marker)
        visual = self.client.createVisualShape(pybullet.GEOM_CYLINDER, radius=0.02, length=0.002, rgbaColor=[0.1, 0.1, 0.1, 1])
        self._goal_markers = [self.client.createMultiBody(0, -1, visual, [float(x), float(y), 0.001]) for x, y in goals]

    def reset(self, poses: np.ndarray) -> BackendStep:
        """Place the robots at rest on ``poses`` and let them settle on their wheels (SETTLE_SUBSTEPS)."""
        poses = np.asarray(poses, dtype=float).reshape(self.n_robots, 3)
        for robot, (x, y, theta) in zip(self.robots, poses):
            # PyBullet places the base's centre of mass, which is CHASSIS_COM_HEIGHT_M above the axle
            self.client.resetBasePositionAndOrientation(robot, [x, y, WHEEL_RADIUS_M + CHASSIS_COM_HEIGHT_M],
                                                        self.client.getQuaternionFromEuler([0, 0, theta]))
            self.client.resetBaseVelocity(robot, [0, 0, 0], [0, 0, 0])
            for wheel in (LEFT, RIGHT):
                self.client.resetJointState(robot, wheel, 0.0, 0.0)
                self.client.setJointMotorControl2(robot, wheel, pybullet.VELOCITY_CONTROL, targetVelocity=0.0,
                                                  force=WHEEL_TORQUE_N_M)
        for _ in range(SETTLE_SUBSTEPS):
            self.client.stepSimulation()
        return self._observe()

    def step(self, commands: np.ndarray) -> BackendStep:
        wheels = wheel_speeds(np.asarray(commands, dtype=float).reshape(self.n_robots, 2))
        for robot, (left, right) in zip(self.robots, wheels):
            self.client.setJointMotorControlArray(robot, [LEFT, RIGHT], pybullet.VELOCITY_CONTROL,
                                                  targetVelocities=[left, right], forces=[WHEEL_TORQUE_N_M] * 2)
        for _ in range(PHYSICS_SUBSTEPS):
            self.client.stepSimulation()
        return self._observe()

    def _observe(self) -> BackendStep:
        poses = np.zeros((self.n_robots, 3))
        velocities = np.zeros((self.n_robots, 2))
        for i, robot in enumerate(self.robots):
            position, orientation = self.client.getBasePositionAndOrientation(robot)
            theta = self.client.getEulerFromQuaternion(orientation)[2]
            linear, angular = self.client.getBaseVelocity(robot)
            poses[i] = position[0], position[1], theta
            velocities[i] = linear[0] * np.cos(theta) + linear[1] * np.sin(theta), angular[2]
        robot_pairs, wall_robots = set(), set()
        for contact in self.client.getContactPoints():
            a, b = contact[1], contact[2]
            if a in self.robot_index and b in self.robot_index and a != b:
                robot_pairs.add((min(a, b), max(a, b)))
            elif a in self.robot_index and b in self.walls:
                wall_robots.add(a)
            elif b in self.robot_index and a in self.walls:
                wall_robots.add(b)
        return BackendStep(poses, velocities, robot_contacts=len(robot_pairs), wall_contacts=len(wall_robots))

    def render_frame(self, width: int = 640, height: int = 400) -> np.ndarray:
        """An RGB image (height, width, 3) of the arena from above (for videos)."""
        view = self.client.computeViewMatrix([0, 0, 3.2], [0, 0, 0], [0, 1, 0])
        projection = self.client.computeProjectionMatrixFOV(60, width / height, 0.1, 10)
        _, _, rgba, _, _ = self.client.getCameraImage(width, height, view, projection)
        return np.reshape(rgba, (height, width, 4))[..., :3].astype(np.uint8)

    def close(self) -> None:
        if self.client is not None:
            self.client.disconnect()
            self.client = None
            self._urdf_dir.cleanup()
