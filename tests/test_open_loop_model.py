"""The open-loop model is VMAS's damped double integrator, as a port-Hamiltonian system."""

import numpy as np
import pytest
import torch

from controllers.dynamics import DampedDoubleIntegrator


def test_port_hamiltonian_form_reproduces_the_continuous_dynamics():
    model = DampedDoubleIntegrator()
    p, u = np.array([0.5, 1.5]), np.array([-0.4, 0.9])  # the flow does not depend on q
    x_dot = (model.interconnection() - model.dissipation()) @ model.hamiltonian_gradient(p) + model.input_gain() @ u
    np.testing.assert_allclose(x_dot[:2], p / model.mass_kg)
    np.testing.assert_allclose(x_dot[2:], -model.damping_n_s_per_m * p / model.mass_kg + u)
    assert model.damping_n_s_per_m == pytest.approx(2.5)


def test_structure_matrices_are_skew_and_psd():
    model = DampedDoubleIntegrator()
    np.testing.assert_array_equal(model.interconnection(), -model.interconnection().T)
    assert np.linalg.eigvalsh(model.dissipation()).min() >= 0


def test_open_loop_force_is_the_momentum_row_of_the_free_flow():
    model = DampedDoubleIntegrator(mass_kg=2.0)
    p = np.array([0.4, -1.0])
    free_flow = (model.interconnection() - model.dissipation()) @ model.hamiltonian_gradient(p)
    np.testing.assert_allclose(model.open_loop_force(p), free_flow[2:])


def test_discrete_step_matches_a_real_vmas_agent():
    vmas = pytest.importorskip("vmas")
    env = vmas.make_env("simple_spread", num_envs=1, n_agents=1, continuous_actions=True, device="cpu", seed=0)
    env.reset()
    agent = env.agents[0]
    q, v = agent.state.pos[0].numpy().astype(float), agent.state.vel[0].numpy().astype(float)
    model = DampedDoubleIntegrator()
    for step in range(30):
        u = np.array([0.6 * np.cos(step / 5), -0.3 + 0.05 * step]).clip(-1, 1)
        env.step([torch.tensor(u[None], dtype=torch.float32)])
        q, v = model.step(q, v, u)
    np.testing.assert_allclose(agent.state.pos[0].numpy(), q, atol=1e-5)
    np.testing.assert_allclose(agent.state.vel[0].numpy(), v, atol=1e-5)
