"""What a benchmark runs (`rearrange.bench.spec`): planner specs and their canonical names, every spec mistake
as its whole one-line error, run seeds against SHA-256 of the documented key, scene selection and groups,
and the `rearrange plan` command that repeats a run."""

from __future__ import annotations

import hashlib

import pytest

from conftest import krex_scene, scene_toml
from rearrange.bench.spec import (
    BenchError,
    PlannerSpec,
    RunSpec,
    parse_planner_spec,
    parse_planner_specs,
    reproduce_command,
    resolve_scenes,
    run_seed,
    scene_group,
)
from rearrange.scene import SceneError

KNOWN_PLANNERS = "hybrid, object-centric, robot-centric, sequential, adaptive, ompl-rrt, ompl-kpiece, ompl-est"
KNOWN_KEYS = (
    "p_rand, k, goal_bias, goal_route, route_detour, transit_probability, target_probability, goal_push, turn_push, clear_goal, max_iterations, goal_test, keep, "
    "preset, shortcut, shortcut_cost, sleep, stop_time"
)


@pytest.mark.parametrize(
    ("text", "name"),
    [
        ("hybrid", "hybrid"),
        (" object-centric ", "object-centric"),
        ("hybrid:p_rand=0.30, k=5", "hybrid:k=5,p_rand=0.3"),
        ("hybrid:k=5,p_rand=.3", "hybrid:k=5,p_rand=0.3"),
        ("hybrid:p_rand=1", "hybrid:p_rand=1"),
        ("hybrid:p_rand=1e-1", "hybrid:p_rand=0.1"),
        ("hybrid:shortcut=0,shortcut_cost=length", "hybrid:shortcut=0,shortcut_cost=length"),
        ("hybrid:shortcut=2.50", "hybrid:shortcut=2.5"),
        ("robot-centric:goal_test=end,keep=nearest,max_iterations=40", "robot-centric:goal_test=end,keep=nearest,max_iterations=40"),
        ("hybrid:preset=paper", "hybrid:preset=paper"),
        ("hybrid:sleep=0", "hybrid:sleep=0"),
        ("hybrid:sleep=1,k=2", "hybrid:k=2,sleep=1"),
        ("hybrid:transit_probability=0.25,target_probability=0.5,goal_push=0.1,goal_bias=0",
         "hybrid:goal_bias=0,goal_push=0.1,target_probability=0.5,transit_probability=0.25"),
    ],
)  # fmt: skip
def test_a_spec_has_one_canonical_name(text, name):
    assert parse_planner_spec(text).name == name


@pytest.mark.parametrize(
    ("text", "error"),
    [
        ("astar", f"planner spec 'astar': unknown planner 'astar' (known: {KNOWN_PLANNERS})"),
        ("hybrid:", "planner spec 'hybrid:': nothing after ':'"),
        ("hybrid: ", "planner spec 'hybrid: ': nothing after ':'"),
        ("hybrid:p_rand", "planner spec 'hybrid:p_rand': 'p_rand' is not key=value"),
        ("hybrid:=1", "planner spec 'hybrid:=1': '=1' is not key=value"),
        ("hybrid:k=", "planner spec 'hybrid:k=': 'k=' is not key=value"),
        ("hybrid:zz=1", f"planner spec 'hybrid:zz=1': unknown key 'zz' (known: {KNOWN_KEYS})"),
        ("hybrid:k=1,k=2", "planner spec 'hybrid:k=1,k=2': k given twice"),
        ("hybrid:keep=a=b", "planner spec 'hybrid:keep=a=b': keep must be one of valid, nearest, got 'a=b'"),
        ("hybrid:p_rand=x", "planner spec 'hybrid:p_rand=x': p_rand must be a number, got 'x'"),
        ("hybrid:k=2.5", "planner spec 'hybrid:k=2.5': k must be a whole number, got '2.5'"),
        ("hybrid:shortcut=soon", "planner spec 'hybrid:shortcut=soon': shortcut must be a number, got 'soon'"),
        ("hybrid:p_rand=2", "planner spec 'hybrid:p_rand=2': p_rand must be a number in [0, 1], got 2.0"),
        ("hybrid:k=0", "planner spec 'hybrid:k=0': k must be a whole number >= 1, got 0"),
        ("hybrid:keep=all", "planner spec 'hybrid:keep=all': keep must be one of valid, nearest, got 'all'"),
        ("hybrid:preset=quick", "planner spec 'hybrid:preset=quick': unknown preset 'quick' (known: default, paper)"),
        ("hybrid:shortcut=-1", "planner spec 'hybrid:shortcut=-1': shortcut must be a number of seconds >= 0, got -1.0"),
        ("hybrid:shortcut_cost=time", "planner spec 'hybrid:shortcut_cost=time': cost must be one of duration, length, got 'time'"),
        ("hybrid:sleep=2", "planner spec 'hybrid:sleep=2': sleep must be 0 or 1, got '2'"),
        ("hybrid:sleep=yes", "planner spec 'hybrid:sleep=yes': sleep must be 0 or 1, got 'yes'"),
    ],
)  # fmt: skip
def test_every_spec_mistake_is_its_own_one_line_error(text, error):
    with pytest.raises(BenchError) as caught:
        parse_planner_spec(text)
    assert str(caught.value) == error


