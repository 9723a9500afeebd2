"""Pure-numpy runtime of the pH-MARL policy for one robot: what agents and Robotarium packages run.

Self-contained on purpose: it imports nothing but numpy and the standard library, so that the
Robotarium exporter can copy this file into a package as it is. It reads a policy from a ``.npz``
(weights plus a ``__meta__`` JSON entry written by :mod:`controllers.checkpoint`), and computes the
per-robot steps of the three-round protocol of paper Sec. IV-B, with dH/dx by its own reverse pass:

1. ``neighbourhood_terms``: from the states x^j of N^i (round-1 messages), Z^R_ij, Z^J_ij, H^i and
   dH^i/dx^j for every j in N^i (paper Eqs. R_layers, Restimate, Jestimate, Hestimate; the H trunk's
   first 4 outputs per token are softplus -> diag Z^M, the rest swish -> Z^U).
2. ``port_blocks``: from the round-2 messages {dH^j/dx^i, Z^R_ji, Z^J_ji}, dH/dx^i (Eq. partial_partial)
   and the blocks [R]_ij, [J]_ij.
3. ``mean_action``: from the round-3 messages dH/dx^j, the IDA-PBC law mu^i
   (Eq. open_loop_intro_controller_ind_distributed), and a^i = s tanh(mu^i).

With ``pair_energy``, H^i holds a learned pairwise energy sum_{j != i} phi(|q^j - q^i|) (controllers/pair_energy.py; weighted by
g(e^i) with ``pair_energy_gate = "goal"``),
which enters dH^i/dx through the tokens' relative positions like the rest of H^i; with ``pair_energy_graph = "heard"``
it sums over every robot heard in round 1 instead, and the robot computes the pairs' whole gradient from the round-1
states, as it does the separation energy's. With ``separation_gain`` k_s > 0
the robot adds its own part of the separation energy's gradient,
-2 k_s sum_j max(0, d_s - |q^i - q^j|) (q^i - q^j) / |q^i - q^j| over every robot it heard in round 1, to
dH/dx^i (``separation_gradient``); with ``interconnection = "own"`` only [J]_ii enters mu^i. With
``kinetic_energy = "physical"`` the error states hold positions only, and H^i holds |p^i|^2 / 2m.

A neighbour whose message is missing in a round is left out of that round's sums. With the architecture's
``interaction_graph = "thinned"`` a robot first keeps only the neighbours ``linked_neighbours`` links it to
(the same graph as ``controllers.neighbourhood.thinned_adjacency``). The state and
token layouts are those of ``controllers/architecture.py`` (tests hold the copies below equal):

    x^j = [q^j (2), p^j (2), g^j (2), c^j (n_extra)]     t^{ij} = [q^j - q^i, p^j, g^j - q^j, c^j]
    e^j = [q^j - g^j, p^j]   (coordinates of the quadratic form of H^i)
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

FORMAT_VERSION = 1
POSITION_DIM = 2
PHYSICAL_DIM = 4
STATE_BASE_DIM = 6
ACTION_DIM = 2
TRUNK_NAMES = ("trunk_R", "trunk_J", "trunk_H")
RUNTIME_KINDS = ("phmarl", "classical")
"""pH-MARL, and the classical baselines' hand-set law (controllers/classical_policy.py)."""
META_KEY = "__meta__"
PAIR_ENERGY_PREFIX = "mean.pair_energy.layers"
PAIR_DISTANCE_UNIT_M = 0.1
PAIR_ENERGY_UNIT_J = 100.0
PAIR_COINCIDENT_EPS_M = 1e-3
"""The pair energy's constants (controllers/pair_energy.py; tests hold the copies equal)."""


def linked_neighbours(positions_m: np.ndarray, r_comm_m: float) -> list[int]:
    """Rows of the neighbours (positions (N, 2) of robot i first, then every robot it heard) that the thinned
    interaction graph links to i: j stays unless a witness l within r_comm_m of both is nearer to i than j is,
    or nearer to j than i is (controllers/architecture.py). Every witness of the link is one that i heard, and
    one that j heard, so both ends decide it alike."""
    positions = np.asarray(positions_m, dtype=np.float64)
    distance = np.linalg.norm(positions[:, None, :] - positions[None, :, :], axis=-1)
    kept = []
    for j in range(1, len(positions)):
        d_ij = distance[0, j]
        witnesses = [l for l in range(1, len(positions)) if l != j and distance[j, l] < r_comm_m]
        if not any(distance[0, l] < d_ij or distance[j, l] < d_ij for l in witnesses):
            kept.append(j)
    return kept


