"""The evidence beside the rest poses, measured on a twin: writes docs/evidence.md.

    python -m tools.studies.evidence scenario [--seed 29]      # prints the evidence section
    python -m tools.studies.evidence widths [--out DIR] [--workers 2] [--doc FILE]
    python -m tools.studies.evidence calibration out/calibration_evidence/calibration.json

The twin is the T-bone of scenarios/tbone.yaml, whose rest poses are the simulated rest of
a known case (``TRUTH``, the case its ``source`` names).  ``scenario`` makes that case's
evidence with the noise the likelihood states (``evidence_from_truth``) and prints the
``evidence:`` section of scenarios/tbone_evidence.yaml.  ``widths`` runs the very
``crashrecon posterior`` command on that file and on copies that keep only part of the
evidence (``VARIANTS``), at the command's defaults, and writes the table of the 90 %
widths of V_A and V_B with the crashes simulated and the seconds each posterior took.
"""

from __future__ import annotations

import argparse
import copy
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import yaml
from crashrecon.sim.case import named_to_row, quantities_of_rows
from crashrecon.sim.crash3 import crash3_energy
from crashrecon.sim.evidence import DELTA_V_SD_FLOOR_KMH
from crashrecon.sim.mark_paths import wheel_paths
from crashrecon.sim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
BASE = ROOT / "scenarios" / "tbone.yaml"
WITH_EVIDENCE = ROOT / "scenarios" / "tbone_evidence.yaml"
DOC = ROOT / "docs" / "evidence.md"
CALIBRATION_HEADING = "## Simulation-based calibration with all of the evidence"

# the case tbone.yaml's rest poses were simulated from (its ``source``)
TRUTH = {"a_deg": 0.0, "e": 0.15, "lambda": 0.3, "K_A": 0.0, "K_B": 0.0, "f_A": 0.8,
         "f_B": 0.8, "V_A": 13.0, "V_B": 8.0, "dir_A_deg": 0.0, "dir_B_deg": 90.0,
         "omega_A": 0.0, "omega_B": 0.0}

SPEED_SD_KMH = 1.0  # [km/h] 49 CFR 563
DELTA_V_SD_FRACTION = 0.10  # [-] 49 CFR 563
MARK_SD_M = 0.25  # [m] a surveyed point of a tyre mark
MARKS = (("A", "FL"), ("B", "RR"))  # the wheels that left the marks
CRUSH_SD_FRACTION = 0.20  # [-] crush energy: a wide, honest sd
SHARE_A = 0.45  # [-] part of the energy lost taken as A's crush (the twin's choice)
# B's side crush as a CRASH3 profile: stiffness of a small car's side (per unit width)
CRASH3_B = {"width_m": 1.2, "A_N_per_m": 30000.0, "B_N_per_m2": 250000.0}
PROFILE_SHAPE = np.array([0.4, 0.7, 1.0, 1.0, 0.7, 0.4])  # [-] deepest at the B-pillar

VARIANTS = (  # (name in the table, the evidence kept)
    ("rest poses alone", ()),
    ("+ EDR speed of A", ("edr_speed_A",)),
    ("+ EDR delta-V of A and B", ("edr_delta_v",)),
    ("+ two mark points", ("marks",)),
    ("+ crush energy of A and B", ("crush",)),
    ("all of them", ("edr_speed_A", "edr_delta_v", "marks", "crush")),
)


