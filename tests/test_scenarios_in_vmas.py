"""Every training scenario opens the way VMAS users open theirs: ``vmas.make_env(scenario=...)``, and VMAS's wrappers.

A scenario of unicycle robots is given its drive first, as a VMAS user gives it (training/unicycle_drive.py)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import torch
import vmas

from training.unicycle_drive import open_scenario as opened
from world.scenarios import SCENARIOS


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_a_scenario_runs_in_vmas_make_env_batched(name):
    env = vmas.make_env(scenario=opened(name), num_envs=3, device="cpu", continuous_actions=True, n_agents=4, seed=0)
    observations = env.reset()
    assert len(observations) == 4 and observations[0].shape[0] == 3
    observations, rewards, dones, _ = env.step([torch.zeros(3, 2) for _ in range(4)])
    assert all(torch.isfinite(o).all() for o in observations) and len(rewards) == 4 and dones.shape == (3,)


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_a_scenario_runs_behind_vmas_gym_wrapper(name):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = vmas.make_env(scenario=opened(name), num_envs=1, device="cpu", continuous_actions=True,
                            wrapper="gym", n_agents=4, seed=0)
        observations = env.reset()
        observations, rewards, done, info = env.step(env.action_space.sample())
    assert len(observations) == len(rewards) == 4 and isinstance(done, bool)
    assert all(np.isfinite(o).all() for o in observations)
    assert all(space.shape == o.shape for space, o in zip(env.observation_space, observations))


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_a_scenario_passes_torchrls_spec_check_where_torchrl_is_installed(name):
    pytest.importorskip("torchrl", reason="torchrl is not a dependency; pip install torchrl to run this check")
    from torchrl.envs.libs.vmas import VmasEnv
    from torchrl.envs.utils import check_env_specs

    env = VmasEnv(scenario=opened(name), num_envs=2, n_agents=4, continuous_actions=True, device="cpu", seed=0)
    check_env_specs(env)
    assert env.rollout(3).batch_size[0] == 2
