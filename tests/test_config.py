"""Config files are validated on load: unknown keys, wrong types and out-of-range values name the key."""

from pathlib import Path

import pytest

from controllers.architecture import PolicyArchitecture
from configuration import ConfigError, from_mapping, to_mapping
from configuration.toml_files import load_toml

ROOT = Path(__file__).resolve().parents[1]


def test_defaults_follow_appendix_a():
    a = PolicyArchitecture()
    assert a.trunk_R.r == (8, 16, 8) and a.trunk_R.d_hidden == (16, 8)
    assert a.trunk_H.r == (16, 8, 8) and 4 + a.u_outputs == 25
    assert (a.log_std_min, a.log_std_max) == (-5.0, 2.0)


def test_unknown_key_is_named_with_the_allowed_keys():
    with pytest.raises(ConfigError, match=r"^trunk_R.width: unknown key \(allowed keys: d_hidden, r\)"):
        from_mapping(PolicyArchitecture, {"trunk_R": {"width": 3}})


def test_out_of_range_value_names_the_key_and_the_range():
    with pytest.raises(ConfigError, match=r"^n_extra: 100 is outside the allowed range \[0, 64\]"):
        from_mapping(PolicyArchitecture, {"n_extra": 100})


def test_wrong_type_names_the_key():
    with pytest.raises(ConfigError, match=r"^mass_kg: expected float, got 'heavy'"):
        from_mapping(PolicyArchitecture, {"mass_kg": "heavy"})


def test_unknown_choice_lists_the_choices():
    with pytest.raises(ConfigError, match=r"^kind: 'cnn' is not one of 'phmarl', 'mlp', 'msa', 'gsa'"):
        from_mapping(PolicyArchitecture, {"kind": "cnn"})


def test_layer_lists_must_agree():
    with pytest.raises(ConfigError, match=r"d_hidden: needs len\(r\) - 1 = 2 entries"):
        from_mapping(PolicyArchitecture, {"trunk_J": {"r": [8, 8, 8], "d_hidden": [8]}})


def test_fixed_size_ablation_needs_its_team_size():
    with pytest.raises(ConfigError, match=r"^n_robots: required for kind 'mlp'"):
        from_mapping(PolicyArchitecture, {"kind": "mlp"})


@pytest.mark.parametrize("field", [{"interconnection": "own"}, {"separation_gain": 10.0}])
def test_port_hamiltonian_choices_are_refused_for_the_ablations(field):
    with pytest.raises(ConfigError, match=r"^interconnection, separation_gain: port-Hamiltonian terms of kinds .phmarl. and .classical."):
        from_mapping(PolicyArchitecture, {"kind": "gsa", **field})


def test_a_thinned_interaction_graph_is_refused_for_a_policy_that_sees_the_whole_team():
    with pytest.raises(ConfigError, match=r"^interaction_graph: 'thinned' needs a kind that runs on the graph"):
        from_mapping(PolicyArchitecture, {"kind": "mlp", "n_robots": 4, "interaction_graph": "thinned"})


def test_toml_file_round_trips(tmp_path):
    architecture = PolicyArchitecture(n_extra=2, trunk_J=PolicyArchitecture().trunk_R)
    text = "\n".join(f"{k} = {v!r}".replace("'", '"') for k, v in to_mapping(architecture).items() if not isinstance(v, dict))
    tables = [f"[{k}]\nr = {v['r']}\nd_hidden = {v['d_hidden']}" for k, v in to_mapping(architecture).items() if isinstance(v, dict)]
    path = tmp_path / "policy.toml"
    path.write_text(text + "\n" + "\n".join(tables) + "\n")
    assert load_toml(PolicyArchitecture, path) == architecture


def test_invalid_toml_names_the_file(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("kind = \n")
    with pytest.raises(ConfigError, match="broken.toml: not valid TOML"):
        load_toml(PolicyArchitecture, path)


def test_every_registered_scenario_can_be_configured_for_training_and_no_other():
    """training_config keeps its own list (so that reading a config does not import VMAS); it must not drift."""
    from training.training_config import SCENARIO_NAMES
    from world.scenarios import SCENARIOS
    assert sorted(SCENARIO_NAMES) == sorted(SCENARIOS)


def test_every_critic_kind_can_be_configured_for_training_and_no_other():
    """training_config keeps its own list (so that reading a config does not import torch); it must not drift."""
    from training.critic import CRITICS
    from training.training_config import CRITIC_KINDS
    assert sorted(CRITIC_KINDS) == sorted(CRITICS)


@pytest.mark.parametrize("recipe", sorted(str(p.relative_to(ROOT / "experiments" / "train")) for p in (ROOT / "experiments" / "train").rglob("*.toml")))
def test_every_shipped_training_recipe_is_a_valid_config(recipe):
    """A recipe the docs point to must load as phmarl train reads it: no unknown key, no value out of range."""
    from training.training_config import SCENARIO_NAMES, TrainConfig
    config = load_toml(TrainConfig, ROOT / "experiments" / "train" / recipe)
    assert config.scenario.name in SCENARIO_NAMES and config.sac.total_steps > 0


def test_the_main_job_runs_the_default_policy_for_as_long_as_a_robotarium_package():
    """``phmarl cosim`` with no file runs experiments/cosim_default.toml: the default checkpoint, 1800 ticks (59.4 s)."""
    from agents.experiment import DEFAULT_CHECKPOINT, DEFAULT_EXPERIMENT
    from agents.launcher import load_experiment

    config, _ = load_experiment(Path(DEFAULT_EXPERIMENT), {})
    assert Path(config.checkpoint).name == Path(DEFAULT_CHECKPOINT).name
    assert (config.robots, config.profile, config.world.ticks, config.world.backend) == (8, "paper", 1800, "pybullet")
