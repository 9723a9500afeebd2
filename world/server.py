"""The world server: owns time and physics, publishes ticks, takes commands (world/contract.py).

    python -m world --run RUN --connect tcp/127.0.0.1:7447 [--config world.toml] [--robots 8 ...]

Usable in-process too (``WorldServer(config, session).run()``), which is how tests drive it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import zenoh

from bus import codec
from bus.admission import Admission
from bus.inbox import Inbox, Slot
from bus.liveliness import LivenessWatch
from bus.keys import RunKeys
from bus.session import declare_publisher
from configuration.stop_flag import StopFlag
from world.accounting import Accounting
from world.backend import BackendStep, WorldBackend
from world.contract import WorldConfig, initial_layout
from world.gternal import scale_to_wheel_limit

PROGRESS_EVERY_TICKS = 100
"""The world's log says which tick it is at every so many (an operator's, and a test's, sign of life)."""


def make_backend(config: WorldConfig) -> WorldBackend:
    if config.backend == "kinematic":
        from world.kinematic import KinematicWorld

        return KinematicWorld(config.n_robots, config.control_period_s)
    from world.pybullet_world import PyBulletWorld

    return PyBulletWorld(config.n_robots, config.control_period_s, gui=config.gui)


@dataclass
class WorldRun:
    ticks: int
    inbox_drops: dict
    poses: np.ndarray  # (T + 1, n, 3)
    goals: np.ndarray
    alive: np.ndarray  # (T + 1, n)
    commands: np.ndarray  # (T, n, 2) as applied
    accounting: dict
    failed_robots: list[int]


def advance_world(backend: WorldBackend, accounting: Accounting, commands: np.ndarray,
                  alive: np.ndarray) -> tuple[BackendStep, np.ndarray, dict]:
    """One control period of the world: the (n, 2) commands scaled to the wheel limit as a whole, the backend
    stepped, the Robotarium's checks counted (on the commands as sent). Returns (step, applied commands, counts)."""
    limited = scale_to_wheel_limit(commands)
    step = backend.step(limited)
    counts = accounting.count_tick(step.poses, commands, alive, step.robot_contacts, step.wall_contacts)
    return step, limited, counts


def fail_lost(liveness: LivenessWatch, step: BackendStep) -> None:
    """Fail, for good, the robots the backend says it no longer hears from (world/backend.py ``lost``)."""
    if step.lost is not None and step.lost.any():
        liveness.fail(np.flatnonzero(step.lost))


class WorldServer:
    def __init__(self, config: WorldConfig, session: zenoh.Session, backend: WorldBackend | None = None,
                 on_tick=None):
        self.config, self.session = config, session
        self.keys = RunKeys(config.run)
        self.rid = codec.run_id(config.run)
        self.backend = backend or make_backend(config)
        self.on_tick = on_tick
        self.stop_requested = StopFlag()
        """Set by the process's SIGTERM/SIGINT handler (world/__main__.py, agents/hosts.py)."""

    def _tick_message(self, tick: int, step, goals, alive) -> bytes:
        return codec.encode(codec.WorldTick(self.rid, tick, tick * self.config.control_period_s, step.poses,
                                            step.velocities, goals, alive))

    def run(self) -> WorldRun:
        config, n = self.config, self.config.n_robots
        starts, goals = initial_layout(config)
        tick_publisher = declare_publisher(self.session, self.keys.world_tick)
        report_publisher = declare_publisher(self.session, self.keys.world_report)
        token = self.session.liveliness().declare_token(self.keys.liveliness("world"))
        liveness = LivenessWatch(self.session, self.keys, n)
        collecting = {"tick": 0}
        admission = Admission(config.run, n, windows={"command": (0, 0)})  # commands for the tick being collected only
        inbox = Inbox(self.session, [self.keys.all_commands], config.run, admission=admission,
                      current_tick=lambda: collecting["tick"])
        accounting = Accounting(n)
        try:
            deadline = time.monotonic() + config.start_deadline_s
            while not liveness.present.all() and time.monotonic() < deadline and not self.stop_requested.is_set():
                time.sleep(0.01)
            step = self.backend.reset(starts)
            fail_lost(liveness, step)
            if hasattr(self.backend, "show_goals"):
                self.backend.show_goals(goals)
            commands = np.zeros((n, 2))
            poses, alive_history, applied = [step.poses], [], []
            next_time = time.monotonic()
            for tick in range(config.ticks):
                if self.stop_requested.is_set():
                    break
                alive = liveness.alive()
                alive_history.append(alive)
                collecting["tick"] = tick
                tick_publisher.put(self._tick_message(tick, step, goals, alive))
                if config.mode == "lockstep":
                    inbox.wait_for(lambda m: all(Slot.command(tick, i) in m for i in np.flatnonzero(liveness.alive())),
                                   timeout_s=config.command_deadline_s)
                else:
                    next_time += config.control_period_s
                    time.sleep(max(0.0, next_time - time.monotonic()))
                alive = liveness.alive()
                for i in range(n):
                    message = inbox.take(Slot.command(tick, i))
                    if not alive[i]:
                        commands[i] = 0.0
                    elif message is not None:
                        commands[i] = (message.v_m_s, message.w_rad_s)
                    else:
                        accounting.count_deadline_miss(i)
                inbox.forget_before(tick + 1)
                step, limited, counts = advance_world(self.backend, accounting, commands, alive)
                fail_lost(liveness, step)
                applied.append(limited.copy())
                poses.append(step.poses)
                report_publisher.put(codec.encode(codec.Report(self.rid, tick, codec.WORLD_SENDER, {"tick_counts": counts})))
                if tick % PROGRESS_EVERY_TICKS == 0:
                    print(f"world: tick {tick} of {config.ticks}", flush=True)
                if self.on_tick is not None:
                    self.on_tick(tick, step)
            ticks_run = len(applied)
            final_alive = liveness.alive()
            alive_history.append(final_alive)
            tick_publisher.put(self._tick_message(ticks_run, step, goals, final_alive))
            failed = np.flatnonzero(liveness.failed | ~liveness.present).tolist()
            final = {"final": True, "ticks": ticks_run, "failed_robots": failed, "accounting": accounting.as_dict(),
                     "inbox_drops": dict(inbox.drops)}
            report_publisher.put(codec.encode(codec.Report(self.rid, ticks_run, codec.WORLD_SENDER, final)))
            return WorldRun(ticks=ticks_run, inbox_drops=dict(inbox.drops), poses=np.array(poses), goals=goals, alive=np.array(alive_history),
                            commands=np.array(applied).reshape(ticks_run, n, 2), accounting=accounting.as_dict(),
                            failed_robots=failed)
        finally:
            inbox.close()
            liveness.close()
            token.undeclare()
            self.backend.close()
