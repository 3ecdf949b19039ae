"""The goal conditions' parts (`rearrange.goals`) on hand-placed poses: how each condition is described, which
footprints count as in a region, the gap to the goal, and where goal samples put the objects."""

from __future__ import annotations

import copy
import math
from dataclasses import replace

import numpy as np
import pytest

from conftest import krex_scene
from rearrange.goals import GoalTest, describe_condition, footprint_in_region
from rearrange.loader import parse_scene
from rearrange.scene import Disk, Goal, KeepClear, Rectangle
from rearrange.state import StateLayout
from test_goals import BASE, config, scene_with

BOX = (12.0, 2.5, 0.0)  # every condition of test_goals' scene met: the box in its disk, ...
CRATE = (12.0, 7.5, 0.0)  # ... the crate in its rectangle at heading 0 (tolerance 0.3 rad) ...
CAN = (9.0, 6.3, 0.0)  # ... and the can (r 0.2) out of the keep-clear disk (9, 5) r 1


def goal_test():
    scene = scene_with()
    return scene, GoalTest(scene, StateLayout(3, 3))


def at(scene, **poses):
    return config(scene, {"box": BOX, "crate": CRATE, "can": CAN, **poses})


@pytest.mark.parametrize(
    ("condition", "text"),
    [
        (Goal("box", Disk((12.0, 2.5), 0.5)), "box in disk (12, 2.5) r 0.5"),
        (Goal("crate", Rectangle((11.0, 13.0), (7.0, 8.25)), yaw=0.5, yaw_tolerance=0.25),
         "crate in rectangle x [11, 13] y [7, 8.25] at yaw 0.5 ± 0.25 rad"),
        (KeepClear(Disk((9.0, 5.0), 1.0), ("can", "box")), "disk (9, 5) r 1 clear of can, box"),
        (KeepClear(Rectangle((1.0, 2.0), (3.0, 4.5))), "rectangle x [1, 2] y [3, 4.5] clear of every object"),
    ],
)  # fmt: skip
def test_each_condition_is_described_in_one_line(condition, text):
    assert describe_condition(condition) == text


def test_conditions_objects_and_counts():
    scene, test = goal_test()
    assert test.goal_objects == (0, 1) and test.condition_objects == (0, 1, 2)
    assert [type(c).__name__ for c in test.conditions] == ["Goal", "Goal", "KeepClear"]
    assert test.met(at(scene)) == 3
    assert test.per_condition(at(scene, box=(9.0, 5.0, 0.0)))[2]  # only the can must leave the keep-clear disk
    assert test.met(at(scene, box=(6.0, 3.0, 0.0))) == 2
    assert test.met(at(scene, box=(6.0, 3.0, 0.0), can=(9.0, 5.0, 0.0))) == 1
    stack = np.stack([at(scene), at(scene, crate=(12.0, 7.5, 0.31))])
    assert test.per_condition(stack).tolist() == [[True, True, True], [True, False, True]]
    assert test.holds(stack).tolist() == [True, False]
    # headings wrap: 2 pi - 0.2 rad is 0.2 rad from 0
    assert test.holds(at(scene, crate=(12.0, 7.5, 2 * math.pi - 0.2)))
    assert not test.holds(at(scene, crate=(12.0, 7.5, math.pi)))


def test_a_keep_clear_region_of_every_object():
    doc_clear = [{"region": {"x": [8.0, 10.0], "y": [4.0, 6.0]}}]
    scene = scene_with(keep_clear=doc_clear, goals=None)
    test = GoalTest(scene, StateLayout(3, 3))
    assert test.condition_objects == (0, 1, 2) and test.goal_objects == ()
    assert test.holds(at(scene, can=(9.0, 6.21, 0.0)))  # the can's edge 1 cm past the top edge
    assert not test.holds(at(scene, can=(9.0, 6.19, 0.0)))
    assert not test.holds(at(scene, can=(9.0, 7.0, 0.0), box=(10.2, 5.0, 0.0)))  # the box reaches x 10.45 -> in


