"""``phmarl train``: the soft actor-critic loop on a scenario's parallel environments, with its run folder.

The loop, per batched step: act (uniform random for the first ``random_steps``, then sampled from
the policy), step every environment, store the transitions with their graphs, then
``updates_per_step`` SAC updates (:mod:`training.sac`). Every ``eval_interval`` steps the mean
policy is evaluated on fixed episodes (:mod:`training.evaluation`); every
``checkpoint_interval`` steps the whole training state is saved, so that an interrupted run resumes
where it stopped (``phmarl train`` on the same run folder).

The run folder:

- ``config.toml`` (the file given) and ``config.json`` (every value, defaults included);
- ``train_log.csv`` (losses, alpha, entropy, steps/s, recent training R-bar) and ``eval_log.csv``, and
  the same figures as TensorBoard event files in ``tensorboard/`` (``tensorboard --logdir runs/train``);
- ``training_curve.png``: evaluation R-bar and success rate against steps and wall-clock minutes;
- ``checkpoints/latest`` and ``checkpoints/best`` (policy checkpoints, best by success then R-bar), and with
  ``run.keep_evaluated`` the policy of every evaluation, ``checkpoints/step_<step>``;
- with a ``[transfer]`` table: ``transfer_eval_log.csv`` and ``checkpoints/transfer_best``, the policy as
  deployed on the transfer scenario (:mod:`controllers.transfer`), best by its success there;
- ``training_state.pt``: critics, optimisers, temperature, replay buffer, counters and RNG state.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import shutil
import signal
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

import torch

from controllers.actor import SquashedGaussianActor
from controllers.architecture import PolicyArchitecture
from controllers.checkpoint import load_checkpoint, save_checkpoint
from configuration import ConfigError, from_mapping, to_mapping
from configuration.progress import Progress, logger
from training.evaluation import EvaluationResult, evaluate
from training.replay_buffer import ReplayBuffer, Transitions
from training.sac import SoftActorCritic, UpdateStats
from training.training_config import TrainConfig
from controllers.transfer import ROBOT_MODEL_FIELDS, scenario_dynamics, transfer_record, transferred_actor


LATEST, BEST, TRANSFER_BEST = "latest", "best", "transfer_best"
RUN_CHECKPOINTS = (LATEST, BEST, TRANSFER_BEST)
"""The checkpoints a run keeps in its ``checkpoints/`` folder: the newest weights, the best on the training scenario's
evaluation, and the best as deployed on ``[transfer].scenario``."""


EVALUATED_PREFIX = "step_"


def evaluated_checkpoint_name(step: int) -> str:
    """The name of the policy kept at an evaluation (``run.keep_evaluated``): ``step_<step>``, zero-padded so that
    names sort by step."""
    return f"{EVALUATED_PREFIX}{step:07d}"


def is_run_checkpoint_name(name: str) -> bool:
    """Whether ``name`` is one a run gives the checkpoints in its ``checkpoints/`` folder."""
    return name in RUN_CHECKPOINTS or (name.startswith(EVALUATED_PREFIX) and name[len(EVALUATED_PREFIX):].isdigit())


LOG = logger("train")

TRAINING_STATE_FILE = "training_state.pt"
EVAL_SEED_OFFSET = 1_000_003
TRAIN_LOG_COLUMNS = ("step", "transitions", "updates", "wall_minutes", "steps_per_s", "updates_per_s", "critic_loss",
                     "actor_loss", "alpha", "entropy", "q_mean", "train_rbar_recent")
EVAL_LOG_COLUMNS = ("step", "updates", "wall_minutes", "rbar_mean", "rbar_std", "success_rate", "team_success_rate",
                    "collisions", "final_distance_mean_m", "overlap_pair_steps", "time_to_goal_mean_s", "time_to_goal_censored")
TRANSFER_EVAL_LOG_COLUMNS = ("step", "updates", "wall_minutes", "scenario", "length_scale", "r_comm_m", "rbar_mean", "rbar_std",
                             "success_rate", "team_success_rate", "collisions", "final_distance_mean_m")


def policy_architecture(config: TrainConfig) -> PolicyArchitecture:
    """The configured architecture with the scenario's robot model and context size; a conflicting value is an error."""
    scenario_values = scenario_dynamics(config.scenario.name)
    defaults = PolicyArchitecture()
    for key, value in scenario_values.items():
        given = getattr(config.architecture, key)
        if given != getattr(defaults, key) and given != value:
            raise ConfigError(f"architecture.{key}: {given!r} differs from scenario {config.scenario.name!r}'s {value!r}; "
                              f"leave it out (the robots' dynamics come from the scenario)")
    given_robots = config.architecture.n_robots
    if given_robots is not None and given_robots != config.scenario.n_robots:
        raise ConfigError(f"architecture.n_robots: {given_robots} differs from scenario.n_robots {config.scenario.n_robots}")
    return dataclasses.replace(config.architecture, **scenario_values)


