"""``phmarl train CONFIG.toml``: every value of the paper's Appendix B as a field with the paper's default.

Tables: ``[scenario]``, ``[sac]``, ``[run]``, ``[architecture]`` (the policy, see
:mod:`controllers.architecture`), ``[transfer]`` (an evaluation on a deployment scenario) and ``[impairment]``
(messages impaired while training). The robots' dynamics in the architecture (mass_kg, drag_per_step,
dt_s, max_speed_m_s) come from the scenario; giving other values is an error that names the key.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from controllers.architecture import STAGE_CHANGEABLE_FIELDS, PolicyArchitecture
from configuration import ConfigError, bounds, choices

# world.scenarios.SCENARIOS' names, kept here so that reading a config does not import VMAS (a test holds them equal)
SCENARIO_NAMES = ("navigation", "robotarium_navigation", "robotarium_navigation_native", "robotarium_navigation_team",
                  "robotarium_navigation_team_no_contact", "robotarium_navigation_team_keep_apart",
                  "robotarium_navigation_team_no_contact_keep_apart", "robotarium_navigation_team_crossing",
                  "robotarium_navigation_team_crossing_crowded", "robotarium_navigation_team_crossing_crowded_point",
                  "robotarium_navigation_team_crossing_crowded_no_contact", "robotarium_navigation_team_crossing_crowded_bodies",
                  "robotarium_navigation_team_crossing_crowded_gripping",
                  "robotarium_navigation_team_crossing_crowded_disc_gripping",
                  "robotarium_navigation_team_crossing_crowded_disc_gripping_in_the_way",
                  "robotarium_navigation_team_crossing_crowded_disc_gripping_swap",
                  "robotarium_navigation_team_crossing_crowded_disc_gripping_swap_in_the_way",
                  "robotarium_navigation_team_crossing_crowded_disc_gripping_swap_in_the_way_walls",
                  "robotarium_navigation_team_crossing_keep_apart",
                  "robotarium_navigation_team_unicycle",
                  "robotarium_navigation_team_crossing_unicycle", "reverse_transport", "sampling", "food_collection", "grassland", "adversarial")
CRITIC_KINDS = ("flat", "set")
"""training.critic.CRITICS' kinds, kept here so that reading a config does not import torch (a test holds them equal)."""


@dataclass(frozen=True)
class ScenarioConfig:
    name: str = field(default="robotarium_navigation", metadata=choices(*SCENARIO_NAMES))
    n_robots: int = field(default=4, metadata=bounds(1, 64))
    """Team size during training (Appendix B: 4 for navigation, transport, sampling)."""
    r_comm_m: float | None = field(default=None, metadata=bounds(1e-3, 100.0))
    """Communication radius of the interaction graph; None: the scenario's (Appendix B)."""
    episode_steps: int | None = field(default=None, metadata=bounds(1, 100_000))
    """Time limit in steps; None: the scenario's (Appendix B: 400; robotarium_navigation 600)."""