def test_the_goal_of_one_object_alone_is_tested_by_its_centre():
    scene = scene_with(goals=[{"object": "box", "center": [12.0, 2.5], "radius": 0.5}], keep_clear=None)
    test = GoalTest(scene, StateLayout(3, 3))
    inside, outside = at(scene, box=(12.0, 2.99, 0.0)), at(scene, box=(12.0, 3.01, 0.0))
    assert test.holds(np.stack([inside, outside])).tolist() == [True, False]
    assert test.holds(inside).shape == () and bool(test.holds(inside))
    assert test.gap(outside) == pytest.approx(0.01)


def test_the_gap_sums_distance_heading_and_keep_clear_depth():
    scene, test = goal_test()
    assert test.gap(at(scene)) == 0.0
    assert test.gap(at(scene, box=(13.0, 2.5, 0.0))) == pytest.approx(0.5)  # 1 m from the centre, r 0.5
    assert test.gap(at(scene, crate=(14.0, 7.5, 0.0))) == pytest.approx(1.0)  # 1 m right of the rectangle
    # 0.5 rad off heading 0 with 0.3 rad tolerance: 0.5 m per radian of the 0.2 rad beyond it
    assert test.gap(at(scene, crate=(12.0, 7.5, -0.5))) == pytest.approx(0.1)
    assert test.gap(at(scene, crate=(12.0, 7.5, 2 * math.pi - 0.5))) == pytest.approx(0.1)
    # the can 0.5 m inside the keep-clear disk's edge, plus the half diagonal of its 0.4 m bounding square
    assert test.gap(at(scene, can=(9.0, 5.5, 0.0))) == pytest.approx(0.5 + 0.2 * math.sqrt(2))
    # the can's centre 1.1 m away, outside the disk, its edge inside: 0 deep, so only the can's reach
    assert test.gap(at(scene, can=(9.0, 6.1, 0.0))) == pytest.approx(0.2 * math.sqrt(2))
    total = test.gap(at(scene, box=(13.0, 2.5, 0.0), crate=(14.0, 7.5, 0.0), can=(9.0, 5.5, 0.0)))
    assert total == pytest.approx(0.5 + 1.0 + 0.5 + 0.2 * math.sqrt(2))


