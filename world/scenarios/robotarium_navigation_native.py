"""The Robotarium's arena, robots and goals in VMAS's native time: the training half of the time-scaling route.

Everything a deployed robot sees in space is robotarium_navigation's: the walled 3.2 x 2 m arena,
robots of radius 0.11 m, starts and goals in [-1.4, 1.4] x [-0.7, 0.7] (goals 0.25 m apart),
r_comm = 0.75 m, and the same reward (-distance to its own goal, +1 on it, -5 per overlap). Only
time differs: the robots follow VMAS's own damped double integrator (dt 0.1 s, drag 0.25, mass 1 kg,
|u| <= 1 N, no speed cap, so up to 0.4 m/s), the regime in which navigation learns in minutes.

Deployed on the Robotarium (0.2 m/s at most), the policy runs *slower than it was trained*: one
policy step spans k world ticks of 0.033 s and the velocity the policy integrates is sent scaled by
0.1 / (k 0.033 s) (``architecture.time_scale``, see controllers/robot_runtime.py). Positions, and so
every length the policy sees, are exact; the robot only takes longer to cover them. 200 steps of
0.1 s = 20 s of policy time.
"""

from __future__ import annotations

import math

import torch

from world.gternal import ROBOT_RADIUS_M as GTERNAL_BODY_RADIUS_M
from world.scenarios.goal_team import sample_separated
from world.scenarios.robotarium_navigation import COLLISION_PENALTY, ON_GOAL_BONUS, ROBOTARIUM_DT_S, RobotariumNavigation
from world.scenarios.team_scenario import GOAL_REACHED_M, RobotModel


class RobotariumNavigationNative(RobotariumNavigation):
    robot_model = RobotModel(dt_s=0.1, drag_per_step=0.25, mass_kg=1.0, max_speed_m_s=None, u_range_n=1.0)
    episode_steps = 200


class RobotariumNavigationTeam(RobotariumNavigationNative):
    """The same, with navigation's sharing of the reward: every robot is given the team's progress.

        r^i = sum_j ( - ||q^j - g^j||  +  1 [ ||q^j - g^j|| < 0.075 m ] )  -  5 * #{j != i : overlapping}

    as navigation gives every robot the team's coverage (world/scenarios/navigation.py); the critic's team
    reward, summed over the robots, is then n times the progress term, the scale at which navigation
    learns (docs/findings/training-at-robotarium-scale.md, "Why direct training on robotarium_navigation stalls"). Overlaps stay each robot's own.
    """

    def team_reward(self) -> torch.Tensor:
        overlaps = self.overlapping_pairs().sum(dim=-1).to(torch.float32)
        distance = self.goal_distances_m()
        progress = -distance + ON_GOAL_BONUS * (distance < self.on_goal_radius_m).to(distance.dtype)
        return progress.sum(dim=-1, keepdim=True) - COLLISION_PENALTY * overlaps


class RobotariumNavigationTeamNoContact(RobotariumNavigationTeam):
    """robotarium_navigation_team with no contact forces between the robots' 0.11 m discs.

    In VMAS two robots touching at 0.22 m push each other apart; a GTernal's body is half that disc
    (0.11 m across), so deployed nothing separates them until 0.11 m, past the Robotarium's too-close
    0.135 m. Policies trained with VMAS's contacts lean on them: deployed at n = 4, the same weights
    were too close 22 pair-ticks per run in the kinematic world and 274 in PyBullet, where bodies jam
    (docs/findings/keeping-apart.md). Here the overlap penalty alone keeps robots apart, so the separation is the policy's own.
    """

    robots_collide = False


class RobotariumNavigationTeamKeepApart(RobotariumNavigationTeam):
    """robotarium_navigation_team that also charges for coming near another robot, before the discs touch.

        r^i = (robotarium_navigation_team's r^i)  -  k * sum_{j != i} max(0, d_safe - ||q^i - q^j||)

    with d_safe = 0.25 m (the goals' separation, so robots on their goals pay nothing) and k = 60 per m
    (20 per m was tried too: docs/findings/keeping-apart.md).
    The overlap penalty alone is paid only inside 0.22 m, where VMAS's contact forces already push the
    robots apart; this charge grows before that, so the policy learns to keep its distance instead of
    relying on the contact (docs/findings/training-at-robotarium-scale.md, "What the neighbours cost").
    """

    safe_distance_m = 0.25
    proximity_penalty_per_m = 60.0

    def team_reward(self) -> torch.Tensor:
        distance, eye = self.pair_distances_m()
        shortfall = (self.safe_distance_m - distance).clamp_min(0.0).masked_fill(eye, 0.0)
        return super().team_reward() - self.proximity_penalty_per_m * shortfall.sum(dim=-1)


