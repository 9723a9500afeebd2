"""The head-on crossing: four robots of the shipped navigation policy cross the arena's centre at once, in pairs."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CROSSING = """
checkpoint = "{checkpoint}"
robots = 4
profile = "perfect"
barrier_certificate = {barrier}
[world]
backend = "kinematic"
ticks = 300
starts = [-0.6, 0.0, 0.0, 0.6, 0.02, 3.1416, 0.02, -0.6, 1.5708, -0.02, 0.6, -1.5708]
goals = [0.6, 0.0, -0.6, 0.0, 0.0, 0.6, 0.0, -0.6]
"""


def write_crossing(path: Path, barrier_certificate: bool) -> Path:
    """The crossing as an experiment file at ``path`` (kinematic world, 300 ticks, perfect messages)."""
    path.write_text(CROSSING.format(checkpoint=ROOT / "checkpoints" / "robotarium_navigation",
                                    barrier="true" if barrier_certificate else "false"))
    return path