@pytest.mark.parametrize(
    ("shape", "size", "pose", "region", "inside"),
    [
        ("cylinder", (0.2,), (1.19, 0.0, 0.0), Disk((0.0, 0.0), 1.0), True),
        ("cylinder", (0.2,), (1.21, 0.0, 0.0), Disk((0.0, 0.0), 1.0), False),
        ("cylinder", (0.2,), (1.2, 0.0, 0.0), Disk((0.0, 0.0), 1.0), False),  # touching is outside
        ("cylinder", (0.25,), (1.25, 0.5, 0.0), Rectangle((0.0, 1.0), (0.0, 1.0)), False),  # touching
        ("box", (0.5, 0.5), (1.25, 0.0, 0.0), Disk((0.0, 0.0), 1.0), False),  # touching
        ("cylinder", (0.2,), (2.0, 2.0, 0.0), Rectangle((0.0, 1.0), (0.0, 1.0)), False),
        ("cylinder", (0.2,), (1.19, 0.5, 0.0), Rectangle((0.0, 1.0), (0.0, 1.0)), True),
        ("cylinder", (0.2,), (0.5, 1.21, 0.0), Rectangle((0.0, 1.0), (0.0, 1.0)), False),
        ("cylinder", (0.2,), (1.14, 1.14, 0.0), Rectangle((0.0, 1.0), (0.0, 1.0)), True),  # 0.198 m from the corner
        ("cylinder", (0.2,), (1.15, 1.15, 0.0), Rectangle((0.0, 1.0), (0.0, 1.0)), False),  # 0.212 m
        ("box", (0.5, 0.5), (1.24, 0.0, 0.0), Disk((0.0, 0.0), 1.0), True),
        ("box", (0.5, 0.5), (0.0, -1.24, 0.0), Disk((0.0, 0.0), 1.0), True),
        ("box", (0.5, 0.5), (0.0, 1.26, 0.0), Disk((0.0, 0.0), 1.0), False),
        ("box", (1.0, 0.2), (1.11, 0.0, math.pi / 2), Disk((0.0, 0.0), 1.0), False),  # turned: 0.1 m half width
        ("box", (1.0, 0.2), (1.45, 0.0, 0.0), Disk((0.0, 0.0), 1.0), True),  # along x it reaches 1.45 - 0.5
        ("box", (0.5, 0.5), (1.5, 1.5, 0.0), Disk((0.0, 0.0), 1.0), False),  # nearest corner 1.77 m away
        ("box", (0.5, 0.5), (0.9, 0.9, 0.0), Disk((0.0, 0.0), 1.0), True),  # nearest corner 0.92 m away
        ("box", (1.0, 0.2), (1.45, 0.5, 0.0), Rectangle((0.0, 1.0), (0.0, 1.0)), True),
        ("box", (1.0, 0.2), (1.55, 0.5, 0.0), Rectangle((0.0, 1.0), (0.0, 1.0)), False),
        ("box", (1.0, 0.2), (0.5, 1.09, 0.0), Rectangle((0.0, 1.0), (0.0, 1.0)), True),
        ("box", (1.0, 0.2), (0.5, 1.11, 0.0), Rectangle((0.0, 1.0), (0.0, 1.0)), False),
        ("box", (1.0, 0.2), (1.09, 0.5, math.pi / 2), Rectangle((0.0, 1.0), (0.0, 1.0)), True),
        ("box", (1.0, 0.2), (1.11, 0.5, math.pi / 2), Rectangle((0.0, 1.0), (0.0, 1.0)), False),
        # a long thin box at 45 degrees past the rectangle's corner: the world axes overlap, the box's own
        # axis across it separates them (corner (1, 1) is 0.354 m from the centre, half width 0.05)
        ("box", (2.0, 0.1), (1.25, 1.25, -math.pi / 4), Rectangle((0.0, 1.0), (0.0, 1.0)), False),
        ("box", (2.0, 0.1), (1.03, 1.03, -math.pi / 4), Rectangle((0.0, 1.0), (0.0, 1.0)), True),
        # the same box along the diagonal: its near end at (1.04, 1.04) is past the corner, at (0.94, 0.94) not
        ("box", (2.0, 0.1), (1.75, 1.75, math.pi / 4), Rectangle((0.0, 1.0), (0.0, 1.0)), False),
        ("box", (2.0, 0.1), (1.65, 1.65, math.pi / 4), Rectangle((0.0, 1.0), (0.0, 1.0)), True),
    ],
)
def test_a_footprint_in_a_region(shape, size, pose, region, inside):
    assert bool(footprint_in_region(shape, size, np.array(pose), region)) is inside


def test_footprints_are_tested_for_many_poses_at_once():
    poses = np.array([[1.19, 0.0, 0.0], [1.21, 0.0, 0.0]])
    disk, rect = Disk((0.0, 0.0), 1.0), Rectangle((-1.0, 1.0), (-1.0, 1.0))
    assert footprint_in_region("cylinder", (0.2,), poses, disk).tolist() == [True, False]
    assert footprint_in_region("box", (0.4, 0.4), poses, rect).tolist() == [True, False]
    assert footprint_in_region("box", (0.4, 0.4), poses, disk).tolist() == [True, False]


