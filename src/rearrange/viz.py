"""Top-down pictures and animations of a planned path (cf. the ICRA 2016 paper, Fig. 2 bottom).

`draw_path` draws a scene and a path dict (the planner's JSON output) onto matplotlib axes; `render`
writes it to a .png (`render_png`) or an animated .gif (`render_gif`). Output files are written to a
temporary file beside the target and renamed at the end, so a failure never leaves a half-written file.

Robots draw themselves: each robot module gives its `outline(config)` seen from above (polygons, polylines
and bars, `rearrange.robots.Outline`) and the `trace_point(config)` whose path is traced, so this module
knows no robot type.
"""

from __future__ import annotations

import math
import os
import secrets
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # never open a window; must precede the pyplot import

import matplotlib.pyplot as plt
import numpy as np
from matplotlib import animation
from matplotlib.axes import Axes
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Patch, Polygon, Rectangle
from PIL import Image

from rearrange.robots import Robot, box_corners, make_robot
from rearrange.scene import Disk, Region, RigidBody, Scene

__all__ = [
    "draw_path",
    "draw_robot",
    "draw_tree",
    "render",
    "render_gif",
    "render_png",
]

RANDOM_COLOR = "#7b3294"  # robot-centric random actions: dashed purple
PRIMITIVE_COLOR = "#e66101"  # object-centric primitives (transit / push): solid orange
UNKNOWN_COLOR = "#999999"  # samples whose action is missing or of an unknown type
GOAL_COLOR = "#1a9850"
KEEP_CLEAR_COLOR = "#d7301f"
TARGET_COLOR = "#1a9850"
OTHER_OBJECT_COLOR = "#5b84b1"
OBSTACLE_COLOR = "black"
ROBOT_COLOR = "#333333"

PNG_DPI = 120
GIF_DPI = 80
N_FOOTPRINTS = 6  # robot drawn at this many evenly spaced instants, start and end included

_STYLE_BY_TYPE: dict[str, dict[str, Any]] = {
    "random": {"color": RANDOM_COLOR, "linestyle": (0, (4, 2.5))},
    "transit": {"color": PRIMITIVE_COLOR, "linestyle": "-"},
    "push": {"color": PRIMITIVE_COLOR, "linestyle": "-"},
}
_UNKNOWN_STYLE: dict[str, Any] = {"color": UNKNOWN_COLOR, "linestyle": "-"}


# --- robots -----------------------------------------------------------------------------------------


def _box_corners(cx: float, cy: float, yaw: float, length: float, width: float) -> list[tuple[float, float]]:
    return box_corners(cx, cy, yaw, length, width)


def draw_robot(
    ax: Axes,
    robot: Robot,
    config: Sequence[float] | np.ndarray,
    *,
    edgecolor: str = ROBOT_COLOR,
    facecolor: str = "none",
    linewidth: float = 0.8,
    alpha: float = 1.0,
    zorder: float = 5,
) -> list:
    """Draw the robot's outline at `config` (a trajectory "robot" entry, or a whole configuration); a
    `facecolor` fills its body and marks its joints."""
    outline = robot.outline(np.asarray(config, float))
    artists: list = []
    for corners in outline.polygons:
        body = Polygon(
            corners,
            closed=True,
            facecolor=facecolor,
            edgecolor=edgecolor,
            linewidth=linewidth,
            alpha=alpha,
            zorder=zorder,
        )
        ax.add_patch(body)
        artists.append(body)
    for points in outline.polylines:
        marker: dict[str, Any] = {}
        if outline.joints:
            marker = {
                "marker": "o",
                "markersize": 2.0 + linewidth,
                "markerfacecolor": edgecolor if facecolor == "none" else facecolor,
            }
        (line,) = ax.plot(
            points[:, 0],
            points[:, 1],
            color=edgecolor,
            linewidth=linewidth,
            alpha=alpha,
            zorder=zorder,
            solid_capstyle="round" if outline.joints else "butt",
            **marker,
        )
        artists.append(line)
    for bar in outline.bars:
        (line,) = ax.plot(
            bar[:, 0],
            bar[:, 1],
            color=edgecolor,
            linewidth=2.2 * linewidth,
            alpha=alpha,
            zorder=zorder,
            solid_capstyle="butt",
        )
        artists.append(line)
    return artists


