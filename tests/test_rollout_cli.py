"""``phmarl rollout`` runs the three-round numpy runtime in-process and checks it against torch."""

import json
import subprocess
import sys

import numpy as np

from controllers.rollout import adjacency_within, random_team, rollout


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "agents.cli", *args], capture_output=True, text=True, timeout=120)


def test_rollout_json_reports_agreement_between_torch_and_three_rounds():
    result = run_cli("rollout", "--robots", "3", "--steps", "8", "--json")
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary["robots"] == 3 and summary["steps"] == 8
    assert summary["max_action_gap_torch_vs_three_rounds"] < 1e-5
    assert summary["max_dH_dx_gap_torch_vs_three_rounds"] < 1e-5
    assert "untrained" in summary["policy"], "a random-weight policy must say so"


def test_rollout_rejects_an_empty_team_naming_the_option():
    result = run_cli("rollout", "--robots", "0")
    assert result.returncode == 2
    assert "--robots: must be at least 1, got 0" in result.stderr


def test_rollout_names_a_missing_checkpoint_file(tmp_path):
    result = run_cli("rollout", "--checkpoint", str(tmp_path))
    assert result.returncode == 2
    assert "missing checkpoint.json" in result.stderr


def test_rollout_integrates_the_open_loop_model_with_the_teams_actions(runtime):
    initial = random_team(4, seed=1)
    result = rollout(runtime, initial, steps=5, r_comm_m=0.45)
    dt, drag = runtime.dt_s, runtime.drag_per_step
    velocity = (1 - drag) * result.states[:-1, :, 2:4] + dt * result.actions  # m = 1
    np.testing.assert_allclose(result.states[1:, :, 2:4], velocity, atol=1e-12)
    np.testing.assert_allclose(result.states[1:, :, 0:2], result.states[:-1, :, 0:2] + dt * velocity, atol=1e-12)
    np.testing.assert_array_equal(result.states[:, :, 4:6], np.broadcast_to(initial[:, 4:6], (6, 4, 2)))


def test_random_team_keeps_robots_and_goals_apart():
    team = random_team(12, seed=3)
    for block in (team[:, 0:2], team[:, 4:6]):
        distance = np.linalg.norm(block[:, None] - block[None], axis=-1) + np.eye(12)
        assert distance.min() >= 0.25
    assert adjacency_within(team[:, 0:2], 10.0).all()
