"""The agent process: one robot's policy, talking to its neighbours only through the bus.

    python -m agents.agent --run RUN --connect ENDPOINT --robot I --checkpoint DIR [--profile paper --seed S]

Numpy and Zenoh only (never torch): the policy runs on controllers/numpy_runtime.py. Per world tick t
(world/contract.py), every ``period_ticks`` ticks (the policy's step over the world's control period,
3 for robotarium_navigation) the agent runs the three rounds of controllers/three_rounds.py:

1. it publishes its state x^i = [q^i, m v^i, g^i] (q the robot's centre, v the velocity it integrates);
2. in each round it waits until every live peer (the tick's alive flags, less peers whose liveliness
   token vanishes meanwhile) has published that round or ``round_deadline_s`` passes, then passes each received message through the impairment layer
   on the link j -> i (r_comm on the tick's poses, then the profile: bus/impairment) and keeps what
   arrives; messages that do not decode are counted and dropped (bus/inbox.py);
3. with the mean action u^i it integrates v^i with the trained model, maps v^i to (v, w) with the
   near-identity projection (robotarium_bridge/unicycle_mapping.py) and holds that command until
   its next policy step.

It publishes a command on every tick (the world's lockstep waits for it), a link report of its
decisions, and holds a liveliness token. It ends on the world's final report.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from agents.wire import pack_round2, unpack_round2
from bus import codec
from agents.impaired_delivery import LinkReceiver
from bus.impairment import ImpairmentLayer, MessageHistory, link_report, load_profile
from bus.inbox import Inbox
from bus.liveliness import LivenessWatch
from bus.keys import RunKeys
from bus.session import client_config, declare_publisher, open_session
from controllers.numpy_runtime import PolicyRuntime
from controllers.three_rounds import RobotRounds
from robotarium_bridge.barrier_certificates import filter_robot_command
from robotarium_bridge.unicycle_mapping import DEFAULT_PROJECTION_M, PlanarModel, planar_to_unicycle

WORLD_TICK = "tick"
LIVENESS_POLL_S = 0.05


@dataclass
class AgentConfig:
    run: str
    robot: int
    checkpoint: Path
    r_comm_m: float
    profile: str = "perfect"
    seed: int = 0
    control_period_s: float = 0.033
    round_deadline_s: float = 2.0
    start_timeout_s: float = 60.0
    projection_m: float = DEFAULT_PROJECTION_M
    barrier_certificate: bool = False
    """Filter each tick's command through this robot's share of the barrier certificate (every pose is in the tick)."""


def policy_period_ticks(policy_dt_s: float, control_period_s: float) -> int:
    """How many world ticks one policy step spans; the policy's dt must be a whole number of them."""
    ticks = round(policy_dt_s / control_period_s)
    if ticks < 1 or abs(ticks * control_period_s - policy_dt_s) > 1e-6 * max(1.0, policy_dt_s):
        raise ValueError(f"the policy's step {policy_dt_s} s is not a whole number of control periods of "
                         f"{control_period_s} s")
    return ticks


