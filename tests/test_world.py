"""Physics outcomes of roll-outs: pushes move boxes, boxes stop, walls and bounds truncate."""

from __future__ import annotations

import math
import time
from dataclasses import replace

import mujoco
import numpy as np
import pytest

from conftest import krex_scene, wall
from rearrange.planner import truncate
from rearrange.robots import Action, make_robot
from rearrange.scene import MovableObject
from rearrange.world import PhysicsOptions, World, perturbed_model


def drive(v: float, seconds: float, steer: float = 0.0) -> list[Action]:
    return [Action("random", {"v": v, "steer": steer}, int(round(seconds / 0.01)))]


def simulate(scene, candidates):
    robot = make_robot(scene, 0.01)
    with World(scene, robot) as world:
        start = world.start_config()
        controls = [robot.controls(c, start[:3]) for c in candidates]
        return start, controls, world.simulate(start[None], controls)


def test_push_primitive_moves_the_box_to_its_target():
    scene = krex_scene()
    robot = make_robot(scene, 0.01)
    with World(scene, robot) as world:
        start = world.start_config()
        actions = robot.push(np.random.default_rng(0), start[:3], 0, start[3:6], np.array([10.0, 5.0]), None)
        controls = robot.controls(actions, start[:3])
        out = world.simulate(start[None], [controls])
    assert [a.type for a in actions] == ["transit", "push"]
    assert out.ok[0] and out.valid_steps[0] == len(controls)
    box = out.end[0][3:6]
    assert box[0] == pytest.approx(10.0, abs=0.05)  # pushed 4 m along +x
    assert box[1] == pytest.approx(5.0, abs=0.05)


def test_car_tracks_its_commanded_arc_within_a_centimetre():
    _, controls, out = simulate(krex_scene(objects=()), [drive(0.5, 3.0, steer=0.4)])
    n = len(controls[0])
    error = np.hypot(*(out.qpos[0][:n, :2] - controls[0][:, :2]).T)
    assert error.max() < 0.01


def test_pushed_box_stops_when_the_car_stops():
    # Car front at 2.6 m, box face at 5.75 m: 5 s at 0.5 m/s pushes the box about 0.35 m.
    _, controls, out = simulate(krex_scene(), [drive(0.5, 7.0)])
    n = len(controls[0])
    assert out.ok[0]
    box_x = out.qpos[0][:, 3]
    assert box_x[n - 1] > 6.3  # it moved
    assert abs(box_x[-1] - box_x[n - 1]) < 0.02  # and came to rest within 2 cm of the car stopping
    assert abs(box_x[-1] - box_x[-2]) < 1e-4


def test_untouched_objects_do_not_drift():
    far = MovableObject("far", "cylinder", (0.3,), (10.0, 8.0, 0.0), 5.0)
    scene = krex_scene(objects=(MovableObject("box", "box", (0.5, 0.5), (6.0, 2.0, 0.0), 10.0), far))
    _, _, out = simulate(scene, [drive(0.5, 3.0)])
    assert np.abs(out.end[0][3:] - np.array([6.0, 2.0, 0.0, 10.0, 8.0, 0.0])).max() < 1e-9


def test_touching_a_wall_truncates_the_candidate_before_the_wall():
    scene = krex_scene(
        objects=(MovableObject("box", "box", (0.5, 0.5), (6.0, 1.0, 0.0), 10.0),),
        obstacles=(wall(5.0),),
        goal=("box", (12.0, 1.0), 0.5),
    )
    _, controls, out = simulate(scene, [drive(0.5, 5.0)])
    assert 0 < out.valid_steps[0] < len(controls[0])
    assert World.reason_names[out.reason[0]] == "obstacle"
    car_front = out.end[0][0] + 0.6
    assert 4.8 < car_front <= 4.86  # stopped at the wall's face (x = 4.85)


def test_leaving_the_bounds_truncates_and_reports_bounds():
    _, controls, out = simulate(krex_scene(robot=(2.0, 5.0, np.pi)), [drive(0.5, 5.0)])
    assert World.reason_names[out.reason[0]] == "bounds"
    assert out.end[0][0] - 0.6 >= 0.0  # the car's rear is still inside x >= 0


def test_a_candidate_invalid_from_its_first_step_is_discarded():
    # The car's rear touches the boundary; reversing leaves the bounds at once.
    _, _, out = simulate(krex_scene(robot=(0.6, 5.0, 0.0)), [drive(-0.5, 2.0), drive(0.5, 1.0)])
    assert out.valid_steps[0] == 0 and not out.ok[0]
    assert out.ok[1]