def separation_gradient(positions: np.ndarray, gain: float, distance_m: float) -> np.ndarray:
    """dH_sep/dx^i (4,) for positions (N, 2) in policy units, robot i first, then every robot it heard:
    H_sep = gain sum over pairs of max(0, distance_m - |q^i - q^j|)^2 (controllers/architecture.py)."""
    offsets = positions[0] - positions[1:]
    distances = np.linalg.norm(offsets, axis=1)
    shortfall = np.clip(distance_m - distances, 0.0, None)
    gradient = np.zeros(PHYSICAL_DIM)
    gradient[:POSITION_DIM] = ((-2.0 * gain * shortfall / np.maximum(distances, 1e-9))[:, None] * offsets).sum(axis=0)
    return gradient


class RuntimeWeightsError(ValueError):
    """The weights file does not hold a pH-MARL policy this runtime can run."""


def goal_gate(squared_norm, c2: float):
    """g = s / (c^2 + s) of s = |e|^2 and dg/ds = c^2 / (c^2 + s)^2 (``goal_gate_length`` c; the torch policy's
    ``controllers.phmarl_policy.goal_gate``, held equal by the tests)."""
    shifted = c2 + squared_norm
    return squared_norm / shifted, c2 / shifted ** 2


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return 0.5 * (1.0 + np.tanh(0.5 * x))


def _activate(name: str, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """psi(z) and psi'(z) for the trunk's last layer."""
    if name == "swish":
        s = _sigmoid(z)
        return z * s, s * (1.0 + z * (1.0 - s))
    if name == "softplus":
        return np.logaddexp(0.0, z), _sigmoid(z)
    if name == "identity":
        return z, np.ones_like(z)
    raise RuntimeWeightsError(f"unknown trunk activation {name!r}")


class _Trunk:
    """One attention trunk (paper Eq. R_layers) on a single neighbourhood (no padding, no mask)."""

    def __init__(self, name: str, layers: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]], out_activation: str):
        self.name = name
        self.out_activation = out_activation
        self.qkv = [np.ascontiguousarray(np.concatenate([a, b, c], axis=0).T) for a, b, c, _ in layers]
        self.qkv_back = [np.ascontiguousarray(np.concatenate([a, b, c], axis=0)) for a, b, c, _ in layers]
        self.width = [a.shape[0] for a, _, _, _ in layers]
        self.d_t = [np.ascontiguousarray(d.T) for _, _, _, d in layers]
        self.d = [np.ascontiguousarray(d) for _, _, _, d in layers]
        _activate(out_activation, np.zeros(1))

    def forward(self, tokens: np.ndarray) -> tuple[np.ndarray, list]:
        """tokens (N, h_1) -> outputs (N, d_W) and the tape for :meth:`backward`."""
        scale = 1.0 / np.sqrt(tokens.shape[0])
        x = tokens
        tape = []
        last = len(self.qkv) - 1
        for w, (qkv_t, d_t, r) in enumerate(zip(self.qkv, self.d_t, self.width)):
            qkv = _sigmoid(x @ qkv_t)
            q, k, v = qkv[:, :r], qkv[:, r:2 * r], qkv[:, 2 * r:]
            logits = (q @ k.T) * scale
            weights = np.exp(logits - logits.max(axis=1, keepdims=True))
            weights /= weights.sum(axis=1, keepdims=True)
            o = weights @ v
            s_o = _sigmoid(o)
            z = (o * s_o) @ d_t
            if w < last:
                s_z = _sigmoid(z)
                x, dx_dz = z * s_z, s_z * (1.0 + z * (1.0 - s_z))
            else:
                x, dx_dz = _activate(self.out_activation, z)
            tape.append((qkv, weights, o, s_o, dx_dz, scale, r))
        return x, tape

    def backward(self, tape: list, grad_out: np.ndarray) -> np.ndarray:
        """d(sum grad_out * outputs)/d tokens, (N, h_1): the reverse pass of :meth:`forward`."""
        grad = grad_out
        for w in range(len(tape) - 1, -1, -1):
            qkv, weights, o, s_o, dx_dz, scale, r = tape[w]
            q, k, v = qkv[:, :r], qkv[:, r:2 * r], qkv[:, 2 * r:]
            d_y = (grad * dx_dz) @ self.d[w]
            d_o = d_y * (s_o * (1.0 + o * (1.0 - s_o)))
            d_weights = d_o @ v.T
            d_v = weights.T @ d_o
            d_logits = weights * (d_weights - (d_weights * weights).sum(axis=1, keepdims=True)) * scale
            d_q = d_logits @ k
            d_k = d_logits.T @ q
            d_qkv = np.concatenate([d_q, d_k, d_v], axis=1) * qkv * (1.0 - qkv)
            grad = d_qkv @ self.qkv_back[w]
        return grad


