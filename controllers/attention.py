"""The masked self-attention trunk of paper Eq. R_layers, batched over environments and robots.

Every robot i attends over the tokens of its neighbourhood N^i (itself included). In the batched
layout (:class:`controllers.neighbourhood.Neighbourhoods`) every robot's sequence has K = max |N^i|
slots, and a boolean mask says which hold a neighbour; a padding slot is *absent*, not small:

- its key's exponential is multiplied by 0 in the softmax, so its attention weight is exactly 0
  (the softmax needs no max-shift: beta = sigmoid bounds every logit to [0, r_w / sqrt|N|]);
- its own output row is multiplied by 0 after every layer;
- the layers have no biases (the paper's matrices A, B, C, D), so nothing reaches a neighbour's
  token except through the masked attention weights.

Hence moving a robot that is in nobody's neighbourhood changes nobody else's output, bit for bit.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import nn
from torch.nn import functional as F

OUTPUT_ACTIVATIONS = ("swish", "softplus", "identity")


def output_activation(name: str, z: torch.Tensor) -> torch.Tensor:
    """psi of the last layer: swish (paper), softplus (positive outputs for R and M), or identity."""
    if name == "swish":
        return F.silu(z)
    if name == "softplus":
        return F.softplus(z)
    if name == "identity":
        return z
    raise ValueError(f"unknown output activation {name!r}; expected one of {OUTPUT_ACTIVATIONS}")


class AttentionTrunk(nn.Module):
    """W self-attention layers: Q, K, V = A X, B X, C X; Y = chi(softmax(beta(Q) beta(K)^T / sqrt|N|) beta(V)); X = psi(D Y).

    beta = sigmoid, chi = swish, psi = swish on hidden layers and ``out_activation`` on the last
    (paper Eq. R_layers and Appendix A). Sizes: A_w, B_w, C_w are r_w x h_w; D_w is d_w x r_w.
    """

    def __init__(self, in_dim: int, r: Sequence[int], d: Sequence[int], out_activation: str = "swish"):
        super().__init__()
        if len(r) != len(d):
            raise ValueError(f"r and d must have one entry per layer, got {len(r)} and {len(d)}")
        if out_activation not in OUTPUT_ACTIVATIONS:
            raise ValueError(f"unknown output activation {out_activation!r}; expected one of {OUTPUT_ACTIVATIONS}")
        self.out_activation = out_activation
        h = [in_dim, *d[:-1]]
        self.A = nn.ParameterList(self._init(r_w, h_w) for r_w, h_w in zip(r, h))
        self.B = nn.ParameterList(self._init(r_w, h_w) for r_w, h_w in zip(r, h))
        self.C = nn.ParameterList(self._init(r_w, h_w) for r_w, h_w in zip(r, h))
        self.D = nn.ParameterList(self._init(d_w, r_w) for d_w, r_w in zip(d, r))

    @staticmethod
    def _init(rows: int, cols: int) -> nn.Parameter:
        bound = 1.0 / math.sqrt(cols)
        return nn.Parameter(torch.empty(rows, cols).uniform_(-bound, bound))

    @property
    def out_dim(self) -> int:
        return self.D[-1].shape[0]

    def forward(self, tokens: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """tokens (..., N, h_1) and mask (..., N) bool -> outputs (..., N, d_W), zero where masked."""
        keep = mask.to(tokens.dtype).unsqueeze(-1)
        scale = torch.rsqrt(keep.sum(dim=-2, keepdim=True).clamp_min(1.0))  # 1 / sqrt(|N^i|)
        keep_key = keep.transpose(-1, -2)
        x = tokens * keep
        layers = len(self.A)
        for w in range(layers):
            r = self.A[w].shape[0]
            qkv = torch.sigmoid(F.linear(x, torch.cat([self.A[w], self.B[w], self.C[w]])))
            q, k, v = qkv[..., :r], qkv[..., r:2 * r], qkv[..., 2 * r:]
            exponentials = torch.exp((q @ k.transpose(-1, -2)) * scale) * keep_key
            weights = exponentials / exponentials.sum(dim=-1, keepdim=True)
            z = F.linear(F.silu(weights @ v), self.D[w])
            x = (F.silu(z) if w < layers - 1 else output_activation(self.out_activation, z)) * keep
        return x