DOCUMENT = """# Evidence beside the rest poses: EDR, tyre marks, crush energy

The rest poses are 6 numbers for 11 unknowns. A reconstructionist usually has more: the
event data recorder's (EDR) speed and delta-V, points of the tyre marks of the run-out, and
the crush of each car. The scenario's optional `evidence:` section gives them to the
posterior ([scenarios/README.md](../scenarios/README.md) has the format of every other
section; the keys are below). Without the section every result is what it was before the
section existed, bit for bit (tests/test_evidence.py holds draws.csv of a posterior
without evidence byte-equal to that of the code before it).

```yaml
evidence:
  edr:                                 # per vehicle; each key optional
    B:
      speed_kmh: 30.6                  # recorded pre-crash speed, taken as the speed at impact
      speed_sd_kmh: 1.0                # default 1.0 (49 CFR 563: +-1 km/h)
      delta_v_kmh: [-28.0, 6.0]        # delta-V in the vehicle's body frame: forward, left
      delta_v_sd_fraction: 0.10        # default 0.10 (49 CFR 563: +-10 %), at least 1 km/h
  marks:                               # points of tyre marks left in the run-out
    - {{vehicle: A, wheel: FL, x_m: 2.9, y_m: 1.4, sd_m: 0.3}}   # FL, FR, RL, RR or cg
  crush:                               # energy absorbed in crush, per vehicle
    A: {{energy_J: 60000, sd_J: 15000}}
    B:
      crash3: {{width_m: 1.5, depths_m: [0.05, 0.12, 0.20, 0.24, 0.18, 0.09],
               A_N_per_m: 35000, B_N_per_m2: 500000}}
      sd_fraction: 0.2                 # default 0.2; or sd_J
```

`crashrecon check` reads the section and counts its items; a bad value (an unknown kind or
wheel, a negative or zero sd, a depth list not of six, a mark on a vehicle other than A or
B, NaN) is an error naming the file, the key and the value (exit code 2).

## The model

Each item adds an independent term to the log-likelihood of the rest poses
([posterior.md](posterior.md#the-statistical-model)); like that term, each leaves out its
constant. The code is `identify/posterior/evidence_terms.py`; the items, flattened in a
fixed order (EDR of A, then of B: speed, delta-V forward, delta-V left; the marks in the
file's order; the crush), are `sim/evidence.py`'s.

- **EDR speed**: normal, `(V - speed) / sd` with `V` the vehicle's speed just before the
  impact (a sampled unknown). The recorded speed is read as the speed at impact. An EDR
  reads wheel speed: with locked or slipping wheels it reads low (by 3-18 % when braking
  and steering, Reust & Morgan 2007), and the last sample may lie up to 0.5 s before the
  impact. The model does not correct this: state a larger `speed_sd_kmh` when the car was
  braking hard, and say why beside it.
- **EDR delta-V**: each body-frame component, forward and left, of the change of the
  vehicle's CG velocity in the impulse (`sim/impact_quantities.py`, the intact vehicle's
  frame at impact), normal. The sd of each component is `delta_v_sd_fraction` times the
  *measured* value of that component, at least 1 km/h. Decisions: per component, because
  49 CFR 563 states the +-10 % tolerance for the longitudinal and the lateral delta-V
  separately; of the measured value, as an instrument's tolerance is of its reading (an sd
  that moved with the prediction would also change the term's constant with the unknowns).
  The impulse is instantaneous, so the model's delta-V is that of the whole pulse; a
  recorder that truncates the pulse reads low, which the sd must cover.
- **Mark point**: the wheel's centre (or the run-out CG, `cg`) traces a path during the
  run-out; the term is normal on the shortest distance `d` from that path to the point,
  with mean 0: `-1/2 (d / sd_m)^2`. The path is the wheel's position at the start of the
  run-out and after every step (1 ms; at 15 m/s the vertices lie 15 mm apart, far below
  any mark's sd). The batch kernel keeps the smallest distance as it steps, without a
  trace (`sim/_batch_numba.py`, `_run_group_marked`: a kernel of its own, so that a run-out
  without marks runs the unchanged kernel and pays nothing); the numpy kernel and the
  pymunk engine keep the same distance, equal to round-off (tested). For a point measured
  with normal error of sd `sd_m` in x and y near a locally straight path, the distance from
  the true path is the absolute value of a normal of that sd: this term is its likelihood.
  Which wheel left the mark is the user's reading of the scene, not inferred.
- **Crush energy**: the kinetic energy the impulse dissipates (paper eq. (2), `dE`) against
  the sum of both vehicles' crush energies, normal, sd the root sum of squares of theirs. A
  vehicle's crush energy is given (`energy_J`) or computed from a CRASH3 profile
  (`sim/crash3.py`): `E = (w/5) [A/2 (c1 + 2c2 + 2c3 + 2c4 + 2c5 + c6) + B/6 (c1^2 + 2c2^2
  + 2c3^2 + 2c4^2 + 2c5^2 + c6^2 + c1c2 + c2c3 + c3c4 + c4c5 + c5c6) + 5 A^2/(2B)]`; the
  force-direction factor `1 + tan^2 alpha` is not applied. The sd is `sd_J`, or
  `sd_fraction` (default 0.2) times the energy: A and B are strongly correlated and crush
  energy is wide evidence.
- **Only one vehicle's crush** (decision): energy is conserved, so `dE = E_A + E_B` with the
  other vehicle's `E_B >= 0` unknown; the measured energy `m` of the one vehicle then bounds
  `dE` from below. The term integrates the other vehicle's share out, flat on `[0, dE]`:
  `log(Phi((dE - m) / sd) - Phi(-m / sd))`. It is about 0 when `dE` lies well above `m`,
  falls like a normal tail when `dE` lies below it, and says nothing about how much more
  than `m` was dissipated. Its p-value is one-sided. The older `crush_m` of a vehicle (the
  paper's `1/2 K s^2` and its consistency filter, [model.md](model.md)) is independent of
  this section.

All of these come from the impact alone, except the marks, which need the run-out that the
rest poses need anyway. The evidence is the posterior's, under every sampler (nested, emcee,
importance): the paper's point method (`crashrecon identify`, its cost eq. (6)) and the
replay read the rest poses alone.

## What the outputs say

posterior.json gains `evidence`, one entry per item, and draws.csv a column `ev_<i>` per
item, the model's value of item i for each draw ([outputs.md](outputs.md#crashrecon-posterior)).
`z` is the median of `(predicted - measured) / sd`. `p_value` is posterior predictive: a
replicated measurement of a draw is normal about its prediction with the item's sd, so
`P(replicate <= measured)` is the mean over the draws of `Phi((measured - predicted) / sd)`,
computed exactly without drawing noise; two-sided, twice the smaller tail. An item with
`p_value` below 0.01 is named in a warning (`evidence_misfit`): a mark no simulated path
passes near, or an EDR value the rest poses contradict, is then said, not silently
outweighed. The report has a table of the items and their fit; rest_cloud.png shows the mark
points with a circle of their sd, and the paths of the marked wheels in 200 draws.

## On a twin of known truth: the 90 % widths

The twin is the T-bone of scenarios/tbone.yaml (a geometry other than JARI 1), whose rest
poses are the simulated rest of a known case: V_A 13 m/s, V_B 8 m/s. Its evidence,
scenarios/tbone_evidence.yaml, is made from that case with the noise each item's sd states
(`python -m tools.studies.evidence scenario --seed 29`): A's EDR speed (46.4 km/h for a true
46.8), both cars' EDR delta-V, a point of the path of A's front left and of B's rear right
wheel (sd 0.25 m), and both cars' crush energies (45 % and 55 % of the energy the impact
dissipates, B's as a CRASH3 profile, 20 % sd). Each row below is `crashrecon posterior` at
its defaults (nested sampler, seed 0, `--workers {workers}`) on a copy of that file that keeps
only the evidence named; the last row keeps all of it (`{command}`). Written by
`python -m tools.studies.evidence widths`; the seconds are those of the whole command.

{table}

The truth is V_A = 13.00 and V_B = 8.00 m/s. {crush_note}

### How the posterior with all of the evidence fits each item

{fit}

### Cost per posterior, with and without marks

{cost}

Every item but the marks is computed from the impulse alone, after the run-out the rest
poses need, and adds nothing measurable to the cost. Marks run the mark kernel, which
computes each marked wheel's position at every step; evidence of the other kinds changes
the shape of the posterior, and with it the number of crashes the sampler needs.

## Calibration twins

`crashrecon calibrate` on a scenario with evidence gives each twin evidence of the same kinds,
drawn from the twin's own truth with the stated noise (`identify/checks/evidence_twins.py`,
from a random stream of its own, so twins without evidence are what they were): the true
EDR speed and delta-V plus normal noise of their sd (the delta-V's sd from the true
component, at least 1 km/h); for each mark, a point of the true path of its wheel at a
uniform share between 25 % and 75 % of the run-out's trace, moved by normal noise of its sd
in x and in y; the energy the true impulse dissipates, split in the shares of the
scenario's measured crush energies, each share plus normal noise of its sd in J (one
vehicle's crush alone: its share uniform on [0, 1], the likelihood's own assumption). Two
approximations of the generating model are known: the likelihood takes the delta-V sd from
the measured component, the twin's noise from the true one (10 % of a 10 % difference); and
a mark point's distance from a path is the absolute value of a normal of its sd only where
the path is straight over a few sd.

## Simulation-based calibration with all of the evidence

{calibration}
"""


