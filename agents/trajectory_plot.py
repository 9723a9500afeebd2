"""The trajectory plot of a co-simulation, in the style of the paper's Robotarium figures.

Paths of the robot centres (one colour each), starts (circles), goals (crosses), final poses
(arrows), the arena, and the links of the last reported tick coloured by fate.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from bus import codec
from bus.foxglove import LINK_COLOURS


def plot_trajectories(poses: np.ndarray, goals: np.ndarray, path: Path, title: str,
                      last_links: np.ndarray | None = None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot

    figure, axis = pyplot.subplots(figsize=(8, 5.2))
    axis.add_patch(pyplot.Rectangle((-1.6, -1.0), 3.2, 2.0, fill=False, linewidth=1.5, color="black"))
    colours = pyplot.cm.tab20(np.linspace(0, 1, max(poses.shape[1], 2)))
    if last_links is not None:
        for decision in last_links:
            fate = codec.FATES[int(decision["fate"])]
            a, b = poses[-1, int(decision["sender"]), :2], poses[-1, int(decision["receiver"]), :2]
            axis.plot([a[0], b[0]], [a[1], b[1]], color=LINK_COLOURS.get(fate, (0.5, 0.5, 0.5, 1))[:3], linewidth=0.8,
                      alpha=0.7, zorder=1)
    for i in range(poses.shape[1]):
        axis.plot(poses[:, i, 0], poses[:, i, 1], color=colours[i], linewidth=1.4, zorder=2)
        axis.plot(*poses[0, i, :2], "o", color=colours[i], markersize=6, fillstyle="none")
        axis.plot(*goals[i], "x", color=colours[i], markersize=8, markeredgewidth=2)
        x, y, theta = poses[-1, i]
        axis.arrow(x, y, 0.06 * np.cos(theta), 0.06 * np.sin(theta), width=0.012, color=colours[i], zorder=3)
    handles = [pyplot.Line2D([], [], color=c[:3], label=f) for f, c in LINK_COLOURS.items()]
    axis.legend(handles=handles, title="links (last tick)", loc="upper right", fontsize=7, title_fontsize=7)
    axis.set_xlim(-1.7, 1.7)
    axis.set_ylim(-1.1, 1.1)
    axis.set_aspect("equal")
    axis.set_xlabel("x (m)")
    axis.set_ylabel("y (m)")
    axis.set_title(title)
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    pyplot.close(figure)