def test_a_spec_gives_each_run_its_options_and_its_shortcutter():
    spec = parse_planner_spec("object-centric:k=4,shortcut=2,shortcut_cost=length")
    options = spec.options(seed=7, time_limit=3.0)
    assert (options.name, options.p_rand, options.k, options.seed, options.time_limit) == (
        "object-centric", 0.0, 4, 7, 3.0
    )  # fmt: skip
    shortcut = spec.shortcut(seed=7)
    assert shortcut is not None
    assert (shortcut.time_budget, shortcut.cost, shortcut.seed) == (2.0, "length", 7)
    assert parse_planner_spec("hybrid:shortcut=0").shortcut(7) is None  # 0 s turns it off
    half = parse_planner_spec("hybrid:shortcut=0.5").shortcut(7)
    assert half is not None and half.time_budget == 0.5
    default = parse_planner_spec("hybrid").shortcut(3)
    assert default is not None and (default.time_budget, default.cost, default.seed) == (5.0, "duration", 3)


def test_settings_are_the_options_without_the_per_run_seed_and_limit():
    settings = parse_planner_spec("hybrid:k=3,shortcut=1.5").settings()
    assert "seed" not in settings and "time_limit" not in settings
    assert (settings["name"], settings["k"], settings["p_rand"]) == ("hybrid", 3, 0.5)
    assert settings["shortcut"] == {"time_budget": 1.5, "cost": "duration", "schedule": "local", "max_tries": None}
    assert parse_planner_spec("hybrid:shortcut=0").settings()["shortcut"] is None


def test_sleep_is_a_physics_option_of_the_spec_and_of_its_settings():
    assert parse_planner_spec("hybrid:k=3,sleep=1").physics() == {"sleep": True}
    assert parse_planner_spec("hybrid:sleep=0").physics() == {"sleep": False}
    assert parse_planner_spec("hybrid:k=3,shortcut=1").physics() == {}
    settings = parse_planner_spec("hybrid:k=3,sleep=1").settings()
    assert settings["physics"] == {"sleep": True} and settings["k"] == 3
    assert parse_planner_spec("hybrid:sleep=0").settings()["physics"] == {"sleep": False}
    assert "physics" not in parse_planner_spec("hybrid:k=3").settings()


def test_the_stop_time_is_a_physics_option_of_the_spec():
    spec = parse_planner_spec("hybrid:stop_time=0.05,sleep=0")
    assert spec.physics() == {"stop_time": 0.05, "sleep": False}
    assert spec.settings()["physics"] == {"stop_time": 0.05, "sleep": False}
    assert parse_planner_spec("hybrid:stop_time=0").physics() == {"stop_time": 0.0}
    with pytest.raises(BenchError) as caught:
        parse_planner_spec("hybrid:stop_time=-0.1")
    assert (
        str(caught.value)
        == "planner spec 'hybrid:stop_time=-0.1': stop_time must be a number of seconds >= 0, got '-0.1'"
    )