def test_samples_put_every_object_where_its_condition_wants_it():
    scene, test = goal_test()
    rng = np.random.default_rng(1)
    start = np.array([o.pose for o in scene.objects], float)
    for _ in range(200):
        objects = start.copy()
        objects[2] = (9.0, 5.2, 0.0)  # the can inside its keep-clear disk
        test.sample(rng, objects)
        assert math.hypot(objects[0, 0] - 12.0, objects[0, 1] - 2.5) <= 0.5
        assert 11.0 <= objects[1, 0] <= 13.0 and 7.0 <= objects[1, 1] <= 8.0 and abs(objects[1, 2]) <= 0.3
        assert math.hypot(objects[2, 0] - 9.0, objects[2, 1] - 5.0) >= 1.2
        assert 0.0 <= objects[2, 0] <= 15.0 and 0.0 <= objects[2, 1] <= 10.0


def test_samples_of_unmet_conditions_keep_the_rest_at_the_anchor():
    scene, test = goal_test()
    rng = np.random.default_rng(2)
    start = np.array([o.pose for o in scene.objects], float)
    anchor = start + 0.25  # the best node's poses
    unmet = np.array([True, True, False])
    left_alone = {0: 0, 1: 0}
    for _ in range(400):
        objects = start.copy()
        objects[2] = (9.0, 5.2, 0.0)
        test.sample(rng, objects, unmet=unmet, anchor=anchor)
        # the met keep-clear condition is always sampled, so the can leaves its disk
        assert math.hypot(objects[2, 0] - 9.0, objects[2, 1] - 5.0) >= 1.2
        sampled = [
            math.hypot(objects[0, 0] - 12.0, objects[0, 1] - 2.5) <= 0.5,
            11.0 <= objects[1, 0] <= 13.0 and 7.0 <= objects[1, 1] <= 8.0,
        ]
        assert any(sampled)  # never both left out
        for c, was in enumerate(sampled):
            if not was:
                assert objects[c].tolist() == anchor[c].tolist()
                left_alone[c] += 1
    # each open condition is left out when its coin says so and the other's does not: 1/4 of samples, plus
    # half of the 1/4 where both coins said no and the redraw picked the other
    for c in (0, 1):
        assert 400 * 3 / 8 - 45 <= left_alone[c] <= 400 * 3 / 8 + 45
    # one open condition: it and the met ones are sampled, nothing is left at the anchor
    objects = start.copy()
    test.sample(rng, objects, unmet=np.array([True, False, False]), anchor=anchor)
    assert math.hypot(objects[0, 0] - 12.0, objects[0, 1] - 2.5) <= 0.5
    assert 11.0 <= objects[1, 0] <= 13.0
    # without an anchor the objects of the conditions left out stay where they were
    kept = 0
    for _ in range(40):
        objects = start.copy()
        test.sample(rng, objects, unmet=unmet)
        kept += objects[0].tolist() == start[0].tolist() or objects[1].tolist() == start[1].tolist()
    assert 0 < kept < 40


def box_points(size, pose, n=60):
    """Points filling a box footprint (an n x n grid over it, edges included), in the world frame."""
    u, v = np.meshgrid(np.linspace(-size[0] / 2, size[0] / 2, n), np.linspace(-size[1] / 2, size[1] / 2, n))
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return np.stack([pose[0] + c * u - s * v, pose[1] + s * u + c * v], axis=-1).reshape(-1, 2)


