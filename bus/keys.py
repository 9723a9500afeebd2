"""Every key expression of a run, in one place.

    phmarl/<run>/world/tick           world -> all: tick index, time, poses, velocities, goals, alive
    phmarl/<run>/world/report         world -> all: accounting (each tick) and the final report
    phmarl/<run>/robot/<i>/r1         robot i, round 1: its state x^i
    phmarl/<run>/robot/<i>/r2         robot i, round 2: {dH^i/dx^j, Z^R_ij, Z^J_ij} for each neighbour j
    phmarl/<run>/robot/<i>/r3         robot i, round 3: dH/dx^i
    phmarl/<run>/robot/<i>/cmd        robot i -> world: unicycle command (v, w) for a tick
    phmarl/<run>/robot/<i>/links      robot i's impairment decisions on its receiving end (link reports)
    phmarl/<run>/alive/<role>/<i>     liveliness tokens (role: world, robot, recorder)
    phmarl/<run>/ping                 the run's router answers queries here (round trips, bus/results.py)
    phmarl/<run>/owner/end            the run's owner (its router) -> the recorder: every member has stopped
    phmarl-results/<run>/<member>     member -> the run's owner: its result at the end (bus/results.py)

A run name is the namespace: two experiments with different run names on one machine never hear
each other. Run names are restricted to [A-Za-z0-9_-] so that they cannot widen an expression.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

ROOT = "phmarl"
RESULTS_ROOT = "phmarl-results"
"""Results live outside the run's prefix: they are for the run's owner, not for the recorder or the agents."""
ROUNDS = (1, 2, 3)
RUN_NAME = re.compile(r"^[A-Za-z0-9_-]{1,64}$")


def check_run_name(run: str) -> str:
    if not RUN_NAME.match(run):
        raise ValueError(f"run: {run!r} must be 1-64 characters of A-Z, a-z, 0-9, '_' or '-'")
    return run


@dataclass(frozen=True)
class RunKeys:
    run: str

    def __post_init__(self) -> None:
        check_run_name(self.run)

    @property
    def prefix(self) -> str:
        return f"{ROOT}/{self.run}"

    @property
    def everything(self) -> str:
        return f"{self.prefix}/**"

    @property
    def world_tick(self) -> str:
        return f"{self.prefix}/world/tick"

    @property
    def world_report(self) -> str:
        return f"{self.prefix}/world/report"

    def robot_round(self, robot: int, round_index: int) -> str:
        if round_index not in ROUNDS:
            raise ValueError(f"round must be one of {ROUNDS}, got {round_index}")
        return f"{self.prefix}/robot/{int(robot)}/r{round_index}"

    def all_robots_round(self, round_index: int) -> str:
        if round_index not in ROUNDS:
            raise ValueError(f"round must be one of {ROUNDS}, got {round_index}")
        return f"{self.prefix}/robot/*/r{round_index}"

    def command(self, robot: int) -> str:
        return f"{self.prefix}/robot/{int(robot)}/cmd"

    @property
    def all_commands(self) -> str:
        return f"{self.prefix}/robot/*/cmd"

    def robot_links(self, robot: int) -> str:
        """Robot ``robot``'s link reports: the decisions of its own receiving end (the key says whose they are)."""
        return f"{self.prefix}/robot/{int(robot)}/links"

    def liveliness(self, role: str, index: int = 0) -> str:
        if role not in ("world", "robot", "recorder"):
            raise ValueError(f"liveliness role must be world, robot or recorder, got {role!r}")
        return f"{self.prefix}/alive/{role}/{int(index)}"

    def all_liveliness(self, role: str = "*") -> str:
        return f"{self.prefix}/alive/{role}/*"

    @property
    def ping(self) -> str:
        return f"{self.prefix}/ping"

    @property
    def owner_end(self) -> str:
        """The run's owner puts one sample here once every member has stopped: whatever the members sent is ahead of
        it in the router's queue to the recorder (no member may publish here: bus/access.py)."""
        return f"{self.prefix}/owner/end"

    def result(self, member: str) -> str:
        """Where ``member`` (world, recorder, robot<i>) leaves its result for the run's owner."""
        if not re.match(r"^(world|recorder|robot\d+)$", member):
            raise ValueError(f"member must be world, recorder or robot<i>, got {member!r}")
        return f"{RESULTS_ROOT}/{self.run}/{member}"

    @property
    def all_results(self) -> str:
        return f"{RESULTS_ROOT}/{self.run}/*"


def robot_of(key: str) -> int | None:
    """The robot index in a robot key (``.../robot/<i>/...``), or None."""
    match = re.search(r"/robot/(\d+)/", key)
    return int(match.group(1)) if match else None
