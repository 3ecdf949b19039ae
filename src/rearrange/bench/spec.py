"""What a benchmark runs: planner specs, the scenes, and one `RunSpec` per (scene, planner, trial).

A planner spec is `name[:key=value,...]`, e.g. `hybrid`, `hybrid:p_rand=0.3,k=5`. Its canonical text (keys
sorted, numbers normalised) is the planner's name in the database and goes into each run's seed, so
`hybrid:k=5,p_rand=0.3` and `hybrid:p_rand=0.30,k=5` are the same planner. Besides the planner's options a
spec may set the shortcutter's (`SHORTCUT_KEYS`): `shortcut` seconds after the first solution (default
`rearrange.shortcut.DEFAULT_BUDGET`, 0 turns it off) and the `shortcut_cost` it lowers.

Every run's seed is derived from the base seed and the run's identity with SHA-256 (stable across processes,
machines and Python versions, unlike the salted `hash()`), so any single run can be repeated alone with
`rearrange plan SCENE --seed N ...` (see `reproduce_command`).
"""

from __future__ import annotations

import glob
import hashlib
import json
import math
import shlex
from dataclasses import asdict, dataclass, fields
from fnmatch import fnmatch
from typing import TYPE_CHECKING, Any

from rearrange.loader import load_scene
from rearrange.options import PLANNERS, OptionsError, PlannerOptions, planner_options
from rearrange.scene import Scene, bundled_scene_names

if TYPE_CHECKING:
    from rearrange.shortcut import ShortcutOptions

__all__ = [
    "PLANNER_KEYS",
    "SHORTCUT_KEYS",
    "BenchError",
    "PlannerSpec",
    "RunSpec",
    "parse_planner_spec",
    "parse_planner_specs",
    "reproduce_command",
    "resolve_scenes",
    "run_seed",
    "scene_group",
]


class BenchError(ValueError):
    """A user error in a benchmark request or database; the message is one line (the CLI exits 2)."""


