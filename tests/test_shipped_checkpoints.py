"""The committed pretrained policies: they load in torch and numpy, agree, and carry their evaluation."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from controllers.checkpoint import load_checkpoint
from training.eval_report import checkpoint_scenario
from controllers.numpy_runtime import PolicyRuntime
from controllers.three_rounds import team_rounds
from tests.conftest import random_states

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = {"robotarium_navigation": ("robotarium_navigation", 0.099, 0.375, 0.28125),
           "navigation": ("navigation", 0.1, 1.0, 0.45),
           "robotarium_team_thinned": ("robotarium_navigation_native", 0.1, 1.0, 0.75),
           "robotarium_separation": ("robotarium_navigation_native", 0.1, 1.0, 0.75),
           "robotarium_separation_staged": ("robotarium_navigation_native", 0.1, 1.0, 0.75),
           "robotarium_learned_avoidance": ("robotarium_navigation_native", 0.1, 1.0, 0.75),
           "robotarium_learned_heard_pairs": ("robotarium_navigation_native", 0.1, 1.0, 0.75)}
"""name -> (scenario, dt_s, action_scale, deployment r_comm_m). robotarium_learned_heard_pairs is the default (README):
the first policy with learned keeping apart to keep apart at n = 16 (its pair energy on the heard graph);
robotarium_learned_avoidance the first policy whose keeping apart is learned; robotarium_separation the hybrid default
before them, its own interconnection and a hand-written separation energy on the thinned interaction graph, trained in
one stage from scratch; robotarium_separation_staged the same law trained in three stages; robotarium_team_thinned the
coupled candidate before them."""


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_shipped_checkpoint_loads_with_its_scenario_dynamics_and_evaluation(name):
    folder = ROOT / "checkpoints" / name
    checkpoint = load_checkpoint(folder)
    scenario, dt_s, action_scale, r_comm_m = SHIPPED[name]
    assert checkpoint.architecture.kind == "phmarl"
    assert checkpoint.architecture.dt_s == pytest.approx(dt_s)
    assert checkpoint.architecture.action_scale == pytest.approx(action_scale)
    assert checkpoint_scenario(checkpoint.config, folder) == scenario
    assert checkpoint.config.get("deployment", {}).get("r_comm_m", 0.45) == pytest.approx(r_comm_m)
    report = json.loads((folder / "eval.json").read_text())
    assert [r["robots"] for r in report["results"]] == [4, 8, 12, 16]
    assert all(0.0 <= r["success_rate"] <= 1.0 for r in report["results"])


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_shipped_policy_runs_the_same_in_torch_and_in_the_robots_numpy_runtime(name):
    folder = ROOT / "checkpoints" / name
    actor = load_checkpoint(folder, dtype=torch.float64).actor
    runtime = PolicyRuntime.load(folder / "weights.npz")
    states = random_states(6, seed=2)
    q = states[0, :, :2].numpy()
    r_comm_m = SHIPPED[name][3]
    adjacency = np.linalg.norm(q[:, None] - q[None], axis=-1) < r_comm_m
    batched = actor(states, torch.from_numpy(adjacency)[None], deterministic=True).mean_action[0].detach().numpy()
    rounds = team_rounds(runtime, states[0].numpy(), adjacency, r_comm_m=r_comm_m)
    np.testing.assert_allclose(rounds.action, batched, atol=1e-9)


def interconnection_spread(runtime: PolicyRuntime, layouts: int = 20, seed: int = 0) -> float:
    """Median of |J_ij - J_ii| / |J_ii| over the neighbours of robot 0 in random 4-robot layouts (all in range)."""
    rng = np.random.default_rng(seed)
    spread = []
    for _ in range(layouts):
        states = np.concatenate([rng.uniform(-0.5, 0.5, (4, 2)), rng.normal(0, 0.2, (4, 2)), rng.uniform(-1.4, 1.4, (4, 2))], axis=1)
        terms = [runtime.neighbourhood_terms([i, *(j for j in range(4) if j != i)],
                                             np.concatenate([states[i:i + 1], np.delete(states, i, axis=0)])) for i in range(4)]
        own = terms[0].z_j[0] - terms[0].z_j[0].T
        for row, j in enumerate(terms[0].ids[1:], start=1):
            pair = terms[0].z_j[row] - terms[j].z_j[terms[j].ids.index(0)].T
            spread.append(np.linalg.norm(pair - own) / np.linalg.norm(own))
    return float(np.median(spread))


@pytest.mark.parametrize("name", ["navigation", "robotarium_navigation", "robotarium_team_thinned"])
def test_a_shipped_coupled_policy_gives_its_neighbours_nearly_its_own_interconnection(name):
    """The finding behind architecture.interconnection = "own": J_ij = J_ii to a few per cent, so the force on i
    follows the neighbourhood's summed dH/dq^j, blind to the relative positions in H (docs/findings/keeping-apart.md, "Why the policy could not keep apart by its messages")."""
    assert load_checkpoint(ROOT / "checkpoints" / name).architecture.interconnection == "coupled"
    assert interconnection_spread(PolicyRuntime.load(ROOT / "checkpoints" / name / "weights.npz")) < 0.05


