"""The policy architecture: what a checkpoint must match, with the paper's Appendix A as defaults.

State layout of one robot, shared by every implementation (torch, three rounds, numpy):

    x^j = [q^j (2, m), p^j (2, kg m/s), g^j (2, m), c^j (n_extra)]

(q, p) is the physical state the port-Hamiltonian terms act on (paper Eq. open_loop_intro_individual);
g^j (the robot's goal, e.g. its landmark) and c^j are task context: constants for dH/dx, which is
taken with respect to (q, p) through every place they enter (paper Eq. partial_partial).

Token of neighbour j in robot i's sequence (paper Eq. R_layers; our choice, the paper leaves it open):

    t^{ij} = [q^j - q^i, p^j, g^j - q^j, c^j]         (6 + n_extra features)

which is invariant to translating the whole team and its goals. The quadratic form of H^i
(paper Eq. Hestimate) is over the error state e^j = [q^j - g^j, p^j] (4 per neighbour), so that
H^i has its minimum with every neighbour at rest on its goal.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from configuration import ConfigError, bounds, choices
from controllers.dynamics import PHYSICAL_DIM, POSITION_DIM, VMAS_DRAG, VMAS_DT_S, VMAS_MASS_KG

CONTEXT_BASE_DIM = POSITION_DIM
"""The goal g^j in the state layout."""
STATE_BASE_DIM = PHYSICAL_DIM + CONTEXT_BASE_DIM
"""q, p, g: the fixed part of x^j before the scenario's extra context."""
ACTION_DIM = POSITION_DIM
"""n_u: a planar force per robot."""

POLICY_KINDS = ("phmarl", "mlp", "msa", "gsa", "classical")
POTENTIALS = ("plain", "goal_gated")
INTERACTION_GRAPHS = ("disk", "thinned")
INTERCONNECTIONS = ("coupled", "own")
PAIR_ENERGY_GATES = ("none", "goal")
PAIR_ENERGY_GRAPHS = ("linked", "heard")
KINETIC_ENERGIES = ("learned", "physical")
STAGE_CHANGEABLE_FIELDS = ("interconnection", "separation_gain", "separation_distance_m", "interaction_graph", "observed_point_m",
                           "pair_energy_graph")
"""Fields that change how trained weights are used, not what they are: a training stage may change them on purpose
(``sac.init_architecture_changes``)."""
GRAPH_KINDS = ("phmarl", "gsa", "classical")
"""The kinds whose mean policy runs on the interaction graph (the MLP and MSA ablations see the whole team)."""


@dataclass(frozen=True)
class TrunkSizes:
    """One self-attention trunk (paper Eq. R_layers): r_w (attention width) and d_w (layer output).

    ``d_hidden`` are d_1..d_{W-1}; the last output size d_W is fixed by the trunk's role. h_1 is the
    token size and h_{w+1} = d_w.
    """

    r: tuple[int, ...] = field(default=(8, 16, 8), metadata=bounds(1, 1024, min_length=1))
    d_hidden: tuple[int, ...] = field(default=(16, 8), metadata=bounds(1, 1024))

    def validate(self) -> None:
        if len(self.d_hidden) != len(self.r) - 1:
            raise ConfigError(
                f"d_hidden: needs len(r) - 1 = {len(self.r) - 1} entries for {len(self.r)} layers, got {len(self.d_hidden)}"
            )


