"""One robot's policy step, written once: what agents, fast mode, Robotarium packages and the reference team run.

Numpy only (with the barrier math beside it), so that a Robotarium package ships this module and
what it imports. Per world tick t (0.033 s; world/contract.py), a :class:`RobotRuntime`:

- every ``period_ticks`` ticks (the policy's step, ``time_scale`` x dt, over the world's tick: 3 for
  robotarium_navigation) runs a **policy step**: its state x^i = [q^i, m v^i, g^i, 0] (q from the tick's pose: the point
  ``observed_point_m`` ahead of its centre, which its velocity then drives, controllers/architecture.py; v the planar
  velocity it integrates itself), the three rounds of controllers/three_rounds.py, each round's
  messages through a **delivery** (``Delivery``: the impairment layer's receiving end,
  bus/impairment/receiver.py, passed in so that controllers never imports bus), the mean action
  a^i = s tanh(mu^i) **integrated with the trained model** (v <- (1 - drag) v + dt a / m, capped) and,
  divided by the policy's ``time_scale`` (a policy trained in a faster time runs slower along the same
  path; controllers/architecture.py), **mapped to a unicycle command** (controllers/unicycle_mapping.py),
  held until its next step;
- on every tick passes that command through **its share of the barrier certificate**
  (controllers/barrier_certificates.filter_robot_command, knowing every pose of the tick) if asked.

**What a delayed message means to the receiver** (bus/impairment/layer.py: it uses the newest
message of that sender that has arrived, of age a ticks, a multiple of the sender's step):

- round 1: x^j(t - a) stands in for x^j(t) in robot i's tokens t^{ij} (Eq. R_layers), so Z^R_ij,
  Z^J_ij, H^i and dH^i/dx^j are computed with j where it was a ticks ago;
- round 2: {dH^j/dx^i, Z^R_ji, Z^J_ji} of j's step at t - a: in dH/dx^i = sum_{j in N^i} dH^j/dx^i
  (Eq. partial_partial) j's term is the one j computed then, beside the current terms of the
  others, and the pair blocks [R]_ij (Eq. Restimate) and J_ij = Z^J_ij - (Z^J_ji)^T (Eq.
  Jestimate) mix robot i's current Z_ij with j's older Z_ji;
- round 3: dH/dx^j(t - a) enters mu^i = [sum_j (J_ij - R_ij) dH/dx^j]_p + b p^i / m
  (Eq. open_loop_intro_controller_ind_distributed) with the current blocks J_ij, R_ij.

A round-2 message is addressed: j sends one to i only when i was j's neighbour in that step.

:class:`TeamRuntime` runs every robot of a team in one process, each through its own delivery,
round by round, exactly as the agents do over the bus. The constants every place uses are here:
``policy_period_ticks``, the on-goal radius, the deployment radius, the robot model
(``PlanarModel``) and the GTernal's numbers (from world/gternal.py, whose own source they are: the
world may not import controllers).
"""

from __future__ import annotations

import hashlib
import json
import zipfile
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from controllers.barrier_certificates import (BarrierSettings, QpSolver, filter_commands, filter_robot_command, point_velocities,
                                             solve_cvxopt)
from controllers.numpy_runtime import PHYSICAL_DIM, PolicyRuntime, Round2Message
from controllers.three_rounds import RobotRounds, check_radius
from controllers.unicycle_mapping import DEFAULT_PROJECTION_M, PlanarModel, planar_to_unicycle, projected_points
from world.gternal import (ARENA_HALF_EXTENT_M, AXLE_LENGTH_M, CONTROL_PERIOD_S, GOAL_REACHED_M, MAX_LINEAR_SPEED_M_S,
                           MAX_ROBOTS, MAX_WHEEL_RAD_S, ROBOT_RADIUS_M, WHEEL_RADIUS_M)

__all__ = ["ARENA_HALF_EXTENT_M", "AXLE_LENGTH_M", "BROADCAST", "CONTROL_PERIOD_S", "DEFAULT_R_COMM_M", "Delivery",
           "GOAL_REACHED_M", "BarrierRecord", "MAX_LINEAR_SPEED_M_S", "MAX_ROBOTS", "MAX_WHEEL_RAD_S", "PlanarModel", "ROBOT_RADIUS_M",
           "RobotRuntime", "TeamRuntime", "WHEEL_RADIUS_M", "deployment_r_comm_m", "drive_step", "pack_round2", "policy_period_ticks",
           "unpack_round2"]