def evidence_from_truth(seed: int) -> dict:
    """The twin's ``evidence:`` section: each item the truth's value plus its stated noise."""
    rng = np.random.default_rng(seed)
    scenario = load_scenario(BASE)
    row = named_to_row(TRUTH)[None, :]
    quantities = quantities_of_rows(scenario, row)
    speed = TRUTH["V_A"] * 3.6 + rng.normal(0.0, SPEED_SD_KMH)
    edr: dict = {"A": {"speed_kmh": round(float(speed), 1), "speed_sd_kmh": SPEED_SD_KMH}}
    for side in ("A", "B"):
        true_dv = quantities.delta_v_body[side][0] * 3.6
        sd = np.maximum(DELTA_V_SD_FRACTION * np.abs(true_dv), DELTA_V_SD_FLOOR_KMH)
        record = edr.setdefault(side, {})
        record["delta_v_kmh"] = [round(float(v), 1) for v in true_dv + rng.normal(0.0, sd)]
        record["delta_v_sd_fraction"] = DELTA_V_SD_FRACTION
    marks = []
    paths = wheel_paths(scenario, row, MARKS)
    for side, wheel in MARKS:
        path = paths[side, wheel][0]
        point = path[int(rng.uniform(0.25, 0.75) * (len(path) - 1))]  # a point of its path
        point = point + rng.normal(0.0, MARK_SD_M, 2)
        marks.append({"vehicle": side, "wheel": wheel, "x_m": round(float(point[0]), 2),
                      "y_m": round(float(point[1]), 2), "sd_m": MARK_SD_M})
    lost = float(quantities.energy_lost[0])
    energy_a = SHARE_A * lost + rng.normal(0.0, CRUSH_SD_FRACTION * SHARE_A * lost)
    target_b = (1 - SHARE_A) * lost + rng.normal(0.0, CRUSH_SD_FRACTION * (1 - SHARE_A) * lost)
    crush = {"A": {"energy_J": round(float(energy_a), -2),
                   "sd_J": round(CRUSH_SD_FRACTION * SHARE_A * lost, -2)},
             "B": {"crash3": {**CRASH3_B, "depths_m": _profile_for(target_b)},
                   "sd_fraction": CRUSH_SD_FRACTION}}
    return {"edr": edr, "marks": marks, "crush": crush}


