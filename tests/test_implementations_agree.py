"""Batched torch, per-robot three rounds and the numpy runtime give one answer (1e-5, float64)."""

import numpy as np
import pytest
import torch

from controllers.checkpoint import save_checkpoint
from controllers.neighbourhood import adjacency_from_positions, error_state, neighbourhood_tokens, neighbourhoods
from controllers.numpy_runtime import PolicyRuntime
from controllers.phmarl_policy import split_state
from controllers.three_rounds import RobotRounds, team_rounds
from tests.conftest import random_actor, random_graph, random_states, to_numpy

TOLERANCE = 1e-5
CASES = [(n, isolated, seed) for n, isolated in ((4, (3,)), (9, (0, 8)), (16, (5,))) for seed in range(3)]


def per_robot_hamiltonian_jacobian(actor, states, adjacency):
    """[i, j] = dH^i/dx^j from the batched torch policy, by autograd."""
    physical, context = split_state(states[0])

    def hamiltonians(phys):
        return actor.mean.port_terms(phys.unsqueeze(0), context.unsqueeze(0), neighbourhoods(adjacency)).hamiltonians[0]

    return torch.autograd.functional.jacobian(hamiltonians, physical)


@pytest.mark.parametrize("n_robots,isolated,seed", CASES)
def test_three_round_actions_equal_the_batched_policy(actor, runtime, n_robots, isolated, seed):
    states = random_states(n_robots, seed=10 * n_robots + seed)
    adjacency = random_graph(n_robots, seed=10 * n_robots + seed, isolated=isolated)
    batched = actor(states, adjacency, deterministic=True)
    rounds = team_rounds(runtime, to_numpy(states[0]), to_numpy(adjacency[0]))
    np.testing.assert_allclose(rounds.mean, to_numpy(batched.policy.mean[0]), rtol=0, atol=TOLERANCE)
    np.testing.assert_allclose(rounds.action, to_numpy(batched.mean_action[0]), rtol=0, atol=TOLERANCE)


@pytest.mark.parametrize("n_robots,isolated,seed", CASES)
def test_three_round_hamiltonian_gradient_equals_the_batched_policy(actor, runtime, n_robots, isolated, seed):
    states = random_states(n_robots, seed=10 * n_robots + seed + 100)
    adjacency = random_graph(n_robots, seed=10 * n_robots + seed + 100, isolated=isolated)
    batched = actor.mean(states, adjacency)
    rounds = team_rounds(runtime, to_numpy(states[0]), to_numpy(adjacency[0]))
    np.testing.assert_allclose(rounds.dH_dx, to_numpy(batched.dH_dx[0]), rtol=0, atol=TOLERANCE)


@pytest.mark.parametrize("n_robots,isolated,seed", CASES)
def test_numpy_neighbourhood_terms_equal_the_batched_policy(actor, runtime, n_robots, isolated, seed):
    states = random_states(n_robots, seed=10 * n_robots + seed + 200)
    adjacency = random_graph(n_robots, seed=10 * n_robots + seed + 200, isolated=isolated)
    hoods = neighbourhoods(adjacency)
    terms = actor.mean.port_terms(*split_state(states), hoods)
    jacobian = per_robot_hamiltonian_jacobian(actor, states, adjacency)
    for i in range(n_robots):
        neighbours = [i] + [j for j in range(n_robots) if j != i and adjacency[0, i, j]]
        slots = slice(0, len(neighbours))
        assert hoods.index[0, i, slots].tolist() == neighbours
        local = runtime.neighbourhood_terms(neighbours, to_numpy(states[0, neighbours]))
        np.testing.assert_allclose(local.z_r, to_numpy(terms.z_r[0, i, slots]), rtol=0, atol=TOLERANCE)
        np.testing.assert_allclose(local.z_j, to_numpy(terms.z_j[0, i, slots]), rtol=0, atol=TOLERANCE)
        assert abs(local.hamiltonian - terms.hamiltonians[0, i].item()) < TOLERANCE
        np.testing.assert_allclose(local.dH_dx, to_numpy(jacobian[i, neighbours]), rtol=0, atol=TOLERANCE,
                                   err_msg=f"dH^{i}/dx^j of the numpy reverse pass")


