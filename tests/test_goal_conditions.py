"""The goal conditions' parts (`rearrange.goals`) on hand-placed poses: how each condition is described, which
footprints count as in a region, the gap to the goal, and where goal samples put the objects."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rearrange.goals import GoalTest, describe_condition, footprint_in_region
from rearrange.scene import Disk, Goal, KeepClear, Rectangle
from rearrange.state import StateLayout
from test_goals import config, scene_with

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
