"""The `rearrange` command line: each command from its parsed arguments (`rearrange.cli_parser`) to the
library, which does the work, and the exit codes.

Exit codes: 0 solved (and verified) or success, 1 not solved within the limit (the JSON is still written),
2 bad input (one line on stderr naming the file and the field), 130 interrupted.
"""

from __future__ import annotations

import contextlib
import signal
import sys
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

from rearrange.cli_parser import EXIT_BAD_INPUT, EXIT_INTERRUPTED, EXIT_SOLVED, EXIT_UNSOLVED, build_parser


class BadInput(Exception):
    """A user error; its message is printed as one line and the exit code is 2."""


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if getattr(args, "three_d", False):
        import os

        os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering; must be set before mujoco loads
    from rearrange.bench import commands
    from rearrange.bench.spec import BenchError
    from rearrange.options import OptionsError
    from rearrange.path import PathFormatError
    from rearrange.scene import SceneError
    from rearrange.tree_file import TreeFileError

    try:
        return {
            "plan": cmd_plan,
            "shortcut": cmd_shortcut,
            "replay": cmd_replay,
            "robustness": cmd_robustness,
            "execute": cmd_execute,
            "render": cmd_render,
            "view": cmd_view,
            "scenes": cmd_scenes,
            "check": cmd_check,
            "export-mjcf": cmd_export_mjcf,
            "bench": commands.cmd_bench,
            "report": commands.cmd_report,
            "experiment": commands.cmd_experiment,
        }[args.command](args)
    except (SceneError, PathFormatError, BadInput, BenchError, TreeFileError) as exc:
        print(f"rearrange {args.command}: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OptionsError as exc:  # a planner option out of range: name the flag that set it
        print(f"rearrange {args.command}: --{exc.field.replace('_', '-')}: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"rearrange {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # the reader went away (`rearrange scenes | head -1`): stop quietly
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_SOLVED


def _check_output(path: str | None, flag: str, suffixes: tuple[str, ...]) -> None:
    if path is None:
        return
    if Path(path).suffix.lower() not in suffixes:
        raise BadInput(f"{flag} {path}: must end in {' or '.join(suffixes)}")
    if Path(path).is_dir():
        raise BadInput(f"{flag} {path}: is a directory")


def cmd_plan(args) -> int:
    from rearrange.loader import load_scene
    from rearrange.path import write_path
    from rearrange.pipeline import solve
    from rearrange.world import physics_for

    scene = load_scene(args.scene)
    _check_output(args.out, "--out", (".json",))
    _check_output(args.render, "--render", (".png", ".gif"))
    _check_output(args.save_tree, "--save-tree", (".npz",))
    if args.save_tree and args.planner.startswith("ompl-"):
        raise BadInput(f"--save-tree: the OMPL baseline {args.planner} keeps no tree that can be saved")
    options = _plan_options(args)
    from rearrange.shortcut import ShortcutOptions

    shortcut = ShortcutOptions(args.shortcut, args.cost, seed=args.seed) if args.shortcut > 0 else None

    show = not args.quiet and sys.stderr.isatty()

    def on_progress(p) -> None:
        if show:
            print(
                f"\r  {p.elapsed:6.1f} s  iterations {p.iterations:6d}  nodes {p.nodes:6d}  "
                f"goal distance {p.best_distance:6.2f} m",
                end="",
                file=sys.stderr,
                flush=True,
            )

    physics = physics_for(scene, sleep=args.sleep, stop_time=args.stop_time)
    if args.threads is not None:
        physics = replace(physics, nthread=args.threads)
    with _sigint_stops(show) as interrupted:  # finish the current extension, then stop and write what we have
        if args.robust:
            from rearrange.robust import solve_robust

            solution = solve_robust(
                scene, options, physics, progress=on_progress, should_stop=lambda: bool(interrupted)
            )
        else:
            solution = solve(
                scene,
                options,
                physics,
                progress=on_progress,
                should_stop=lambda: bool(interrupted),
                shortcut=shortcut,
                shortcut_progress=_shortcut_display(show, args.cost),
            )
    doc = solution.document
    st = solution.stats
    if interrupted:
        st.interrupted = True
        doc["stats"] = st.to_json()
    if args.out:
        write_path(doc, args.out)
    if args.save_tree:
        from rearrange.tree_file import save_tree, tree_of_plan

        save_tree(tree_of_plan(scene, options, solution.result), args.save_tree)
    _print_plan_outcome(scene.name, options.name, solution, bool(interrupted))
    if args.render and solution.solved:
        from rearrange.viz import render

        render(scene, doc, args.render, solution.robot)
    if interrupted:
        return EXIT_INTERRUPTED
    return EXIT_SOLVED if solution.solved else EXIT_UNSOLVED


@contextlib.contextmanager
def _sigint_stops(show: bool) -> Iterator[list[bool]]:
    """Within the block Ctrl-C does not raise but marks the yielded list (non-empty once pressed), which
    the work polls to stop at its next check; after it, a newline ends a live progress line if `show`."""
    interrupted: list[bool] = []

    def on_sigint(signum, frame) -> None:
        interrupted.append(True)

    previous = signal.signal(signal.SIGINT, on_sigint)
    try:
        yield interrupted
    finally:
        signal.signal(signal.SIGINT, previous)
        if show:
            print(file=sys.stderr)


def _plan_options(args):
    """The planner options of `plan`: the named planner with the options given on the command line."""
    from rearrange.planner import planner_options

    overrides = {"seed": args.seed, "time_limit": args.time_limit}
    keys = (
        "p_rand",
        "k",
        "goal_bias",
        "goal_route",
        "route_detour",
        "goal_push",
        "clear_goal",
        "turn_push",
        "max_iterations",
        "goal_test",
        "keep",
        "preset",
        "clock",
    )
    for key in keys:
        if getattr(args, key) is not None:
            overrides[key] = getattr(args, key)
    return planner_options(args.planner, **overrides)


def _print_plan_outcome(scene: str, planner: str, solution, interrupted: bool) -> None:
    """`plan`'s summary lines: the verdict with the search's counts, what the shortcut did, a failed
    verification (on stderr)."""
    st, doc = solution.stats, solution.document
    verdict = "solved" if solution.solved else ("interrupted" if interrupted else "not solved")
    print(
        f"{scene}: {verdict} by {planner} in {st.plan_time:.2f} s "
        f"({st.iterations} iterations, {st.nodes} nodes, {len(doc['actions'])} actions, "
        f"{100 * (st.physics_share or 0.0):.0f}% of the time in physics)"
    )
    if st.route_guided:
        print(f"{scene}: goal samples followed the goal object's way round the obstacles, a detour (--route-detour)")
    if st.cost_before is not None:
        line = _shortcut_line(
            st.cost_before, st.cost_after, st.shortcut_cost, st.shortcut_time, st.shortcuts_tried, st.shortcuts_kept
        )
        print(f"{scene}: {line}")
    if st.verification:
        print(f"{scene}: the found path failed verification: {st.verification}", file=sys.stderr)


def _shortcut_display(show: bool, cost: str):
    """A progress callback of the shortcutter that shows its state on one terminal line (or nothing)."""
    unit = "s" if cost == "duration" else "m"

    def on_progress(p) -> None:
        if show:
            print(
                f"\r  shortcut {p.elapsed:5.1f} s  tried {p.tried:5d}  kept {p.kept:4d}  {cost} {p.cost:8.2f} {unit}   ",
                end="",
                file=sys.stderr,
                flush=True,
            )

    return on_progress


def _shortcut_line(before, after, cost, seconds, tried, kept) -> str:
    unit = "s" if cost == "duration" else "m"
    return f"shortcut {cost} {before:.2f} -> {after:.2f} {unit} in {seconds:.2f} s ({tried} moves tried, {kept} kept)"


def cmd_shortcut(args) -> int:
    from dataclasses import asdict

    from rearrange.path import (
        PathFormatError,
        edges_from_document,
        path_document,
        physics_of_document,
        read_path,
        replay,
        write_path,
    )
    from rearrange.robots import make_robot, start_configuration
    from rearrange.shortcut import ShortcutOptions, shortcut

    _check_output(args.out, "--out", (".json",))
    _check_output(args.render, "--render", (".png", ".gif"))
    doc = read_path(args.path)
    scene = _scene_of(doc, args.path)
    edges = edges_from_document(doc, scene, args.path)
    if not doc["solved"] or not edges:
        raise PathFormatError(f"{args.path}: solved: the path is not a solution; there is nothing to shortcut")
    physics = physics_of_document(doc, args.path)
    if args.threads is not None:
        physics = replace(physics, nthread=args.threads)
    robot = make_robot(scene, physics.timestep)
    start = start_configuration(scene, robot)
    checked = replay(scene, start, edges, physics, robot)
    if not checked.reached_goal:
        raise PathFormatError(f"{args.path}: actions: the path does not replay to the goal ({checked.problem})")
    options = ShortcutOptions(args.time, args.cost, args.schedule, args.seed, args.tries)
    show = not args.quiet and sys.stderr.isatty()
    with _sigint_stops(show) as interrupted:  # stop after the current move and write the best path so far
        result = shortcut(
            scene,
            robot,
            start,
            edges,
            options,
            physics,
            verified=checked,
            should_stop=lambda: bool(interrupted),
            progress=_shortcut_display(show, args.cost),
        )
    stats = dict(doc["stats"]) | {
        "shortcut_time": result.time,
        "shortcut_cost": result.cost,
        "cost_before": result.cost_before,
        "cost_after": result.cost_after,
        "shortcuts_tried": result.tried,
        "shortcuts_kept": result.kept,
    }
    if interrupted:
        stats["interrupted"] = True
    planner = dict(doc["planner"]) | {"shortcut": asdict(options), "physics": asdict(physics)}
    out = path_document(scene, planner, stats, True, result.edges, result.replay, robot)
    write_path(out, args.out)
    line = _shortcut_line(result.cost_before, result.cost_after, result.cost, result.time, result.tried, result.kept)
    print(f"{args.out}: {line}")
    if args.render:
        from rearrange.viz import render

        render(scene, out, args.render, robot)
    return EXIT_INTERRUPTED if interrupted else EXIT_SOLVED


def _scene_of(doc: dict, source: str, override: str | None = None):
    """Load the scene a path file was planned on (or `override`) and check it is the same file (sha256)."""
    from rearrange.path import scene_of_document

    return scene_of_document(doc, source, override)


def cmd_replay(args) -> int:
    from rearrange.path import edges_from_document, physics_of_document, read_path, replay
    from rearrange.robots import make_robot, start_configuration

    doc = read_path(args.path)
    scene = _scene_of(doc, args.path, args.scene)
    edges = edges_from_document(doc, scene, args.path)
    physics = physics_of_document(doc, args.path)
    robot = make_robot(scene, physics.timestep)
    result = replay(scene, start_configuration(scene, robot), edges, physics, robot)
    if result.reached_goal:
        print(f"{args.path}: replayed {len(edges)} edges ({len(result.configs) - 1} steps): reaches the goal")
        return EXIT_SOLVED
    print(f"{args.path}: replay fails: {result.problem}")
    return EXIT_UNSOLVED


def cmd_robustness(args) -> int:
    from rearrange.path import edges_from_document, physics_of_document, read_path, write_text
    from rearrange.robots import make_robot
    from rearrange.robustness import evaluate

    _check_output(args.out, "--out", (".json",))
    doc = read_path(args.path)
    scene = _scene_of(doc, args.path)
    if not doc["solved"] or not doc["actions"]:
        raise BadInput(f"{args.path}: solved: the path is not a solution, so there is nothing to replay")
    physics = physics_of_document(doc, args.path)
    robot = make_robot(scene, physics.timestep)
    edges = edges_from_document(doc, scene, args.path, robot)
    show = not args.quiet and sys.stderr.isatty()

    def on_progress(done: int, total: int) -> None:
        if show:
            print(f"\r  {done}/{total} worlds", end="", file=sys.stderr, flush=True)

    try:
        report = evaluate(scene, edges, args.trials, args.seed, physics=physics, robot=robot, progress=on_progress)
    finally:
        if show:
            print(file=sys.stderr)
    if args.out:
        import json

        out = report.to_json() | {"path": args.path}
        write_text(json.dumps(out, indent=1) + "\n", args.out)
    print(report.summary())
    return EXIT_SOLVED


def cmd_execute(args) -> int:
    from rearrange.ensemble import draw_worlds
    from rearrange.execute import execute
    from rearrange.loader import load_scene
    from rearrange.path import write_path
    from rearrange.planner import planner_options
    from rearrange.world import physics_for

    scene = load_scene(args.scene)
    _check_output(args.out, "--out", (".json",))
    _check_output(args.render, "--render", (".png", ".gif"))
    needs_replan = {
        "--stop-margin": args.stop_margin is not None,
        "--stop-blocked" if args.stop_blocked else "--no-stop-blocked": args.stop_blocked is not None,
        "--cold-replans": args.cold_replans,
    }
    for flag, given in needs_replan.items():
        if given and not args.replan:
            raise BadInput(f"{flag}: acts on replans, so it needs --replan")
    options = planner_options(args.planner, seed=args.seed, time_limit=args.time_limit)
    physics = physics_for(scene, sleep=args.sleep, stop_time=args.stop_time)
    if args.threads is not None:
        physics = replace(physics, nthread=args.threads)
    draw = draw_worlds(scene, scene.uncertainty, 1, args.world_seed)[0]

    def log(line: str) -> None:
        if not args.quiet:
            print(f"  {line}", file=sys.stderr)

    planner = None
    if args.robust:
        from rearrange.robust import solve_robust

        def planner(scene, options, physics, start, warm_start=()):
            return solve_robust(scene, options, physics, start=start, warm_start=warm_start)

    result = execute(
        scene,
        options,
        draw,
        replan=args.replan,
        tolerance=args.tolerance,
        max_replans=args.max_replans,
        replan_time_limit=args.replan_time_limit,
        stop_margin=args.stop_margin,
        stop_blocked=args.stop_blocked is not False,
        warm_replans=not args.cold_replans,
        physics=physics,
        planner=planner,
        log=log,
    )
    doc = result.document
    if args.out:
        write_path(doc, args.out)
    info = doc["execution"]
    verdict = "every goal condition holds" if result.goal_reached else f"failed: {result.failure}"
    print(
        f"{scene.name}: world {args.world_seed}: {verdict} ({info['edges_executed']} edges executed, "
        f"{len(result.replans)} replans, {len(result.stops)} stops, {info['plan_time']:.2f} s planning)"
    )
    if args.render and doc["trajectory"]:
        from rearrange.viz import render

        render(scene, doc, args.render)
    return EXIT_SOLVED if result.goal_reached else EXIT_UNSOLVED


def cmd_render(args) -> int:
    from rearrange.path import edges_from_document, read_path
    from rearrange.robots import make_robot
    from rearrange.viz import render

    _check_output(args.out, "render", (".png", ".gif"))
    if args.tree and (args.three_d or Path(args.out).suffix.lower() != ".png"):
        raise BadInput("--tree: the tree is drawn only in the top-down PNG")
    doc = read_path(args.path)
    scene = _scene_of(doc, args.path, args.scene)
    robot = make_robot(scene)
    edges_from_document(doc, scene, args.path, robot)  # reject actions that do not fit the scene
    tree = _tree_of(args.tree, scene)
    if args.three_d:
        from rearrange.viz import render_3d

        try:
            render_3d(scene, doc, args.out)
        except RuntimeError as exc:
            print(f"rearrange render: --3d: {exc}", file=sys.stderr)
            return EXIT_UNSOLVED
    elif tree is not None:
        from rearrange.viz import render_png

        render_png(scene, doc, args.out, robot, tree=tree)
    else:
        render(scene, doc, args.out, robot)
    print(f"wrote {args.out}")
    return EXIT_SOLVED


def _tree_of(path: str | None, scene):
    """The tree file at `path` (None if not given), checked to be grown on `scene`."""
    if path is None:
        return None
    from rearrange.tree_file import check_tree_fits, load_tree

    tree = load_tree(path)
    check_tree_fits(tree, scene, path)
    return tree


def cmd_view(args) -> int:
    from rearrange.path import edges_from_document, read_json_object, read_path
    from rearrange.view import write_page
    from rearrange.view_results import check_execution, check_robustness, is_execution

    _check_output(args.out, "view", (".html", ".htm"))
    doc = read_path(args.path)
    scene = _scene_of(doc, args.path, args.scene)
    edges_from_document(doc, scene, args.path)  # reject actions that do not fit the scene
    executed = is_execution(doc)
    if executed:
        check_execution(doc, scene, args.path)
    tree = _tree_of(args.tree, scene)
    report = None
    if args.robustness is not None:
        if executed:
            raise BadInput(f"--robustness: {args.path} is an execution; a robustness report goes with the path file")
        report = read_json_object(args.robustness)
        check_robustness(report, scene, doc, args.robustness, args.path)
    write_page(scene, doc, args.out, tree=tree, robustness=report)
    extra = f", tree of {tree.size} nodes" if tree is not None else ""
    if executed:
        extra += f", {len(doc['execution']['replans'])} replans"
    if report is not None:
        extra += f", robustness over {report['valid_worlds']} worlds"
    print(f"wrote {args.out} ({len(doc['trajectory'])} samples, {len(doc['actions'])} actions{extra})")
    return EXIT_SOLVED


def cmd_export_mjcf(args) -> int:
    from rearrange.loader import load_scene
    from rearrange.path import write_text
    from rearrange.robots import make_robot
    from rearrange.world import World, physics_for

    scene = load_scene(args.scene)
    _check_output(args.out, "export-mjcf", (".xml",))
    physics = physics_for(scene)
    with World(scene, make_robot(scene, physics.timestep), physics) as world:
        write_text(world.xml, args.out)
    print(f"wrote {args.out} ({scene.name}: open it with `python -m mujoco.viewer --mjcf {args.out}`)")
    return EXIT_SOLVED


def cmd_scenes(args) -> int:
    from rearrange.loader import load_scene
    from rearrange.scene import bundled_scene_names

    for name in bundled_scene_names():
        scene = load_scene(name)
        print(f"{name:20s} {scene.description}")
    return EXIT_SOLVED


def cmd_check(args) -> int:
    from rearrange.goals import describe_condition
    from rearrange.loader import load_scene
    from rearrange.robots import make_robot
    from rearrange.scene import Goal, KeepClear
    from rearrange.world import World, physics_for

    scene = load_scene(args.scene)
    physics = physics_for(scene)
    with World(scene, make_robot(scene, physics.timestep), physics) as world:
        nq, nu = world.nq, world.nu
    b = scene.bounds
    print(f"{scene.name}: ok ({scene.source})")
    print(f"  {scene.description}")
    print(f"  world {b.x[1] - b.x[0]:g} x {b.y[1] - b.y[0]:g} m; robot {scene.robot.type}: {scene.robot.summary()}")
    print(
        f"  {len(scene.objects)} objects ({', '.join(scene.object_names()) or 'none'}), {len(scene.obstacles)} obstacles"
    )
    conditions: list[Goal | KeepClear] = [*scene.goals, *scene.keep_clear]
    for condition in conditions:
        print(f"  goal: {describe_condition(condition)}")
    print(f"  model: {nq} configuration dims, {nu} actuators")
    return EXIT_SOLVED
