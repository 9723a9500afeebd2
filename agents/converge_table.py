"""``phmarl reproduce converge-table``: the paper's Table converge_R and its scalability figure, by one command.

The paper's Sec. V-A trains pH-MARL and three ablations (MLP, MSA, GSA) on reverse transport, sampling and navigation
at n = 4 and reports the per-robot return R-bar of 10 evaluation episodes (mean +/- std); its Fig.
scalability_results_ablation then evaluates each network at larger teams. This module does the same on our scenarios:

- the 12 cells (scenario x architecture) are trained from the recipes ``experiments/train/converge/<scenario>_<kind>.toml``
  (one budget per scenario, the same for every architecture), once per training seed;
- a cell x seed whose checkpoint is shipped in ``checkpoints/converge/<scenario>_<kind>_seed<k>`` (trained by the same
  recipe) is taken as it is; the others are trained in ``<out>/train/<scenario>_<kind>_seed<k>`` (resumed when
  interrupted; on the Dask scheduler a study names, all at once), and the final weights (``latest``) are used;
- every trained network is evaluated with the mean action on 10 episodes at n = 4 (the table) and at the team sizes of
  the scalability figure where its architecture allows (MLP and MSA take only their training size);
- beside them, for navigation, two classical baselines (controllers/classical_policy.py): PD to each robot's own
  landmark, and PD + a hand-set separation energy, their gains picked on episodes the table does not use.

It writes ``<out>/table.md`` (ours: mean +/- std over the episodes of every seed, the spread of the seeds' means, and for
navigation the overlap pair-steps per episode; the paper's numbers in the same cells), ``table.json`` and
``scalability.png`` (one panel per scenario).
"""

from __future__ import annotations

import json
import shutil
import statistics
import sys
import time
from collections import Counter
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TextIO

from agents.scheduler import run_jobs
from configuration import ConfigError, bounds, choices, from_mapping, project_path, to_mapping
from configuration.machine import describe_machine
from configuration.progress import Progress
from configuration.provenance import ProvenanceClock
from configuration.toml_files import parse_toml

TABLE_SCENARIOS = ("reverse_transport", "sampling", "navigation")
TABLE_KINDS = ("phmarl", "mlp", "msa", "gsa")
FIXED_TEAM_KINDS = ("mlp", "msa")
"""Architectures whose weights depend on the team size: evaluated at their training size only."""
PAPER_TABLE: dict[tuple[str, str], tuple[float, float]] = {
    ("reverse_transport", "phmarl"): (213, 21), ("sampling", "phmarl"): (161, 41), ("navigation", "phmarl"): (-53, 101),
    ("reverse_transport", "mlp"): (64, 38), ("sampling", "mlp"): (73, 25), ("navigation", "mlp"): (-280, 98),
    ("reverse_transport", "msa"): (57, 43), ("sampling", "msa"): (82, 32), ("navigation", "msa"): (-353, 99),
    ("reverse_transport", "gsa"): (90, 49), ("sampling", "gsa"): (89, 38), ("navigation", "gsa"): (-204, 87),
}
"""Table converge_R of the paper: R-bar mean and std over 10 episodes, n = 4."""
HOW_OURS_RELATE = {
    "reverse_transport": "VMAS 1.5.2's reverse_transport with the paper's box mass 1 kg, stepped with 5 substeps and "
                         "collision force 500 (1.2.6, the paper's: 1 and 100); shared reward 100 x the box's approach "
                         "to its goal, plus 10 on reaching it (world/scenarios/reverse_transport.py)",
    "sampling": "VMAS 1.5.2's sampling (3 Gaussians on a 40 x 40 grid, 12-ray LiDAR), 1000 steps (Appendix B); shared "
                "reward of the cells sampled for the first time (world/scenarios/sampling.py)",
    "navigation": "VMAS simple_spread with the 1.2.6 per-robot reward and -5 per overlap (the paper's definition), 400 "
                  "steps; the paper's -53 was not reproduced from the authors' code under any reward definition "
                  "(REFERENCE.md section 1)",
}
PD_STIFFNESSES_N_PER_M = (0.25, 0.5, 1.0, 2.0, 4.0)
"""The PD baseline's k_p candidates (critical damping); the best R-bar at n = 4 on the tuning episodes is used."""
SEPARATIONS_J_PER_M2_M = tuple((gain, distance) for gain in (2.0, 5.0, 10.0) for distance in (0.3, 0.35, 0.4))
"""PD + separation's (k_s, d_s) candidates, J/m^2 and m, on the PD's picked k_p: the hand-set separation energy
k_s max(0, d_s - d)^2 of every pair within r_comm (robots of radius 0.15 m touch at d = 0.3 m); the best R-bar at
n = 4 on the tuning episodes is used."""
TUNING_SEED_OFFSET = 1_000_000
"""The baselines' gains are picked on episodes of eval_seed + this, which the table does not use."""
TRAINING_RECORD = "training.json"
"""Beside a shipped training's weights: how it trained (steps, updates, minutes, why it stopped, its budgets, the
machine it finished on), which the table reports for shipped and trained cells alike."""


