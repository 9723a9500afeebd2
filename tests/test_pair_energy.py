"""The learned pairwise energy of H^i (controllers/pair_energy.py): one answer in torch and numpy, the derivative of
the energy it adds, flat until trained, and reaching the force only through the neighbours a robot hears."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from controllers import numpy_runtime, pair_energy
from controllers.checkpoint import save_checkpoint
from controllers.neighbourhood import adjacency_from_positions
from controllers.numpy_runtime import PolicyRuntime
from controllers.phmarl_policy import PHMARLPolicy
from controllers.three_rounds import team_rounds
from tests.conftest import random_actor, random_states, to_numpy
from tests.test_fast_training_path import autograd_hamiltonian_gradient

LEARNED = {"interconnection": "own", "potential": "goal_gated", "pair_energy": (8, 8)}
GATES = ["none", "goal"]
PAIR_GRAPHS = ["linked", "heard"]


def trained_like(actor, seed: int = 0):
    """The actor with its pair energy's last layer drawn at random, as training leaves it (it starts flat)."""
    generator = torch.Generator().manual_seed(seed)
    last = actor.mean.pair_energy.layers[-1]
    with torch.no_grad():
        last.weight.copy_(2.0 * torch.randn(last.weight.shape, generator=generator, dtype=last.weight.dtype))
        last.bias.fill_(0.5)
    return actor


def test_the_numpy_runtime_keeps_the_pair_energys_constants():
    assert numpy_runtime.PAIR_DISTANCE_UNIT_M == pair_energy.DISTANCE_UNIT_M
    assert numpy_runtime.PAIR_ENERGY_UNIT_J == pair_energy.ENERGY_UNIT_J
    assert numpy_runtime.PAIR_COINCIDENT_EPS_M == pair_energy.COINCIDENT_EPS_M


def test_the_pair_energys_gradient_is_the_derivative_of_its_energy(float64):
    energy = trained_like(random_actor(**LEARNED)).mean.pair_energy
    relative = torch.tensor([[0.05, -0.1], [0.3, 0.2], [0.0, 0.0], [-0.6, 0.1]], dtype=torch.float64, requires_grad=True)
    phi, gradient = energy(relative)
    (reference,) = torch.autograd.grad(phi.sum(), relative)
    torch.testing.assert_close(gradient, reference, rtol=0, atol=1e-10)
    gradient = gradient.detach()
    assert float(gradient[:2].abs().max()) > 0.1 and float(gradient[2].abs().max()) == 0.0  # coincident: no direction


def test_an_untrained_pair_energy_is_flat_and_changes_no_action(float64):
    actor = random_actor(**LEARNED)
    states = random_states(6, seed=2, half_width_m=0.4)
    adjacency = adjacency_from_positions(states[..., :2], 0.75)
    with_pair = actor(states, adjacency, deterministic=True).policy
    actor.mean.pair_energy = None
    without = actor(states, adjacency, deterministic=True).policy
    torch.testing.assert_close(with_pair.dH_dx, without.dH_dx, rtol=0, atol=1e-12)
    assert not torch.allclose(with_pair.hamiltonians, without.hamiltonians)  # it is there, constant


def written_and_autograd(actor, monkeypatch):
    """(states, adjacency, the policy output by the written reverse pass, the same by torch.autograd) of 3 batches of
    7 robots in a 0.8 m square (their dH/dx held equal by the caller)."""
    states = random_states(7, batch=3, seed=5, half_width_m=0.4)
    adjacency = adjacency_from_positions(states[..., :2], 0.75)
    written = actor.mean(states, adjacency)
    monkeypatch.setattr(PHMARLPolicy, "hamiltonian_gradient", autograd_hamiltonian_gradient)
    reference = actor.mean(states, adjacency)
    monkeypatch.undo()
    return states, adjacency, written, reference


@pytest.mark.parametrize("gate_length", [1.0, 0.1])
@pytest.mark.parametrize("gate", GATES)
def test_a_learned_pair_energy_pushes_robots_and_agrees_with_autograd(float64, monkeypatch, gate, gate_length):
    actor = trained_like(random_actor(**LEARNED, pair_energy_gate=gate, goal_gate_length=gate_length))
    states, adjacency, written, reference = written_and_autograd(actor, monkeypatch)
    torch.testing.assert_close(written.dH_dx, reference.dH_dx, rtol=0, atol=1e-10)
    actor.mean.pair_energy = None
    assert float((written.dH_dx - actor.mean(states, adjacency).dH_dx).abs().max()) > 0.1


