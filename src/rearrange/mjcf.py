"""The MJCF of a scene: the robot's fragment, the objects on planar joints, the static obstacles in one body,
the goal and keep-clear regions as visual sites, and the sensors the validity check reads.

`rearrange.world` compiles it; building the text needs no MuJoCo.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from rearrange.robots import Robot
from rearrange.scene import Disk, Scene

if TYPE_CHECKING:
    from rearrange.world import PhysicsOptions

__all__ = ["build_mjcf"]


def build_mjcf(scene: Scene, robot: Robot, options: PhysicsOptions) -> str:
    """The scene's MJCF: the robot's fragment, planar objects, static obstacles in one body, sensors."""
    z0 = robot.surface_height
    hh = robot.object_half_height
    # All static obstacles are geoms of one jointless body, so one contact sensor between the robot's
    # subtree and that body reports any robot-obstacle contact inside the batched roll-out. A clearance is
    # MuJoCo's contact gap: pairs closer than it are detected as inactive contacts (no force), which the
    # sensor counts too.
    gap = {"gap": repr(options.clearance)} if options.clearance > 0 else {}
    surface_class, surface = "", robot.mjcf_obstacle_geoms(scene)
    if options.surface_clearance > 0:  # the robot's obstacle geoms take the gap from a default class
        surface_class = (
            f'\n  <default><default class="surface"><geom gap="{options.surface_clearance!r}"/></default></default>'
        )
        surface = f'      <frame childclass="surface">\n{surface}\n      </frame>'

    obstacles = "\n".join(
        "      "
        + _geom(
            o.shape,
            o.size,
            hh,
            name=f"obstacle_{i}",
            pos=f"{o.pose[0]!r} {o.pose[1]!r} {z0 + hh!r}",
            euler=f"0 0 {o.pose[2]!r}",
            rgba="0.1 0.1 0.1 1",
            **gap,
        )
        for i, o in enumerate(scene.obstacles)
    )
    objects = []
    for i, o in enumerate(scene.objects):
        # Quasistatic objects: damping and dry friction scaled with mass, so a pushed object stops
        # within a few millimetres of the robot stopping (see the physics notes); `perturbed_model` relies on
        # this proportionality.
        damp, loss = 50.0 * o.mass, 5.0 * o.mass
        objects.append(
            f'    <body name="object_{i}" pos="0 0 {z0 + hh!r}">\n'
            f'      <joint name="object_{i}_x" type="slide" axis="1 0 0" damping="{damp!r}" frictionloss="{loss!r}"/>\n'
            f'      <joint name="object_{i}_y" type="slide" axis="0 1 0" damping="{damp!r}" frictionloss="{loss!r}"/>\n'
            f'      <joint name="object_{i}_yaw" type="hinge" axis="0 0 1" damping="{2.0 * o.mass!r}" '
            f'frictionloss="{1.0 * o.mass!r}"/>\n'
            f"      {_geom(o.shape, o.size, hh, name=f'object_{i}', mass=repr(o.mass), rgba='0.2 0.6 0.9 1')}\n"
            f"    </body>"
        )
    return f"""<mujoco model="{scene.name}">
  <compiler angle="radian"/>
  <option timestep="{options.timestep!r}" integrator="implicitfast" iterations="{options.solver_iterations}"
          ls_iterations="{options.ls_iterations}">{'<flag sleep="enable"/>' if options.sleep else ""}</option>
  <visual><headlight ambient="0.4 0.4 0.4" diffuse="0.6 0.6 0.6"/></visual>{surface_class}
  <worldbody>
    <geom name="floor" type="plane" size="{_floor_size(scene)}" pos="{_floor_center(scene)}" contype="0" conaffinity="0"
          rgba="0.85 0.85 0.8 1"/>
{_region_sites(scene, z0)}
{robot.mjcf_body(scene)}
    <body name="obstacles">
{obstacles}
{surface}
    </body>
{chr(10).join(objects)}
  </worldbody>
  <actuator>
{robot.mjcf_actuators(scene)}
  </actuator>
  <sensor>
    <contact name="robot_obstacle" subtree1="{robot.root_body}" body2="obstacles" data="found"/>
    <contact name="min_distance" data="dist" reduce="mindist" num="1"/>
{robot.mjcf_sensors(scene)}
  </sensor>
</mujoco>
"""


def _geom(shape: str, size: tuple[float, ...], half_height: float, **attrs: str) -> str:
    extra = " ".join(f'{k}="{v}"' for k, v in attrs.items())
    if shape == "cylinder":
        return f'<geom type="cylinder" size="{size[0]!r} {half_height!r}" {extra}/>'
    return f'<geom type="box" size="{size[0] / 2!r} {size[1] / 2!r} {half_height!r}" {extra}/>'


def _floor_center(scene: Scene) -> str:
    return f"{sum(scene.bounds.x) / 2!r} {sum(scene.bounds.y) / 2!r} 0"


def _floor_size(scene: Scene) -> str:
    # visual only (no contact): a margin around the bounds so the arm's base stands on it too
    return f"{(scene.bounds.x[1] - scene.bounds.x[0]) / 2 + 1.5!r} {(scene.bounds.y[1] - scene.bounds.y[0]) / 2 + 1.5!r} 0.1"


def _region_sites(scene: Scene, z0: float) -> str:
    """Visual sites (no physics) for the goal regions (green) and keep-clear regions (red)."""
    sites = []
    regions = [(f"goal_{i}", g.region, "0.1 0.7 0.2 0.5") for i, g in enumerate(scene.goals)]
    regions += [(f"keep_clear_{i}", k.region, "0.8 0.2 0.2 0.35") for i, k in enumerate(scene.keep_clear)]
    for name, region, rgba in regions:
        cx, cy = region.center
        if isinstance(region, Disk):
            shape = f'type="cylinder" size="{region.radius!r} 0.002"'
        else:
            width, height = region.size
            shape = f'type="box" size="{width / 2!r} {height / 2!r} 0.002"'
        sites.append(f'    <site name="{name}" {shape} pos="{cx!r} {cy!r} {z0 + 0.003!r}" rgba="{rgba}"/>')
    return "\n".join(sites)