# --- scene pieces -----------------------------------------------------------------------------------


def _body_patch(body: RigidBody, pose: Sequence[float], **kw):
    """A patch for a box or cylinder footprint at `pose` (x, y, yaw)."""
    x, y = float(pose[0]), float(pose[1])
    if body.shape == "cylinder":
        return Circle((x, y), body.size[0], **kw)
    return Polygon(_box_corners(x, y, float(pose[2]), body.size[0], body.size[1]), closed=True, **kw)


def _draw_static(ax: Axes, scene: Scene) -> None:
    """Bounds, obstacles, the goal regions (with heading arrows), the keep-clear regions (hatched red) and
    every movable object's start pose (dashed outline)."""
    (x0, x1), (y0, y1) = scene.bounds.x, scene.bounds.y
    ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, edgecolor="black", linewidth=1.2, zorder=1))
    for obs in scene.obstacles:
        ax.add_patch(_body_patch(obs, obs.pose, facecolor=OBSTACLE_COLOR, edgecolor=OBSTACLE_COLOR, zorder=2))
    for goal in scene.goals:
        ax.add_patch(_region_patch(goal.region, facecolor=GOAL_COLOR, alpha=0.2, edgecolor="none", zorder=1.5))
        ax.add_patch(_region_patch(goal.region, fill=False, edgecolor=GOAL_COLOR, linewidth=1.2, zorder=1.6))
        cx, cy = goal.region.center
        if len(scene.goals) > 1:
            ax.text(cx, cy, goal.object, ha="center", va="center", fontsize=6.5, color=GOAL_COLOR, zorder=1.7)
        if goal.yaw is not None and goal.yaw_tolerance is not None:  # the heading, its tolerance as two rays
            reach = 0.8 * _region_size(goal.region)
            for angle, width in (
                (goal.yaw, 1.4),
                (goal.yaw - goal.yaw_tolerance, 0.6),
                (goal.yaw + goal.yaw_tolerance, 0.6),
            ):
                ax.annotate(
                    "",
                    xy=(cx + reach * math.cos(angle), cy + reach * math.sin(angle)),
                    xytext=(cx, cy),
                    arrowprops={"arrowstyle": "->" if width > 1 else "-", "color": GOAL_COLOR, "linewidth": width},
                    zorder=1.7,
                )
    for clear in scene.keep_clear:
        ax.add_patch(
            _region_patch(
                clear.region, facecolor=KEEP_CLEAR_COLOR, alpha=0.12, edgecolor=KEEP_CLEAR_COLOR, hatch="///",
                linewidth=1.0, zorder=1.4,
            )
        )  # fmt: skip
    for obj in scene.objects:
        ax.add_patch(
            _body_patch(
                obj,
                obj.pose,
                fill=False,
                edgecolor=_object_color(scene, obj.name),
                linewidth=1.0,
                linestyle=(0, (3, 2)),
                zorder=3,
            )
        )
    pad = 0.03 * max(x1 - x0, y1 - y0)
    ax.set_xlim(x0 - pad, x1 + pad)
    ax.set_ylim(y0 - pad, y1 + pad)
    ax.set_aspect("equal")
    ax.tick_params(labelsize=7, length=2)


def _region_patch(region: Region, **kw):
    if isinstance(region, Disk):
        return Circle(region.center, region.radius, **kw)
    return Rectangle((region.x[0], region.y[0]), *region.size, **kw)


def _region_size(region: Region) -> float:
    return region.radius if isinstance(region, Disk) else min(region.size) / 2


