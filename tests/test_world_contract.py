"""The world contract on the bus, against both backends: the same suite for PyBullet and kinematics."""

from __future__ import annotations

import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

from bus import codec
from bus.inbox import Inbox, Slot
from bus.keys import RunKeys
from bus.session import client_config, declare_publisher, open_session
from configuration import ConfigError, from_mapping
from world.contract import WorldConfig
from world.server import WorldServer

ROOT = Path(__file__).resolve().parents[1]
BACKENDS = ("kinematic", "pybullet")
STARTS = (-0.5, 0.0, 0.0, 0.5, 0.3, np.pi / 2)
GOALS = (0.5, 0.0, -0.5, 0.3)


class FakeRobot(threading.Thread):
    """A robot process stand-in: answers each tick with a fixed command, until it is told to die or to go silent."""

    def __init__(self, endpoint: str, run: str, robot: int, command: tuple[float, float], die_at: int | None = None,
                 silent_from: int | None = None):
        super().__init__(daemon=True)
        self.endpoint, self.run_name, self.robot, self.command = endpoint, run, robot, command
        self.die_at, self.silent_from = die_at, silent_from
        self.ticks_seen: list[codec.WorldTick] = []
        self.ready = threading.Event()
        self.finished = threading.Event()

    def run(self) -> None:
        keys = RunKeys(self.run_name)
        with open_session(client_config(self.endpoint)) as session:
            inbox = Inbox(session, [keys.world_tick], self.run_name)
            publisher = declare_publisher(session, keys.command(self.robot))
            token = session.liveliness().declare_token(keys.liveliness("robot", self.robot))
            self.ready.set()
            tick = 0
            while not self.finished.is_set():
                if not inbox.wait_for(lambda m: Slot.world_tick(tick) in m, timeout_s=0.1):
                    continue
                message = inbox.take(Slot.world_tick(tick))
                self.ticks_seen.append(message)
                if self.die_at is not None and tick >= self.die_at:
                    break
                if self.silent_from is None or tick < self.silent_from:
                    publisher.put(codec.encode(codec.Command(codec.run_id(self.run_name), tick, self.robot, *self.command)))
                tick += 1
            token.undeclare()
            inbox.close()


def run_world(router, backend: str, robots: list[FakeRobot], **options):
    endpoint, session = router
    config = from_mapping(WorldConfig, {"run": robots[0].run_name, "n_robots": len(robots), "backend": backend,
                                        "ticks": 30, "starts": list(STARTS)[: 3 * len(robots)],
                                        "goals": list(GOALS)[: 2 * len(robots)], "command_deadline_s": 0.3,
                                        "start_deadline_s": 10, **options})
    for robot in robots:
        robot.start()
        robot.ready.wait(10)
    try:
        return WorldServer(config, session).run()
    finally:
        for robot in robots:
            robot.finished.set()
            robot.join(5)


@pytest.mark.parametrize("backend", BACKENDS)
def test_ticks_carry_the_state_and_the_world_steps_with_the_commands(router, backend):
    robots = [FakeRobot(router[0], f"ticks-{backend}", 0, (0.1, 0.0)), FakeRobot(router[0], f"ticks-{backend}", 1, (0.0, 1.0))]
    result = run_world(router, backend, robots)
    seen = robots[0].ticks_seen
    assert [t.tick for t in seen[:30]] == list(range(30))
    assert seen[0].poses[:, :2].ravel().tolist() == pytest.approx([-0.5, 0.0, 0.5, 0.3], abs=1e-3)
    assert seen[0].goals.tolist() == [[0.5, 0.0], [-0.5, 0.3]]
    assert seen[3].time_s == pytest.approx(3 * 0.033)
    assert seen[5].alive.tolist() == [True, True]
    moved = result.poses[-1] - result.poses[0]
    assert moved[0, 0] == pytest.approx(0.1 * 30 * 0.033, abs=0.01)  # straight ahead at 0.1 m/s
    assert moved[1, 2] == pytest.approx(30 * 0.033, abs=0.1)  # turning at 1 rad/s
    assert result.accounting["deadline_misses"] == 0


