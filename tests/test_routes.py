"""Routes of the goal's object round the static obstacles (`rearrange.routes`) and the goal samples that
follow them (`goal_route`): the way goes round a wall, never through it, and ends in the goal; samples lie
ahead along it; a plan guided by it reaches the goal and replays."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from conftest import krex_scene, wall
from rearrange.path import replay
from rearrange.pipeline import solve
from rearrange.planner import planner_options, sample_configuration
from rearrange.robots import make_robot, start_configuration
from rearrange.routes import detour, route_field, route_guide
from rearrange.scene import Disk, KeepClear, MovableObject, Obstacle

# A wall across the floor from its bottom edge (y = 0) up to y = 8, at x = 9, 0.3 m thick: the box (0.5 m
# square, inscribed radius 0.25) at (6, 5) reaches the goal at (12, 5) only over the wall's top end, through
# the 2 m gap between it and the floor's top edge at y = 10.
BOX_RADIUS = 0.25
# the shortest way for the box's centre: to the top of the wall grown by the box's radius, across it, and
# down to the goal disk's edge
OVER_THE_TOP = 2 * math.hypot(9.0 - 0.15 - BOX_RADIUS - 6.0, 8.0 + BOX_RADIUS - 5.0) + 0.3 + 2 * BOX_RADIUS - 0.5


def walled_scene(dx=0.0, dy=0.0):
    """The wall's scene, everything moved by (dx, dy), the bounds too."""
    box = MovableObject("box", "box", (0.5, 0.5), (6.0 + dx, 5.0 + dy, 0.0), 10.0)
    return krex_scene(
        robot=(2.0 + dx, 5.0 + dy, 0.0),
        objects=(box,),
        obstacles=(wall(9.0 + dx, y=4.0 + dy, length=8.0),),
        goal=("box", (12.0 + dx, 5.0 + dy), 0.5),
        bounds=((dx, 15.0 + dx), (dy, 10.0 + dy)),
    )


def clearance_from_wall(x, y):
    """Distance of a point from the wall's footprint, computed here from its corners."""
    dx = max(abs(x - 9.0) - 0.15, 0.0)
    dy = max(y - 8.0, 0.0, -y)
    return math.hypot(dx, dy)


def field_of(scene):
    """The route field of the scene's one goal, which must have one."""
    field = route_field(scene, scene.goals[0])
    assert field is not None
    return field


def walk(field, start, step=0.25, limit=400):
    """The points of the way from `start`, `step` metres of route apart, up to the goal's cell."""
    points = [start]
    for _ in range(limit):
        nxt = field.ahead(*points[-1], step)
        if nxt == points[-1]:
            break
        points.append(nxt)
    return points


SHIFTS = [(0.0, 0.0), (-4.0, -3.0), (5.0, 3.0)]  # the scene on bounds from (0, 0), and moved


@pytest.mark.parametrize("shift", SHIFTS)
def test_the_way_goes_over_the_wall_s_end_never_through_it_and_ends_in_the_goal(shift):
    # the same scene on bounds from (0, 0) and moved with its bounds: the same way, moved
    dx, dy = shift
    scene = walled_scene(dx, dy)
    field = field_of(scene)
    points = [(x - dx, y - dy) for x, y in walk(field, (6.0 + dx, 5.0 + dy))]
    assert len(points) > 10
    assert steps_are_short(points, field.cell)  # a way from the box itself
    for x, y in points[1:]:
        assert clearance_from_wall(x, y) > BOX_RADIUS, (x, y)
        assert BOX_RADIUS < y < 10.0 - BOX_RADIUS and BOX_RADIUS < x < 15.0 - BOX_RADIUS, (x, y)
    crossing = [y for x, y in points if abs(x - 9.0) < 0.15 + BOX_RADIUS]
    assert crossing and min(crossing) > 8.0 + BOX_RADIUS  # it crosses x = 9 only above the wall
    end = points[-1]
    assert math.hypot(end[0] - 12.0, end[1] - 5.0) <= 0.5
    # along the way the length to the goal is never shorter than the shortest way round the wall
    assert field.distance_at(6.0 + dx, 5.0 + dy) >= OVER_THE_TOP - 0.1
    assert field.distance_at(end[0] + dx, end[1] + dy) == 0.0