def test_numpy_runtime_tokens_and_error_state_follow_the_shared_layout(actor, runtime):
    states = random_states(5, seed=11)
    physical, context = split_state(states)
    complete = torch.ones(1, 5, 5, dtype=torch.bool)
    torch_tokens = neighbourhood_tokens(physical, context, neighbourhoods(complete))
    for i in range(5):
        order = [i] + [j for j in range(5) if j != i]
        np.testing.assert_array_equal(runtime.tokens(to_numpy(states[0, order])), to_numpy(torch_tokens[0, i]))
    np.testing.assert_array_equal(to_numpy(error_state(physical, context)[0, :, :2]), to_numpy(states[0, :, :2] - states[0, :, 4:6]))


def test_a_lost_round2_message_removes_that_neighbour_from_the_sums(runtime):
    states = to_numpy(random_states(3, seed=2)[0])
    robots = [RobotRounds(runtime, i) for i in range(3)]
    round1 = [robot.round1_message(state) for robot, state in zip(robots, states)]
    round2 = [robot.round2_messages({j: round1[j] for j in range(3) if j != i}) for i, robot in enumerate(robots)]
    full = robots[0].round3_message({1: round2[1][0], 2: round2[2][0]})
    partial = robots[0].round3_message({1: round2[1][0]})
    own = runtime.neighbourhood_terms([0, 1, 2], states).dH_dx[0]
    np.testing.assert_allclose(full - partial, round2[2][0].dH_dx, atol=1e-12)
    np.testing.assert_allclose(partial - own, round2[1][0].dH_dx, atol=1e-12)


def test_context_features_reach_all_three_implementations_alike(float64, tmp_path):
    actor = random_actor(n_extra=3, seed=4)
    save_checkpoint(tmp_path, actor)
    runtime = PolicyRuntime.load(tmp_path / "weights.npz")
    states = random_states(6, seed=8, n_extra=3)
    adjacency = random_graph(6, seed=8, edge_probability=0.5)
    batched = actor.mean(states, adjacency)
    rounds = team_rounds(runtime, to_numpy(states[0]), to_numpy(adjacency[0]))
    np.testing.assert_allclose(rounds.mean, to_numpy(batched.mean[0]), rtol=0, atol=TOLERANCE)
    np.testing.assert_allclose(rounds.dH_dx, to_numpy(batched.dH_dx[0]), rtol=0, atol=TOLERANCE)
    changed = states.clone()
    changed[0, :, 6:] += 1.0
    assert not torch.allclose(actor.mean(changed, adjacency).mean, batched.mean), "context must matter"


@pytest.mark.parametrize("round_index,bad", [(1, np.full(6, np.nan)), (1, np.zeros(3)), (2, "garbage"), (3, np.zeros(5))])
def test_a_malformed_message_is_dropped_and_recorded_like_a_lost_one(runtime, round_index, bad):
    states = to_numpy(random_states(3, seed=6)[0])
    complete = np.ones((3, 3), dtype=bool)

    def corrupt(round_seen, sender, receiver, payload):
        return bad if (round_seen, sender, receiver) == (round_index, 2, 0) else payload

    def lose(round_seen, sender, receiver, payload):
        return None if (round_seen, sender, receiver) == (round_index, 2, 0) else payload

    corrupted = team_rounds(runtime, states, complete, deliver=corrupt)
    lost = team_rounds(runtime, states, complete, deliver=lose)
    np.testing.assert_array_equal(corrupted.mean, lost.mean)
    assert [(r.round, r.sender) for r in corrupted.rejected[0]] == [(round_index, 2)]
    assert set(corrupted.rejected) == {0} and not lost.rejected


@pytest.mark.parametrize("variant", [{"length_scale": 1.364}, {"potential": "goal_gated"},
                                     {"potential": "goal_gated", "goal_gate_length": 0.1}],
                         ids=["length_scaled", "goal_gated", "goal_gated_short_gate"])