def _profile_for(energy: float) -> list[float]:
    """Depths [m] of PROFILE_SHAPE scaled so that CRASH3 gives ``energy`` (1 mm rounding)."""
    w, a, b = CRASH3_B["width_m"], CRASH3_B["A_N_per_m"], CRASH3_B["B_N_per_m2"]
    c = PROFILE_SHAPE
    linear = c[0] + 2 * c[1:5].sum() + c[5]
    square = c[0] ** 2 + 2 * (c[1:5] ** 2).sum() + c[5] ** 2 + float(np.sum(c[:-1] * c[1:]))
    # (w/5) [A/2 L k + B/6 S k^2 + 5 A^2/(2B)] = energy, solved for the scale k
    qa, qb, qc = w / 5 * b / 6 * square, w / 5 * a / 2 * linear, w * a * a / (2 * b) - energy
    k = (-qb + np.sqrt(qb * qb - 4 * qa * qc)) / (2 * qa)
    depths = [round(float(v), 3) for v in k * c]
    assert abs(crash3_energy(w, depths, a, b) - energy) < 0.02 * energy
    return depths


def variant(document: dict, keep: tuple[str, ...]) -> dict:
    """The scenario document with only the evidence ``keep`` names."""
    document = copy.deepcopy(document)
    full = document.pop("evidence")
    evidence: dict = {}
    if "edr_speed_A" in keep:
        evidence.setdefault("edr", {}).setdefault("A", {}).update(
            speed_kmh=full["edr"]["A"]["speed_kmh"], speed_sd_kmh=full["edr"]["A"]["speed_sd_kmh"])
    if "edr_delta_v" in keep:
        for side in ("A", "B"):
            evidence.setdefault("edr", {}).setdefault(side, {}).update(
                {k: full["edr"][side][k] for k in ("delta_v_kmh", "delta_v_sd_fraction")})
    if "marks" in keep:
        evidence["marks"] = full["marks"]
    if "crush" in keep:
        evidence["crush"] = full["crush"]
    if evidence:
        document["evidence"] = evidence
    return document


