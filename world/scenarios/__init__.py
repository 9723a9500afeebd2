"""Training scenarios, one file each, registered by name (the VMAS plug-in shape)."""

from __future__ import annotations

from world.scenarios.adversarial import Adversarial
from world.scenarios.food_collection import FoodCollection
from world.scenarios.grassland import Grassland
from world.scenarios.navigation import Navigation
from world.scenarios.reverse_transport import ReverseTransport
from world.scenarios.robotarium_navigation import RobotariumNavigation
from world.scenarios.robotarium_navigation_native import (RobotariumNavigationNative, RobotariumNavigationTeam,
                                                        RobotariumNavigationTeamCrossing, RobotariumNavigationTeamCrossingCrowded,
                                                        RobotariumNavigationTeamCrossingCrowdedBodies,
                                                        RobotariumNavigationTeamCrossingCrowdedDiscGripping,
                                                        RobotariumNavigationTeamCrossingCrowdedDiscGrippingInTheWay,
                                                        RobotariumNavigationTeamCrossingCrowdedDiscGrippingSwap,
                                                        RobotariumNavigationTeamCrossingCrowdedDiscGrippingSwapInTheWay,
                                                        RobotariumNavigationTeamCrossingCrowdedDiscGrippingSwapInTheWayWalls,
                                                        RobotariumNavigationTeamCrossingCrowdedGripping,
                                                        RobotariumNavigationTeamCrossingCrowdedNoContact, RobotariumNavigationTeamCrossingCrowdedPoint,
                                                        RobotariumNavigationTeamCrossingKeepApart,
                                                        RobotariumNavigationTeamKeepApart, RobotariumNavigationTeamNoContact,
                                                        RobotariumNavigationTeamCrossingUnicycle, RobotariumNavigationTeamNoContactKeepApart,
                                                        RobotariumNavigationTeamUnicycle)
from world.scenarios.sampling import Sampling
from world.scenarios.team_scenario import TeamScenario

SCENARIOS: dict[str, type[TeamScenario]] = {
    "navigation": Navigation,
    "robotarium_navigation": RobotariumNavigation,
    "robotarium_navigation_native": RobotariumNavigationNative,
    "robotarium_navigation_team": RobotariumNavigationTeam,
    "robotarium_navigation_team_no_contact": RobotariumNavigationTeamNoContact,
    "robotarium_navigation_team_keep_apart": RobotariumNavigationTeamKeepApart,
    "robotarium_navigation_team_no_contact_keep_apart": RobotariumNavigationTeamNoContactKeepApart,
    "robotarium_navigation_team_crossing": RobotariumNavigationTeamCrossing,
    "robotarium_navigation_team_crossing_crowded": RobotariumNavigationTeamCrossingCrowded,
    "robotarium_navigation_team_crossing_crowded_point": RobotariumNavigationTeamCrossingCrowdedPoint,
    "robotarium_navigation_team_crossing_crowded_no_contact": RobotariumNavigationTeamCrossingCrowdedNoContact,
    "robotarium_navigation_team_crossing_crowded_bodies": RobotariumNavigationTeamCrossingCrowdedBodies,
    "robotarium_navigation_team_crossing_crowded_gripping": RobotariumNavigationTeamCrossingCrowdedGripping,
    "robotarium_navigation_team_crossing_crowded_disc_gripping": RobotariumNavigationTeamCrossingCrowdedDiscGripping,
    "robotarium_navigation_team_crossing_crowded_disc_gripping_in_the_way": RobotariumNavigationTeamCrossingCrowdedDiscGrippingInTheWay,
    "robotarium_navigation_team_crossing_crowded_disc_gripping_swap": RobotariumNavigationTeamCrossingCrowdedDiscGrippingSwap,
    "robotarium_navigation_team_crossing_crowded_disc_gripping_swap_in_the_way":
        RobotariumNavigationTeamCrossingCrowdedDiscGrippingSwapInTheWay,
    "robotarium_navigation_team_crossing_crowded_disc_gripping_swap_in_the_way_walls":
        RobotariumNavigationTeamCrossingCrowdedDiscGrippingSwapInTheWayWalls,
    "robotarium_navigation_team_crossing_keep_apart": RobotariumNavigationTeamCrossingKeepApart,
    "robotarium_navigation_team_unicycle": RobotariumNavigationTeamUnicycle,
    "robotarium_navigation_team_crossing_unicycle": RobotariumNavigationTeamCrossingUnicycle,
    "reverse_transport": ReverseTransport,
    "sampling": Sampling,
    "food_collection": FoodCollection,
    "grassland": Grassland,
    "adversarial": Adversarial,
}