@dataclass(frozen=True)
class PolicyArchitecture:
    """Everything that fixes the shapes and the meaning of a policy's weights."""

    kind: str = field(default="phmarl", metadata=choices(*POLICY_KINDS))
    n_extra: int = field(default=0, metadata=bounds(0, 64))
    """Scenario context features per robot beyond (q, p, g)."""
    mass_kg: float = field(default=VMAS_MASS_KG, metadata=bounds(1e-6, None))
    drag_per_step: float = field(default=VMAS_DRAG, metadata=bounds(0.0, 1.0))
    dt_s: float = field(default=VMAS_DT_S, metadata=bounds(1e-6, 10.0))
    max_speed_m_s: float | None = field(default=None, metadata=bounds(1e-6, None))
    """Speed cap of the robot model after each step (VMAS ``max_speed``); None: uncapped."""
    action_scale: float = field(default=1.0, metadata=bounds(1e-6, None))
    """a = action_scale * tanh(mu + sigma xi) (paper Sec. V-A, scaling the tanh)."""
    length_scale: float = field(default=1.0, metadata=bounds(1e-3, 1e3))
    """The policy sees every robot's q, p and g multiplied by this (its forces are applied as they are):
    a policy trained on robots of radius r_1 runs on robots of radius r_2 with length_scale r_1 / r_2, so
    that the spacing it learned to keep is measured in robot sizes (1: the training scale)."""
    potential: str = field(default="plain", metadata=choices(*POTENTIALS))
    """How U^i enters H^i (Eq. Hestimate): "plain", the paper's sum of the Z^U outputs over the neighbourhood;
    "goal_gated", each neighbour j's outputs times g(e^j) = |e^j|^2 / (c^2 + |e^j|^2) (c: ``goal_gate_length``),
    which is 0 with a zero gradient at e^j = 0, so that the team at rest on its goals is an equilibrium of the
    closed loop by construction (a plain U's gradient need not vanish there: robots settle off their goals), and
    which keeps the bound H^i >= -0.2785 u_outputs |N^i| (g < 1)."""
    goal_gate_length: float = field(default=1.0, metadata=bounds(1e-3, 1e3))
    """c of the goal gate g(e) = |e|^2 / (c^2 + |e|^2) (``potential = "goal_gated"``, ``pair_energy_gate = "goal"``),
    in policy units (m, and kg m/s for the momentum part of e): the gate is half open at |e| = c. With c = 1 the
    learned U fades within about a metre of the goal, which leaves a weak pull on the last decimetres
    (docs/findings/keeping-apart.md, "Why the learned team is slow"); a smaller c keeps U whole until nearer."""
    time_scale: float = field(default=1.0, metadata=bounds(1e-3, 1e3))
    """Deployed, one policy step lasts time_scale * dt_s of the world's time and the velocity the policy
    integrates is sent divided by time_scale: robots trained fast run slower, along the same paths (positions,
    so every length the policy sees, stay exact; 1: the training time)."""
    observed_point_m: float = field(default=0.0, metadata=bounds(0.0, 0.2))
    """Deployed on unicycles, the distance ahead of a robot's centre, along its heading, of the point whose position
    the policy is given as q (0: the centre). A robot whose policy observes a point drives that same point with its
    planar velocity (controllers/unicycle_mapping.py, controllers/robot_runtime.py), so the policy observes the point
    it moves, as the Robotarium's ``uni_to_si_states`` gives a single-integrator law the points it drives, and the
    closed loop is the one it was trained in; with 0 it sees the centre, which moves otherwise whenever the robot
    turns, and the velocity drives the point ``projection_m`` (0.05 m) ahead (docs/findings/keeping-apart.md, "The
    point the policy drives"). The centre rests observed_point_m behind the goal, so the nearer the point, the more
    of the 0.075 m that counts as settled is left ("The point the candidate observes, not its messages"). Training
    ignores it: VMAS's robots are points, and the unicycle scenarios of training/unicycle_drive.py give the policy
    the centre."""
    interaction_graph: str = field(default="disk", metadata=choices(*INTERACTION_GRAPHS))
    """Which robots within r_comm make N^i: "disk", all of them (paper Sec. III); "thinned", the link i-j only
    where no robot within r_comm of both i and j is nearer to i than j is, or nearer to j than i is. The
    thinned graph is undirected and each of i, j decides it alone from what it hears in round 1 (a witness
    near both is heard by both), so the protocol is unchanged. It drops the neighbours screened by a nearer
    robot (even a robot's nearest one, when a witness is nearer to that neighbour), so the number of
    neighbours stays near the 0-3 of an n = 4 training as the team grows (docs/findings/training-at-robotarium-scale.md, "A graph that does not grow with the team")."""
    interconnection: str = field(default="coupled", metadata=choices(*INTERCONNECTIONS))
    """Which J_ij enter robot i's law: "coupled", every j in N^i (Eq. Jestimate, the paper); "own", J_ii alone
    (J_ij = 0 for j != i; R keeps its coupling). Why "own": the attention trunk's rows come out nearly alike
    (its sigmoid queries and keys start near 1/2, so its weights start uniform: J_ij = J_ii to 1e-4 at
    initialisation, and the shipped coupled policies keep them within about 2 %, median), so the force on i sees
    the sum of dH/dq^j over N^i, in which every term of H that depends on relative positions alone cancels: such
    a policy cannot be turned away from another robot by its H (docs/findings/keeping-apart.md, "Why the policy could not keep apart by its messages")."""
    separation_gain: float = field(default=0.0, metadata=bounds(0.0, 1e6))
    """k_s of the separation energy added to H_theta, H_sep = k_s sum over the pairs within r_comm of
    max(0, d_s - |q^i - q^j|)^2 (policy units, J per m^2): a known repulsion that the law turns into force
    through J_ii. Each robot computes its own part of dH_sep/dq^i from the round-1 states of every robot it
    heard (the disk graph, also where the interaction graph is thinned), so it needs no message of its own.
    0: none, the paper's H."""
    separation_distance_m: float = field(default=0.25, metadata=bounds(1e-6, 10.0))
    """d_s of ``separation_gain``, in policy units (metres times ``length_scale``)."""
    pair_energy: tuple[int, ...] = field(default=(), metadata=bounds(1, 1024))
    """Hidden sizes of a learned pairwise energy phi_theta(|q^j - q^i|) in H^i over the neighbours j != i
    (controllers/pair_energy.py): an inter-robot term whose shape and scale training sets, reached through
    the law like the rest of H (with ``interconnection = "own"``, through J_ii). (): none, the paper's H."""
    pair_energy_gate: str = field(default="none", metadata=choices(*PAIR_ENERGY_GATES))
    """How robot i's pair energy enters H^i: "none", as it is; "goal", times robot i's own goal gate
    g(e^i) = |e^i|^2 / (c^2 + |e^i|^2) (the gate of ``potential = "goal_gated"``): robots on their way push each
    other, and the team at rest on its goals stays an equilibrium, which an ungated pair energy breaks wherever
    two goals are nearer than its reach (robots then settle off their goals)."""
    pair_energy_graph: str = field(default="linked", metadata=choices(*PAIR_ENERGY_GRAPHS))
    """Which robots robot i's pair energy sums over: "linked", its neighbours N^i on the interaction graph, each pair's
    share from H^j reaching i in j's round-2 message; "heard", every robot it heard in round 1 (the disk graph, also
    where the interaction graph is thinned), each robot computing the whole pair's gradient, H^i's share and H^j's
    (g(e^j) from j's round-1 state), from the round-1 states alone, as the separation energy does. On the disk graph
    the two are the same law. On the thinned graph "linked" drops a neighbour whenever a third robot is nearer to
    either end, so that in a knot of robots 0.12-0.2 m apart each one is linked to its nearest alone, or to none,
    and pushed off it into the next (docs/findings/keeping-apart.md, "A graph that drops the robot beside you")."""
    kinetic_energy: str = field(default="learned", metadata=choices(*KINETIC_ENERGIES))
    """How the momenta enter H: "learned", the paper's, e^j = [q^j - g^j, p^j] in the quadratic form and the goal
    gates of every H^i that holds j; "physical", e^j = q^j - g^j there, and H^i holds robot i's own kinetic energy
    |p^i|^2 / 2m once (the IDA-PBC of a closed-loop mass equal to the robot's). With "learned", the damping a robot
    feels, R_ii times d^2 H / dp^i^2, grows with the square of its neighbour count (every holder adds to both), and at
    a step dt_s an 8-robot team's comes out near 100 N s/m, ten times what the step can integrate: velocities that
    flip sign every step, and robots that stop short of their goals (docs/findings/keeping-apart.md, "A damping the
    step cannot integrate"). With "physical" it is R_ii / m, whatever the neighbourhood."""
    goal_stiffness_n_per_m: float = field(default=8.0, metadata=bounds(0.0, 1e4))
    """kind "classical" (controllers/classical_policy.py): k_p of its hand-set H^i = k_p |q^i - g^i|^2 / 2 + |p^i|^2 / 2m."""
    goal_damping_n_s_per_m: float | None = field(default=None, metadata=bounds(0.0, 1e4))
    """kind "classical": k_d of its R_ii = diag(0, 0, k_d, k_d); None: critical damping, 2 sqrt(k_p m)."""
    log_std_min: float = field(default=-5.0, metadata=bounds(-20.0, 5.0))
    log_std_max: float = field(default=2.0, metadata=bounds(-20.0, 5.0))
    trunk_R: TrunkSizes = TrunkSizes(r=(8, 16, 8), d_hidden=(16, 8))
    trunk_J: TrunkSizes = TrunkSizes(r=(8, 16, 8), d_hidden=(16, 8))
    trunk_H: TrunkSizes = TrunkSizes(r=(16, 8, 8), d_hidden=(16, 8))
    u_outputs: int = field(default=21, metadata=bounds(1, 1024))
    """Outputs of the H trunk that U^i sums; the other 4 are diag M. Appendix A: d_W = 4 + 21 = 25 for H."""
    trunk_std: TrunkSizes = TrunkSizes(r=(8, 16, 8), d_hidden=(16, 8))
    n_robots: int | None = field(default=None, metadata=bounds(1, 1024))
    """Team size for the MLP and MSA ablations, whose weights depend on it; None for the others."""

    def validate(self) -> None:
        if self.log_std_min >= self.log_std_max:
            raise ConfigError(f"log_std_min: {self.log_std_min} must be below log_std_max {self.log_std_max}")
        if self.kind in ("mlp", "msa") and self.n_robots is None:
            raise ConfigError(f"n_robots: required for kind {self.kind!r} (its weights depend on the team size)")
        if self.interaction_graph != "disk" and self.kind not in GRAPH_KINDS:
            raise ConfigError(f"interaction_graph: {self.interaction_graph!r} needs a kind that runs on the graph "
                              f"({', '.join(GRAPH_KINDS)}), not {self.kind!r}")
        if self.kind not in ("phmarl", "classical") and (self.interconnection != "coupled" or self.separation_gain > 0.0):
            raise ConfigError(f"interconnection, separation_gain: port-Hamiltonian terms of kinds 'phmarl' and 'classical', "
                              f"not of {self.kind!r}; leave them at their defaults")
        if self.pair_energy_graph != "linked" and not self.pair_energy:
            raise ConfigError("pair_energy_graph: the graph of the learned pair energy; give pair_energy too, or leave it "
                              "\"linked\"")
        if self.pair_energy_gate != "none" and not self.pair_energy:
            raise ConfigError("pair_energy_gate: gates the learned pair energy; give pair_energy too, or leave it \"none\"")
        if self.kind != "phmarl" and self.kinetic_energy != "learned":
            raise ConfigError(f"kinetic_energy: a choice of kind 'phmarl' (kind {self.kind!r} has its own H); leave it \"learned\"")
        if self.kind != "phmarl" and self.pair_energy:
            raise ConfigError(f"pair_energy: a learned term of kind 'phmarl', not of {self.kind!r}; leave it empty")
        if self.kind in GRAPH_KINDS and self.n_robots is not None:
            raise ConfigError(f"n_robots: kind {self.kind!r} runs any team size; leave n_robots unset")

    @property
    def token_dim(self) -> int:
        """Size of t^{ij} (module docstring)."""
        return STATE_BASE_DIM + self.n_extra