def learner_device(name: str) -> torch.device:
    """``run.device`` as a torch device; "cuda" where none is available is an error that names the key."""
    if name == "cuda" and not torch.cuda.is_available():
        raise ConfigError(f"run.device: 'cuda', but torch {torch.__version__} sees no CUDA device here; use 'cpu'")
    return torch.device(name)


@dataclass
class TrainingResult:
    run_dir: Path
    steps: int
    updates: int
    wall_minutes: float
    evaluations: list[dict]
    stopped_because: str


class _CsvLog:
    def __init__(self, path: Path, columns: tuple[str, ...]):
        self.path, self.columns = path, columns
        if path.exists():  # a resumed run keeps the columns its log began with
            with path.open(newline="") as handle:
                self.columns = tuple(next(csv.reader(handle), columns))
        else:
            with path.open("w", newline="") as handle:
                csv.writer(handle).writerow(columns)

    def append(self, row: dict) -> None:
        with self.path.open("a", newline="") as handle:
            csv.writer(handle).writerow([_format(row.get(c)) for c in self.columns])

    def rows(self) -> list[dict]:
        with self.path.open() as handle:
            return list(csv.DictReader(handle))


class _TensorBoardLog:
    """The CSV logs' figures as TensorBoard scalars (``train/<column>``, ``eval/<column>``, ``transfer/<column>``) by step."""

    def __init__(self, folder: Path):
        from torch.utils.tensorboard import SummaryWriter

        self.writer = SummaryWriter(log_dir=str(folder))

    def append(self, group: str, row: dict, step: int) -> None:
        for key, value in row.items():
            if key != "step" and isinstance(value, (int, float)) and not isinstance(value, bool):
                self.writer.add_scalar(f"{group}/{key}", value, step)
        self.writer.flush()

    def close(self) -> None:
        self.writer.close()


def learning_part(config: dict) -> dict:
    """What a resumed run must share with the saved one: everything but [run] (its seed excepted) and [transfer]."""
    return {**{k: v for k, v in config.items() if k not in ("run", "transfer")}, "seed": config.get("run", {}).get("seed")}


def json_mapping(config: TrainConfig) -> dict:
    """``config`` as its config.json holds it (tuples as lists)."""
    return json.loads(json.dumps(to_mapping(config)))


def recorded_config(recorded: dict) -> dict:
    """A recorded training config (a run's config.json, a checkpoint's ``config.train``) with the defaults of today's
    fields filled in (a run recorded before a field existed ran with its default), as ``to_mapping`` writes it; as it
    is where it no longer reads as a TrainConfig."""
    try:
        return json_mapping(from_mapping(TrainConfig, recorded))
    except ConfigError:
        return recorded


def _recorded_config(path: Path) -> dict:
    """A run's config.json, as :func:`recorded_config` reads it."""
    return recorded_config(json.loads(path.read_text()))


def _format(value) -> str:
    if value is None:
        return ""
    return f"{value:.6g}" if isinstance(value, float) else str(value)