def test_footprints_in_regions_agree_with_points_filling_the_footprint():
    # Random boxes and cylinders near random disks and rectangles; the answer from a grid of points over the
    # footprint (in when a point lies 2 cm or more inside the region, out when every point is 2 cm or more
    # outside it; poses in between are skipped).
    rng = np.random.default_rng(4)
    decided = {True: 0, False: 0}
    for _ in range(1500):
        cx, cy = rng.uniform(2.0, 8.0, 2)
        if rng.random() < 0.5:
            region = Disk((cx, cy), rng.uniform(0.2, 1.5))
        else:
            w, h = rng.uniform(0.2, 2.0, 2)
            region = Rectangle((cx - w / 2, cx + w / 2), (cy - h / 2 + 0.3, cy + h / 2 + 0.3))
        pose = (cx + rng.uniform(-1.8, 1.8), cy + rng.uniform(-1.8, 1.8), rng.uniform(-math.pi, math.pi))
        if rng.random() < 0.3:
            shape, size = "cylinder", (rng.uniform(0.1, 0.6),)
            angles = np.linspace(0, 2 * math.pi, 240, endpoint=False)
            radii = np.linspace(0.0, size[0], 40)
            r, a = np.meshgrid(radii, angles)
            points = np.stack([pose[0] + r * np.cos(a), pose[1] + r * np.sin(a)], axis=-1).reshape(-1, 2)
        else:
            shape, size = "box", (rng.uniform(0.1, 2.0), rng.uniform(0.1, 1.0))
            points = box_points(size, pose)
        if isinstance(region, Disk):
            depth = region.radius - np.hypot(points[:, 0] - region.center[0], points[:, 1] - region.center[1])
        else:
            (x0, x1), (y0, y1) = region.x, region.y
            inner = np.minimum(
                np.minimum(points[:, 0] - x0, x1 - points[:, 0]), np.minimum(points[:, 1] - y0, y1 - points[:, 1])
            )
            outer = -np.hypot(np.maximum(np.maximum(x0 - points[:, 0], points[:, 0] - x1), 0.0),
                              np.maximum(np.maximum(y0 - points[:, 1], points[:, 1] - y1), 0.0))  # fmt: skip
            depth = np.where(inner > 0, inner, outer)
        deepest = float(depth.max())
        if abs(deepest) < 0.02:
            continue
        expected = deepest > 0
        assert bool(footprint_in_region(shape, size, np.array(pose), region)) is expected, (shape, size, pose, region)
        decided[expected] += 1
    assert min(decided.values()) > 250


def test_the_one_goal_shortcut_is_taken_only_for_one_goal_without_a_heading():
    two = scene_with(
        goals=[{"object": "box", "center": [12.0, 2.5], "radius": 0.5}, {"object": "can", "center": [3.0, 8.0], "radius": 0.5}],
        keep_clear=None,
    )  # fmt: skip
    test = GoalTest(two, StateLayout(3, 3))
    assert not test.holds(at(two))  # the box at its goal, the can not
    assert test.holds(at(two, can=(3.0, 8.0, 0.0)))
    headed = scene_with(
        goals=[{"object": "crate", "center": [12.0, 7.5], "radius": 0.5, "yaw": 0.5, "yaw_tolerance": 0.25}],
        keep_clear=None,
    )
    test = GoalTest(headed, StateLayout(3, 3))
    assert not test.holds(at(headed, crate=(12.0, 7.5, 0.0))) and test.holds(at(headed, crate=(12.0, 7.5, 0.6)))
    assert test.holds(at(headed, crate=(12.0, 7.5, 0.75)))  # exactly at the tolerance still holds
    # 0.95 rad is 0.45 rad from the goal's 0.5, 0.2 rad beyond its tolerance
    assert test.gap(at(headed, crate=(12.0, 7.5, 0.95))) == pytest.approx(0.1)
    assert test.gap(at(headed, crate=(12.0, 7.5, 0.05))) == pytest.approx(0.1)


def test_headings_are_sampled_across_the_tolerance_around_the_goal_heading():
    scene = scene_with(
        goals=[{"object": "crate", "center": [12.0, 7.5], "radius": 0.5, "yaw": 0.5, "yaw_tolerance": 0.25}]
    )
    test = GoalTest(scene, StateLayout(3, 3))
    rng = np.random.default_rng(5)
    headings = []
    for _ in range(200):
        objects = np.array([o.pose for o in scene.objects], float)
        test.sample(rng, objects)
        headings.append(objects[1, 2])
    assert 0.25 <= min(headings) < 0.3 and 0.7 < max(headings) <= 0.75