@pytest.mark.parametrize("shift", SHIFTS)
def test_no_advance_is_the_cell_itself_and_points_off_the_floor_count_from_its_edge(shift):
    dx, dy = shift
    scene = walled_scene(dx, dy)
    field = field_of(scene)
    x, y = field.ahead(6.01 + dx, 5.02 + dy, 0.0)
    assert abs(x - 6.01 - dx) <= field.cell / 2 and abs(y - 5.02 - dy) <= field.cell / 2
    # a point beyond a corner of the bounds counts from the reachable cell nearest it, inside that corner
    for corner, inward in (((20.0, 20.0), (-1, -1)), ((-10.0, -10.0), (1, 1))):
        x, y = field.ahead(corner[0] + dx, corner[1] + dy, 0.0)
        x, y = x - dx, y - dy
        edge_x = 15.0 - BOX_RADIUS if inward[0] < 0 else BOX_RADIUS
        edge_y = 10.0 - BOX_RADIUS if inward[1] < 0 else BOX_RADIUS
        assert 0 < (x - edge_x) * inward[0] <= field.cell + 1e-9, (corner, x)
        assert 0 < (y - edge_y) * inward[1] <= field.cell + 1e-9, (corner, y)
        assert field.distance_at(corner[0] + dx, corner[1] + dy) == field.distance_at(x + dx, y + dy)


def test_without_the_wall_the_way_is_the_straight_line():
    scene = krex_scene()
    field = field_of(scene)
    assert field.distance_at(6.0, 5.0) == pytest.approx(6.0 - 0.5, abs=0.1)
    for x, y in walk(field, (6.0, 5.0)):
        assert abs(y - 5.0) < 0.1


def steps_are_short(points, cell, step=0.25):
    """Each step of `step` metres of way moves at most that far, and a cell: the way is continuous."""
    return all(math.dist(p, q) <= step + 1.5 * cell for p, q in zip(points, points[1:]))


def test_the_way_keeps_to_the_middle_of_the_gap_over_the_wall():
    # the gap over the wall is 2 m high (y from 8 to 10); the shortest way would graze the wall's top at
    # y = 8.25, but steps near a wall cost more, so the way crosses well above it
    scene = walled_scene()
    field = field_of(scene)
    over = [y for x, y in walk(field, (6.0, 5.0), step=0.05) if abs(x - 9.0) <= 0.15]
    assert over and min(over) > 8.5 and max(over) < 9.5


def test_the_way_goes_round_a_round_pillar():
    pillar = Obstacle("pillar", "cylinder", (1.0,), (9.0, 5.0, 0.0))  # on the straight line to the goal
    scene = krex_scene(obstacles=(pillar,))
    field = field_of(scene)
    points = walk(field, (6.0, 5.0))
    assert steps_are_short(points, field.cell)
    for x, y in points[1:]:
        assert math.hypot(x - 9.0, y - 5.0) - 1.0 > BOX_RADIUS, (x, y)
    assert math.hypot(points[-1][0] - 12.0, points[-1][1] - 5.0) <= 0.5


def test_the_way_goes_round_the_top_of_a_turned_wall():
    # a 9 m wall turned 75 degrees about (9, 4): its lower end lies beyond the floor's bottom edge, its upper
    # end at about (10.2, 8.3), so the way must go over that end
    yaw = math.radians(75.0)
    turned = Obstacle("turned", "box", (9.0, 0.3), (9.0, 4.0, yaw))
    scene = krex_scene(obstacles=(turned,))
    field = field_of(scene)
    points = walk(field, (6.0, 5.0))
    assert steps_are_short(points, field.cell)
    c, s = math.cos(yaw), math.sin(yaw)
    frame = [(c * (x - 9.0) + s * (y - 4.0), -s * (x - 9.0) + c * (y - 4.0)) for x, y in points]
    for along, across in frame[1:]:
        assert math.hypot(max(abs(along) - 4.5, 0.0), max(abs(across) - 0.15, 0.0)) > BOX_RADIUS
    # it passes from the box's side of the wall's line to the goal's side beyond the wall's upper end
    assert frame[0][1] > 0 > frame[-1][1]
    assert all(along > 4.5 for (along, a1), (_, a2) in zip(frame, frame[1:]) if a1 > 0 >= a2)
    assert math.hypot(points[-1][0] - 12.0, points[-1][1] - 5.0) <= 0.5