@dataclass(frozen=True)
class SACConfig:
    """Soft actor-critic (paper Sec. V, Appendix B); one 'step' is one batched step of all environments."""

    num_envs: int = field(default=96, metadata=bounds(1, 100_000))
    total_steps: int = field(default=2_000_000, metadata=bounds(1, None))
    """Batched environment steps (Appendix B '# training steps': 2e6)."""
    random_steps: int = field(default=1000, metadata=bounds(0, None))
    """Initial batched steps with uniform random actions (Appendix B: 1e3)."""
    updates_per_step: int = field(default=1, metadata=bounds(1, 1000))
    """Gradient updates per batched environment step (Appendix B: 1)."""
    batch_size: int = field(default=1024, metadata=bounds(1, None))
    replay_size: int = field(default=2_000_000, metadata=bounds(1, None))
    gamma: float = field(default=0.99, metadata=bounds(0.0, 1.0))
    rho: float = field(default=0.005, metadata=bounds(0.0, 1.0))
    """Target networks: theta' <- (1 - rho) theta' + rho theta."""
    lr: float = field(default=1e-4, metadata=bounds(0.0, 1.0))
    """Adam learning rate of the critics, and of the actor unless ``actor_lr`` is given (Appendix B: 1e-4 for both)."""
    actor_lr: float | None = field(default=None, metadata=bounds(0.0, 1.0))
    """Adam learning rate of the actor; None: ``lr``. A smaller one keeps a policy from an earlier stage from being
    undone by a critic that is still young."""
    alpha_lr: float = field(default=1e-5, metadata=bounds(0.0, 1.0))
    alpha_initial: float = field(default=5.0, metadata=bounds(1e-8, None))
    alpha_min: float = field(default=0.1, metadata=bounds(1e-8, None))
    alpha_max: float = field(default=10.0, metadata=bounds(1e-8, None))
    target_entropy_per_action: float = field(default=-1.0, metadata=bounds(None, None))
    """Target entropy per action dimension: the team's target is this times n 2 (SAC's -dim(a))."""
    critic_warmup_updates: int = field(default=0, metadata=bounds(0, None))
    """Updates at the start that train the critic only, actor and temperature held (for a policy initialised from a
    checkpoint, or a stage at another team size)."""
    init_checkpoint: str = ""
    """A policy checkpoint folder to start the actor from (a later training stage); empty: random weights."""
    init_training_state: str = ""
    """A ``training_state.pt`` of an earlier stage to start actor, critics, temperature and optimisers from
    (not its replay buffer or counters); empty: none."""
    init_architecture_changes: tuple[str, ...] = field(default=(), metadata=choices(*STAGE_CHANGEABLE_FIELDS))
    """[architecture] fields this stage changes on purpose from ``init_training_state``'s run (how trained weights
    are used: ``controllers.architecture.STAGE_CHANGEABLE_FIELDS``); any other difference is refused."""
    shared_next_state_pass: bool = True
    """One actor pass per update on the next states s': its sample a' ~ pi(s') makes the critic's target and, with
    its graph, the actor's loss, whose states are then s' (replay states, as s are) instead of s. False: the
    textbook two passes, s' without gradients for the target and s with them for the actor (training/sac.py)."""
    critic: str = field(default="flat", metadata=choices(*CRITIC_KINDS))
    """The centralised critics (training/critic.py): "flat", an MLP on all robots' states and actions, for one team
    size; "set", a sum over robots of a network that hears every other robot through a sum over pairs, for any team
    size (a stage at another n keeps the critic)."""
    critic_hidden: tuple[int, ...] = field(default=(256, 256), metadata=bounds(1, 8192, min_length=1))
    """Hidden widths of each centralised critic (the flat critic's MLP, or the set critic's per-robot network)."""
    critic_pair_features: bool = False
    """Give the critics, beside the raw states and actions, three numbers per pair of robots: their distance, their
    closing speed and their actions' push apart along the line between them (training/critic.py). The critic is
    training's alone; the policy sees nothing of it."""

    @property
    def actor_lr_value(self) -> float:
        """The actor's learning rate in force: ``actor_lr``, or ``lr`` when that is not given."""
        return self.lr if self.actor_lr is None else self.actor_lr

    def validate(self) -> None:
        if self.init_checkpoint and self.init_training_state:
            raise ConfigError("sac.init_training_state: give it or init_checkpoint, not both")
        if self.critic_pair_features and self.critic != "flat":
            raise ConfigError(f"sac.critic_pair_features: only for the flat critic; the {self.critic!r} critic has its pair "
                              f"features built in")
        if not self.alpha_min <= self.alpha_initial <= self.alpha_max:
            raise ConfigError(f"sac.alpha_initial: {self.alpha_initial} must lie in [alpha_min, alpha_max] = "
                              f"[{self.alpha_min}, {self.alpha_max}]")