def _object_color(scene: Scene, name: str) -> str:
    return TARGET_COLOR if any(g.object == name for g in scene.goals) else OTHER_OBJECT_COLOR


def _draw_objects_at(ax: Axes, scene: Scene, poses: dict) -> None:
    """Every movable object filled at its pose in `poses` (its start pose if absent)."""
    for obj in scene.objects:
        pose = poses.get(obj.name, obj.pose)
        color = _object_color(scene, obj.name)
        ax.add_patch(_body_patch(obj, pose, facecolor=color, edgecolor="black", linewidth=0.6, alpha=0.9, zorder=4))


def _sample_type(path: dict, sample: dict) -> str | None:
    """The action type ("random" / "transit" / "push") of a trajectory sample, or None."""
    actions = path.get("actions") or []
    idx = sample.get("action")
    if isinstance(idx, int) and not isinstance(idx, bool) and 0 <= idx < len(actions):
        return actions[idx].get("type")
    return None


def _draw_robot_path(ax: Axes, robot: Robot, path: dict, upto: int | None = None) -> None:
    """The robot's path over samples [0, upto], segment by segment coloured by action type.

    Each segment takes the action of the sample it ends at; consecutive segments of one style are drawn
    as one polyline so dashes stay continuous.
    """
    traj = path.get("trajectory") or []
    if upto is not None:
        traj = traj[: upto + 1]
    if len(traj) < 2:
        return
    pts = [robot.trace_point(np.asarray(s["robot"], float)) for s in traj]
    styles: list[dict[str, Any]] = [_STYLE_BY_TYPE.get(_sample_type(path, s) or "", _UNKNOWN_STYLE) for s in traj]
    start = 0  # index of the first point of the current run
    for i in range(1, len(traj)):
        last = i == len(traj) - 1
        if last or styles[i + 1] is not styles[i]:
            run = pts[start : i + 1]
            st = styles[i]
            ax.plot(
                [p[0] for p in run],
                [p[1] for p in run],
                color=st["color"],
                linestyle=st["linestyle"],
                linewidth=1.8,
                zorder=6,
                solid_capstyle="round",
                dash_capstyle="butt",
            )
            start = i


def _legend(ax: Axes) -> None:
    handles = [
        Line2D([], [], color=RANDOM_COLOR, linestyle=(0, (4, 2.5)), linewidth=1.8, label="random action"),
        Line2D([], [], color=PRIMITIVE_COLOR, linestyle="-", linewidth=1.8, label="object-centric primitive"),
        Patch(facecolor=(0.10, 0.60, 0.31, 0.25), edgecolor=GOAL_COLOR, label="goal"),
    ]
    ax.legend(
        handles=handles,
        loc="upper center",
        bbox_to_anchor=(0.5, -0.06),
        ncol=3,
        frameon=False,
        fontsize=7.5,
        handlelength=2.6,
        columnspacing=1.4,
    )


def _title(scene: Scene, path: dict) -> str:
    name = (path.get("scene") or {}).get("name") or scene.name
    planner = (path.get("planner") or {}).get("name", "?")
    plan_time = (path.get("stats") or {}).get("plan_time")
    outcome = "solved" if path.get("solved") else "not solved"
    if isinstance(plan_time, (int, float)):
        outcome += f" in {plan_time:.2f} s" if path.get("solved") else f" after {plan_time:.2f} s"
    stats = path.get("stats") or {}
    before, after = stats.get("cost_before"), stats.get("cost_after")
    if isinstance(before, (int, float)) and isinstance(after, (int, float)) and before != after:
        unit = "m" if stats.get("shortcut_cost") == "length" else "s"
        outcome += f" \u00b7 shortcut {before:.1f} \u2192 {after:.1f} {unit}"
    return f"{name}\nplanner: {planner} \u00b7 {outcome}"


