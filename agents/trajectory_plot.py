"""The trajectory plot of a co-simulation, in the style of the paper's Robotarium figures.

Each robot has its colour, with its id written at its start: its path, its start (circle), its goal
(cross) and its final heading (arrow). The links of the last reported tick are drawn dashed, coloured by fate.
The legend, outside the arena on the right, explains the marks, names only the link fates drawn and,
for up to 20 robots, the colour of each robot.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from bus import codec
from bus.foxglove import LINK_COLOURS

LEGEND_ROBOTS_UP_TO = 20


def plot_trajectories(poses: np.ndarray, goals: np.ndarray, path: Path, title: str,
                      last_links: np.ndarray | None = None) -> None:
    """``poses`` (T, n, 3), ``goals`` (n, 2); ``last_links``: the LINK_DECISION records of the last reported tick."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot
    from matplotlib.lines import Line2D

    robots = poses.shape[1]
    figure, axis = pyplot.subplots(figsize=(10, 5.2))
    axis.add_patch(pyplot.Rectangle((-1.6, -1.0), 3.2, 2.0, fill=False, linewidth=1.5, color="black"))
    colours = pyplot.cm.tab20(np.arange(robots) % 20) if robots <= 20 else pyplot.cm.turbo(np.linspace(0, 1, robots))
    drawn_fates: list[str] = []
    for decision in [] if last_links is None else last_links:
        fate = codec.FATES.get(int(decision["fate"]))
        sender, receiver = int(decision["sender"]), int(decision["receiver"])
        if fate not in LINK_COLOURS or max(sender, receiver) >= robots:
            continue
        a, b = poses[-1, sender, :2], poses[-1, receiver, :2]
        axis.plot([a[0], b[0]], [a[1], b[1]], color=LINK_COLOURS[fate][:3], linewidth=1.0, linestyle="--", alpha=0.8,
                  zorder=1)
        if fate not in drawn_fates:
            drawn_fates.append(fate)
    for i in range(robots):
        axis.plot(poses[:, i, 0], poses[:, i, 1], color=colours[i], linewidth=1.4, zorder=2)
        axis.plot(*poses[0, i, :2], "o", color=colours[i], markersize=7, fillstyle="none", zorder=3)
        axis.annotate(str(i), poses[0, i, :2], textcoords="offset points", xytext=(5, 5), fontsize=7, color=colours[i])
        axis.plot(*goals[i], "x", color=colours[i], markersize=8, markeredgewidth=2, zorder=3)
        x, y, theta = poses[-1, i]
        axis.arrow(x, y, 0.06 * np.cos(theta), 0.06 * np.sin(theta), width=0.012, color=colours[i], zorder=4)
    grey = "0.3"
    marks = [Line2D([], [], marker="o", color=grey, fillstyle="none", linestyle="none", label="start (id beside it)"),
             Line2D([], [], marker="x", color=grey, markeredgewidth=2, linestyle="none", label="goal"),
             Line2D([], [], marker=">", color=grey, linestyle="none", label="final pose and heading"),
             Line2D([], [], color=grey, linewidth=1.4, label="path")]
    marks += [Line2D([], [], color=LINK_COLOURS[fate][:3], linewidth=1.2, linestyle="--", label=f"link, last tick: {fate}")
              for fate in drawn_fates]
    legend = axis.legend(handles=marks, loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=7, title="marks",
                         title_fontsize=8, frameon=False)
    legends = [legend]
    if robots <= LEGEND_ROBOTS_UP_TO:
        axis.add_artist(legend)
        legends.append(axis.legend(handles=[Line2D([], [], color=colours[i], linewidth=2, label=f"robot {i}") for i in range(robots)],
                    loc="lower left", bbox_to_anchor=(1.02, 0.0), fontsize=7, ncol=2 if robots > 10 else 1,
                    title="robots", title_fontsize=8, frameon=False))
    axis.set_xlim(-1.7, 1.7)
    axis.set_ylim(-1.1, 1.1)
    axis.set_aspect("equal")
    axis.set_xlabel("x (m)")
    axis.set_ylabel("y (m)")
    axis.set_title(title)
    figure.tight_layout()
    figure.savefig(path, dpi=120, bbox_inches="tight", bbox_extra_artists=legends)
    pyplot.close(figure)