class Agent:
    def __init__(self, config: AgentConfig, session):
        self.config, self.session = config, session
        self.keys, self.rid = RunKeys(config.run), codec.run_id(config.run)
        self.runtime = PolicyRuntime.load(Path(config.checkpoint) / "weights.npz")
        self.model = PlanarModel(self.runtime.mass_kg, self.runtime.drag_per_step, self.runtime.dt_s, self.runtime.max_speed_m_s)
        self.period = policy_period_ticks(self.runtime.dt_s, config.control_period_s)
        layer = ImpairmentLayer(load_profile(config.profile), config.seed, config.r_comm_m)
        self.links = LinkReceiver(layer, deadline_ms=1000 * config.round_deadline_s)
        self.history = MessageHistory(layer.max_delay_ticks)
        self.final_tick: int | None = None
        """The world's last tick, from its final report (which may overtake that tick's message)."""
        self.inbox = Inbox(session, [self.keys.world_tick, self.keys.world_report,
                                     *(self.keys.all_robots_round(r) for r in (1, 2, 3))], config.run,
                           on_message=self._on_message, receiver=config.robot)
        self.publishers = {r: declare_publisher(session, self.keys.robot_round(config.robot, r)) for r in (1, 2, 3)}
        self.command_publisher = declare_publisher(session, self.keys.command(config.robot))
        self.links_publisher = declare_publisher(session, self.keys.links)
        self.liveness = LivenessWatch(session, self.keys, codec.MAX_ROBOTS)
        self.velocity = np.zeros(2)
        self.command = np.zeros(2)
        self.rejected = 0
        self.barrier_stops = 0
        """Ticks on which no safe command existed and the robot was stopped."""

    def _on_message(self, message: codec.Message) -> None:
        if isinstance(message, codec.Report) and message.content.get("final"):
            self.final_tick = int(message.content.get("ticks", 0))  # the inbox wakes its waiters after this callback

    # ----- one round ------------------------------------------------------------------------------
    def _exchange(self, tick: int, round_index: int, entries: dict[int, np.ndarray], world: codec.WorldTick,
                  decisions: list) -> dict[int, np.ndarray]:
        me = self.config.robot
        self.publishers[round_index].put(codec.encode(codec.RoundMessage(self.rid, tick, round_index, me, entries)))
        peers = [j for j in np.flatnonzero(world.alive) if j != me]
        deadline = time.monotonic() + self.config.round_deadline_s
        while True:  # every live peer's message, or the deadline; a peer that dies meanwhile is not waited for
            failed = self.liveness.failed_now()
            waiting = [j for j in peers if not failed[j]]
            if self.inbox.wait_for_all([("round", tick, round_index, j) for j in waiting],
                                       timeout_s=min(LIVENESS_POLL_S, max(0.0, deadline - time.monotonic()))):
                break
            if time.monotonic() >= deadline:
                break
        received = {}
        for j in peers:
            message = self.inbox.take(("round", tick, round_index, j))
            distance = float(np.linalg.norm(world.poses[j, :2] - world.poses[me, :2]))
            if message is None:  # lost by the bus itself or late: nothing to impair
                if distance < self.config.r_comm_m:
                    self.links.fates["missing"] += 1
                continue
            payload = message.entries.get(codec.EVERYONE if round_index != 2 else me)
            if payload is None:  # round 2: j does not count this robot among its neighbours
                continue
            used, decision = self.links.receive(tick, round_index, int(j), me, distance, payload, self.history)
            if decision.fate != "out_of_range":
                decisions.append(decision)
            if used is not None:
                received[int(j)] = used
        return received

    def policy_step(self, tick: int, world: codec.WorldTick) -> None:
        me = self.config.robot
        rounds = RobotRounds(self.runtime, me)
        state = np.concatenate([world.poses[me, :2], self.model.mass_kg * self.velocity, world.goals[me],
                                np.zeros(self.runtime.n_extra)])
        decisions: list = []
        own = rounds.round1_message(state)
        states = self._exchange(tick, 1, {codec.EVERYONE: own}, world, decisions)
        outgoing = rounds.round2_messages(states)
        blocks = self._exchange(tick, 2, {j: pack_round2(m) for j, m in outgoing.items()}, world, decisions)
        unpacked = {j: m for j, m in ((j, unpack_round2(p)) for j, p in blocks.items()) if m is not None}
        gradient = rounds.round3_message(unpacked)
        gradients = self._exchange(tick, 3, {codec.EVERYONE: gradient}, world, decisions)
        force = self.runtime.squash(rounds.mean_action(gradients))
        self.rejected += len(rounds.rejected)
        self.velocity = self.model.integrate(self.velocity[None], force[None])[0]
        self.command = planar_to_unicycle(self.velocity[None], world.poses[me][None], self.config.projection_m)[0]
        if decisions:
            self.links_publisher.put(codec.encode(link_report(self.config.run, tick, decisions)))

    # ----- the loop -------------------------------------------------------------------------------
    def run(self) -> dict:
        me = self.config.robot
        token = self.session.liveliness().declare_token(self.keys.liveliness("robot", me))
        tick, timeout = 0, self.config.start_timeout_s
        try:
            while True:
                slot = (WORLD_TICK, tick, 0, codec.WORLD_SENDER)
                self.inbox.wait_for(lambda m: slot in m or (self.final_tick is not None and tick > self.final_tick),
                                    timeout_s=timeout)
                world = self.inbox.take(slot)
                if world is None:  # past the world's last tick, or the world is gone
                    break
                timeout = max(10.0, 20 * self.config.round_deadline_s)
                if tick % self.period == 0:
                    self.policy_step(tick, world)
                command = self.command
                if self.config.barrier_certificate:
                    safe = filter_robot_command(world.poses, me, self.command)
                    command, self.barrier_stops = safe.commands[0], self.barrier_stops + (not safe.ok)
                self.command_publisher.put(codec.encode(codec.Command(self.rid, tick, me, *map(float, command))))
                self.inbox.forget_before(tick)
                tick += 1
        finally:
            token.undeclare()
            self.inbox.close()
            self.liveness.close()
        return {"robot": me, "ticks": tick, "fates": dict(self.links.fates), "rejected": self.rejected,
                "barrier_stops": self.barrier_stops, "inbox_drops": dict(self.inbox.drops), "torch_loaded": "torch" in sys.modules,
                "max_rss_mb": peak_resident_mb()}


def peak_resident_mb() -> float:
    """This process's peak resident memory (VmHWM; unlike ru_maxrss it does not carry a parent's peak over exec)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m agents.agent", description="one robot's agent process")
    parser.add_argument("--run", required=True)
    parser.add_argument("--connect", required=True)
    parser.add_argument("--robot", type=int, required=True)
    parser.add_argument("--checkpoint", type=Path, required=True)
    parser.add_argument("--r-comm", type=float, required=True)
    parser.add_argument("--profile", default="perfect")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--control-period", type=float, default=0.033)
    parser.add_argument("--round-deadline", type=float, default=2.0)
    parser.add_argument("--barrier-certificate", action="store_true",
                        help="filter commands through this robot's share of the barrier certificate")
    parser.add_argument("--summary", type=Path, default=None, help="write the agent's summary JSON here at the end")
    args = parser.parse_args(argv)
    config = AgentConfig(run=args.run, robot=args.robot, checkpoint=args.checkpoint, r_comm_m=args.r_comm,
                         profile=args.profile, seed=args.seed, control_period_s=args.control_period,
                         round_deadline_s=args.round_deadline, barrier_certificate=args.barrier_certificate)
    with open_session(client_config(args.connect)) as session:
        summary = Agent(config, session).run()
    text = json.dumps(summary)
    if args.summary is not None:
        args.summary.write_text(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
