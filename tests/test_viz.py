"""Tests for rearrange.viz: PNG and GIF output from a small hand-built scene and a synthetic path."""

from __future__ import annotations

import math

import numpy as np
import pytest
from PIL import Image

from rearrange import viz
from rearrange.robots.krex import KRexSpec
from rearrange.scene import Bounds, Goal, MovableObject, Obstacle, Scene


def make_scene() -> Scene:
    return Scene(
        name="viz-test",
        description="two objects, two obstacles",
        bounds=Bounds(x=(0.0, 6.0), y=(0.0, 4.0)),
        robot=KRexSpec(pose=(0.8, 1.0, 0.0)),
        objects=(
            MovableObject(name="box", shape="box", size=(0.5, 0.4), pose=(3.2, 1.0, 0.0), mass=5.0),
            MovableObject(name="can", shape="cylinder", size=(0.2,), pose=(1.5, 3.0, 0.0), mass=2.0),
        ),
        obstacles=(
            Obstacle(name="wall", shape="box", size=(2.0, 0.6), pose=(3.0, 3.0, 0.0)),
            Obstacle(name="post", shape="cylinder", size=(0.3,), pose=(4.8, 2.6, 0.0)),
        ),
        goals=(Goal.disk("box", (5.0, 1.0), 0.5),),
    )


def make_path(solved: bool = True) -> dict:
    """Three actions (random, transit, push box) over 3 s, sampled at 10 Hz (31 samples)."""
    actions = [
        {"type": "random", "duration": 1.0, "start_time": 0.0},
        {"type": "transit", "duration": 1.0, "start_time": 1.0},
        {"type": "push", "object": "box", "duration": 1.0, "start_time": 2.0},
    ]
    trajectory = []
    for k in range(31):
        t = k / 10
        # the car wanders up and back down (random), drives to behind the box (transit), then pushes it
        if t <= 1.0:
            robot = [0.8 + 0.6 * t, 1.0 + 0.8 * math.sin(math.pi * t), 0.6 * math.cos(math.pi * t)]
        elif t <= 2.0:
            robot = [1.4 + 0.8 * (t - 1.0), 1.0, 0.0]
        else:
            robot = [2.2 + 1.6 * (t - 2.0), 1.0, 0.0]
        box_x = 3.2 + max(0.0, robot[0] - 2.2)
        action = 0 if t < 1.0 else 1 if t < 2.0 else 2
        trajectory.append(
            {"t": t, "robot": robot, "action": action, "objects": {"box": [box_x, 1.0, 0.0], "can": [1.5, 3.0, 0.0]}}
        )
    return {
        "solved": solved,
        "scene": {"name": "viz-test", "path": "viz-test.toml", "sha256": "0" * 64},
        "planner": {"name": "hybrid"},
        "stats": {"plan_time": 1.23},
        "actions": actions,
        "trajectory": trajectory,
    }


def _has_color(pixels: np.ndarray, hex_color: str, tol: int = 30) -> int:
    """Number of pixels within `tol` (per channel) of hex_color."""
    target = np.array([int(hex_color[i : i + 2], 16) for i in (1, 3, 5)])
    return int((np.abs(pixels[..., :3].astype(int) - target).max(axis=-1) <= tol).sum())


def test_png_is_a_valid_image_with_path_and_obstacle_colours(tmp_path):
    out = tmp_path / "plan.png"
    viz.render(make_scene(), make_path(), out)
    assert out.is_file()
    with Image.open(out) as im:
        assert im.format == "PNG"
        assert im.width >= 400 and im.height >= 300
        pixels = np.asarray(im.convert("RGB"))
    assert _has_color(pixels, viz.PRIMITIVE_COLOR) > 50  # transit / push segments, orange
    assert _has_color(pixels, viz.RANDOM_COLOR) > 50  # random action segments, purple
    assert _has_color(pixels, "#000000", tol=10) > 500  # filled obstacles
    assert list(tmp_path.iterdir()) == [out]  # no temporary file left beside it


def test_unsolved_path_without_stats_still_draws(tmp_path):
    path = make_path(solved=False)
    del path["stats"]
    ax = viz.draw_path(make_scene(), path)
    assert "not solved" in ax.get_title()
    assert "viz-test" in ax.get_title() and "hybrid" in ax.get_title()
    viz.plt.close(ax.figure)


def test_gif_has_several_frames(tmp_path):
    out = tmp_path / "plan.gif"
    viz.render(make_scene(), make_path(), out)
    with Image.open(out) as im:
        assert im.format == "GIF"
        assert im.n_frames > 1
    assert list(tmp_path.iterdir()) == [out]


def test_gif_frames_are_capped(tmp_path):
    out = tmp_path / "short.gif"
    viz.render_gif(make_scene(), make_path(), out, fps=5, max_frames=4)
    with Image.open(out) as im:
        assert 1 < im.n_frames <= 4


@pytest.mark.parametrize("name", ["plan.jpg", "plan", "plan.png.txt"])
def test_bad_suffix_raises_and_writes_nothing(tmp_path, name):
    with pytest.raises(ValueError, match=r"output must end in \.png or \.gif"):
        viz.render(make_scene(), make_path(), tmp_path / name)
    assert list(tmp_path.iterdir()) == []


def test_failure_mid_render_leaves_no_file(tmp_path, monkeypatch):
    from rearrange.robots.krex import KRex

    def broken_outline(self, config):
        raise RuntimeError("outline failed")

    monkeypatch.setattr(KRex, "outline", broken_outline)
    with pytest.raises(RuntimeError, match="outline failed"):
        viz.render(make_scene(), make_path(), tmp_path / "plan.gif")
    assert list(tmp_path.iterdir()) == []


def test_unknown_robot_type_is_a_clear_error(tmp_path):
    from dataclasses import replace

    scene = make_scene()
    scene = replace(scene, robot=replace(scene.robot, type="pr2"))
    with pytest.raises(ValueError, match=r"unknown robot type 'pr2'"):
        viz.render(scene, make_path(), tmp_path / "plan.png")
    assert list(tmp_path.iterdir()) == []


def test_the_robot_draws_its_own_outline_and_traced_point(monkeypatch):
    from rearrange.robots import Outline
    from rearrange.robots.krex import KRex

    calls = []

    def dot(self, config):
        calls.append(tuple(config[:2]))
        return Outline(polylines=(np.array([[config[0], config[1]], [config[0] + 0.01, config[1]]]),))

    monkeypatch.setattr(KRex, "outline", dot)
    monkeypatch.setattr(KRex, "trace_point", lambda self, config: (config[0], config[1] + 0.1))
    ax = viz.draw_path(make_scene(), make_path())
    assert calls[0] == (0.8, 1.0) and calls[-1] == pytest.approx((3.8, 1.0))  # start and end included
    assert 3 <= len(calls) <= viz.N_FOOTPRINTS
    first_line = next(line for line in ax.lines if line.get_color() == viz.RANDOM_COLOR)
    assert first_line.get_ydata()[0] == pytest.approx(1.1)  # the robot's traced point, not the raw pose
    viz.plt.close(ax.figure)