def test_the_hybrid_policy_is_trained_from_scratch_and_deployed_with_a_stiffer_separation_than_it_trained_with():
    """docs/findings/keeping-apart.md, "A robot's own interconnection": one stage from scratch (no training state, no checkpoint to start from), its own
    interconnection, and the separation gain raised from the trained 100 to 1000 J/m^2 at transfer."""
    checkpoint = load_checkpoint(ROOT / "checkpoints" / "robotarium_separation")
    trained = checkpoint.config["derived_from"]["config"]["train"]
    assert trained["sac"]["init_training_state"] == "" and trained["sac"]["init_checkpoint"] == ""
    assert trained["scenario"]["name"] == "robotarium_navigation_team_no_contact"
    assert trained["architecture"]["separation_gain"] == pytest.approx(100.0)
    deployed = checkpoint.architecture
    assert (deployed.interconnection, deployed.interaction_graph) == ("own", "thinned")
    assert deployed.separation_gain == pytest.approx(1000.0)
    assert deployed.time_scale == pytest.approx(2.64)


@pytest.mark.parametrize("name, separation_gain", [("pd", 0.0), ("pd_separation", 100.0)])
def test_the_shipped_classical_baselines_have_the_tuned_gains_and_run_in_numpy_as_in_torch(name, separation_gain):
    folder = ROOT / "checkpoints" / name
    checkpoint = load_checkpoint(folder, dtype=torch.float64)
    a = checkpoint.architecture
    assert (a.kind, a.goal_stiffness_n_per_m, a.separation_gain, a.time_scale) == ("classical", 8.0, separation_gain, 2.64)
    assert checkpoint.config["derived_from"]["hand_set"]["goal_stiffness_n_per_m"] == 8.0
    assert checkpoint.config["deployment"]["r_comm_m"] == 0.75
    states = random_states(6, seed=2, half_width_m=0.4)
    adjacency = torch.cdist(states[0, :, :2], states[0, :, :2]).lt(0.75).unsqueeze(0)
    batched = checkpoint.actor(states, adjacency, deterministic=True).policy.mean[0].numpy()
    rounds = team_rounds(PolicyRuntime.load(folder / "weights.npz"), states[0].numpy(), adjacency[0].numpy(), r_comm_m=0.75)
    np.testing.assert_allclose(rounds.mean, batched, rtol=0, atol=1e-10)


def test_the_learned_avoidance_policy_has_no_hand_set_inter_robot_term():
    """Its inter-robot terms are all learned: no separation energy, a pair energy whose shape training set, R's
    coupling; and it runs with the physical kinetic energy and observes the point its velocity drives."""
    architecture = load_checkpoint(ROOT / "checkpoints" / "robotarium_learned_avoidance").architecture
    assert architecture.separation_gain == 0.0 and architecture.pair_energy and architecture.pair_energy_gate == "goal"
    assert architecture.kinetic_energy == "physical" and architecture.interconnection == "own"
    assert architecture.observed_point_m == pytest.approx(0.05)


def test_the_default_policy_has_no_hand_set_inter_robot_term_and_sums_its_pair_energy_over_every_robot_heard():
    """issue "A pH-MARL policy that learns to keep apart", item 2: the default's keeping apart is learned, in training
    and in deployment (no separation energy anywhere in its record), its pair energy on the heard graph, and its
    baselines observe the point it observes."""
    checkpoint = load_checkpoint(ROOT / "checkpoints" / "robotarium_learned_heard_pairs")
    deployed, trained = checkpoint.architecture, checkpoint.config["derived_from"]["config"]["train"]["architecture"]
    assert deployed.separation_gain == 0.0 and trained.get("separation_gain", 0.0) == 0.0
    assert deployed.pair_energy and deployed.pair_energy_graph == trained["pair_energy_graph"] == "heard"
    for baseline in ("pd", "pd_separation"):
        observed = load_checkpoint(ROOT / "checkpoints" / baseline).architecture.observed_point_m
        assert observed == pytest.approx(deployed.observed_point_m) == pytest.approx(0.02)
