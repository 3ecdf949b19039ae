"""Tests for the viewer page's content (rearrange.view): what it embeds, and that it needs nothing from outside."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

from rearrange.loader import load_scene
from rearrange.view import page_data, page_html

HERB_START = [-0.6766, 1.5176, 0.3238, 2.0532, -2.1148, -1.068, -0.1719]  # herb-easy-1's start joints


def _embedded(page: str) -> dict:
    m = re.search(r'<script type="application/json" id="viewer-data">(.*?)</script>', page, re.S)
    assert m, "no data element"
    return json.loads(m.group(1))


def _car_doc(n: int, objects: dict[str, list[float]], actions=None) -> dict:
    """A KRex path of n samples at 20 Hz: the car drives along +x at 0.5 m/s from (2, 5)."""
    return {
        "solved": True,
        "scene": {"name": "x", "path": "x", "sha256": ""},
        "planner": {"name": "hybrid"},
        "stats": {"plan_time": 1.5},
        "actions": actions or [{"type": "transit", "params": {}, "start_time": 0.0, "duration": n / 20, "edge": 0}],
        "trajectory": [
            {"t": i / 20, "robot": [2.0 + 0.025 * i, 5.0, 0.0], "objects": objects, "action": 0} for i in range(n)
        ],
    }


def test_the_car_is_drawn_as_its_rectangle_and_the_box_at_its_pose():
    scene = load_scene("krex-easy-1")  # car 1.2 x 0.8 m (the defaults), box 0.5 x 0.5 m
    doc = _car_doc(3, {"box": [6.0, 5.0, math.pi / 2]})
    data = page_data(scene, doc)
    (traj,) = data["trajectories"]
    body = np.array(traj["robot"][0][2]).reshape(-1, 2)  # sample 2: the car at (2.05, 5), heading +x
    assert sorted(map(tuple, np.round(body, 4).tolist())) == sorted(
        [(2.65, 5.4), (1.45, 5.4), (1.45, 4.6), (2.65, 4.6)]
    )
    heading = np.array(traj["robot"][1][2]).reshape(-1, 2)
    np.testing.assert_allclose(heading, [[2.05, 5.0], [2.65, 5.0]], atol=1e-4)
    box = np.array(traj["objects"][0]["points"][0]).reshape(-1, 2)
    np.testing.assert_allclose(
        sorted(map(tuple, box)), sorted([(5.75, 4.75), (6.25, 4.75), (6.25, 5.25), (5.75, 5.25)]), atol=1e-4
    )
    assert data["robot"]["parts"][0]["closed"] and data["robot"]["parts"][0]["fill"]
    assert data["regions"] == [
        {"kind": "goal", "label": "goal: box in disk (12, 5) r 0.5", "shape": "circle", "c": [12.0, 5.0], "r": 0.5}
    ]


def test_herbs_arm_is_drawn_from_its_base_to_the_paddle():
    scene = load_scene("herb-easy-1")  # base at (-0.4, -0.14); the start joints put the EE at (0.25, -0.15), facing +y
    doc = {
        "solved": False,
        "scene": {"name": "herb-easy-1", "path": "herb-easy-1", "sha256": ""},
        "planner": {"name": "hybrid"},
        "stats": {},
        "actions": [],
        "trajectory": [{"t": 0.0, "robot": HERB_START, "objects": {"box": [0.3, 0.15, 0.0]}, "action": 0}],
    }
    data = page_data(scene, doc)
    arm, paddle = (np.array(part[0]).reshape(-1, 2) for part in data["trajectories"][0]["robot"])
    assert len(arm) == 6  # base, shoulder, elbow, two wrist joints, end-effector
    np.testing.assert_allclose(arm[0], [-0.4, -0.14], atol=1e-3)
    np.testing.assert_allclose(arm[-1], [0.25, -0.15], atol=2e-3)
    # the 10 cm paddle lies across the heading (+y): along x, centred on the end-effector
    np.testing.assert_allclose(sorted(paddle[:, 0]), [0.20, 0.30], atol=2e-3)
    np.testing.assert_allclose(paddle[:, 1], [-0.15, -0.15], atol=2e-3)
    # the view holds the arm's base, which stands off the table (x from 0)
    assert data["scene"]["extent"][0] <= -0.4


def test_the_page_loads_nothing_and_forbids_every_request():
    scene = load_scene("krex-easy-1")
    page = page_html(scene, _car_doc(5, {"box": [6.0, 5.0, 0.0]}))
    csp = re.search(r'http-equiv="Content-Security-Policy" content="([^"]+)"', page).group(1)
    assert "default-src &#x27;none&#x27;" in csp or "default-src 'none'" in csp
    assert "unsafe-inline" not in csp and "unsafe-eval" not in csp
    assert not re.search(r"""\b(src|href)\s*=""", page)  # no external script, style, image or link
    urls = set(re.findall(r"https?://[^\s\"'<>)]+", page))
    assert urls <= {"http://www.w3.org/2000/svg"}  # only the SVG namespace name, which is never fetched


def test_text_in_the_scene_cannot_end_the_data_script():
    scene = load_scene("krex-easy-1")
    doc = _car_doc(2, {"box": [6.0, 5.0, 0.0]})
    doc["actions"][0]["params"] = {"note": "</script><script>alert(1)</script> {{SCRIPT}}"}
    page = page_html(scene, doc)
    assert page.count("</script>") == 2  # the data element's and the viewer's own
    assert _embedded(page)["actions"][0]["params"]["note"].startswith("</script>")


def test_a_long_path_makes_a_page_of_a_few_megabytes():
    scene = load_scene("krex-difficult-3")  # five objects
    names = [o.name for o in scene.objects]
    n = 8000  # 400 s at 20 Hz, longer than any path the planner found on the bundled scenes
    doc = _car_doc(n, {name: [1.0, 1.0, 0.3] for name in names})
    size = len(page_html(scene, doc).encode())
    assert size < 3_000_000


@pytest.mark.parametrize("solved", [True, False])
def test_a_path_without_trajectory_still_shows_the_start(solved):
    scene = load_scene("krex-easy-1")
    doc = dict(_car_doc(1, {}), trajectory=[], actions=[], solved=solved)
    data = page_data(scene, doc)
    (traj,) = data["trajectories"]
    centre = np.array(traj["robot"][0][0]).reshape(-1, 2).mean(axis=0)
    np.testing.assert_allclose(centre, [2.0, 5.0], atol=1e-4)  # krex-easy-1's start pose
