"""The paper's Section 5 on the JARI crash tests: writes docs/sensitivity.md.

    python -m tools.studies.reproduce_section5 [--cases jari1,jari4,jari5] [--out out/section5]
                                       [--doc docs/sensitivity.md] [--seed 0] [--workers N]

Every number of the document comes from a ``crashrecon`` command that a user
could type, printed in the document:

1. ``crashrecon identify`` finds the reference solution of each case
   (default options, the scenario's bounds);
2. ``crashrecon sensitivity --from`` that result gives Tables 4 (CG x), 5 (CG
   y) and 7 (yaw inertia): the reference conditions re-run with one mass
   property of one vehicle changed (A for JARI 1 and 4, B for JARI 5, as in the
   paper), the cost of eq. (6) over the reference cost;
3. ``crashrecon sensitivity --reidentify`` gives Tables 6 (JARI 4, 100 mm CG
   shifts of A) and 8 (JARI 4, +10 % yaw inertia of A);
4. ``--phase post`` runs show what a crashed-vehicle estimate (the paper's
   Section 5.1 orders of magnitude) does when only the run-out sees it.

The paper's Tables 4-8 are transcribed below (PAPER_*), with how the text
copy's lost minus signs were read.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import io
import json
import math
import os
import statistics
import subprocess
import time
from pathlib import Path

from crashrecon.sim.scenario import Scenario, ScenarioError, load_scenario, parse_scenario
from crashrecon.tools.cli import main as crashrecon
from crashrecon.tools.output import write_atomic

CASES = ("jari1", "jari4", "jari5")
TITLES = {"jari1": "JARI 1", "jari4": "JARI 4", "jari5": "JARI 5"}
STUDIED = {"jari1": "A", "jari4": "A", "jari5": "B"}  # paper Section 5.2: the vehicle varied

# ---- the paper's numbers ----------------------------------------------------------------------
# Tables 4, 5, 7: cost (eq. 6) normalised by its value at the reference.  The text copy prints
# "+" as "þ" and drops "-": rows "50 mm" after the "þ" rows are the -50 mm rows.

PAPER_TABLE4 = {  # CG along x [mm] -> ratio
    "jari1": {50: 17.0, 100: 41.5, 150: 74.6, -50: 27.4, -100: 67.1, -150: 121.5},
    "jari4": {50: 3.7, 100: 9.2, 150: 16.9, -50: 4.0, -100: 6.9, -150: 9.8},
    "jari5": {50: 1.5, 100: 2.1, 150: 3.9, -50: 1.8, -100: 3.0, -150: 4.8},
}
PAPER_TABLE5 = {  # CG along y [mm] -> ratio
    "jari1": {50: 31.4, 100: 94.9, -50: 45.6, -100: 149.7},
    "jari4": {50: 3.8, 100: 9.6, -50: 3.1, -100: 8.3},
    "jari5": {50: 1.9, 100: 4.3, -50: 2.1, -100: 7.2},
}
PAPER_TABLE7 = {  # yaw inertia [%] -> ratio
    "jari1": {10: 10.4, 30: 29.0, 50: 45.8, -10: 15.5, -30: 55.4, -50: 186.9},
    "jari4": {10: 5.0, 30: 11.9, 50: 17.4, -10: 5.2, -30: 43.3, -50: 178.9},
    "jari5": {10: 1.6, 30: 3.7, 50: 8.1, -10: 1.6, -30: 18.3, -50: 50.6},
}

# Tables 6, 8 (JARI 4, vehicle A varied) as the text copy prints them, then as read.
PAPER_TABLE6_TEXT = ("V1A 13.6 11.8 13.2 10.2 25.0 / v1A 0.42 0.67 59.5 0.78 85.7 / "
                     "V1B 19.6 15.8 19.4 17.5 10.7 / v1B 0.18 0.43 338.9 0.74 511.1")  # fmt: skip
PAPER_TABLE8_TEXT = ("V1A 13.6 11.3 16.9 / v1A 0.42 0.80 90.5 / V1B 19.6 18.3 6.6 / "
                     "v1B 0.18 0.72 500.0")  # fmt: skip
PAPER_REFERENCE = {"V_A": 13.6, "omega_A": 0.42, "V_B": 19.6, "omega_B": 0.18}
# the only readings for which value and percentage agree, percentage = 100 (value - ref) / ref:
# speeds went down, omega_A kept its sign and grew, omega_B changed sign
PAPER_TABLE6 = {
    "cg_x +100": {"V_A": (11.8, -13.2), "omega_A": (0.67, 59.5), "V_B": (15.8, -19.4),
                  "omega_B": (-0.43, -338.9)},
    "cg_y -100": {"V_A": (10.2, -25.0), "omega_A": (0.78, 85.7), "V_B": (17.5, -10.7),
                  "omega_B": (-0.74, -511.1)},
}  # fmt: skip
PAPER_TABLE8 = {"V_A": (11.3, -16.9), "omega_A": (0.80, 90.5), "V_B": (18.3, -6.6),
                "omega_B": (-0.72, -500.0)}  # fmt: skip
PAPER_IDENTIFIED = {"jari1": "V_A 12.9, V_B 13.4 m/s (Section 4.1)",
                    "jari4": "V_A 13.6, omega_A 0.42, V_B 19.6 m/s, omega_B 0.18 rad/s (Table 6)",
                    "jari5": "not printed (Figure 8 only)"}  # fmt: skip

TABLE4_VALUES = (50, 100, 150, -50, -100, -150)
TABLE5_VALUES = (50, 100, -50, -100)
TABLE7_VALUES = (10, 30, 50, -10, -30, -50)
POST_ONLY = (("cg_x", -100), ("yaw_inertia", -20))  # paper Section 5.1: about 100 mm back, -20 %
REPORTED = ("V_A", "omega_A", "V_B", "omega_B")


# ---- running the commands ---------------------------------------------------------------------


def run_command(args: list[str]) -> dict:
    """One crashrecon command in this process; its output captured, its time measured."""
    captured = io.StringIO()
    started = time.perf_counter()
    with contextlib.redirect_stdout(captured), contextlib.redirect_stderr(captured):
        code = crashrecon(args)
    wall = time.perf_counter() - started
    if code != 0:
        raise SystemExit(f"crashrecon {' '.join(args)} exited with {code}:\n{captured.getvalue()}")
    return {"args": args, "wall_s": wall, "log": captured.getvalue()}


def sensitivity_args(case: str, out: Path, param: str, values: tuple[int, ...], *,
                     name: str, extra: tuple[str, ...] = ()) -> list[str]:  # fmt: skip
    return ["sensitivity", f"scenarios/{case}.yaml", "--param", param, "--vehicle", STUDIED[case],
            "--values", ",".join(str(v) for v in values), "--from",
            str(out / case / "reference" / "result.json"), *extra, "--out",
            str(out / case / name), "--quiet"]  # fmt: skip


def run_case(case: str, out: Path, seed: int, workers: int, log: list[dict]) -> dict:
    """Every command of one case; returns the parsed results by name."""
    identify = ["identify", f"scenarios/{case}.yaml", "--seed", str(seed), "--workers",
                str(workers), "--out", str(out / case / "reference"), "--quiet"]  # fmt: skip
    log.append(run_command(identify))
    reference = out / case / "reference" / "result.json"
    results: dict = {"reference": json.loads(reference.read_text())}
    studies: list[tuple[str, str, tuple[int, ...], tuple[str, ...]]] = [
        ("cg_x", "cg_x", TABLE4_VALUES, ()), ("cg_y", "cg_y", TABLE5_VALUES, ()),
        ("yaw_inertia", "yaw_inertia", TABLE7_VALUES, ())]  # fmt: skip
    for param, value in POST_ONLY:
        studies.append((f"{param}-post", param, (value,), ("--phase", "post")))
    studies.append(("yaw_inertia-both-20", "yaw_inertia", (-20,), ()))
    if case == "jari4":
        again = ("--reidentify", "--workers", str(workers))
        studies += [("cg_x-reidentify", "cg_x", (100,), again),
                    ("cg_y-reidentify", "cg_y", (-100, 100), again),
                    ("yaw_inertia-reidentify", "yaw_inertia", (10,), again)]  # fmt: skip
    for name, param, values, extra in studies:
        log.append(run_command(sensitivity_args(case, out, param, values, name=name, extra=extra)))
        results[name] = json.loads((out / case / name / "sensitivity.json").read_text())
    return results


# ---- formatting -------------------------------------------------------------------------------


def fmt(value: float | None, digits: int = 2) -> str:
    return "n/a" if value is None or not math.isfinite(value) else f"{value:.{digits}f}"


def cost_fmt(value: float | None) -> str:
    """A cost with three significant digits (a near-zero cost must not print as 0.000)."""
    return "n/a" if value is None or not math.isfinite(value) else f"{value:.3g}"


def ratio_fmt(value: float | None) -> str:
    if value is None or not math.isfinite(value):
        return "n/a"
    return f"{value:,.0f}" if abs(value) >= 100.0 else f"{value:.2f}"


def row_at(study: dict, value: float) -> dict:
    return next(r for r in study["rows"] if r["value"] == value)


def ratio_cell(study: dict, value: float) -> str:
    row = row_at(study, value)
    increase = row["cost"] - study["reference"]["cost"]
    return f"{ratio_fmt(row['ratio'])} ({increase:+.2f})"


def label(value: float, unit: str) -> str:
    return f"{value:+g} {unit}"


def cost_table(results: dict, name: str, paper: dict, values: tuple[int, ...], unit: str,
               cases: list[str]) -> list[str]:  # fmt: skip
    head = "| variation | " + " | ".join(f"{TITLES[c]} ours | {TITLES[c]} paper" for c in cases)
    lines = [head + " |", "|---|" + "---:|---:|" * len(cases)]
    ref = "| reference (cost) | " + " | ".join(
        f"1 ({cost_fmt(results[c][name]['reference']['cost'])}) | 1" for c in cases)
    lines.append(ref + " |")
    for value in values:
        cells = [f"{ratio_cell(results[c][name], value)} | {fmt(paper[c][value], 1)}"
                 for c in cases]  # fmt: skip
        lines.append(f"| {label(value, unit)} | " + " | ".join(cells) + " |")
    return lines


def implied_reference(results: dict, name: str, paper: dict, case: str) -> list[float]:
    """The reference cost the paper would need for its ratio if its cost *increase* were ours:
    ratio_paper = (C0 + dC) / C0  ->  C0 = dC / (ratio_paper - 1)."""
    study = results[case][name]
    implied = []
    for value, ratio in paper[case].items():
        increase = row_at(study, value)["cost"] - study["reference"]["cost"]
        if ratio > 1.0 and increase > 0.0:
            implied.append(increase / (ratio - 1.0))
    return implied


def reidentify_cells(study: dict, value: float) -> tuple[dict, dict]:
    row = row_at(study, value)
    return row["parameters"], row["change_pct"]


def _same_values(a: Scenario, b: Scenario) -> bool:
    """Equal loaded scenarios, whatever the comments, path and hash of their files."""
    skip = {"path", "sha256", "document", "warnings"}
    return all(getattr(a, f.name) == getattr(b, f.name) for f in dataclasses.fields(a)
               if f.name not in skip)  # fmt: skip


def scenario_commit(cases: list[str]) -> dict:
    """Which version of the scenario files the run used (git), and whether the working tree
    differs from it in what the loader reads or in comments only."""

    def git(*args: str) -> str:
        try:
            return subprocess.run(["git", *args], capture_output=True, text=True,
                                  check=False).stdout.strip()  # fmt: skip
        except OSError:
            return ""

    commit = git("log", "-1", "--format=%h %ad %s", "--date=short", "--", "scenarios/")
    dirty = git("status", "--porcelain", "--", "scenarios/")
    changed = []
    for case in cases:
        committed = git("show", f"HEAD:scenarios/{case}.yaml")
        try:
            same = _same_values(load_scenario(f"scenarios/{case}.yaml"),
                                parse_scenario(committed))  # fmt: skip
        except ScenarioError:
            same = False
        if not same:
            changed.append(case)
    return {"commit": commit or None, "dirty": bool(dirty), "status": dirty, "changed": changed}


# ---- the document -----------------------------------------------------------------------------


def reference_section(results: dict, cases: list[str]) -> list[str]:
    lines = ["## Reference solutions", "",
             "| case | vehicle varied | V_A [m/s] | omega_A [rad/s] | V_B [m/s] | omega_B [rad/s] "
             "| cost (eq. 6) | e_A [m] / [deg] | e_B [m] / [deg] | paper |",
             "|---|---|---:|---:|---:|---:|---:|---|---|---|"]  # fmt: skip
    at_bounds = []
    for c in cases:
        r = results[c]["reference"]
        p, e = r["parameters"], r["errors"]
        edge = [n for n, (lo, hi) in r["bounds"].items() if lo < hi
                and min(p[n] - lo, hi - p[n]) <= 0.005 * (hi - lo)]  # fmt: skip
        if edge:
            at_bounds.append(f"{TITLES[c]}: {', '.join(edge)}")
        err = {s: f"{math.hypot(e[s]['x'], e[s]['y']):.2f} / {e[s]['yaw_deg']:+.1f}" for s in "AB"}
        lines.append(f"| {TITLES[c]} | {STUDIED[c]} | {fmt(p['V_A'])} | {fmt(p['omega_A'], 3)} | "
                     f"{fmt(p['V_B'])} | {fmt(p['omega_B'], 3)} | {cost_fmt(r['cost'])} | "
                     f"{err['A']} | {err['B']} | {PAPER_IDENTIFIED[c]} |")  # fmt: skip
    lines += ["", "e_A, e_B: rest-position error of R (eq. 5), distance / yaw. A cost of eq. "
              "(6) above 1 is outside the admissible errors (the evidence set test)."]  # fmt: skip
    if at_bounds:
        lines.append("Reference parameters within 0.5 % of a search bound (the re-identification "
                     "may be held by that bound too): " + "; ".join(at_bounds) + ".")  # fmt: skip
    return lines + [""]


def table6_section(results: dict) -> list[str]:
    j4 = results["jari4"]
    ref = j4["reference"]["parameters"]
    x = j4["cg_x-reidentify"]
    y = j4["cg_y-reidentify"]
    lines = [
        "## Table 6: JARI 4, identification again after a 100 mm CG shift of vehicle A", "",
        f"The text copy prints: `{PAPER_TABLE6_TEXT}` (columns: reference | +100 mm "
        "longitudinal: value, % | \"100 mm\" lateral: value, %). Every minus sign is lost. "
        "Reading each percentage as 100 (value - reference) / reference, the only readings in "
        "which value and percentage agree are: both speeds go *down* (V_A 11.8 is -13.2 %, "
        "10.2 is -25.0 %; V_B 15.8 is -19.4 %, 17.5 is -10.7 %); omega_A keeps its sign and "
        "grows (0.67 is +59.5 %, 0.78 is +85.7 %; -0.67 would be -259.5 %); omega_B *changes "
        "sign* (-0.43 is -338.9 %, -0.74 is -511.1 %; +0.43 would be +138.9 %). The lateral "
        "column's header lacks the \"+\" (printed \"þ\") that the longitudinal one has, as do "
        "the negative rows of Tables 4, 5 and 7, so it is most likely -100 mm; we run both "
        "signs.", "",
        "| quantity | reference ours | paper | +100 mm x ours (%) | paper (%) | -100 mm y ours "
        "(%) | paper (%) | +100 mm y ours (%) |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]  # fmt: skip
    units = {"V_A": "m/s", "omega_A": "rad/s", "V_B": "m/s", "omega_B": "rad/s"}
    for name in REPORTED:
        cells = [f"{name} [{units[name]}]", fmt(ref[name]), fmt(PAPER_REFERENCE[name])]
        columns = ((x, 100, PAPER_TABLE6["cg_x +100"]), (y, -100, PAPER_TABLE6["cg_y -100"]),
                   (y, 100, None))  # fmt: skip
        for study, value, paper in columns:
            params, change = reidentify_cells(study, value)
            cells.append(f"{fmt(params[name])} ({change[name]:+.1f})")
            if paper is not None:
                cells.append(f"{fmt(paper[name][0])} ({paper[name][1]:+.1f})")
        lines.append("| " + " | ".join(cells) + " |")
    lines.append("| cost (eq. 6) | " + " | ".join([
        cost_fmt(j4["reference"]["cost"]), "n/a",
        cost_fmt(row_at(x, 100)["cost"]), "n/a", cost_fmt(row_at(y, -100)["cost"]), "n/a",
        cost_fmt(row_at(y, 100)["cost"])]) + " |")  # fmt: skip
    return lines + [""]


def table8_section(results: dict) -> list[str]:
    j4 = results["jari4"]
    ref = j4["reference"]["parameters"]
    study = j4["yaw_inertia-reidentify"]
    params, change = reidentify_cells(study, 10)
    lines = [
        "## Table 8: JARI 4, identification again after +10 % yaw inertia of vehicle A", "",
        f"The text copy prints: `{PAPER_TABLE8_TEXT}`. Read as for Table 6: speeds down "
        "(-16.9 %, -6.6 %), omega_A up with its sign (+90.5 %), omega_B changes sign "
        "(-0.72 is -500 %; +0.72 would be +300 %).", "",
        "| quantity | reference ours | paper | +10 % ours (%) | paper (%) |",
        "|---|---:|---:|---:|---:|",
    ]  # fmt: skip
    for name in REPORTED:
        lines.append(f"| {name} | {fmt(ref[name])} | {fmt(PAPER_REFERENCE[name])} | "
                     f"{fmt(params[name])} ({change[name]:+.1f}) | {fmt(PAPER_TABLE8[name][0])} "
                     f"({PAPER_TABLE8[name][1]:+.1f}) |")  # fmt: skip
    lines.append(f"| cost (eq. 6) | {cost_fmt(j4['reference']['cost'])} | n/a | "
                 f"{cost_fmt(row_at(study, 10)['cost'])} | n/a |")  # fmt: skip
    return lines + [""]


def post_section(results: dict, cases: list[str]) -> list[str]:
    lines = [
        "## Crashed-vehicle mass properties in the run-out only", "",
        "The issue's part 3: the scenario format now takes separate post-impact mass "
        "properties (`post_impact:`, or `post_impact: {from_crush: ...}`), used by the run-out "
        "while the impulse uses the intact vehicle. The JARI files give no crush data, so this "
        "uses the paper's Section 5.1 orders of magnitude for a crashed car: the CG about "
        "100 mm further back and the yaw inertia about 20 % lower. `--phase post` changes the "
        "run-out vehicle only; `both` is the Section 5 study (the estimate wrong for the "
        "impulse too). Cells: cost / reference cost (cost increase).", "",
        "| change of the varied vehicle | " + " | ".join(TITLES[c] for c in cases) + " |",
        "|---|" + "---:|" * len(cases),
    ]  # fmt: skip
    rows = [("CG -100 mm (x), run-out only", "cg_x-post", -100),
            ("CG -100 mm (x), impulse and run-out", "cg_x", -100),
            ("yaw inertia -20 %, run-out only", "yaw_inertia-post", -20),
            ("yaw inertia -20 %, impulse and run-out", "yaw_inertia-both-20", -20)]  # fmt: skip
    for text, name, value in rows:
        lines.append(f"| {text} | " + " | ".join(ratio_cell(results[c][name], value)
                                                   for c in cases) + " |")  # fmt: skip
    return lines + [""]


def implied_section(results: dict, cases: list[str]) -> list[str]:
    lines = [
        "## What the paper's ratios say about its reference cost", "",
        "A ratio is (C0 + dC) / C0. If the paper's cost *increases* dC were the same as ours, "
        "its ratio r would need a reference cost C0 = dC / (r - 1). The median and range of "
        "that C0 over each table's cells (cells where our cost went down are left out):", "",
        "| case | our C0 | Table 4 | Table 5 | Table 7 |", "|---|---:|---|---|---|",
    ]  # fmt: skip
    for c in cases:
        cells = []
        for name, paper in (("cg_x", PAPER_TABLE4), ("cg_y", PAPER_TABLE5),
                            ("yaw_inertia", PAPER_TABLE7)):  # fmt: skip
            implied = implied_reference(results, name, paper, c)
            cells.append(f"{statistics.median(implied):.3f} ({min(implied):.3f}-"
                         f"{max(implied):.3f})" if implied else "n/a")  # fmt: skip
        lines.append(f"| {TITLES[c]} | {cost_fmt(results[c]['reference']['cost'])} | "
                     + " | ".join(cells) + " |")  # fmt: skip
    return lines + [""]


STUDIES = (("cg_x", "Table 4", "mm"), ("cg_y", "Table 5", "mm"), ("yaw_inertia", "Table 7", "%"))


def mattering_section(results: dict, cases: list[str]) -> list[str]:
    """The paper's claim without any normalisation: which variations take the reference
    conditions out of the admissible errors (cost of eq. 6 above 1)."""
    lines = [
        "## Which variations matter (no normalisation)", "",
        "The paper's claim is that 50 mm or 10 % already matter. Without a ratio: the "
        "smallest variation of each table, per sign, whose cost (eq. 6) with the reference "
        "conditions exceeds 1, i.e. leaves the admissible errors (E_t_adm = 1 m, "
        "E_th_adm = 17 deg, summed over both vehicles as in eq. 6). \"none\": no variation of "
        "the table does; \"already\": the reference itself is above 1.", "",
        "| case | Table 4 (x) + / - | Table 5 (y) + / - | Table 7 (inertia) + / - |",
        "|---|---|---|---|",
    ]  # fmt: skip
    for c in cases:
        cells = []
        for name, _, unit in STUDIES:
            study = results[c][name]
            if study["reference"]["cost"] > 1.0:
                cells.append("already")
                continue
            signs = []
            for sign in (1, -1):
                over = sorted(abs(r["value"]) for r in study["rows"]
                              if r["value"] * sign > 0 and r["cost"] > 1.0)  # fmt: skip
                signs.append(f"{'+' if sign > 0 else '-'}{over[0]:g} {unit}" if over else "none")
            cells.append(" / ".join(signs))
        lines.append(f"| {TITLES[c]} | " + " | ".join(cells) + " |")
    return lines + [""]


def discussion(results: dict, cases: list[str]) -> list[str]:
    """Facts computed from the results, then the reasons behind the differences."""

    def spread(name: str, paper: dict, c: str) -> tuple[float, float, float, float]:
        study = results[c][name]
        ours = [r["ratio"] for r in study["rows"] if r["value"] != 0]
        return min(ours), max(ours), min(paper[c].values()), max(paper[c].values())

    def increases(c: str) -> list[float]:
        return [r["cost"] - results[c][name]["reference"]["cost"] for name, _, _ in STUDIES
                for r in results[c][name]["rows"] if r["value"] != 0]  # fmt: skip

    lines = ["## Where and why we differ from the paper", ""]
    for c in cases:
        lo, hi, plo, phi = spread("yaw_inertia", PAPER_TABLE7, c)
        x_lo, x_hi, px_lo, px_hi = spread("cg_x", PAPER_TABLE4, c)
        lines.append(f"- {TITLES[c]}: reference cost {cost_fmt(results[c]['reference']['cost'])}; "
                     f"our Table 7 ratios span {ratio_fmt(lo)}-{ratio_fmt(hi)} (paper "
                     f"{plo:g}-{phi:g}), Table 4 {ratio_fmt(x_lo)}-{ratio_fmt(x_hi)} (paper "
                     f"{px_lo:g}-{px_hi:g}).")  # fmt: skip
    median = {c: statistics.median(r["ratio"] for name, _, _ in STUDIES
                                   for r in results[c][name]["rows"] if r["value"] != 0)
              for c in cases}  # fmt: skip
    rise = {c: statistics.median(increases(c)) for c in cases}
    by_ratio = sorted(cases, key=lambda c: -median[c])
    by_rise = sorted(cases, key=lambda c: -rise[c])
    lines.append("- Sensitivity order by the median ratio of Tables 4, 5, 7: "
                 + " > ".join(f"{TITLES[c]} ({ratio_fmt(median[c])})" for c in by_ratio)
                 + "; by the median cost increase: "
                 + " > ".join(f"{TITLES[c]} ({rise[c]:+.2f})" for c in by_rise)
                 + " (paper, by ratio: JARI 1 > JARI 4 > JARI 5).")  # fmt: skip
    lower = [f"{TITLES[c]} {r['label']} ({name})" for c in cases for name, _, _ in STUDIES
             for r in results[c][name]["rows"] if r["ratio"] < 1.0]  # fmt: skip
    if lower:
        lines.append("- Variations that *lower* our cost (the reference is not a minimum in "
                     "that direction): " + ", ".join(lower) + ". The paper's ratios are all "
                     "above 1.")  # fmt: skip
    tiny = [c for c in cases if results[c]["reference"]["cost"] < 0.01]
    if tiny:
        lines.append("- Reference costs below 0.01 (" + ", ".join(
            f"{TITLES[c]} {cost_fmt(results[c]['reference']['cost'])}" for c in tiny)
            + "): the rest positions are matched almost exactly, so every ratio is a cost "
            "increase divided by almost nothing; these ratios (hundreds to tens of thousands) "
            "are not comparable with the paper's and the cost increases in brackets are the "
            "numbers to read.")  # fmt: skip
    if "jari4" in results:
        j4 = results["jari4"]
        ref = j4["reference"]
        ranges = ref.get("evidence_set", {}).get("ranges", {})
        runs = [("+100 mm x", j4["cg_x-reidentify"], 100), ("-100 mm y", j4["cg_y-reidentify"],
                -100), ("+100 mm y", j4["cg_y-reidentify"], 100),
                ("+10 % inertia", j4["yaw_inertia-reidentify"], 10)]  # fmt: skip
        flips, outside = [], []
        for text, study, value in runs:
            params = reidentify_cells(study, value)[0]
            for n in REPORTED:
                if n.startswith("omega") and params[n] * ref["parameters"][n] < 0:
                    flips.append(f"{n} at {text}")
                r = ranges.get(n)
                if r and not r["min"] <= params[n] <= r["max"]:
                    outside.append(f"{n} at {text} ({params[n]:.2f})")
        span = ", ".join(f"{n} {ranges[n]['min']:.2f}-{ranges[n]['max']:.2f}" for n in REPORTED
                         if ranges.get(n))  # fmt: skip
        change = reidentify_cells(j4["yaw_inertia-reidentify"], 10)[1]
        lines.append(f"- JARI 4 identified again (Tables 6, 8): yaw rates that change sign: "
                     f"{', '.join(flips) or 'none'} (paper: omega_B in all three columns); "
                     f"+10 % inertia moves V_A {change['V_A']:+.1f} % and V_B "
                     f"{change['V_B']:+.1f} % (paper -16.9 %, -6.6 %). The reference "
                     f"identification's own evidence set ({ref['evidence_set']['count']} cases "
                     f"with cost <= 1) already spans {span}; re-identified values outside that "
                     f"span: {', '.join(outside) or 'none'}.")  # fmt: skip
    lines.append("")
    needed = []
    for c in cases:
        implied = implied_reference(results, "yaw_inertia", PAPER_TABLE7, c)
        ours = results[c]["reference"]["cost"]
        if implied and ours > 0.0:
            factor = statistics.median(implied) / ours
            shown = f"{factor:,.0f}" if factor >= 100.0 else f"{factor:.2g}"
            needed.append(f"{TITLES[c]} {shown} times ours")
    lines += [
        "Why the numbers differ:",
        "",
        "1. **Normalisation.** Every ratio divides by the reference cost. The paper's best "
        "costs are not printed. With our cost increases, the paper's Table 7 ratios would "
        "need reference costs of " + (", ".join(needed) or "n/a") + " (the table of implied "
        "reference costs above). Much of the difference in the ratios is therefore the "
        "difference of the reference fits, orders of magnitude either way; whether a mass "
        "property acts alike in both models cannot be told from the ratios alone. A "
        "small reference cost turns a modest absolute change into a large ratio, so the "
        "ratios of two reconstructions compare only as far as their reference costs agree; "
        "the cost increase (in brackets) and the table of variations that leave the "
        "admissible errors are the comparable numbers.",
        "2. **The reference solution.** Ours comes from our identification of our scenario "
        "files; a different best point (another local minimum, other impact parameters) "
        "reacts differently to the same change. The paper's Table 6 reference for JARI 4 "
        "(V_A 13.6 m/s against 13.8 measured, 1.4 %) does not match its own Section 4.2 "
        "statement of a 12 % speed error for A, so the paper itself may have used different "
        "best points in different places.",
        "3. **The scenario data.** The appendix coordinates and angles lost their signs in "
        "the text copy; our JARI files infer them (their `notes:` say how), and the vehicle "
        "lengths and widths are assumed. Rest positions, headings and the contact point "
        "decide how a CG shift or an inertia change acts.",
        "4. **The model.** The paper's post-impact vehicle model (tyre law, load transfer, "
        "integration, stop criterion) is only partly specified; ours is the one in "
        "[model.md](model.md). A CG "
        "shift changes the static wheel loads and the impulse's lever arms in our model; "
        "if the paper's code moved the body (positions of the CG) rather than the CG inside "
        "the body, its rest positions of R would move by the shift itself, up to 150 mm, "
        "which alone would be a large part of a small reference cost.",
        "5. **The re-identification (Tables 6, 8)** answers a different question from Tables "
        "4, 5, 7: how far the identified speeds move when the search is allowed to compensate. "
        "Its result depends on how flat the cost is around the optimum; with a wide, weakly "
        "determined evidence set (`evidence_set` of result.json) large moves of V and omega "
        "are possible at equal cost, which is the paper's point, but the exact percentages are not "
        "reproducible without the paper's bounds and best point.",
        "",
    ]  # fmt: skip
    return lines


def design_section() -> list[str]:
    return [
        "## How the variations are made (design)", "",
        "- A CG change of the varied vehicle moves its CG *inside the body* for both the "
        "impulse (pre-impact mass properties) and the run-out (post-impact ones): "
        "`cg_offset += (dx, 0)` for `cg_x` (positive forward) or `(0, dy)` for `cg_y` "
        "(positive to the left), from the mm values; `sim/variation.py`.",
        "- A yaw-inertia change scales the pre- and post-impact inertia by (1 + p/100).",
        "- Positions at impact and at rest are those of the reference point R (the measured "
        "point), so the measured rest positions are compared as before; the pre-impact "
        "speeds and directions are those of the CG ([model.md](model.md#frames-and-units)).",
        "- A variation is refused when the CG leaves the wheelbase or the track, or the "
        "inertia would not stay positive (exit code 2 in the command).",
        "- Tables 4, 5, 7 (`crashrecon sensitivity`): the reference solution's 13 parameters "
        "are kept, the case re-run with pymunk; ratio = cost / reference cost, where the "
        "reference cost is the same conditions in the unvaried scenario (so the reference "
        "row is exactly 1). Both the raw cost and the ratio are reported: when the reference "
        "cost is near zero the ratio explodes.",
        "- Tables 6, 8 (`crashrecon sensitivity --reidentify`): the whole identification is "
        "run again with the same bounds and options as the reference; % = 100 (value - "
        "reference) / |reference|.",
        "",
    ]  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", default=",".join(CASES))
    parser.add_argument("--out", default="out/section5")
    parser.add_argument("--doc", default="docs/sensitivity.md")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    args = parser.parse_args()
    cases = args.cases.split(",")
    out = Path(args.out)
    started = time.perf_counter()
    log: list[dict] = []
    results = {}
    for case in cases:
        results[case] = run_case(case, out, args.seed, args.workers, log)
        print(f"{case}: done ({time.perf_counter() - started:.0f} s)", flush=True)
    wall = time.perf_counter() - started

    origin = scenario_commit(cases)
    notes = {c: " ".join(str(load_scenario(f"scenarios/{c}.yaml").document.get("notes", ""))
                         .split())[:160] for c in cases}  # fmt: skip
    shas = {c: results[c]["reference"].get("scenario_sha256", "")[:12] for c in cases}
    provisional = [c for c in cases if "PROVISIONAL" in notes[c].upper()]
    head = [
        "# Mass properties and the reconstruction: the paper's Section 5 on our JARI cases",
        "",
        f"Produced by `python -m tools.studies.reproduce_section5` in {wall:.0f} s on "
        f"{os.cpu_count()} cores (workers {args.workers}); every number below comes from the "
        "`crashrecon` commands listed at the end (pictures of the rest positions over the "
        f"tolerance rectangles, like the paper's Figures 11-16, are in `{out}/<case>/<study>/"
        "rest_positions.png`, the cost against the variation in `cost.png`).",
        "",
        "Scenario files used: " + (f"last commit touching `scenarios/`: `{origin['commit']}`"
                                   if origin["commit"] else "**not committed** (working tree)")
        + (("; the working tree differs from it in " + (
            "the values of " + ", ".join(TITLES[c] for c in origin["changed"])
            if origin["changed"] else "comments only (the loaded scenarios are equal)"))
           if origin["dirty"] else "") + "; sha256 of the files read "
        + ", ".join(f"{TITLES[c]} `{shas[c]}`" for c in cases) + ".",
        "",
    ]  # fmt: skip
    unreconstructed = [c for c in cases if notes[c].upper().startswith("NOT RECONSTRUCTED")]
    if unreconstructed:
        head += [f"**Not reconstructed:** {', '.join(TITLES[c] for c in unreconstructed)} "
                 "(the scenario's `notes:` begin \"NOT RECONSTRUCTED\": no reading of the "
                 "sign-less appendix reproduces the rest poses). Its reference solution does not "
                 "fit the rest positions, so its ratios measure changes around a bad fit; they "
                 "are shown for completeness, not as a test of the paper's claim.", ""]  # fmt: skip
    if provisional or not origin["commit"]:
        head += [f"**Caution:** the scenario files were still provisional when this ran "
                 f"({', '.join(TITLES[c] for c in provisional) or 'uncommitted'}: `notes:` "
                 f"\"{notes[provisional[0]] if provisional else ''}\"). Re-run the script once "
                 "they are final; the numbers will change with them.", ""]  # fmt: skip
    body = [
        *design_section(),
        *reference_section(results, cases),
        "## Table 4: CG moved along x (vehicle A for JARI 1 and 4, B for JARI 5)", "",
        "Cells: cost (eq. 6) / reference cost, our cost increase in brackets.", "",
        *cost_table(results, "cg_x", PAPER_TABLE4, TABLE4_VALUES, "mm", cases), "",
        "## Table 5: CG moved along y", "",
        *cost_table(results, "cg_y", PAPER_TABLE5, TABLE5_VALUES, "mm", cases), "",
        "## Table 7: yaw moment of inertia changed", "",
        *cost_table(results, "yaw_inertia", PAPER_TABLE7, TABLE7_VALUES, "%", cases), "",
        *implied_section(results, cases),
        *mattering_section(results, cases),
    ]  # fmt: skip
    if "jari4" in results:
        body += table6_section(results) + table8_section(results)
    body += post_section(results, cases) + discussion(results, cases)
    body += ["## Commands", "", "Run from the repository root, in this order:", ""]
    body += [f"    crashrecon {' '.join(entry['args'])}    # {entry['wall_s']:.1f} s"
             for entry in log]  # fmt: skip
    write_atomic(Path(args.doc), ("\n".join(head + body) + "\n").encode())
    print(f"wrote {args.doc} ({wall:.0f} s)")


if __name__ == "__main__":
    main()