@dataclass(frozen=True)
class ConvergeStudy:
    name: str = "converge_table"
    scenarios: tuple[str, ...] = field(default=TABLE_SCENARIOS, metadata=choices(*TABLE_SCENARIOS, min_length=1))
    kinds: tuple[str, ...] = field(default=TABLE_KINDS, metadata=choices(*TABLE_KINDS, min_length=1))
    seeds: tuple[int, ...] = field(default=(0, 1, 2), metadata=bounds(0, 2**31 - 1, min_length=1))
    """Training seeds (``run.seed`` of each training)."""
    episodes: int = field(default=10, metadata=bounds(1, 10_000))
    """Evaluation episodes per network and team size (the paper: 10)."""
    eval_seed: int = field(default=20_251_212, metadata=bounds(0, 2**31 - 1))
    """Seeds the evaluation episodes (eval_seed + n at team size n, as ``phmarl eval``)."""
    team_sizes: tuple[int, ...] = field(default=(2, 4, 8, 12, 16), metadata=bounds(1, 64, min_length=1))
    """The scalability figure's team sizes."""
    episode_steps: int | None = field(default=None, metadata=bounds(1, 100_000))
    """Time limit of the evaluation episodes, the trainings' own included, which then have at most ``episodes`` (tiny
    runs); None: each scenario's (the paper's 400)."""
    recipes: str = "experiments/train/converge"
    """Folder of the recipes, ``<scenario>_<kind>.toml``."""
    checkpoints: str = "checkpoints/converge"
    """Folder of shipped trainings, ``<scenario>_<kind>_seed<k>``, taken instead of training when the recipe matches;
    empty: train every one."""
    total_steps: int | None = field(default=None, metadata=bounds(1, None))
    """Overrides every recipe's ``sac.total_steps`` (tiny runs; None: the recipes')."""
    max_minutes: float | None = field(default=None, metadata=bounds(0.0, None))
    """Overrides every recipe's ``run.max_minutes``."""
    compile: bool | None = None
    """Overrides every recipe's ``run.compile``."""
    workers: int = field(default=1, metadata=bounds(1, 64))
    """Trainings at once here (each uses its recipe's ``run.threads``)."""
    scheduler: str = ""
    """A Dask scheduler's address (``tcp://host:8786``): its workers run the trainings. Empty: here."""


@dataclass(frozen=True)
class Training:
    scenario: str
    kind: str
    seed: int

    @property
    def key(self) -> str:
        return f"{self.scenario}_{self.kind}_seed{self.seed}"


def load_study(path: Path | None) -> tuple[ConvergeStudy, str | None]:
    if path is None:
        return ConvergeStudy(), None
    text = project_path(path).read_text()
    return from_mapping(ConvergeStudy, parse_toml(text, path)), text


def recipe(study: ConvergeStudy, training: Training):
    """The TrainConfig of one training: its recipe with the training's seed and the study's overrides."""
    from training.training_config import TrainConfig

    path = project_path(Path(study.recipes) / f"{training.scenario}_{training.kind}.toml")
    if not path.is_file():
        raise ConfigError(f"recipes: no recipe {path} for {training.scenario} x {training.kind}")
    config = from_mapping(TrainConfig, parse_toml(path.read_text(), path))
    if (config.scenario.name, config.architecture.kind) != (training.scenario, training.kind):
        raise ConfigError(f"{path}: trains {config.architecture.kind} on {config.scenario.name}, not "
                          f"{training.kind} on {training.scenario}")
    sac = config.sac if study.total_steps is None else replace(config.sac, total_steps=study.total_steps)
    run = replace(config.run, seed=training.seed)
    if study.max_minutes is not None:
        run = replace(run, max_minutes=study.max_minutes)
    if study.compile is not None:
        run = replace(run, compile=study.compile)
    if study.total_steps is not None:
        run = replace(run, eval_interval=min(run.eval_interval, study.total_steps))
    if study.episode_steps is not None:  # a tiny run: the trainings' own evaluations as short as the table's
        run = replace(run, eval_episode_steps=study.episode_steps, eval_episodes=min(run.eval_episodes, study.episodes))
    return replace(config, sac=sac, run=run)