def _even_indices(n: int, k: int) -> list[int]:
    """At most k evenly spaced indices in [0, n-1], the last always included (the first too if k > 1)."""
    if n <= 0:
        return []
    k = max(1, min(n, int(k)))
    if k == 1:
        return [n - 1]
    return sorted({round(j * (n - 1) / (k - 1)) for j in range(k)})


# --- public API -------------------------------------------------------------------------------------


def draw_path(scene: Scene, path: dict, ax: Axes | None = None, robot: Robot | None = None) -> Axes:
    """Draw the scene and the planned path top-down onto `ax` (a new figure if None); return the axes.

    Shows the bounds, obstacles (black), the goal disk, each movable object at its start pose (dashed
    outline) and end pose (filled; the goal's object green), the robot's path coloured by action type
    and the robot at a few evenly spaced instants, plus a legend and a title.
    """
    robot = robot or make_robot(scene)
    if ax is None:
        _, ax = plt.subplots(figsize=_figsize(scene), layout="constrained")
    _draw_static(ax, scene)
    traj = path.get("trajectory") or []
    _draw_objects_at(ax, scene, dict(traj[-1].get("objects") or {}) if traj else {})
    _draw_robot_path(ax, robot, path)
    idx = _even_indices(len(traj), N_FOOTPRINTS)
    for i in idx:
        ends = i in (idx[0], idx[-1])
        draw_robot(
            ax,
            robot,
            traj[i]["robot"],
            edgecolor=ROBOT_COLOR if ends else "#777777",
            linewidth=1.1 if ends else 0.7,
            zorder=5,
        )
    if not traj:  # no trajectory: still show where the robot starts
        draw_robot(ax, robot, robot.start_config(scene), edgecolor=ROBOT_COLOR, linewidth=1.1, zorder=5)
    _legend(ax)
    ax.set_title(_title(scene, path), fontsize=9)
    return ax


def _figsize(scene: Scene, width: float = 6.0) -> tuple[float, float]:
    (x0, x1), (y0, y1) = scene.bounds.x, scene.bounds.y
    aspect = (y1 - y0) / max(x1 - x0, 1e-9)
    return width, min(max(width * aspect, 2.5), 9.0) + 1.0  # +1 in for title and legend


def _atomic_write(out_path: str | os.PathLike, write: Callable[[str], None]) -> None:
    """Call write(tmp) on a temporary file beside out_path (same suffix), then rename it into place."""
    out = Path(out_path)
    # a fresh name rather than mkstemp, so the file gets the usual umask permissions, not 0600
    tmp = out.with_name(f".{out.name}.{secrets.token_hex(4)}.tmp{out.suffix}")
    try:
        write(str(tmp))
        os.replace(tmp, out)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def render_png(scene: Scene, path: dict, out_path: str | os.PathLike, robot: Robot | None = None, tree=None) -> None:
    """Write the `draw_path` picture as a PNG (dpi 120), over the search tree `tree` (a
    `rearrange.tree_file.SearchTree`) if given."""
    fig, ax = plt.subplots(figsize=_figsize(scene), layout="constrained")
    try:
        if tree is not None:
            draw_tree(ax, scene, tree)
        draw_path(scene, path, ax=ax, robot=robot)
        _atomic_write(out_path, lambda tmp: fig.savefig(tmp, format="png", dpi=PNG_DPI))
    finally:
        plt.close(fig)


class _CanvasPillowWriter(animation.PillowWriter):
    """A PillowWriter that takes each frame from the already drawn Agg canvas.

    The stock `grab_frame` redraws the whole figure (axes, ticks, title, legend) for every frame; here the
    caller blits only the moving artists onto a saved background, several times faster.
    """

    def setup(self, fig, outfile, dpi=None):
        super().setup(fig, outfile, dpi=dpi)
        self.images: list[Image.Image] = []

    def grab_frame(self, **savefig_kwargs):
        canvas = self.fig.canvas
        width, height = canvas.get_width_height(physical=True)
        rgba = Image.frombuffer("RGBA", (width, height), bytes(canvas.buffer_rgba()), "raw", "RGBA", 0, 1)  # type: ignore[attr-defined]
        self.images.append(rgba.convert("RGB"))

    def finish(self):
        if not self.images:
            raise RuntimeError("no frames were drawn")
        self.images[0].save(
            self.outfile,
            format="GIF",
            save_all=True,
            append_images=self.images[1:],
            duration=int(1000 / self.fps),
            loop=0,
        )