@dataclass(frozen=True)
class RunConfig:
    seed: int = field(default=0, metadata=bounds(0, 2**31 - 1))
    threads: int = field(default=2, metadata=bounds(1, 256))
    """torch intra-op threads of the trainer (the machine has 2 cores)."""
    compile: bool = True
    """Run the actor's update and collection through torch.compile, on padded neighbourhoods (training/sac.py):
    about a minute of compilation at the start (less with the compiler's cache warm), then faster updates and
    collection (benchmarks/train_throughput.py). False: eager, for short runs and tests."""
    device: str = field(default="cpu", metadata=choices("cpu", "cuda"))
    """Where the learner runs: the actor, the critics and the replay buffer ("cuda": the first GPU). The environments
    and evaluation stay on the CPU (VMAS's CPU throughput is what this machine has); states go to the device to act
    and actions come back. A checkpoint is the same numpy file either way."""
    eval_interval: int = field(default=10_000, metadata=bounds(1, None))
    """Batched steps between evaluations (Appendix B: 1e4)."""
    eval_episodes: int = field(default=10, metadata=bounds(1, 10_000))
    eval_episode_steps: int | None = field(default=None, metadata=bounds(1, 100_000))
    """Time limit of evaluation episodes; None: the scenario's (training episodes may be shorter)."""
    checkpoint_interval: int = field(default=5_000, metadata=bounds(1, None))
    """Batched steps between checkpoints of the whole training state (for resuming)."""
    keep_evaluated: bool = False
    """Keep the policy of every evaluation as ``checkpoints/step_<step>`` beside ``latest`` and ``best``, so that a
    checkpoint can be picked by a deployed screen instead of by the training scenario's evaluation (about 100 kB each)."""
    log_interval_s: float = field(default=10.0, metadata=bounds(0.0, None))
    stop_success_rate: float | None = field(default=None, metadata=bounds(0.0, 1.0))
    """Stop as soon as an evaluation reaches this success rate (the time-to-quality runs)."""
    max_minutes: float | None = field(default=None, metadata=bounds(0.0, None))
    """Stop (after a final evaluation) once this much wall-clock time has passed."""


@dataclass(frozen=True)
class TransferConfig:
    """Evaluate the policy also as it will be deployed on another scenario (``controllers.transfer``).

    At every evaluation the current weights run with that scenario's robot dynamics, the given length
    scale and radius; the results go to ``transfer_eval_log.csv`` and the best of them, as a checkpoint
    for that scenario, to ``checkpoints/transfer_best``. Training itself is unchanged.
    """

    scenario: str = field(default="", metadata=choices("", *SCENARIO_NAMES))
    """The deployment scenario; empty: no transfer evaluation."""
    length_scale: float = field(default=1.0, metadata=bounds(1e-3, 1e3))
    """``architecture.length_scale`` of the deployed policy (e.g. training robot radius / deployed radius)."""
    r_comm_m: float | None = field(default=None, metadata=bounds(1e-3, 100.0))
    """Radius of the deployed interaction graph; None: the deployment scenario's."""


@dataclass(frozen=True)
class ImpairmentConfig:
    """Messages impaired while training (training/message_impairment.py), as the deployed impairment layer's models
    do it: every actor pass, collection's and the updates', draws its own. Evaluation during training stays perfect.

    The paper profile (bus/profiles/paper.toml) is link_loss_probability 0.1, disturbance_probability 0.1 and
    disturbance_variance 0.05; its delay is not modelled here (a robot acts on this step's messages).
    """

    link_loss_probability: float = field(default=0.0, metadata=bounds(0.0, 1.0))
    """The bernoulli_loss model with scope "link_step", undirected: each pair {i, j} loses its link for the whole policy
    step with this probability, and each is left out of the other's neighbourhood."""
    disturbance_probability: float = field(default=0.0, metadata=bounds(0.0, 1.0))
    """The gaussian_disturbance model: each message of ``disturbance_rounds`` gets, with this probability, zero-mean
    noise of variance ``disturbance_variance`` on every float of its payload."""
    disturbance_variance: float = field(default=0.05, metadata=bounds(0.0, None))
    disturbance_rounds: tuple[int, ...] = field(default=(1, 2, 3), metadata=bounds(1, 3, min_length=1))

    @property
    def active(self) -> bool:
        return self.link_loss_probability > 0.0 or self.disturbance_probability > 0.0

    def validate(self) -> None:
        if len(set(self.disturbance_rounds)) != len(self.disturbance_rounds):
            raise ConfigError(f"impairment.disturbance_rounds: {list(self.disturbance_rounds)} repeats a round")


@dataclass(frozen=True)
class TrainConfig:
    scenario: ScenarioConfig = ScenarioConfig()
    sac: SACConfig = SACConfig()
    run: RunConfig = RunConfig()
    architecture: PolicyArchitecture = PolicyArchitecture()
    transfer: TransferConfig = TransferConfig()
    impairment: ImpairmentConfig = ImpairmentConfig()

    def validate(self) -> None:
        if self.impairment.active and self.architecture.kind != "phmarl":
            raise ConfigError(f"impairment: messages are impaired only for architecture.kind 'phmarl' (its robots exchange "
                              f"the three rounds); {self.architecture.kind!r} has no messages to impair")
