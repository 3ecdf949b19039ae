"""Mutation testing of the core modules with mutmut, module by module, and a per-module summary.

    python scripts/mutation.py                      # every module of [tool.mutmut] only_mutate
    python scripts/mutation.py rearrange.planner    # some modules (dotted names)
    python scripts/mutation.py --survivors          # run again only the mutants not killed last time
    python scripts/mutation.py --report-only        # summarise the last runs without running
    python scripts/mutation.py --fresh --write TESTING.md

Each mutant runs against the `core` tests (pytest -m core) that reach its function, one mutant at a time
(`--max-children 1`). The modules of [tool.mutmut] only_mutate run in the checkout with numba's JIT on;
the numba-compiled modules of APART (rearrange.validity, rearrange.robots.krex_rows, rearrange.robots.wam_ik)
each run in a copy of the checkout (mutants-validity/, mutants-krex_rows/, mutants-wam_ik/) whose
configuration mutates only that module, with the JIT off, so that their compiled kernels are mutated and run
as Python. Results accumulate in mutants/ and those copies (mutmut's own caches; `--fresh` starts over, which
a changed source needs).

The score of a module is killed / (mutants - equivalent): "killed" counts mutants a test failed on, timed out
on or crashed on; survivors and mutants no core test reaches count against it. Equivalent mutants (no test
can tell them from the original) are listed in scripts/mutation_equivalents.toml by function and mutated
line, each with the reason. The summary goes to mutants/summary.md, and with `--write FILE` into FILE
between the lines `<!-- mutation-summary -->` and `<!-- /mutation-summary -->`.
"""

from __future__ import annotations

import argparse
import ast
import difflib
import functools
import os
import re
import shutil
import subprocess
import sys
import time
import tomllib
from collections import Counter, defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
EQUIVALENTS = ROOT / "scripts" / "mutation_equivalents.toml"
APART = {  # run each in its own copy, with numba's JIT off
    "rearrange.validity": "src/rearrange/validity.py",
    "rearrange.robots.krex_rows": "src/rearrange/robots/krex_rows.py",
    "rearrange.robots.wam_ik": "src/rearrange/robots/wam_ik.py",
}
MARK_BEGIN, MARK_END = "<!-- mutation-summary -->", "<!-- /mutation-summary -->"
KILLED = {"killed", "timeout", "segfault", "caught by type check"}


def mutmut() -> str:
    found = shutil.which("mutmut", path=str(Path(sys.executable).parent)) or shutil.which("mutmut")
    if found is None:
        sys.exit("mutation: mutmut is not installed (pip install -e '.[dev]')")
    return found


def configured_modules() -> list[str]:
    """Dotted module names of the files in [tool.mutmut] only_mutate, then those run apart."""
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["mutmut"]
    modules = []
    for path in config["only_mutate"]:
        parts = Path(path).with_suffix("").parts
        parts = parts[1:] if parts[0] == "src" else parts
        modules.append(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
    return modules + list(APART)


def home(module: str) -> Path:
    """The folder mutmut runs in for `module`."""
    return ROOT / f"mutants-{module.rsplit('.', 1)[1]}" if module in APART else ROOT


def prepare(module: str) -> Path:
    """`home(module)`, for a module run apart filled with a copy of the sources and tests and a configuration
    that mutates only that module."""
    where = home(module)
    if where != ROOT:
        where.mkdir(exist_ok=True)
        for name in ("src", "tests"):
            ignore = shutil.ignore_patterns("__pycache__")
            shutil.copytree(ROOT / name, where / name, dirs_exist_ok=True, ignore=ignore)
        text = (ROOT / "pyproject.toml").read_text()
        start = text.index("only_mutate = [")
        end = text.index("]", start) + 1
        (where / "pyproject.toml").write_text(f"{text[:start]}only_mutate = [{APART[module]!r}]{text[end:]}")
    (where / "mutants").mkdir(exist_ok=True)
    return where


def environment(module: str | None = None) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}  # mutmut puts mutants/src first itself
    if module in APART:
        env["NUMBA_DISABLE_JIT"] = "1"
    return env


