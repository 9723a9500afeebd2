"""The SAC actor: a mean policy and a standard-deviation network as a squashed Gaussian (paper Eq. squashed_normal).

    a^i = s tanh(mu^i + sigma^i xi),  xi ~ N(0, I),   log sigma^i = lo + (hi - lo) (tanh(o^i) + 1) / 2

with s = ``action_scale``, [lo, hi] = [log_std_min, log_std_max] = [-5, 2] (Appendix B:
sigma in [e^-5, e^2]). After training the mean action s tanh(mu^i) is used. Every architecture
(pH-MARL, its ablations and the classical baselines) is a (mean policy, std network) pair from :data:`ARCHITECTURES`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import nn
from torch.nn import functional as F

from controllers.architecture import ACTION_DIM, GRAPH_KINDS, STATE_BASE_DIM, PolicyArchitecture
from controllers.classical_policy import ClassicalPolicy, ClassicalStd
from controllers.dynamics import POSITION_DIM
from controllers.gsa_policy import GSAPolicy
from controllers.message_noise import MessageNoise
from controllers.mlp_policy import MLPPolicy, MLPStdNetwork
from controllers.msa_policy import MSAPolicy, MSAStdNetwork
from controllers.neighbourhood import Neighbourhoods, checked_adjacency, neighbourhoods, thinned_adjacency
from controllers.phmarl_policy import PHMARLPolicy, PolicyOutput
from controllers.std_network import AttentionStdNetwork

ARCHITECTURES: dict[str, tuple[type[nn.Module], type[nn.Module]]] = {
    "phmarl": (PHMARLPolicy, AttentionStdNetwork),
    "gsa": (GSAPolicy, AttentionStdNetwork),
    "mlp": (MLPPolicy, MLPStdNetwork),
    "msa": (MSAPolicy, MSAStdNetwork),
    "classical": (ClassicalPolicy, ClassicalStd),
}
"""kind -> (mean policy, standard-deviation network); both take (states, adjacency, ...)."""


@dataclass
class ActorInput:
    """A batch as the networks take it (:meth:`SquashedGaussianActor.prepare`): checked, in policy units, with its graphs."""

    states: torch.Tensor
    """(B, n, d) in policy units."""
    adjacency: torch.Tensor
    """(B, n, n) the interaction graph, checked, self loops included (thinned where the architecture says so)."""
    heard: torch.Tensor
    """(B, n, n) the disk graph as given, checked: what the separation energy sums over."""
    hoods: Neighbourhoods | None
    """The slot layout of ``adjacency`` for the kinds that run on the graph; None for the others."""
    message_noise: MessageNoise | None = None
    """What the network added to the messages each robot received, in ``hoods``' slots (pH-MARL only: the kind whose
    robots exchange the three rounds); None: every message as sent."""


@dataclass
class ActorOutput:
    action: torch.Tensor
    """Sampled (or, deterministic, mean) action in [-s, s], (..., n, 2)."""
    log_prob: torch.Tensor
    """log pi(a | s) of the whole team (the SAC agent), summed over robots and axes, (...)."""
    mean_action: torch.Tensor
    """s tanh(mu), the deployed action, (..., n, 2)."""
    log_std: torch.Tensor
    policy: PolicyOutput


def tanh_log_jacobian(pre_tanh: torch.Tensor) -> torch.Tensor:
    """log(1 - tanh(x)^2) computed stably as 2 (log 2 - x - softplus(-2 x))."""
    return 2.0 * (math.log(2.0) - pre_tanh - F.softplus(-2.0 * pre_tanh))


class SquashedGaussianActor(nn.Module):
    def __init__(self, architecture: PolicyArchitecture):
        super().__init__()
        self.architecture = architecture
        mean_class, std_class = ARCHITECTURES[architecture.kind]
        self.mean = mean_class(architecture)
        self.std = std_class(architecture)

    def policy_units(self, states: torch.Tensor) -> torch.Tensor:
        """States as the networks see them: q, p and g times ``architecture.length_scale`` (context as it is)."""
        scale = self.architecture.length_scale
        if scale == 1.0:
            return states
        return torch.cat([states[..., :STATE_BASE_DIM] * scale, states[..., STATE_BASE_DIM:]], dim=-1)

    def log_std(self, raw: torch.Tensor) -> torch.Tensor:
        lo, hi = self.architecture.log_std_min, self.architecture.log_std_max
        return lo + 0.5 * (hi - lo) * (torch.tanh(raw) + 1.0)

    def prepare(self, states: torch.Tensor, adjacency: torch.Tensor, padded: bool = False) -> ActorInput:
        """Check the batch and lay out its graph. ``padded``: K = n slots (controllers/neighbourhood.py), so that every
        batch of a team has the same shapes."""
        states = self.policy_units(states)
        heard = adjacency = checked_adjacency(adjacency, states)
        if self.architecture.interaction_graph == "thinned":
            adjacency = thinned_adjacency(adjacency, states[..., :POSITION_DIM])
        hoods = neighbourhoods(adjacency, padded) if self.architecture.kind in GRAPH_KINDS else None
        return ActorInput(states, adjacency, heard, hoods)

    def act(self, batch: ActorInput, noise: torch.Tensor | None, create_graph: bool = False) -> ActorOutput:
        """The squashed Gaussian on a prepared batch; ``noise`` xi (B, n, 2), None for the mean action."""
        states, adjacency = batch.states, batch.adjacency
        graph = {} if batch.hoods is None else {"hoods": batch.hoods}
        a = self.architecture
        uses_heard = a.separation_gain > 0.0 or (a.pair_energy and a.pair_energy_graph == "heard")
        heard = {"heard": batch.heard} if uses_heard else {}
        disturbed = {} if batch.message_noise is None else {"noise": batch.message_noise}
        policy = self.mean(states, adjacency, create_graph=create_graph, **graph, **heard, **disturbed)
        log_std = self.log_std(self.std(states, adjacency, policy.mean, **graph))
        scale = self.architecture.action_scale
        pre_tanh = policy.mean if noise is None else policy.mean + log_std.exp() * noise
        gaussian = -0.5 * ((pre_tanh - policy.mean) / log_std.exp()).square() - log_std - 0.5 * math.log(2 * math.pi)
        log_prob = (gaussian - tanh_log_jacobian(pre_tanh) - math.log(scale)).sum(dim=(-1, -2))
        mean_action = scale * torch.tanh(policy.mean)
        return ActorOutput(action=scale * torch.tanh(pre_tanh), log_prob=log_prob, mean_action=mean_action,
                           log_std=log_std, policy=policy)

    def forward(self, states: torch.Tensor, adjacency: torch.Tensor, deterministic: bool = False,
                create_graph: bool = False, generator: torch.Generator | None = None) -> ActorOutput:
        batch = self.prepare(states, adjacency)
        noise = None
        if not deterministic:
            shape = (*batch.states.shape[:-1], ACTION_DIM)
            noise = torch.randn(shape, dtype=batch.states.dtype, device=batch.states.device, generator=generator)
        return self.act(batch, noise, create_graph)