class RobotariumNavigationTeamNoContactKeepApart(RobotariumNavigationTeamKeepApart):
    """robotarium_navigation_team_keep_apart with no contact forces between the robots (as in
    robotarium_navigation_team_no_contact): the proximity charge and the overlap penalty are all that keep
    robots apart, so whatever separation a policy keeps here it learned from reward alone."""

    robots_collide = False


class CrossingGoals:
    """Goals that make robots meet: in a share of the episodes, every robot's goal is its start mirrored through the
    arena's centre, g^i = -q^i (the antipodal swap of the multi-robot collision-avoidance literature, in a box).

    Every straight path then passes through the centre, so even 4 robots in the 3.2 x 2 m arena meet in every such
    episode, where with uniform goals they meet about once in an episode (docs/findings/keeping-apart.md, "Learned avoidance"): the encounters an
    inter-robot term learns from. The mirrored starts keep the starts' 0.3 m separation (>= the goals' 0.25 m) and stay
    in the goal box (the start and goal boxes are the same). The other episodes are the parent's uniform draw, so the
    policy still sees the task it is deployed on. Mix in front of a :class:`GoalTeamScenario` subclass.
    """

    crossing_share = 0.5

    def sample_goals(self, starts_m: torch.Tensor) -> torch.Tensor:
        goals = super().sample_goals(starts_m)
        crossing = torch.rand(starts_m.shape[0]) < self.crossing_share
        return torch.where(crossing[:, None, None], -starts_m, goals)


class CrowdedGoals:
    """Goals as crowded as a deployed team of 16 in a share of the episodes: drawn apart (the parent's separation) in a
    box of half the goal box's sides, placed at random inside it, so that 4 robots' goals lie as densely as 16 robots'
    over the whole arena (nearest goal about 0.3-0.45 m away).

    A robot on its goal then has neighbours on theirs, so an inter-robot term that still pushes at those distances
    costs reward: the robots settle off their goals. With sparse goals (n = 4 over the arena) that cost is rarely paid
    (docs/findings/keeping-apart.md, "The point the policy drives"). The other episodes are the parent's draw. Mix in
    front of :class:`CrossingGoals` or a :class:`GoalTeamScenario` subclass."""

    crowded_share = 0.4

    def sample_goals(self, starts_m: torch.Tensor) -> torch.Tensor:
        goals = super().sample_goals(starts_m)
        batch, n = starts_m.shape[:2]
        half = torch.tensor(self.goal_half_extent_m) / 2
        centres = (torch.rand(batch, 1, 2) * 2 - 1) * half
        crowded = centres + sample_separated(batch, n, tuple(half.tolist()), self.goal_separation_m)
        chosen = torch.rand(batch) < self.crowded_share
        return torch.where(chosen[:, None, None], crowded, goals)


class DrivenPointGoals:
    """On its goal only within 0.025 m, for the reward's bonus and for success: a robot deployed observing the point its
    velocity drives, 0.05 m ahead of its centre along a heading it does not see (``architecture.observed_point_m``),
    has its centre within the deployed 0.075 m whatever that heading only when the point is within 0.075 - 0.05 m
    (docs/findings/keeping-apart.md, "The point the policy drives"). Mix in front of a goal scenario."""

    on_goal_radius_m = GOAL_REACHED_M - 0.05


class RobotariumNavigationTeamCrossing(CrossingGoals, RobotariumNavigationTeam):
    """robotarium_navigation_team where half of the episodes mirror every start through the centre (:class:`CrossingGoals`)."""


class RobotariumNavigationTeamCrossingKeepApart(CrossingGoals, RobotariumNavigationTeamKeepApart):
    """robotarium_navigation_team_keep_apart where half of the episodes mirror every start through the centre."""


