"""The paper's numbers, written here by hand (King, Cognetti and Srinivasa, ICRA 2016, section IV): the car's
random controls (v in [-0.5, 0.5] m/s, steering within the Dubins limit, durations 0.5 to 5 s), its speed in
the simulation, the goal radii (0.5 m for the car, 0.1 m for HERB) and the car's 15 m x 10 m world."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rearrange import load_scene
from rearrange.robots import Action, make_robot
from rearrange.scene import bundled_scene_names
from rearrange.world import World

# the paper's scenes: one disk goal each (the bundled multi-goal, keep-clear, hard and pusher scenes are tested apart)
PAPER_SCENES = [
    n for n in bundled_scene_names() if n.split("-")[0] in ("krex", "herb") and n.split("-")[1] in ("easy", "difficult")
]

DT = 0.01  # s, the car's physics time step


def car_scene(tmp_path, max_speed=0.5, max_steer=0.6, wheelbase=0.8, objects=True):
    """The paper's car in an open 15 x 10 m world, its limits written out in the TOML."""
    text = f"""
name = "paper-car"
[world]
bounds = {{ x = [0.0, 15.0], y = [0.0, 10.0] }}
[robot]
type = "krex"
pose = [2.0, 5.0, 0.0]
max_speed = {max_speed}
max_steer = {max_steer}
wheelbase = {wheelbase}
[[objects]]
name = "box"
shape = "box"
size = [0.5, 0.5]
pose = [{6.0 if objects else 13.0}, {5.0 if objects else 9.0}, 0.0]
[goal]
object = "box"
center = [12.0, 5.0]
radius = 0.5
"""
    path = tmp_path / "paper-car.toml"
    path.write_text(text)
    return load_scene(str(path))


def binomial_bounds(n: int, p: float, sigmas: float = 5.0) -> tuple[float, float]:
    """Counts of n Bernoulli(p) trials within `sigmas` standard deviations of the mean."""
    sd = math.sqrt(n * p * (1 - p))
    return n * p - sigmas * sd, n * p + sigmas * sd


def test_random_controls_of_the_car_stay_in_the_papers_ranges_and_fill_them(tmp_path):
    robot = make_robot(car_scene(tmp_path), DT)
    actions = robot.random_actions(np.random.default_rng(0), 4000)
    v = np.array([a.params["v"] for a in actions])
    steer = np.array([a.params["steer"] for a in actions])
    seconds = np.array([a.steps for a in actions]) * DT
    assert {a.type for a in actions} == {"random"}
    assert v.min() >= -0.5 and v.max() <= 0.5
    assert v.min() < -0.49 and v.max() > 0.49  # the whole range, not a part of it
    assert steer.min() >= -0.6 and steer.max() <= 0.6
    assert steer.min() < -0.59 and steer.max() > 0.59
    assert seconds.min() >= 0.5 - DT / 2 and seconds.max() <= 5.0 + DT / 2  # rounded to whole steps
    assert seconds.min() < 0.52 and seconds.max() > 4.98
    # uniform: half of each range on either side of its middle
    low, high = binomial_bounds(4000, 0.5)
    for values, middle in ((v, 0.0), (steer, 0.0), (seconds, 2.75)):
        assert low <= np.sum(values < middle) <= high
    # and a quarter in the top quarter of the speeds
    low, high = binomial_bounds(4000, 0.25)
    assert low <= np.sum(v > 0.25) <= high


def test_a_slower_car_with_a_tighter_steering_limit_samples_within_its_own_limits(tmp_path):
    robot = make_robot(car_scene(tmp_path, max_speed=0.3, max_steer=0.4), DT)
    actions = robot.random_actions(np.random.default_rng(1), 2000)
    v = np.array([a.params["v"] for a in actions])
    steer = np.array([a.params["steer"] for a in actions])
    assert -0.3 <= v.min() < -0.29 and 0.29 < v.max() <= 0.3
    assert -0.4 <= steer.min() < -0.39 and 0.39 < steer.max() <= 0.4


