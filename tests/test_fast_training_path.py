"""The trainer's fast path gives the old path's answer: the written dH/dx, padded neighbourhoods, the compiled actor and
the shared next-state pass (issue: training several times faster). Float64 where the issue asks for 1e-5."""

from __future__ import annotations

import pytest
import torch

from controllers.actor import SquashedGaussianActor
from controllers.architecture import PolicyArchitecture
from controllers.neighbourhood import adjacency_from_positions
from controllers.phmarl_policy import PHMARLPolicy
from training.replay_buffer import Transitions
from training.sac import SoftActorCritic
from training.training_config import SACConfig
from tests.conftest import random_actor, random_graph, random_states

VARIANTS = {"paper": {}, "goal_gated": {"potential": "goal_gated"},
            "goal_gated_short_gate": {"potential": "goal_gated", "goal_gate_length": 0.1},
            "own_with_separation": {"interconnection": "own", "separation_gain": 50.0, "separation_distance_m": 0.6},
            "thinned": {"interaction_graph": "thinned"},
            "own_with_pair_energy": {"interconnection": "own", "potential": "goal_gated", "pair_energy": (8, 8)}}


def autograd_hamiltonian_gradient(policy: PHMARLPolicy, physical, context, hoods, create_graph: bool, noise=None):
    """The reference: dH_theta/dx by torch.autograd (with create_graph, a double backward in training), the trainer's
    way before the written reverse pass; for messages as sent (disturbed ones: tests/test_message_noise.py)."""
    assert noise is None, "the autograd reference takes undisturbed messages only"
    with torch.enable_grad():
        physical = physical.detach().requires_grad_(True)
        terms = policy.port_terms(physical, context, hoods, differentiable_blocks=create_graph)
        (dH_dx,) = torch.autograd.grad(terms.hamiltonians.sum(), physical, create_graph=create_graph)
    return terms, dH_dx


@pytest.fixture
def by_autograd(monkeypatch):
    """Within the test, ``with by_autograd():`` runs the policy with the reference gradient."""
    import contextlib

    @contextlib.contextmanager
    def switched():
        with monkeypatch.context() as patch:
            patch.setattr(PHMARLPolicy, "hamiltonian_gradient", autograd_hamiltonian_gradient)
            yield

    return switched


def actor_gradients(actor: SquashedGaussianActor, states: torch.Tensor, adjacency: torch.Tensor) -> list:
    """d(actor loss stand-in)/d(weights): a loss that reads the action, its log-probability and dH/dx."""
    batch = actor.prepare(states, adjacency)
    noise = torch.randn((*states.shape[:-1], 2), generator=torch.Generator().manual_seed(5), dtype=states.dtype)
    out = actor.act(batch, noise, create_graph=True)
    loss = (out.action.sin().sum() + 0.1 * out.log_prob.sum() + out.policy.dH_dx.square().sum())
    return torch.autograd.grad(loss, list(actor.parameters()))


@pytest.mark.parametrize("variant", VARIANTS)
def test_written_hamiltonian_gradient_equals_autograds(float64, by_autograd, variant):
    actor = random_actor(**VARIANTS[variant])
    states, adjacency = random_states(7, batch=5, seed=3), random_graph(7, batch=5, seed=4, isolated=(6,))
    explicit = actor.mean(states, adjacency)
    with by_autograd():
        reference = actor.mean(states, adjacency)
    torch.testing.assert_close(explicit.dH_dx, reference.dH_dx, rtol=0, atol=1e-10)
    torch.testing.assert_close(explicit.mean, reference.mean, rtol=0, atol=1e-10)


@pytest.mark.parametrize("variant", VARIANTS)
def test_actor_weight_gradients_of_the_written_pass_equal_the_double_backward(float64, by_autograd, variant):
    actor = random_actor(**VARIANTS[variant])
    states, adjacency = random_states(6, batch=4, seed=8), random_graph(6, batch=4, seed=9)
    written = actor_gradients(actor, states, adjacency)
    with by_autograd():
        double_backward = actor_gradients(actor, states, adjacency)
    assert any(float(g.abs().max()) > 0 for g in double_backward)
    for new, old in zip(written, double_backward, strict=True):
        torch.testing.assert_close(new, old, rtol=0, atol=1e-5 * max(1.0, float(old.abs().max())))