DEPLOYED_TIME_SCALE = 8 * ROBOTARIUM_DT_S / RobotariumNavigationNative.robot_model.dt_s
"""2.64: the time scale the native-time policies are deployed with (a policy step of 0.1 s spans 8 Robotarium
iterations of 0.033 s, and 0.4 m/s becomes 0.15 m/s; docs/training.md)."""


class UnicycleRobots:
    """Robots that move as the deployed GTernals do: unicycles driven through the deployed mapping of a policy with
    ``DEPLOYED_TIME_SCALE`` (training/unicycle_drive.py; the policy observes what it observes deployed). Deployed, a
    policy trained on VMAS's double integrator turns before its centre follows and circles near its goal
    (docs/findings/keeping-apart.md, "The deployed misses are the unicycle mapping's"); here training sees that lag.
    Mix in front of a native-time scenario."""

    unicycle_time_scale = DEPLOYED_TIME_SCALE


class RobotariumNavigationTeamUnicycle(UnicycleRobots, RobotariumNavigationTeam):
    """robotarium_navigation_team with unicycle robots (:class:`UnicycleRobots`)."""


class RobotariumNavigationTeamCrossingUnicycle(UnicycleRobots, RobotariumNavigationTeamCrossing):
    """robotarium_navigation_team_crossing with unicycle robots (:class:`UnicycleRobots`)."""


class RobotariumNavigationTeamCrossingCrowded(CrowdedGoals, CrossingGoals, RobotariumNavigationTeam):
    """robotarium_navigation_team_crossing where 0.4 of the episodes have crowded goals (:class:`CrowdedGoals`), 0.3
    mirror every start through the centre and 0.3 draw goals over the whole goal box."""


class RobotariumNavigationTeamCrossingCrowdedNoContact(CrowdedGoals, CrossingGoals, RobotariumNavigationTeamNoContact):
    """robotarium_navigation_team_crossing_crowded with no contact forces between the robots (as in
    :class:`RobotariumNavigationTeamNoContact`): the overlap penalty alone keeps them apart, so a knot of robots is
    held apart by the policy or not at all, as deployed."""


class RobotariumNavigationTeamCrossingCrowdedPoint(DrivenPointGoals, RobotariumNavigationTeamCrossingCrowded):
    """robotarium_navigation_team_crossing_crowded whose robots are on their goals within 0.025 m
    (:class:`DrivenPointGoals`)."""


class GTernalBodies:
    """Robots whose VMAS bodies are the GTernal's, 0.11 m across, inside the 0.11 m-radius disc that the overlap penalty
    charges: VMAS's contacts stop two robots where PyBullet's deployed bodies do (centres 0.11 m apart), so pushing
    through a neighbour is as impossible as deployed, and a jam costs the -5 per overlap every step it lasts.

    Without contacts a policy learns to pass through its neighbours for a brief charge, and deployed it jams against
    them; with contacts at the whole disc (0.22 m) it learns to lean where deployed bodies do not stop it
    (docs/findings/keeping-apart.md, "What the knots are"). Mix in front of a goal scenario whose robots collide."""

    body_radius_m = GTERNAL_BODY_RADIUS_M


class RobotariumNavigationTeamCrossingCrowdedBodies(GTernalBodies, CrowdedGoals, CrossingGoals, RobotariumNavigationTeam):
    """robotarium_navigation_team_crossing_crowded with robots of the GTernal's body (:class:`GTernalBodies`)."""


GRIP_MARGIN_M = 0.005
"""Bodies whose centres are within 2 body radii and this of each other touch (VMAS's soft contacts hold a pushed pair
a little inside 2 radii)."""


