"""The replay buffer of team transitions: states, actions, rewards, terminal and truncation flags, and the graph.

Each entry is one environment's transition (s, A, a, r, s', A', terminated, truncated), with A and A'
the interaction graphs of s and s' as the robots had them: the graph is stored, not recomputed
(REFERENCE.md section 1). Tensors are preallocated; adding and sampling are batched indexing.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import torch


@dataclass
class Transitions:
    states: torch.Tensor  # (N, n, d)
    adjacency: torch.Tensor  # (N, n, n) bool
    actions: torch.Tensor  # (N, n, 2)
    rewards: torch.Tensor  # (N, n)
    next_states: torch.Tensor  # (N, n, d)
    next_adjacency: torch.Tensor  # (N, n, n) bool
    terminated: torch.Tensor  # (N,) bool
    truncated: torch.Tensor  # (N,) bool

    def __len__(self) -> int:
        return self.states.shape[0]


class ReplayBuffer:
    def __init__(self, capacity: int, n_robots: int, state_dim: int, action_dim: int = 2,
                 device: torch.device | str = "cpu"):
        """``device``: where the transitions are kept and sampled (the learner's); added ones are moved there."""
        self.capacity, self.size, self.cursor = capacity, 0, 0
        self.device = torch.device(device)
        n = n_robots
        on = {"device": self.device}
        self.storage = Transitions(
            states=torch.zeros(capacity, n, state_dim, **on), adjacency=torch.zeros(capacity, n, n, dtype=torch.bool, **on),
            actions=torch.zeros(capacity, n, action_dim, **on), rewards=torch.zeros(capacity, n, **on),
            next_states=torch.zeros(capacity, n, state_dim, **on),
            next_adjacency=torch.zeros(capacity, n, n, dtype=torch.bool, **on),
            terminated=torch.zeros(capacity, dtype=torch.bool, **on), truncated=torch.zeros(capacity, dtype=torch.bool, **on))

    def add(self, batch: Transitions) -> None:
        count = len(batch)
        where = (self.cursor + torch.arange(count, device=self.device)) % self.capacity
        for column in fields(Transitions):
            stored = getattr(self.storage, column.name)
            stored[where] = getattr(batch, column.name).to(device=self.device, dtype=stored.dtype)
        self.cursor = (self.cursor + count) % self.capacity
        self.size = min(self.size + count, self.capacity)

    def sample(self, batch_size: int, generator: torch.Generator | None = None) -> Transitions:
        if self.size == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        index = torch.randint(self.size, (batch_size,), generator=generator).to(self.device)
        return Transitions(**{c.name: getattr(self.storage, c.name)[index] for c in fields(Transitions)})

    def state_dict(self) -> dict:
        """What resuming needs: the filled part only."""
        filled = {c.name: getattr(self.storage, c.name)[: self.size].clone() for c in fields(Transitions)}
        return {"size": self.size, "cursor": self.cursor, "capacity": self.capacity, "filled": filled}

    def load_state_dict(self, state: dict) -> None:
        if state["capacity"] != self.capacity:
            raise ValueError(f"replay_size: the saved buffer holds {state['capacity']} transitions, the config {self.capacity}")
        self.size, self.cursor = state["size"], state["cursor"]
        for name, tensor in state["filled"].items():
            getattr(self.storage, name)[: self.size] = tensor.to(self.device)