def test_a_list_of_specs_splits_on_commas_and_drops_repeats():
    names = [s.name for s in parse_planner_specs("hybrid:p_rand=0.3,k=5,robot-centric,hybrid,hybrid:k=5,p_rand=0.30")]
    assert names == ["hybrid:k=5,p_rand=0.3", "robot-centric", "hybrid"]
    with pytest.raises(BenchError) as caught:
        parse_planner_specs("hybrid,,robot-centric")
    assert str(caught.value) == "--planners 'hybrid,,robot-centric': empty planner spec"
    with pytest.raises(BenchError) as caught:
        parse_planner_specs("")
    assert str(caught.value) == "--planners '': empty planner spec"


def test_a_leading_key_is_not_glued_to_nothing():
    with pytest.raises(BenchError) as caught:
        parse_planner_specs("k=5,hybrid")
    assert str(caught.value) == f"planner spec 'k=5': unknown planner 'k=5' (known: {KNOWN_PLANNERS})"


def test_run_seed_is_the_first_31_bits_of_sha256_of_the_run_key():
    for base, scene, planner, trial in [(0, "krex-easy-1", "hybrid", 0), (3, "a b", "hybrid:k=5", 12)]:
        key = f'[{base},"{scene}","{planner}",{trial}]'.encode()
        expected = int(hashlib.sha256(key).hexdigest()[:8], 16) // 2
        assert run_seed(base, scene, planner, trial) == expected
    assert run_seed(0, "krex-easy-1", "hybrid", 0) == 1398388641
    assert run_seed(1, "s", "p", 0) != run_seed(0, "s", "p", 1)


@pytest.mark.parametrize(
    ("name", "tags", "group"),
    [
        ("x", ["difficult", "wall"], "difficult"),
        ("x", ["Hard"], "difficult"),
        ("x", ["very-difficult"], "difficult"),
        ("x", ["easy"], "easy"),
        ("x", ["EASY-ish"], "easy"),
        ("krex-easy-9", [], "easy"),
        ("krex-difficult-2", ["wall"], "difficult"),
        ("Krex-Hard-3", [], "all"),  # "hard" counts only as a whole tag
        ("easy-or-difficult", [], "difficult"),
        ("difficult-name", ["easy"], "easy"),  # tags win over the name
        ("plain", ["wall"], "all"),
        ("plain", [], "all"),
    ],
)
def test_scene_group_from_tags_then_name(name, tags, group):
    assert scene_group(name, tags) == group


def test_scenes_resolve_from_names_paths_and_globs(tmp_path):
    (tmp_path / "one.toml").write_text(scene_toml(krex_scene(name="one")))
    (tmp_path / "two.toml").write_text(scene_toml(krex_scene(name="two")))
    scenes = resolve_scenes([str(tmp_path / "t*.toml"), f" {tmp_path / 'one.toml'} ", str(tmp_path / "*.toml")])
    assert [s.name for s in scenes] == ["two", "one"]
    assert [s.name for s in resolve_scenes(["krex-easy-1", "krex-easy-1"])] == ["krex-easy-1"]
    bundled = [s.name for s in resolve_scenes(["krex-easy-[12]"])]
    assert bundled == ["krex-easy-1", "krex-easy-2"]


def test_a_glob_of_paths_takes_only_scene_files(tmp_path, monkeypatch):
    # a benchmark's log beside its database, named like the scenes, is not a scene
    (tmp_path / "one.toml").write_text(scene_toml(krex_scene(name="one")))
    (tmp_path / "notes.txt").write_text("not a scene")
    assert [s.name for s in resolve_scenes([str(tmp_path / "*")])] == ["one"]
    monkeypatch.chdir(tmp_path)
    (tmp_path / "herb-easy-2.log").write_text("bench: 3 runs")
    assert [s.name for s in resolve_scenes(["herb-easy-*"])] == ["herb-easy-1", "herb-easy-2", "herb-easy-3"]


