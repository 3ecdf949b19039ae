"""The `rearrange` command line: argument parsing and exit codes only; the work is in the library.

Exit codes: 0 solved (and verified) or success, 1 not solved within the limit (the JSON is still written),
2 bad input (one line on stderr naming the file and the field), 130 interrupted.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import signal
import sys
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

EXIT_SOLVED, EXIT_UNSOLVED, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130
SLEEP_HELP = (
    "MuJoCo's island sleeping: objects at rest are not simulated until something touches them (cheaper steps in "
    "clutter; the plan differs from one without it, and its path file replays with it). Default: on in a scene "
    "of 7 or more objects, off with fewer"
)


class BadInput(Exception):
    """A user error; its message is printed as one line and the exit code is 2."""


# argparse puts "argument --flag: " before these messages.
def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}")
    return value


def _number(text: str) -> float:
    """A float; its range is the planner options' to check (`rearrange.options`)."""
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None


def _seconds(text: str) -> float:
    """A number of seconds >= 0 (0 turns the thing off)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number of seconds, got {text!r}") from None
    if not math.isfinite(value) or value < 0:
        raise argparse.ArgumentTypeError(f"must be a number of seconds >= 0, got {text!r}")
    return value


def _count(minimum: int | None):
    """A whole number of at least `minimum` (None: any, left for the planner options to check)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a whole number, got {text!r}") from None
        if minimum is not None and value < minimum:
            raise argparse.ArgumentTypeError(f"must be at least {minimum}, got {text!r}")
        return value

    return parse


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line and exit 2, like every other bad input
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    """The parser of every command; each `_add_*` below adds one group of commands."""
    parser = _Parser(prog="rearrange", description="Rearrangement planning with pushing (hybrid RRT on MuJoCo).")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    _add_plan(sub)
    _add_path_commands(sub)
    _add_execute(sub)
    _add_drawing(sub)
    _add_scene_commands(sub)
    _add_bench(sub)
    _add_experiment(sub)
    return parser


def _add_plan(sub) -> None:
    """`plan`: the planner's options, its time limit and its outputs."""
    from rearrange.options import CLOCKS
    from rearrange.planner import GOAL_TESTS, KEEP, PLANNERS, PRESETS, PlannerOptions
    from rearrange.shortcut import COSTS, DEFAULT_BUDGET

    p = sub.add_parser("plan", help="plan a scene (a TOML file or a bundled scene name)")
    p.add_argument("scene")
    p.add_argument("--planner", choices=list(PLANNERS), default="hybrid")
    p.add_argument("--p-rand", type=_number, help="probability of a random action per candidate")
    p.add_argument("--k", type=_count(None), help=f"candidates per extension (default {PlannerOptions.k})")
    p.add_argument(
        "--goal-bias",
        type=_number,
        help=f"probability of sampling the goal region (default {PlannerOptions.goal_bias:g})",
    )
    p.add_argument(
        "--goal-push",
        type=_number,
        help="share of the goal object's pushes aimed at the goal instead of x_rand (default 0, the paper's rule)",
    )
    p.add_argument(
        "--clear-goal",
        type=_number,
        help="share of pushes of objects no goal names that push an object in the way of an unmet goal out of "
        "its region (default 0, the paper's rule)",
    )
    p.add_argument(
        "--turn-push",
        type=_number,
        help="share of pushes of an object whose goal heading does not hold that push off its centre to turn it "
        "toward that heading (default 0.5; 0 in the paper preset)",
    )
    p.add_argument("--time-limit", type=_positive_float, default=60.0, help="seconds (default 60)")
    p.add_argument(
        "--clock",
        choices=list(CLOCKS),
        help="what --time-limit and the reported times measure: 'wall' seconds (default) or the planning "
        "process's 'cpu' seconds",
    )
    p.add_argument("--max-iterations", type=_count(1))
    p.add_argument(
        "--preset",
        choices=list(PRESETS),
        help="start from named option values: 'paper' is the paper's Algorithm 3 as written "
        "(goal test at the chosen candidate's end, keep the nearest, no goal bias)",
    )
    p.add_argument(
        "--goal-test",
        choices=GOAL_TESTS,
        help="goal test along all k candidates (default), only along the chosen one, or only at "
        "the chosen one's end (the paper)",
    )
    p.add_argument(
        "--keep",
        choices=KEEP,
        help="candidates that join the tree: every valid one (default) or only the one nearest x_rand (the paper)",
    )
    p.add_argument("--seed", type=_count(0), default=0)
    p.add_argument(
        "--threads",
        type=_count(1),
        help="roll-out threads (default 2); the plan does not depend on it, only its speed",
    )
    p.add_argument("--sleep", action=argparse.BooleanOptionalAction, help=SLEEP_HELP)
    p.add_argument(
        "--shortcut",
        type=_seconds,
        default=DEFAULT_BUDGET,
        help=f"seconds to shorten the path after the first solution, within the time limit (default "
        f"{DEFAULT_BUDGET:g}; 0: off)",
    )
    p.add_argument("--cost", choices=COSTS, default="duration", help="what the shortcut lowers (default duration)")
    p.add_argument("--out", help="write the path JSON here")
    p.add_argument("--render", help="also draw the path (PNG or GIF)")
    p.add_argument(
        "--save-tree", metavar="TREE", help="write the search tree here (.npz), for `view --tree` and `render --tree`"
    )
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.add_argument(
        "--robust",
        action="store_true",
        help="plan for the scene's [uncertainty]: margins to obstacles and bounds, pushes aimed at the goal, "
        "and the solution found that does best open-loop in perturbed worlds (successive rejects)",
    )