DEFAULT_R_COMM_M = 0.75
"""robotarium_navigation's radius, for checkpoints that record no deployment radius."""
BROADCAST = -1
"""The receiver key of a message for every neighbour (rounds 1 and 3)."""
ROUND2_SIZE = 2 * PHYSICAL_DIM + PHYSICAL_DIM**2
"""Round 2 as a payload: [dH^j/dx^i (4), Z^R_ji (4), Z^J_ji (16, row-major)]."""

Payload = np.ndarray
Outgoing = dict[int, Payload]
"""A round's messages of one robot: receiver (or BROADCAST) -> flat float64 payload."""


class Delivery(Protocol):
    """A robot's receiving end of its links (bus/impairment/receiver.LinkReceiver is the one implementation)."""

    def receive(self, tick: int, round_index: int, offered: Mapping[int, Payload | None],
                positions_m: np.ndarray) -> dict[int, Payload]: ...


def policy_period_ticks(policy_dt_s: float, control_period_s: float = CONTROL_PERIOD_S) -> int:
    """How many world ticks one policy step spans; the policy's dt must be a whole number of them."""
    ticks = round(policy_dt_s / control_period_s)
    if ticks < 1 or abs(ticks * control_period_s - policy_dt_s) > 1e-6 * max(1.0, policy_dt_s):
        raise ValueError(f"the policy's step {policy_dt_s} s is not a whole number of control periods of "
                         f"{control_period_s} s")
    return ticks


def drive_step(model: PlanarModel, velocity_m_s: np.ndarray, force_n: np.ndarray, poses: np.ndarray, time_scale: float,
               projection_m: float = DEFAULT_PROJECTION_M) -> tuple[np.ndarray, np.ndarray]:
    """The end of a policy step for (n,) robots, as a deployed robot drives: the planar velocities (n, 2) integrated with
    the trained model under the forces (n, 2), and the unicycle commands (n, 2) [v (m/s), w (rad/s)] that move each
    robot's point ``projection_m`` ahead of its pose (n, 3) with that velocity divided by ``time_scale`` (the world's
    time). -> (velocities in the policy's time, commands). The one composition :class:`RobotRuntime` and the training
    scenarios' unicycle drive (training/unicycle_drive.py) both call."""
    velocity = model.integrate(velocity_m_s, force_n)
    return velocity, planar_to_unicycle(velocity / time_scale, poses, projection_m)


def deployment_r_comm_m(checkpoint: str | Path) -> float:
    """The communication radius a checkpoint was made to run with (checkpoint.json config.deployment.r_comm_m)."""
    record = json.loads((Path(checkpoint) / "checkpoint.json").read_text())
    return float(record.get("config", {}).get("deployment", {}).get("r_comm_m", DEFAULT_R_COMM_M))


class CheckpointMismatch(ValueError):
    """A checkpoint's weights.npz is not the one its checkpoint.json was written with."""


def recorded_weights_sha256(checkpoint: str | Path) -> str | None:
    """The SHA-256 of weights.npz that a checkpoint folder's checkpoint.json records (None: no record, or none in it)."""
    record = Path(checkpoint) / "checkpoint.json"
    return json.loads(record.read_text()).get("weights_sha256") if record.is_file() else None


def load_checkpoint_policy(checkpoint: str | Path) -> PolicyRuntime:
    """The numpy policy of a checkpoint folder, after checking weights.npz against checkpoint.json's
    ``weights_sha256`` (when the folder has one): a truncated, corrupted or swapped file is refused here."""
    folder = Path(checkpoint)
    weights, record = folder / "weights.npz", folder / "checkpoint.json"
    if not weights.is_file():
        raise FileNotFoundError(f"checkpoint: {folder} has no weights.npz")
    expected = recorded_weights_sha256(folder)
    if expected is not None:
        actual = hashlib.sha256(weights.read_bytes()).hexdigest()
        if expected != actual:
            raise CheckpointMismatch(f"checkpoint: {weights}'s SHA-256 differs from weights_sha256 in {record}: the files "
                                     f"are not a pair (restore the checkpoint folder)")
    try:
        return PolicyRuntime.load(weights)
    except (OSError, EOFError, KeyError, ValueError, zipfile.BadZipFile) as error:
        raise CheckpointMismatch(f"checkpoint: {weights} is not a readable policy ({error})") from None


