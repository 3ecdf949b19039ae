"""Robot helpers against answers worked out another way: the support distance of a footprint against its
corners, the push primitive's noisy distance, truncated actions, parameter checks."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from conftest import krex_scene
from rearrange.robots import Action, PrimitiveNoise, make_robot, params_have, push_geometry, support_distance
from rearrange.scene import MovableObject


@pytest.mark.parametrize("yaw", [0.0, 0.3, 1.2, -2.0, math.pi / 2])
@pytest.mark.parametrize("heading", [0.0, 0.9, 2.5, -1.3])
def test_the_support_distance_of_a_box_is_its_farthest_corner_along_the_direction(yaw, heading):
    box = MovableObject("box", "box", (1.0, 0.5), (0.0, 0.0, yaw), 10.0)
    u = np.array([math.cos(heading), math.sin(heading)])
    c, s = math.cos(yaw), math.sin(yaw)
    corners = [(c * x - s * y, s * x + c * y) for x in (-0.5, 0.5) for y in (-0.25, 0.25)]
    assert support_distance(box, yaw, u) == pytest.approx(max(np.dot(k, u) for k in corners))


def test_the_support_distance_of_a_cylinder_is_its_radius():
    can = MovableObject("can", "cylinder", (0.3,), (0.0, 0.0, 0.0), 1.0)
    assert support_distance(can, 1.0, np.array([0.6, 0.8])) == 0.3


def test_a_noisy_push_drives_its_distance_scaled_by_0_8_to_1_2_plus_a_standoff():
    # a box 3 m from its target (no jitter on the target): drive 3 m x [0.8, 1.2] + a standoff in [0.02, 0.15]
    box = MovableObject("box", "box", (0.5, 0.5), (6.0, 5.0, 0.0), 10.0)
    rng = np.random.default_rng(12)
    noise = PrimitiveNoise(target_position=0.0)
    drives = np.array(
        [
            push_geometry(rng, box, np.array([6.0, 5.0, 0.0]), np.array([9.0, 5.0]), noise, 0.6).drive
            for _ in range(3000)
        ]
    )
    assert drives.min() >= 2.4 + 0.02 and drives.max() <= 3.6 + 0.15
    assert drives.min() < 2.5 and drives.max() > 3.65
    assert drives.mean() == pytest.approx(3.0 + 0.085, abs=0.02)
    # without noise: 3 m and the 5 cm standoff, from behind the box (its half width, the standoff, the reach)
    plain = push_geometry(rng, box, np.array([6.0, 5.0, 0.0]), np.array([9.0, 5.0]), None, 0.6)
    assert plain.drive == pytest.approx(3.05)
    assert plain.behind == pytest.approx([6.0 - 0.25 - 0.05 - 0.6, 5.0, 0.0])
    assert push_geometry(rng, box, np.array([6.0, 5.0, 0.0]), np.array([6.0, 5.0]), None, 0.6) is None
    # turned by 0.5 with a point contact (no pusher width given): a quarter of the box's width to the right
    turned = push_geometry(rng, box, np.array([6.0, 5.0, 0.0]), np.array([9.0, 5.0]), None, 0.6, turn=0.5)
    assert turned.behind == pytest.approx([5.1, 5.0 - 0.125, 0.0])


def test_a_truncated_action_keeps_its_type_parameters_and_object():
    push = Action("push", {"start": [1, 2, 3], "distance": 1.0}, 40, "box")
    assert push.truncated(7) == Action("push", {"start": [1, 2, 3], "distance": 1.0}, 7, "box")
    assert push.is_primitive and not Action("random", {}, 3).is_primitive


def test_parameter_checks_refuse_unknown_action_types_and_bad_numbers():
    assert not params_have({"v": 1.0}, None)
    assert params_have({"v": 1.0, "target": [1, 2, 3]}, {"v": 0, "target": 3})
    assert not params_have({"v": True}, {"v": 0})
    assert not params_have({"v": math.nan}, {"v": 0})
    assert not params_have({"target": [1, 2]}, {"target": 3})
    car = make_robot(krex_scene(), 0.01)
    assert car.params_valid("random", {"v": 0.1, "steer": 0.0}) and not car.params_valid("fly", {})


def test_an_unknown_robot_type_is_a_one_line_error_naming_the_known_ones():
    scene = krex_scene()
    odd = dataclasses.replace(scene, robot=dataclasses.replace(scene.robot, type="wheel"))
    with pytest.raises(ValueError, match=r"^unknown robot type 'wheel' \(known: krex, herb, pusher\)$"):
        make_robot(odd, 0.01)