def test_a_can_too_wide_for_a_slot_goes_round_where_a_box_goes_through():
    # a wall across the whole floor at x = 9 with a slot 0.55 m wide at y = 5: the box (inscribed radius
    # 0.25) fits through it, a can of radius 0.3 does not and goes round the wall's top end (y = 8)
    walls = (wall(9.0, y=2.3625, length=4.725), wall(9.0, y=6.6375, length=2.725))  # slot y in [4.725, 5.275]
    box = MovableObject("box", "box", (0.5, 0.5), (6.0, 5.0, 0.0), 10.0)
    can = MovableObject("box", "cylinder", (0.3,), (6.0, 5.0, 0.0), 10.0)
    through = route_field(krex_scene(objects=(box,), obstacles=walls), krex_scene().goals[0])
    around = route_field(krex_scene(objects=(can,), obstacles=walls), krex_scene().goals[0])
    assert through is not None and around is not None
    assert max(abs(y - 5.0) for _, y in walk(through, (6.0, 5.0))) < 0.3
    over = [y for x, y in walk(around, (6.0, 5.0)) if abs(x - 9.0) < 0.15 + 0.3]
    assert over and min(over) > 8.0 + 0.3
    # never shorter than the can's shortest way over the wall's top end (as for the box, above)
    can_over_the_top = 2 * math.hypot(9.0 - 0.15 - 0.3 - 6.0, 8.0 + 0.3 - 5.0) + 0.3 + 2 * 0.3 - 0.5
    assert around.distance_at(6.0, 5.0) >= can_over_the_top - 0.1


def test_the_guide_proposes_nothing_before_a_node_and_only_the_goal_from_the_goal():
    scene = walled_scene()
    guide = route_guide(scene, 3)
    assert guide is not None
    rng = np.random.default_rng(1)
    assert guide.propose(rng) is None  # no node noted yet
    guide.note(np.array([2.0, 5.0, 0.0, 12.0, 5.1, 0.0]))  # a node with the box in the goal
    assert guide.front_distance == 0.0
    assert all(guide.propose(rng) is None for _ in range(50))  # every draw reaches past the goal


@pytest.mark.parametrize("shift", SHIFTS)
def test_the_guide_s_draws_reach_from_the_front_up_to_a_quarter_of_the_floor_s_diagonal(shift):
    dx, dy = shift
    scene = walled_scene(dx, dy)
    guide = route_guide(scene, 3)
    assert guide is not None
    guide.note(np.array([2.0 + dx, 5.0 + dy, 0.0, 6.0 + dx, 5.0 + dy, 0.0]))
    front = guide.front_distance
    rng = np.random.default_rng(2)
    advances = [front - guide.field.distance_at(*guide.propose(rng)) for _ in range(300)]
    reach = 0.25 * math.hypot(15.0, 10.0)  # 4.51 m of way
    # uniform over [0, reach]: of 300 draws some fall below 0.5 and above 4.0; each stops at the first cell
    # at least that far along, at most a diagonal step (times the cost near a wall) beyond it
    assert min(advances) < 0.5 and max(advances) > 4.0
    assert max(advances) <= reach + 3 * math.sqrt(2.0) * guide.field.cell


def test_a_node_as_far_along_as_the_front_leaves_it_in_place():
    guide = route_guide(walled_scene(), 3)
    assert guide is not None
    centre = round(6.0 / guide.field.cell) * guide.field.cell  # a cell's centre x, near x = 6
    first, second = centre - guide.field.cell / 4, centre + guide.field.cell / 4  # both in that cell
    guide.note(np.array([2.0, 5.0, 0.0, first, 5.0, 0.0]))
    guide.note(np.array([2.0, 5.0, 0.0, second, 5.0, 0.0]))  # as far along
    assert guide.front == (first, 5.0)


def test_a_scene_with_a_keep_clear_region_has_no_guide():
    scene = krex_scene(obstacles=())
    assert route_guide(scene, 3) is not None
    assert route_guide(replace(scene, keep_clear=(KeepClear(Disk((3.0, 8.0), 0.4)),)), 3) is None


def test_a_goal_inside_an_obstacle_has_no_route():
    # a goal disk of radius 0.1 inside a 0.3 m thick wall: no cell of it keeps the box's centre clear
    scene = krex_scene(obstacles=(wall(12.0, y=5.0, length=2.0),), goal=("box", (12.0, 5.0), 0.1))
    assert route_field(scene, scene.goals[0]) is None
    assert route_guide(scene, 3) is None