def render_gif(
    scene: Scene,
    path: dict,
    out_path: str | os.PathLike,
    fps: int = 10,
    max_frames: int = 150,
    robot: Robot | None = None,
) -> None:
    """Write an animated GIF: the static scene, the path so far, and the robot and objects at each frame's time.

    The trajectory is subsampled evenly to at most `max_frames` frames (first and last kept).
    """
    robot = robot or make_robot(scene)
    traj = path.get("trajectory") or []
    frames: list[int | None] = [*_even_indices(len(traj), max_frames)] or [None]  # None: no trajectory
    fig, ax = plt.subplots(figsize=_figsize(scene, width=5.0), dpi=GIF_DPI, layout="constrained")
    try:
        _draw_static(ax, scene)
        _legend(ax)
        ax.set_title(_title(scene, path), fontsize=9)
        clock = ax.text(
            0.01,
            0.99,
            "t = 0.0 s  \u00b7  transit",
            transform=ax.transAxes,
            ha="left",
            va="top",
            fontsize=7.5,
            zorder=10,
            bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.7, "pad": 1.5},
        )
        fig.canvas.draw()  # lay out once, then freeze: no layout engine means no extra draw per frame
        with matplotlib.rc_context({"figure.autolayout": False, "figure.constrained_layout.use": False}):
            fig.set_layout_engine(None)
        clock.set_animated(True)  # animated artists are left out of full draws: drawn per frame below
        static = set(ax.get_children())
        fig.canvas.draw()
        background = fig.canvas.copy_from_bbox(fig.bbox)  # type: ignore[attr-defined]  # Agg

        def draw_frame(i: int | None) -> None:
            for artist in set(ax.get_children()) - static:  # drop the previous frame's moving artists
                artist.remove()
            fig.canvas.restore_region(background)  # type: ignore[attr-defined]
            if i is None:
                _draw_objects_at(ax, scene, {})
                start = robot.start_config(scene)
                draw_robot(ax, robot, start, edgecolor=ROBOT_COLOR, facecolor="#f4a582", linewidth=1.0, zorder=7)
                clock.set_text("no trajectory")
            else:
                sample = traj[i]
                _draw_robot_path(ax, robot, path, upto=i)
                _draw_objects_at(ax, scene, dict(sample.get("objects") or {}))
                draw_robot(
                    ax, robot, sample["robot"], edgecolor=ROBOT_COLOR, facecolor="#f4a582", linewidth=1.0, zorder=7
                )
                kind = _sample_type(path, sample) or "?"
                if kind == "push":
                    kind += f" {path['actions'][sample['action']].get('object', '')}".rstrip()
                clock.set_text(f"t = {float(sample.get('t', 0.0)):.1f} s  \u00b7  {kind}")
            moving = (set(ax.get_children()) - static) | {clock}
            for artist in sorted(moving, key=lambda a: a.get_zorder()):
                ax.draw_artist(artist)

        def write(tmp: str) -> None:
            writer = _CanvasPillowWriter(fps=fps)
            writer.setup(fig, tmp, dpi=GIF_DPI)
            for i in frames:
                draw_frame(i)
                writer.grab_frame()
            writer.finish()

        _atomic_write(out_path, write)
    finally:
        plt.close(fig)


