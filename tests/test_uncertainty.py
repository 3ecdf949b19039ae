"""The scene's `[uncertainty]` table: defaults, values and one-line errors naming the field."""

from __future__ import annotations

import pytest

from conftest import krex_scene, scene_toml
from rearrange.loader import load_scene
from rearrange.scene import SceneError, Uncertainty, bundled_scene_names

BASE = scene_toml(krex_scene(name="u"))


def _load(tmp_path, table: str):
    path = tmp_path / "scene.toml"
    path.write_text(BASE + table)
    return path, load_scene(str(path))


def test_defaults_without_the_table(tmp_path):
    _, scene = _load(tmp_path, "")
    u = scene.uncertainty
    assert (u.object_position, u.object_yaw, u.mass, u.friction, u.actuation) == (0.01, 0.035, 0.2, 0.2, 0.05)


def test_given_keys_replace_their_defaults_only(tmp_path):
    _, scene = _load(tmp_path, "[uncertainty]\nobject_position = 0.02\nactuation = 0\n")
    assert scene.uncertainty == Uncertainty(
        object_position=0.02, object_yaw=0.035, mass=0.2, friction=0.2, actuation=0.0
    )


def test_none_is_all_zero():
    u = Uncertainty.none()
    assert (u.object_position, u.object_yaw, u.mass, u.friction, u.actuation) == (0, 0, 0, 0, 0)


def test_bundled_scenes_have_a_valid_distribution():
    for name in bundled_scene_names():
        u = load_scene(name).uncertainty
        assert 0 <= u.mass < 1 and 0 <= u.actuation < 1, name


@pytest.mark.parametrize(
    ("table", "field", "words"),
    [
        ("[uncertainty]\nmass = -0.1\n", "uncertainty.mass", "must be in [0, 1)"),
        ("[uncertainty]\nmass = 1.0\n", "uncertainty.mass", "must be in [0, 1)"),
        ("[uncertainty]\nfriction = 1.5\n", "uncertainty.friction", "must be in [0, 1)"),
        ("[uncertainty]\nactuation = true\n", "uncertainty.actuation", "must be a number"),
        ("[uncertainty]\nobject_position = 2.0\n", "uncertainty.object_position", "must be in [0, 1 m]"),
        ("[uncertainty]\nobject_yaw = 4.0\n", "uncertainty.object_yaw", "must be in [0, 3.14159 rad]"),
        ("[uncertainty]\nobject_yaw = nan\n", "uncertainty.object_yaw", "finite"),
        ('[uncertainty]\nobject_position = "1cm"\n', "uncertainty.object_position", "must be a number"),
        ("[uncertainty]\nmas = 0.1\n", "uncertainty.mas", "unknown key"),
        ("uncertainty = 3\n", "uncertainty", "must be a table"),
    ],
)
def test_bad_values_are_one_line_errors_naming_the_field(tmp_path, table, field, words):
    path = tmp_path / "scene.toml"
    path.write_text(
        BASE.replace("[world]", table + "[world]", 1) if table.startswith("uncertainty =") else BASE + table
    )
    with pytest.raises(SceneError) as info:
        load_scene(str(path))
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"{path}: {field}: "), message
    assert words in message, message
