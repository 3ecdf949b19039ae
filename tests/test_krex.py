"""The car and its planar base against answers worked out by hand: its outline, its model's geometry, its
limits, the Reeds–Shepp steering of the shortcutter on paths whose shortest form is known, uniform poses."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from conftest import krex_scene
from rearrange.robots import Action, PrimitiveNoise, make_robot
from rearrange.robots.krex import KRexSpec

RADIUS = 0.8 / math.tan(0.6)  # the default car's turning radius, 1.169356 m


@pytest.fixture
def car():
    return make_robot(krex_scene(), 0.01)


def test_the_default_cars_dimensions_summary_and_turning_radius():
    spec = krex_scene(robot=(2.0, 5.0, 0.5)).robot
    assert spec.turning_radius == pytest.approx(1.169356, abs=1e-6)
    assert spec.summary() == "at [2.0, 5.0, 0.5], 1.2 x 0.8 m, max speed 0.5 m/s"
    body = spec.footprint()
    assert (body.name, body.shape, body.size, body.pose) == ("robot", "box", (1.2, 0.8), (2.0, 5.0, 0.5))


def test_the_cars_outline_is_its_rectangle_and_a_tick_to_its_front_bumper(car):
    # facing +y at (1, 2): 1.2 m long along y, 0.8 m wide along x; the bumper 0.6 m ahead
    outline = car.outline(np.array([1.0, 2.0, math.pi / 2]))
    (body,) = outline.polygons
    assert sorted(map(tuple, np.round(body, 9))) == [(0.6, 1.4), (0.6, 2.6), (1.4, 1.4), (1.4, 2.6)]
    (tick,) = outline.polylines
    assert tick == pytest.approx(np.array([[1.0, 2.0], [1.0, 2.6]]))
    # a whole configuration (the car's pose, then the box's) outlines the car alone
    assert car.outline(np.array([1.0, 2.0, math.pi / 2, 6.0, 5.0, 0.0])).polygons[0] == pytest.approx(body)
    # turned 30 degrees (cos 0.866025, sin 0.5): the corners (+-0.6, +-0.4) rotated, then moved to (1, 2)
    outline = car.outline(np.array([1.0, 2.0, math.pi / 6]))
    corners = [(1.319615, 2.646410), (0.280385, 2.046410), (0.680385, 1.353590), (1.719615, 1.953590)]
    assert outline.polygons[0] == pytest.approx(np.array(corners), abs=1e-6)  # in order round the rectangle
    assert outline.polylines[0] == pytest.approx(np.array([[1.0, 2.0], [1.519615, 2.3]]), abs=1e-6)


def test_the_cars_limits_free_its_joints_and_keep_its_rectangle_inside(car):
    limits = car.limits()
    assert np.array_equal(limits.joint_low, [-np.inf] * 3) and np.array_equal(limits.joint_high, [np.inf] * 3)
    assert limits.footprint == (0.6, 0.4) and limits.band is None


def test_the_cars_model_body_stands_on_the_floor_with_its_size_and_mass(car):
    scene = krex_scene()
    body = ET.fromstring(car.mjcf_body(scene))
    assert body.get("name") == "robot" and [float(v) for v in body.get("pos").split()] == [0.0, 0.0, 0.25]
    joints = [(j.get("name"), j.get("type"), j.get("axis")) for j in body.iter("joint")]
    assert joints == [("robot_x", "slide", "1 0 0"), ("robot_y", "slide", "0 1 0"), ("robot_yaw", "hinge", "0 0 1")]
    geoms = {g.get("name"): g for g in body.iter("geom")}
    car_geom, front = geoms["car"], geoms["car_front"]
    assert [float(v) for v in car_geom.get("size").split()] == [0.6, 0.4, 0.25]  # half sizes
    assert float(car_geom.get("mass")) == 200.0
    # the bumper bar: 60% of the car's width, on top of its front edge, and no collisions
    assert [float(v) for v in front.get("size").split()] == pytest.approx([0.05, 0.24, 0.02])
    assert [float(v) for v in front.get("pos").split()] == pytest.approx([0.55, 0.0, 0.27])
    assert (front.get("contype"), front.get("conaffinity")) == ("0", "0")


def test_a_planar_base_has_a_position_then_a_velocity_actuator_per_joint_and_no_extras(car):
    scene = krex_scene()
    text = car.mjcf_actuators(scene)
    assert all(line.startswith("    <") and line.endswith("/>") for line in text.splitlines())  # only elements
    actuators = ET.fromstring(f"<actuator>{text}</actuator>")
    found = [(a.tag, a.get("name"), a.get("joint")) for a in actuators]
    assert found == [
        ("position", "robot_x_pos", "robot_x"),
        ("position", "robot_y_pos", "robot_y"),
        ("position", "robot_yaw_pos", "robot_yaw"),
        ("velocity", "robot_x_vel", "robot_x"),
        ("velocity", "robot_y_vel", "robot_y"),
        ("velocity", "robot_yaw_vel", "robot_yaw"),
    ]
    assert car.mjcf_obstacle_geoms(scene) == "" and car.mjcf_sensors(scene) == ""


def test_a_planar_base_holds_still_where_it_is_and_traces_its_centre(car):
    assert np.array_equal(car.hold_control(np.array([1.0, 2.0, 3.0])), [1.0, 2.0, 3.0, 0.0, 0.0, 0.0])
    configs = np.array([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]])
    points = car.trace_points(configs)
    assert np.array_equal(points, [[1.0, 2.0], [4.0, 5.0]])
    assert car.trace_points(np.array([[1, 2, 3]])).dtype == np.float64  # whole numbers traced as floats
    points[0, 0] = 9.0  # its own array, not a view of the configurations
    assert configs[0, 0] == 1.0
    assert car.trace_point(configs[1]) == (4.0, 5.0)
    scene = krex_scene(robot=(2, 5, 0))  # a pose of whole numbers still starts a float configuration
    start = make_robot(scene, 0.01).start_config(scene)
    assert start.dtype == np.float64 and np.array_equal(start, [2.0, 5.0, 0.0])


def test_a_planar_base_samples_poses_uniformly_over_the_bounds_and_the_circle(car):
    poses = car.sample_config(np.random.default_rng(0), 4000)  # the 15 x 10 m floor
    assert poses.shape == (4000, 3)
    for column, (low, high) in enumerate(((0.0, 15.0), (0.0, 10.0), (-math.pi, math.pi))):
        values = poses[:, column]
        assert low <= values.min() < low + 0.05 * (high - low) and high - 0.05 * (high - low) < values.max() <= high
        middle = (low + high) / 2
        assert 1800 <= np.sum(values < middle) <= 2200  # half either side (about 6 standard deviations)


def test_steering_half_a_metre_back_is_one_reversed_straight_of_100_steps(car):
    start = np.array([5.0, 5.0, 0.0])
    assert car.steer(start, np.array([4.5, 5.0, 0.0]))[0] == [Action("random", {"v": -0.5, "steer": 0.0}, 100)]


def test_steering_straight_back_is_one_reversed_straight_at_full_speed(car):
    start, target = np.array([5.0, 5.0, 0.0]), np.array([3.0, 5.0, 0.0])
    ways = car.steer(start, target)
    # 2 m at 0.5 m/s is 400 steps of 0.01 s; the forward Dubins transit needs a loop and is longer
    assert ways[0] == [Action("random", {"v": -0.5, "steer": 0.0}, 400)]
    assert [a.type for a in ways[1]] == ["transit"] and ways[1][0].steps > 1000
    assert car.controls(ways[0], start)[-1, :3] == pytest.approx(target, abs=1e-9)


def test_steering_backwards_round_a_full_lock_quarter_circle_is_one_reversed_arc(car):
    # reversing at full left lock the car's yaw falls: after a quarter circle of radius R it is at (-R, R, -pi/2)
    start, target = np.array([0.0, 0.0, 0.0]), np.array([-RADIUS, RADIUS, -math.pi / 2])
    ways = car.steer(start, target)
    steps = round(RADIUS * math.pi / 2 / 0.5 / 0.01)  # 1.8368 m at 0.5 m/s: 367 steps
    assert ways[0] == [Action("random", {"v": -0.5, "steer": 0.6}, steps)]
    end = car.controls(ways[0], start)[-1, :3]
    assert math.dist(end[:2], target[:2]) < 0.005 and abs(end[2] - target[2]) < 0.005


def test_steering_forward_round_a_full_lock_quarter_circle_rounds_its_steps_where_the_transit_ceils(car):
    # the same arc forward, 367.36 steps: the Reeds–Shepp controls round to 367, the transit takes 368
    start, target = np.array([0.0, 0.0, 0.0]), np.array([RADIUS, RADIUS, math.pi / 2])
    arcs, transit = car.steer(start, target)
    assert arcs == [Action("random", {"v": 0.5, "steer": 0.6}, 367)]
    assert [a.type for a in transit] == ["transit"] and transit[0].steps == 368


def test_steering_straight_ahead_is_the_transit_alone(car):
    # 2 m ahead: the Reeds–Shepp path is the same 400 steps as the transit, so only the transit is kept
    start = np.array([2.0, 5.0, 0.0])
    (way,) = car.steer(start, np.array([4.0, 5.0, 0.0]))
    assert [a.type for a in way] == ["transit"] and way[0].steps == 400
    # a target given with its yaw a turn away is the same pose
    (way,) = car.steer(start, np.array([4.0, 5.0, 2 * math.pi]))
    assert way[0].params["target"] == pytest.approx([4.0, 5.0, 0.0])
    assert car.steer(start, start) == [[]]  # already there: nothing to drive


@pytest.mark.parametrize(
    ("target", "expected"),
    [
        # reversing at full right lock the yaw rises: a quarter circle back and to the right
        ((-RADIUS, -RADIUS, math.pi / 2), [Action("random", {"v": -0.5, "steer": -0.6}, 367)]),
        # forward at full right lock
        ((RADIUS, -RADIUS, -math.pi / 2), [Action("random", {"v": 0.5, "steer": -0.6}, 367)]),
        # a quarter circle to the left, then 1 m straight on (200 steps); the transit takes ceil(567.36)
        (
            (RADIUS, RADIUS + 1.0, math.pi / 2),
            [Action("random", {"v": 0.5, "steer": 0.6}, 367), Action("random", {"v": 0.5, "steer": 0.0}, 200)],
        ),
    ],
)
def test_steering_reads_each_arc_and_straight_of_the_shortest_path(car, target, expected):
    start, target = np.zeros(3), np.array(target)
    arcs, transit = car.steer(start, target)
    assert arcs == expected
    forward = all(a.params["v"] > 0 for a in expected)
    assert transit[0].steps == math.ceil(sum(a.steps for a in expected) + 0.36) or not forward
    end = car.controls(arcs, start)[-1, :3]
    assert math.dist(end[:2], target[:2]) < 0.005 and abs(end[2] - target[2]) < 0.005


def test_a_target_of_whole_numbers_steers_as_the_same_target_in_floats(car):
    start = np.array([5.0, 5.0, 0.0])
    # yaw 6 rad is -0.283 rad wrapped; truncated to a whole number it would be 0
    assert car.steer(start, np.array([3, 5, 6])) == car.steer(start, np.array([3.0, 5.0, 6.0]))


@pytest.mark.parametrize(
    ("segments", "yaw", "kept"),
    [
        ([(-1, 0, 2.015)], 0.0, [400 + 3]),  # ends 1.5 cm past the target: within the 2 cm kept
        ([(-1, 0, 2.03)], 0.0, None),  # 3 cm past: dropped
        ([(-1, 0, 2.0)], 0.015, [400]),  # on the spot, heading 0.015 rad off: kept
        ([(-1, 0, 2.0)], -0.03, None),  # 0.03 rad off: dropped
        ([(-1, 0, 2.0), (1, 0, 0.005)], 0.0, [400, 1]),  # a 5 mm segment is one step
        ([(-1, 0, 2.0), (1, 0, 0.002)], 0.0, [400]),  # a 2 mm one rounds to no step and is left out
        ([(1, 0, 0.002)], 0.0, None),  # no steps at all: no path
    ],
)
def test_steering_drops_reeds_shepp_controls_that_end_off_the_target(car, monkeypatch, segments, yaw, kept):
    # segments read off OMPL's path as given, checked where their controls end: 2 cm and 0.02 rad
    monkeypatch.setattr(car, "_reeds_shepp_segments", lambda start, goal: segments)
    ways = car.steer(np.array([5.0, 5.0, 0.0]), np.array([3.0, 5.0, yaw]))
    if kept is None:
        assert [[a.type for a in way] for way in ways] == [["transit"]]
    else:
        assert [a.steps for a in ways[0]] == kept and ways[1][0].type == "transit"


def test_a_transit_drives_to_the_first_three_numbers_of_its_target_wrapped_and_in_floats(car):
    start = np.array([2.0, 5.0, 0.0])
    # a whole configuration (the car's pose, then an object's) as the target; yaw 6 rad is -0.283 rad
    (transit,) = car.transit(None, start, np.array([4, 5, 6, 9, 9, 9]), None)
    assert transit.params["target"] == pytest.approx([4.0, 5.0, 6.0 - 2 * math.pi])
    # 4 mm ahead is under one step of 5 mm: one step; the start itself: nothing
    assert [a.steps for a in car.transit(None, start, np.array([2.004, 5.0, 0.0]), None)] == [1]
    assert car.transit(None, start, start, None) == []


def test_a_noisy_transits_target_is_jittered_independently_about_the_target():
    car = make_robot(krex_scene(), 0.01)
    noise = PrimitiveNoise(target_position=0.1, target_yaw=0.2)
    rng = np.random.default_rng(3)
    start, target = np.array([2.0, 5.0, 0.0]), np.array([8.0, 5.0, 0.0])
    targets = np.array([car.transit(rng, start, target, noise)[0].params["target"] for _ in range(2000)])
    jitter = targets - target
    # zero mean (within 5 standard errors), the given spreads, x and y drawn apart
    assert np.abs(jitter.mean(axis=0)) == pytest.approx([0.0, 0.0, 0.0], abs=5 * 0.2 / math.sqrt(2000))
    assert jitter.std(axis=0) == pytest.approx([0.1, 0.1, 0.2], rel=0.08)
    assert abs(np.corrcoef(jitter[:, 0], jitter[:, 1])[0, 1]) < 0.1


def test_a_turning_push_starts_beside_the_ray_by_the_turn_and_the_cars_half_width(car):
    # the 0.5 m box at (6, 5) pushed toward +x with turn 0.5: moved right (-y) by 0.5 x 0.25 + 0.4 = 0.525 m
    start = np.array([2.0, 5.0, 0.0])
    actions = car.push(None, start, 0, np.array([6.0, 5.0, 0.0]), np.array([8.0, 5.0]), None, turn=0.5)
    assert actions[0].params["target"] == pytest.approx([5.1, 4.475, 0.0])
    assert actions[1].params["start"] == pytest.approx([5.1, 4.475, 0.0])
    # pushed toward +y instead: behind it at y = 5 - 0.25 - 0.05 - 0.6, moved right (+x) by the same 0.525 m
    actions = car.push(None, start, 0, np.array([6.0, 5.0, 0.0]), np.array([6.0, 8.0]), None, turn=0.5)
    assert actions[0].params["target"] == pytest.approx([6.525, 4.1, math.pi / 2])


@pytest.mark.parametrize("speed", [0.5, 2.0])
def test_a_transit_made_one_row_at_a_time_is_the_whole_transit_and_follows_its_arc(speed):
    # a quarter circle to the left at full lock: OMPL's Dubins curve is the one arc
    car = make_robot(krex_scene(robot=KRexSpec(pose=(0.0, 0.0, 0.0), max_speed=speed)), 0.01)
    start, target = np.zeros(3), np.array([RADIUS, RADIUS, math.pi / 2])
    (transit,) = car.transit(None, start, target, None)
    whole = car.controls([transit], start)
    lazy = car.lazy_controls([transit], start)
    rows = np.vstack([lazy.segment(i, i + 1) for i in range(transit.steps)])
    assert np.array_equal(rows, whole)
    s = np.minimum((np.arange(transit.steps) + 1) * 0.01 * speed, RADIUS * math.pi / 2)  # arc length
    arc = np.column_stack([RADIUS * np.sin(s / RADIUS), RADIUS * (1 - np.cos(s / RADIUS)), s / RADIUS])
    assert np.abs(whole[:, :3] - arc).max() < 3e-4  # within the chords of samples 5 cm apart
    assert whole[5:-5, 5] == pytest.approx(speed / RADIUS)  # the heading rate on the arc


def test_a_push_from_a_path_file_keeps_the_yaw_joint_continuous_and_the_next_action_starts_where_it_ends(car):
    # the yaw joint has turned once round (2 pi + 0.3); the push's start is given in whole numbers, yaw 0:
    # the nearest heading to the joint's is 2 pi, which the push holds while it drives 1 m (200 steps)
    push = Action("push", {"start": [5, 5, 0], "distance": 1.0}, 250, "box")
    rows = car.controls(
        [push, Action("random", {"v": 0.5, "steer": 0.0}, 100)], np.array([5.0, 5.0, 2 * math.pi + 0.3])
    )
    assert rows.shape == (350, 6)
    assert rows[:250, 2] == pytest.approx(np.full(250, 2 * math.pi))
    assert rows[249, :3] == pytest.approx([6.0, 5.0, 2 * math.pi])
    assert rows[-1, :3] == pytest.approx([6.5, 5.0, 2 * math.pi])  # then 1 s on at 0.5 m/s
    with pytest.raises(ValueError, match=r"^unknown action type 'fly'$"):
        car.controls([Action("fly", {}, 10)], np.zeros(3))


def test_a_random_action_lasts_at_least_one_step_whatever_the_time_step():
    # with 1 s steps the durations in [0.5, 1.5) s round to 0 or 1 steps: each lasts one step
    car = make_robot(krex_scene(), 1.0)
    steps = [a.steps for a in car.random_actions(np.random.default_rng(0), 400)]
    assert min(steps) == 1 and max(steps) == 5


def test_steering_checks_the_last_row_of_the_reeds_shepp_controls(car, monkeypatch):
    # 2 m back then 2.5 cm forward ends at x = 3.025, 2.25 cm past a target at 3.0025: dropped, though the
    # row before it (x = 3.02) is within 2 cm
    monkeypatch.setattr(car, "_reeds_shepp_segments", lambda start, goal: [(-1, 0, 2.0), (1, 0, 0.025)])
    ways = car.steer(np.array([5.0, 5.0, 0.0]), np.array([3.0025, 5.0, 0.0]))
    assert [[a.type for a in way] for way in ways] == [["transit"]]