def shipped_checkpoint(study: ConvergeStudy, training: Training) -> Path | None:
    """The shipped checkpoint of ``training`` when one was trained by the same recipe (learning part and seed)."""
    from training.loop import json_mapping, learning_part, recorded_config

    if not study.checkpoints:
        return None
    folder = project_path(Path(study.checkpoints) / training.key)
    record = folder / "checkpoint.json"
    if not record.is_file():
        return None
    trained = json.loads(record.read_text()).get("config", {}).get("train")
    wanted = json_mapping(recipe(study, training))
    return folder if trained is not None and learning_part(recorded_config(trained)) == learning_part(wanted) else None


def ship_trainings(study: ConvergeStudy, out_dir: Path) -> list[Path]:
    """Copies every finished training of ``out_dir`` that is not shipped yet into the study's ``checkpoints`` folder,
    ``<scenario>_<kind>_seed<k>/``, with its final weights and a model card (``card.toml``): what
    ``shipped_checkpoint`` takes instead of training again. Returns the folders written."""
    if not study.checkpoints:
        raise ConfigError("checkpoints: empty, so there is no folder to ship the trainings to")
    written = []
    for training in (Training(s, k, seed) for s in study.scenarios for k in study.kinds for seed in study.seeds):
        record = Path(out_dir) / "train" / f"{training.key}.json"
        if not record.is_file() or shipped_checkpoint(study, training) is not None:
            continue
        summary = json.loads(record.read_text())
        folder = project_path(study.checkpoints) / training.key
        folder.mkdir(parents=True, exist_ok=True)
        for name in ("weights.npz", "checkpoint.json"):
            shutil.copyfile(Path(summary["checkpoint"]) / name, folder / name)
        record = {key: value for key, value in summary.items() if key != "checkpoint"}
        (folder / TRAINING_RECORD).write_text(json.dumps({"machine": describe_machine(), **record,
                                                          "shipped": time.strftime("%Y-%m-%d")}, indent=2) + "\n")
        card = {"role": "comparison",
                "purpose": f"Table converge_R: {training.kind} on {training.scenario}, training seed {training.seed}; "
                           f"phmarl reproduce converge-table takes it instead of training it again.",
                "recipe": [f"{study.recipes}/{training.scenario}_{training.kind}.toml"],
                "trained": f"{summary['steps']} steps, {summary['updates']} updates in {summary['wall_minutes']:.1f} "
                           f"minutes ({summary['stopped_because']}); shipped from {describe_machine()}, "
                           f"{time.strftime('%Y-%m-%d')}.",
                "deployment": "None: evaluated in VMAS as trained, at n = 4 and the scalability figure's team sizes.",
                "evaluation": "phmarl reproduce converge-table: its table.json and table.md (docs/reproduce.md)."}
        (folder / "card.toml").write_text("".join(f"{key} = {json.dumps(value)}\n" for key, value in card.items()))
        written.append(folder)
    return written


def train(study_data: dict, training: Training, folder: str) -> tuple[Training, dict]:
    """One training (resumed when its folder holds an interrupted one): its final checkpoint and how it ended."""
    import torch

    from training.loop import LATEST, Trainer

    torch._dynamo.reset()  # trainings one after another in one process: each compiles its own graphs, and none
    # inherits the last one's (eight of them reach torch.compile's recompile limit, and the rest would run eager)
    study = from_mapping(ConvergeStudy, study_data)
    config = recipe(study, training)
    run_dir = Path(folder) / "train" / training.key
    run_dir.parent.mkdir(parents=True, exist_ok=True)
    with open(run_dir.with_suffix(".log"), "a") as log:
        result = Trainer(config, run_dir, out=log).run()
    return training, {"checkpoint": str(run_dir / "checkpoints" / LATEST), "steps": result.steps,
                      "updates": result.updates, "wall_minutes": result.wall_minutes, "stopped_because": result.stopped_because,
                      "max_minutes": config.run.max_minutes, "total_steps": config.sac.total_steps,
                      "machine": describe_machine()}


