"""Soft actor-critic whose single agent is the whole team (paper Sec. V, Appendix B).

One update, in the order the math happens:

1. critic: y = sum_i r^i + gamma (1 - terminated) (min_k Q'_k(s', a') - alpha log pi(a' | s')), a' ~ pi(s'),
   computed without gradients; loss sum_k mean (Q_k(s, a) - y)^2. A truncated transition (time limit)
   bootstraps like any other: truncation is not terminal.
2. actor: loss mean (alpha log pi(a~ | s) - min_k Q_k(s, a~)), a~ ~ pi(s) reparameterised; for pH-MARL the
   action goes through dH/dx, so the actor's forward keeps that gradient's graph (create_graph).
   With ``shared_next_state_pass`` (the default) the states of this loss are the batch's next states s',
   which are replay states like s, and a~ is the a' of step 1 drawn with its graph: one actor pass serves
   both steps, where the textbook update makes two (one without gradients for the target).
3. temperature: loss -log alpha (log pi(a~ | s) + H_target), H_target = -n 2 x target_entropy_per_action
   sign-adjusted (SAC's -dim(a)); after each Adam step log alpha is projected onto
   [log alpha_min, log alpha_max]. Projection keeps the gradient alive at the bounds, so alpha can
   leave a bound again (the authors' clamp of alpha itself froze it there for good).
4. targets: theta' <- (1 - rho) theta' + rho theta.

The actor runs through ``SquashedGaussianActor.act``; with ``compiled`` that function is compiled by
``torch.compile`` on padded neighbourhoods (K = n slots, so every batch has the same shapes): one graph
for the target's pass without gradients, one for the actor's with them, one for collection's batch; none
sees a new shape, so nothing recompiles after the first update. pH-MARL's dH/dx is the written reverse pass
(controllers/phmarl_policy.py), which is what makes the actor's graph an ordinary one (autograd's double
backward, the path before it, is not one that compiles).

With ``critic_warmup_updates`` > 0 the first updates train the critic only, the actor and the temperature held: for
a policy started from a checkpoint or a stage at another team size, so that a fresh critic does not steer it before it
has learned. (A temperature trained beside a held actor drifts, since no change of the policy answers it: at the start
of a stage at n = 8 it went from 0.2 to 0.95 in 1000 updates, and the actor's first updates then spread it out.)

The time of each part is measured on every update (``UpdateStats``), for the throughput benchmark.
"""

from __future__ import annotations

import copy
import math
import time
from dataclasses import dataclass

import torch

from controllers.actor import SquashedGaussianActor
from controllers.architecture import ACTION_DIM
from training.critic import make_critic
from training.message_impairment import links_lost, message_noise
from training.replay_buffer import Transitions
from training.training_config import ImpairmentConfig, SACConfig


@dataclass
class UpdateStats:
    critic_loss: float
    actor_loss: float
    alpha: float
    entropy: float
    """-log pi(a~ | s) of the team, averaged over the batch."""
    q_mean: float
    critic_s: float
    actor_s: float
    temperature_s: float


