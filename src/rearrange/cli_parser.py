"""The `rearrange` command line's arguments: the parser of every command, one group of commands per
`_add_*` function, and the argument types that check a value as it is parsed."""

from __future__ import annotations

import argparse
import math

EXIT_SOLVED, EXIT_UNSOLVED, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130
SCENE_HELP = "a scene file (TOML) or a bundled scene's name (`rearrange scenes` lists them)"
PATH_HELP = "a path file, as `plan --out` or `shortcut --out` writes it"
SLEEP_HELP = (
    "MuJoCo's island sleeping: objects at rest are not simulated until something touches them (cheaper steps in "
    "clutter; the plan differs from one without it, and its path file replays with it). Default: on in a scene "
    "of 7 or more objects, off with fewer"
)

STOP_TIME_HELP = (
    "seconds over which the robot comes to rest along its last command after its actions, while the world "
    "settles (0: held at once where it stands; the plan differs with it, and its path file replays with it). "
    "Default: the robot's own (HERB's arm 0.05, the planar robots 0)"
)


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
    p.add_argument("scene", help=SCENE_HELP)
    p.add_argument("--planner", choices=list(PLANNERS), default="hybrid")
    p.add_argument("--p-rand", type=_number, help="probability of a random action per candidate")
    p.add_argument("--k", type=_count(None), help=f"candidates per extension (default {PlannerOptions.k})")
    p.add_argument(
        "--goal-bias",
        type=_number,
        help=f"probability of sampling the goal region (default {PlannerOptions.goal_bias:g})",
    )
    p.add_argument(
        "--goal-route",
        type=_number,
        help="share of the goal samples (--goal-bias) that put the goal's object ahead along its way round the "
        "static obstacles instead of in the goal (default 1; scenes with one object goal, see --route-detour)",
    )
    p.add_argument(
        "--route-detour",
        type=_number,
        help="--goal-route applies where the goal object's way round the obstacles is at least this many times "
        f"the straight distance (default {PlannerOptions.route_detour:g}; 0: wherever it can)",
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
    p.add_argument("--stop-time", type=_seconds, help=STOP_TIME_HELP)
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
    p.add_argument("path", help=PATH_HELP)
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
    p.add_argument("path", help=PATH_HELP)
    _scene_argument(p)

    p = sub.add_parser(
        "robustness", help="replay a path open-loop in worlds drawn from its scene's [uncertainty]: its success rate"
    )
    p.add_argument("path", help=PATH_HELP)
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
    p.add_argument("scene", help=SCENE_HELP)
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
    p.add_argument("--max-replans", type=_count(0), default=10, help="at most this many (default 10)")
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
        action=argparse.BooleanOptionalAction,
        help="with --replan, stop an edge where the robot is blocked (it lags its commands by more than its "
        "tracking tolerance) and replan from there, instead of failing (default: on with --replan)",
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
    p.add_argument("--stop-time", type=_seconds, help=STOP_TIME_HELP)
    p.add_argument("--robust", action="store_true", help="plan and replan with `plan --robust`")
    p.add_argument("--out", help="write the execution JSON here (a path file of the executed trajectory)")
    p.add_argument("--render", help="also draw the executed trajectory (PNG or GIF)")
    p.add_argument("--quiet", action="store_true", help="no progress lines")


def _add_drawing(sub) -> None:
    """`render` and `view`: pictures and the viewer page."""
    p = sub.add_parser("render", help="draw a path file as PNG or animated GIF")
    p.add_argument("path", help="a path file (`plan`, `shortcut` or `execute --out`)")
    p.add_argument("out", help="the picture to write: .png, or .gif for an animation")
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
    p.add_argument("scene", help=SCENE_HELP)
    p.add_argument("out", help="the MJCF file to write (.xml)")

    sub.add_parser("scenes", help="list the bundled scenes")

    p = sub.add_parser("check", help="validate a scene and summarise it")
    p.add_argument("scene", help=SCENE_HELP)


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
    s.add_argument("scene", help=SCENE_HELP)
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
