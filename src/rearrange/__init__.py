"""rearrange: rearrangement planning with pushing (King, Cognetti and Srinivasa, ICRA 2016).

The front door is `rearrange.solve(rearrange.load_scene(name), rearrange.planner_options("hybrid"))`.
Names are imported on first use, so `import rearrange` stays cheap and loads MuJoCo only when needed
(the 3-D renderer must choose its OpenGL backend before MuJoCo is loaded).
"""

from importlib import import_module

_EXPORTS = {
    "PLANNERS": "rearrange.planner",
    "PlannerOptions": "rearrange.planner",
    "planner_options": "rearrange.planner",
    "Scene": "rearrange.scene",
    "SceneError": "rearrange.scene",
    "load_scene": "rearrange.loader",
    "Solution": "rearrange.pipeline",
    "solve": "rearrange.pipeline",
}
__all__ = sorted(_EXPORTS)
__version__ = "0.1.0"


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'rearrange' has no attribute {name!r}")
