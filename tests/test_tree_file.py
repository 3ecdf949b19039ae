"""Tests for the search-tree file (`plan --save-tree`, rearrange.tree_file) and its drawing (`render --tree`)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from PIL import Image

from conftest import run_cli
from rearrange.tree_file import TreeFileError, load_tree

# krex-difficult-1 (the car nosed into a walled pocket) with this seed is solved in well under a second, by a
# tree of a few hundred nodes whose path holds random actions, transits and pushes.
SCENE, SEED = "krex-difficult-1", "10"
START = [5.0, 5.0, 0.0, 9.0, 6.5, 0.0]  # the scene file's robot pose, then the box's
GOAL, GOAL_RADIUS = (12.5, 3.0), 0.5


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    """(path document, tree file, folder) of one planning run."""
    folder = tmp_path_factory.mktemp("tree")
    path, tree = folder / "p.json", folder / "t.npz"
    from rearrange.cli import main

    code = main(
        [
            "plan",
            SCENE,
            "--seed",
            SEED,
            "--threads",
            "1",
            "--quiet",
            "--shortcut",
            "0",
            "--out",
            str(path),
            "--save-tree",
            str(tree),
        ]
    )
    assert code == 0
    return json.loads(path.read_text()), tree, folder


def test_the_tree_file_holds_every_node_and_extension_of_the_run(planned):
    doc, tree_path, _ = planned
    tree = load_tree(tree_path)
    stats = doc["stats"]
    assert tree.size == stats["nodes"] and len(tree.samples) == stats["iterations"]
    assert tree.configs.shape == (stats["nodes"], 6)
    np.testing.assert_allclose(tree.configs[0], START, atol=1e-3)  # the root is the start, settled
    assert tree.parents[0] == -1 and tree.extension[0] == -1
    # every other node grew in some extension from a node that was already there
    assert (tree.extension[1:] >= 0).all()
    assert (tree.extension[tree.parents[1:]] < tree.extension[1:]).all()
    # all nodes of one extension are children of its one x_near
    for e in np.unique(tree.extension[1:]):
        assert len(set(tree.parents[tree.extension == e].tolist())) == 1
    # extensions begin in order, within the planning time
    times = tree.sample_times
    assert (np.diff(times) >= 0).all() and times[0] >= 0 and times[-1] <= stats["plan_time"]
    # x_rand: the box sampled inside the 15 x 10 m floor
    assert (tree.samples[:, 3] >= 0).all() and (tree.samples[:, 3] <= 15).all()
    assert (tree.samples[:, 4] >= 0).all() and (tree.samples[:, 4] <= 10).all()


def test_the_tree_file_holds_the_solution_branch_with_its_action_types(planned):
    doc, tree_path, _ = planned
    tree = load_tree(tree_path)
    branch = tree.path_to(tree.goal_node)
    end = tree.configs[branch[-1]]
    assert math.dist(end[3:5], GOAL) <= GOAL_RADIUS
    final = doc["actions"][-1]["end_state"]
    np.testing.assert_allclose(end[:2], final["robot"][:2], atol=1e-6)
    np.testing.assert_allclose(end[3:5], final["objects"]["box"][:2], atol=1e-6)
    # the branch's edges are the path's edges, in order: same action types and steps
    by_edge: dict[int, list[dict]] = {}
    for a in doc["actions"]:
        by_edge.setdefault(a["edge"], []).append(a)
    names = {1: "random", 2: "transit", 3: "push"}
    assert len(branch) - 1 == len(by_edge)
    for node, e in zip(branch[1:], sorted(by_edge)):
        lo, hi = tree.action_offsets[node], tree.action_offsets[node + 1]
        assert [names[int(c)] for c in tree.action_types[lo:hi]] == [a["type"] for a in by_edge[e]]
        assert tree.action_steps[lo:hi].tolist() == [a["steps"] for a in by_edge[e]]
        kinds = {a["type"] for a in by_edge[e]}
        expected = "push" if "push" in kinds else "transit" if "transit" in kinds else "random"
        assert tree.edge_type_names()[node] == expected
    assert {a["type"] for a in doc["actions"]} == {"random", "transit", "push"}


def test_render_draws_the_tree_beneath_the_path(planned, tmp_path, capsys):
    doc, tree_path, folder = planned
    plain, with_tree = tmp_path / "plain.png", tmp_path / "tree.png"
    assert run_cli(capsys, "render", str(folder / "p.json"), str(plain))[0] == 0
    code, out, _ = run_cli(capsys, "render", str(folder / "p.json"), str(with_tree), "--tree", str(tree_path))
    assert code == 0, out
    with Image.open(plain) as a, Image.open(with_tree) as b:
        pa, pb = np.asarray(a.convert("RGB")).astype(int), np.asarray(b.convert("RGB")).astype(int)
    assert pa.shape == pb.shape
    # the tree's random edges are purple (#7b3294) at reduced opacity over white: purple-ish pixels where the
    # plain picture is white
    r, g, bl = pb[..., 0], pb[..., 1], pb[..., 2]
    purple = (bl - g > 40) & (r - g > 20)
    white_before = (pa > 245).all(axis=-1)
    assert (purple & white_before).sum() > 200


def test_bad_tree_options_and_files_exit_2_and_write_nothing(planned, tmp_path, capsys):
    _, tree_path, folder = planned
    out = tmp_path / "x.json"
    code, _, err = run_cli(capsys, "plan", SCENE, "--planner", "ompl-rrt", "--out", str(out), "--save-tree", "t.npz")
    assert code == 2 and "--save-tree" in err and not out.exists()
    code, _, err = run_cli(capsys, "plan", SCENE, "--save-tree", str(tmp_path / "t.txt"))
    assert code == 2 and "--save-tree" in err
    code, _, err = run_cli(capsys, "render", str(folder / "p.json"), str(tmp_path / "a.gif"), "--tree", str(tree_path))
    assert code == 2 and "--tree" in err and not (tmp_path / "a.gif").exists()

    junk = tmp_path / "junk.npz"
    junk.write_text("not a zip")
    code, _, err = run_cli(capsys, "view", str(folder / "p.json"), str(tmp_path / "v.html"), "--tree", str(junk))
    assert code == 2 and "junk.npz" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "v.html").exists()

    # a tree grown on another scene
    other = tmp_path / "other.npz"
    assert run_cli(capsys, "plan", "krex-easy-1", "--quiet", "--save-tree", str(other))[0] == 0
    code, _, err = run_cli(capsys, "view", str(folder / "p.json"), str(tmp_path / "v.html"), "--tree", str(other))
    assert code == 2 and "sha256" in err and not (tmp_path / "v.html").exists()


def _rewrite(src, dst, **changes) -> None:
    with np.load(src) as data:
        arrays = {k: data[k] for k in data.files}
    arrays.update(changes)
    for k in [k for k, v in changes.items() if v is None]:
        del arrays[k]
    np.savez(dst, **arrays)


@pytest.mark.parametrize(
    "change, field",
    [
        ({"parents": None}, "parents"),
        ({"configs": np.zeros((3, 5))}, "configs"),
        ({"meta": np.array("{")}, "meta"),
        ({"meta": np.array(json.dumps({"format": "other"}))}, "meta.format"),
    ],
)
def test_load_tree_names_the_broken_field(planned, tmp_path, change, field):
    _, tree_path, _ = planned
    bad = tmp_path / "bad.npz"
    _rewrite(tree_path, bad, **change)
    with pytest.raises(TreeFileError, match=rf"bad\.npz: {field}:"):
        load_tree(bad)


def test_load_tree_rejects_a_parent_that_comes_later(planned, tmp_path):
    _, tree_path, _ = planned
    with np.load(tree_path) as data:
        parents = data["parents"].copy()
    parents[1] = len(parents) - 1  # node 1 hanging from the last node
    bad = tmp_path / "bad.npz"
    _rewrite(tree_path, bad, parents=parents)
    with pytest.raises(TreeFileError, match=r"bad\.npz: parents:"):
        load_tree(bad)