@pytest.mark.parametrize("pair_graph", PAIR_GRAPHS)
@pytest.mark.parametrize("gate", GATES)
@pytest.mark.parametrize("graph", ["disk", "thinned"])
@pytest.mark.parametrize("n_robots,seed", [(5, 0), (9, 1), (16, 2)])
def test_a_policy_with_a_pair_energy_agrees_across_implementations(tmp_path, graph, n_robots, seed, gate, pair_graph):
    gate_length = 0.1 if seed == 1 else 1.0  # a short goal gate in one case of each graph and gate
    actor = trained_like(random_actor(seed=seed, interaction_graph=graph, pair_energy_gate=gate, goal_gate_length=gate_length,
                                      pair_energy_graph=pair_graph, **LEARNED), seed=seed)
    save_checkpoint(tmp_path / "pair", actor)
    runtime = PolicyRuntime.load(tmp_path / "pair" / "weights.npz")
    states = random_states(n_robots, seed=10 * n_robots + seed + 600, half_width_m=0.6)
    adjacency = adjacency_from_positions(states[..., :2], 0.75)
    batched = actor(states, adjacency, deterministic=True).policy
    rounds = team_rounds(runtime, to_numpy(states[0]), to_numpy(adjacency[0]), r_comm_m=0.75)
    np.testing.assert_allclose(rounds.mean, to_numpy(batched.mean[0]), rtol=0, atol=1e-5)
    np.testing.assert_allclose(rounds.dH_dx, to_numpy(batched.dH_dx[0]), rtol=0, atol=1e-5)


@pytest.mark.parametrize("pair_graph", PAIR_GRAPHS)
def test_a_robot_that_hears_nobody_feels_no_pair_energy(tmp_path, pair_graph):
    """The pair term reaches robot i only through what it hears: with every message lost its action is the isolated
    robot's."""
    actor = trained_like(random_actor(**LEARNED, pair_energy_graph=pair_graph))
    save_checkpoint(tmp_path / "pair", actor)
    runtime = PolicyRuntime.load(tmp_path / "pair" / "weights.npz")
    states = to_numpy(random_states(4, seed=3, half_width_m=0.2)[0])
    complete = np.ones((4, 4), dtype=bool)
    heard = team_rounds(runtime, states, complete)
    deaf = team_rounds(runtime, states, complete, deliver=lambda *message: None)
    alone = [team_rounds(runtime, states[[i]], np.ones((1, 1), dtype=bool)).mean[0] for i in range(4)]
    np.testing.assert_allclose(deaf.mean, np.array(alone), rtol=0, atol=1e-12)
    assert np.abs(heard.mean - deaf.mean).max() > 0.1


@pytest.mark.parametrize("kinetic", ["learned", "physical"])
@pytest.mark.parametrize("gate", GATES)
def test_on_the_disk_graph_the_heard_pair_energy_is_the_linked_one(float64, gate, kinetic):
    """pair_energy_graph "heard" computes each pair's whole gradient from round-1 states; on the disk graph that is the
    linked graph's reverse pass and round-2 shares together: the same dH/dx, H^i and action (the linked one is held to
    autograd above)."""
    states = random_states(7, batch=3, seed=8, half_width_m=0.4)
    adjacency = adjacency_from_positions(states[..., :2], 0.75)
    outputs = []
    for pair_graph in PAIR_GRAPHS:
        actor = trained_like(random_actor(**LEARNED, pair_energy_gate=gate, kinetic_energy=kinetic, goal_gate_length=0.3,
                                          pair_energy_graph=pair_graph))
        outputs.append(actor.mean(states, adjacency))
    linked, heard = outputs
    for name in ("dH_dx", "mean", "hamiltonians"):
        torch.testing.assert_close(getattr(heard, name), getattr(linked, name), rtol=0, atol=1e-10)


def test_a_robot_screened_from_the_one_beside_it_is_still_pushed_off_it_on_the_heard_graph(tmp_path):
    """Three robots in a row 0.15 m and 0.12 m apart: on the thinned graph robot 0 is linked to nobody (robot 2 is
    nearer to robot 1 than robot 0 is). The linked pair energy leaves robot 0 as if alone; the heard one pushes it."""
    states = np.zeros((3, 6))
    states[:, 0] = [0.0, 0.15, 0.27]
    states[:, 4] = states[:, 0] + 1.0  # goals 1 m ahead: the goal gates open
    complete = np.ones((3, 3), dtype=bool)
    pushed = {}
    for pair_graph in PAIR_GRAPHS:
        actor = trained_like(random_actor(**LEARNED, interaction_graph="thinned", pair_energy_gate="goal",
                                          pair_energy_graph=pair_graph))
        save_checkpoint(tmp_path / pair_graph, actor)
        runtime = PolicyRuntime.load(tmp_path / pair_graph / "weights.npz")
        team = team_rounds(runtime, states, complete, r_comm_m=0.75)
        alone = team_rounds(runtime, states[[0]], np.ones((1, 1), dtype=bool), r_comm_m=0.75)
        pushed[pair_graph] = np.abs(team.dH_dx[0] - alone.dH_dx[0]).max()
    assert pushed["linked"] < 1e-12 and pushed["heard"] > 0.1


