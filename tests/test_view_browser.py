"""The viewer page in a real browser: headless Chromium opens it from a file URL, the test moves the slider
and reads the drawing back from the DOM and from screenshots. Skipped when Chromium is not installed."""

from __future__ import annotations

import io
import json
import math
import re
import time

import numpy as np
import pytest
from PIL import Image

from browser import Browser, PageEvents, chromium_path, file_url
from rearrange.cli import main

pytestmark = pytest.mark.skipif(
    chromium_path() is None,
    reason="chromium is not installed: the viewer's browser tests are skipped "
    "(`apt-get install chromium`; `make test` installs it when run as root)",
)

SCENE, SEED = "krex-difficult-1", "10"  # solved in well under a second; random actions, transits and a push
CAR_LENGTH, CAR_WIDTH = 1.2, 0.8  # the scene's car (the defaults)
BOX_HALF = 0.25  # its 0.5 x 0.5 m box
ROBOT_FILL = (0xF4, 0xA5, 0x82)


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    """(path document, tree arrays, page file) of one planning run with its tree."""
    folder = tmp_path_factory.mktemp("view")
    path, tree, page = folder / "p.json", folder / "t.npz", folder / "p.html"
    argv = ["plan", SCENE, "--seed", SEED, "--threads", "1", "--quiet", "--out", str(path), "--save-tree", str(tree)]
    assert main(argv) == 0
    assert main(["view", str(path), str(page), "--tree", str(tree)]) == 0
    with np.load(tree) as data:
        arrays = {k: data[k] for k in ("parents", "extension", "sample_times")}
    return json.loads(path.read_text()), arrays, page


@pytest.fixture(scope="module")
def browser():
    with Browser(width=1200, height=900, timeout=30) as b:
        yield b


def _open(browser: Browser, page) -> PageEvents:
    browser.events = PageEvents()
    browser.open(file_url(page))
    assert browser.evaluate("document.body.dataset.ready") == "1", browser.events
    browser.pump(0.3)  # late events (a failed load, a policy violation) arrive after the load event
    return browser.events


def _set_slider(browser: Browser, element_id: str, value: float) -> None:
    """Move a range input as a user does: set its value and fire `input`."""
    browser.evaluate(
        f"(() => {{ const s = document.getElementById({json.dumps(element_id)}); s.value = {json.dumps(str(value))};"
        " s.dispatchEvent(new Event('input', {bubbles: true})); return s.value; })()"
    )
    # the page may redraw on the next animation frame: wait for two
    browser.evaluate("new Promise((done) => requestAnimationFrame(() => requestAnimationFrame(done)))")


def _points(browser: Browser, element_id: str) -> np.ndarray:
    text = browser.evaluate(f"document.getElementById({json.dumps(element_id)}).getAttribute('points')")
    return np.array([[float(v) for v in p.split(",")] for p in text.split()])