def test_route_samples_lie_ahead_along_the_way_and_plain_goal_samples_in_the_goal():
    scene = walled_scene()
    robot = make_robot(scene, 0.01)
    guide = route_guide(scene, 3)  # the box's x is column 3, after the car's x, y, yaw
    assert guide is not None
    guide.note(np.array([2.0, 5.0, 0.0, 6.0, 5.0, 0.0]))
    field = guide.field
    rng = np.random.default_rng(0)
    start_distance = field.distance_at(6.0, 5.0)
    boxes = np.array(
        [sample_configuration(rng, robot, scene, 1.0, route=guide, goal_route=1.0)[3:5] for _ in range(200)]
    )
    # the way is longer than the farthest a sample reaches ahead (a quarter of the floor's diagonal), so every
    # sample is a point of the way: clear of the wall, nearer the goal along it, and none in the goal itself
    assert start_distance > 0.25 * math.hypot(15.0, 10.0)
    for x, y in boxes:
        assert clearance_from_wall(x, y) > BOX_RADIUS
        assert field.distance_at(x, y) < start_distance
        assert math.hypot(x - 12.0, y - 5.0) > 0.5
    plain = np.array(
        [sample_configuration(rng, robot, scene, 1.0, route=guide, goal_route=0.0)[3:5] for _ in range(50)]
    )
    assert np.all(np.hypot(plain[:, 0] - 12.0, plain[:, 1] - 5.0) <= 0.5)


def test_the_front_is_the_node_farthest_along_the_way():
    scene = walled_scene()
    guide = route_guide(scene, 3)
    assert guide is not None
    field = guide.field
    # straight toward the goal, at the wall's foot, is nearer the goal but farther along the way than a
    # point beside the wall's top
    behind_the_wall, over_the_top = (8.4, 5.0), (8.0, 8.8)
    assert math.dist(behind_the_wall, (12.0, 5.0)) < math.dist(over_the_top, (12.0, 5.0))
    for xy in [(6.0, 5.0), behind_the_wall, over_the_top, (5.0, 5.0)]:
        guide.note(np.array([2.0, 5.0, 0.0, *xy, 0.0]))
    assert guide.front == over_the_top
    assert guide.front_distance == field.distance_at(*over_the_top)


def test_a_plan_guided_round_a_wall_reaches_the_goal_and_replays():
    # the box at (5, 5), a 3 m wall across its way at x = 7, the goal behind the wall at (8.5, 5)
    box = MovableObject("box", "box", (0.5, 0.5), (5.0, 5.0, 0.0), 10.0)
    scene = krex_scene(objects=(box,), obstacles=(wall(7.0, y=5.0, length=3.0),), goal=("box", (8.5, 5.0), 0.5))
    # route_detour 0: guided wherever there is a way, however short the detour round this wall is
    solution = solve(scene, planner_options("hybrid", seed=0, time_limit=60, goal_route=1.0, route_detour=0.0))
    assert solution.solved
    assert solution.document["stats"]["route_guided"] is True
    box_end = solution.document["trajectory"][-1]["objects"]["box"]
    assert math.dist(box_end[:2], (8.5, 5.0)) <= 0.5
    robot = make_robot(scene, 0.01)
    again = replay(scene, start_configuration(scene, robot), [list(e.actions) for e in solution.result.edges])
    assert again.valid and again.reached_goal  # never touching the wall on the way


def test_goal_route_is_a_probability_and_route_detour_a_ratio():
    from rearrange.options import OptionsError

    with pytest.raises(OptionsError, match=r"goal_route must be a number in \[0, 1\], got 1.5"):
        planner_options("hybrid", goal_route=1.5)
    for bad in (-0.5, math.nan, "2"):
        with pytest.raises(OptionsError, match=r"^route_detour must be a number >= 0, got"):
            planner_options("hybrid", route_detour=bad)


def near_wall_scene(box_x=8.0, goal_x=10.0):
    """The wall's scene with the box at (box_x, 5), before the wall, and the goal disk at (goal_x, 5), just
    behind it."""
    box = MovableObject("box", "box", (0.5, 0.5), (box_x, 5.0, 0.0), 10.0)
    return krex_scene(objects=(box,), obstacles=(wall(9.0, y=4.0, length=8.0),), goal=("box", (goal_x, 5.0), 0.5))


