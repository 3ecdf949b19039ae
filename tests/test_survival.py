"""The report's survival statistics, pinned to values computed by hand on small databases of known runs:
Kaplan–Meier estimates and bands, log-rank chi-square, Fisher's exact test, Holm's adjustment, Wilson
intervals, the bootstrap interval of the median, the equivalence test (TOST) and the hypothesis verdicts.
Every expected number below is worked out in the test from the runs' times, not read from the code."""

from __future__ import annotations

import gzip
import math
import os
import shutil
from fractions import Fraction

import pytest

from conftest import run_cli
from rearrange.bench.spec import PlannerSpec, parse_planner_spec
from rearrange.bench.store import Status, Store

Z95 = 1.959963984540054  # the 97.5% point of the standard normal
Z90 = 1.6448536269514722  # the 95% point


def phi_sf(z: float) -> float:
    """1 - Phi(z) for the standard normal."""
    return 0.5 * math.erfc(z / math.sqrt(2))


def chi2_1_sf(x: float) -> float:
    """Survival function of chi-square with 1 degree of freedom: P(Z^2 > x) = erfc(sqrt(x / 2))."""
    return math.erfc(math.sqrt(x / 2))


def wilson(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval, written out (Wilson 1927)."""
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return centre - half, centre + half


def loglog_band(s: float, greenwood_sum: float) -> tuple[float, float]:
    """95% band of a Kaplan–Meier survival estimate s, log-log transform: s^exp(+-z * se) with
    se = sqrt(sum d / (n (n - d))) / |log s| (Kalbfleisch & Prentice); returned for success = 1 - s."""
    se = math.sqrt(greenwood_sum) / abs(math.log(s))
    low_s, high_s = s ** math.exp(Z95 * se), s ** math.exp(-Z95 * se)
    return 1 - high_s, 1 - low_s


def outcome(status: Status, plan_time: float | None) -> dict:
    solved = status == Status.EXACT_SOLUTION
    claimed = status in (Status.EXACT_SOLUTION, Status.ABORT)
    stats = None
    if plan_time is not None:
        stats = {"plan_time": plan_time, "iterations": 5, "nodes": 6, "random_actions": 1, "primitive_actions": 2}
        stats["ends_in_primitive"] = True
        if status == Status.ABORT:
            stats["verification"] = "object left the floor"
    return {
        "status": status,
        "solved": solved,
        "claimed": claimed,
        "stats": stats,
        "progress": [],
        "memory": 50.0,
        "wall_time": 1.0 if plan_time is None else plan_time + 0.5,
        "note": "path failed verification"
        if status == Status.ABORT
        else "worker killed by SIGKILL"
        if plan_time is None
        else None,
    }


def write_db(path, runs: dict[tuple[str, float, str], list[tuple[Status, float | None]]], groups: dict[str, str]):
    """Runs keyed by (scene, time limit, planner), with each scene's group."""
    with Store.open(path) as store:
        planners: dict[str, int] = {}
        for (scene, limit, planner), items in runs.items():
            if planner not in planners:
                planners[planner] = store.planner(planner, parse_planner_spec(planner).settings())
            setup = {
                "scene": scene,
                "tags": [groups[scene]],
                "group": groups[scene],
                "source": scene,
                "sha256": "0" * 64,
            }
            exp = store.experiment(scene, limit, 0, len(items), setup)
            for trial, (status, t) in enumerate(items):
                store.add_run(exp, planners[planner], scene, trial, 1000 + trial, outcome(status, t))


S, T, A, C = Status.EXACT_SOLUTION, Status.TIMEOUT, Status.ABORT, Status.CRASH


@pytest.fixture(scope="module")
def known(tmp_path_factory):
    """Easy group: krex-easy-1 (10 s limit) and krex-easy-2 (20 s limit), three planners of 5 runs each.

    hybrid:          solved at 2, 6, 12 s; failed verification at 3 s (unsolved: censored at 20);
                     not solved within krex-easy-1's 10 s (censored at 10).
    object-centric:  5 runs unsolved at 20 s.
    robot-centric:   solved at 4 s (krex-easy-1), 8 and 15 s; unsolved at 20 s; crashed (censored at 20).
    Difficult group: krex-difficult-1 (20 s), hybrid solved at 1, 2, ..., 11 s.
    """
    db = tmp_path_factory.mktemp("survival") / "known.db"
    runs = {
        ("krex-easy-2", 20.0, "hybrid"): [(S, 2.0), (S, 6.0), (S, 12.0), (A, 3.0)],
        ("krex-easy-1", 10.0, "hybrid"): [(T, 10.03)],
        ("krex-easy-2", 20.0, "object-centric"): [(T, 20.01)] * 5,
        ("krex-easy-1", 10.0, "robot-centric"): [(S, 4.0)],
        ("krex-easy-2", 20.0, "robot-centric"): [(S, 8.0), (S, 15.0), (T, 20.02), (C, None)],
        ("krex-difficult-1", 20.0, "hybrid"): [(S, float(t)) for t in range(1, 12)],
    }
    groups = {"krex-easy-1": "easy", "krex-easy-2": "easy", "krex-difficult-1": "difficult"}
    write_db(db, runs, groups)
    return db


def section(md: str, heading: str) -> str:
    """The text of one '## ' section."""
    start = md.index(f"## {heading}\n")
    end = md.find("\n## ", start + 1)
    return md[start : end if end >= 0 else None]


def table(text: str, first_header: str, column: str) -> dict[str, dict[str, str]]:
    """The first markdown table in `text` whose header has `column`, as {first cell: {header: cell}}."""
    lines = text.splitlines()
    for i, line in enumerate(lines):
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if line.startswith("|") and cells[0] == first_header and column in cells:
            rows = {}
            for row in lines[i + 2 :]:
                if not row.startswith("|"):
                    break
                values = [c.strip() for c in row.strip().strip("|").split("|")]
                rows[values[0]] = dict(zip(cells, values))
            return rows
    raise AssertionError(f"no table with {column!r}")


def pair_table(text: str) -> dict[tuple[str, str], dict[str, str]]:
    lines = text.splitlines()
    i = next(i for i, line in enumerate(lines) if "log-rank chi²" in line)
    cells = [c.strip() for c in lines[i].strip().strip("|").split("|")]
    out = {}
    for row in lines[i + 2 :]:
        if not row.startswith("|"):
            break
        values = dict(zip(cells, [c.strip() for c in row.strip().strip("|").split("|")]))
        out[(values["planner A"], values["planner B"])] = values
    return out


def band_cell(cell: str) -> tuple[float, float, float]:
    """'40.0% [11.8, 87.4]' -> (40.0, 11.8, 87.4)."""
    value, rest = cell.split("% [")
    low, high = rest.rstrip("]").split(", ")
    return float(value), float(low), float(high)


def close(text: str, expected: float, places: int) -> bool:
    return abs(float(text.replace("pp", "").replace("s", "")) - expected) <= 0.5 * 10**-places + 1e-9


@pytest.fixture(scope="module")
def report(known, tmp_path_factory):
    from rearrange.bench.report import write_report

    out = tmp_path_factory.mktemp("report")
    write_report(known, out)
    return out, (out / "report.md").read_text()


def test_kaplan_meier_by_time_matches_the_hand_computed_estimates_and_bands(report):
    out, md = report
    easy = table(section(md, "Easy scenes"), "planner", "t = 5 s")
    # hybrid, sorted: 2 solved (5 at risk), 6 solved (4), 10 censored, 12 solved (2 at risk), 20 censored;
    # the run that failed verification at 3 s is censored at 20 s, not a solution
    s2, s6, s12 = Fraction(4, 5), Fraction(4, 5) * Fraction(3, 4), Fraction(4, 5) * Fraction(3, 4) * Fraction(1, 2)
    g2 = Fraction(1, 5 * 4)  # Greenwood terms d / (n (n - d))
    g6 = g2 + Fraction(1, 4 * 3)
    g12 = g6 + Fraction(1, 2 * 1)
    expected_hybrid = {5: (s2, g2), 10: (s6, g6), 15: (s12, g12), 20: (s12, g12)}
    # robot-centric: 4 solved (5 at risk), 8 solved (4), 15 solved (3), 20 and 20 censored (the crash among them)
    r4, r8 = Fraction(4, 5), Fraction(3, 5)
    r15 = r8 * Fraction(2, 3)
    expected_robot = {5: (r4, g2), 10: (r8, g6), 15: (r15, g6 + Fraction(1, 3 * 2)), 20: (r15, g6 + Fraction(1, 6))}
    for planner, expected in (("hybrid", expected_hybrid), ("robot-centric", expected_robot)):
        for t, (s, g) in expected.items():
            value, low, high = band_cell(easy[planner][f"t = {t} s"])
            want_low, want_high = loglog_band(float(s), float(g))
            assert abs(value - 100 * (1 - float(s))) < 0.051, (planner, t)
            assert abs(low - 100 * want_low) < 0.051 and abs(high - 100 * want_high) < 0.051, (planner, t)
    assert easy["hybrid"]["t = 5 s"].startswith("20.0%")  # counting the failed path as solved would give 40%
    assert easy["object-centric"]["t = 20 s"] == "0.0% [0.0, 0.0]"
    csv_rows = (out / "km_easy.csv").read_text().splitlines()
    assert csv_rows[0] == "planner,time,success,low,high"
    assert "hybrid,12,0.700000," in "\n".join(csv_rows)
    for name in ("km_easy.png", "km_difficult.png", "success_easy.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and f"]({name})" in md


def test_success_at_the_limit_wilson_intervals_and_medians(report):
    _, md = report
    easy = table(section(md, "Easy scenes"), "planner", "95% CI (Wilson)")
    assert easy["hybrid"]["success at 20 s"] == "60.0% (3/5)"  # the failed verification is not a success
    assert easy["robot-centric"]["success at 20 s"] == "60.0% (3/5)"
    assert easy["object-centric"]["success at 20 s"] == "0.0% (0/5)"
    for planner, k in (("hybrid", 3), ("object-centric", 0)):
        low, high = wilson(k, 5)
        assert easy[planner]["95% CI (Wilson)"] == f"{100 * low:.1f}–{100 * high:.1f}%"
    assert easy["hybrid"]["95% CI (Wilson)"] == "23.1–88.2%"  # 3/5 worked on paper: 0.5565 -+ 0.3258
    # Kaplan–Meier medians: hybrid's survival 0.8, 0.6, 0.3 first reaches 1/2 at 12 s; robot-centric's
    # 0.8, 0.6, 0.4 at 15 s; object-centric never
    assert easy["hybrid"]["median time [95% bootstrap CI]"].startswith("12.00 s [")
    assert easy["robot-centric"]["median time [95% bootstrap CI]"].startswith("15.00 s [")
    assert easy["object-centric"]["median time [95% bootstrap CI]"].startswith("not reached (> 20 s)")

    # 11 runs solved at 1..11 s: the median of a resample is its 6th smallest, so P(median <= j s) =
    # P(Binomial(11, j/11) >= 6). The 2.5% and 97.5% points of that exact bootstrap distribution:
    def p_at_most(j):
        return sum(math.comb(11, i) * (j / 11) ** i * (1 - j / 11) ** (11 - i) for i in range(6, 12))

    assert p_at_most(2) < 0.02 and p_at_most(3) > 0.03  # lower bound 3 s, far from the Monte Carlo edge
    assert p_at_most(8) < 0.97 and p_at_most(9) > 0.98  # upper bound 9 s
    difficult = table(section(md, "Difficult scenes"), "planner", "95% CI (Wilson)")
    assert difficult["hybrid"]["median time [95% bootstrap CI]"] == "6.00 s [3.00 s, 9.00 s]"


def test_log_rank_fisher_holm_and_tost_match_hand_computations(report):
    _, md = report
    pairs = pair_table(section(md, "Easy scenes"))
    # Log-rank (Mantel 1966; the per-time expected count E = N_a d / N and variance
    # V = E (N - d) / N (N - N_a) / (N - 1), as in Klein & Moeschberger, Survival Analysis, section 7.3).
    # hybrid vs robot-centric, at each solution time: (time, at risk hybrid, at risk total, hybrid solved)
    events = [(2, 5, 10, 1), (4, 4, 9, 0), (6, 4, 8, 1), (8, 3, 7, 0), (12, 2, 5, 1), (15, 1, 4, 0)]
    e = sum(Fraction(na, n) for _, na, n, _ in events)
    v = sum(Fraction(na, n) * Fraction(n - 1, n) * Fraction(n - na, n - 1) for _, na, n, _ in events)
    o = sum(d for *_, d in events)
    chi_hr = float((o - e) ** 2 / v)
    assert abs(chi_hr - 0.1603) < 1e-3  # O = 3, E = 2.5230, V = 1.4193
    # hybrid vs object-centric (which never solves): solutions at 2 (5 of 10 at risk), 6 (4 of 9), 12 (2 of 7)
    events = [(5, 10), (4, 9), (2, 7)]
    e = sum(Fraction(na, n) for na, n in events)
    v = sum(Fraction(na, n) * Fraction(n - 1, n) * Fraction(n - na, n - 1) for na, n in events)
    chi_ho = float((3 - e) ** 2 / v)
    # robot-centric vs object-centric: solutions at 4 (5 of 10), 8 (4 of 9), 15 (3 of 8)
    events = [(5, 10), (4, 9), (3, 8)]
    e = sum(Fraction(na, n) for na, n in events)
    v = sum(Fraction(na, n) * Fraction(n - 1, n) * Fraction(n - na, n - 1) for na, n in events)
    chi_or = float((3 - e) ** 2 / v)
    assert abs(chi_ho - 4.468) < 1e-3 and abs(chi_or - 3.862) < 1e-3
    p = {("hybrid", "object-centric"): chi_ho, ("hybrid", "robot-centric"): chi_hr}
    p[("object-centric", "robot-centric")] = chi_or
    for key, chi in p.items():
        assert close(pairs[key]["log-rank chi²"], chi, 3), key
        assert close(pairs[key]["log-rank p"], chi2_1_sf(chi), 4), key
    # Holm over the three: sorted p 0.0345 (x3), 0.0494 (x2), 0.689 (x1), kept monotone
    p_ho, p_or, p_hr = chi2_1_sf(chi_ho), chi2_1_sf(chi_or), chi2_1_sf(chi_hr)
    assert p_ho < p_or < p_hr
    holm_ho = 3 * p_ho
    holm_or = max(holm_ho, 2 * p_or)
    holm_hr = max(holm_or, p_hr)
    assert holm_or == holm_ho  # the step-down's running maximum is exercised
    assert close(pairs[("hybrid", "object-centric")]["log-rank p (Holm)"], holm_ho, 4)
    assert close(pairs[("object-centric", "robot-centric")]["log-rank p (Holm)"], holm_or, 4)
    assert close(pairs[("hybrid", "robot-centric")]["log-rank p (Holm)"], holm_hr, 4)
    assert all(pairs[k]["solves sooner (log-rank)"] == "no difference shown" for k in pairs)  # none below 0.05
    # Fisher, 3/5 vs 0/5: the hypergeometric table of solved-in-A given 3 solved of 10 has probabilities
    # 10, 50, 50, 10 (/120); two-sided p sums those no larger than the observed 10/120: 20/120
    assert pairs[("hybrid", "object-centric")]["Fisher p"] == "0.1667"
    assert pairs[("object-centric", "robot-centric")]["Fisher p"] == "0.1667"
    assert pairs[("hybrid", "robot-centric")]["Fisher p"] == "1.0000"
    # Holm: 3 x 1/6 = 0.5, max(0.5, 2 x 1/6) = 0.5, max(0.5, 1) = 1
    assert [pairs[k]["Fisher p (Holm)"] for k in p] == ["0.5000", "1.0000", "0.5000"]
    # TOST, margin 10 pp, Agresti–Caffo: hybrid 3/5 vs robot-centric 3/5 -> 4/7 vs 4/7, difference 0,
    # se = sqrt(2 (4/7)(3/7) / 7); p = 1 - Phi(0.1 / se)
    se = math.sqrt(2 * (4 / 7) * (3 / 7) / 7)
    assert close(pairs[("hybrid", "robot-centric")]["TOST p"], phi_sf(0.1 / se), 4)
    assert pairs[("hybrid", "robot-centric")]["90% CI of A - B (adjusted)"] == (
        f"[{-100 * Z90 * se:+.1f}, {100 * Z90 * se:+.1f}] pp"
    )
    assert pairs[("hybrid", "robot-centric")]["equivalent"] == "not shown"
    # hybrid 3/5 vs object-centric 0/5 -> 4/7 vs 1/7: difference 3/7, se = sqrt((12 + 6) / 343);
    # the binding one-sided test is H0: difference >= 0.1, p = 1 - Phi((0.1 - 3/7) / se)
    se = math.sqrt(18 / 343)
    assert close(pairs[("hybrid", "object-centric")]["TOST p"], phi_sf((0.1 - 3 / 7) / se), 4)
    assert pairs[("hybrid", "object-centric")]["success A - B"] == "+60.0 pp"


def test_gzip_compressed_database_gives_the_same_report(known, report, tmp_path, capsys):
    _, md = report
    gz = tmp_path / "known.db.gz"
    with open(known, "rb") as src, gzip.open(gz, "wb") as dst:
        shutil.copyfileobj(src, dst)
    code, _, err = run_cli(capsys, "report", str(gz), "--out", str(tmp_path / "r"))
    assert code == 0, err
    again = (tmp_path / "r" / "report.md").read_text()
    assert again.replace("known.db.gz", "known.db") == md  # the same numbers, the report names the .gz
    assert sorted(os.listdir(tmp_path)) == ["known.db.gz", "r"]
    bad = tmp_path / "broken.db.gz"
    bad.write_bytes(gz.read_bytes()[: len(gz.read_bytes()) // 2])
    code, _, err = run_cli(capsys, "report", str(bad), "--out", str(tmp_path / "r2"))
    assert code == 2 and str(bad) in err and len(err.strip().splitlines()) == 1 and not (tmp_path / "r2").exists()
    text = tmp_path / "text.db.gz"
    with gzip.open(text, "wt") as f:
        f.write("not a database\n")
    code, _, err = run_cli(capsys, "report", str(text), "--out", str(tmp_path / "r3"))
    assert code == 2 and f"{text}: not an SQLite database" in err


def hypothesis_db(path, easy: dict[str, tuple[int, int]]):
    """Easy runs per planner (solved, total): the solved ones at 0.5, 1.0, ... s for hybrid and object-centric,
    at 10, 10.5, ... s for robot-centric; the rest unsolved at the 60 s limit."""
    runs = {}
    for planner, (k, n) in easy.items():
        start = 10.0 if planner == "robot-centric" else 0.5
        runs[("krex-easy-1", 60.0, planner)] = [(S, start + 0.5 * i) for i in range(k)] + [(T, 60.02)] * (n - k)
    write_db(path, runs, {"krex-easy-1": "easy"})


def test_h1_verdict_needs_the_equivalence_test_and_the_margin_is_stated(tmp_path, capsys):
    db = tmp_path / "h1.db"
    hypothesis_db(db, {"hybrid": (50, 50), "object-centric": (49, 50), "robot-centric": (30, 50)})
    assert run_cli(capsys, "report", str(db), "--out", str(tmp_path / "r"))[0] == 0
    md = (tmp_path / "r" / "report.md").read_text()
    h = section(md, "The paper's hypotheses")
    # 50/50 vs 49/50 -> 51/52 vs 50/52: difference 1/52, se = sqrt((51 + 100) / 52^3)
    se = math.sqrt(151 / 52**3)
    p = phi_sf((0.1 - 1 / 52) / se)
    assert abs(p - 0.00686) < 1e-4
    assert f"TOST p = {p:.4f}" in h and "**H1** (easy scenes" in h and "**supported**" in h
    assert "margin ±10 percentage points" in md
    # with a 1 pp margin the same runs are not shown equivalent, so H1 is only partly supported
    assert run_cli(capsys, "report", str(db), "--out", str(tmp_path / "r1"), "--margin", "1")[0] == 0
    md1 = (tmp_path / "r1" / "report.md").read_text()
    p1 = phi_sf((0.01 - 1 / 52) / se)
    assert f"TOST p = {p1:.4f}" in md1 and "**partly supported**" in md1 and "margin ±1 percentage points" in md1
    # a large p-value from ANOVA/Tukey or Fisher is never read as "as good as": 9/10 vs 10/10 with a 10 pp
    # margin has Fisher p = 1 but is not shown equivalent
    db2 = tmp_path / "h1small.db"
    hypothesis_db(db2, {"hybrid": (10, 10), "object-centric": (9, 10), "robot-centric": (2, 10)})
    assert run_cli(capsys, "report", str(db2), "--out", str(tmp_path / "r2"))[0] == 0
    md2 = (tmp_path / "r2" / "report.md").read_text()
    pairs = pair_table(section(md2, "Easy scenes"))
    assert pairs[("hybrid", "object-centric")]["Fisher p"] == "1.0000"
    assert pairs[("hybrid", "object-centric")]["equivalent"] == "not shown"
    assert "as good as object-centric on success at the limit (within ±10 pp): not shown" in md2


def test_p_rand_study_gets_its_table_and_figure(tmp_path, capsys, monkeypatch):
    from rearrange.bench import report_studies

    drawn = {}

    def keep(fig, path):
        drawn[path.name] = fig
        save(fig, path)

    save = report_studies.save_figure
    monkeypatch.setattr(report_studies, "save_figure", keep)
    db = tmp_path / "prand.db"
    runs = {}
    for value, k in ((0.0, 1), (0.25, 3), (1.0, 0)):
        name = PlannerSpec("hybrid", (("p_rand", value),)).name
        runs[("p-rand/krex-easy-1", 30.0, name)] = [(S, 1.0 + i) for i in range(k)] + [(T, 30.01)] * (4 - k)
    write_db(db, runs, {"p-rand/krex-easy-1": "easy"})
    assert run_cli(capsys, "report", str(db), "--out", str(tmp_path / "r"))[0] == 0
    md = (tmp_path / "r" / "report.md").read_text()
    rows = table(section(md, "Success against p_rand"), "scene (time limit)", "p_rand = 0.25")
    assert rows["p-rand/krex-easy-1 (30 s)"] == {
        "scene (time limit)": "p-rand/krex-easy-1 (30 s)",
        "p_rand = 0": "1/4",
        "p_rand = 0.25": "3/4",
        "p_rand = 1": "0/4",
    }
    assert (tmp_path / "r" / "p_rand.png").read_bytes()[:4] == b"\x89PNG"
    # the figure: success rates in percent at each p_rand, with 95% Wilson intervals as error bars
    (bars,) = drawn["p_rand.png"].axes[0].containers
    line, _, (segments,) = bars
    assert list(line.get_xdata()) == [0.0, 0.25, 1.0]
    assert list(line.get_ydata()) == pytest.approx([25.0, 75.0, 0.0])
    assert drawn["p_rand.png"].axes[0].get_legend_handles_labels()[1] == ["p-rand/krex-easy-1"]
    for (value, k), ((x0, y0), (x1, y1)) in zip(((0.0, 1), (0.25, 3), (1.0, 0)), segments.get_segments()):
        low, high = wilson(k, 4)
        assert x0 == x1 == value and (y0, y1) == pytest.approx((100 * low, 100 * high))


def test_our_planners_against_the_best_ompl_baseline_per_scene(tmp_path, capsys):
    # krex-easy-1: hybrid's median 2 s, ompl-rrt's 20 s, ompl-kpiece solves none: the best is rrt, ratio 0.1.
    # krex-easy-2: hybrid solves none in 60 s, rrt's median 6 s (kpiece's 1 of 3 is no median): above 60 / 6.
    # krex-easy-3: hybrid's median 2 s, no baseline reaches its median: the ratio is below 2 / 60.
    # krex-difficult-1: no planner solves: no ratio.
    # krex-difficult-2: hybrid's median 3 s against rrt's 6 s: sooner, not five times (0.5).
    # krex-difficult-3: hybrid's median 9 s against rrt's 6 s: slower (1.5).
    # krex-clear-1, first by name: only hybrid ran there, so it has no row and the scenes after it still do.
    db = tmp_path / "ompl.db"
    never = [(T, 60.01)] * 3
    runs = {
        ("krex-easy-1", 60.0, "hybrid"): [(S, 1.0), (S, 2.0), (S, 3.0)],
        ("krex-easy-1", 60.0, "ompl-rrt"): [(S, 10.0), (S, 20.0), (S, 30.0)],
        ("krex-easy-1", 60.0, "ompl-kpiece"): never,
        ("krex-easy-2", 60.0, "hybrid"): never,
        ("krex-easy-2", 60.0, "ompl-rrt"): [(S, 5.0), (S, 6.0), (S, 7.0)],
        ("krex-easy-2", 60.0, "ompl-kpiece"): [(S, 9.0), (T, 60.01), (T, 60.01)],
        ("krex-easy-3", 60.0, "hybrid"): [(S, 2.0), (S, 1.0), (S, 3.0)],
        ("krex-easy-3", 60.0, "ompl-rrt"): [(S, 4.0), (T, 60.01), (T, 60.01)],
        ("krex-easy-3", 60.0, "ompl-kpiece"): never,
        ("krex-difficult-1", 60.0, "hybrid"): never,
        ("krex-difficult-1", 60.0, "ompl-rrt"): never,
        ("krex-difficult-2", 60.0, "hybrid"): [(S, 2.0), (S, 3.0), (S, 4.0)],
        ("krex-difficult-2", 60.0, "ompl-rrt"): [(S, 5.0), (S, 6.0), (S, 7.0)],
        ("krex-difficult-3", 60.0, "hybrid"): [(S, 8.0), (S, 9.0), (S, 10.0)],
        ("krex-difficult-3", 60.0, "ompl-rrt"): [(S, 5.0), (S, 6.0), (S, 7.0)],
        ("krex-clear-1", 60.0, "hybrid"): [(S, 1.0)],
    }
    groups = {f"krex-easy-{i}": "easy" for i in (1, 2, 3)} | {f"krex-difficult-{i}": "difficult" for i in (1, 2, 3)}
    write_db(db, runs, groups | {"krex-clear-1": "easy"})
    assert run_cli(capsys, "report", str(db), "--out", str(tmp_path / "r"))[0] == 0
    text = section((tmp_path / "r" / "report.md").read_text(), "Against OMPL's planners")
    rows = table(text, "scene", "ratio")
    assert rows["krex-easy-1"]["best baseline"] == "ompl-rrt" and rows["krex-easy-1"]["its median"] == "20.00 s"
    assert rows["krex-easy-1"]["median"] == "2.00 s" and rows["krex-easy-1"]["ratio"] == "0.1"
    assert rows["krex-easy-2"]["median"] == "> 60 s" and rows["krex-easy-2"]["ratio"] == "> 10"
    assert rows["krex-easy-3"]["best baseline"] == "none reached its median"
    assert rows["krex-easy-3"]["ratio"] == "< 0.0333"
    # krex-difficult-1: neither median is reached, so there is no ratio, and the scene counts as not sooner
    assert rows["krex-difficult-1"]["best baseline"] == "none reached its median"
    assert rows["krex-difficult-1"]["ratio"] == "—"
    assert rows["krex-difficult-2"]["ratio"] == "0.5" and rows["krex-difficult-3"]["ratio"] == "1.5"
    assert "krex-clear-1" not in rows
    # below 1 on krex-easy-1, krex-easy-3 and krex-difficult-2; at most 0.2 on the two krex-easy ones
    assert "- hybrid: sooner than every baseline on 3 of 6 scenes, five times sooner or more on 2." in text
    # without a baseline among the runs there is no such section
    db2 = tmp_path / "ours.db"
    write_db(db2, {("krex-easy-1", 60.0, "hybrid"): [(S, 1.0)]}, {"krex-easy-1": "easy"})
    assert run_cli(capsys, "report", str(db2), "--out", str(tmp_path / "r2"))[0] == 0
    assert "## Against OMPL's planners" not in (tmp_path / "r2" / "report.md").read_text()


def p_rand_test_rows(text: str, scene: str | None = None) -> dict[str, dict[str, str]]:
    """The rows of the first table of tests against the best in `text` (of one scene if given), by p_rand
    as shown."""
    lines = text.splitlines()
    i = next(i for i, line in enumerate(lines) if "Fisher p against the best (Holm)" in line)
    header = [c.strip() for c in lines[i].strip("|").split("|")]
    rows = {}
    for line in lines[i + 2 :]:
        if not line.startswith("|"):
            break
        row = dict(zip(header, [c.strip() for c in line.strip("|").split("|")]))
        if scene is None or row["scene"] == scene:
            rows[row["p_rand"]] = row
    return rows


def p_rand_report_rows(tmp_path, capsys, outcomes: dict) -> dict[str, dict[str, str]]:
    """The report's tests against the best of hybrid runs by p_rand value on one scene at a 30 s limit."""
    db = tmp_path / "prand.db"
    runs = {("p-rand/krex-easy-1", 30.0, PlannerSpec("hybrid", (("p_rand", v),)).name): o for v, o in outcomes.items()}
    write_db(db, runs, {"p-rand/krex-easy-1": "easy"})
    assert run_cli(capsys, "report", str(db), "--out", str(tmp_path / "r"))[0] == 0
    return p_rand_test_rows(section((tmp_path / "r" / "report.md").read_text(), "Success against p_rand"))


def test_each_p_rand_value_is_tested_against_the_scenes_best_with_holms_adjustment(tmp_path, capsys):
    """p_rand 0.25 solves 4/4 at 1, 2, 3, 4 s; p_rand 0 solves 1/4 (at 1 s); p_rand 1 none of 4, at a 30 s limit.
    The best is 0.25; Fisher's p and the log-rank statistic of every pair, worked out below, are
    Holm-adjusted over the three pairs."""
    outcomes = {
        0.25: [(S, 1.0), (S, 2.0), (S, 3.0), (S, 4.0)],
        0.0: [(S, 1.0)] + [(T, 30.01)] * 3,
        1.0: [(T, 30.01)] * 4,
    }
    rows = p_rand_report_rows(tmp_path, capsys, outcomes)
    assert rows["0.25"]["solved"] == "4/4" and rows["0.25"]["against the best"] == "the best"
    # Fisher, two-sided, from the hypergeometric law of 5 solved runs among 8, 4 of them in each sample:
    # 4/4 against 1/4 sums P(4) = P(1) = 5/70; 4/4 against 0/4 sums P(4) = P(0) = 1/70
    fisher_0, fisher_1 = 10 / 70, 2 / 70
    # 1/4 against 0/4, the third pair: P(1) = P(0) = 35/70, so p = 1; log-rank: one solution at t = 1 with
    # 4 and 4 at risk, E = 1/2, V = 1/4, chi² = 1
    fisher_01, lr_01 = 1.0, chi2_1_sf(1.0)
    # log-rank of 0.25 against 1: one solution at each of t = 1..4, with 4, 3, 2, 1 of 0.25's runs and all 4
    # of 1's at risk: E = sum n1 / n, V = sum n1 n2 / n^2 (d = 1)
    at_risk = [(4, 4), (3, 4), (2, 4), (1, 4)]
    e = sum(a / (a + b) for a, b in at_risk)
    v = sum(a * b / (a + b) ** 2 for a, b in at_risk)
    lr_1 = chi2_1_sf((4 - e) ** 2 / v)
    # against 0: at t = 1 one solution in each (d = 2 of n = 8), then one of 0.25's at t = 2, 3, 4 with 3 of
    # 0's at risk
    e0 = 2 * 4 / 8 + sum(a / (a + 3) for a in (3, 2, 1))
    v0 = 4 * 4 * 2 * 6 / (64 * 7) + sum(a * 3 / (a + 3) ** 2 for a in (3, 2, 1))
    lr_0 = chi2_1_sf((4 - e0) ** 2 / v0)
    # Holm over the three pairs, each p ordered smallest first: times 3, 2, 1, never below the one before
    assert fisher_1 < fisher_0 < fisher_01 and lr_1 < lr_0 < lr_01
    assert close(rows["1"]["Fisher p against the best (Holm)"], 3 * fisher_1, 4)
    assert close(rows["0"]["Fisher p against the best (Holm)"], max(3 * fisher_1, 2 * fisher_0), 4)
    assert close(rows["1"]["log-rank p against the best (Holm)"], 3 * lr_1, 4)
    assert close(rows["0"]["log-rank p against the best (Holm)"], max(3 * lr_1, 2 * lr_0), 4)
    # 3 lr_1 = 0.020 separates p_rand 1 (slower, though Fisher's 0.086 does not say fewer); 0 is not separated
    assert rows["1"]["against the best"] == "slower"
    assert rows["0"]["against the best"] == "not separated"


def test_among_p_rand_values_that_solve_as_many_runs_the_sooner_one_is_the_best(tmp_path, capsys):
    """p_rand 0.1 and 0.5 both solve 8/8, 0.5 at 1..8 s and 0.1 at 11..18 s; p_rand 0.9 solves 1 of 8 (at
    29 s), 0 and 1 none of 8 at a 30 s limit (between those two there is no log-rank test). The best is 0.5
    (the tie on success broken by time), though 0.1 comes first."""
    outcomes = {
        0.0: [(T, 30.01)] * 8,
        0.1: [(S, 11.0 + i) for i in range(8)],
        0.5: [(S, 1.0 + i) for i in range(8)],
        0.9: [(S, 29.0)] + [(T, 30.01)] * 7,
        1.0: [(T, 30.01)] * 8,
    }
    rows = p_rand_report_rows(tmp_path, capsys, outcomes)
    assert rows["0.5"]["against the best"] == "the best"
    best = rows["0.5"]
    assert best["Fisher p against the best (Holm)"] == best["log-rank p against the best (Holm)"] == "–"
    # 0.1 against 0.5: Fisher p = 1 (8/8 each), so never "fewer"; log-rank: all of 0.5's solutions come
    # first, with 8 - i of its runs and all 8 of 0.1's at risk at its i-th, and none of it at risk after
    e = sum((8 - i) / (16 - i) for i in range(8))
    v = sum((8 - i) * 8 / (16 - i) ** 2 for i in range(8))
    assert chi2_1_sf((8 - e) ** 2 / v) * 10 < 0.05  # below alpha even times the ten pairs of Holm's worst case
    assert rows["0.1"]["Fisher p against the best (Holm)"] == "1.0000"
    assert rows["0.1"]["against the best"] == "slower"
    # 0 and 1 against 0.5: 0/8 against 8/8, Fisher p = 2 / C(16, 8), and their runs never solve
    assert 10 * 2 / math.comb(16, 8) < 0.05
    assert rows["0"]["against the best"] == rows["1"]["against the best"] == "fewer solved and slower"
    # 0.9 against 0.5: 1/8 against 8/8; of the tables with 9 solved runs among 16, this one and its mirror
    # (8/8 against 1/8) are the least likely, C(8, 1) / C(16, 9) each; its one solution comes after all of
    # 0.5's, so the log-rank statistic is the one worked out for 0.1 above
    assert 10 * 2 * math.comb(8, 1) / math.comb(16, 9) < 0.05
    assert rows["0.9"]["solved"] == "1/8" and rows["0.9"]["against the best"] == "fewer solved and slower"


def test_p_rand_values_are_compared_only_among_hybrid_planners_alike_in_every_other_option(
    tmp_path, capsys, monkeypatch
):
    """Two families, k = 5 with the paper's preset and the defaults, each with p_rand 0 and 1 and opposite
    outcomes on krex-easy-1; a hybrid with an unmatched k and a robot-centric planner belong to neither."""
    db = tmp_path / "prand.db"
    solved, unsolved = [(S, 1.0), (S, 2.0)], [(T, 30.01)] * 2

    def spec(p_rand, *extra):
        return PlannerSpec("hybrid", (("p_rand", p_rand), *extra)).name

    k5 = (("k", 5), ("preset", "paper"))
    runs = {
        ("p-rand/krex-easy-1", 30.0, spec(0.0, *k5)): solved,
        ("p-rand/krex-easy-1", 30.0, spec(1.0, *k5)): unsolved,
        ("p-rand/krex-easy-1", 30.0, spec(0.0)): unsolved,
        ("p-rand/krex-easy-1", 30.0, spec(1.0)): solved,
        ("p-rand/krex-easy-1", 30.0, spec(0.5, ("k", 10))): solved,
        ("p-rand/krex-easy-1", 30.0, "robot-centric"): solved,
        ("p-rand/krex-easy-2", 30.0, spec(0.0, *k5)): solved,  # p_rand 1 of this family has no runs here
    }
    write_db(db, runs, {"p-rand/krex-easy-1": "easy", "p-rand/krex-easy-2": "easy"})
    from rearrange.bench import report_studies

    drawn = []
    monkeypatch.setattr(report_studies, "save_figure", lambda fig, path: drawn.append(fig))
    assert run_cli(capsys, "report", str(db), "--out", str(tmp_path / "r"))[0] == 0
    # one figure, each curve labelled with its scene and, as there are two families, its family
    (fig,) = drawn
    assert fig.axes[0].get_legend_handles_labels()[1] == [
        "p-rand/krex-easy-1 (k=5, preset=paper)",
        "p-rand/krex-easy-2 (k=5, preset=paper)",
        "p-rand/krex-easy-1 (defaults otherwise)",
    ]
    text = section((tmp_path / "r" / "report.md").read_text(), "Success against p_rand")
    _, first, second = text.split("Hybrid planner (")
    assert first.startswith("k=5, preset=paper)") and second.startswith("defaults otherwise)")
    for family, (at_0, at_1) in ((first, ("2/2", "0/2")), (second, ("0/2", "2/2"))):
        row = table(family, "scene (time limit)", "p_rand = 0")["p-rand/krex-easy-1 (30 s)"]
        assert row == {"scene (time limit)": "p-rand/krex-easy-1 (30 s)", "p_rand = 0": at_0, "p_rand = 1": at_1}
    row = table(first, "scene (time limit)", "p_rand = 0")["p-rand/krex-easy-2 (30 s)"]
    assert row["p_rand = 0"] == "2/2" and row["p_rand = 1"] == "–"
    # two values are enough for the tests against the best; a scene with one value has none
    tests = p_rand_test_rows(second, "p-rand/krex-easy-1")
    assert tests["1"]["against the best"] == "the best" and tests["0"]["solved"] == "0/2"
    assert p_rand_test_rows(first, "p-rand/krex-easy-2") == {}


def test_two_databases_are_reported_as_one_and_their_planners_compared(capsys, tmp_path):
    """The known runs split into two databases by planner (one of them compressed), hybrid in one and
    robot-centric in the other: the report compares the two across databases with the numbers worked out
    by hand above."""

    hybrid_runs = {
        ("krex-easy-2", 20.0, "hybrid"): [(S, 2.0), (S, 6.0), (S, 12.0), (A, 3.0)],
        ("krex-easy-1", 10.0, "hybrid"): [(T, 10.03)],
    }
    robot_runs = {
        ("krex-easy-1", 10.0, "robot-centric"): [(S, 4.0)],
        ("krex-easy-2", 20.0, "robot-centric"): [(S, 8.0), (S, 15.0), (T, 20.02), (C, None)],
    }
    groups = {"krex-easy-1": "easy", "krex-easy-2": "easy"}
    first, second = tmp_path / "ours.db", tmp_path / "theirs.db"
    write_db(first, hybrid_runs, groups)
    write_db(second, robot_runs, groups)
    with open(second, "rb") as src, gzip.open(tmp_path / "theirs.db.gz", "wb") as dst:
        shutil.copyfileobj(src, dst)
    out = tmp_path / "report"
    code, _, err = run_cli(capsys, "report", str(first), str(tmp_path / "theirs.db.gz"), "--out", str(out))
    assert code == 0, err
    md = (out / "report.md").read_text()
    assert md.startswith("# Benchmark report: ours.db + theirs.db.gz\n")
    assert "10 runs of 2 planners" in md
    easy = table(section(md, "Easy scenes"), "planner", "95% CI (Wilson)")
    assert easy["hybrid"]["success at 20 s"] == "60.0% (3/5)"
    assert easy["robot-centric"]["success at 20 s"] == "60.0% (3/5)"
    pairs = pair_table(section(md, "Easy scenes"))
    (key,) = pairs
    assert key == ("hybrid", "robot-centric")
    # the log-rank statistic of these two planners, worked out in the test above: O = 3, E = 2.5230, V = 1.4193
    assert close(pairs[key]["log-rank chi²"], 0.1603, 3)
    assert close(pairs[key]["log-rank p"], chi2_1_sf(0.1603), 3)


def test_a_run_in_two_of_the_databases_is_refused_not_counted_twice(capsys, known, tmp_path):
    copy = tmp_path / "copy.db"
    shutil.copyfile(known, copy)
    code, _, err = run_cli(capsys, "report", str(known), str(copy), "--out", str(tmp_path / "out"))
    assert code == 2
    assert f"{copy}: the run of " in err and f"is in {known} too" in err and "\n" not in err.strip()
    assert not (tmp_path / "out").exists()


def test_a_report_of_several_databases_names_the_one_without_runs(capsys, known, tmp_path):
    empty = tmp_path / "empty.db"
    with Store.open(empty):
        pass
    code, _, err = run_cli(capsys, "report", str(known), str(empty), "--out", str(tmp_path / "out"))
    assert code == 2
    assert f"{empty}: no runs" in err and "\n" not in err.strip()
    assert not (tmp_path / "out").exists()
