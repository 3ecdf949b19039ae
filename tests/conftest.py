"""Shared helpers: small KRex scenes built in code."""

from __future__ import annotations

import pytest

from rearrange.scene import Bounds, Goal, MovableObject, Obstacle, RobotSpec, Scene


def krex_scene(robot=(2.0, 5.0, 0.0), objects=None, obstacles=(), goal=("box", (12.0, 5.0), 0.5),
               name="test-scene") -> Scene:
    """A 15 x 10 m floor with the car and, by default, one 10 kg box straight ahead."""
    if objects is None:
        objects = (MovableObject("box", "box", (0.5, 0.5), (6.0, 5.0, 0.0), 10.0),)
    return Scene(name, "", Bounds((0.0, 15.0), (0.0, 10.0)), RobotSpec("krex", tuple(robot)), tuple(objects),
                 tuple(obstacles), Goal(goal[0], tuple(goal[1]), goal[2]))


def wall(x: float, y: float = 5.0, length: float = 4.0, name: str = "wall") -> Obstacle:
    return Obstacle(name, "box", (0.3, length), (x, y, 0.0))


def run_cli(capsys, *argv):
    """Run the `rearrange` command line in-process: (exit code, stdout, stderr)."""
    from rearrange.cli import main

    try:
        code = main(list(argv))
    except SystemExit as exc:  # argparse errors exit directly
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.fixture
def scene_factory():
    return krex_scene