def evaluated(checkpoint: Path, scenario: str, sizes: tuple[int, ...], episodes: int, seed: int,
              episode_steps: int | None = None) -> dict[str, dict]:
    """Team size (as a string, as JSON keeps it) -> ``training.evaluation.EvaluationResult`` as a dict, for the sizes
    the checkpoint's kind takes."""
    from controllers.checkpoint import load_checkpoint
    from training.evaluation import evaluate

    loaded = load_checkpoint(checkpoint)
    fixed = loaded.architecture.n_robots
    return {str(n): evaluate(loaded.actor, scenario, n, episodes, seed=seed + n, episode_steps=episode_steps).as_dict()
            for n in sizes if fixed is None or n == fixed}


def classical_baselines(scenario: str, folder: Path, sizes: tuple[int, ...], episodes: int, seed: int,
                        episode_steps: int | None = None) -> list[dict]:
    """PD to each robot's own goal (critical damping), its k_p picked by R-bar at n = 4 on the tuning episodes; then
    PD + separation on that k_p, its (k_s, d_s) picked the same way. Each: label, gains, tuning R-bar, checkpoint and
    the evaluation at ``sizes``."""
    from controllers.checkpoint import load_checkpoint
    from controllers.classical_checkpoint import write_classical_checkpoint
    from training.evaluation import evaluate

    def picked(candidates: dict[str, dict]) -> tuple[str, dict, dict[str, float]]:
        scores = {}
        for name, gains in candidates.items():
            path = write_classical_checkpoint(folder / name, scenario, time_scale=1.0, r_comm_m=None, deployable=False,
                                              **gains)
            result = evaluate(load_checkpoint(path).actor, scenario, 4, episodes, seed=seed + TUNING_SEED_OFFSET + 4,
                              episode_steps=episode_steps)
            scores[name] = result.rbar_mean
        best = max(scores, key=scores.get)
        return best, candidates[best], scores

    pd, pd_gains, pd_scores = picked({f"pd_kp{k:g}": {"goal_stiffness_n_per_m": k} for k in PD_STIFFNESSES_N_PER_M})
    separation, separation_gains, separation_scores = picked({
        f"pd_kp{pd_gains['goal_stiffness_n_per_m']:g}_ks{gain:g}_ds{distance:g}":
            {**pd_gains, "separation_gain": gain, "separation_distance_m": distance}
        for gain, distance in SEPARATIONS_J_PER_M2_M})
    return [{"label": label, **gains, "tuning_rbar": scores, "checkpoint": str(folder / name),
             "results": evaluated(folder / name, scenario, sizes, episodes, seed, episode_steps)}
            for label, name, gains, scores in (("PD to own goal", pd, pd_gains, pd_scores),
                                               ("PD + separation", separation, separation_gains, separation_scores))]


def baseline_gains(baseline: dict) -> str:
    """k_p, and k_s and d_s where the baseline has them, as the table prints them."""
    text = f"k_p {baseline['goal_stiffness_n_per_m']:g} N/m"
    if "separation_gain" in baseline:
        text += f", k_s {baseline['separation_gain']:g} J/m^2, d_s {baseline['separation_distance_m']:g} m"
    return text


def pooled(results: list[dict]) -> tuple[float, float, list[float]]:
    """Mean and std of R-bar over every episode of every seed, and each seed's mean."""
    episodes = [value for result in results for value in result["rbar_episodes"]]
    return statistics.fmean(episodes), statistics.pstdev(episodes), [result["rbar_mean"] for result in results]