def test_padded_neighbourhoods_leave_every_output_unchanged(float64):
    actor = random_actor(potential="goal_gated")
    states, adjacency = random_states(6, batch=4, seed=1), random_graph(6, batch=4, seed=2, edge_probability=0.2)
    noise = torch.randn(4, 6, 2, dtype=torch.float64)
    tight, padded = actor.prepare(states, adjacency), actor.prepare(states, adjacency, padded=True)
    assert tight.hoods.index.shape[-1] < padded.hoods.index.shape[-1] == 6
    a, b = actor.act(tight, noise), actor.act(padded, noise)
    torch.testing.assert_close(a.action, b.action, rtol=0, atol=1e-12)
    torch.testing.assert_close(a.log_prob, b.log_prob, rtol=0, atol=1e-12)


def team_batch(count: int, seed: int, spread: float = 1.0) -> Transitions:
    """Transitions of 4 robots in the Robotarium arena (times ``spread``) with the disk graph of r_comm 0.75 m."""
    generator = torch.Generator().manual_seed(seed)

    def states() -> torch.Tensor:
        q = (torch.rand(count, 4, 2, generator=generator) * 2 - 1) * torch.tensor([1.6, 1.0]) * spread
        return torch.cat([q, 0.3 * torch.randn(count, 4, 2, generator=generator),
                          (torch.rand(count, 4, 2, generator=generator) * 2 - 1)], dim=-1)

    now, following = states(), states()
    return Transitions(now, adjacency_from_positions(now[..., :2], 0.75), torch.rand(count, 4, 2, generator=generator) * 2 - 1,
                       torch.randn(count, 4, generator=generator), following,
                       adjacency_from_positions(following[..., :2], 0.75), torch.zeros(count, dtype=torch.bool),
                       torch.zeros(count, dtype=torch.bool))


@pytest.fixture(scope="module")
def compiled_sac() -> SoftActorCritic:
    torch.manual_seed(0)
    return SoftActorCritic(SquashedGaussianActor(PolicyArchitecture()), 4, SACConfig(critic_hidden=(32, 32)), compiled=True)


@pytest.mark.integration
def test_the_compiled_actor_samples_what_the_eager_one_does(compiled_sac):
    batch = team_batch(64, seed=1)
    torch.manual_seed(3)
    compiled = compiled_sac.sample(batch.states, batch.adjacency, create_graph=True)
    compiled_gradients = torch.autograd.grad(compiled.action.sum() + compiled.log_prob.sum(), list(compiled_sac.actor.parameters()))
    torch.manual_seed(3)
    eager = compiled_sac.actor(batch.states, batch.adjacency, create_graph=True)
    eager_gradients = torch.autograd.grad(eager.action.sum() + eager.log_prob.sum(), list(compiled_sac.actor.parameters()))
    torch.testing.assert_close(compiled.action, eager.action, rtol=0, atol=1e-5)
    torch.testing.assert_close(compiled.log_prob, eager.log_prob, rtol=1e-5, atol=1e-4)
    for new, old in zip(compiled_gradients, eager_gradients, strict=True):
        torch.testing.assert_close(new, old, rtol=1e-4, atol=1e-4 * max(1.0, float(old.abs().max())))