def test_crushing_a_box_against_a_wall_is_invalid():
    scene = krex_scene(
        objects=(MovableObject("box", "box", (0.5, 0.5), (6.0, 5.0, 0.0), 10.0),),
        obstacles=(wall(7.0),),
        goal=("box", (12.0, 1.0), 0.5),
    )
    _, controls, out = simulate(scene, [drive(0.5, 10.0)])
    assert out.valid_steps[0] < len(controls[0])
    # the car is stopped by the wedged box (it falls behind its command) or contacts penetrate too deep
    assert World.reason_names[out.reason[0]] in ("robot", "penetration")
    # the box never went through the wall
    assert out.end[0][3] + 0.25 < 7.0


def test_batched_roll_out_equals_one_candidate_at_a_time():
    scene = krex_scene()
    robot = make_robot(scene, 0.01)
    rng = np.random.default_rng(3)
    with World(scene, robot) as world:
        start = world.start_config()
        candidates = [[a] for a in robot.random_actions(rng, 6)]
        candidates.append(robot.push(rng, start[:3], 0, start[3:6], np.array([9.0, 6.0]), None))
        controls = [robot.controls(c, start[:3]) for c in candidates]
        batch = world.simulate(start[None], controls)
        for i, c in enumerate(controls):
            alone = world.simulate(start[None], [c])
            assert alone.valid_steps[0] == batch.valid_steps[i]
            np.testing.assert_array_equal(alone.end[0], batch.end[i])


def test_a_roll_out_asked_for_some_columns_records_those_of_every_step_and_the_same_ends():
    scene = krex_scene()
    robot = make_robot(scene, 0.01)
    with World(scene, robot) as world:
        start = world.start_config()
        candidates = mixed_candidates(robot, start, np.random.default_rng(5))
        controls = [robot.controls(c, start[:3]) for c in candidates]
        whole = world.simulate(start[None], controls)
        box = world.simulate(start[None], controls, columns=[3, 4, 5])
    assert whole.valid_steps.tolist() == box.valid_steps.tolist() and np.array_equal(whole.end, box.end)
    assert whole.ok.tolist() == box.ok.tolist() and 0 < whole.ok.sum() < len(candidates)
    for full, track in zip(whole.qpos, box.qpos):
        assert full.shape[1] == 6 and track.shape == (len(full), 3)
        np.testing.assert_array_equal(track, full[:, 3:6])
    pushed = [t for t in box.qpos if len(t) and np.hypot(*(t[-1, :2] - start[3:5])) > 0.1]
    assert pushed  # the push moved the box, and its track shows it


@pytest.mark.parametrize("mass", [1e-4, 1e4])
def test_extreme_masses_and_wedged_objects_end_candidates_not_the_plan(mass):
    # A feather-light or immovable box wedged between the car and a wall, with a second one behind it.
    objects = (
        MovableObject("box", "box", (0.5, 0.5), (6.0, 5.0, 0.0), mass),
        MovableObject("drum", "cylinder", (0.2,), (6.6, 5.0, 0.0), mass),
    )
    scene = krex_scene(objects=objects, obstacles=(wall(7.2),))
    candidates = [drive(0.5, 8.0, steer) for steer in (0.0, 0.2, -0.2)]
    _, controls, out = simulate(scene, candidates)
    assert np.isfinite(out.end).all()
    straight = World.reason_names[out.reason[0]]
    assert out.valid_steps[0] < len(controls[0])  # driving into the wedge is never valid to the end
    assert straight in ("penetration", "robot")
    if mass > 1:
        assert straight == "robot"  # the car cannot shove 10 t: it falls behind its command
    from rearrange.pipeline import solve
    from rearrange.planner import planner_options

    solution = solve(scene, planner_options("hybrid", seed=0, max_iterations=5))
    assert solution.document["stats"]["iterations"] == 5