def run_posterior(path: Path, out: Path, workers: int) -> dict:
    """``crashrecon posterior`` at its defaults; the numbers of the table from its record."""
    command = [sys.executable, "-m", "crashrecon.tools.cli", "posterior", str(path), "--out",
               str(out), "--workers", str(workers), "--quiet"]
    started, cpu = time.perf_counter(), _children_cpu()
    done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True)
    seconds, cpu_s = time.perf_counter() - started, _children_cpu() - cpu
    if done.returncode not in (0, 1):
        raise SystemExit(f"{' '.join(command)} failed:\n{done.stderr}")
    record = json.loads((out / "posterior.json").read_text(encoding="utf-8"))
    widths = {n: record["parameters"][n]["interval_90"] for n in ("V_A", "V_B")}
    d = record["diagnostics"]
    return {"interval_90": widths, "median": {n: record["parameters"][n]["median"]
                                              for n in ("V_A", "V_B")},
            "crashes": d["evaluations"], "seconds": seconds, "wall_s": record["wall_s"],
            "cpu_s": cpu_s,
            "converged": d["converged"], "r_hat_max": d["r_hat_max"], "ess_min": d["ess_min"],
            "evidence": record.get("evidence", []),
            "command": "crashrecon posterior " + " ".join(command[4:])}


def _children_cpu() -> float:
    """[s] CPU time of the finished child processes (and theirs: the sampler's workers)."""
    import resource

    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


COST_VARIANTS = ("rest poses alone", "+ two mark points")


def cost(out: Path) -> dict:
    """The posteriors without and with the marks again, one worker each, with CPU seconds:
    on a shared machine the CPU time says the cost, the wall time the load."""
    document = yaml.safe_load(WITH_EVIDENCE.read_text(encoding="utf-8"))
    keep = dict(VARIANTS)
    measured = {}
    for name in COST_VARIANTS:
        folder = out / ("cost_" + name.replace(" ", "_").replace("+", "plus"))
        path = out / f"{folder.name}.yaml"
        out.mkdir(parents=True, exist_ok=True)
        path.write_text(yaml.safe_dump(variant(document, keep[name]), sort_keys=False),
                        encoding="utf-8")
        measured[name] = run_posterior(path, folder, workers=1)
        print(f"{name}: {measured[name]['crashes']} crashes, {measured[name]['cpu_s']:.0f} s "
              "CPU", flush=True)
    (out / "cost.json").write_text(json.dumps(measured, indent=1), encoding="utf-8")
    return measured


def widths(out: Path, workers: int, doc: Path, calibration: Path | None = None) -> None:
    document = yaml.safe_load(WITH_EVIDENCE.read_text(encoding="utf-8"))
    results = []
    for name, keep in VARIANTS:
        folder = out / name.replace(" ", "_").replace("+", "plus")
        path = out / f"{folder.name}.yaml"
        out.mkdir(parents=True, exist_ok=True)
        path.write_text(yaml.safe_dump(variant(document, keep), sort_keys=False),
                        encoding="utf-8")
        result = run_posterior(path, folder, workers)
        results.append((name, keep, result))
        print(f"{name}: {result['interval_90']} {result['crashes']} crashes "
              f"{result['seconds']:.0f} s", flush=True)
    kernel = kernel_cost()
    (out / "widths.json").write_text(json.dumps(
        {"variants": [{"variant": n, "keep": k, **r} for n, k, r in results], "kernel": kernel},
        indent=1), encoding="utf-8")
    doc.write_text(render(results, workers, kernel, calibration), encoding="utf-8")