def pack_round2(message: Round2Message) -> Payload:
    return np.concatenate([np.ravel(message.dH_dx), np.ravel(message.z_r), np.ravel(message.z_j)]).astype(np.float64)


def unpack_round2(payload: Payload) -> Round2Message | None:
    """The round-2 message in ``payload``; None for a payload of the wrong size (the message is dropped)."""
    payload = np.asarray(payload, dtype=np.float64)
    if payload.shape != (ROUND2_SIZE,):
        return None
    return Round2Message(dH_dx=payload[:PHYSICAL_DIM], z_r=payload[PHYSICAL_DIM:2 * PHYSICAL_DIM],
                         z_j=payload[2 * PHYSICAL_DIM:].reshape(PHYSICAL_DIM, PHYSICAL_DIM))


BARRIER_TOLERANCE_M_S = 1e-6
"""A tick on which the certificate moved the command's point velocity by more than this is an intervention."""
HOLD_WANTED_M_S = 0.03
"""A tick on which the policy's command asks the certificate's point for at least this speed..."""
HOLD_SHARE = 0.25
"""...and the certificate sends it at most this share of it is a tick on which the certificate **held** the robot: what
a deadlock of the certificate looks like (a robot pressing towards a neighbour in its way, its command's part towards
the neighbour taken away, nothing left to go round it by)."""


@dataclass
class BarrierRecord:
    """What a barrier certificate (the robot's share, or its team's joint QP) did to a robot's commands over a run."""

    interventions: int = 0
    """Ticks on which it changed the command (its point 0.03 m ahead moved > BARRIER_TOLERANCE_M_S differently)."""
    change_sum_m_s: float = 0.0
    """Sum over those ticks of the change of that point's velocity."""
    stops: int = 0
    """Ticks on which no safe command existed and the robot was stopped."""
    holds: int = 0
    """Ticks on which it held the robot (HOLD_WANTED_M_S, HOLD_SHARE)."""
    held_since_free: int = 0
    """Ticks it has held the robot since the robot last moved as its command asked (a tick on which the command asked
    for at least HOLD_WANTED_M_S and got more than HOLD_SHARE of it); ticks asking for less count neither way. At a
    run's end: how long a robot has been held, for agents/unsettled.py."""

    def as_metrics(self) -> dict:
        mean = self.change_sum_m_s / self.interventions if self.interventions else None
        return {"barrier_interventions": self.interventions, "barrier_mean_change_m_s": mean, "barrier_stops": self.stops,
                "barrier_holds": self.holds}

    def held_for_s(self, control_period_s: float) -> float:
        """How long, at ``control_period_s`` a tick, it has held the robot since the robot last moved as asked."""
        return self.held_since_free * control_period_s

    def count_hold(self, wanted_m_s: float, sent_m_s: float) -> None:
        """A tick on which the command asked the certificate's point for ``wanted_m_s`` and it sent ``sent_m_s``."""
        if wanted_m_s < HOLD_WANTED_M_S:
            return
        if sent_m_s <= HOLD_SHARE * wanted_m_s:
            self.holds += 1
            self.held_since_free += 1
        else:
            self.held_since_free = 0

    @classmethod
    def total(cls, records: Sequence["BarrierRecord"]) -> "BarrierRecord":
        """The records of a team, summed (``held_since_free``, a robot's own, is left 0)."""
        return cls(interventions=sum(r.interventions for r in records), change_sum_m_s=sum(r.change_sum_m_s for r in records),
                   stops=sum(r.stops for r in records), holds=sum(r.holds for r in records))


Exchange = Callable[[int, Outgoing], Mapping[int, Payload]]
"""exchange(round, this robot's messages) -> what it uses of its neighbours' (sender -> payload)."""