def run_module(module: str, survivors: bool = False) -> None:
    """Run every mutant of `module` (mutant names are `module.x_function__mutmut_N`, or
    `module.xǁClassǁmethod__mutmut_N` for methods), or with `survivors` those not killed before."""
    names = [f"{module}.x*"]
    if survivors:
        names = [name for name, status in results(module).items() if status not in KILLED and not is_equivalent(name)]
        if not names:
            print(f"mutation: {module}: no survivors to run again", flush=True)
            return
    where = prepare(module)
    print(f"mutation: {module} ({len(names) if survivors else 'all'} mutants) ...", flush=True)
    t0 = time.monotonic()
    with open(where / "mutants" / f"run-{module}.log", "w") as log:
        code = subprocess.call(
            [mutmut(), "run", "--max-children", "1", *names],
            cwd=where,
            env=environment(module),
            stdout=log,
            stderr=log,
        )
    print(f"mutation: {module} done in {time.monotonic() - t0:.0f} s (exit {code})", flush=True)


def results(module: str) -> dict[str, str]:
    """mutant name -> status, for every mutant of `module` that mutmut knows."""
    where = home(module)
    if not (where / "mutants").is_dir():
        return {}
    out = subprocess.run(
        [mutmut(), "results", "--all", "true"], cwd=where, env=environment(module), capture_output=True, text=True
    ).stdout
    found = {}
    for line in out.splitlines():
        name, sep, status = line.strip().rpartition(": ")
        if sep and "__mutmut_" in name and module_of(name) == module:
            found[name] = status
    return found


def module_of(name: str) -> str:
    return name.split(".x", 1)[0] if ".x_" in name or ".xǁ" in name else name.rsplit(".", 1)[0]


def function_of(name: str) -> str:
    """`rearrange.path.x_replay__mutmut_3` -> `rearrange.path.replay`; methods as `Class.method`."""
    head, _, tail = name.rpartition("__mutmut_")
    module = module_of(name)
    local = head[len(module) + 1 :]
    local = local[2:] if local.startswith("x_") else local.lstrip("x")
    return f"{module}.{local.strip('ǁ').replace('ǁ', '.')}"


@functools.cache
def mutant_source(module: str) -> list[str]:
    """The lines of mutmut's copy of `module`, which holds every mutant as a function of its own."""
    relative = Path("src", *module.split("."))
    path = relative / "__init__.py" if (ROOT / relative).is_dir() else relative.with_suffix(".py")
    return (home(module) / "mutants" / path).read_text().splitlines()


@functools.cache
def _function_spans(module: str) -> dict[str, tuple[int, int]]:
    """Each top-level function and method of mutmut's copy of `module`: its first and last line (0-based,
    inclusive), from the syntax tree, so a multi-line string inside it does not end it early."""
    spans = {}
    for node in ast.walk(ast.parse("\n".join(mutant_source(module)))):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.end_lineno is not None:
            spans.setdefault(node.name, (node.lineno - 1, node.end_lineno - 1))
    return spans


def _function_block(module: str, name: str) -> list[str]:
    """The lines of function `name` in mutmut's copy of `module`, its name replaced by `NAME` so that two
    mutants of one function compare line by line."""
    span = _function_spans(module).get(name)
    if span is None:
        return []
    lines = mutant_source(module)[span[0] : span[1] + 1]
    return [lines[0].replace(f"def {name}(", "def NAME("), *lines[1:]]


def mutated_lines(name: str) -> list[str]:
    """The lines the mutant has that the original function has not, stripped."""
    module = module_of(name)
    local = name[len(module) + 1 :]
    original = local.rpartition("__mutmut_")[0] + "__mutmut_orig"
    added = difflib.ndiff(_function_block(module, original), _function_block(module, local))
    return [line[2:].strip() for line in added if line.startswith("+ ") and line[2:].strip()]


def load_equivalents() -> list[dict]:
    if not EQUIVALENTS.exists():
        return []
    entries = tomllib.loads(EQUIVALENTS.read_text()).get("equivalent", [])
    for e in entries:
        if not {"function", "line", "why"} <= set(e):
            sys.exit(f"{EQUIVALENTS}: every [[equivalent]] needs function, line and why: {e}")
    return entries


