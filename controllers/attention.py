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

The trunk also has its reverse pass written out (:meth:`AttentionTrunk.input_gradient`): the gradient of
a weighted sum of its outputs with respect to its input tokens, from the forward pass's tape. dH/dx is
such a gradient (Eq. partial_partial), and as a plain function of the weights it trains by one ordinary
backward pass, with no double backward: the graph is then of fixed shape and compiles (training/sac.py).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import torch
from torch import nn
from torch.nn import functional as F

OUTPUT_ACTIVATIONS = ("swish", "softplus", "identity")


def silu_derivative(z: torch.Tensor) -> torch.Tensor:
    """d/dz z sigmoid(z) = sigmoid(z) (1 + z (1 - sigmoid(z)))."""
    sigmoid = torch.sigmoid(z)
    return sigmoid * (1.0 + z * (1.0 - sigmoid))


def output_activation_derivative(name: str, z: torch.Tensor) -> torch.Tensor:
    """psi'(z) of :func:`output_activation`."""
    if name == "swish":
        return silu_derivative(z)
    if name == "softplus":
        return torch.sigmoid(z)
    return torch.ones_like(z)


@dataclass
class LayerTape:
    """What one layer's reverse pass needs from its forward pass."""

    qkv_weight: torch.Tensor  # [A; B; C], (3 r, h)
    qkv: torch.Tensor  # sigmoid(A x), sigmoid(B x), sigmoid(C x) side by side, (..., N, 3 r)
    weights: torch.Tensor  # the attention weights, (..., N, N)
    attended: torch.Tensor  # weights @ beta(V), (..., N, r)
    pre_activation: torch.Tensor  # D chi(attended), (..., N, d)


@dataclass
class TrunkTape:
    layers: list[LayerTape]
    keep: torch.Tensor  # (..., N, 1)
    scale: torch.Tensor  # 1 / sqrt|N|, (..., 1, 1)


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

    @staticmethod
    def _product(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
        """a @ b over the last two dimensions (N x r by r x N, N <= n slots: tiny). Compiled, as a broadcast product
        and sum, which the compiler fuses with its neighbours (1.4x faster updates than batched matmuls, A/B)."""
        if torch.compiler.is_compiling():
            return (a.unsqueeze(-1) * b.unsqueeze(-3)).sum(dim=-2)
        return a @ b

    def forward(self, tokens: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """tokens (..., N, h_1) and mask (..., N) bool -> outputs (..., N, d_W), zero where masked."""
        return self.forward_taped(tokens, mask)[0]

    def forward_taped(self, tokens: torch.Tensor, mask: torch.Tensor) -> tuple[torch.Tensor, TrunkTape]:
        """:meth:`forward`, with the tape that :meth:`input_gradient` reads."""
        keep = mask.to(tokens.dtype).unsqueeze(-1)
        scale = torch.rsqrt(keep.sum(dim=-2, keepdim=True).clamp_min(1.0))  # 1 / sqrt(|N^i|)
        keep_key = keep.transpose(-1, -2)
        x = tokens * keep
        layers = len(self.A)
        tape = []
        for w in range(layers):
            r = self.A[w].shape[0]
            qkv_weight = torch.cat([self.A[w], self.B[w], self.C[w]])
            qkv = torch.sigmoid(F.linear(x, qkv_weight))
            q, k, v = qkv[..., :r], qkv[..., r:2 * r], qkv[..., 2 * r:]
            exponentials = torch.exp(self._product(q, k.transpose(-1, -2)) * scale) * keep_key
            weights = exponentials / exponentials.sum(dim=-1, keepdim=True)
            attended = self._product(weights, v)
            z = F.linear(F.silu(attended), self.D[w])
            x = (F.silu(z) if w < layers - 1 else output_activation(self.out_activation, z)) * keep
            tape.append(LayerTape(qkv_weight, qkv, weights, attended, z))
        return x, TrunkTape(tape, keep, scale)

    def input_gradient(self, tape: TrunkTape, d_outputs: torch.Tensor) -> torch.Tensor:
        """d(sum d_outputs * outputs)/d tokens (..., N, h_1), the reverse pass of :meth:`forward` written out (its
        chain rule layer by layer: psi, D, chi, the masked softmax, beta, [A; B; C]). Differentiable in the weights."""
        grad = d_outputs
        layers = len(tape.layers)
        for w in reversed(range(layers)):
            layer = tape.layers[w]
            activation = "swish" if w < layers - 1 else self.out_activation
            d_z = grad * tape.keep * output_activation_derivative(activation, layer.pre_activation)
            d_attended = F.linear(d_z, self.D[w].t()) * silu_derivative(layer.attended)
            r = self.A[w].shape[0]
            q, k, v = layer.qkv[..., :r], layer.qkv[..., r:2 * r], layer.qkv[..., 2 * r:]
            d_weights = self._product(d_attended, v.transpose(-1, -2))
            d_v = self._product(layer.weights.transpose(-1, -2), d_attended)
            d_logits = layer.weights * (d_weights - (d_weights * layer.weights).sum(dim=-1, keepdim=True)) * tape.scale
            d_qkv = torch.cat([self._product(d_logits, k), self._product(d_logits.transpose(-1, -2), q), d_v], dim=-1)
            grad = F.linear(d_qkv * layer.qkv * (1.0 - layer.qkv), layer.qkv_weight.t()) * tape.keep
        return grad