def run_converge_table(study: ConvergeStudy, text: str | None, out_dir: Path, out: TextIO = sys.stderr,
                       command: str | None = None) -> dict:
    out_dir = Path(out_dir)
    clock = ProvenanceClock(command or f"phmarl reproduce converge-table {out_dir / 'study.toml'}")
    out_dir.mkdir(parents=True, exist_ok=True)
    if text is not None:
        (out_dir / "study.toml").write_text(text)
    trainings = [Training(s, k, seed) for s in study.scenarios for k in study.kinds for seed in study.seeds]
    for training in trainings:
        recipe(study, training)  # every recipe readable before anything runs
    done: dict[str, dict] = {}
    for training in trainings:
        record = out_dir / "train" / f"{training.key}.json"
        shipped = shipped_checkpoint(study, training)
        if shipped is not None:
            how = shipped / TRAINING_RECORD  # how it trained: steps, minutes, why it stopped, the machine
            done[training.key] = {**(json.loads(how.read_text()) if how.is_file() else {}), "checkpoint": str(shipped),
                                  "shipped": True}
        elif record.is_file():
            done[training.key] = json.loads(record.read_text())
    todo = [t for t in trainings if t.key not in done]
    print(f"{study.name}: {len(trainings)} trainings, {len(trainings) - len(todo)} shipped or done, {len(todo)} to run "
          f"(logs in {out_dir / 'train'}/<training>.log)", file=out, flush=True)
    bar = Progress(len(todo), study.name, "training", stream=out)

    def finished(result: tuple[Training, dict]) -> None:
        training, summary = result
        (out_dir / "train" / f"{training.key}.json").write_text(json.dumps(summary, indent=2) + "\n")
        done[training.key] = summary
        bar.update(1, f"{training.key}: {summary['steps']} steps in {summary['wall_minutes']:.1f} min "
                      f"({summary['stopped_because']})")

    with bar:
        run_jobs(train, [(to_mapping(study), t, str(out_dir)) for t in todo], finished, study.scheduler, study.workers)
    sizes = tuple(sorted({4, *study.team_sizes}))
    evaluations: dict[str, dict] = {}
    for training in trainings:
        print(f"evaluating {training.key} at n = {', '.join(map(str, sizes))}", file=out, flush=True)
        evaluations[training.key] = evaluated(Path(done[training.key]["checkpoint"]), training.scenario, sizes,
                                              study.episodes, study.eval_seed, study.episode_steps)
    baselines = {}
    if "navigation" in study.scenarios:
        print("PD to each robot's own landmark, and PD + separation, on navigation (gains picked on the tuning "
              "episodes)", file=out, flush=True)
        baselines["navigation"] = classical_baselines("navigation", out_dir / "baselines", sizes, study.episodes,
                                                      study.eval_seed, study.episode_steps)
    report = {"study": to_mapping(study), "trainings": done, "evaluations": evaluations, "baselines": baselines,
              "wall_minutes": clock.elapsed_s() / 60, "machine": describe_machine()}
    (out_dir / "table.json").write_text(json.dumps(report, indent=2) + "\n")
    (out_dir / "table.md").write_text(markdown_table(study, report))
    plot_scalability(study, report, out_dir / "scalability.png")
    clock.write(out_dir, trainings=len(trainings), trainings_run=len(todo))
    print(f"wrote {out_dir / 'table.md'}, {out_dir / 'table.json'} and {out_dir / 'scalability.png'}", file=out)
    return report


def _results_at(report: dict, study: ConvergeStudy, scenario: str, kind: str, n: int) -> list[dict]:
    """Every training seed's evaluation of one cell at team size n."""
    return [report["evaluations"][Training(scenario, kind, seed).key][str(n)] for seed in study.seeds]


def markdown_table(study: ConvergeStudy, report: dict) -> str:
    """Table converge_R: ours against the paper's per cell, with how our environments relate to the paper's."""
    header = "| method | " + " | ".join(study.scenarios) + " |"
    lines = [f"# Table converge_R, reproduced ({study.name})", "",
             f"R-bar per robot at n = 4, mean action, {study.episodes} episodes per training seed "
             f"(seeds {', '.join(map(str, study.seeds))}). Ours: mean +/- std over all those episodes, then "
             "[lowest, highest] of the seeds' means" + (", and for navigation the overlap pair-steps per episode"
                                                         if "navigation" in study.scenarios else "") +
             ". Paper: mean +/- std over 10 episodes.", "", header,
             "|---|" + "---|" * len(study.scenarios)]
    for kind in study.kinds:
        cells = []
        for scenario in study.scenarios:
            results = _results_at(report, study, scenario, kind, 4)
            mean, std, means = pooled(results)
            paper_mean, paper_std = PAPER_TABLE[scenario, kind]
            cell = f"**{mean:.0f} +/- {std:.0f}** [{min(means):.0f}, {max(means):.0f}]"
            if scenario == "navigation":
                cell += f", {statistics.fmean(r['overlap_pair_steps'] for r in results):.1f} overlaps"
            cells.append(f"{cell}; paper {paper_mean:.0f} +/- {paper_std:.0f}")
        lines.append(f"| {kind} | " + " | ".join(cells) + " |")
    for scenario, baselines in report["baselines"].items():
        for baseline in baselines:
            result = baseline["results"]["4"]
            cells = [f"{result['rbar_mean']:.0f} +/- {result['rbar_std']:.0f}, {result['overlap_pair_steps']:.1f} "
                     f"overlaps ({baseline_gains(baseline)})" if s == scenario else "-" for s in study.scenarios]
            lines.append(f"| {baseline['label']} | " + " | ".join(cells) + " |")
    lines += ["", "How our scenarios relate to the paper's:"]
    lines += [f"- {scenario}: {HOW_OURS_RELATE[scenario]}." for scenario in study.scenarios]
    lines += ["", trainings_text(report), ""]
    return "\n".join(lines)