def grip_contacts(previous_m: torch.Tensor, positions_m: torch.Tensor, velocities_m_s: torch.Tensor,
                  body_radius_m: float, margin_m: float = GRIP_MARGIN_M) -> tuple[torch.Tensor, torch.Tensor]:
    """The step's moves (B, n, 2) from ``previous_m`` to ``positions_m``, and the velocities, with every robot that
    touches another after the step keeping only their part along the line of centres: a robot moves towards or away
    from a body it touches, never along it. With several contacts the projections are taken one after the other."""
    moves, velocities = positions_m - previous_m, velocities_m_s.clone()
    offsets = positions_m[:, :, None] - positions_m[:, None]  # (B, n, n, 2): robot i's centre seen from robot j's
    distances = torch.linalg.vector_norm(offsets, dim=-1)
    n = positions_m.shape[1]
    touching = (distances < 2 * body_radius_m + margin_m) & ~torch.eye(n, dtype=torch.bool, device=distances.device)
    normals = offsets / distances.clamp_min(1e-9)[..., None]
    for j in range(n):
        rows = touching[:, :, j, None]
        normal = normals[:, :, j]
        moves = torch.where(rows, (moves * normal).sum(-1, keepdim=True) * normal, moves)
        velocities = torch.where(rows, (velocities * normal).sum(-1, keepdim=True) * normal, velocities)
    return previous_m + moves, velocities


def grip_walls(previous_m: torch.Tensor, positions_m: torch.Tensor, velocities_m_s: torch.Tensor,
               semidims_m: tuple[float | None, float | None]) -> tuple[torch.Tensor, torch.Tensor]:
    """The step's positions (B, n, 2) and velocities with every robot that presses into a wall keeping none of its move
    or velocity along that wall: a robot on the bound of an axis (VMAS clamped it there) whose velocity points out of
    the arena on that axis stays where it was on the other axis, with no velocity along it. Its velocity into the wall
    stays, as VMAS keeps it and as a deployed robot's integrated velocity does. In a corner, pressing both walls, it
    stands until its velocity turns inwards on one of them."""
    positions, velocities = positions_m.clone(), velocities_m_s.clone()
    for axis, bound in enumerate(semidims_m):
        if bound is None:
            continue
        pressing = (positions_m[..., axis].abs() >= bound - 1e-6) & (velocities_m_s[..., axis] * positions_m[..., axis] > 0)
        along = 1 - axis
        positions[..., along] = torch.where(pressing, previous_m[..., along], positions[..., along])
        velocities[..., along] = torch.where(pressing, torch.zeros_like(velocities[..., along]), velocities[..., along])
    return positions, velocities


class GrippingContacts:
    """Robots whose bodies, touching, cannot slide along each other, as deployed unicycles cannot.

    In VMAS a holonomic robot pushed at a glance into a neighbour resting on its goal slides around it; deployed, a
    GTernal pressed into a neighbour stays pressed, its wheels holding it sideways, until its command turns it away
    (benchmarks/push_give_way.py: in VMAS the pusher got past in every glancing push, in PyBullet in none). So a
    policy trained in VMAS learns that pushing gets through, and deployed it jams (docs/findings/keeping-apart.md,
    "Why the jams last"). Here, after VMAS's step, a robot touching another keeps only the part of its move and
    velocity along their line of centres (:func:`grip_contacts`): to get past it must back away and go around, and a
    jam lasts, at -5 per step, until it does. Mix in front of :class:`GTernalBodies`.
    With ``walls_grip`` (:class:`GrippingWalls`) the arena's walls hold a robot pressed into them as well."""

    walls_grip = False

    def env_reset_world_at(self, env_index: int | None) -> None:
        super().env_reset_world_at(env_index)
        positions = self.positions().detach().clone()
        if env_index is None or getattr(self, "_previous_positions", None) is None:
            self._previous_positions = positions
        else:
            self._previous_positions[env_index] = positions[env_index]

    def place(self, starts_m: torch.Tensor, goals_m: torch.Tensor) -> None:
        super().place(starts_m, goals_m)
        self._previous_positions = self.positions().detach().clone()

    def post_step(self) -> None:
        positions, velocities = grip_contacts(self._previous_positions, self.positions(), self.velocities(),
                                              self.team[0].shape.radius)
        bounds = (self.world.x_semidim, self.world.y_semidim)
        for axis, bound in enumerate(bounds):
            if bound is not None:
                positions[..., axis] = positions[..., axis].clamp(-bound, bound)
        if self.walls_grip:
            positions, velocities = grip_walls(self._previous_positions, positions, velocities, bounds)
        for i, agent in enumerate(self.team):
            agent.set_pos(positions[:, i], batch_index=None)
            agent.set_vel(velocities[:, i], batch_index=None)
        self._previous_positions = positions.detach().clone()
        super().post_step()