def render(results: list, workers: int, kernel: dict, calibration: Path | None = None) -> str:
    lines = ["| evidence in the posterior | V_A median [90 %] m/s | width | V_B median [90 %] m/s "
             "| width | crashes | seconds | R-hat max, ESS min |",
             "|---|---|---|---|---|---|---|---|"]
    for name, _, r in results:
        cells = []
        for n in ("V_A", "V_B"):
            low, high = r["interval_90"][n]
            cells += [f"{r['median'][n]:.2f} [{low:.2f}, {high:.2f}]", f"{high - low:.2f}"]
        conv = f"{r['r_hat_max']:.4f}, {r['ess_min']:.0f}" + ("" if r["converged"] else
                                                               " (not converged)")
        lines.append(f"| {name} | {' | '.join(cells)} | {r['crashes']} | {r['seconds']:.0f} "
                     f"| {conv} |")
    table = "\n".join(lines)
    fit = _fit_table(results[-1][2]["evidence"])
    return DOCUMENT.format(table=table, fit=fit, workers=workers,
                           command=results[-1][2]["command"],
                           cost=_cost_sentence(results, _saved_cost()) + "\n\n"
                           + _kernel_sentence(kernel),
                           calibration=_calibration_text(calibration),
                           crush_note=_crush_note())


def _crush_note() -> str:
    """How far this twin's drawn crush energies lie from the energy its truth dissipates."""
    scenario = load_scenario(WITH_EVIDENCE)
    lost = float(quantities_of_rows(scenario, named_to_row(TRUTH)[None, :]).energy_lost[0])
    crush = scenario.evidence.items()[-1] if scenario.evidence else None
    if crush is None or crush.kind != "crush_energy":
        return ""
    z = (crush.measured - lost) / crush.sd
    return (f"The crush energies drawn for this twin add up to {crush.measured / 1000:.1f} kJ, "
            f"against the {lost / 1000:.1f} kJ the true impact dissipates ({z:+.1f} of their "
            "sd): an honest draw of the stated noise, and the posterior with the crush follows "
            "it to lower speeds.")


NOT_RUN = (
    "Not run yet. A calibration with every kind of evidence present (at least 100 twins, the "
    "evidence of each drawn from its own truth, coverage at 50/90/95 % against the binomial "
    "band, as [calibration.md](calibration.md)) is `crashrecon calibrate "
    "scenarios/tbone_evidence.yaml --twins 100`; until it has been run, the coverage of "
    "intervals with evidence is not measured, only that of the rest poses alone.")


