"""Training scenarios, one file each, registered by name (the VMAS plug-in shape)."""

from __future__ import annotations

from world.scenarios.goal_team import GoalTeamScenario
from world.scenarios.navigation import Navigation
from world.scenarios.robotarium_navigation import RobotariumNavigation

SCENARIOS: dict[str, type[GoalTeamScenario]] = {
    "navigation": Navigation,
    "robotarium_navigation": RobotariumNavigation,
}