# near_wall_scene's shortest way over the wall's top end (as OVER_THE_TOP) over its straight 1.5 m
NEAR_WALL_DETOUR = (
    2 * math.hypot(9.0 - 0.15 - BOX_RADIUS - 8.0, 8.0 + BOX_RADIUS - 5.0) + 0.3 + 2 * BOX_RADIUS - 0.5
) / 1.5


def test_the_detour_is_the_way_s_cost_over_the_straight_distance():
    assert NEAR_WALL_DETOUR > 4.5
    assert detour(near_wall_scene(), near_wall_scene().goals[0]) >= NEAR_WALL_DETOUR
    assert detour(walled_scene(), walled_scene().goals[0]) >= OVER_THE_TOP / 5.5
    assert detour(krex_scene(), krex_scene().goals[0]) == pytest.approx(1.0, abs=0.03)  # no wall: straight


def test_a_detour_over_a_short_straight_distance():
    # the box at (8.6, 5), its face against the wall's, the goal disk at (9.6, 5): 0.5 m apart in a
    # straight line, and over the wall's top end at least 3.25 up, 0.8 across and 3.26 - 0.5 down
    scene = near_wall_scene(box_x=8.6, goal_x=9.6)
    way = (8.0 + BOX_RADIUS - 5.0) + 0.3 + 2 * BOX_RADIUS + math.hypot(0.2, 8.0 + BOX_RADIUS - 5.0) - 0.5
    assert detour(scene, scene.goals[0]) >= way / 0.5 > 13


def test_the_detour_is_of_the_field_it_is_given_or_of_the_grid_asked_for():
    scene, goal = krex_scene(), krex_scene().goals[0]
    # the walled scene's field sends the same box over the wall, although this floor has none
    assert detour(scene, goal, field_of(walled_scene())) >= OVER_THE_TOP / 5.5
    # four cells along the floor's 15 m: no cell centre lies in the goal disk of radius 0.5 at (12, 5)
    assert detour(scene, goal, cells_along=4) == math.inf


def test_an_object_in_its_goal_has_no_detour_and_a_goal_without_a_free_cell_an_endless_one():
    in_goal = krex_scene(goal=("box", (6.2, 5.0), 0.5))
    assert detour(in_goal, in_goal.goals[0]) == 1.0
    walled_goal = krex_scene(obstacles=(wall(12.0, y=5.0, length=2.0),), goal=("box", (12.0, 5.0), 0.1))
    assert detour(walled_goal, walled_goal.goals[0]) == math.inf


def test_the_guide_follows_only_a_way_that_is_detour_enough():
    assert route_guide(near_wall_scene(), 3, min_detour=4.5) is not None
    assert route_guide(walled_scene(), 3, min_detour=OVER_THE_TOP / 5.5) is not None
    assert route_guide(krex_scene(), 3, min_detour=1.5) is None  # the straight way
    assert route_guide(krex_scene(), 3, min_detour=0.5) is not None  # the straight way is a detour of 1
    assert route_guide(krex_scene(), 3, min_detour=0.0) is not None


@pytest.mark.parametrize(
    ("scene", "overrides", "guided"),
    [
        (near_wall_scene(), {}, True),  # the default rule: a way more than twice the straight line
        (krex_scene(), {}, False),
        # asked for more than the way can cost: at most 3 times the 9.5 m of a way up, across and down, over 1.5 m
        (near_wall_scene(), {"route_detour": 20.0}, False),
        (near_wall_scene(), {"goal_route": 0.0}, None),  # off: not a question the run answers
        (near_wall_scene(), {"preset": "paper"}, None),  # the paper's Algorithm 3 has no route
    ],
)
def test_the_default_planner_follows_the_route_only_round_a_detour(scene, overrides, guided):
    solution = solve(scene, planner_options("hybrid", seed=0, max_iterations=0, **overrides))
    assert solution.document["stats"].get("route_guided") is guided


def test_a_search_from_another_start_decides_as_the_scene_s_start_does():
    # a replan from the box already past the wall still follows the way, as the first plan of the scene did
    scene = near_wall_scene()
    start = start_configuration(scene, make_robot(scene, 0.01))
    start[3:5] = (10.6, 5.0)  # the box's x, y: just past the goal disk, behind the wall
    solution = solve(scene, planner_options("hybrid", seed=0, max_iterations=0), start=start)
    assert solution.document["stats"]["route_guided"] is True