class RobotRuntime:
    """One robot's policy step and command; see the module docstring. Call the rounds in order, or ``policy_step``."""

    def __init__(self, policy: PolicyRuntime, robot: int, control_period_s: float = CONTROL_PERIOD_S,
                 projection_m: float = DEFAULT_PROJECTION_M, barrier_certificate: bool = False,
                 r_comm_m: float | None = None):
        """``r_comm_m``: the radius the deliveries use, needed by a policy on the thinned interaction graph.
        ``projection_m``: how far ahead of the centre the point is that the planar velocity drives, for a policy that
        observes its centre; a policy that observes a point (``observed_point_m`` > 0) drives that same point, so that
        the closed loop is the one it was trained in whatever the distance."""
        check_radius(policy, r_comm_m)
        self.policy, self.robot, self.r_comm_m = policy, int(robot), r_comm_m
        self.model = PlanarModel(policy.mass_kg, policy.drag_per_step, policy.dt_s, policy.max_speed_m_s)
        self.period_ticks = policy_period_ticks(policy.dt_s * policy.time_scale, control_period_s)
        self.projection_m = policy.observed_point_m if policy.observed_point_m > 0.0 else projection_m
        self.barrier_certificate = barrier_certificate
        self.velocity_m_s = np.zeros(2)
        self.command = np.zeros(2)
        """The unicycle command [v (m/s), w (rad/s)] of the last policy step, before the certificate."""
        self.rejected = 0
        """Received messages dropped as malformed (controllers/three_rounds.RobotRounds)."""
        self.barrier = BarrierRecord()
        self._rounds: RobotRounds | None = None
        self._pose: np.ndarray | None = None

    def due(self, tick: int) -> bool:
        """Whether ``tick`` starts a policy step."""
        return tick % self.period_ticks == 0

    # ----- a policy step, round by round ---------------------------------------------------------
    def round1(self, poses: np.ndarray, goal_m: np.ndarray) -> Outgoing:
        """Start a step on the tick's poses (n, 3) with this robot's goal: the round-1 message x^i."""
        self._pose = np.asarray(poses[self.robot], float)
        self._rounds = RobotRounds(self.policy, self.robot, self.r_comm_m)
        position = projected_points(self._pose[None], self.policy.observed_point_m)[0]
        state = np.concatenate([position, self.model.mass_kg * self.velocity_m_s, np.asarray(goal_m, float),
                                np.zeros(self.policy.n_extra)])
        return {BROADCAST: self._rounds.round1_message(state)}

    def round2(self, received: Mapping[int, Payload]) -> Outgoing:
        """Neighbours' states x^j -> {dH^i/dx^j, Z^R_ij, Z^J_ij} addressed to each neighbour j."""
        return {j: pack_round2(message) for j, message in self._rounds.round2_messages(received).items()}

    def round3(self, received: Mapping[int, Payload]) -> Outgoing:
        """Neighbours' round-2 messages to this robot -> dH/dx^i for every neighbour."""
        unpacked = {j: m for j, m in ((j, unpack_round2(p)) for j, p in received.items()) if m is not None}
        self.rejected += len(received) - len(unpacked)
        return {BROADCAST: self._rounds.round3_message(unpacked)}

    def finish(self, received: Mapping[int, Payload]) -> None:
        """Neighbours' dH/dx^j -> the action, integrated and mapped to this step's unicycle command."""
        rounds = self._rounds
        self.actuate(self.policy.squash(rounds.mean_action(received)))
        self.rejected += len(rounds.rejected)

    def actuate(self, force_n: np.ndarray) -> None:
        """End the step: integrate the planar velocity with the trained model under ``force_n`` (2,), map it, in the
        world's time, to (v, w)."""
        self._rounds = None
        velocity, command = drive_step(self.model, self.velocity_m_s[None], np.asarray(force_n, float)[None], self._pose[None],
                                       self.policy.time_scale, self.projection_m)
        self.velocity_m_s, self.command = velocity[0], command[0]

    def policy_step(self, poses: np.ndarray, goal_m: np.ndarray, exchange: Exchange) -> None:
        """The whole step, each round's messages through ``exchange`` (an agent's bus)."""
        received = exchange(1, self.round1(poses, goal_m))
        received = exchange(2, self.round2(received))
        received = exchange(3, self.round3(received))
        self.finish(received)

    # ----- every tick ----------------------------------------------------------------------------
    def tick_command(self, poses: np.ndarray) -> np.ndarray:
        """The command to send on a tick with these poses (n, 3): the step's, through this robot's certificate."""
        if not self.barrier_certificate:
            return self.command
        safe = filter_robot_command(poses, self.robot, self.command)
        self.record_certificate(poses, safe.commands[0], safe.ok)
        return safe.commands[0]

    def record_certificate(self, poses: np.ndarray, sent: np.ndarray, ok: bool) -> None:
        """Count what a certificate (this robot's share, or a team's joint one) made of this tick's command."""
        own = poses[self.robot:self.robot + 1]
        wanted, safe = (point_velocities(own, c[None], BarrierSettings.projection_m)[0] for c in (self.command, sent))
        change = float(np.hypot(*(safe - wanted)))
        if change > BARRIER_TOLERANCE_M_S:
            self.barrier.interventions += 1
            self.barrier.change_sum_m_s += change
        self.barrier.stops += not ok
        self.barrier.count_hold(float(np.hypot(*wanted)), float(np.hypot(*safe)))