@pytest.mark.parametrize("n_robots,isolated,seed", CASES[::3])
def test_an_architecture_variant_agrees_across_implementations(tmp_path, variant, n_robots, isolated, seed):
    actor = random_actor(seed=seed, **variant)
    save_checkpoint(tmp_path / "variant", actor)
    runtime = PolicyRuntime.load(tmp_path / "variant" / "weights.npz")
    states = random_states(n_robots, seed=10 * n_robots + seed + 300, n_extra=0)
    adjacency = random_graph(n_robots, seed=10 * n_robots + seed + 300, isolated=isolated)
    batched = actor(states, adjacency, deterministic=True)
    rounds = team_rounds(runtime, to_numpy(states[0]), to_numpy(adjacency[0]))
    np.testing.assert_allclose(rounds.mean, to_numpy(batched.policy.mean[0]), rtol=0, atol=TOLERANCE)
    np.testing.assert_allclose(rounds.dH_dx, to_numpy(batched.policy.dH_dx[0]), rtol=0, atol=TOLERANCE)


def test_a_length_scaled_policy_is_the_unscaled_one_on_magnified_states():
    unscaled, scaled = random_actor(seed=4), random_actor(seed=4, length_scale=1.5)
    states = random_states(6, seed=5)
    adjacency = random_graph(6, seed=5, isolated=(2,))
    magnified = torch.cat([states[..., :6] * 1.5, states[..., 6:]], dim=-1)
    expected = unscaled(magnified, adjacency, deterministic=True).policy.mean
    assert torch.allclose(scaled(states, adjacency, deterministic=True).policy.mean, expected, atol=1e-12)
    assert not torch.allclose(unscaled(states, adjacency, deterministic=True).policy.mean, expected, atol=1e-3)


def test_a_goal_gated_team_at_rest_on_its_goals_is_an_equilibrium_and_a_plain_one_is_not():
    states = random_states(6, seed=9)
    states[..., 2:4] = 0.0  # at rest
    states[..., 0:2] = states[..., 4:6]  # on the goals
    adjacency = random_graph(6, seed=9, edge_probability=0.7)
    for potential, gate_length, at_rest in (("goal_gated", 1.0, True), ("goal_gated", 0.1, True), ("plain", 1.0, False)):
        actor = random_actor(potential=potential, goal_gate_length=gate_length, seed=2)
        output = actor.mean(states, adjacency)
        assert (output.dH_dx.abs().max().item() < 1e-12) == at_rest, potential
        assert (actor(states, adjacency, deterministic=True).policy.mean.abs().max().item() < 1e-12) == at_rest


def assert_agreement_on_a_disk_team(tmp_path, actor, n_robots: int, states_seed: int, r_comm_m: float = 0.75):
    """The batched actor and a team's three rounds (through a saved checkpoint) on random states in a 1.2 m square and
    their disk graph of ``r_comm_m``: equal mean actions and dH/dx. Returns (states, adjacency, batched output)."""
    save_checkpoint(tmp_path / "agreement", actor)
    runtime = PolicyRuntime.load(tmp_path / "agreement" / "weights.npz")
    states = random_states(n_robots, seed=states_seed, half_width_m=0.6)
    adjacency = adjacency_from_positions(states[..., :2], r_comm_m)
    batched = actor(states, adjacency, deterministic=True)
    rounds = team_rounds(runtime, to_numpy(states[0]), to_numpy(adjacency[0]), r_comm_m=r_comm_m)
    np.testing.assert_allclose(rounds.mean, to_numpy(batched.policy.mean[0]), rtol=0, atol=TOLERANCE)
    np.testing.assert_allclose(rounds.dH_dx, to_numpy(batched.policy.dH_dx[0]), rtol=0, atol=TOLERANCE)
    return states, adjacency, batched