class Trainer:
    def __init__(self, config: TrainConfig, run_dir: Path, config_text: str | None = None, out: TextIO = sys.stderr):
        self.config, self.run_dir, self.out = config, Path(run_dir), out
        self.device = learner_device(config.run.device)  # before the run folder: a refused device leaves none
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self._refuse_another_run()
        torch.set_num_threads(config.run.threads)
        torch.manual_seed(config.run.seed)
        self.architecture = policy_architecture(config)
        n = config.scenario.n_robots
        self.actor = SquashedGaussianActor(self.architecture).to(self.device)
        if config.sac.init_checkpoint:
            self._initialise_actor(Path(config.sac.init_checkpoint))
        self.sac = SoftActorCritic(self.actor, n, config.sac, compiled=config.run.compile, impairment=config.impairment)
        if config.sac.init_training_state:
            self._initialise_learners(Path(config.sac.init_training_state))
        self._write_config(config_text)  # only once the stage's start is accepted: a refused one leaves no record
        self.buffer = ReplayBuffer(config.sac.replay_size, n, self.architecture.token_dim, device=self.device)
        self.train_log = _CsvLog(self.run_dir / "train_log.csv", TRAIN_LOG_COLUMNS)
        self.eval_log = _CsvLog(self.run_dir / "eval_log.csv", EVAL_LOG_COLUMNS)
        self.transfer_log = (_CsvLog(self.run_dir / "transfer_eval_log.csv", TRANSFER_EVAL_LOG_COLUMNS)
                             if config.transfer.scenario else None)
        self.tensorboard = _TensorBoardLog(self.run_dir / "tensorboard")
        self.step, self.wall_s_before, self.best, self.transfer_best = 0, 0.0, None, None
        self.recent_rbar: deque[float] = deque(maxlen=100)
        self._resume()
        from training.team_env import TeamEnv  # after seeding: VMAS seeds the global RNG from the run's seed

        self.env = TeamEnv(config.scenario.name, n, config.sac.num_envs, seed=config.run.seed + self.step,
                           episode_steps=config.scenario.episode_steps, r_comm_m=config.scenario.r_comm_m)

    def _initialise_actor(self, path: Path) -> None:
        """Start from another policy's weights: same networks, possibly other dynamics (the law uses this run's)."""
        start = load_checkpoint(path)
        if (dataclasses.replace(start.architecture, **{k: getattr(self.architecture, k) for k in ROBOT_MODEL_FIELDS})
                != self.architecture):
            raise ConfigError(f"sac.init_checkpoint: {path} holds other networks than this run's (kind, sizes or context)")
        self.actor.load_state_dict(start.actor.state_dict())

    def _initialise_learners(self, path: Path) -> None:
        if not path.is_file():
            raise ConfigError(f"sac.init_training_state: {path} is not a file")
        self._check_stage_architecture(path)
        state = torch.load(path, weights_only=False, map_location=self.device)["sac"]
        try:
            self.sac.load_state_dict({**state, "updates": 0})
        except (RuntimeError, KeyError, ValueError) as error:
            raise ConfigError(f"sac.init_training_state: {path} does not fit this run's networks: {error}") from None
        with torch.no_grad():
            self.sac.log_alpha.clamp_(*self.sac.log_alpha_bounds)
        for optimizer, lr in ((self.sac.actor_optimizer, self.config.sac.actor_lr_value), (self.sac.critic_optimizer, self.config.sac.lr),
                              (self.sac.alpha_optimizer, self.config.sac.alpha_lr)):
            for group in optimizer.param_groups:  # this run's learning rates, not the saved ones
                group["lr"] = lr

    def _check_stage_architecture(self, path: Path) -> None:
        """Refuse a training state whose run (its config.json) had another architecture: a choice such as
        ``potential`` changes the policy without changing a weight's shape, so loading alone would not notice.
        The fields named in ``sac.init_architecture_changes`` may differ."""
        recorded = path.parent / "config.json"
        if not recorded.is_file():
            return
        theirs = _recorded_config(recorded).get("architecture", {})
        ours = json_mapping(self.config)["architecture"]
        allowed = set(ROBOT_MODEL_FIELDS) | set(self.config.sac.init_architecture_changes)
        differing = sorted(k for k in ours.keys() | theirs.keys() if k not in allowed and ours.get(k) != theirs.get(k))
        if differing:
            listed = ", ".join(f"architecture.{k} = {theirs.get(k)!r} there, {ours.get(k)!r} here" for k in differing)
            raise ConfigError(f"sac.init_training_state: {path} was trained with another architecture ({listed}); "
                              f"give this stage the same [architecture], or name a deliberate change in sac.init_architecture_changes")

    # ----- run folder ----------------------------------------------------------------------------
    def _refuse_another_run(self) -> None:
        recorded = self.run_dir / "config.json"
        ours = json_mapping(self.config)
        if recorded.exists() and learning_part(_recorded_config(recorded)) != learning_part(ours):
            raise ConfigError(f"{self.run_dir}: holds a run with another configuration (config.json); "
                              f"use a new run folder, or resume with the same [scenario], [sac], [architecture] and run.seed "
                              f"(the rest of [run] may change: threads, evaluation, stopping)")

    def _write_config(self, config_text: str | None) -> None:
        (self.run_dir / "config.json").write_text(json.dumps(to_mapping(self.config), indent=2, sort_keys=True) + "\n")
        if config_text is not None:
            (self.run_dir / "config.toml").write_text(config_text)

    def _resume(self) -> None:
        path = self.run_dir / TRAINING_STATE_FILE
        if not path.exists():
            return
        state = torch.load(path, weights_only=False, map_location=self.device)
        self.sac.load_state_dict(state["sac"])
        self.buffer.load_state_dict(state["buffer"])
        self.step, self.wall_s_before, self.best = state["step"], state["wall_s"], state["best"]
        self.transfer_best = state.get("transfer_best")
        self.recent_rbar.extend(state["recent_rbar"])
        torch.set_rng_state(state["rng"])
        LOG.info("resuming %s at step %d (%d updates, %.1f min so far)", self.run_dir, self.step, self.sac.updates,
                 self.wall_s_before / 60)

    def _save_state(self, wall_s: float) -> None:
        state = {"sac": self.sac.state_dict(), "buffer": self.buffer.state_dict(), "step": self.step, "wall_s": wall_s,
                 "best": self.best, "transfer_best": self.transfer_best, "recent_rbar": list(self.recent_rbar), "rng": torch.get_rng_state()}
        partial = self.run_dir / (TRAINING_STATE_FILE + ".partial")
        torch.save(state, partial)
        partial.replace(self.run_dir / TRAINING_STATE_FILE)  # never a half-written state

    def _save_policy(self, name: str, evaluation: EvaluationResult | None, actor: SquashedGaussianActor | None = None,
                     config: dict | None = None) -> Path:
        config = config or {"train": to_mapping(self.config), "step": self.step, "updates": self.sac.updates}
        target = self.run_dir / "checkpoints" / name
        partial = target.with_name(name + ".partial")
        shutil.rmtree(partial, ignore_errors=True)
        save_checkpoint(partial, actor or self.actor, config=config, evaluation=evaluation.as_dict() if evaluation else None)
        shutil.rmtree(target, ignore_errors=True)
        partial.replace(target)
        return target

    # ----- the loop ------------------------------------------------------------------------------
    def evaluate(self) -> EvaluationResult:
        return evaluate(self.actor, self.config.scenario.name, self.config.scenario.n_robots, self.config.run.eval_episodes,
                        seed=self.config.run.seed + EVAL_SEED_OFFSET, episode_steps=self.config.run.eval_episode_steps,
                        r_comm_m=self.config.scenario.r_comm_m)

    def evaluate_transfer(self, wall_s: float) -> None:
        """The current weights as deployed on ``[transfer].scenario`` (:mod:`controllers.transfer`)."""
        transfer = self.config.transfer
        actor = transferred_actor(self.actor, transfer.scenario, transfer.length_scale)
        evaluation = evaluate(actor, transfer.scenario, self.config.scenario.n_robots, self.config.run.eval_episodes,
                              seed=self.config.run.seed + EVAL_SEED_OFFSET, r_comm_m=transfer.r_comm_m)
        self.transfer_log.append({"step": self.step, "updates": self.sac.updates, "wall_minutes": wall_s / 60,
                                  "scenario": transfer.scenario, "length_scale": transfer.length_scale,
                                  "r_comm_m": transfer.r_comm_m, **evaluation.as_dict()})
        score = (evaluation.success_rate or 0.0, evaluation.rbar_mean)
        if self.transfer_best is None or score > tuple(self.transfer_best):
            self.transfer_best = score
            source = {"training": to_mapping(self.config), "step": self.step, "updates": self.sac.updates,
                      "wall_minutes": wall_s / 60}
            self._save_policy(TRANSFER_BEST, evaluation, actor,
                              transfer_record(transfer.scenario, transfer.r_comm_m, source, actor.architecture))
        goal = "" if evaluation.success_rate is None else f", success {evaluation.success_rate:.3f}"
        self.bar.write(f"transfer eval on {transfer.scenario} (length scale {transfer.length_scale}): "
                       f"R-bar {evaluation.rbar_mean:.2f}{goal}, collisions {evaluation.collisions:.2f}")

    def run(self) -> TrainingResult:
        started = time.perf_counter()

        def wall_s() -> float:
            return self.wall_s_before + time.perf_counter() - started

        def stop_on_sigterm(signum, frame):
            # Asked, not raised: an exception raised in the middle of a compiled update or an autograd pass can be
            # swallowed there (the training then runs on, unsaved). The loop stops at the next step; a second SIGTERM
            # stops at once.
            if self.sigterm_received:
                raise KeyboardInterrupt
            self.sigterm_received = True

        self.sigterm_received = False
        previous = signal.signal(signal.SIGTERM, stop_on_sigterm) if threading.current_thread() is threading.main_thread() else None
        self.bar = Progress(self.config.sac.total_steps, f"train {self.config.scenario.name}", "step", stream=self.out,
                            initial=self.step)
        try:
            return self._loop(started, wall_s)
        except KeyboardInterrupt:
            self._save_state(wall_s())
            self.bar.write(f"interrupted at step {self.step}; the training state is saved: run the same command to resume")
            raise
        finally:
            self.bar.close()
            self.tensorboard.close()
            if previous is not None:
                signal.signal(signal.SIGTERM, previous)

    def _loop(self, started: float, wall_s) -> TrainingResult:
        sac_config, run = self.config.sac, self.config.run
        batch = self.env.reset()
        episode_return = torch.zeros(sac_config.num_envs)
        last_log, steps_at_log, updates_at_log = started, self.step, self.sac.updates
        stats: UpdateStats | None = None
        stopped = "total_steps reached"
        evaluations = []
        while self.step < sac_config.total_steps:
            if self.sigterm_received:
                raise KeyboardInterrupt
            if self.step < sac_config.random_steps:
                scale = self.architecture.action_scale
                actions = (torch.rand(sac_config.num_envs, self.config.scenario.n_robots, 2) * 2 - 1) * scale
            else:
                with torch.no_grad():
                    actions = self.sac.sample(batch.states.to(self.device), batch.adjacency.to(self.device)).action.cpu()
            result = self.env.step(actions)
            self.buffer.add(Transitions(batch.states, batch.adjacency, actions, result.rewards, result.states,
                                        result.adjacency, result.terminated, result.truncated))
            episode_return += result.rewards.sum(dim=-1)
            ended = result.terminated | result.truncated
            for value in (episode_return[ended] / self.config.scenario.n_robots).tolist():
                self.recent_rbar.append(value)
            episode_return[ended] = 0.0
            batch = result.next_start
            self.step += 1
            self.bar.update_to(self.step)

            if self.step > sac_config.random_steps and self.buffer.size >= sac_config.batch_size:
                for _ in range(sac_config.updates_per_step):
                    stats = self.sac.update(self.buffer.sample(sac_config.batch_size))

            now = time.perf_counter()
            if now - last_log >= run.log_interval_s or self.step == sac_config.total_steps:
                elapsed = max(now - last_log, 1e-9)
                row = {"step": self.step, "transitions": self.step * sac_config.num_envs, "updates": self.sac.updates,
                       "wall_minutes": wall_s() / 60, "steps_per_s": (self.step - steps_at_log) / elapsed,
                       "updates_per_s": (self.sac.updates - updates_at_log) / elapsed,
                       "train_rbar_recent": sum(self.recent_rbar) / len(self.recent_rbar) if self.recent_rbar else None,
                       "alpha": self.sac.alpha}
                if stats is not None:
                    row.update(critic_loss=stats.critic_loss, actor_loss=stats.actor_loss, entropy=stats.entropy,
                               q_mean=stats.q_mean)
                self.train_log.append(row)
                self.tensorboard.append("train", row, self.step)
                self._progress(row)
                last_log, steps_at_log, updates_at_log = now, self.step, self.sac.updates

            if self.step % run.eval_interval == 0 or self.step == sac_config.total_steps:
                evaluation = self.evaluate()
                evaluations.append(self._record_evaluation(evaluation, wall_s()))
                if run.stop_success_rate is not None and evaluation.success_rate >= run.stop_success_rate:
                    stopped = f"success rate {evaluation.success_rate:.3f} >= stop_success_rate {run.stop_success_rate}"
            if self.step % run.checkpoint_interval == 0 or stopped != "total_steps reached" or self.step == sac_config.total_steps:
                self._save_state(wall_s())
            if stopped != "total_steps reached":
                break
            if run.max_minutes is not None and wall_s() >= 60 * run.max_minutes:
                evaluation = self.evaluate()
                evaluations.append(self._record_evaluation(evaluation, wall_s()))
                self._save_state(wall_s())
                stopped = f"max_minutes {run.max_minutes} reached"
                break
        self.bar.write(f"stopped at step {self.step}: {stopped}")
        return TrainingResult(run_dir=self.run_dir, steps=self.step, updates=self.sac.updates, wall_minutes=wall_s() / 60,
                              evaluations=evaluations, stopped_because=stopped)

    def _record_evaluation(self, evaluation: EvaluationResult, wall_s: float) -> dict:
        row = {"step": self.step, "updates": self.sac.updates, "wall_minutes": wall_s / 60, **evaluation.as_dict()}
        self.eval_log.append(row)
        self.tensorboard.append("eval", row, self.step)
        self._save_policy(LATEST, evaluation)
        if self.config.run.keep_evaluated:
            self._save_policy(evaluated_checkpoint_name(self.step), evaluation)
        score = (evaluation.success_rate or 0.0, evaluation.rbar_mean)
        if self.best is None or score > tuple(self.best):
            self.best = score
            self._save_policy(BEST, evaluation)
        if self.transfer_log is not None:
            self.evaluate_transfer(wall_s)
        plot_training_curve(self.eval_log.rows(), self.run_dir / "training_curve.png", self.config.scenario.name,
                            self.transfer_log.rows() if self.transfer_log is not None else None)
        goal = ("" if evaluation.success_rate is None else f", success {evaluation.success_rate:.3f}, "
                f"final distance {evaluation.final_distance_mean_m:.3f} m")
        self.bar.write(f"eval at step {self.step} ({wall_s / 60:.1f} min): R-bar {evaluation.rbar_mean:.2f} +/- "
                       f"{evaluation.rbar_std:.2f}{goal}, collisions {evaluation.collisions:.2f}")
        return row

    def _progress(self, row: dict) -> None:
        recent = row.get("train_rbar_recent")
        self.bar.update_to(self.step, f"{row['updates_per_s']:.1f} updates/s, R-bar (recent) "
                                      f"{'-' if recent is None else f'{recent:.2f}'}, alpha {row['alpha']:.3f}")