def _add_path_commands(sub) -> None:
    """`shortcut`, `replay` and `robustness`: the commands that read a path file."""
    from rearrange.shortcut import COSTS, DEFAULT_BUDGET, SCHEDULES

    p = sub.add_parser("shortcut", help="shorten a solved path file; the result replays to the goal too")
    p.add_argument("path")
    p.add_argument("--out", required=True, help="write the shortened path JSON here")
    p.add_argument(
        "--time",
        type=_seconds,
        default=DEFAULT_BUDGET,
        help=f"seconds to spend at most (default {DEFAULT_BUDGET:g})",
    )
    p.add_argument("--cost", choices=COSTS, default="duration", help="what to lower (default duration)")
    p.add_argument("--schedule", choices=SCHEDULES, default="local", help="order of the moves (default local)")
    p.add_argument("--seed", type=_count(0), default=0)
    p.add_argument(
        "--tries",
        type=_count(0),
        help="moves to roll out at most (the result then does not depend on the machine's speed)",
    )
    p.add_argument("--threads", type=_count(1), help="roll-out threads (default: the path file's)")
    p.add_argument("--render", help="also draw the shortened path (PNG or GIF)")
    p.add_argument("--quiet", action="store_true", help="no progress display")

    p = sub.add_parser("replay", help="re-simulate a path file; exit 0 only if it reaches the goal")
    p.add_argument("path")
    _scene_argument(p)

    p = sub.add_parser(
        "robustness", help="replay a path open-loop in worlds drawn from its scene's [uncertainty]: its success rate"
    )
    p.add_argument("path")
    p.add_argument("--trials", type=_count(1), default=100, help="perturbed worlds (default 100)")
    p.add_argument("--seed", type=_count(0), default=0, help="seed of the worlds drawn (default 0)")
    p.add_argument("--out", help="write the report JSON here")
    p.add_argument("--quiet", action="store_true", help="no progress display")


def _add_execute(sub) -> None:
    """`execute`: closed-loop execution in a true world drawn from the scene's uncertainty."""
    from rearrange.planner import PLANNERS

    p = sub.add_parser(
        "execute",
        help="plan, then execute the plan edge by edge in a true world drawn from the scene's [uncertainty]; "
        "exit 0 only if every goal condition holds at the end",
    )
    p.add_argument("scene")
    p.add_argument("--world-seed", type=_count(0), required=True, help="seed of the true world")
    p.add_argument(
        "--replan",
        action="store_true",
        help="replan from the observed state when it drifts from the prediction and the plan no longer reaches the goal",
    )
    p.add_argument(
        "--tolerance",
        type=_positive_float,
        default=0.02,
        help="drift (m) of an object or the robot from its predicted place that triggers a check (default 0.02)",
    )
    p.add_argument("--max-replans", type=_count(0), default=5, help="at most this many (default 5)")
    p.add_argument(
        "--stop-margin",
        type=_positive_float,
        help="with --replan, stop an edge where an object or the robot strays this far (m) from the track its "
        "prediction gave it, and replan from there (default: edges run to their end)",
    )
    p.add_argument(
        "--cold-replans",
        action="store_true",
        help="replan from an empty tree (default: a replan's tree starts with the rest of the plan as far as it "
        "is predicted valid)",
    )
    p.add_argument(
        "--stop-blocked",
        action="store_true",
        help="with --replan, stop an edge where the robot is blocked (it lags its commands by more than its "
        "tracking tolerance) and replan from there, instead of failing",
    )
    p.add_argument(
        "--replan-time-limit",
        type=_positive_float,
        help="seconds per replan (default: --time-limit)",
    )
    p.add_argument("--planner", choices=list(PLANNERS), default="hybrid")
    p.add_argument("--seed", type=_count(0), default=0, help="planner seed (default 0)")
    p.add_argument("--time-limit", type=_positive_float, default=60.0, help="seconds per plan (default 60)")
    p.add_argument("--threads", type=_count(1), help="roll-out threads of the planner (default 2)")
    p.add_argument("--sleep", action=argparse.BooleanOptionalAction, help=SLEEP_HELP)
    p.add_argument("--robust", action="store_true", help="plan and replan with `plan --robust`")
    p.add_argument("--out", help="write the execution JSON here (a path file of the executed trajectory)")
    p.add_argument("--render", help="also draw the executed trajectory (PNG or GIF)")
    p.add_argument("--quiet", action="store_true", help="no progress lines")