def _calibration_text(path: Path | None) -> str:
    """The coverage table of a (possibly partial) ``crashrecon calibrate`` run, said as such."""
    if path is None or not path.exists():
        return NOT_RUN
    record = json.loads(path.read_text(encoding="utf-8"))
    summary = record["calibration"]
    done, asked = record["twins_done"], record["twins_requested"]
    lines = ["| parameter | 50 % covered | 90 % covered | 95 % covered |", "|---|---|---|---|"]
    for name, entry in summary["parameters"].items():
        cells = []
        for level in ("50", "90", "95"):
            c = entry["coverage"][level]
            flag = "" if c["verdict"] == "within the band" else " (outside)"
            cells.append(f"{c['covered']}/{done} [band {c['band'][0]}-{c['band'][1]}]{flag}")
        lines.append(f"| {name} | {' | '.join(cells)} |")
    cells = [entry["coverage"][level]["verdict"] for entry in summary["parameters"].values()
             for level in ("50", "90", "95")]
    outside = sum(verdict != "within the band" for verdict in cells)
    chance = (f"{outside} of the {len(cells)} cells lie outside their band; each band holds "
              f"95 % of the counts a calibrated posterior gives, so about "
              f"{0.05 * len(cells):.1f} would lie outside by chance alone.")
    command = " ".join(record["command_line"])
    status = (f"**Partial: {done} of the {asked} twins asked for** (the run was stopped at the "
              "session's time limit), so this is not yet the calibration the issue asks for "
              "(at least 100 twins); the bands are those of "
              f"{done} twins. The twins are kept in `data/evidence_calibration_tbone.jsonl.gz`: "
              "unpack them (`python -m tools.studies.calibration unpack "
              "data/evidence_calibration_tbone.jsonl.gz out/calibration_evidence`) and run the "
              "command above with `--resume` to continue.") if done < max(asked, 100) else (
        f"{done} twins.")
    return (f"`{command}` ({record['options']['posterior']['sampler']}, the posterior's "
            f"default budget unless the command line says otherwise). {status} Converged "
            f"posteriors: {summary['converged']} of {done}; misfits: {summary['misfit']}.\n\n"
            + "\n".join(lines) + "\n\n" + chance)


def _saved_cost() -> dict | None:
    path = ROOT / "out" / "evidence" / "cost.json"
    return json.loads(path.read_text(encoding="utf-8")) if path.exists() else None


def _kernel_sentence(kernel: dict) -> str:
    plain, marked = (kernel["seconds"][k] for k in ("without marks", "with two marks"))
    return (f"The kernel alone: {kernel['rows']} cases of the posterior with all of the "
            f"evidence (impulse and run-out of both cars, one thread, best of 3) take "
            f"{plain:.2f} s without marks and {marked:.2f} s with the two marks "
            f"({100 * (marked / plain - 1):+.0f} %). Without marks the run-out goes through "
            "the plain kernel, whose arithmetic is that of the code before the evidence (the "
            "draws of a posterior without evidence are byte-equal, tests/test_evidence.py): "
            "marks cost nothing when there are none.")


def kernel_cost(rows: int = 2000, repeats: int = 3) -> dict:
    """Seconds of the batch run-out of ``rows`` posterior-like cases, without and with the
    two marks (best of ``repeats``, one thread): the kernel's own cost of the marks."""
    from crashrecon.identify.posterior.evidence_terms import mark_layout
    from crashrecon.sim.batch import set_kernel_threads, warm_up
    from crashrecon.sim.case import simulate_cases

    scenario = load_scenario(WITH_EVIDENCE)
    draws = np.loadtxt(ROOT / "out" / "evidence" / "all_of_them" / "draws.csv", delimiter=",",
                       skiprows=1, usecols=range(13))
    picked = draws[np.arange(rows) % draws.shape[0]]
    set_kernel_threads(1)
    warm_up(marks=True)
    seconds = {}
    for name, layout in (("without marks", None), ("with two marks", mark_layout(scenario))):
        best = float("inf")
        for _ in range(repeats):
            started = time.perf_counter()
            simulate_cases(scenario, picked, marks=layout)
            best = min(best, time.perf_counter() - started)
        seconds[name] = best
    return {"rows": rows, "seconds": seconds}


def _cost_sentence(results: list, measured: dict | None = None) -> str:
    """Crashes and seconds per posterior without marks and with them."""
    if measured:
        rest, marks = (measured[n] for n in COST_VARIANTS)
        per = {n: 1000 * measured[n]["cpu_s"] / measured[n]["crashes"] for n in COST_VARIANTS}
        return (f"Measured again on one worker (`--workers 1`), CPU seconds of the whole "
                f"command: rest poses alone {rest['crashes']} crashes, {rest['cpu_s']:.0f} s CPU "
                f"({per[COST_VARIANTS[0]]:.2f} ms a crash), sampler wall {rest['wall_s']:.0f} "
                f"s; with the two mark points {marks['crashes']} crashes, {marks['cpu_s']:.0f} s "
                f"CPU ({per[COST_VARIANTS[1]]:.2f} ms a crash, the pictures' 200 pymunk paths "
                f"included), sampler wall {marks['wall_s']:.0f} s. The crashes are exact; the "
                "seconds were measured on a machine shared with other work.")
    by_name = {name: r for name, _, r in results}
    rest, marks = by_name["rest poses alone"], by_name["+ two mark points"]
    speed = {n: by_name[n]["crashes"] / by_name[n]["wall_s"] for n in by_name}
    return (f"Rest poses alone: {rest['crashes']} crashes in {rest['wall_s']:.0f} s "
            f"({speed['rest poses alone']:.0f} crashes/s); with the two mark points: "
            f"{marks['crashes']} crashes in {marks['wall_s']:.0f} s "
            f"({speed['+ two mark points']:.0f} crashes/s). Seconds are the sampler's own "
            "(`wall_s`), on a machine shared with other work, so they say the order of the "
            "cost, not a benchmark; the crashes are exact.")