CERTIFICATES = ("shares", "joint")


class TeamRuntime:
    """Every robot of a team in one process (fast mode, packages, the reference team), each through its own delivery.

    ``certificate``: None, "shares" (every robot filters its own command, as the agents do) or "joint" (one QP
    for the whole team, controllers/barrier_certificates.filter_commands with ``solve``: what a Robotarium
    package, which drives every robot from one script, can afford)."""

    def __init__(self, policy: PolicyRuntime, deliveries: Sequence[Delivery], certificate: str | None = None,
                 solve: QpSolver = solve_cvxopt, **robot_options):
        if certificate not in (None, *CERTIFICATES):
            raise ValueError(f"certificate: {certificate!r} is not None or one of {', '.join(CERTIFICATES)}")
        self.certificate, self.solve = certificate, solve
        self.robots = [RobotRuntime(policy, i, barrier_certificate=certificate == "shares", **robot_options)
                       for i in range(len(deliveries))]
        self.deliveries = list(deliveries)
        self.period_ticks = self.robots[0].period_ticks

    def tick(self, tick: int, poses: np.ndarray, goals_m: np.ndarray,
             team_force: Callable[[np.ndarray], np.ndarray] | None = None) -> np.ndarray:
        """(n, 2) commands for the tick: a policy step first when one is due.

        ``team_force(states (n, d)) -> forces (n, 2)`` replaces the three rounds by a policy that acts for the
        whole team at once (the batched torch policy of the reference check; perfect communication only).
        """
        poses = np.asarray(poses, float)
        if tick % self.period_ticks == 0:
            outgoing = [robot.round1(poses, goal) for robot, goal in zip(self.robots, goals_m)]
            if team_force is not None:
                states = np.array([out[BROADCAST] for out in outgoing])
                for robot, force in zip(self.robots, team_force(states)):
                    robot.actuate(force)
            else:
                received = self._exchange(tick, 1, outgoing, poses)
                received = self._exchange(tick, 2, [r.round2(got) for r, got in zip(self.robots, received)], poses)
                received = self._exchange(tick, 3, [r.round3(got) for r, got in zip(self.robots, received)], poses)
                for robot, got in zip(self.robots, received):
                    robot.finish(got)
        commands = np.array([robot.tick_command(poses) for robot in self.robots])
        if self.certificate != "joint":
            return commands
        safe = filter_commands(poses, commands, solve=self.solve)
        for robot, sent in zip(self.robots, safe.commands):
            robot.record_certificate(poses, sent, safe.ok)
        return safe.commands

    def _exchange(self, tick: int, round_index: int, outgoing: list[Outgoing], poses: np.ndarray) -> list[dict]:
        positions = poses[:, :2]
        received = []
        for b, delivery in enumerate(self.deliveries):
            offered = {}
            for a, messages in enumerate(outgoing):
                payload = messages.get(b, messages.get(BROADCAST))
                if a != b and payload is not None:
                    offered[a] = payload
            received.append(delivery.receive(tick, round_index, offered, positions))
        return received
