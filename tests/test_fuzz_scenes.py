"""Scene fuzzing: any TOML a person could write is either accepted or rejected with one line and exit 2.

Documents are made by mutating a valid scene (replacing, deleting and adding keys with numbers including
NaN, inf, huge and negative values, strings with unicode, lists and deeply nested tables). Accepted scenes
must also build a MuJoCo model and survive a few random roll-outs.
"""

from __future__ import annotations

import copy
import math

import numpy as np
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from rearrange.cli import main
from rearrange.loader import parse_scene
from rearrange.robots import make_robot
from rearrange.scene import SceneError
from rearrange.world import World, physics_for

BASE = {
    "name": "fuzz",
    "description": "a scene to mutate",
    "world": {"bounds": {"x": [0.0, 15.0], "y": [0.0, 10.0]}},
    "robot": {"type": "krex", "pose": [2.0, 5.0, 0.0]},
    "objects": [
        {"name": "box", "shape": "box", "size": [0.5, 0.5], "pose": [6.0, 5.0, 0.0], "mass": 10.0},
        {"name": "drum", "shape": "cylinder", "size": [0.3], "pose": [9.0, 2.0, 0.0]},
    ],
    "obstacles": [{"name": "wall", "shape": "box", "size": [0.3, 3.0], "pose": [9.0, 7.5, 0.0]}],
    "goal": {"object": "box", "center": [12.0, 5.0], "radius": 0.5},
}

numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=64),
    st.floats(min_value=-20.0, max_value=20.0),
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.sampled_from([0, -1, 1e308, -1e308, 1e-320, 0.25, 1e4, 1e5]),
)
scalars = st.one_of(numbers, st.booleans(), st.text(max_size=12), st.sampled_from(["box", "cylinder", "krex", "☃", ""]))
values = st.recursive(
    scalars,
    lambda inner: st.one_of(st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=6), inner, max_size=3)),
    max_leaves=12,
)


def _paths(doc, prefix=()):
    """Every (container, key) place in the document."""
    items = doc.items() if isinstance(doc, dict) else enumerate(doc)
    for key, value in items:
        yield doc, key
        if isinstance(value, (dict, list)):
            yield from _paths(value, prefix + (key,))


@st.composite
def mutated_scenes(draw):
    doc = copy.deepcopy(BASE)
    for _ in range(draw(st.integers(min_value=1, max_value=4))):
        places = list(_paths(doc))
        container, key = places[draw(st.integers(min_value=0, max_value=len(places) - 1))]
        action = draw(st.sampled_from(["replace", "delete", "add", "nest", "perturb", "perturb", "perturb"]))
        if action == "perturb":  # a plausible number in a plausible place: many of these are accepted
            numeric = [(c, k) for c, k in places if isinstance(c[k], (int, float)) and not isinstance(c[k], bool)]
            if numeric:
                c, k = numeric[draw(st.integers(min_value=0, max_value=len(numeric) - 1))]
                c[k] = draw(st.floats(min_value=-1.0, max_value=16.0))
        elif action == "replace":
            container[key] = draw(values)
        elif action == "delete":
            del container[key]
        elif action == "add" and isinstance(container, dict):
            container[draw(st.text(min_size=1, max_size=8))] = draw(values)
        elif action == "nest":
            deep = draw(values)
            for _ in range(draw(st.integers(min_value=1, max_value=30))):
                deep = {"t": deep}
            container[key] = deep
    return doc


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, str):
        return '"' + "".join(c if c.isprintable() and c not in '"\\' else f"\\u{ord(c):04x}" for c in v) + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return "{" + ", ".join(f"{_toml_value(str(k))} = {_toml_value(x)}" for k, x in v.items()) + "}"


def to_toml(doc: dict) -> str:
    """Inline-table TOML for any JSON-like document (enough for the fuzzer)."""
    return "\n".join(f"{_toml_value(str(k))} = {_toml_value(v)}" for k, v in doc.items()) + "\n"


def _survives_roll_outs(scene) -> None:
    physics = physics_for(scene)
    robot = make_robot(scene, physics.timestep)
    rng = np.random.default_rng(0)
    with World(scene, robot, physics) as world:
        start = world.start_config()
        candidates = [[a] for a in robot.random_actions(rng, 3)]
        out = world.simulate(start[None], [robot.controls(c, start[: robot.dof]) for c in candidates])
    assert np.isfinite(out.end).all()


def test_tiny_masses_and_sizes_are_rejected_not_crashed():
    # found by this fuzzer: a mass of 1e-320 kg passed as "positive" and MuJoCo refused to build the model
    for path, value in (("mass", 1e-320), ("size", [1e-320, 0.5])):
        doc = copy.deepcopy(BASE)
        doc["objects"][0][path] = value
        try:
            parse_scene(doc, source="fuzz.toml")
        except SceneError as exc:
            assert f"objects[0].{path}" in str(exc) and "at least" in str(exc)
        else:
            raise AssertionError(f"{path} = {value} was accepted")


# derandomize: the same examples on every run, so CI is reproducible (bugs found so far have regression tests)
@settings(max_examples=300, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(mutated_scenes())
def test_loader_accepts_or_rejects_with_one_line(doc):
    try:
        scene = parse_scene(doc, source="fuzz.toml")
    except SceneError as exc:
        message = str(exc)
        assert message.startswith("fuzz.toml") and "\n" not in message
        event("rejected")
        return
    event("accepted")
    _survives_roll_outs(scene)


@settings(
    max_examples=40,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
@given(doc=mutated_scenes())
def test_check_command_exits_0_or_2_with_one_line(doc, tmp_path_factory, capsys):
    path = tmp_path_factory.mktemp("fuzz") / "scene.toml"
    path.write_text(to_toml(doc), encoding="utf-8")
    code = main(["check", str(path)])
    err = capsys.readouterr().err
    assert code in (0, 2)
    if code == 2:
        assert len(err.strip().splitlines()) == 1 and "scene.toml" in err