def _fit_table(entries: list) -> str:
    lines = ["| # | kind | vehicle | measured | predicted median [90 %] | z | p |",
             "|---|---|---|---|---|---|---|"]
    decimals = {"km/h": 1, "m": 2, "J": 0}
    for i, e in enumerate(entries):
        what = e["kind"] + (f" {e['component']}" if "component" in e else "") + (
            f" {e['wheel']} at {tuple(e['point_m'])}" if "wheel" in e else "")
        p, d = e["predicted"], decimals[e["unit"]]
        low, high = p["interval_90"]
        lines.append(f"| {i} | {what} | {e['vehicle']} | {e['measured']:.{d}f} {e['unit']} | "
                     f"{p['median']:.{d}f} [{low:.{d}f}, {high:.{d}f}] | {e['z']:.2f} | "
                     f"{e['p_value']:.2f} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="what", required=True)
    again = sub.add_parser("cost", help="the posteriors without and with marks, CPU seconds")
    again.add_argument("--out", type=Path, default=ROOT / "out" / "evidence")
    make = sub.add_parser("scenario", help="print the twin's evidence section")
    make.add_argument("--seed", type=int, default=29)
    table = sub.add_parser("widths", help="run the posteriors, write docs/evidence.md")
    table.add_argument("--out", type=Path, default=ROOT / "out" / "evidence")
    table.add_argument("--workers", type=int, default=2)
    table.add_argument("--doc", type=Path, default=DOC)
    table.add_argument("--calibration", type=Path, default=None,
                       help="a crashrecon calibrate folder's calibration.json to report")
    table.add_argument("--kernel-only", action="store_true",
                       help="keep the posteriors of --out's widths.json, measure the kernel again")
    section = sub.add_parser("calibration", help="rewrite the calibration section of the doc "
                             "alone, from a calibrate folder's calibration.json")
    section.add_argument("path", type=Path)
    section.add_argument("--doc", type=Path, default=DOC)
    args = parser.parse_args(argv)
    if args.what == "calibration":
        text = args.doc.read_text(encoding="utf-8")
        head = text[:text.index(CALIBRATION_HEADING)]
        args.doc.write_text(f"{head}{CALIBRATION_HEADING}\n\n{_calibration_text(args.path)}\n",
                            encoding="utf-8")
    elif args.what == "cost":
        cost(args.out)
    elif args.what == "scenario":
        print(yaml.safe_dump({"evidence": evidence_from_truth(args.seed)}, sort_keys=False,
                             default_flow_style=None))
    elif args.kernel_only:
        saved = json.loads((args.out / "widths.json").read_text(encoding="utf-8"))
        if isinstance(saved, list):  # a file written before the kernel was measured
            saved = {"variants": saved}
        results = [(v["variant"], tuple(v["keep"]), v) for v in saved["variants"]]
        kernel = kernel_cost()
        saved["kernel"] = kernel
        (args.out / "widths.json").write_text(json.dumps(saved, indent=1), encoding="utf-8")
        args.doc.write_text(render(results, args.workers, kernel, args.calibration),
                            encoding="utf-8")
    else:
        widths(args.out, args.workers, args.doc, args.calibration)


if __name__ == "__main__":
    main()
