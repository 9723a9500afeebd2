"""The agent process: one robot's policy, talking to its neighbours only through the bus.

    python -m agents.agent --run RUN --connect ENDPOINT --robot I --checkpoint DIR [--profile paper --seed S]

Numpy and Zenoh only (never torch). Per world tick t (world/contract.py) the robot's policy step and
command come from controllers/robot_runtime.RobotRuntime, the one copy of the per-robot step that
fast mode, Robotarium packages and the reference team run too. What is the agent's own is the bus:

1. each round it publishes the runtime's messages, then waits until every live peer (the tick's alive
   flags, less peers whose liveliness token vanishes meanwhile) has published that round or
   ``round_deadline_s`` passes, and hands what came to the link decisions (r_comm on the tick's poses,
   the profile's loss, delay on the world's clock, disturbance; counted by fate): both are its
   bus/inbox.BusLinkReceiver, a LinkReceiver as in fast mode and packages;
2. the runtime uses what that returns; messages that do not decode are counted and dropped by the inbox.

It publishes a command on every tick (the world's lockstep waits for it), a link report of its
decisions, and holds a liveliness token. It ends on the world's final report, once no tick follows
it within FINAL_GRACE_S (a forged final report is contradicted by the next tick, and counted).

What it hears is admitted by bus/admission.py: from the keys of this run's ``robots`` robots, within
a window of its current tick (world ticks up to TICKS_AHEAD ahead, round messages up to two policy
steps ahead), bounded in size. A step it cannot compute (a CodecError or a numerical error on
extreme inputs, a non-finite command) stops its robot for that tick and is counted by reason
(``unsafe_steps`` in its summary); it never ends the process.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bus import codec
from bus.admission import Admission
from bus.impairment import ImpairmentLayer, link_report, load_profile
from bus.inbox import BusLinkReceiver, Inbox, Slot
from bus.liveliness import LivenessWatch, WorldPresence
from bus.results import measure_round_trips, publish_result
from bus.keys import RunKeys
from bus.signing import take_key_from_stdin
from bus.session import ENDPOINT_HELP, client_config, declare_publisher, member_endpoint, open_session
from controllers.robot_runtime import BROADCAST, CONTROL_PERIOD_S, RobotRuntime, load_checkpoint_policy
from controllers.unicycle_mapping import DEFAULT_PROJECTION_M


@dataclass
class AgentConfig:
    run: str
    robot: int
    checkpoint: Path
    r_comm_m: float
    profile: str = "perfect"
    seed: int = 0
    control_period_s: float = CONTROL_PERIOD_S
    round_deadline_s: float = 2.0
    start_timeout_s: float = 60.0
    """How long to wait for the world's first tick while the world has not shown up; once its liveliness token is
    seen, the agent waits for as long as the world lives (the world itself waits ``start_deadline_s`` for its robots)."""
    projection_m: float = DEFAULT_PROJECTION_M
    barrier_certificate: bool = False
    """Filter each tick's command through this robot's share of the barrier certificate (every pose is in the tick)."""
    robots: int = 0
    """The run's team size (0: take it from the first world tick)."""


TICKS_AHEAD = 100
"""World ticks up to this far ahead of the agent's own are kept (a lagging agent in realtime mode)."""
FINAL_GRACE_S = 0.5
START_POLL_S = 0.5
"""How often the wait for the world's first tick looks whether the world has come or gone."""


