"""Obstacle-avoiding routes past towers, poles and houses (seed 003, task 4).

The world is 2.5D: every obstacle stands on the ground (z = 0) up to its height; a cylinder is a
tower or pole, a prism (a box or any simple polygon footprint) is a house. A route is valid when
every point of it keeps at least ``margin_m`` from every obstacle surface, stays inside the
altitude band ``[z_min_m, z_max_m]`` and the horizontal bounds, and turns by at most the allowed
heading change at each waypoint.

One job per module (each imports only the ones before it):
:mod:`.world` (obstacles, flight rules, parsing), :mod:`.clearance` (exact distances),
:mod:`.validate` (route checks), :mod:`.grid` (occupancy grid, A*), :mod:`.visibility`
(shortcuts, visibility graph, taut pulling), :mod:`.params`, :mod:`.smoothing` (fillets, corner
speeds), :mod:`.result`, :mod:`.finish` (smooth + validate + wrap), :mod:`.problem` (the 2.5D
problem), the planners :mod:`.default`, :mod:`.apf`, :mod:`.aco`, :mod:`.rrt3d`, the registry
:mod:`.planners` (:func:`plan_route`) and :mod:`.legs` (per-leg speed and gimbal settings).
This package re-exports the public names; modules inside it import each other directly.
"""

from orbitscan.core.planning.avoid.aco import AcoParams, plan_avoid_aco
from orbitscan.core.planning.avoid.apf import ApfParams, plan_avoid_apf
from orbitscan.core.planning.avoid.clearance import (
    CompiledObstacles,
    batch_segment_clearance_planar,
    clearance_at,
    horizontal_clearance,
)
from orbitscan.core.planning.avoid.default import plan_avoid
from orbitscan.core.planning.avoid.finish import finish_path, route_from_points
from orbitscan.core.planning.avoid.grid import (
    GridPath,
    OccupancyGrid,
    astar_grid,
    grid_shortest_path,
    occupancy_grid,
)
from orbitscan.core.planning.avoid.legs import (
    LegSetting,
    PhotoLimits,
    apply_leg_settings,
    plan_leg_settings,
)
from orbitscan.core.planning.avoid.params import AvoidParams
from orbitscan.core.planning.avoid.planners import PLANNERS, plan_route
from orbitscan.core.planning.avoid.problem import PlanarProblem, planar_problem
from orbitscan.core.planning.avoid.result import AvoidResult, AvoidTrace
from orbitscan.core.planning.avoid.rrt3d import OmplParams, plan_avoid_3d
from orbitscan.core.planning.avoid.smoothing import fillet_corners
from orbitscan.core.planning.avoid.validate import (
    RouteCheck,
    check_endpoints,
    heading_changes,
    validate_path,
)
from orbitscan.core.planning.avoid.visibility import visibility_shortest_path
from orbitscan.core.planning.avoid.world import (
    Cylinder,
    Obstacle,
    Prism,
    World,
    box_footprint,
    obstacle_from_mapping,
    world_from_mapping,
)

__all__ = [
    "PLANNERS",
    "AcoParams",
    "ApfParams",
    "AvoidParams",
    "AvoidResult",
    "AvoidTrace",
    "CompiledObstacles",
    "Cylinder",
    "GridPath",
    "LegSetting",
    "Obstacle",
    "OccupancyGrid",
    "OmplParams",
    "PhotoLimits",
    "PlanarProblem",
    "Prism",
    "RouteCheck",
    "World",
    "apply_leg_settings",
    "astar_grid",
    "batch_segment_clearance_planar",
    "box_footprint",
    "check_endpoints",
    "clearance_at",
    "fillet_corners",
    "finish_path",
    "grid_shortest_path",
    "heading_changes",
    "horizontal_clearance",
    "obstacle_from_mapping",
    "occupancy_grid",
    "plan_avoid",
    "plan_avoid_3d",
    "plan_avoid_aco",
    "plan_avoid_apf",
    "plan_leg_settings",
    "plan_route",
    "planar_problem",
    "route_from_points",
    "validate_path",
    "visibility_shortest_path",
    "world_from_mapping",
]