class RobotariumNavigationTeamCrossingCrowdedGripping(GrippingContacts, RobotariumNavigationTeamCrossingCrowdedBodies):
    """robotarium_navigation_team_crossing_crowded_bodies whose touching robots cannot slide along each other
    (:class:`GrippingContacts`)."""


class RobotariumNavigationTeamCrossingCrowdedDiscGripping(GrippingContacts, RobotariumNavigationTeamCrossingCrowded):
    """robotarium_navigation_team_crossing_crowded whose 0.11 m-radius discs, touching at 0.22 m, cannot slide along each
    other (:class:`GrippingContacts`): a robot pressed into another is held where the barrier certificate holds a
    deployed one (centres about 0.2 m apart: the 0.17 m safety distance of the points 0.03 m ahead), and charged the
    -5 per overlap every step it stays, until it backs away and goes round. Deployed behind the certificate the learned
    teams' unsettled robots are held exactly so, pressing at full speed towards a neighbour resting on its goal
    (docs/findings/keeping-apart.md, "The certificate holds the learned team's unsettled robots")."""


class NeighbourInTheWay:
    """A robot resting on its goal in another's way, in about 0.29 of the episodes: robot 0 starts on its goal, placed on
    robot 1's straight path (0.3-0.7 of the way along it, up to ``in_the_way_offset_m`` to either side).

    Deployed at n = 16 the learned teams' jams and misses are a robot in transit against a neighbour resting on its goal
    (docs/findings/keeping-apart.md, "What the knots are", "Gripping discs in training"), where the gated pair energy of
    the one at rest is off and only the robot in transit can go round. Four robots over the arena meet so rarely; here
    every such episode has one. ``in_the_way_share`` of the episodes whose robot 1 travels ``in_the_way_path_m`` or more
    and whose moved robot 0 keeps the parent's separations from every other start and goal are changed (4 robots on
    crossing_crowded's draws: about 0.29 of all), so the others stay the parent's draw
    (crossing, crowded or uniform). The policy is the same for every robot, so which two are chosen does not matter.
    Mix in front of a goal scenario."""

    in_the_way_share = 0.7
    in_the_way_path_m = 1.0
    in_the_way_offset_m = 0.05

    def sample_starts_and_goals(self, batch: int, n: int) -> tuple[torch.Tensor, torch.Tensor]:
        starts, goals = super().sample_starts_and_goals(batch, n)
        if n < 2:
            return starts, goals
        path = goals[:, 1] - starts[:, 1]
        length = torch.linalg.vector_norm(path, dim=-1, keepdim=True)
        along = path / length.clamp_min(1e-9)
        sideways = torch.stack([-along[:, 1], along[:, 0]], dim=-1)
        fraction = 0.3 + 0.4 * torch.rand(batch, 1)
        offset = (torch.rand(batch, 1) * 2 - 1) * self.in_the_way_offset_m
        spot = starts[:, 1] + fraction * path + offset * sideways
        start_gaps = torch.linalg.vector_norm(starts[:, 1:] - spot[:, None], dim=-1).amin(dim=-1)
        goal_gaps = torch.linalg.vector_norm(goals[:, 1:] - spot[:, None], dim=-1).amin(dim=-1)
        inside = (spot.abs() <= torch.tensor(self.goal_half_extent_m)).all(dim=-1)
        chosen = ((torch.rand(batch) < self.in_the_way_share) & (length[:, 0] >= self.in_the_way_path_m) & inside
                  & (start_gaps >= self.start_separation_m) & (goal_gaps >= self.goal_separation_m))
        starts[chosen, 0] = spot[chosen]
        goals[chosen, 0] = spot[chosen]
        return starts, goals


class RobotariumNavigationTeamCrossingCrowdedDiscGrippingInTheWay(NeighbourInTheWay,
                                                                 RobotariumNavigationTeamCrossingCrowdedDiscGripping):
    """robotarium_navigation_team_crossing_crowded_disc_gripping where about 0.29 of the episodes have a
    robot resting on its goal in another's way (:class:`NeighbourInTheWay`): gripping discs hold the one in transit
    where it presses, so it is charged until it goes round."""