@pytest.mark.parametrize("n_robots,seed", [(5, 0), (9, 1), (16, 2)])
def test_a_policy_on_the_thinned_graph_agrees_across_implementations(tmp_path, n_robots, seed):
    """The batched actor thins the disk graph it is given; each robot thins what it heard, with the radius."""
    states, adjacency, batched = assert_agreement_on_a_disk_team(tmp_path, random_actor(seed=seed, interaction_graph="thinned"),
                                                                 n_robots, states_seed=10 * n_robots + seed + 400)
    on_disk = random_actor(seed=seed)(states, adjacency, deterministic=True).policy.mean
    assert not torch.allclose(on_disk, batched.policy.mean, atol=1e-3), "thinning left every link of this team"


def test_a_robot_on_the_thinned_graph_needs_the_radius(tmp_path):
    save_checkpoint(tmp_path / "thinned", random_actor(interaction_graph="thinned"))
    runtime = PolicyRuntime.load(tmp_path / "thinned" / "weights.npz")
    with pytest.raises(ValueError, match="r_comm_m"):
        RobotRounds(runtime, 0)


SEPARATED = {"interconnection": "own", "separation_gain": 30.0, "separation_distance_m": 0.4}


@pytest.mark.parametrize("graph", ["disk", "thinned"])
@pytest.mark.parametrize("n_robots,seed", [(5, 0), (9, 1), (16, 2)])
def test_a_policy_with_its_own_interconnection_and_a_separation_energy_agrees_across_implementations(tmp_path, graph,
                                                                                                   n_robots, seed):
    """The separation sums over every robot heard (the disk graph) also where the learned terms are thinned."""
    states, adjacency, batched = assert_agreement_on_a_disk_team(
        tmp_path, random_actor(seed=seed, interaction_graph=graph, **SEPARATED), n_robots, states_seed=10 * n_robots + seed + 500)
    for changed in ({"separation_gain": 0.0}, {"interconnection": "coupled"}):
        other = random_actor(seed=seed, interaction_graph=graph, **{**SEPARATED, **changed})
        assert not torch.allclose(other(states, adjacency, deterministic=True).policy.mean, batched.policy.mean,
                                  atol=1e-3), f"{changed} changed nothing for this team"


def test_the_separation_gradient_is_the_derivative_of_the_separation_energy():
    from controllers.numpy_runtime import separation_gradient
    rng = np.random.default_rng(3)
    positions = rng.uniform(-0.3, 0.3, size=(6, 2))
    gain, distance_m = 7.0, 0.35

    def energy(own):
        d = np.linalg.norm(own - positions[1:], axis=1)
        return gain * (np.clip(distance_m - d, 0.0, None) ** 2).sum()

    step = 1e-6
    numeric = [(energy(positions[0] + step * e) - energy(positions[0] - step * e)) / (2 * step) for e in np.eye(2)]
    gradient = separation_gradient(positions, gain, distance_m)
    np.testing.assert_allclose(gradient[:2], numeric, rtol=1e-6, atol=1e-8)
    assert np.all(gradient[2:] == 0.0) and np.abs(gradient[:2]).max() > 0.1


def test_a_robot_with_its_own_interconnection_ignores_its_neighbours_round3_gradients(tmp_path):
    """J_ij = 0 for j != i: the round-3 messages reach mu^i only through R, which acts on dH/dp; a change in a
    neighbour's dH/dq moves nothing."""
    states = to_numpy(random_states(4, seed=8)[0])
    complete = np.ones((4, 4), dtype=bool) & ~np.eye(4, dtype=bool)

    def shifted(round_seen, sender, receiver, payload):
        return payload + np.array([5.0, -3.0, 0.0, 0.0]) if (round_seen, sender, receiver) == (3, 2, 0) else payload

    for interconnection, ignored in (("own", True), ("coupled", False)):
        save_checkpoint(tmp_path / interconnection, random_actor(seed=1, **{**SEPARATED, "interconnection": interconnection}))
        runtime = PolicyRuntime.load(tmp_path / interconnection / "weights.npz")
        plain, moved = team_rounds(runtime, states, complete), team_rounds(runtime, states, complete, deliver=shifted)
        assert np.allclose(moved.mean[0], plain.mean[0], rtol=0, atol=1e-12) == ignored, interconnection