def _add_drawing(sub) -> None:
    """`render` and `view`: pictures and the viewer page."""
    p = sub.add_parser("render", help="draw a path file as PNG or animated GIF")
    p.add_argument("path")
    p.add_argument("out")
    p.add_argument(
        "--3d",
        dest="three_d",
        action="store_true",
        help="frames from MuJoCo's renderer instead of the top-down drawing (needs EGL or OSMesa)",
    )
    p.add_argument("--tree", help="draw the search tree saved by `plan --save-tree` beneath the path (PNG only)")
    _scene_argument(p)

    p = sub.add_parser(
        "view",
        help="write an interactive viewer page (HTML) of a path file or an execution file, with its search tree "
        "and robustness",
        description="A path file (`plan --out`) shows the planned path; an execution file (`execute --out`) shows "
        "the executed trajectory with each plan it followed beside it, its replans marked and its verdict.",
    )
    p.add_argument("path", help="a path file, or an execution file written by `rearrange execute --out`")
    p.add_argument("out", help="the page to write (.html); it opens from a file, offline")
    p.add_argument("--tree", help="overlay the search tree saved by `plan --save-tree`")
    p.add_argument(
        "--robustness",
        metavar="REPORT",
        help="show the success rate of `rearrange robustness PATH --out REPORT` and where its worlds failed",
    )
    _scene_argument(p)


def _add_scene_commands(sub) -> None:
    """`export-mjcf`, `scenes` and `check`: a scene on its own."""
    p = sub.add_parser("export-mjcf", help="write a scene's MuJoCo model (open it in MuJoCo's viewer)")
    p.add_argument("scene")
    p.add_argument("out")

    sub.add_parser("scenes", help="list the bundled scenes")

    p = sub.add_parser("check", help="validate a scene and summarise it")
    p.add_argument("scene")


def _add_bench(sub) -> None:
    """`bench` and `report`: the benchmark database and what is read from it."""
    p = sub.add_parser("bench", help="benchmark planners on scenes into an SQLite database (Planner Arena schema)")
    p.add_argument("--scenes", required=True, help="comma-separated scene names, TOML paths or globs")
    p.add_argument(
        "--planners",
        default="hybrid,object-centric,robot-centric",
        help="comma-separated planner specs name[:key=value,...] (default: the paper's three)",
    )
    _bench_arguments(p, trials=50)
    p.add_argument("--db", required=True, help="results database (created if new; resumed if it holds runs)")
    p.add_argument("--experiment", help="label prefixed to the experiment names in the database")

    p = sub.add_parser(
        "report", help="figures, survival and ANOVA/Tukey statistics, report.md from one database or several"
    )
    p.add_argument(
        "db",
        nargs="+",
        metavar="DB",
        help="benchmark database (.db, or gzip-compressed .db.gz); several are read as one, so the planners of "
        "different studies are compared with each other",
    )
    p.add_argument("--out", required=True, help="folder for report.md and the PNGs")
    p.add_argument("--experiment", help="only the experiments with this label")
    p.add_argument(
        "--margin",
        type=_positive_float,
        default=10.0,
        help="equivalence margin on success at the limit, percentage points (default 10)",
    )