class Agent:
    def __init__(self, config: AgentConfig, session):
        self.config, self.session = config, session
        self.keys, self.rid = RunKeys(config.run), codec.run_id(config.run)
        self.robot = RobotRuntime(load_checkpoint_policy(config.checkpoint), config.robot,
                                  control_period_s=config.control_period_s, projection_m=config.projection_m,
                                  barrier_certificate=config.barrier_certificate, r_comm_m=config.r_comm_m)
        self.final_tick: int | None = None
        """The world's last tick, from its final report (which may overtake that tick's message)."""
        self.tick = 0
        self.unsafe_steps: Counter[str] = Counter()
        self.contradicted_finals = 0
        period = self.robot.period_ticks
        self.admission = Admission(config.run, config.robots or None, tick_s=config.control_period_s,
                                   windows={"tick": (0, TICKS_AHEAD), "report": (2, TICKS_AHEAD),
                                            "round": (0, 2 * period + 1)})
        self.inbox = Inbox(session, [self.keys.world_tick, self.keys.world_report,
                                     *(self.keys.all_robots_round(r) for r in (1, 2, 3))], config.run,
                           on_message=self._on_message, receiver=config.robot, admission=self.admission,
                           current_tick=lambda: self.tick)
        self.publishers = {r: declare_publisher(session, self.keys.robot_round(config.robot, r)) for r in (1, 2, 3)}
        self.command_publisher = declare_publisher(session, self.keys.command(config.robot))
        self.links_publisher = declare_publisher(session, self.keys.robot_links(config.robot))
        self.liveness = LivenessWatch(session, self.keys, codec.MAX_ROBOTS)
        self.world_presence = WorldPresence(session, self.keys)
        self.links = BusLinkReceiver(ImpairmentLayer(load_profile(config.profile), config.seed, config.r_comm_m),
                                     config.robot, self.inbox, self.liveness.failed_now, config.round_deadline_s)

    def _on_message(self, message: codec.Message) -> None:
        if codec.is_the_worlds_final_report(message):
            self.final_tick = message.tick  # the inbox wakes its waiters after this callback

    def _exchange(self, tick: int, world: codec.WorldTick):
        """The runtime's ``exchange`` for the step at ``tick``: publish, collect from live peers, receive."""
        me = self.config.robot
        peers = [int(j) for j in np.flatnonzero(world.alive) if j != me]

        def exchange(round_index: int, outgoing: dict[int, np.ndarray]) -> dict[int, np.ndarray]:
            entries = {(codec.EVERYONE if j == BROADCAST else j): payload for j, payload in outgoing.items()}
            self.publishers[round_index].put(codec.encode(codec.RoundMessage(self.rid, tick, round_index, me, entries)))
            return self.links.receive_round(tick, round_index, peers, world.poses[:, :2])

        return exchange

    def _step(self, tick: int, world: codec.WorldTick) -> np.ndarray:
        """This tick's command; zero (the robot stops) when it cannot be computed, counted by reason."""
        me = self.config.robot
        try:
            if self.robot.due(tick):
                self.robot.policy_step(world.poses, world.goals[me], self._exchange(tick, world))
                decisions = self.links.take_decisions()
                if decisions:
                    self.links_publisher.put(codec.encode(link_report(self.config.run, tick, decisions)))
            command = np.asarray(self.robot.tick_command(world.poses), dtype=float)
            if not np.isfinite(command).all():
                raise FloatingPointError("non-finite command")
            return command
        except (codec.CodecError, FloatingPointError, ValueError, ArithmeticError, IndexError,
                np.linalg.LinAlgError) as error:
            self.unsafe_steps[type(error).__name__] += 1
            return np.zeros(2)

    def _wait_for_first_tick(self, slot) -> None:
        """Until the world's first tick is in the inbox, or the world came and went, or it never came within
        ``start_timeout_s``. A world that is up waits for its robots (``start_deadline_s``) and may then start without
        a robot that never came: the robots that did must still be there, however slowly a busy machine started them."""
        started = time.monotonic()
        while not self.inbox.wait_for(lambda m: slot in m, timeout_s=START_POLL_S):
            world = self.world_presence
            if world.gone or (not world.seen and time.monotonic() - started > self.config.start_timeout_s):
                return

    # ----- the loop -------------------------------------------------------------------------------
    def run(self) -> dict:
        me = self.config.robot
        network = measure_round_trips(self.session, self.config.run)  # before the token: the world waits for it
        token = self.session.liveliness().declare_token(self.keys.liveliness("robot", me))
        tick = 0
        try:
            while True:
                self.tick = tick
                slot = Slot.world_tick(tick)
                if tick == 0:
                    self._wait_for_first_tick(slot)
                else:
                    self.inbox.wait_for(lambda m: slot in m or (self.final_tick is not None and tick > self.final_tick),
                                        timeout_s=max(10.0, 20 * self.config.round_deadline_s))
                world = self.inbox.take(slot)
                if world is None and self.final_tick is not None and tick > self.final_tick:
                    self.inbox.wait_for(lambda m: slot in m, timeout_s=FINAL_GRACE_S)  # a forged final report?
                    world = self.inbox.take(slot)
                    if world is not None:
                        self.contradicted_finals += 1
                        self.final_tick = None
                if world is None:  # past the world's last tick, or the world is gone
                    break
                command = self._step(tick, world)
                self.command_publisher.put(codec.encode(codec.Command(self.rid, tick, me, *map(float, command))))
                self.inbox.forget_before(tick)
                tick += 1
        finally:
            token.undeclare()
            self.inbox.close()
            self.liveness.close()
            self.world_presence.close()
        return {"robot": me, "ticks": tick, "fates": dict(self.links.fates), "rejected": self.robot.rejected,
                "barrier": dataclasses.asdict(self.robot.barrier), "inbox_drops": dict(self.inbox.drops),
                "unsafe_steps": dict(self.unsafe_steps), "contradicted_final_reports": self.contradicted_finals,
                "torch_loaded": "torch" in sys.modules, "max_rss_mb": peak_resident_mb(), "network": network}


def peak_resident_mb() -> float:
    """This process's peak resident memory (VmHWM; unlike ru_maxrss it does not carry a parent's peak over exec)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m agents.agent", description="one robot's agent process")
    parser.add_argument("--run", required=True)
    parser.add_argument("--connect", default=None, help=ENDPOINT_HELP)
    parser.add_argument("--robot", type=int, required=True)
    parser.add_argument("--checkpoint", type=Path, required=True)
    parser.add_argument("--r-comm", type=float, required=True)
    parser.add_argument("--profile", default="perfect")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--control-period", type=float, default=0.033)
    parser.add_argument("--round-deadline", type=float, default=2.0)
    parser.add_argument("--start-timeout", type=float, default=60.0,
                        help="seconds to wait for a world that has not shown up (the world's start_deadline_s)")
    parser.add_argument("--barrier-certificate", action="store_true",
                        help="filter commands through this robot's share of the barrier certificate")
    parser.add_argument("--summary", type=Path, default=None, help="write the agent's summary JSON here at the end")
    parser.add_argument("--robots", type=int, default=0, help="the run's team size (0: any up to the codec's limit)")
    args = parser.parse_args(argv)
    config = AgentConfig(run=args.run, robot=args.robot, checkpoint=args.checkpoint, r_comm_m=args.r_comm,
                         profile=args.profile, seed=args.seed, control_period_s=args.control_period,
                         round_deadline_s=args.round_deadline, barrier_certificate=args.barrier_certificate,
                         robots=args.robots, start_timeout_s=args.start_timeout)
    take_key_from_stdin()  # a signed run: this robot's key, from its launcher
    with open_session(client_config(member_endpoint(args.connect))) as session:
        summary = Agent(config, session).run()
        text = json.dumps(summary)
        publish_result(session, config.run, f"robot{config.robot}", text.encode())
    if args.summary is not None:
        args.summary.write_text(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
