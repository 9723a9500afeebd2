"""What a researcher touches: the CLI's help and version, progress outside a terminal, TensorBoard, the plots."""

from __future__ import annotations

import argparse
import io
import os
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest

from agents.cli import build_parser
from configuration.progress import Progress, configure_logging

ROOT = Path(__file__).resolve().parents[1]


def subcommands() -> dict[str, argparse.ArgumentParser]:
    action = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def test_every_subcommand_is_listed():
    assert set(subcommands()) == {"rollout", "train", "eval", "transfer", "cosim", "host", "bus-credentials", "ros2-driver",
                                  "replay", "sweep", "rank", "reproduce", "report", "export", "rehearse", "classical", "checkpoints"}


def test_the_readmes_tour_names_every_subcommand_and_links_a_page_that_exists():
    readme = (ROOT / "README.md").read_text()
    tour = readme[readme.index("## A tour of the commands"):readme.index("## Layout")]
    rows = [line for line in tour.splitlines() if line.startswith("| `")]
    for name in subcommands():
        assert any(row.startswith(f"| `phmarl {name}") for row in rows), f"phmarl {name} is not in the README's tour"
    for row in rows:
        link = row.rsplit("](", 1)[1].split(")", 1)[0].split("#")[0]
        assert (ROOT / link).is_file(), f"{row[:40]}...: {link} does not exist"


@pytest.mark.parametrize("name", sorted(subcommands()))
def test_every_option_of_every_subcommand_has_a_help_line_and_its_default(name):
    parser = subcommands()[name]
    text = " ".join(parser.format_help().split())
    for action in parser._actions:
        if isinstance(action, argparse._HelpAction):
            continue
        assert action.help, f"{name} {action.dest}: no help"
        if action.option_strings and not action.required:
            assert " ".join(f"{action.help} (default: {action.default})".split()) in text, f"{name} {action.dest}"
    assert "examples:" in text


def test_train_examples_name_shipped_recipes():
    text = subcommands()["train"].format_help()
    for recipe in ("experiments/train/navigation.toml", "experiments/train/robotarium_learned_heard_pairs.toml",
                   "experiments/train/navigation_for_robotarium.toml"):
        assert recipe in text and (ROOT / recipe).is_file()


def test_version_comes_from_the_package_metadata():
    done = subprocess.run([sys.executable, "-m", "agents.cli", "--version"], capture_output=True, text=True, timeout=60,
                          cwd=ROOT)
    assert done.returncode == 0 and done.stdout.strip() == f"phmarl {metadata.version('phmarl-testbed')}"


def test_an_error_is_one_line(tmp_path):
    done = subprocess.run([sys.executable, "-m", "agents.cli", "rehearse", str(tmp_path)], capture_output=True,
                          text=True, timeout=60, cwd=ROOT)
    assert done.returncode == 2 and done.stderr.count("\n") == 1 and "no main.py" in done.stderr


def test_progress_outside_a_terminal_writes_a_line_every_interval_with_rate_and_time_left():
    stream = io.StringIO()
    configure_logging()
    with Progress(100, "work", "item", stream=stream, interval_s=0.0) as bar:
        for i in range(1, 51):
            bar.update_to(i, "note")
    lines = stream.getvalue().splitlines()
    assert len(lines) == 50 and lines[-1].startswith("work: 50/100 item (50%, ")
    assert "item/s" in lines[-1] and "left" in lines[-1] and lines[-1].endswith("| note")


def test_progress_on_a_pipe_nobody_reads_falls_silent_and_sends_its_stream_to_dev_null():
    read_end, write_end = os.pipe()
    os.close(read_end)
    stream = os.fdopen(write_end, "w")
    try:
        configure_logging()
        with Progress(10, "work", "item", stream=stream, interval_s=0.0) as bar:
            for i in range(1, 11):
                bar.update_to(i)
            bar.write("a result")
            assert bar.silent
        print("after the progress", file=stream, flush=True)  # no BrokenPipeError: the descriptor is /dev/null's now
        assert os.path.samefile(f"/proc/self/fd/{write_end}", os.devnull)
    finally:
        stream.close()


def test_quiet_silences_progress():
    stream = io.StringIO()
    configure_logging(quiet=True)
    try:
        with Progress(10, "work", "item", stream=stream, interval_s=0.0) as bar:
            bar.update_to(5)
    finally:
        configure_logging()
    assert stream.getvalue() == ""


def test_training_writes_tensorboard_event_files_beside_its_csv(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    from tests.test_training_run import tiny_config
    from training.loop import Trainer

    Trainer(tiny_config(), tmp_path, out=io.StringIO()).run()
    events = EventAccumulator(str(tmp_path / "tensorboard"))
    events.Reload()
    tags = set(events.Tags()["scalars"])
    assert {"train/critic_loss", "train/alpha", "eval/rbar_mean"} <= tags
    assert [e.step for e in events.Scalars("eval/rbar_mean")] == [20, 40]


def test_trajectory_plot_names_the_robots_and_only_the_link_fates_drawn(tmp_path, monkeypatch):
    from matplotlib.axes import Axes

    from agents import trajectory_plot
    from bus import codec

    legends = []
    original = Axes.legend

    def keep(self, *args, **kwargs):
        legend = original(self, *args, **kwargs)
        legends.append([text.get_text() for text in legend.get_texts()])
        return legend

    monkeypatch.setattr(Axes, "legend", keep)
    poses = np.zeros((5, 3, 3))
    poses[:, :, 0] = np.linspace(-1, 1, 3)
    links = np.array([(0, 1, 1, codec.FATE_CODES["dropped"], 0, 0)], dtype=codec.LINK_DECISION)
    trajectory_plot.plot_trajectories(poses, np.zeros((3, 2)), tmp_path / "t.png", "three", links)
    marks, robots = legends
    assert [m for m in marks if m.startswith("link")] == ["link, last tick: dropped"]
    assert "start (id beside it)" in marks and "goal" in marks and "final pose and heading" in marks
    assert robots == ["robot 0", "robot 1", "robot 2"]
    assert (tmp_path / "t.png").stat().st_size > 10_000