def trainings_text(report: dict) -> str:
    """How the table's trainings ran: how many here and shipped, their minutes, how each stopped, on which machines."""
    trainings = report["trainings"].values()
    here = sum(1 for t in trainings if not t.get("shipped"))
    timed = [t for t in trainings if "wall_minutes" in t]
    text = f"Trainings: {len(report['trainings'])}, {here} run here and {len(report['trainings']) - here} shipped"
    if timed:
        minutes = [t["wall_minutes"] for t in timed]
        stopped = ", ".join(f"{count} {why}" for why, count in
                            sorted(Counter(t["stopped_because"] for t in timed).items()))
        text += (f"; {len(timed)} of them timed: {sum(minutes):.1f} minutes in all, {min(minutes):.1f}-{max(minutes):.1f} "
                 f"each ({stopped})")
        cut = [t for t in timed if t["stopped_because"].startswith("max_minutes")]  # stopped by the budget itself: the
        # seconds past it are the last evaluation and checkpoint, which the training makes once its time is up
        within = [t for t in timed if t["wall_minutes"] <= t.get("max_minutes", float("inf")) or t in cut]
        budgets = sorted({t["max_minutes"] for t in timed if "max_minutes" in t})
        if budgets:
            text += f", {len(within)} within their {', '.join(f'{b:g}' for b in budgets)}-minute budget"
            if cut:
                text += f" ({len(cut)} of them stopped by it, then evaluated and saved)"
        machines = sorted({t["machine"] for t in timed if "machine" in t})
        if machines:
            text += "; trained on " + " and ".join(machines)
    return text + f". Evaluated on {report['machine']}."


def plot_scalability(study: ConvergeStudy, report: dict, path: Path) -> None:
    """Fig. scalability_results_ablation: R-bar against team size, one panel per scenario, mean and std over the
    episodes of every seed; MLP and MSA at their training size only (a single point, as they cannot take another)."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot

    figure, axes = pyplot.subplots(1, len(study.scenarios), figsize=(4.5 * len(study.scenarios), 3.6), squeeze=False)
    for axis, scenario in zip(axes[0], study.scenarios):
        for kind in study.kinds:
            sizes = [n for n in study.team_sizes
                     if all(str(n) in report["evaluations"][Training(scenario, kind, s).key] for s in study.seeds)]
            stats = [pooled(_results_at(report, study, scenario, kind, n))[:2] for n in sizes]
            label = kind + (" (its training size only)" if kind in FIXED_TEAM_KINDS else "")
            axis.errorbar(sizes, [m for m, _ in stats], yerr=[s for _, s in stats], marker="o", capsize=3, label=label)
        for baseline, colour in zip(report["baselines"].get(scenario, []), ("black", "dimgrey")):
            sizes = [n for n in study.team_sizes if str(n) in baseline["results"]]
            values = [baseline["results"][str(n)] for n in sizes]
            axis.errorbar(sizes, [v["rbar_mean"] for v in values], yerr=[v["rbar_std"] for v in values], marker="s",
                          capsize=3, linestyle="--", color=colour, label=baseline["label"])
        axis.set_title(scenario)
        axis.set_xlabel("robots")
        axis.set_ylabel("R-bar per robot")
        axis.grid(alpha=0.3)
        axis.legend(fontsize=7)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    pyplot.close(figure)