def test_a_missing_scene_file_is_a_scene_error_not_a_glob_that_matched_nothing():
    with pytest.raises(SceneError) as caught:
        resolve_scenes(["missing-X.toml"])
    assert str(caught.value).startswith("missing-X.toml: no such file and no bundled scene of that name (bundled: ")


def test_a_run_spec_carries_its_seed_into_the_planner_and_the_shortcutter():
    run = RunSpec(krex_scene(name="toy"), "toy", parse_planner_spec("hybrid:k=4"), 3, 42, 2.5)
    options, shortcut = run.options(), run.shortcut()
    assert (options.seed, options.time_limit, options.k) == (42, 2.5, 4)
    assert shortcut is not None and shortcut.seed == 42
    assert run.describe() == "toy / hybrid:k=4 / trial 3 (seed 42)"
    assert options.clock == "wall"
    on_cpu = RunSpec(krex_scene(name="toy"), "toy", parse_planner_spec("hybrid:k=4"), 3, 42, 2.5, clock="cpu")
    assert on_cpu.options().clock == "cpu"


def test_scene_selection_mistakes_are_one_line_errors(tmp_path):
    (tmp_path / "a.toml").write_text(scene_toml(krex_scene(name="same")))
    (tmp_path / "b.toml").write_text(scene_toml(krex_scene(name="same", robot=(2.0, 4.0, 0.0))))
    cases = [
        (["krex-easy-1", " "], "--scenes: empty scene name"),
        (["no-such-*"], "--scenes: 'no-such-*' matches no scene file and no bundled scene"),
        ([], "--scenes: no scenes given"),
        (
            [str(tmp_path / "a.toml"), str(tmp_path / "b.toml")],
            f"--scenes: two different scenes are named 'same' ({tmp_path / 'a.toml'} and {tmp_path / 'b.toml'})",
        ),
    ]
    for items, error in cases:
        with pytest.raises(BenchError) as caught:
            resolve_scenes(items)
        assert str(caught.value) == error


def test_the_command_that_repeats_a_run():
    assert reproduce_command("krex-easy-1", "hybrid", 12, 20.0) == (
        "rearrange plan krex-easy-1 --planner hybrid --seed 12 --time-limit 20"
    )
    spec = "robot-centric:goal_bias=0.2,goal_push=0.1,goal_test=end,k=3,keep=nearest,max_iterations=9,p_rand=0.9"
    assert reproduce_command("my scene.toml", spec, 5, 2.5) == (
        "rearrange plan 'my scene.toml' --planner robot-centric --seed 5 --time-limit 2.5 --goal-bias 0.2"
        " --goal-push 0.1 --goal-test end --k 3 --keep nearest --max-iterations 9 --p-rand 0.9"
    )
    assert reproduce_command(
        "s", "hybrid:preset=paper,shortcut=0,shortcut_cost=length,transit_probability=0.3", 1, 1
    ) == (
        "rearrange plan s --planner hybrid --seed 1 --time-limit 1 --preset paper --shortcut 0 --cost length"
        " # transit_probability=0.3 has no `plan` flag"
    )
    assert reproduce_command("s", "hybrid:turn_push=0.25", 1, 1, clock="cpu") == (
        "rearrange plan s --planner hybrid --seed 1 --time-limit 1 --clock cpu --turn-push 0.25"
    )
    assert reproduce_command("s", "hybrid:clear_goal=0.5,sleep=1", 1, 1) == (
        "rearrange plan s --planner hybrid --seed 1 --time-limit 1 --clear-goal 0.5 --sleep"
    )
    assert reproduce_command("s", "hybrid:sleep=0", 1, 1) == (
        "rearrange plan s --planner hybrid --seed 1 --time-limit 1 --no-sleep"
    )
    assert reproduce_command("s", "hybrid:stop_time=0.1", 1, 1) == (
        "rearrange plan s --planner hybrid --seed 1 --time-limit 1 --stop-time 0.1"
    )
    assert PlannerSpec("hybrid").name == "hybrid"