def _box_corners(x: float, y: float, yaw: float, hl: float, hw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array(
        [[x + c * dx - s * dy, y + s * dx + c * dy] for dx, dy in ((hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw))]
    )


def _same_polygon(a: np.ndarray, b: np.ndarray, tol: float = 2e-3) -> bool:
    """The same corners, in any order."""
    return len(a) == len(b) and all(np.min(np.linalg.norm(b - p, axis=1)) <= tol for p in a)


def _screen(browser: Browser, xy) -> tuple[int, int]:
    """Screen pixel of the world point `xy`, through the transform the browser itself applies to the drawing."""
    a, b, c, d, e, f = browser.evaluate(
        "(() => { const m = document.getElementById('world').getScreenCTM(); return [m.a, m.b, m.c, m.d, m.e, m.f]; })()"
    )
    x, y = xy
    return round(a * x + c * y + e), round(b * x + d * y + f)


def test_the_page_opens_offline_without_errors_or_requests(browser, planned):
    _, _, page = planned
    events = _open(browser, page)
    assert events.exceptions == [] and events.console_errors == []
    assert events.requests == [file_url(page)] and events.blocked == []  # the page itself, nothing else
    assert browser.evaluate("document.getElementById('csp-violations').textContent") == "0"
    assert not [e for e in events.log_entries if "Content Security Policy" in e or e.startswith("error")]


def test_the_robot_and_the_box_are_drawn_at_their_planned_poses(browser, planned):
    doc, _, page = planned
    _open(browser, page)
    traj = doc["trajectory"]
    push = next(i for i, a in enumerate(doc["actions"]) if a["type"] == "push")
    during = [k for k, s in enumerate(traj) if s["action"] == push]
    picks = [during[len(during) // 2], len(traj) - 1]  # mid-push, and the end
    seen = []
    for k in picks:
        sample = traj[k]
        _set_slider(browser, "time", sample["t"])
        x, y, yaw = sample["robot"]
        body = _points(browser, "robot-0-0")
        assert _same_polygon(body, _box_corners(x, y, yaw, CAR_LENGTH / 2, CAR_WIDTH / 2)), (k, body)
        heading = _points(browser, "robot-0-1")
        np.testing.assert_allclose(heading, [[x, y], [x + 0.6 * math.cos(yaw), y + 0.6 * math.sin(yaw)]], atol=2e-3)
        bx, by, byaw = sample["objects"]["box"]
        assert _same_polygon(_points(browser, "object-0-0"), _box_corners(bx, by, byaw, BOX_HALF, BOX_HALF))
        label = browser.evaluate("document.getElementById('time-label').textContent")
        assert f"t = {sample['t']:.2f} s" in label
        # the screenshot shows the car's fill colour in the back half of the car's rectangle
        inside = (x - 0.3 * math.cos(yaw), y - 0.3 * math.sin(yaw))
        with Image.open(io.BytesIO(browser.screenshot())) as shot:
            rgb = shot.convert("RGB")
            px = rgb.getpixel(_screen(browser, inside))
            seen.append((inside, rgb))
        assert max(abs(p - q) for p, q in zip(px, ROBOT_FILL)) <= 6, px
    assert "push" in browser.evaluate(
        f"(() => {{ const s = document.getElementById('time'); s.value = '{traj[picks[0]]['t']}';"
        " s.dispatchEvent(new Event('input')); return document.getElementById('time-label').textContent; })()"
    )
    # where the car was at the first time, the last screenshot shows no car
    (first, _), (_, last) = seen
    assert math.dist(first, traj[picks[1]]["robot"][:2]) > CAR_LENGTH
    px = last.getpixel(_screen(browser, first))
    assert max(abs(p - q) for p, q in zip(px, ROBOT_FILL)) > 30


def _tree_state(browser: Browser) -> dict:
    return browser.evaluate("Object.assign({}, document.getElementById('tree').dataset)")


def _shot(browser: Browser) -> np.ndarray:
    with Image.open(io.BytesIO(browser.screenshot())) as shot:
        return np.asarray(shot.convert("RGB")).astype(int)


def test_the_tree_overlay_shows_every_node_and_grows_over_planning_time(browser, planned):
    _, tree, page = planned
    _open(browser, page)
    n = len(tree["parents"])
    state = _tree_state(browser)
    assert state["nodes"] == str(n) and sum(map(int, state["robotEdges"].split(","))) == n - 1 > 50
    # the screenshot shows it: switching the tree off changes many pixels
    with_tree = _shot(browser)
    browser.evaluate("document.getElementById('show-tree-robot').click()")
    browser.evaluate("document.getElementById('show-tree-object').click()")
    without = _shot(browser)
    assert (np.abs(with_tree - without).max(axis=-1) > 40).sum() > 2000
    browser.evaluate("document.getElementById('show-tree-robot').click()")
    assert _tree_state(browser)["robotEdges"] == state["robotEdges"]

    _set_slider(browser, "tree-time", 0)
    state = _tree_state(browser)
    assert state["nodes"] == "1" and state["robotEdges"] == "0,0,0,0"  # the root only
    times = tree["sample_times"]
    middle = float(times[len(times) // 2]) + 1e-3
    _set_slider(browser, "tree-time", middle)
    state = _tree_state(browser)
    # the nodes whose extension had ended by then (each extension's end time is in the file)
    assert int(state["nodes"]) == 1 + int((times[tree["extension"][1:]] <= middle).sum())
    assert 1 < int(state["nodes"]) < n
    assert int(state["latest"]) >= 1  # the latest extension is marked


def test_a_broken_page_is_caught(browser, planned, tmp_path):
    """The checks above can fail: a script error, and a request for a remote image, are both seen."""
    _, _, page = planned
    text = page.read_text()
    broken = tmp_path / "broken.html"
    broken.write_text(re.sub(r'(id="viewer-data">).*?(</script>)', r"\1{}\2", text, count=1, flags=re.S))
    browser.events = PageEvents()
    browser.open(file_url(broken))
    browser.pump(0.3)
    assert browser.events.exceptions  # the data is missing: the viewer's script throws

    leaky = tmp_path / "leaky.html"
    leaky.write_text(text.replace("<main>", '<main><img alt="" src="http://127.0.0.1:9/x.png">', 1))
    events = _open(browser, leaky)
    assert "http://127.0.0.1:9/x.png" in events.requests  # the attempt is seen...
    assert ("http://127.0.0.1:9/x.png", "csp") in events.blocked  # ...and the page's policy stopped it

    open_policy = tmp_path / "open.html"
    open_policy.write_text(re.sub(r'<meta http-equiv="Content-Security-Policy"[^>]*>', "", leaky.read_text()))
    events = _open(browser, open_policy)
    assert "http://127.0.0.1:9/x.png" in events.requests and events.blocked == []  # no policy, no block


def test_herbs_arm_is_drawn_in_the_browser(browser, tmp_path):
    herb_start = [-0.6766, 1.5176, 0.3238, 2.0532, -2.1148, -1.068, -0.1719]
    doc = {
        "format": "rearrange-path/1",
        "solved": False,
        "scene": {"name": "herb-easy-1", "path": "herb-easy-1", "sha256": ""},
        "planner": {"name": "hybrid"},
        "stats": {},
        "actions": [],
        "trajectory": [{"t": 0.0, "robot": herb_start, "objects": {"box": [0.3, 0.15, 0.0]}, "action": 0}],
    }
    from rearrange.loader import load_scene
    from rearrange.view import write_page

    page = tmp_path / "herb.html"
    write_page(load_scene("herb-easy-1"), doc, page)
    events = _open(browser, page)
    assert events.exceptions == [] and events.requests == [file_url(page)]
    arm = _points(browser, "robot-0-0")
    assert len(arm) == 6
    np.testing.assert_allclose(arm[0], [-0.4, -0.14], atol=1e-3)  # the scene's base
    np.testing.assert_allclose(arm[-1], [0.25, -0.15], atol=2e-3)  # the end-effector, as the scene file says
    assert browser.evaluate("document.getElementById('robot-0-0-joints').childElementCount") == 6


def test_hovering_an_action_shows_its_type_and_parameters(browser, planned):
    doc, _, page = planned
    _open(browser, page)
    push = next(i for i, a in enumerate(doc["actions"]) if a["type"] == "push")
    left, top, width, height = browser.evaluate(
        f"(() => {{ const r = document.querySelectorAll('#timeline .action')[{push}].getBoundingClientRect();"
        " return [r.left, r.top, r.width, r.height]; })()"
    )
    browser.call("Input.dispatchMouseEvent", {"type": "mouseMoved", "x": left + width / 2, "y": top + height / 2})
    assert browser.evaluate("document.getElementById('tooltip').hidden") is False
    tip = browser.evaluate("document.getElementById('tooltip').textContent")
    action = doc["actions"][push]
    assert tip.startswith(f"push {action['object']}")
    assert f"distance: {round(action['params']['distance'], 4)}" in tip
    # clicking it moves the timeline to the action's start
    browser.call(
        "Input.dispatchMouseEvent",
        {"type": "mousePressed", "x": left + 1, "y": top + height / 2, "button": "left", "clickCount": 1},
    )
    browser.call(
        "Input.dispatchMouseEvent",
        {"type": "mouseReleased", "x": left + 1, "y": top + height / 2, "button": "left", "clickCount": 1},
    )
    t = float(browser.evaluate("document.getElementById('scene').dataset.time"))
    assert abs(t - action["start_time"]) < 0.01 * doc["trajectory"][-1]["t"]


def test_play_advances_at_the_chosen_speed_and_pause_stops(browser, planned):
    _, _, page = planned
    _open(browser, page)
    now = "Number(document.getElementById('scene').dataset.time)"
    browser.evaluate(
        "(() => { const s = document.getElementById('speed'); s.value = '8'; s.dispatchEvent(new Event('change')); })()"
    )
    browser.evaluate("document.getElementById('play').click()")
    start = time.monotonic()
    browser.pump(0.6)
    t = browser.evaluate(now)
    elapsed = time.monotonic() - start
    assert 0 < t <= 8 * (elapsed + 0.1)  # never faster than 8x wall time
    assert t >= 8 * 0.2  # and moving at a useful pace (a busy machine may drop frames)
    browser.evaluate("document.getElementById('play').click()")  # pause
    paused = browser.evaluate(now)
    browser.pump(0.3)
    assert browser.evaluate(now) == paused
    assert browser.evaluate("document.getElementById('play').textContent") == "Play"


@pytest.fixture(scope="module")
def executed(tmp_path_factory):
    """(execution document, page file) of an execution that replans once (`conftest.replanned_execution`)."""
    from conftest import replanned_execution

    folder = tmp_path_factory.mktemp("execution")
    _, path = replanned_execution(folder)
    page = folder / "e.html"
    assert main(["view", path, str(page)]) == 0
    return json.loads(open(path).read()), page


def _display(browser: Browser, element_id: str) -> str:
    return browser.evaluate(f"document.getElementById({json.dumps(element_id)}).getAttribute('display')")


def test_an_execution_is_drawn_beside_its_plans_with_its_replan_marked(browser, executed):
    doc, page = executed
    events = _open(browser, page)
    assert events.exceptions == [] and events.console_errors == []
    assert events.requests == [file_url(page)] and events.blocked == []
    traj = doc["trajectory"]
    (replan,) = doc["execution"]["replans"]
    # the replan came when the first plan (edge 0) had run out: at the start of edge 1, where edge 0 ended
    t_replan = next(a for a in doc["actions"] if a["edge"] == 1)["start_time"]
    x_replan, y_replan, _ = [a for a in doc["actions"] if a["edge"] == 0][-1]["end_state"]["robot"]
    mark = browser.evaluate(
        "(() => { const c = document.querySelector('#replan-mark-1 circle');"
        " return [Number(c.getAttribute('cx')), Number(c.getAttribute('cy'))]; })()"
    )
    np.testing.assert_allclose(mark, [x_replan, y_replan], atol=1e-3)
    tip = browser.evaluate("document.getElementById('replan-mark-1').dataset.tip")
    assert f"t = {t_replan:.2f} s" in tip and "the plan ran out" in tip
    # on the timeline, at the replan's share of the whole
    left = browser.evaluate("document.getElementById('replan-tick-1').style.left")
    assert float(left.rstrip("%")) == pytest.approx(100 * t_replan / traj[-1]["t"], abs=0.5)
    verdict = browser.evaluate("document.getElementById('verdict').textContent")
    assert "every goal condition holds" in verdict and "1 replan" in verdict

    before = [s for s in traj if 0 < s["t"] < t_replan]
    after = [s for s in traj if s["t"] > t_replan]
    for sample in (before[len(before) // 2], after[len(after) // 2]):
        _set_slider(browser, "time", sample["t"])
        x, y, yaw = sample["robot"]
        body = _points(browser, "robot-0-0")
        assert _same_polygon(body, _box_corners(x, y, yaw, CAR_LENGTH / 2, CAR_WIDTH / 2)), (sample["t"], body)
        bx, by, byaw = sample["objects"]["box"]
        assert _same_polygon(_points(browser, "object-0-0"), _box_corners(bx, by, byaw, BOX_HALF, BOX_HALF))
        # the first plan's ghost until the replan, the replan's after it
        first_shown = sample["t"] < t_replan
        assert _display(browser, "traj-1-robot") == ("inline" if first_shown else "none")
        assert _display(browser, "traj-2-robot") == ("none" if first_shown else "inline")

    # the replan's ghost is drawn at the pose its plan predicts, on the executed time axis
    plan = replan["path"]["trajectory"]
    sample = plan[len(plan) // 2]
    _set_slider(browser, "time", t_replan + sample["t"])
    x, y, yaw = sample["robot"]
    ghost = _points(browser, "robot-2-0")
    assert _same_polygon(ghost, _box_corners(x, y, yaw, CAR_LENGTH / 2, CAR_WIDTH / 2), tol=3e-3), ghost
    # clicking the replan in the list goes to it
    browser.evaluate("document.querySelector('#replans li').click()")
    assert float(browser.evaluate("document.getElementById('scene').dataset.time")) == pytest.approx(t_replan, abs=1e-3)
    assert browser.events.exceptions == [] and browser.events.requests == [file_url(page)]