def test_a_truncated_action_replays_exactly_the_first_steps_of_the_full_one():
    # Replay regenerates controls from the stored (truncated) actions: they must be a prefix of what the
    # planner rolled out, or the replayed path drifts from the planned one.
    scene = krex_scene()
    robot = make_robot(scene, 0.01)
    rng = np.random.default_rng(5)
    start = np.array([2.0, 5.0, 0.3])
    sequences = [
        robot.random_actions(rng, 1),
        robot.transit(rng, start, np.array([9.0, 2.0, 2.0]), None),
        robot.push(rng, start, 0, np.array([6.0, 5.0, 0.0]), np.array([11.0, 8.0]), None),
    ]
    for actions in sequences:
        full = robot.controls(actions, start)
        for cut in (1, len(full) // 3, len(full) - 1):
            kept = list(truncate(actions, cut))  # what the planner stores for a truncated candidate
            np.testing.assert_array_equal(robot.controls(kept, start), full[:cut])


def test_a_short_candidate_beside_a_long_one_costs_only_its_own_steps(tmp_path, monkeypatch, capfd):
    monkeypatch.chdir(tmp_path)  # MuJoCo's default warning handler would write MUJOCO_LOG.TXT here
    scene = krex_scene()
    short, long = drive(0.3, 0.3), drive(-0.3, 4.0)
    start, controls, out = simulate(scene, [short, long])
    assert out.ok.all() and list(out.valid_steps) == [30, 400]
    settle = 15
    # the short one's steps past its end are not simulated, whatever the chunks
    assert out.steps_simulated == 30 + 400 + 2 * settle
    assert out.end[0][0] > start[0] + 0.05 and out.end[1][0] < start[0] - 0.5  # each went its own way
    assert not list(tmp_path.iterdir())
    assert "WARNING" not in capfd.readouterr().out


def mixed_candidates(robot, start, rng):
    """Random drives, transits and pushes from `start`; some run into the wall, some end early."""
    candidates = [[a] for a in robot.random_actions(rng, 5)]
    candidates += [
        robot.transit(rng, start[:3], np.array([x, y, yaw]), None)
        for x, y, yaw in ((9.0, 2.0, 2.0), (4.0, 8.0, -1.0), (7.0, 5.0, 3.0))
    ]
    candidates.append(robot.push(rng, start[:3], 0, start[3:6], np.array([9.0, 6.0]), None))
    candidates.append([])  # nothing to roll out: discarded
    return candidates


@pytest.mark.parametrize("threads", [2, 3, 16])
def test_a_batch_rolls_out_the_same_on_any_number_of_threads(threads):
    # Each thread makes its candidates' lazy controls (OMPL's Dubins curves among them) while the others
    # step: the outcome must be the one of a single thread, bit for bit.
    scene = krex_scene(obstacles=(wall(7.5),))
    robot = make_robot(scene, 0.01)
    outcomes = []
    for nthread in (1, threads):
        with World(scene, robot, PhysicsOptions(nthread=nthread)) as world:
            start = world.start_config()
            candidates = mixed_candidates(robot, start, np.random.default_rng(11))
            outcomes.append(world.simulate(start[None], [robot.lazy_controls(c, start[:3]) for c in candidates]))
    one, many = outcomes
    assert one.valid_steps.tolist() == many.valid_steps.tolist() and one.reason.tolist() == many.reason.tolist()
    assert 0 < one.ok.sum() < len(one.ok) and "obstacle" in [World.reason_names[r] for r in one.reason]
    assert np.array_equal(one.end, many.end) and all(np.array_equal(a, b) for a, b in zip(one.qpos, many.qpos))
    assert one.steps_simulated == many.steps_simulated


def test_a_deadline_that_has_passed_abandons_the_batch():
    scene = krex_scene()
    robot = make_robot(scene, 0.01)
    with World(scene, robot) as world:
        start = world.start_config()
        controls = [robot.controls(drive(0.5, 2.0, steer), start[:3]) for steer in (0.0, 0.3, -0.3)]
        out = world.simulate(start[None], controls, deadline=time.perf_counter() - 1.0)
        assert out.expired and not out.ok.any()
        # every candidate discarded: no valid steps, no reason, ending where it started, no states
        assert out.valid_steps.tolist() == [0, 0, 0] and out.reason.tolist() == [0, 0, 0]
        assert (out.valid_steps.dtype.kind, out.reason.dtype.kind, out.ok.dtype) == ("i", "i", np.dtype(bool))
        np.testing.assert_array_equal(out.end, np.repeat(start[None], 3, axis=0))
        assert [q.shape for q in out.qpos] == [(0, world.nq)] * 3 and out.steps_simulated == 0
        assert world.simulate(start[None], controls).ok.all()  # the world is still usable after it


class Broken:
    """Lazy controls whose rows cannot be made."""

    steps = 50

    def segment(self, begin, end):
        raise ValueError("no rows")


def test_an_error_making_controls_on_any_thread_reaches_the_caller():
    scene = krex_scene()
    robot = make_robot(scene, 0.01)
    with World(scene, robot, PhysicsOptions(nthread=2)) as world:
        start = world.start_config()
        fine = robot.controls(drive(0.5, 2.0), start[:3])
        for controls in ([Broken(), fine, fine], [fine, fine, Broken()], [Broken(), Broken()]):
            with pytest.raises(ValueError, match="no rows"):
                world.simulate(start[None], controls)
        assert world.simulate(start[None], [fine, fine]).ok.all()


class Recorded:
    """Lazy controls (the `steps` + `segment` interface) that remember how far they were asked."""

    def __init__(self, rows):
        self.rows, self.steps, self.asked = rows, len(rows), 0

    def segment(self, begin, end):
        self.asked = max(self.asked, min(end, self.steps))
        return self.rows[begin:end]


def test_lazy_controls_are_asked_only_for_the_rows_the_roll_out_reaches():
    scene = krex_scene(
        objects=(MovableObject("box", "box", (0.5, 0.5), (6.0, 1.0, 0.0), 10.0),),
        obstacles=(wall(5.0),),
        goal=("box", (12.0, 1.0), 0.5),
    )
    robot = make_robot(scene, 0.01)
    with World(scene, robot) as world:
        start = world.start_config()
        into_wall = robot.controls(drive(0.5, 20.0), start[:3])  # hits the wall after ~5 s of 20
        away = robot.controls(drive(-0.5, 2.0), start[:3])
        eager = world.simulate(start[None], [into_wall, away])
        lazy = [Recorded(into_wall), Recorded(away)]
        out = world.simulate(start[None], lazy)
    assert World.reason_names[out.reason[0]] == "obstacle"
    assert out.valid_steps.tolist() == eager.valid_steps.tolist()
    assert np.array_equal(out.end, eager.end) and all(np.array_equal(a, b) for a, b in zip(out.qpos, eager.qpos))
    assert lazy[0].asked < len(into_wall) / 2  # the rows past the wall were never made
    assert lazy[1].asked == len(away)


@pytest.mark.parametrize("seed", range(4))
def test_the_cars_lazy_controls_equal_its_controls_however_they_are_cut(seed):
    scene = krex_scene()
    robot = make_robot(scene, 0.01)
    rng = np.random.default_rng(seed)
    start = np.array([2.0, 5.0, 0.3])
    push = robot.push(rng, start, 0, np.array([6.0, 5.0, 0.0]), np.array([9.0, 3.0]), None)
    transit = robot.transit(rng, start, np.array([12.0, 2.0, -2.5]), None)
    for actions in (
        push,
        transit,
        robot.random_actions(rng, 1) + transit,
        list(truncate(push, sum(a.steps for a in push) // 2)),
    ):
        whole = robot.controls(actions, start)
        lazy = robot.lazy_controls(actions, start)
        cuts = np.cumsum(rng.integers(1, 300, 200))
        ends = [0] + [int(c) for c in cuts if c < lazy.steps] + [lazy.steps]
        rows = np.concatenate([lazy.segment(a, b) for a, b in zip(ends, ends[1:])])
        assert lazy.steps == len(whole) and np.array_equal(rows, whole)


BOX_AND_CAN = (
    MovableObject("box", "box", (0.5, 0.5), (6.0, 5.0, 0.0), 10.0),
    MovableObject("can", "cylinder", (0.2,), (9.0, 3.0, 0.5), 4.0),
)


def test_object_poses_are_the_rows_of_every_object_in_one_or_many_configurations():
    scene = krex_scene(objects=BOX_AND_CAN)
    with World(scene, make_robot(scene, 0.01)) as world:
        start = world.start_config()
        np.testing.assert_array_equal(world.object_poses(start), [[6.0, 5.0, 0.0], [9.0, 3.0, 0.5]])
        moved = start + 1.0
        np.testing.assert_array_equal(
            world.object_poses(np.stack([start, moved])),
            [[[6.0, 5.0, 0.0], [9.0, 3.0, 0.5]], [[7.0, 6.0, 1.0], [10.0, 4.0, 1.5]]],
        )


def test_rest_states_hold_the_configurations_at_time_zero_and_standing_still():
    scene = krex_scene(objects=BOX_AND_CAN)
    with World(scene, make_robot(scene, 0.01)) as world:
        start = world.start_config()  # 3 joints of the car and 3 numbers per object: 9 positions, 9 speeds
        configs = np.stack([start, start + 0.25])
        states = world.rest_states(configs)
        assert states.shape == (2, world.nstate)
        assert np.all(states[:, 0] == 0.0)  # time
        np.testing.assert_array_equal(states[:, 1:10], configs)
        assert np.all(states[:, 10:19] == 0.0)  # velocities
        np.testing.assert_array_equal(world.configs_of(states), configs)
        one = world.rest_states(start)  # a single configuration gives one row
        assert one.shape == (1, world.nstate)
        np.testing.assert_array_equal(one[0], states[0])


def test_a_perturbed_model_scales_each_objects_mass_and_sliding_resistance():
    scene = krex_scene(objects=BOX_AND_CAN)
    with World(scene, make_robot(scene, 0.01)) as world:
        model = world.model
        out = perturbed_model(model, scene, np.array([1.2, 0.5]), np.array([0.9, 2.0]))
        box, can = out.body("object_0").id, out.body("object_1").id
        assert out.body_mass[box] == pytest.approx(12.0) and out.body_mass[can] == pytest.approx(2.0)
        np.testing.assert_allclose(out.body_inertia[box] / model.body_inertia[box], [1.2, 1.2, 1.2])
        np.testing.assert_allclose(out.body_inertia[can] / model.body_inertia[can], [0.5, 0.5, 0.5])
        # damping 50 kg/s and friction 5 N per kg along x and y, 2 and 1 per kg about yaw; the box's scaled by
        # 1.2 * 0.9, the can's by 0.5 * 2 (unchanged)
        expected = {
            "object_0_x": (540.0, 54.0),
            "object_0_y": (540.0, 54.0),
            "object_0_yaw": (21.6, 10.8),
            "object_1_x": (200.0, 20.0),
            "object_1_y": (200.0, 20.0),
            "object_1_yaw": (8.0, 4.0),
        }
        for joint, (damping, friction) in expected.items():
            dof = out.joint(joint).dofadr[0]
            assert out.dof_damping[dof] == pytest.approx(damping), joint
            assert out.dof_frictionloss[dof] == pytest.approx(friction), joint
        # derived constants recomputed: a free slide's inverse weight is 1 / mass
        assert out.dof_invweight0[out.joint("object_0_x").dofadr[0]] == pytest.approx(1 / 12.0)
        assert out.dof_invweight0[out.joint("object_1_y").dofadr[0]] == pytest.approx(1 / 2.0)
        assert model.body_mass[box] == pytest.approx(10.0)  # the nominal model is left alone
        assert model.dof_damping[model.joint("object_0_x").dofadr[0]] == pytest.approx(500.0)
        same = perturbed_model(model, scene, np.ones(2), np.ones(2))
        for field in ("body_mass", "body_inertia", "dof_damping", "dof_frictionloss", "dof_invweight0"):
            np.testing.assert_array_equal(getattr(same, field), getattr(model, field), err_msg=field)


class FakeRenderer:
    """Stands in for `mujoco.Renderer`: records what it is given and returns a frame that numbers the call."""

    made: list = []

    def __init__(self, model, height, width):
        self.model = model
        self.size = (height, width)
        self.scenes: list = []
        self.closed = False
        self.image = np.zeros((height, width, 3), np.uint8)
        FakeRenderer.made.append(self)

    def update_scene(self, data, camera):
        body = data.model.body("object_0").id
        self.scenes.append(
            (
                data.qpos.copy(),
                data.xpos[body].copy(),
                tuple(camera.lookat),
                camera.distance,
                camera.elevation,
                camera.azimuth,
            )
        )

    def render(self):
        self.image[:] = len(self.scenes)  # the same buffer every time, as MuJoCo's renderer does
        return self.image

    def close(self):
        self.closed = True


def test_render_frames_poses_each_configuration_under_a_camera_over_the_bounds(monkeypatch):
    monkeypatch.setattr("mujoco.Renderer", FakeRenderer)
    FakeRenderer.made = []
    scene = krex_scene(objects=BOX_AND_CAN, bounds=((1.0, 15.0), (-2.0, 10.0)))
    with World(scene, make_robot(scene, 0.01)) as world:
        start = world.start_config()
        moved = start.copy()
        moved[3:5] = (7.0, 4.0)  # the box
        frames = world.render_frames(np.stack([start, moved]))
        single = world.render_frames(start, width=32, height=24)
    first, second = FakeRenderer.made
    assert first.model is world.model and second.model is world.model
    assert first.size == (480, 640) and second.size == (24, 32)
    assert first.closed and second.closed
    assert [f.shape for f in frames] == [(480, 640, 3), (480, 640, 3)] and single[0].shape == (24, 32, 3)
    assert [int(f[0, 0, 0]) for f in frames] == [1, 2]  # each frame kept, not the renderer's buffer
    assert len(first.scenes) == 2 and len(second.scenes) == 1
    for (qpos, box, lookat, distance, elevation, azimuth), config in zip(first.scenes, (start, moved)):
        np.testing.assert_array_equal(qpos, config)
        np.testing.assert_allclose(box[:2], config[3:5])  # positions computed for the configuration
        # the middle of x in [1, 15], y in [-2, 10] on the floor; 1.1 times the longer side (14 m) plus 0.5 m
        assert lookat == (8.0, 4.0, 0.0)
        assert distance == pytest.approx(15.9)
        assert (elevation, azimuth) == (-55.0, 90.0)


def test_render_frames_closes_its_renderer_when_posing_fails(monkeypatch):
    monkeypatch.setattr("mujoco.Renderer", FakeRenderer)
    FakeRenderer.made = []
    scene = krex_scene()
    with World(scene, make_robot(scene, 0.01)) as world, pytest.raises(ValueError):
        world.render_frames(np.zeros((1, world.nq + 1)))  # one number too many for qpos
    assert FakeRenderer.made[0].closed


def test_render_frames_without_an_opengl_backend_says_what_to_install(monkeypatch):
    def no_context(model, height, width):
        raise mujoco.FatalError("gladLoadGL error")

    monkeypatch.setattr("mujoco.Renderer", no_context)
    scene = krex_scene()
    with World(scene, make_robot(scene, 0.01)) as world, pytest.raises(RuntimeError) as caught:
        world.render_frames(world.start_config())
    assert str(caught.value) == (
        "no OpenGL backend for MuJoCo's renderer (FatalError: gladLoadGL error); "
        "install EGL or OSMesa and set MUJOCO_GL=egl or MUJOCO_GL=osmesa"
    )
    assert caught.value.__cause__ is None


def test_each_candidate_of_a_batch_may_start_from_its_own_configuration():
    # two cars 2 m apart across y, each driven 1 m straight ahead along +x (2 s at 0.5 m/s) from its own start
    scene = krex_scene(objects=())
    robot = make_robot(scene, 0.01)
    with World(scene, robot) as world:
        starts = np.array([[2.0, 5.0, 0.0], [2.0, 3.0, 0.0]])
        controls = [robot.controls(drive(0.5, 2.0), s) for s in starts]
        out = world.simulate(starts, controls)
        assert out.ok.all()
        np.testing.assert_allclose(out.end[:, :2], [[3.0, 5.0], [3.0, 3.0]], atol=0.01)
        assert out.qpos[1][0][1] == pytest.approx(3.0, abs=1e-3)  # from its own start at once


def test_the_model_holds_the_floor_the_regions_the_obstacles_and_the_objects_where_the_scene_says():
    from test_goals import scene_with

    scene = scene_with(obstacles=[{"name": "post", "shape": "box", "size": [0.4, 0.2], "pose": [3.0, 8.0, 0.5]}])
    with World(scene, make_robot(scene, 0.01), PhysicsOptions(clearance=0.02)) as world:
        m = world.model
        floor = m.geom("floor")
        # the 15 x 10 m bounds and 1.5 m around them, centred on them
        np.testing.assert_allclose(floor.size, [9.0, 6.5, 0.1])
        np.testing.assert_allclose(floor.pos, [7.5, 5.0, 0.0])
        # the box's goal disk, the crate's goal rectangle and the can's keep-clear disk, drawn 3 mm up
        for name, kind, size, pos, rgba in (
            ("goal_0", mujoco.mjtGeom.mjGEOM_CYLINDER, [0.5, 0.002], [12.0, 2.5], [0.1, 0.7, 0.2, 0.5]),
            ("goal_1", mujoco.mjtGeom.mjGEOM_BOX, [1.0, 0.5, 0.002], [12.0, 7.5], [0.1, 0.7, 0.2, 0.5]),
            ("keep_clear_0", mujoco.mjtGeom.mjGEOM_CYLINDER, [1.0, 0.002], [9.0, 5.0], [0.8, 0.2, 0.2, 0.35]),
        ):
            site = m.site(name)
            assert site.type[0] == kind, name
            np.testing.assert_allclose(site.size[: len(size)], size, err_msg=name)
            np.testing.assert_allclose(site.pos, [*pos, 0.003], err_msg=name)
            np.testing.assert_allclose(m.site_rgba[site.id], rgba, rtol=1e-6, err_msg=name)
        post = m.geom("obstacle_0")
        np.testing.assert_allclose(post.size, [0.2, 0.1, 0.25])  # half sizes: the car's bodies stand 0.5 m tall
        np.testing.assert_allclose(post.pos, [3.0, 8.0, 0.25])
        np.testing.assert_allclose(post.quat, [math.cos(0.25), 0.0, 0.0, math.sin(0.25)], atol=1e-12)
        assert post.gap[0] == pytest.approx(0.02)
        can = m.geom("object_2")
        assert can.type[0] == mujoco.mjtGeom.mjGEOM_CYLINDER and can.size[:2] == pytest.approx([0.2, 0.25])
        assert m.body("object_2").mass[0] == pytest.approx(10.0)
    with World(scene, make_robot(scene, 0.01)) as world:
        assert world.model.geom("obstacle_0").gap[0] == 0.0  # no clearance: no gap


def test_the_floor_is_centred_on_bounds_that_do_not_start_at_zero():
    # x in [1, 11] (10 m), y in [-2, 10] (12 m): half sizes 5 + 1.5 and 6 + 1.5, centred on (6, 4)
    scene = krex_scene(objects=BOX_AND_CAN, bounds=((1.0, 11.0), (-2.0, 10.0)), goal=("box", (8.0, 5.0), 0.5))
    with World(scene, make_robot(scene, 0.01)) as world:
        floor = world.model.geom("floor")
        np.testing.assert_allclose(floor.size, [6.5, 7.5, 0.1])
        np.testing.assert_allclose(floor.pos, [6.0, 4.0, 0.0])


def test_obstacles_are_drawn_near_black_and_objects_blue_as_in_the_top_down_drawing():
    scene = krex_scene(objects=BOX_AND_CAN, obstacles=(wall(3.0, 8.0),))
    with World(scene, make_robot(scene, 0.01)) as world:
        m = world.model
        obstacle, box, can = (m.geom_rgba[m.geom(name).id] for name in ("obstacle_0", "object_0", "object_1"))
    assert obstacle[3] == 1.0 and max(obstacle[:3]) <= 0.15
    for rgba in (box, can):
        assert rgba[3] == 1.0 and rgba[2] > max(rgba[0], rgba[1])


@pytest.mark.parametrize("sleep", [False, True])
def test_island_sleeping_is_on_in_the_model_exactly_when_asked(sleep):
    scene = krex_scene(objects=BOX_AND_CAN)
    with World(scene, make_robot(scene, 0.01), PhysicsOptions(sleep=sleep)) as world:
        on = bool(world.model.opt.enableflags & mujoco.mjtEnableBit.mjENBL_SLEEP)
    assert on == sleep


def test_a_surface_clearance_is_the_gap_of_the_arms_table_which_stays_in_the_model():
    from rearrange.loader import load_scene
    from rearrange.world import physics_for

    scene = load_scene("herb-easy-1")
    robot = make_robot(scene)
    for clearance in (0.0, 0.02):
        physics = replace(physics_for(scene), surface_clearance=clearance)
        with World(scene, robot, physics) as world:
            table = world.model.geom("table")
            assert table.gap[0] == pytest.approx(clearance)
            assert table.size[2] == pytest.approx(0.74 / 2)  # the table top at the scene's 0.74 m


def test_the_camera_stands_back_by_the_longer_side_of_the_bounds(monkeypatch):
    monkeypatch.setattr("mujoco.Renderer", FakeRenderer)
    FakeRenderer.made = []
    # x in [1, 11] (10 m), y in [-2, 10] (12 m): 1.1 * 12 + 0.5 from the middle, (6, 4)
    scene = krex_scene(objects=BOX_AND_CAN, bounds=((1.0, 11.0), (-2.0, 10.0)), goal=("box", (8.0, 5.0), 0.5))
    with World(scene, make_robot(scene, 0.01)) as world:
        world.render_frames(world.start_config(), width=8, height=6)
    ((_, _, lookat, distance, _, _),) = FakeRenderer.made[0].scenes
    assert lookat == (6.0, 4.0, 0.0) and distance == pytest.approx(13.7)


def test_a_one_step_candidate_is_rolled_out_and_integer_starts_end_as_floats():
    scene = krex_scene(objects=())
    robot = make_robot(scene, 0.01)
    with World(scene, robot) as world:
        starts = [[2, 5, 0], [2, 3, 0]]
        controls = [robot.controls(drive(0.5, 0.01), np.array(s, float)) for s in starts]
        assert [len(c) for c in controls] == [1, 1]
        out = world.simulate(starts, controls)
    assert out.ok.all() and out.valid_steps.tolist() == [1, 1]
    assert out.end.dtype == np.float64 and len(out.qpos[0]) == 1 + world.options.settle_steps
    np.testing.assert_allclose(out.end[:, :2], [[2.005, 5.0], [2.005, 3.0]], atol=2e-3)


def test_on_one_thread_the_physics_time_is_the_threads_time():
    # one roll-out thread: its spans inside MuJoCo never overlap, so their union is their sum
    scene = krex_scene()
    robot = make_robot(scene, 0.01)
    with World(scene, robot, PhysicsOptions(nthread=1)) as world:
        start = world.start_config()
        controls = [robot.controls(drive(0.5, 1.0, steer), start[:3]) for steer in (0.0, 0.3, -0.3)]
        out = world.simulate(start[None], controls)
    assert out.physics_seconds > 0.0 and out.thread_seconds == out.physics_seconds
    assert out.steps_simulated == 3 * (100 + world.options.settle_steps)


def test_a_candidate_of_no_steps_is_discarded_beside_others():
    scene = krex_scene()
    robot = make_robot(scene, 0.01)
    with World(scene, robot) as world:
        start = world.start_config()
        out = world.simulate(
            start[None],
            [
                np.empty((0, robot.controls(drive(0.5, 1.0), start[:3]).shape[1])),
                robot.controls(drive(0.5, 1.0), start[:3]),
            ],
        )
    assert out.valid_steps.tolist() == [0, 100] and out.reason.tolist() == [0, 0] and out.ok.tolist() == [False, True]
    assert out.qpos[0].shape == (0, world.nq) and out.qpos[1].shape == (100 + world.options.settle_steps, world.nq)
    np.testing.assert_array_equal(out.end[0], start)


def test_a_backoff_share_cuts_only_candidates_that_stop_early():
    # with a share of 0.2 given up before a stop, a candidate that runs to its end keeps all 100 steps
    scene = krex_scene(objects=())
    robot = make_robot(scene, 0.01)
    with World(scene, robot, PhysicsOptions(backoff_share=0.2)) as world:
        start = world.start_config()
        out = world.simulate(start[None], [robot.controls(drive(0.5, 1.0), start[:3])])
    assert out.ok[0] and out.valid_steps[0] == 100 and out.reason[0] == 0


def test_a_deadline_reached_exactly_abandons_the_batch():
    scene = krex_scene(objects=())
    robot = make_robot(scene, 0.01)
    with World(scene, robot) as world:
        start = world.start_config()
        out = world.simulate(start[None], [robot.controls(drive(0.5, 1.0), start[:3])], deadline=5.0, clock=lambda: 5.0)
    assert out.expired


class Short:
    """Lazy controls that promise `steps` rows but can make only the first `rows` of `full`, as an arm's plan
    that fails part-way does."""

    def __init__(self, full, rows):
        self.full, self.rows, self.steps = full, rows, len(full)

    def segment(self, begin, end):
        return self.full[begin : min(end, self.rows)]


@pytest.mark.parametrize(("rows", "share", "kept"), [(60, 0.0, 60), (60, 0.2, 48), (25, 0.0, 25), (25, 0.2, 20)])
def test_controls_that_end_early_end_the_candidate_there_less_the_backoff_share(rows, share, kept):
    # the first chunk is 25 steps, the second 50: 60 rows end inside the second, 25 rows exactly after the first
    scene = krex_scene(objects=())
    robot = make_robot(scene, 0.01)
    with World(scene, robot, PhysicsOptions(backoff_share=share)) as world:
        start = world.start_config()
        out = world.simulate(start[None], [Short(robot.controls(drive(0.5, 2.0), start[:3]), rows)])
    assert not out.expired and out.ok[0] and out.valid_steps[0] == kept and out.reason[0] == 0
    assert len(out.qpos[0]) == kept + world.options.settle_steps
    assert out.end[0][0] == pytest.approx(2.0 + 0.005 * kept, abs=0.01)  # 0.5 m/s for `kept` steps


def test_a_backoff_share_gives_up_that_share_of_the_steps_before_a_stop():
    # into a wall: without a share the candidate keeps its steps up to 5 (0.05 s) before the first invalid
    # one; with 0.2 it gives up a further fifth of the steps up to that invalid one
    scene = krex_scene(
        objects=(MovableObject("box", "box", (0.5, 0.5), (6.0, 1.0, 0.0), 10.0),),
        obstacles=(wall(5.0),),
        goal=("box", (12.0, 1.0), 0.5),
    )
    robot = make_robot(scene, 0.01)
    kept = {}
    for share in (0.0, 0.2):
        with World(scene, robot, PhysicsOptions(backoff_share=share)) as world:
            start = world.start_config()
            out = world.simulate(start[None], [robot.controls(drive(0.5, 5.0), start[:3])])
        assert World.reason_names[out.reason[0]] == "obstacle"
        kept[share] = int(out.valid_steps[0])
    invalid = kept[0.0] + 5
    assert kept[0.2] == invalid - 5 - round(0.2 * invalid)


def test_a_scene_built_from_numpy_numbers_builds_its_model_with_the_bodies_where_it_says():
    box = MovableObject(
        "box", "box", (np.float64(0.5), np.float32(0.5)), tuple(np.array([6.0, 5.0, 0.25])), np.int64(7)
    )
    scene = krex_scene(objects=(box,), obstacles=(wall(np.float64(9.0)),))
    robot = make_robot(scene, 0.01)
    with World(scene, robot) as world:
        assert world.object_poses(world.start_config()).tolist() == [[6.0, 5.0, 0.25]]
        assert float(world.model.body("object_0").mass[0]) == pytest.approx(7.0)
    assert scene.objects[0].mass == 7.0 and type(scene.objects[0].pose[0]) is float
