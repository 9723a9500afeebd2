"""A trained policy deployed on another scenario: the same weights, that scenario's robots, a length scale.

The pH-MARL networks do not depend on the robots' dynamics: the IDA-PBC law (paper Eq.
open_loop_intro_controller) takes the robot model (mass, drag, time step, force range) as given. So a
policy trained on one scenario runs on another by swapping the model in its architecture. What does
not transfer by itself is the geometry the policy learned: the navigation policy keeps robots of
radius 0.15 m apart, which holds Robotarium robots (radius 0.11 m) 0.08-0.2 m off goals that are
0.25 m apart. ``length_scale`` (``controllers.architecture``) makes the policy measure lengths in
robot sizes: with 0.15 / 0.11 it sees the Robotarium robots as big as the ones it was trained on.
The interaction radius scales with it: the navigation policy's 0.45 m becomes 0.45 / length_scale.
A transfer may also change how the weights are used (``controllers.architecture.STAGE_CHANGEABLE_FIELDS``):
another interaction graph (``interaction_graph``, e.g. "thinned" for teams larger than the one it was trained
with), or a stiffer separation energy (``separation_gain``: docs/findings/keeping-apart.md, "Why the policy could not keep apart by its messages").

``phmarl transfer`` writes such a checkpoint; training can evaluate one as it goes (``[transfer]``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch

from controllers.actor import SquashedGaussianActor
from configuration import ConfigError, from_mapping, to_mapping
from controllers.architecture import STAGE_CHANGEABLE_FIELDS, PolicyArchitecture
from controllers.checkpoint import load_checkpoint, save_checkpoint
from controllers.robot_runtime import policy_period_ticks
from world.scenarios import SCENARIOS

ROBOT_MODEL_FIELDS = ("mass_kg", "drag_per_step", "dt_s", "max_speed_m_s", "action_scale")
"""The architecture fields the robot model fixes; a policy's weights run with any values of them."""


def scenario_dynamics(scenario: str) -> dict[str, Any]:
    """The architecture values a scenario fixes: its robot model and its context size."""
    if scenario not in SCENARIOS:
        raise ValueError(f"scenario: {scenario!r} is not one of {', '.join(sorted(SCENARIOS))}")
    definition = SCENARIOS[scenario]
    model = definition.robot_model
    return {"n_extra": definition.n_extra, "mass_kg": model.mass_kg, "drag_per_step": model.drag_per_step,
            "dt_s": model.dt_s, "max_speed_m_s": model.max_speed_m_s, "action_scale": model.u_range_n}


def transferred_architecture(architecture: PolicyArchitecture, scenario: str, length_scale: float,
                             time_scale: float = 1.0, changes: Mapping[str, Any] | None = None) -> PolicyArchitecture:
    """``architecture`` with ``scenario``'s robot model, the scales, and ``changes`` to the fields of
    STAGE_CHANGEABLE_FIELDS (the others stay the policy's)."""
    dynamics = scenario_dynamics(scenario)
    if dynamics["n_extra"] != architecture.n_extra:
        raise ValueError(f"scenario {scenario!r} has {dynamics['n_extra']} context features per robot, the policy "
                         f"{architecture.n_extra}: its weights cannot run there")
    changes = dict(changes or {})
    if unknown := sorted(set(changes) - set(STAGE_CHANGEABLE_FIELDS)):
        raise ValueError(f"{', '.join(unknown)}: a transfer changes only {', '.join(STAGE_CHANGEABLE_FIELDS)}")
    transferred = dataclasses.replace(architecture, **dynamics, length_scale=length_scale, time_scale=time_scale,
                                      **changes)
    return checked_architecture(to_mapping(transferred))


def checked_architecture(values: Mapping[str, Any]) -> PolicyArchitecture:
    """The architecture of ``values`` with the fields' ranges and choices and the cross-field rules, as a configured
    architecture gets them; a ValueError naming the key."""
    try:
        return from_mapping(PolicyArchitecture, values, prefix="architecture.")
    except ConfigError as error:
        raise ValueError(str(error)) from None


def check_deployed_step(architecture: PolicyArchitecture) -> None:
    """A deployed policy step, time_scale x dt, must be a whole number of the world's ticks (a ValueError naming it)."""
    try:
        policy_period_ticks(architecture.dt_s * architecture.time_scale)
    except ValueError as error:
        raise ValueError(f"--time-scale: {architecture.time_scale} x dt {architecture.dt_s} s: {error}") from None


def transferred_actor(actor: SquashedGaussianActor, scenario: str, length_scale: float,
                      time_scale: float = 1.0, changes: Mapping[str, Any] | None = None) -> SquashedGaussianActor:
    """A copy of ``actor``'s weights with ``scenario``'s robot model, the given length and time scales, and
    ``changes`` (see :func:`transferred_architecture`)."""
    copy = SquashedGaussianActor(transferred_architecture(actor.architecture, scenario, length_scale, time_scale,
                                                          changes))
    copy.load_state_dict(actor.state_dict())
    return copy.to(next(actor.parameters(), torch.empty(0)).dtype)


def transfer_record(scenario: str, r_comm_m: float | None, source: dict[str, Any],
                    architecture: PolicyArchitecture) -> dict[str, Any]:
    """The ``config`` of a transferred checkpoint: what it is for, how it was made (the scales and the
    STAGE_CHANGEABLE_FIELDS of the ``architecture`` it runs with), how to deploy it."""
    radius = SCENARIOS[scenario].r_comm_m if r_comm_m is None else r_comm_m
    use = {key: getattr(architecture, key) for key in ("length_scale", "time_scale", *STAGE_CHANGEABLE_FIELDS)}
    return {"scenario": scenario, "deployment": {"r_comm_m": radius}, "derived_from": {**source, **use}}


def write_transferred_checkpoint(source: Path, out: Path, scenario: str, length_scale: float | None = None,
                                 r_comm_m: float | None = None, time_scale: float | None = None,
                                 changes: Mapping[str, Any] | None = None) -> Path:
    """``phmarl transfer``: ``source`` checkpoint -> a checkpoint for ``scenario`` in ``out``.

    ``length_scale``, ``time_scale`` and ``r_comm_m`` left None keep the source's (its architecture's scales, and the
    radius it was deployed with, or for a training checkpoint ``scenario``'s): a transfer that changes one thing
    changes nothing else."""
    checkpoint = load_checkpoint(source)
    length_scale = checkpoint.architecture.length_scale if length_scale is None else length_scale
    time_scale = checkpoint.architecture.time_scale if time_scale is None else time_scale
    if r_comm_m is None:
        r_comm_m = checkpoint.config.get("deployment", {}).get("r_comm_m")
    actor = transferred_actor(checkpoint.actor, scenario, length_scale, time_scale, changes)
    check_deployed_step(actor.architecture)
    origin = {"checkpoint": str(source), "config": checkpoint.config}
    return save_checkpoint(out, actor, config=transfer_record(scenario, r_comm_m, origin, actor.architecture))