def test_the_heard_pair_energy_trains_its_weights(float64):
    actor = trained_like(random_actor(**LEARNED, interaction_graph="thinned", pair_energy_graph="heard"))
    states = random_states(6, seed=4, half_width_m=0.3)
    actor.mean(states, adjacency_from_positions(states[..., :2], 0.75)).mean.square().sum().backward()
    assert float(actor.mean.pair_energy.layers[0].weight.grad.abs().max()) > 1e-6


def test_a_pair_energy_graph_without_a_pair_energy_is_refused_naming_the_key():
    from configuration import ConfigError, from_mapping
    from controllers.architecture import PolicyArchitecture

    with pytest.raises(ConfigError, match="pair_energy_graph"):
        from_mapping(PolicyArchitecture, {"pair_energy_graph": "heard"})


def test_a_goal_gated_pair_energy_leaves_a_team_at_rest_on_its_goals_unpushed(float64):
    """With pair_energy_gate "goal", two robots at rest on goals 0.25 m apart feel nothing of the pair energy; the
    same team with one goal moved, and the ungated energy, push them."""
    states = torch.zeros(1, 2, 6, dtype=torch.float64)
    states[0, 1, 0] = states[0, 1, 4] = 0.25  # both at rest on their goals
    adjacency = adjacency_from_positions(states[..., :2], 0.75)

    def push(gate: str, goal_offset_m: float) -> float:
        placed = states.clone()
        placed[0, 1, 5] += goal_offset_m
        actor = trained_like(random_actor(**LEARNED, pair_energy_gate=gate))
        with_pair = actor.mean(placed, adjacency).dH_dx
        actor.mean.pair_energy = None
        return float((with_pair - actor.mean(placed, adjacency).dH_dx).abs().max())

    assert push("goal", 0.0) < 1e-12
    assert push("goal", 0.5) > 1e-3 and push("none", 0.0) > 1e-3


def test_a_gate_without_a_pair_energy_is_refused_naming_the_key():
    from configuration import ConfigError, from_mapping
    from controllers.architecture import PolicyArchitecture

    with pytest.raises(ConfigError, match="pair_energy_gate"):
        from_mapping(PolicyArchitecture, {"pair_energy_gate": "goal"})


@pytest.mark.integration
def test_eval_with_a_flat_pair_energy_is_the_policy_without_one(tmp_path):
    """phmarl eval --flat-pair-energy: the same episodes as the same weights with no pair energy at all, and not those
    of the policy as trained."""
    from training.eval_report import EVAL_SEED, evaluate_checkpoint
    from training.evaluation import evaluate

    actor = trained_like(random_actor(**LEARNED)).to(torch.float32)
    save_checkpoint(tmp_path / "pair", actor, config={"train": {"scenario": {"name": "robotarium_navigation_native"}}})
    def run(**flags):
        return evaluate_checkpoint(tmp_path / "pair", [4], 2, out_dir=tmp_path / "eval", out=open("/dev/null", "w"),
                                   **flags)["results"][0]["rbar_episodes"]
    flat, trained = run(flat_pair_energy=True), run()
    actor.mean.pair_energy = None
    without = evaluate(actor, "robotarium_navigation_native", 4, 2, seed=EVAL_SEED + 4).as_dict()["rbar_episodes"]
    assert flat == pytest.approx(without, rel=1e-5) and flat != pytest.approx(trained, rel=1e-3)



@pytest.mark.parametrize("length", [1.0, 0.1])
def test_the_goal_gate_is_half_open_at_its_length_in_both_implementations(length):
    from controllers.numpy_runtime import goal_gate as numpy_gate
    from controllers.phmarl_policy import goal_gate as torch_gate

    c2 = length ** 2
    for gate, slope in (torch_gate(torch.tensor(c2, dtype=torch.float64), c2), numpy_gate(np.float64(c2), c2)):
        assert float(gate) == pytest.approx(0.5) and float(slope) == pytest.approx(1.0 / (4.0 * c2))
    s, h = 0.3 * c2, 1e-7 * c2
    numeric = (numpy_gate(s + h, c2)[0] - numpy_gate(s - h, c2)[0]) / (2 * h)
    assert numpy_gate(s, c2)[1] == pytest.approx(numeric, rel=1e-6)