def is_equivalent(name: str) -> bool:
    """Whether the mutant is listed in scripts/mutation_equivalents.toml (by function and mutated line)."""
    listed = {re.sub(r"\s+", " ", e["line"]).strip() for e in load_equivalents() if e["function"] == function_of(name)}
    return bool(listed) and any(re.sub(r"\s+", " ", line) in listed for line in mutated_lines(name))


def summarise(statuses: dict[str, str], modules: list[str]) -> tuple[str, list[str]]:
    """The markdown table, and the survivors that are not listed as equivalent."""
    equivalents = load_equivalents()
    by_function = defaultdict(list)
    for e in equivalents:
        by_function[e["function"]].append(re.sub(r"\s+", " ", e["line"]).strip())
    counts: dict[str, Counter] = {m: Counter() for m in modules}
    open_survivors = []
    for name, status in sorted(statuses.items()):
        module = module_of(name)
        if module not in counts:
            continue
        c = counts[module]
        c["mutants"] += 1
        if status == "not checked":
            c["not checked"] += 1
        elif status in KILLED:
            c["killed"] += 1
        else:
            listed = by_function.get(function_of(name), [])
            lines = [re.sub(r"\s+", " ", line) for line in mutated_lines(name)] if listed else []
            if listed and any(line in listed for line in lines):
                c["equivalent"] += 1
            else:
                c["survived" if status == "survived" else "no tests" if status == "no tests" else "other"] += 1
                open_survivors.append(f"{name} ({status})")
    rows = [
        "| module | mutants | killed | equivalent | survived | no core test | not run | score |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    total = Counter()
    for module in modules:
        c = counts[module]
        total += c
        rows.append(_row(module, c))
    rows.append(_row("**all**", total))
    return "\n".join(rows) + "\n", open_survivors


def _row(label: str, c: Counter) -> str:
    judged = c["mutants"] - c["equivalent"] - c["not checked"]
    score = f"{100 * c['killed'] / judged:.1f}%" if judged else "n/a"
    return (
        f"| {label} | {c['mutants']} | {c['killed']} | {c['equivalent']} | {c['survived'] + c['other']} "
        f"| {c['no tests']} | {c['not checked']} | {score} |"
    )


def write_into(path: Path, table: str) -> None:
    text = path.read_text()
    if MARK_BEGIN not in text or MARK_END not in text:
        sys.exit(f"{path}: no {MARK_BEGIN} ... {MARK_END} block to write the summary into")
    head, rest = text.split(MARK_BEGIN, 1)
    _, tail = rest.split(MARK_END, 1)
    path.write_text(f"{head}{MARK_BEGIN}\n{table}{MARK_END}{tail}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("modules", nargs="*", help="dotted module names (default: all configured)")
    parser.add_argument("--fresh", action="store_true", help="forget earlier results (needed after source edits)")
    parser.add_argument("--report-only", action="store_true", help="summarise without running")
    parser.add_argument("--survivors", action="store_true", help="run only the mutants not killed last time")
    parser.add_argument("--write", type=Path, help="write the summary table into this markdown file")
    args = parser.parse_args(argv)
    modules = configured_modules()
    chosen = args.modules or modules
    unknown = [m for m in chosen if m not in modules]
    if unknown:
        parser.error(f"not configured in [tool.mutmut] only_mutate: {', '.join(unknown)}")
    if args.fresh:
        for where in {home(m) for m in chosen}:
            shutil.rmtree(where / "mutants" if where == ROOT else where, ignore_errors=True)
    (ROOT / "mutants").mkdir(exist_ok=True)
    if not args.report_only:
        for module in chosen:
            run_module(module, survivors=args.survivors)
    statuses: dict[str, str] = {}
    for module in modules:
        statuses |= results(module)
    table, survivors = summarise(statuses, modules)
    (ROOT / "mutants" / "summary.md").write_text(
        table + "\nSurvivors not listed as equivalent:\n\n" + "".join(f"- {s}\n" for s in survivors)
    )
    print(table)
    print(f"{len(survivors)} survivors not listed as equivalent (mutants/summary.md; `mutmut show NAME`)")
    if args.write:
        write_into(args.write, table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
