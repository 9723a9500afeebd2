"""The double-integrator to unicycle mapping of the agents and the Robotarium packages."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.dynamics import DampedDoubleIntegrator
from controllers.unicycle_mapping import PlanarModel, planar_to_unicycle, projected_points
from world.gternal import wheel_speeds
from world.kinematic import unicycle_arc


def test_integration_is_the_trained_model_step():
    model = PlanarModel(mass_kg=1.0, drag_per_step=0.2475, dt_s=0.099, max_speed_m_s=0.15)
    trained = DampedDoubleIntegrator(1.0, 0.2475, 0.099, 0.15)
    rng = np.random.default_rng(0)
    velocity, force = rng.uniform(-0.2, 0.2, (5, 2)), rng.uniform(-1, 1, (5, 2))
    _, expected = trained.step(np.zeros((5, 2)), velocity, force)
    np.testing.assert_allclose(model.integrate(velocity, force), expected)
    assert np.linalg.norm(model.integrate(velocity, force), axis=1).max() <= 0.15 + 1e-12


def test_the_projected_point_moves_with_the_planar_velocity():
    rng = np.random.default_rng(1)
    poses = np.column_stack([rng.uniform(-1, 1, (6, 2)), rng.uniform(-np.pi, np.pi, 6)])
    velocity = rng.uniform(-0.1, 0.1, (6, 2))
    commands = planar_to_unicycle(velocity * 0.01, poses, projection_m=0.05, max_turn_rad_s=100.0)
    dt = 1e-4  # the map is exact in continuous time
    moved = unicycle_arc(poses, commands, dt)
    np.testing.assert_allclose((projected_points(moved) - projected_points(poses)) / dt, velocity * 0.01, atol=1e-6)


def test_turn_rate_is_capped():
    commands = planar_to_unicycle(np.array([[0.0, 0.01]]), np.array([[0.0, 0.0, 0.0]]), projection_m=0.001, max_turn_rad_s=3.6)
    assert commands[0].tolist() == pytest.approx([0.0, 3.6])


def test_commands_respect_the_wheel_limit_keeping_the_arc():
    velocity = np.array([[0.15, 0.1]])
    commands = planar_to_unicycle(velocity, np.array([[0.0, 0.0, 0.0]]))
    assert 12.5 * (1 - 1e-5) <= np.abs(wheel_speeds(commands)).max() <= 12.5
    assert commands[0, 1] / commands[0, 0] == pytest.approx((0.1 / 0.05) / 0.15)