@pytest.mark.integration
def test_nothing_recompiles_after_warm_up_while_neighbourhoods_change(compiled_sac):
    from torch._dynamo.utils import counters

    compiled_sac.update(team_batch(64, seed=10))  # warm-up: the update's graph
    with torch.no_grad():
        compiled_sac.sample(team_batch(16, seed=11).states, team_batch(16, seed=11).adjacency)  # and collection's
    graphs = counters["stats"]["unique_graphs"]
    largest_neighbourhoods = set()
    for seed, spread in zip(range(12, 20), (1.0, 30.0, 0.3, 1.0, 30.0, 0.3, 1.0, 30.0)):  # apart, packed, between
        batch, collected = team_batch(64, seed=seed, spread=spread), team_batch(16, seed=seed, spread=spread)
        largest_neighbourhoods |= {int(batch.adjacency.sum(dim=-1).max()), int(collected.adjacency.sum(dim=-1).max())}
        stats = compiled_sac.update(batch)
        with torch.no_grad():
            compiled_sac.sample(collected.states, collected.adjacency)
    assert {1, 4} <= largest_neighbourhoods, largest_neighbourhoods  # K would have changed without the padding
    assert counters["stats"]["unique_graphs"] == graphs
    assert torch.isfinite(torch.tensor(stats.critic_loss))


def test_the_shared_next_state_pass_runs_the_actor_once_per_update():
    torch.manual_seed(0)
    passes = {}
    for shared in (True, False):
        sac = SoftActorCritic(SquashedGaussianActor(PolicyArchitecture()), 4,
                              SACConfig(critic_hidden=(32, 32), shared_next_state_pass=shared))
        calls = []
        act = sac._act
        sac._act = lambda *args, calls=calls, act=act: calls.append(args[0].states.shape) or act(*args)
        stats = sac.update(team_batch(32, seed=2))
        assert all(map(torch.isfinite, torch.tensor([stats.critic_loss, stats.actor_loss])))
        passes[shared] = len(calls)
    assert passes == {True: 1, False: 2}


def test_the_shared_pass_trains_the_actor_on_the_next_states():
    torch.manual_seed(0)
    sac = SoftActorCritic(SquashedGaussianActor(PolicyArchitecture()), 4, SACConfig(critic_hidden=(32, 32)))
    batch = team_batch(32, seed=4)
    seen = []
    act = sac._act
    sac._act = lambda prepared, *rest: seen.append(prepared.states) or act(prepared, *rest)
    sac.update(batch)
    assert len(seen) == 1 and torch.equal(seen[0], batch.next_states)


@pytest.mark.skipif(torch.cuda.is_available(), reason="this machine has a CUDA device")
def test_a_cuda_learner_where_there_is_no_gpu_is_an_error_naming_the_key(tmp_path):
    from configuration import ConfigError, from_mapping
    from training.loop import Trainer
    from training.training_config import TrainConfig
    from tests.test_training_run import TINY

    config = from_mapping(TrainConfig, {**TINY, "run": {**TINY["run"], "device": "cuda"}})
    with pytest.raises(ConfigError, match=r"run\.device: 'cuda'"):
        Trainer(config, tmp_path / "run", out=open("/dev/null", "w"))
    assert not (tmp_path / "run").exists()


def test_a_device_outside_the_choices_is_refused_by_the_config():
    from configuration import ConfigError, from_mapping
    from training.training_config import TrainConfig

    with pytest.raises(ConfigError, match="device"):
        from_mapping(TrainConfig, {"run": {"device": "tpu"}})


@pytest.mark.integration
def test_weights_trained_on_the_compiled_path_run_identically_in_the_numpy_runtime(compiled_sac, tmp_path):
    import numpy as np

    from controllers.checkpoint import save_checkpoint
    from controllers.numpy_runtime import PolicyRuntime
    from controllers.three_rounds import team_rounds

    for seed in range(3):
        compiled_sac.update(team_batch(64, seed=100 + seed))
    save_checkpoint(tmp_path / "trained", compiled_sac.actor)
    runtime = PolicyRuntime.load(tmp_path / "trained" / "weights.npz")
    batch = team_batch(1, seed=7)
    with torch.no_grad():
        batched = compiled_sac.actor(batch.states, batch.adjacency, deterministic=True)
    rounds = team_rounds(runtime, batch.states[0].double().numpy(), batch.adjacency[0].numpy())
    np.testing.assert_allclose(rounds.action, batched.mean_action[0].double().numpy(), rtol=0, atol=1e-5)
    np.testing.assert_allclose(rounds.dH_dx, batched.policy.dH_dx[0].double().numpy(), rtol=0, atol=1e-4)