def _add_experiment(sub) -> None:
    """`experiment`: the paper's parameter studies and the goal-count study."""
    from rearrange.planner import PRESETS

    p = sub.add_parser("experiment", help="the paper's parameter studies (Fig. 4, Fig. 14) and the goal-count study")
    studies = p.add_subparsers(dest="study", required=True, parser_class=_Parser)
    s = studies.add_parser("extension-distance", help="distance to x_rand vs k, random vs primitive (Fig. 4)")
    s.add_argument("scene")
    s.add_argument("--k", default="1,2,5,10,20", help="comma-separated candidate counts (default 1,2,5,10,20)")
    s.add_argument("--pairs", type=_count(1), default=200, help="(x_near, x_rand) pairs (default 200)")
    s.add_argument("--tree-size", type=_count(1), default=200, help="tree nodes (default 200)")
    s.add_argument("--seed", type=_count(0), default=0)
    s.add_argument("--out", required=True, help="folder for the CSV and PNG")
    s.add_argument("--quiet", action="store_true", help="no progress lines")
    s = studies.add_parser("p-rand", help="success rate at the time limit vs p_rand (Fig. 14)")
    s.add_argument("scenes", nargs="+", metavar="SCENE")
    s.add_argument("--values", default="0,0.1,0.25,0.5,0.75,0.9,1", help="comma-separated p_rand values")
    s.add_argument(
        "--preset",
        choices=list(PRESETS),
        default="default",
        help="the option preset the planner starts from ('paper': the paper's Algorithm 3; default: ours)",
    )
    _bench_arguments(s, trials=20)
    s.add_argument("--db", required=True, help="results database (runs are stored and resumed as by bench)")
    s.add_argument("--experiment", default="p-rand", help="label of its experiments in the database (default p-rand)")
    s.add_argument("--out", required=True, help="folder for the CSV and PNG")
    s = studies.add_parser("goal-count", help="success and time vs the number of goal objects (several goals)")
    s.add_argument("--counts", default="1,2,3,4,5", help="comma-separated goal-object counts (default 1,2,3,4,5)")
    s.add_argument("--planners", default="hybrid,sequential", help="planner specs (default hybrid,sequential)")
    _bench_arguments(s, trials=10)
    s.add_argument("--db", required=True, help="results database (runs are stored and resumed as by bench)")
    s.add_argument("--experiment", default="goal-count", help="label of its experiments (default goal-count)")
    s.add_argument("--out", required=True, help="folder for the scenes, the CSV and the PNG")


def _scene_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scene", metavar="FILE", help="the scene file, if it has moved since the path was planned")


def _bench_arguments(p: argparse.ArgumentParser, trials: int) -> None:
    from rearrange.options import CLOCKS

    p.add_argument("--trials", type=_count(1), default=trials, help=f"runs per scene and planner (default {trials})")
    p.add_argument("--time-limit", type=_positive_float, default=60.0, help="seconds per run (default 60)")
    p.add_argument("--seed", type=_count(0), default=0, help="base seed; each run's seed derives from it")
    p.add_argument(
        "--clock",
        choices=list(CLOCKS),
        default="wall",
        help="what the time limit and the stored times measure: 'wall' seconds (default) or each run's 'cpu' "
        "seconds, which other work on the machine does not inflate (a run then stops where it would on an idle "
        "machine); part of the experiment",
    )
    p.add_argument("--workers", type=_count(1), help="runs at a time (default: the number of CPUs)")
    p.add_argument(
        "--threads",
        type=_count(1),
        help="roll-out threads per run (default: the CPUs shared out among the workers; one on Dask)",
    )
    p.add_argument(
        "--executor",
        choices=("local", "dask"),
        default="local",
        help="local child processes, or a Dask distributed cluster",
    )
    p.add_argument("--scheduler", help="with --executor dask: the scheduler address (default: a LocalCluster)")
    p.add_argument(
        "--grace",
        type=_positive_float,
        help="seconds past the time limit before a run is killed (default max(10, limit/2))",
    )
    p.add_argument("--quiet", action="store_true", help="no progress display")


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

    physics = physics_for(scene, sleep=args.sleep)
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
        "--stop-blocked": args.stop_blocked,
        "--cold-replans": args.cold_replans,
    }
    for flag, given in needs_replan.items():
        if given and not args.replan:
            raise BadInput(f"{flag}: acts on replans, so it needs --replan")
    options = planner_options(args.planner, seed=args.seed, time_limit=args.time_limit)
    physics = physics_for(scene, sleep=args.sleep)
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
        stop_blocked=args.stop_blocked,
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