def _float(key: str, text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise ValueError(f"{key} must be a number, got {text!r}") from None


def _int(key: str, text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise ValueError(f"{key} must be a whole number, got {text!r}") from None


def _text(key: str, text: str) -> str:
    return text


# The PlannerOptions fields a spec may set, with the parsers of their text; their ranges are checked by
# `planner_options`, the one place that knows them.
PLANNER_KEYS = {
    "p_rand": _float,
    "k": _int,
    "goal_bias": _float,
    "goal_route": _float,
    "route_detour": _float,
    "transit_probability": _float,
    "target_probability": _float,
    "goal_push": _float,
    "turn_push": _float,
    "clear_goal": _float,
    "max_iterations": _int,
    "goal_test": _text,
    "keep": _text,
    "preset": _text,
}
assert set(PLANNER_KEYS) <= {f.name for f in fields(PlannerOptions)}
# The shortcutter's options a spec may set: spec key -> (ShortcutOptions field, parser).
SHORTCUT_KEYS = {"shortcut": ("time_budget", _float), "shortcut_cost": ("cost", _text)}


def _switch(key: str, text: str) -> int:
    if text not in ("0", "1"):
        raise ValueError(f"{key} must be 0 or 1, got {text!r}")
    return int(text)


def _seconds(key: str, text: str) -> float:
    value = _float(key, text)
    if not math.isfinite(value) or value < 0:
        raise ValueError(f"{key} must be a number of seconds >= 0, got {text!r}")
    return value


# The physics options a spec may set: spec key -> parser (`world.PhysicsOptions` fields).
PHYSICS_KEYS = {"sleep": _switch, "stop_time": _seconds}


def _number_text(value: float | int | str) -> str:
    if isinstance(value, (int, str)):
        return str(value)
    text = repr(float(value))
    return text[:-2] if text.endswith(".0") else text


@dataclass(frozen=True)
class PlannerSpec:
    """A named planner (hybrid, object-centric, robot-centric) with some options overridden."""

    base: str
    overrides: tuple[tuple[str, float | int], ...] = ()  # sorted by key

    @property
    def name(self) -> str:
        """The canonical spec text: the planner's name in the database."""
        if not self.overrides:
            return self.base
        return self.base + ":" + ",".join(f"{k}={_number_text(v)}" for k, v in self.overrides)

    def options(self, seed: int, time_limit: float, clock: str = "wall") -> PlannerOptions:
        """The full planner options of one run, its time limit measured on `clock` (`options.CLOCKS`)."""
        planner: dict[str, Any] = {k: v for k, v in self.overrides if k in PLANNER_KEYS}
        return planner_options(self.base, **planner, seed=seed, time_limit=time_limit, clock=clock)

    def shortcut(self, seed: int) -> ShortcutOptions | None:
        """The shortcutter's options of one run (its seed the run's), None if the spec turns it off."""
        from rearrange.shortcut import ShortcutOptions  # imported here: it loads the physics

        values: dict[str, Any] = {SHORTCUT_KEYS[k][0]: v for k, v in self.overrides if k in SHORTCUT_KEYS}
        options = ShortcutOptions(**values, seed=seed)
        return options if options.time_budget > 0 else None

    def physics(self) -> dict[str, Any]:
        """The physics options the spec sets (`world.PhysicsOptions` fields; sleep as a bool)."""
        return {k: bool(v) if k == "sleep" else v for k, v in self.overrides if k in PHYSICS_KEYS}

    def settings(self) -> dict:
        """Every planner option except the per-run seed and the per-experiment time limit and clock, the
        shortcutter's options (None when it is off) without the seed, and the physics options the spec sets."""
        doc = self.options(0, 1.0).to_json()
        del doc["seed"], doc["time_limit"], doc["clock"]
        shortcut = self.shortcut(0)
        doc["shortcut"] = None if shortcut is None else {k: v for k, v in asdict(shortcut).items() if k != "seed"}
        if self.physics():
            doc["physics"] = self.physics()
        return doc


def parse_planner_spec(text: str) -> PlannerSpec:
    """Parse `name[:key=value,...]`; `BenchError` names the spec and what is wrong with it."""
    base, colon, rest = text.strip().partition(":")
    base = base.strip()
    if base not in PLANNERS:
        raise BenchError(f"planner spec {text!r}: unknown planner {base!r} (known: {', '.join(PLANNERS)})")
    overrides: dict[str, Any] = {}
    if rest.strip():
        for item in rest.split(","):
            key, eq, value = item.partition("=")
            key, value = key.strip(), value.strip()
            if not eq or not key or not value:
                raise BenchError(f"planner spec {text!r}: {item.strip()!r} is not key=value")
            if key not in PLANNER_KEYS and key not in SHORTCUT_KEYS and key not in PHYSICS_KEYS:
                known = ", ".join([*PLANNER_KEYS, *SHORTCUT_KEYS, *PHYSICS_KEYS])
                raise BenchError(f"planner spec {text!r}: unknown key {key!r} (known: {known})")
            if key in overrides:
                raise BenchError(f"planner spec {text!r}: {key} given twice")
            parse = PLANNER_KEYS.get(key) or PHYSICS_KEYS.get(key) or SHORTCUT_KEYS[key][1]
            try:
                overrides[key] = parse(key, value)
            except ValueError as exc:
                raise BenchError(f"planner spec {text!r}: {exc}") from None
    elif colon:
        raise BenchError(f"planner spec {text!r}: nothing after ':'")
    try:
        planner_options(base, **{k: v for k, v in overrides.items() if k in PLANNER_KEYS})
        PlannerSpec(base, tuple(sorted(overrides.items()))).shortcut(0)
    except OptionsError as exc:
        raise BenchError(f"planner spec {text!r}: {exc}") from None
    return PlannerSpec(base, tuple(sorted(overrides.items())))


def parse_planner_specs(text: str) -> list[PlannerSpec]:
    """Parse a comma-separated list of planner specs.

    Commas separate both planners and a spec's keys (`hybrid:p_rand=0.3,k=5,robot-centric`): an item with
    `=` and no `:` belongs to the spec before it, anything else starts a new spec. Duplicates (by canonical
    name) are dropped.
    """
    items: list[str] = []
    for part in text.split(","):
        if "=" in part and ":" not in part and items:
            items[-1] += "," + part
        else:
            items.append(part)
    specs: list[PlannerSpec] = []
    for item in items:
        if not item.strip():
            raise BenchError(f"--planners {text!r}: empty planner spec")
        spec = parse_planner_spec(item)
        if spec.name not in {s.name for s in specs}:
            specs.append(spec)
    return specs


def run_seed(base_seed: int, scene: str, planner: str, trial: int) -> int:
    """The seed of one run: the first 31 bits of SHA-256 over (base seed, scene name, planner spec, trial)."""
    key = json.dumps([int(base_seed), scene, planner, int(trial)], separators=(",", ":"))
    return int.from_bytes(hashlib.sha256(key.encode()).digest()[:4], "big") >> 1


def resolve_scenes(items: list[str]) -> list[Scene]:
    """Load scenes given as bundled names, TOML paths or globs (of `.toml` paths, else of bundled names), in
    order; a scene named twice is kept once. `SceneError` for a bad scene, `BenchError` for a glob matching none."""
    scenes: dict[str, Scene] = {}
    for item in (i.strip() for i in items):
        if not item:
            raise BenchError("--scenes: empty scene name")
        if any(c in item for c in "*?["):
            files = sorted(m for m in glob.glob(item) if m.endswith(".toml"))
            matches = files or [n for n in bundled_scene_names() if fnmatch(n, item)]
            if not matches:
                raise BenchError(f"--scenes: {item!r} matches no scene file and no bundled scene")
        else:
            matches = [item]
        for match in matches:
            scene = load_scene(match)
            seen = scenes.get(scene.name)
            if seen is not None and seen.sha256 != scene.sha256:
                raise BenchError(
                    f"--scenes: two different scenes are named {scene.name!r} ({seen.source} and {scene.source})"
                )
            scenes.setdefault(scene.name, scene)
    if not scenes:
        raise BenchError("--scenes: no scenes given")
    return list(scenes.values())


def scene_group(scene_name: str, tags: tuple[str, ...] | list[str]) -> str:
    """ "difficult" or "easy" from the scene's tags (else its name), otherwise "all"."""
    lowered = {t.lower() for t in tags}
    for source in (lowered, {scene_name.lower()}):
        if any(t in ("difficult", "hard") or "difficult" in t for t in source):
            return "difficult"
        if any(t == "easy" or "easy" in t for t in source):
            return "easy"
    return "all"


@dataclass(frozen=True)
class RunSpec:
    """One run: plan `scene` with `planner` and `seed` for at most `time_limit` seconds."""

    scene: Scene
    experiment: str  # the experiment's name in the database
    planner: PlannerSpec
    trial: int
    seed: int
    time_limit: float
    physics_threads: int = 1  # roll-out threads inside the run (workers x threads = cores)
    clock: str = "wall"  # what `time_limit` measures (`options.CLOCKS`): the wall clock or the run's CPU time

    def options(self) -> PlannerOptions:
        return self.planner.options(self.seed, self.time_limit, self.clock)

    def shortcut(self) -> ShortcutOptions | None:
        """The shortcutter's options of this run (None: off)."""
        return self.planner.shortcut(self.seed)

    def describe(self) -> str:
        return f"{self.scene.name} / {self.planner.name} / trial {self.trial} (seed {self.seed})"


def reproduce_command(scene_source: str, planner: str, seed: int, time_limit: float, clock: str = "wall") -> str:
    """The `rearrange plan` command that repeats one run (keys `plan` has no flag for become a comment)."""
    spec = parse_planner_spec(planner)
    flags = {
        "p_rand": "--p-rand",
        "k": "--k",
        "goal_bias": "--goal-bias",
        "goal_route": "--goal-route",
        "route_detour": "--route-detour",
        "goal_push": "--goal-push",
        "clear_goal": "--clear-goal",
        "turn_push": "--turn-push",
        "max_iterations": "--max-iterations",
        "goal_test": "--goal-test",
        "keep": "--keep",
        "preset": "--preset",
        "shortcut": "--shortcut",
        "shortcut_cost": "--cost",
    }
    parts = [
        "rearrange",
        "plan",
        shlex.quote(scene_source),
        "--planner",
        spec.base,
        "--seed",
        str(seed),
        "--time-limit",
        _number_text(float(time_limit)),
    ] + (["--clock", clock] if clock != "wall" else [])
    for key, value in spec.overrides:
        if key == "sleep":
            parts.append("--sleep" if value else "--no-sleep")
        elif key == "stop_time":
            parts += ["--stop-time", _number_text(value)]
        elif key in flags:
            parts += [flags[key], _number_text(value)]
        else:
            parts.append(f"# {key}={_number_text(value)} has no `plan` flag")
    return " ".join(parts)