class SoftActorCritic:
    def __init__(self, actor: SquashedGaussianActor, n_robots: int, config: SACConfig, compiled: bool = False,
                 impairment: ImpairmentConfig = ImpairmentConfig()):
        self.config = config
        self.actor = actor
        self.impairment = impairment
        self.padded = compiled  # fixed shapes are what a compiled graph needs; eager, K = max |N^i| costs less
        self._act = torch.compile(actor.act, dynamic=False) if compiled else actor.act
        architecture = actor.architecture
        device = next(actor.parameters()).device  # the learner's: critics and temperature go where the actor is
        self.critic = make_critic(config.critic, n_robots, architecture.token_dim, 2, config.critic_hidden,
                                  config.critic_pair_features).to(device)
        self.target_critic = copy.deepcopy(self.critic).requires_grad_(False)
        self.log_alpha = torch.tensor(math.log(config.alpha_initial), device=device, requires_grad=True)
        self.target_entropy = config.target_entropy_per_action * n_robots * 2
        self.actor_optimizer = torch.optim.Adam(actor.parameters(), lr=config.actor_lr_value)
        self.critic_optimizer = torch.optim.Adam(self.critic.parameters(), lr=config.lr)
        self.alpha_optimizer = torch.optim.Adam([self.log_alpha], lr=config.alpha_lr)
        self.log_alpha_bounds = (math.log(config.alpha_min), math.log(config.alpha_max))
        self.updates = 0

    @property
    def alpha(self) -> float:
        return float(self.log_alpha.detach().exp())

    def sample(self, states: torch.Tensor, adjacency: torch.Tensor, create_graph: bool = False):
        """a ~ pi(. | s) of the actor (controllers/actor.ActorOutput), on padded neighbourhoods, compiled when so, with
        the messages of this pass impaired as ``impairment`` says (training/message_impairment.py)."""
        impairment = self.impairment
        if impairment.link_loss_probability > 0.0:
            adjacency = links_lost(adjacency, impairment.link_loss_probability)
        prepared = self.actor.prepare(states, adjacency, padded=self.padded)
        if impairment.disturbance_probability > 0.0:
            prepared.message_noise = message_noise(prepared.hoods, states.shape[-1], impairment, self.actor.policy_units,
                                                   prepared.states.dtype)
        noise = torch.randn((*prepared.states.shape[:-1], ACTION_DIM), dtype=prepared.states.dtype, device=prepared.states.device)
        return self._act(prepared, noise, create_graph)

    def critic_target(self, batch: Transitions, alpha: float, following=None) -> torch.Tensor:
        """y of step 1; ``following``: a' ~ pi(s') already drawn (the shared pass), else drawn here."""
        with torch.no_grad():
            if following is None:
                following = self.sample(batch.next_states, batch.next_adjacency)
            q_next = self.target_critic(batch.next_states, following.action).min(dim=0).values
            soft_value = q_next - alpha * following.log_prob
            continuing = (~batch.terminated).to(soft_value.dtype)
            return batch.rewards.sum(dim=-1) + self.config.gamma * continuing * soft_value

    def update(self, batch: Transitions) -> UpdateStats:
        alpha = self.alpha
        warming_up = self.updates < self.config.critic_warmup_updates
        started = time.perf_counter()
        shared = None
        if self.config.shared_next_state_pass:  # one actor pass on s': the target's a' and the actor's a~ (steps 1, 2)
            with torch.set_grad_enabled(not warming_up):
                shared = self.sample(batch.next_states, batch.next_adjacency, create_graph=not warming_up)
            target = self.critic_target(batch, alpha, shared)  # computed without gradients: nothing flows back
        else:
            target = self.critic_target(batch, alpha)
        q = self.critic(batch.states, batch.actions)
        critic_loss = (q - target).square().mean(dim=-1).sum()
        self.critic_optimizer.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_optimizer.step()
        critic_done = time.perf_counter()

        self.critic.requires_grad_(False)
        with torch.set_grad_enabled(not warming_up):
            if shared is None:
                sampled, states = self.sample(batch.states, batch.adjacency, create_graph=not warming_up), batch.states
            else:
                sampled, states = shared, batch.next_states
            q_sampled = self.critic(states, sampled.action).min(dim=0).values
            actor_loss = (alpha * sampled.log_prob - q_sampled).mean()
        if not warming_up:
            self.actor_optimizer.zero_grad(set_to_none=True)
            actor_loss.backward()
            self.actor_optimizer.step()
        self.critic.requires_grad_(True)
        actor_done = time.perf_counter()

        log_prob = sampled.log_prob.detach()
        if not warming_up:  # with the actor held, the temperature would drift with nothing to answer it
            alpha_loss = -(self.log_alpha * (log_prob + self.target_entropy)).mean()
            self.alpha_optimizer.zero_grad(set_to_none=True)
            alpha_loss.backward()
            self.alpha_optimizer.step()
        with torch.no_grad():
            self.log_alpha.clamp_(*self.log_alpha_bounds)
            for target_p, p in zip(self.target_critic.parameters(), self.critic.parameters()):
                target_p.lerp_(p, self.config.rho)
        finished = time.perf_counter()
        self.updates += 1
        return UpdateStats(critic_loss=float(critic_loss.detach()), actor_loss=float(actor_loss.detach()), alpha=self.alpha,
                           entropy=float(-log_prob.mean()), q_mean=float(q.detach().mean()),
                           critic_s=critic_done - started, actor_s=actor_done - critic_done,
                           temperature_s=finished - actor_done)

    def state_dict(self) -> dict:
        return {"actor": self.actor.state_dict(), "critic": self.critic.state_dict(),
                "target_critic": self.target_critic.state_dict(), "log_alpha": self.log_alpha.detach().clone(),
                "actor_optimizer": self.actor_optimizer.state_dict(), "critic_optimizer": self.critic_optimizer.state_dict(),
                "alpha_optimizer": self.alpha_optimizer.state_dict(), "updates": self.updates}

    def load_state_dict(self, state: dict) -> None:
        self.actor.load_state_dict(state["actor"])
        self.critic.load_state_dict(state["critic"])
        self.target_critic.load_state_dict(state["target_critic"])
        with torch.no_grad():
            self.log_alpha.copy_(state["log_alpha"].to(self.log_alpha.device))
        self.actor_optimizer.load_state_dict(state["actor_optimizer"])
        self.critic_optimizer.load_state_dict(state["critic_optimizer"])
        self.alpha_optimizer.load_state_dict(state["alpha_optimizer"])
        self.updates = state["updates"]