class _PairEnergy:
    """phi(d) = E softplus(tanh network(d / L)) of controllers/pair_energy.py, and its gradient."""

    def __init__(self, layers: Sequence[tuple[np.ndarray, np.ndarray]]):
        self.layers = layers

    def __call__(self, relative: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """relative (N, 2) = q^j - q^i (policy units) -> phi (N,) and d phi / d relative (N, 2)."""
        distance = np.sqrt((relative * relative).sum(axis=1, keepdims=True) + PAIR_COINCIDENT_EPS_M**2)
        x = distance / PAIR_DISTANCE_UNIT_M
        dx = np.full_like(x, 1.0 / PAIR_DISTANCE_UNIT_M)
        for weight, bias in self.layers[:-1]:
            x = np.tanh(x @ weight.T + bias)
            dx = (1.0 - x * x) * (dx @ weight.T)
        weight, bias = self.layers[-1]
        out = x @ weight.T + bias
        phi = PAIR_ENERGY_UNIT_J * np.logaddexp(0.0, out)
        d_phi = PAIR_ENERGY_UNIT_J * _sigmoid(out) * (dx @ weight.T) / distance
        return phi[:, 0], d_phi * relative


@dataclass
class NeighbourhoodTerms:
    """Robot i's round-1 results, one row per neighbour (``ids[0]`` is i itself)."""

    ids: tuple[int, ...]
    z_r: np.ndarray  # (N, 4): diagonal of Z^R_ij
    z_j: np.ndarray  # (N, 4, 4): Z^J_ij
    hamiltonian: float  # H^i, the learned terms (the separation energy enters dH/dx^i only)
    dH_dx: np.ndarray  # (N, 4): dH^i/dx^j for (q^j, p^j)
    heard_dH_dx: np.ndarray | None = None  # (4,): i's part of the heard-graph energies' dH/dx^i (separation, pair), from
    # every robot it heard

    def message_to(self, neighbour: int) -> "Round2Message":
        """What robot i sends to neighbour j in round 2: {dH^i/dx^j, Z^R_ij, Z^J_ij}."""
        row = self.ids.index(neighbour)
        return Round2Message(dH_dx=self.dH_dx[row], z_r=self.z_r[row], z_j=self.z_j[row])


@dataclass
class Round2Message:
    """Sent by robot j to robot i: dH^j/dx^i (4,), Z^R_ji (4,), Z^J_ji (4, 4)."""

    dH_dx: np.ndarray
    z_r: np.ndarray
    z_j: np.ndarray


@dataclass
class PortBlocks:
    """Robot i's round-2 results: dH/dx^i and its rows of J_theta and R_theta over the neighbours that answered."""

    ids: tuple[int, ...]
    dH_dx: np.ndarray  # (4,): dH_theta/dx^i, the round-3 message
    j_blocks: np.ndarray  # (N, 4, 4): [J]_ij
    r_blocks: np.ndarray  # (N, 4, 4): [R]_ij


class PolicyRuntime:
    """The mean policy of one robot, from a weights file: pH-MARL, or a classical baseline (``RUNTIME_KINDS``)."""

    def __init__(self, arrays: Mapping[str, np.ndarray], meta: Mapping):
        if meta.get("format_version") != FORMAT_VERSION:
            raise RuntimeWeightsError(f"format_version {meta.get('format_version')!r} is not {FORMAT_VERSION}")
        architecture = meta.get("architecture", {})
        if architecture.get("kind") not in RUNTIME_KINDS:
            raise RuntimeWeightsError(f"the numpy runtime runs kinds {', '.join(map(repr, RUNTIME_KINDS))}, the file holds "
                                      f"{architecture.get('kind')!r}")
        self.kind = architecture["kind"]
        self.n_extra = int(architecture["n_extra"])
        self.mass_kg = float(architecture["mass_kg"])
        self.drag_per_step = float(architecture["drag_per_step"])
        self.dt_s = float(architecture["dt_s"])
        speed = architecture.get("max_speed_m_s")
        self.max_speed_m_s = None if speed is None else float(speed)
        self.damping_n_s_per_m = self.drag_per_step * self.mass_kg / self.dt_s  # see controllers/dynamics.py
        self.action_scale = float(architecture["action_scale"])
        self.length_scale = float(architecture.get("length_scale", 1.0))
        self.time_scale = float(architecture.get("time_scale", 1.0))
        self.observed_point_m = float(architecture.get("observed_point_m", 0.0))
        self.goal_gated = architecture.get("potential", "plain") == "goal_gated"
        self.pair_energy_goal_gated = architecture.get("pair_energy_gate", "none") == "goal"
        self.pair_energy_heard = architecture.get("pair_energy_graph", "linked") == "heard"
        self.goal_gate_c2 = float(architecture.get("goal_gate_length", 1.0)) ** 2
        self.physical_kinetic = architecture.get("kinetic_energy", "learned") == "physical"
        self.thinned_graph = architecture.get("interaction_graph", "disk") == "thinned"
        self.own_interconnection = architecture.get("interconnection", "coupled") == "own"
        self.separation_gain = float(architecture.get("separation_gain", 0.0))
        self.separation_distance_m = float(architecture.get("separation_distance_m", 0.25))
        self.state_dim = STATE_BASE_DIM + self.n_extra
        self.trunks, self.pair_energy = {}, None
        if self.kind == "classical":
            self.goal_stiffness_n_per_m = float(architecture["goal_stiffness_n_per_m"])
            damping = architecture.get("goal_damping_n_s_per_m")
            self.goal_damping_n_s_per_m = 2.0 * np.sqrt(self.goal_stiffness_n_per_m * self.mass_kg) if damping is None \
                else float(damping)
            return
        expected_out = {"trunk_R": PHYSICAL_DIM, "trunk_J": PHYSICAL_DIM**2, "trunk_H": PHYSICAL_DIM + int(architecture["u_outputs"])}
        activations = meta.get("trunk_activations", {})
        for name in TRUNK_NAMES:
            layers = self._layers(arrays, f"mean.{name}", self.state_dim)
            if layers[-1][3].shape[0] != expected_out[name]:
                raise RuntimeWeightsError(f"mean.{name}: last layer has {layers[-1][3].shape[0]} outputs, expected {expected_out[name]}")
            if f"mean.{name}" not in activations:
                raise RuntimeWeightsError(f"{META_KEY}.trunk_activations: missing mean.{name}")
            self.trunks[name] = _Trunk(name, layers, activations[f"mean.{name}"])
        hidden = tuple(architecture.get("pair_energy", ()))
        if hidden:
            self.pair_energy = _PairEnergy(self._pair_layers(arrays, hidden))

    @staticmethod
    def _layers(arrays: Mapping[str, np.ndarray], prefix: str, in_dim: int):
        layers = []
        h = in_dim
        w = 0
        while f"{prefix}.A.{w}" in arrays:
            try:
                a, b, c, d = (np.asarray(arrays[f"{prefix}.{m}.{w}"], dtype=np.float64) for m in "ABCD")
            except KeyError as missing:
                raise RuntimeWeightsError(f"{prefix}: layer {w} lacks {missing}") from None
            r = a.shape[0]
            for m, matrix, shape in (("A", a, (r, h)), ("B", b, (r, h)), ("C", c, (r, h)), ("D", d, (d.shape[0], r))):
                if matrix.ndim != 2 or matrix.shape != shape:
                    raise RuntimeWeightsError(f"{prefix}.{m}.{w}: shape {matrix.shape}, expected {shape}")
            layers.append((a, b, c, d))
            h = d.shape[0]
            w += 1
        if not layers:
            raise RuntimeWeightsError(f"{prefix}: no layers in the weights file")
        return layers

    @staticmethod
    def _pair_layers(arrays: Mapping[str, np.ndarray], hidden: Sequence[int]) -> list[tuple[np.ndarray, np.ndarray]]:
        sizes = (1, *hidden, 1)
        layers = []
        for k, (n_in, n_out) in enumerate(zip(sizes[:-1], sizes[1:])):
            try:
                weight, bias = (np.asarray(arrays[f"{PAIR_ENERGY_PREFIX}.{k}.{m}"], dtype=np.float64) for m in ("weight", "bias"))
            except KeyError as missing:
                raise RuntimeWeightsError(f"{PAIR_ENERGY_PREFIX}.{k}: missing {missing}") from None
            if weight.shape != (n_out, n_in) or bias.shape != (n_out,):
                raise RuntimeWeightsError(f"{PAIR_ENERGY_PREFIX}.{k}: shapes {weight.shape}, {bias.shape}, "
                                          f"expected {(n_out, n_in)}, {(n_out,)}")
            layers.append((weight, bias))
        return layers

    @classmethod
    def load(cls, path: str | Path) -> "PolicyRuntime":
        """Read a policy written by ``controllers.checkpoint`` (the ``weights.npz`` of a checkpoint)."""
        with np.load(Path(path), allow_pickle=False) as data:
            if META_KEY not in data.files:
                raise RuntimeWeightsError(f"{path}: no {META_KEY} entry; not a policy weights file")
            meta = json.loads(str(data[META_KEY]))
            arrays = {key: data[key] for key in data.files if key != META_KEY}
        return cls(arrays, meta)

    def policy_units(self, states: np.ndarray) -> np.ndarray:
        """States (..., d) in metres as the networks see them: q, p and g times ``length_scale``.

        Messages stay in metres; every robot converts what it receives, so dH/dx (round 2 and 3) is
        taken in the policy's units, as in the torch actor.
        """
        if self.length_scale == 1.0:
            return states
        scaled = np.array(states, dtype=np.float64)
        scaled[..., :STATE_BASE_DIM] *= self.length_scale
        return scaled

    def error_states(self, states: np.ndarray) -> np.ndarray:
        """e^j = [q^j - g^j, p^j] (N, 4) of the states (N, d) in policy units, the coordinates of H^i's quadratic form and
        of the goal gates; with ``kinetic_energy = "physical"`` the momenta are 0 there (they enter as i's own kinetic
        energy)."""
        error = np.concatenate([states[:, :POSITION_DIM] - states[:, PHYSICAL_DIM:STATE_BASE_DIM],
                                states[:, POSITION_DIM:PHYSICAL_DIM]], axis=1)
        if self.physical_kinetic:
            error[:, POSITION_DIM:] = 0.0
        return error

    def tokens(self, states: np.ndarray) -> np.ndarray:
        """t^{ij} for the neighbourhood ``states`` (N, d) with robot i first."""
        q = states[:, :POSITION_DIM]
        return np.concatenate([q - q[0], states[:, POSITION_DIM:PHYSICAL_DIM], states[:, PHYSICAL_DIM:STATE_BASE_DIM] - q,
                               states[:, STATE_BASE_DIM:]], axis=1)

    def neighbourhood_terms(self, ids: Sequence[int], states: np.ndarray,
                            heard_states: np.ndarray | None = None) -> NeighbourhoodTerms:
        """Round 1 of robot ``ids[0]``: ``states`` (N, d) are the round-1 messages of ``ids``, itself first.

        ``heard_states`` (M, d), i's own first: the round-1 messages of every robot it heard, which the separation
        energy and a pair energy on the heard graph sum over where the interaction graph is thinner than the disk;
        None: ``states``.
        """
        states = np.asarray(states, dtype=np.float64)
        if states.ndim != 2 or states.shape != (len(ids), self.state_dim):
            raise ValueError(f"states must have shape ({len(ids)}, {self.state_dim}), got {states.shape}")
        states = self.policy_units(states)
        heard = states if heard_states is None else self.policy_units(np.asarray(heard_states, dtype=np.float64))
        separation = None
        if self.separation_gain > 0.0:
            separation = separation_gradient(heard[:, :POSITION_DIM], self.separation_gain, self.separation_distance_m)
        if self.kind == "classical":
            return self._classical_terms(ids, states, separation)
        tokens = self.tokens(states)
        z_r, _ = self.trunks["trunk_R"].forward(tokens)
        z_j, _ = self.trunks["trunk_J"].forward(tokens)
        z_h, tape_h = self.trunks["trunk_H"].forward(tokens)
        z_m, dz_m = _activate("softplus", z_h[:, :PHYSICAL_DIM])  # diag Z^M > 0
        z_u, dz_u = _activate("swish", z_h[:, PHYSICAL_DIM:])  # Z^U, bounded below
        error = self.error_states(states)
        squared_error = error * error
        potentials = z_u.sum(axis=1)  # per neighbour
        gate, d_gate = np.ones(len(ids)), np.zeros(len(ids))  # the weight of j's potential, and its d/d|e^j|^2
        if self.goal_gated:
            squared_norm = squared_error.sum(axis=1)
            gate, d_gate = goal_gate(squared_norm, self.goal_gate_c2)
        hamiltonian = float((z_m * squared_error).sum() + (gate * potentials).sum())
        # Reverse pass: H^i depends on (q, p) through the tokens (H trunk) and the error state.
        d_tokens = self.trunks["trunk_H"].backward(tape_h, np.concatenate([squared_error * dz_m, gate[:, None] * dz_u],
                                                                          axis=1))
        d_own_error = None  # through the pair energy's goal gate g(e^i)
        if self.pair_energy is not None and not self.pair_energy_heard:  # sum_{j != i} phi(|q^j - q^i|), through the
            # tokens' relative positions
            pair, d_pair = self.pair_energy(tokens[1:, :POSITION_DIM])
            pair_sum, own_gate = float(pair.sum()), 1.0
            if self.pair_energy_goal_gated:
                own_norm = float(squared_error[0].sum())
                own_gate, d_own_gate = goal_gate(own_norm, self.goal_gate_c2)
                d_own_error = 2.0 * pair_sum * d_own_gate * error[0]
            hamiltonian += own_gate * pair_sum
            d_tokens[1:, :POSITION_DIM] += own_gate * d_pair
        d_error = 2.0 * (z_m + (potentials * d_gate)[:, None]) * error
        if d_own_error is not None:
            d_error[0] += d_own_error
        dH_dx = np.empty((len(ids), PHYSICAL_DIM))
        dH_dx[:, :POSITION_DIM] = d_tokens[:, :POSITION_DIM] - d_tokens[:, PHYSICAL_DIM:STATE_BASE_DIM] + d_error[:, :POSITION_DIM]
        dH_dx[0, :POSITION_DIM] -= d_tokens[:, :POSITION_DIM].sum(axis=0)  # t^{ij} holds q^j - q^i
        dH_dx[:, POSITION_DIM:] = d_tokens[:, POSITION_DIM:PHYSICAL_DIM] + d_error[:, POSITION_DIM:]
        if self.physical_kinetic:  # |p^i|^2 / 2m
            own_momentum = states[0, POSITION_DIM:PHYSICAL_DIM]
            hamiltonian += float(own_momentum @ own_momentum) / (2.0 * self.mass_kg)
            dH_dx[0, POSITION_DIM:] += own_momentum / self.mass_kg
        heard_gradient = separation
        if self.pair_energy is not None and self.pair_energy_heard:
            pair_energy, pair_gradient = self._heard_pair_terms(heard)
            hamiltonian += pair_energy
            heard_gradient = pair_gradient if heard_gradient is None else heard_gradient + pair_gradient
        return NeighbourhoodTerms(ids=tuple(ids), z_r=z_r, z_j=z_j.reshape(-1, PHYSICAL_DIM, PHYSICAL_DIM),
                                  hamiltonian=hamiltonian, dH_dx=dH_dx, heard_dH_dx=heard_gradient)

    def _heard_pair_terms(self, heard: np.ndarray) -> tuple[float, np.ndarray]:
        """``pair_energy_graph = "heard"``: from the round-1 states (M, d) of every robot i heard (policy units, i's own
        first), H^i's pair share g(e^i) sum_j phi(d_ij) and the whole pairs' d/dx^i, H^i's share and each H^j's
        (weight g(e^i) + g(e^j); 2 ungated), plus dg(e^i)/dx^i sum_j phi(d_ij): what the linked graph's reverse pass
        and round-2 messages give on the disk graph."""
        gradient = np.zeros(PHYSICAL_DIM)
        if len(heard) < 2:
            return 0.0, gradient
        phi, d_phi = self.pair_energy(heard[1:, :POSITION_DIM] - heard[0, :POSITION_DIM])  # d phi / d (q^j - q^i)
        if not self.pair_energy_goal_gated:
            gradient[:POSITION_DIM] = -2.0 * d_phi.sum(axis=0)
            return float(phi.sum()), gradient
        error = self.error_states(heard)
        gates, d_gates = goal_gate((error * error).sum(axis=1), self.goal_gate_c2)
        gradient[:POSITION_DIM] = -((gates[0] + gates[1:])[:, None] * d_phi).sum(axis=0)
        gradient += 2.0 * float(phi.sum()) * d_gates[0] * error[0]
        return float(gates[0] * phi.sum()), gradient

    def _classical_terms(self, ids: Sequence[int], states: np.ndarray, separation: np.ndarray | None) -> NeighbourhoodTerms:
        """Round 1 of the classical baselines (controllers/classical_policy.py): H^i = k_p |q^i - g^i|^2 / 2 + |p^i|^2 / 2m,
        Z^J_ii = [[0, I], [0, 0]] (J_ii = [[0, I], [-I, 0]]), Z^R_ii = diag(0, 0, k_d, k_d), and nothing of the neighbours."""
        count = len(ids)
        error = np.concatenate([states[0, :POSITION_DIM] - states[0, PHYSICAL_DIM:STATE_BASE_DIM],
                                states[0, POSITION_DIM:PHYSICAL_DIM]])
        dH_dx = np.zeros((count, PHYSICAL_DIM))
        dH_dx[0] = np.concatenate([self.goal_stiffness_n_per_m * error[:POSITION_DIM], error[POSITION_DIM:] / self.mass_kg])
        z_r = np.zeros((count, PHYSICAL_DIM))
        z_r[0, POSITION_DIM:] = self.goal_damping_n_s_per_m
        z_j = np.zeros((count, PHYSICAL_DIM, PHYSICAL_DIM))
        z_j[0, :POSITION_DIM, POSITION_DIM:] = np.eye(POSITION_DIM)
        return NeighbourhoodTerms(ids=tuple(ids), z_r=z_r, z_j=z_j, hamiltonian=0.5 * float(dH_dx[0] @ error),
                                  dH_dx=dH_dx, heard_dH_dx=separation)

    def port_blocks(self, terms: NeighbourhoodTerms, received: Mapping[int, Round2Message]) -> PortBlocks:
        """Round 2 of robot i = ``terms.ids[0]``: ``received[j]`` from each neighbour j (i's own is computed here)."""
        own = terms.ids[0]
        rows = [0] + [row for row, j in enumerate(terms.ids) if row > 0 and j in received]
        ids = tuple(terms.ids[row] for row in rows)
        incoming = [terms.message_to(own)] + [received[j] for j in ids[1:]]
        dH_dx = np.sum([m.dH_dx for m in incoming], axis=0)
        if terms.heard_dH_dx is not None:
            dH_dx = dH_dx + terms.heard_dH_dx
        z_r_pair = terms.z_r[rows] + np.array([m.z_r for m in incoming])  # Z^R_ij + Z^R_ji
        z_r_pair[0] = 0.0
        r_diag = np.zeros((len(ids), PHYSICAL_DIM))
        r_diag[1:] = -z_r_pair[1:]
        r_diag[0] = terms.z_r[0] + z_r_pair[1:].sum(axis=0)
        r_blocks = r_diag[:, :, None] * np.eye(PHYSICAL_DIM)
        j_blocks = terms.z_j[rows] - np.array([m.z_j for m in incoming]).transpose(0, 2, 1)
        if self.own_interconnection:
            j_blocks[1:] = 0.0
        return PortBlocks(ids=ids, dH_dx=dH_dx, j_blocks=j_blocks, r_blocks=r_blocks)

    def mean_action(self, own_state: np.ndarray, blocks: PortBlocks, received: Mapping[int, np.ndarray]) -> np.ndarray:
        """Round 3 of robot i: pre-tanh mu^i (2,) from dH/dx^j of the neighbours that answered (``received[j]``)."""
        rows = [0] + [row for row, j in enumerate(blocks.ids) if row > 0 and j in received]
        gradients = np.array([blocks.dH_dx] + [received[blocks.ids[row]] for row in rows[1:]])
        flow = np.einsum("nab,nb->a", blocks.j_blocks[rows] - blocks.r_blocks[rows], gradients)
        momentum = self.policy_units(np.asarray(own_state, dtype=np.float64))[POSITION_DIM:PHYSICAL_DIM]
        return flow[POSITION_DIM:] + self.damping_n_s_per_m * momentum / self.mass_kg

    def squash(self, mean: np.ndarray) -> np.ndarray:
        """The deployed action s tanh(mu) (paper Sec. V-A)."""
        return self.action_scale * np.tanh(mean)