def test_the_car_never_drives_faster_than_half_a_metre_per_second(tmp_path):
    scene = car_scene(tmp_path, objects=False)
    robot = make_robot(scene, DT)
    actions = robot.random_actions(np.random.default_rng(2), 12)
    with World(scene, robot) as world:
        start = world.start_config()
        out = world.simulate(start[None], [robot.controls([a], start[:3]) for a in actions])
    fastest = 0.0
    for i in range(len(actions)):
        xy = np.vstack([start[None, :2], out.qpos[i][:, :2]])
        fastest = max(fastest, float(np.hypot(*np.diff(xy, axis=0).T).max() / DT))
    assert 0.3 < fastest <= 0.5 * 1.02  # m/s, within the tracking of the stiff actuators


def test_a_straight_drive_and_a_full_lock_turn_move_the_car_as_the_bicycle_model_says(tmp_path):
    scene = car_scene(tmp_path, objects=False)
    robot = make_robot(scene, DT)
    straight = [Action("random", {"v": 0.5, "steer": 0.0}, 200)]  # 2 s at 0.5 m/s: 1 m
    backward = [Action("random", {"v": -0.25, "steer": 0.0}, 200)]  # 2 s at -0.25 m/s: 0.5 m back
    # yaw rate v tan(steer) / wheelbase = 0.5 tan(0.6) / 0.8 = 0.427586 rad/s; 2 s turn 0.855171 rad on a
    # circle of radius 0.8 / tan(0.6) = 1.169356 m
    turn = [Action("random", {"v": 0.5, "steer": 0.6}, 200)]
    with World(scene, robot) as world:
        start = world.start_config()
        out = world.simulate(start[None], [robot.controls(c, start[:3]) for c in (straight, backward, turn)])
    assert out.ok.all()
    assert out.end[0][:3] == pytest.approx([3.0, 5.0, 0.0], abs=0.01)
    assert out.end[1][:3] == pytest.approx([1.5, 5.0, 0.0], abs=0.01)
    radius, yaw = 1.169356, 0.855171
    assert out.end[2][:3] == pytest.approx(
        [2.0 + radius * math.sin(yaw), 5.0 + radius * (1 - math.cos(yaw)), yaw], abs=0.01
    )


def test_transit_and_push_primitives_drive_at_half_a_metre_per_second(tmp_path):
    robot = make_robot(car_scene(tmp_path), DT)
    start = np.array([2.0, 5.0, 0.0])
    # 2 m straight ahead at 0.5 m/s: 4 s, 400 steps
    (transit,) = robot.transit(None, start, np.array([4.0, 5.0, 0.0]), None)
    assert transit.type == "transit" and transit.steps == 400
    assert transit.params["target"] == pytest.approx([4.0, 5.0, 0.0])
    # Push the 0.5 m box at (6, 5) to (8, 5) without noise: the car's front (0.6 m ahead of its centre) stops
    # the default 5 cm short of the box's back face (0.25 m behind its centre), so the car starts at
    # x = 6 - 0.25 - 0.05 - 0.6 = 5.1 (a 3.1 m transit, 620 steps) and drives 2 m + 5 cm (410 steps).
    actions = robot.push(None, start, 0, np.array([6.0, 5.0, 0.0]), np.array([8.0, 5.0]), None)
    assert [a.type for a in actions] == ["transit", "push"]
    assert actions[0].steps == 620 and actions[0].params["target"] == pytest.approx([5.1, 5.0, 0.0])
    assert actions[1].steps == 410 and actions[1].object == "box"
    assert actions[1].params["start"] == pytest.approx([5.1, 5.0, 0.0])
    assert actions[1].params["distance"] == pytest.approx(2.05)


@pytest.mark.parametrize("name", PAPER_SCENES)
def test_bundled_scenes_have_the_papers_goal_radius_and_world(name):
    scene = load_scene(name)
    if scene.robot.type == "krex":
        assert scene.goal.radius == 0.5  # m
        assert scene.bounds.x == (0.0, 15.0) and scene.bounds.y == (0.0, 10.0)
        assert scene.robot.max_speed == 0.5
    else:
        assert scene.goal.radius == 0.1  # m, HERB's table-top goal