class SwapCircleGoals:
    """All robots swapping through a point, in a share of the episodes: the team starts evenly on a circle (radius
    ``swap_radius_m`` or the least that keeps the starts ``start_separation_m`` apart, random phase, centre anywhere
    the circle fits in the goal box), each robot's goal the point opposite its start.

    Deployed, the learned teams' misses at n = 16 are knots of robots in transit meeting from all sides (the replay of
    docs/findings/keeping-apart.md, "Knots of robots in transit"), and benchmarks/way_round.py's swap of 6 and 8 robots
    from a circle of 0.5 m is where a learned team deadlocks behind the certificate while PD + separation gets through.
    crossing's swap mirrors starts drawn over the whole arena, so its robots meet spread out and in turn; here every
    robot meets every other at once. Mix in front of a goal scenario."""

    swap_share = 0.3
    swap_radius_m = (0.4, 0.6)

    def sample_starts_and_goals(self, batch: int, n: int) -> tuple[torch.Tensor, torch.Tensor]:
        starts, goals = super().sample_starts_and_goals(batch, n)
        least = self.start_separation_m / (2 * math.sin(math.pi / n)) if n > 1 else 0.0
        low, high = max(self.swap_radius_m[0], least), max(self.swap_radius_m[1], least)
        radius = low + (high - low) * torch.rand(batch, 1)
        room = (torch.tensor(self.goal_half_extent_m) - radius).clamp_min(0.0)  # (B, 2)
        centre = (torch.rand(batch, 2) * 2 - 1) * room
        angles = torch.rand(batch, 1) * 2 * math.pi + 2 * math.pi * torch.arange(n) / n
        offsets = radius[..., None] * torch.stack([torch.cos(angles), torch.sin(angles)], dim=-1)
        chosen = (torch.rand(batch) < self.swap_share)[:, None, None]
        return torch.where(chosen, centre[:, None] + offsets, starts), torch.where(chosen, centre[:, None] - offsets, goals)


class RobotariumNavigationTeamCrossingCrowdedDiscGrippingSwap(SwapCircleGoals,
                                                             RobotariumNavigationTeamCrossingCrowdedDiscGripping):
    """robotarium_navigation_team_crossing_crowded_disc_gripping where 0.3 of the episodes are a swap of the whole team
    through one point (:class:`SwapCircleGoals`), on gripping discs."""


class RobotariumNavigationTeamCrossingCrowdedDiscGrippingSwapInTheWay(NeighbourInTheWay, SwapCircleGoals,
                                                                     RobotariumNavigationTeamCrossingCrowdedDiscGripping):
    """robotarium_navigation_team_crossing_crowded_disc_gripping with both kinds of meeting: 0.3 of the episodes a swap
    of the whole team through one point (:class:`SwapCircleGoals`, drawn first), then a robot resting on its goal in
    another's way (:class:`NeighbourInTheWay`) wherever it fits. In a swap of radius 0.5 m or more it fits near the
    centre, so some swaps have robot 0 resting where the others cross; elsewhere it is the in-the-way draw.

    Trained apart, the swap team gets out of a knot behind the certificate but keeps far off robots at rest and stops
    short of goals beside them, and the in-the-way team passes robots at rest closely but deadlocks in the knot
    (docs/findings/keeping-apart.md, "Knots of robots in transit")."""


class GrippingWalls:
    """Walls that hold a robot pressed into them (:func:`grip_walls`), as the deployed arena's walls hold a GTernal
    pressed into them at a slant, its wheels and the wall's friction keeping it from sliding along. VMAS's walls clamp
    the centre and keep the rest of the move, so a trained robot pushed to a wall by its neighbours slides along it to
    its goal; deployed it stays (agents/unsettled.py, robots stuck at a wall: 0.4 per run at n = 16 for the first
    training on swaps and robots resting in the way, docs/findings/keeping-apart.md, "Walls that hold"). Here, pressing
    a wall costs the time it stands there, until its velocity turns away. Mix in front of :class:`GrippingContacts`."""

    walls_grip = True


class RobotariumNavigationTeamCrossingCrowdedDiscGrippingSwapInTheWayWalls(GrippingWalls,
                                                                          RobotariumNavigationTeamCrossingCrowdedDiscGrippingSwapInTheWay):
    """robotarium_navigation_team_crossing_crowded_disc_gripping_swap_in_the_way whose walls hold a robot pressed into
    them (:class:`GrippingWalls`)."""
