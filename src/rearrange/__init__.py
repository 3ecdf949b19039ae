"""rearrange: rearrangement planning with pushing (King, Cognetti and Srinivasa, ICRA 2016).

The front door is `rearrange.solve.solve(load_scene(name), planner_options("hybrid"))`.
"""

from rearrange.planner import PLANNERS, PlannerOptions, planner_options
from rearrange.scene import Scene, SceneError, load_scene
from rearrange.solve import Solution, solve

__all__ = ["PLANNERS", "PlannerOptions", "Scene", "SceneError", "Solution", "load_scene", "planner_options", "solve"]
__version__ = "0.1.0"