def plot_training_curve(rows: list[dict], path: Path, scenario: str, transfer_rows: list[dict] | None = None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot

    steps = [int(r["step"]) for r in rows]
    minutes = [float(r["wall_minutes"]) for r in rows]
    figure, (left, right) = pyplot.subplots(1, 2, figsize=(10, 3.6))
    left.plot(steps, [float(r["rbar_mean"]) for r in rows], marker="o")
    left.set_xlabel("batched environment steps")
    left.set_ylabel("evaluation R-bar")
    left.set_title(f"{scenario}: averaged cumulative reward")
    right.set_xlabel("wall-clock minutes on this machine")
    if rows and rows[0]["success_rate"]:
        right.plot(minutes, [float(r["success_rate"]) for r in rows], marker="o", color="tab:green", label=scenario)
        if transfer_rows and transfer_rows[0]["success_rate"]:
            right.plot([float(r["wall_minutes"]) for r in transfer_rows], [float(r["success_rate"]) for r in transfer_rows],
                       marker="s", color="tab:purple",
                       label=f"{transfer_rows[0]['scenario']} (length scale {float(transfer_rows[0]['length_scale']):.3g})")
            right.legend(loc="lower right", fontsize=8)
        right.set_ylabel("success rate (robots on their goal)")
        right.set_ylim(-0.02, 1.02)
        right.set_title("success rate")
    else:  # a task without goals
        right.plot(minutes, [float(r["rbar_mean"]) for r in rows], marker="o", color="tab:green")
        right.set_ylabel("evaluation R-bar")
        right.set_title("R-bar against time")
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    pyplot.close(figure)


def train_from_file(config_path: Path, run_dir: Path | None = None, out: TextIO = sys.stderr) -> TrainingResult:
    from configuration.toml_files import parse_toml

    text = Path(config_path).read_text()
    config = from_mapping(TrainConfig, parse_toml(text, config_path))
    run_dir = run_dir or Path("runs") / "train" / Path(config_path).stem
    return Trainer(config, run_dir, config_text=text, out=out).run()
