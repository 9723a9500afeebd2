"""How the robots that never settle end a run: stuck in place, held by the certificate, beside another robot, at a wall or
alone, or still moving.

"Robots never settled" (agents/metrics.py) says how many robots missed their goals, not why. A robot that never
settled is **stuck** when its centre moved less than STUCK_DISPLACEMENT_M, net, over the run's last STUCK_WINDOW_S (it
may jitter in place), and is **stuck beside a robot** when another robot's centre is within BESIDE_M of its own at the
end: a robot held off its goal by a neighbour in its way, often one resting on its own goal, which a potential field
without a way around leaves there for good (docs/findings/keeping-apart.md, "The point the candidate observes, not
its messages", where the robots that never settle end).
A stuck robot with no robot beside it is **stuck at a wall** when its centre is within AT_WALL_M of the arena's walls:
a unicycle pressed into a wall at a slant is held there by friction, where VMAS's walls (which clamp the centre and
keep the rest of its move) let a trained robot slide along them (docs/findings/keeping-apart.md, "Knots of robots in
transit", the replay of a robot pinned against the wall).
A stuck robot is **held by the certificate** when, at the end, the barrier certificate has held it
(controllers/robot_runtime.BarrierRecord: its command asked to move and got at most a quarter of it) for HELD_FOR_S
since it last moved as asked: a deadlock of the certificate, not of the policy, whose command still drives it on. Where
no certificate ran, or nothing says how long it held each robot, no robot is.
A robot that never settled and is not stuck is still on its way, or circling its goal.
"""

from __future__ import annotations

import numpy as np

from world.gternal import ARENA_HALF_EXTENT_M, ROBOT_RADIUS_M

STUCK_WINDOW_S = 10.0
"""The end of the run over which a stuck robot's net displacement is taken (the whole run if shorter)."""
STUCK_DISPLACEMENT_M = 0.05
"""A robot that moved less than this, net, over the last STUCK_WINDOW_S is stuck (two thirds of the goal radius)."""
BESIDE_M = 0.3
"""Centre to centre: two GTernals 0.11 m in radius with 0.08 m between them."""
AT_WALL_M = ROBOT_RADIUS_M + 0.045
"""Centre to the arena's nearest wall: a GTernal 0.055 m in radius touching it, with room for a heading at a slant."""
HELD_FOR_S = STUCK_WINDOW_S / 2
"""A stuck robot the certificate has held this long at the end (ticks of held command, since it last moved freely) is
held by the certificate."""
ENDS = ("settled", "held_by_the_certificate", "stuck_beside_a_robot", "stuck_at_a_wall", "stuck_alone", "moving")
"""How a robot ends a run, the first that holds: it settled on its goal (it has a time to goal); it never settled, is
stuck and held by the certificate; stuck with another robot within BESIDE_M; stuck within AT_WALL_M of a wall; stuck
with neither; it never settled and still moves."""
STUCK_KEYS = ("robots_stuck_beside_a_robot", "robots_stuck_alone", "robots_held_by_the_certificate",
              "robots_stuck_at_a_wall")
"""The team metrics' keys: how many robots of the run ended stuck, beside a robot, alone, held by the certificate and at
a wall (the last added after the others, so that the older columns keep their places)."""


def robot_ends(poses: np.ndarray, settled: np.ndarray, control_period_s: float,
               held_s: np.ndarray | None = None) -> list[str]:
    """poses (T + 1, n, 3) from the start, ``settled`` (n,) bool (the robot has a time to goal), ``held_s`` (n,) how long
    the certificate had held each robot at the end (None: no certificate ran) -> each robot's end, one of ``ENDS``."""
    poses = np.asarray(poses, dtype=float)
    window = min(poses.shape[0] - 1, max(1, round(STUCK_WINDOW_S / control_period_s)))
    final = poses[-1, :, :2]
    net = np.linalg.norm(final - poses[-1 - window, :, :2], axis=-1)
    apart = np.linalg.norm(final[:, None] - final[None], axis=-1)
    np.fill_diagonal(apart, np.inf)
    beside = (apart < BESIDE_M).any(axis=1)
    at_wall = (np.asarray(ARENA_HALF_EXTENT_M) - np.abs(final)).min(axis=-1) < AT_WALL_M
    held = np.zeros(poses.shape[1], dtype=bool) if held_s is None else np.asarray(held_s, dtype=float) >= HELD_FOR_S
    return ["settled" if settled[i] else "moving" if net[i] >= STUCK_DISPLACEMENT_M
            else "held_by_the_certificate" if held[i] else "stuck_beside_a_robot" if beside[i]
            else "stuck_at_a_wall" if at_wall[i] else "stuck_alone"
            for i in range(poses.shape[1])]


def stuck_counts(ends: list[str]) -> dict[str, int]:
    """The team metrics of ``STUCK_KEYS`` from the robots' ends."""
    return {key: ends.count(key.removeprefix("robots_")) for key in STUCK_KEYS}