@pytest.mark.integration
@pytest.mark.parametrize("backend", BACKENDS)
def test_a_silent_robot_keeps_its_last_command_and_misses_are_counted(router, backend):
    robots = [FakeRobot(router[0], f"silent-{backend}", 0, (0.1, 0.0), silent_from=10)]
    result = run_world(router, backend, robots, ticks=20)
    assert result.accounting["deadline_misses"] == 10
    assert result.accounting["per_robot_deadline_misses"] == [10]
    assert result.commands[15, 0].tolist() == pytest.approx([0.1, 0.0])
    assert result.poses[-1, 0, 0] - result.poses[0, 0, 0] == pytest.approx(0.1 * 20 * 0.033, abs=0.01)


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_robot_that_dies_is_stopped_and_reported_failed(router, backend):
    run = f"dies-{backend}"
    robots = [FakeRobot(router[0], run, 0, (0.1, 0.0)), FakeRobot(router[0], run, 1, (0.1, 0.0), die_at=10)]
    result = run_world(router, backend, robots)
    assert result.failed_robots == [1]
    assert result.alive[-1].tolist() == [True, False]
    assert result.commands[-1, 1].tolist() == [0.0, 0.0]
    assert result.poses[-1, 0, 0] - result.poses[0, 0, 0] > result.poses[-1, 1, 0] - result.poses[0, 1, 0] + 0.03


@pytest.mark.parametrize("backend", BACKENDS)
def test_over_limit_commands_are_scaled_and_counted(router, backend):
    robots = [FakeRobot(router[0], f"limit-{backend}", 0, (0.4, 2.0))]
    result = run_world(router, backend, robots, ticks=10)
    assert result.accounting["actuator_overruns"] == 10
    v, w = result.commands[-1, 0]
    assert w / v == pytest.approx(2.0 / 0.4)  # the arc is kept
    assert 12.5 * (1 - 1e-5) <= max(abs(v - w * 0.055), abs(v + w * 0.055)) / 0.016 <= 12.5  # just under the limit


@pytest.mark.integration
@pytest.mark.parametrize("backend", BACKENDS)
def test_realtime_mode_ticks_on_the_wall_clock(router, backend):
    import time

    robots = [FakeRobot(router[0], f"realtime-{backend}", 0, (0.1, 0.0))]
    started = time.monotonic()
    result = run_world(router, backend, robots, mode="realtime", ticks=30)
    elapsed = time.monotonic() - started
    assert result.ticks == 30
    assert elapsed >= 30 * 0.033


@pytest.mark.parametrize("backend", BACKENDS)
def test_too_close_pairs_and_boundary_are_counted_like_the_robotarium(router, backend):
    # two robots facing each other 0.16 m apart: their forward-shifted centres are 0.11 m apart (< 0.135)
    run = f"close-{backend}"
    robots = [FakeRobot(router[0], run, 0, (0.0, 0.0)), FakeRobot(router[0], run, 1, (0.0, 0.0))]
    result = run_world(router, backend, robots, ticks=5, starts=[0.0, 0.0, 0.0, 0.16, 0.0, np.pi], goals=[0, 0, 0, 0])
    assert result.accounting["too_close"] == 5
    assert result.accounting["boundary_violations"] == 0


def test_world_runs_as_its_own_process(router, tmp_path):
    endpoint, _ = router
    robot = FakeRobot(endpoint, "process", 0, (0.1, 0.0))
    robot.start()
    robot.ready.wait(10)
    out = tmp_path / "world.npz"
    completed = subprocess.run([sys.executable, "-m", "world", "--connect", endpoint, "--run", "process", "--robots", "1",
                                "--backend", "kinematic", "--ticks", "10", "--result", str(out)], cwd=ROOT,
                               capture_output=True, text=True, timeout=60)
    robot.finished.set()
    assert completed.returncode == 0, completed.stderr
    assert np.load(out)["poses"].shape == (11, 1, 3)


def test_a_bad_world_config_names_the_key():
    with pytest.raises(ConfigError, match="starts"):
        from_mapping(WorldConfig, {"n_robots": 2, "starts": [0.0, 0.0, 0.0]})
    with pytest.raises(ConfigError, match="backend"):
        from_mapping(WorldConfig, {"backend": "gazebo"})