def render(scene: Scene, path: dict, out_path: str | os.PathLike, robot: Robot | None = None) -> None:
    """Write the picture (.png) or animation (.gif) of `path`, chosen by out_path's suffix (with the
    scene's `robot`, built if not given)."""
    suffix = Path(out_path).suffix.lower()
    if suffix == ".png":
        render_png(scene, path, out_path, robot)
    elif suffix == ".gif":
        render_gif(scene, path, out_path, robot=robot)
    else:
        raise ValueError(f"{out_path}: output must end in .png or .gif")


def render_3d(
    scene: Scene,
    path: dict,
    out_path: str | os.PathLike,
    max_frames: int = 80,
    fps: int = 10,
    size: tuple[int, int] = (640, 480),
) -> None:
    """Frames from MuJoCo's own renderer: the final state as a PNG, or the whole path as a GIF.

    Needs an OpenGL backend (EGL or OSMesa, chosen with MUJOCO_GL); raises RuntimeError without one.
    """
    from rearrange.world import World, physics_for

    suffix = Path(out_path).suffix.lower()
    if suffix not in (".png", ".gif"):
        raise ValueError(f"{out_path}: output must end in .png or .gif")
    traj = path.get("trajectory") or []
    names = scene.object_names()
    physics = physics_for(scene)
    robot = make_robot(scene, physics.timestep)
    if traj:
        picks = _even_indices(len(traj), max_frames) if suffix == ".gif" else [len(traj) - 1]
        configs: list = [list(traj[i]["robot"]) + [v for n in names for v in traj[i]["objects"][n]] for i in picks]
    else:
        from rearrange.robots import start_configuration

        configs = [start_configuration(scene, robot)]
    with World(scene, robot, physics) as world:
        frames = [Image.fromarray(f) for f in world.render_frames(np.array(configs, float), *size)]
    if suffix == ".png":
        _atomic_write(out_path, lambda tmp: frames[-1].save(tmp, format="PNG"))
    else:
        _atomic_write(
            out_path,
            lambda tmp: frames[0].save(
                tmp, format="GIF", save_all=True, append_images=frames[1:], duration=int(1000 / fps), loop=0
            ),
        )


def draw_tree(ax: Axes, scene: Scene, tree) -> None:
    """Draw a search tree (`rearrange.tree_file.SearchTree`) beneath a path: the robot's position at every node
    joined to its parent's, and the goal object's where it moved, each edge coloured by its action type."""
    from matplotlib.collections import LineCollection

    from rearrange.view import ACTION_COLORS, robot_view

    dof = int(tree.meta["dof"])
    cols = slice(dof + 3 * scene.target_index, dof + 3 * scene.target_index + 2)
    robot_xy = robot_view(scene, tree.configs[:, :dof]).point
    object_xy = tree.configs[:, cols]
    child = np.arange(1, tree.size)
    parent = tree.parents[1:]
    kinds = np.array(tree.edge_type_names()[1:])
    for xy, width, alpha, z, moving_only in ((robot_xy, 0.5, 0.45, 1.7, False), (object_xy, 0.8, 0.7, 1.75, True)):
        segments = np.stack([xy[parent], xy[child]], axis=1)
        moved = np.abs(segments[:, 1] - segments[:, 0]).sum(axis=1) > 1e-3
        for kind in ("random", "transit", "push"):
            pick = (kinds == kind) & (moved if moving_only else True)
            if pick.any():
                ax.add_collection(
                    LineCollection(segments[pick], colors=ACTION_COLORS[kind], linewidths=width, alpha=alpha, zorder=z)
                )
    ax.scatter(robot_xy[:, 0], robot_xy[:, 1], s=1.5, c="#555555", alpha=0.5, linewidths=0, zorder=1.72)
    ax.text(
        0.99,
        0.01,
        f"tree: {tree.size} nodes, {len(tree.samples)} extensions",
        transform=ax.transAxes,
        ha="right",
        va="bottom",
        fontsize=7,
        zorder=10,
        bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.7, "pad": 1.5},
    )