def test_a_keep_clear_region_moves_each_of_its_objects_across_the_whole_floor():
    doc_clear = [{"region": {"x": [4.0, 10.0], "y": [2.0, 8.0]}}]  # holds the start of all three objects
    scene = scene_with(keep_clear=doc_clear, goals=None)
    test = GoalTest(scene, StateLayout(3, 3))
    rng = np.random.default_rng(6)
    moved = []
    for _ in range(100):
        objects = np.array([o.pose for o in scene.objects], float)
        objects[0] = (12.0, 9.0, 0.0)  # the box starts clear of the region: only the others must move
        test.sample(rng, objects)
        assert objects[0].tolist() == [12.0, 9.0, 0.0]
        assert all(
            not footprint_in_region(o.shape, o.size, objects[i], test.clears[0].region)
            for i, o in enumerate(scene.objects)
        )
        moved.append(objects[2, :2])
    moved = np.array(moved)
    # uniform over the 15 m x 10 m floor outside the region
    assert moved[:, 0].min() < 2.0 and moved[:, 0].max() > 13.0 and moved[:, 1].min() < 1.5 and moved[:, 1].max() > 8.5


def test_two_open_conditions_of_two_and_a_keep_clear_left_at_the_anchor():
    two = scene_with(keep_clear=None)
    test = GoalTest(two, StateLayout(3, 3))
    rng = np.random.default_rng(7)
    start = np.array([o.pose for o in two.objects], float)
    anchor = start + 0.25
    left = 0
    for _ in range(100):
        objects = start.copy()
        test.sample(rng, objects, unmet=np.array([True, True]), anchor=anchor)
        left += objects[0].tolist() == anchor[0].tolist() or objects[1].tolist() == anchor[1].tolist()
    assert 60 < left < 90  # one of the two is left out unless both coins keep theirs: 3/4 of samples
    scene, test = goal_test()
    start = np.array([o.pose for o in scene.objects], float)
    anchor = start + 0.25
    anchored = 0
    for _ in range(100):
        objects = start.copy()
        test.sample(rng, objects, unmet=np.array([True, False, True]), anchor=anchor)
        anchored += objects[2].tolist() == anchor[2].tolist()  # the keep-clear condition left out
    assert 20 < anchored < 60  # 3/8 of samples, as in test_samples_of_unmet_conditions_keep_the_rest_at_the_anchor


def test_a_scene_without_conditions_holds_everywhere():
    scene = replace(krex_scene(), goals=())
    test = GoalTest(scene, StateLayout(3, 1))
    assert test.per_condition(np.zeros((4, 6))).shape == (4, 0) and test.per_condition(np.zeros(6)).shape == (0,)
    assert test.per_condition(np.zeros((4, 6))).dtype == bool
    assert test.holds(np.zeros((4, 6))).tolist() == [True] * 4 and test.met(np.zeros(6)) == 0


def test_the_gap_of_a_turned_box_in_a_keep_clear_region_counts_its_whole_reach():
    doc = copy.deepcopy(BASE)
    doc["objects"][0]["pose"] = [6.0, 3.0, 0.7]  # the box starts turned
    doc["keep_clear"] = [{"region": {"x": [4.0, 8.0], "y": [1.0, 4.0]}, "objects": ["box"]}]
    doc["goals"] = doc["goals"][1:]  # only the crate's goal, which at() meets
    scene = parse_scene(doc, source="goals.toml")
    test = GoalTest(scene, StateLayout(3, 3))
    # the box's centre 1 m inside the region's nearest edge (y = 4), plus its half diagonal, whatever its heading
    for yaw in (0.0, 0.7, 1.0):
        assert test.gap(at(scene, box=(6.0, 3.0, yaw))) == pytest.approx(1.0 + 0.25 * math.sqrt(2))
