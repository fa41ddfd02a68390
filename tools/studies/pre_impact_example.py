"""The worked examples of docs/pre_impact.md and docs/compare.md, run and written.

    python -m tools.studies.pre_impact_example [--out out/worked] [--workers 1]
        [--pre-impact-only]

1. ``crashrecon posterior scenarios/worked/jari1_braking.yaml --seed 0`` (JARI 1 with a
   hypothetical pre_impact section) with ``--exceed V0_A=13.89 --exceed V_A=13.89``;
2. the report's time-distance diagram of A, saved as docs/pre_impact_jari1_A.png;
3. ``crashrecon compare`` of that reading (both cars' front wheels locked, as
   scenarios/jari1.yaml reads Appendix 2) against B's wheels rolling and against B's yaw at
   impact read as 178 deg, reading the first posterior with ``--from`` and running the other
   two at the command's defaults;
4. both documents, from the records.

A step whose record is already in ``--out`` for the same scenario file (its SHA-256) is not
run again: the same command and seed give the same bytes (docs/reproducibility.md).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from crashrecon.sim.scenario import load_scenario
from crashrecon.tools.cli import main as crashrecon

from tools.studies.pinned import restart_pinned

BRAKING = "scenarios/worked/jari1_braking.yaml"
ROLLING = "scenarios/worked/jari1_b_rolling.yaml"
YAW178 = "scenarios/worked/jari1_b_yaw178.yaml"
FIGURE = Path("docs/pre_impact_jari1_A.png")
KMH = 3.6
TABLE_HEAD = ("| vehicle | V at impact | V0 at braking onset | perception distance D | "
              "S at the limit | P(V0 > 50 km/h) | P(avoidable at the limit) | "
              "P(avoidable \\| speeding) |\n|---|---|---|---|---|---|---|---|")


def posterior_command(out: Path, workers: int) -> list[str]:
    return ["posterior", BRAKING, "--seed", "0", "--workers", str(workers), "--quiet",
            "--exceed", "V0_A=13.89", "--exceed", "V_A=13.89", "--out", str(out / "braking")]


def compare_command(out: Path, workers: int) -> list[str]:
    return ["compare", BRAKING, ROLLING, YAW178, "--from",
            str(out / "braking" / "posterior.json"), "--seed", "0", "--workers", str(workers),
            "--out", str(out / "compare")]


def up_to_date(record: Path, scenarios: list[str]) -> bool:
    if not record.exists():
        return False
    data = json.loads(record.read_text(encoding="utf-8"))
    shas = data["scenario_sha256"]
    wanted = [load_scenario(s).sha256 for s in scenarios]
    return (shas if isinstance(shas, list) else [shas]) == wanted


def run_posterior(out: Path, workers: int) -> dict:
    posterior = out / "braking" / "posterior.json"
    if not up_to_date(posterior, [BRAKING]):
        assert crashrecon(posterior_command(out, workers)) == 0
    return json.loads(posterior.read_text(encoding="utf-8"))


def run(out: Path, workers: int) -> tuple[dict, dict]:
    posterior = run_posterior(out, workers)
    compared = out / "compare" / "compare.json"
    if not up_to_date(compared, [BRAKING, ROLLING, YAW178]):
        assert crashrecon(compare_command(out, workers)) == 0
    save_diagram(out / "braking")
    return posterior, json.loads(compared.read_text(encoding="utf-8"))


def save_diagram(folder: Path) -> None:
    from crashrecon.tools.render.pre_impact_plots import time_distance_figure
    from crashrecon.tools.render.pre_impact_report import read_columns

    record = json.loads((folder / "posterior.json").read_text(encoding="utf-8"))
    columns = read_columns(folder / "draws.csv")
    fig = time_distance_figure(columns, "A", record["pre_impact"]["A"]["speed_limit_mps"],
                               title="JARI 1 braking (hypothetical): A's approach to O")
    fig.savefig(FIGURE, dpi=80, metadata={"Software": None})


# ---- docs/pre_impact.md -----------------------------------------------------------------------


def kmh(v: float) -> str:
    return f"{v * KMH:.1f}"


def interval_kmh(entry: dict, level: str) -> str:
    low, high = entry[f"interval_{level}"]
    return f"{kmh(low)}-{kmh(high)}"


def p_text(entry: dict, key: str) -> str:
    value, error = entry[key], entry["mc_error"][key]
    if value is None:
        return "not defined (no draw speeding)"
    places = 2 if error >= 0.005 else 3
    return f"{value:.{places}f} ± {error:.{places}f}"


def pre_impact_doc(posterior: dict, out: Path) -> str:
    rows = []
    for side in ("A", "B"):
        e = posterior["pre_impact"][side]
        v0, dist = e["speed_at_braking_onset_mps"], e["perception_distance_m"]
        v = e["speed_at_impact_mps"]
        rows.append(f"| {side} | {kmh(v['median'])} ({interval_kmh(v, '90')}) | "
                    f"**{kmh(v0['median'])}** ({interval_kmh(v0, '50')}; "
                    f"{interval_kmh(v0, '90')}; {interval_kmh(v0, '95')}) | "
                    f"{dist['median']:.1f} ({dist['interval_90'][0]:.1f}-"
                    f"{dist['interval_90'][1]:.1f}) | "
                    f"{e['stopping_distance_at_limit_m']['median']:.1f} | "
                    f"{p_text(e, 'p_speeding')} | {p_text(e, 'p_avoidable_at_limit')} | "
                    f"{p_text(e, 'p_necessity')} |")
    d = posterior["diagnostics"]
    convergence = (f"The posterior: {'converged' if d['converged'] else 'NOT converged'} "
                   f"(R-hat max {d['r_hat_max']:.3f}, ESS min {d['ess_min']:.0f}, {d['runs']} "
                   f"runs, {d['evaluations']} simulated crashes)")
    exceed = posterior["exceedance"]
    text = f"""# Before the impact: speed at braking onset, and would it have happened at the limit?

Generated by `python -m tools.studies.pre_impact_example` (the worked example) from the
records it writes under `{out}`; the method sections are part of the same script. Do not
edit by hand.

The posterior ends at the impact: the speeds, directions and yaw rates just before it. The
questions a court asks are about the seconds before: how fast was the car when the driver
started braking; was that over the limit; and at the limit, from the moment the driver
perceived the danger, would the car have stopped before the point of impact? This is the
"but for" test as Davis (2003, "Bayesian reconstruction of traffic accidents", Law,
Probability and Risk 2:69-89) frames it over a posterior: the *probability of necessity*
is the probability that the crash would not have happened at the limit, given that the
driver was speeding.

## The scenario section

An optional `pre_impact:` section gives, per vehicle, the braking distance `d` before O
(`braking_distance_m`: the skid or ABS marks), the drag factor `mu` on it (`drag_factor`:
deceleration over g), the perception-reaction time `t_r` (`reaction_time_s`) and the speed
limit (`speed_limit_kmh`). Each of the first three is a number (exact) or a prior:
`{{uniform: [low, high]}}`, `{{normal: [mean, sd]}}` or `{{lognormal: [median,
sigma_of_log]}}`. A vehicle without the section gets none of what follows.

```yaml
pre_impact:
  A:
    braking_distance_m: {{normal: [14.0, 0.5]}}   # skid marks before O
    drag_factor: {{uniform: [0.55, 0.75]}}        # deceleration over g on that distance
    reaction_time_s: {{lognormal: [1.5, 0.25]}}   # perception-reaction time
    speed_limit_kmh: 50
```

Refused, with the file, the key and the value, exit code 2 (`crashrecon check` lists them
all): an unknown key, a missing one, a negative distance or time, a drag factor outside
(0, 1.5], inverted uniform bounds, NaN or infinity, a normal sd or a lognormal sigma that
is not positive, a normal mean or a lognormal median outside the quantity's range.

## The model, per posterior draw

For each kept posterior draw, `d`, `mu` and `t_r` are drawn from their priors, and with
the draw's speed at impact `V` (its `V_A` or `V_B`), the limit `v_L` and g = 9.81 m/s²:

- speed at braking onset `V0 = sqrt(V² + 2 mu g d)` (constant deceleration mu g over d,
  Fricke & Baker, *Traffic Accident Reconstruction*);
- perception distance `D = V0 t_r + d`: where the car was when the driver perceived;
- stopping distance at the limit from the same point, with the same `t_r` and `mu`:
  `S = v_L t_r + v_L² / (2 mu g)`;
- `avoidable` when `S < D`.

Reported per vehicle (posterior.json `pre_impact.A`, `.B`; [outputs.md](outputs.md)): V0
and D with their medians and 50/90/95 % intervals, `P(V0 > v_L)` (`p_speeding`),
`P(avoidable)` (`p_avoidable_at_limit`) and `P(avoidable | V0 > v_L)` (`p_necessity`),
each with its Monte Carlo error; draws.csv gains the columns `braking_distance_A_m`,
`drag_factor_A`, `reaction_time_A_s`, `V0_A`, `perception_distance_A_m`, `avoidable_A`;
`--exceed V0_A=13.89` asks P(V0_A > 13.89 m/s) like any parameter; the report gains
"Before the impact" with the time-distance diagram and each probability in one sentence.

## Decisions where the issue is silent

- **The pre-impact quantities are not informed by the rest poses.** Nothing after the
  impact depends on how the car braked before it, so their posterior is their prior: they
  are drawn independently of each other and of the posterior draw, and paired with its V.
  An EDR speed (the evidence issue) is the speed at impact: it informs V through the
  posterior and changes nothing here.
- **Each posterior point carries its own draws.** `d`, `mu` and `t_r` of a draw come from
  numpy's SeedSequence, seeded from the run's seed, the vehicle
  (`identify.posterior.pre_impact.PRE_IMPACT_STREAM`) and the draw's 13 values themselves
  (`row_uniforms`): the same point gets the same draws wherever it appears (twice in the
  kept resample, in a nested run and in the merged runs). The same scenario and seed give
  the same draws.csv whatever the `--workers` and the machine, and a scenario without the
  section gives byte for byte what it gave before the section existed (both are tests).
- **Priors are cut to the physical range.** A normal or lognormal is truncated to the
  quantity's range (distance and time at least 0, drag factor in (0, 1.5]) and sampled by
  its inverse CDF: a negative distance is not a possible value, however unlikely. Above
  1.5 g no tyre on a road brakes a car; the upper limits of 1000 m and 10 s only catch unit
  slips.
- **The speed limit is a number**, not a prior: it is the law at the place, not a
  measurement.
- **A braking distance of 0** is allowed: no marks, V0 = V.
- **"Speeding" is V0 > v_L**: the speed kept through the reaction time, so the speed at
  perception as well.
- **Avoidable means stopping before O.** Where the other vehicle would have been when a
  slower car arrived is not modelled; a car that reaches O later, at a lower speed, counts
  as not avoidable. This is the narrower of the two "but for" readings and says so.
- **Avoidable implies speeding.** With V0 <= v_L, `S >= v_L t_r + V0² / (2 mu g) > V0 t_r
  + d = D` (since V0² > 2 mu g d), so nothing is avoidable without speeding and
  `p_necessity = p_avoidable / p_speeding`; it is null when no draw is speeding.
- **Monte Carlo errors** (`approach_errors`), measured as the parameters' are
  ([posterior.md](posterior.md), "Monte Carlo error"; [reproducibility.md](reproducibility.md)):
  V0, D, S and the three probabilities are computed on each independent nested run (or
  importance repeat) alone, every point with its own draws, and their spread over the runs
  is the merged figure's error; emcee's come from its chain (ArviZ's quantile and mean
  errors). Because a point's draws are a function of the point, the kept draws are a
  resample of the runs' derived values as they are of the parameters, and the resample's
  own error is added the same way. A probability's floor uses Laplace's share
  `q = (p n + 1) / (n + 2)`, so 0 or 1 does not claim an error of 0; `p_necessity` is a
  ratio, P(avoidable and speeding) / P(speeding), taken per run, and its floor counts only
  the speeding draws. Tested over repetitions of a sampler whose spread is known
  (`tests/test_mc_error.py`: sd over repetitions / mean reported error 0.81-0.94 for the
  median, interval ends and a conditional probability). Where a sampler gives no measure,
  `mc_error_method` says `effective draws`: the smaller of the bulk ESS of V and the kept
  draws, 1.25 sd / sqrt(n) for a median and `sqrt(q (1 - q) / n)` for a probability.

## Worked example: JARI 1 with a hypothetical approach

`scenarios/worked/jari1_braking.yaml` is `scenarios/jari1.yaml` with a `pre_impact:`
section. The JARI test was driven into the impact and nothing braked before it; the section
reads the crash as if it had happened on a road with a 50 km/h limit, with marks measured
before O, every value a prior with its reason beside it in the file:

- A: marks of 8.0 m (normal, sd 0.3 m: where a fading mark starts), drag factor uniform on
  [0.55, 0.70] (all wheels braking on dry travelled asphalt above 30 mph, Baker), reaction
  time lognormal with median 1.5 s and sd of the log 0.25 (a surprise, Green 2000; 90 % in
  1.0-2.3 s);
- B: marks of 4.0 m (sd 0.3 m), drag factor uniform on [0.40, 0.55] (only the front wheels
  locked: the front axle carries 59 % of the weight), the same reaction time.

    crashrecon {' '.join(posterior_command(out, 1))}

{convergence}. Speeds in km/h, the median with the 90 % interval (V0: 50 %; 90 %; 95 %);
distances in m; probabilities with their Monte Carlo error:

{TABLE_HEAD}
{chr(10).join(rows)}

`--exceed`: P(V0_A > 13.89 m/s) = {exceed['V0_A>13.89']:.3f} at braking onset, against
P(V_A > 13.89 m/s) = {exceed['V_A>13.89']:.3f} at the impact: the speed at the impact
alone would understate the question of the limit.

![A's approach](pre_impact_jari1_A.png)

Distance of A before O against the time since perception: the reconstructed approach
(blue) keeps V0 for the reaction time, then brakes to V at O; the same driver at 50 km/h
from the same point (green) stops D - S before O, or passes it when S > D (below 0).

In words, for A: the probability that it was over the limit when it began to brake is
{p_text(posterior['pre_impact']['A'], 'p_speeding')}; at the limit it would have stopped
short of O in {100 * posterior['pre_impact']['A']['p_avoidable_at_limit']:.0f} % of the
reconstructions, and in the others it would still have reached O, later and slower. Given
that it was speeding, the probability that the crash would not have happened at the limit
(the probability of necessity) is {p_text(posterior['pre_impact']['A'], 'p_necessity')}.
For B the same numbers are {p_text(posterior['pre_impact']['B'], 'p_speeding')},
{p_text(posterior['pre_impact']['B'], 'p_avoidable_at_limit')} and
{p_text(posterior['pre_impact']['B'], 'p_necessity')}.

## Validation

The hand cases are tests (`tests/test_pre_impact.py`): V0, D and S against hand numbers,
and avoidability on near-exact evidence (V_A fixed at 12 m/s, exact d = 10 m, mu = 0.7,
t_r = 1 s or 2 s) gives 0 and 1 as the hand computation says. The coverage of V0 on
twins of known pre-impact truth, and compare on twins, are in
[pre_impact_validation.md](pre_impact_validation.md).
"""
    return text


# ---- docs/compare.md --------------------------------------------------------------------------


def compare_doc(compared: dict, out: Path) -> str:
    models = compared["models"]
    rows = [f"| {m['name']} | `{m['scenario']}` | {m['log_evidence']:.2f} ± "
            f"{m['log_evidence_error']:.2f} | {m['posterior_probability']:.3f} ± "
            f"{m['posterior_probability_error']:.3f} | {'yes' if m['converged'] else 'no'} |"
            for m in models]
    pairs = [f"| {b['numerator']} : {b['denominator']} | {b['log_bayes_factor']:.2f} ± "
             f"{b['log_bayes_factor_error']:.2f} | {b['bayes_factor']:.3g} | {b['grade']} |"
             for b in compared["bayes_factors"]]
    by_name = {b["denominator"]: b for b in compared["bayes_factors"]
               if b["numerator"] == models[0]["name"]}
    rolling, yaw = by_name[models[1]["name"]], by_name[models[2]["name"]]

    def odds(b: dict) -> str:
        log_b, err = b["log_bayes_factor"], b["log_bayes_factor_error"]
        return (f"{math.exp(log_b - 2 * err):.2g} to {math.exp(log_b + 2 * err):.2g} "
                "(log B ± 2 errors)")

    return f"""# Which reading of the evidence is more probable: `crashrecon compare`

Generated by `python -m tools.studies.pre_impact_example` from
`{out}/compare/compare.json`; the method section is part of the same script. Do not
edit by hand.

## Method

Two scenarios that differ only in how the evidence is read (B's front wheels locked or
rolling; a minus sign lost from a printed pose) are two models of the same data. The nested
sampler's evidence `Z = ∫ L(θ) p(θ) dθ` of each gives the posterior odds

    P(reading 1 | data) / P(reading 2 | data) = prior odds × Z_1 / Z_2,

`B_12 = Z_1 / Z_2` the Bayes factor; over several readings with prior probabilities π_k,
`P(k | data) = π_k Z_k / Σ_j π_j Z_j` (equal prior odds unless `--prior-odds`). log Z has a
Monte Carlo error (dynesty's, over the merged runs); runs of different scenarios are
independent, so the error of `log B_12` is `sqrt(s_1² + s_2²)` and that of `P(k | data)`
follows from `dP_k / d log Z_j = P_k (δ_kj − P_j)`. Jeffreys' grades name B (or 1/B):
below 3 *barely worth mentioning* (|log B| < 1.1), 3-10 *substantial*, 10-30 *strong*,
30-100 *very strong*, above *decisive*.

Decisions where the issue is silent:

- **The same data** are the measured rest poses, the error model (`uncertainty:`) and an
  `evidence:` section; they must be equal, else compare refuses (exit 2). The error model
  belongs to the data because the likelihood leaves out its normalising constant, which
  cancels only when the sd are the same. Everything else (vehicles, blocked wheels, impact
  poses, bounds, priors, `pre_impact`) is the reading, which is what is compared; a
  `pre_impact` section does not change Z (nothing in it touches the likelihood).
- **Only finished nested or importance posteriors**: an emcee record has no evidence; a
  partial record's log Z is not the evidence of the data; a record is matched to its
  scenario by the SHA-256 it holds, so a record of a changed file is refused. An importance
  record (`--from`, issue 31) gives its log Z and error, or, where it handed over, the
  nested run's; each model in compare.json names its `sampler`. The posteriors compare runs
  itself are nested: the importance sampler's calibration is not yet in band on JARI 1
  ([calibration.md](calibration.md)).
- **The posteriors compare runs** are `crashrecon posterior`'s defaults (4 to 16 runs of 64
  live points, until R-hat and ESS pass), written beside compare.json, so each log Z can be
  audited and re-run; a reading whose posterior did not converge is named in `warnings`.
- **Priors are part of a reading.** Z averages the likelihood over the prior, so a reading
  with wider bounds pays for them (the Occam factor): the yaw-178 reading below has the same
  widths as the file, only moved.

## Worked example: JARI 1

    crashrecon {' '.join(compare_command(out, 1))}

- **JARI 1 braking**: `scenarios/worked/jari1_braking.yaml`, which is
  `scenarios/jari1.yaml` (both cars' front wheels locked, Appendix 2 "Both front") with a
  hypothetical `pre_impact:` section ([pre_impact.md](pre_impact.md)), which does not touch
  Z;
- **JARI 1 B rolling**: B's wheels all rolling;
- **JARI 1 B yaw 178**: B's yaw at impact read as 178° instead of the printed 182° (a lost
  minus sign), the velocity-direction prior and bounds moved with it: one of the readings
  [sign_hypotheses.md](sign_hypotheses.md) left open ("the sign of B's y (0.07 m) and B's
  yaw 182 vs 178 make no difference the rest poses can see").

| reading | scenario | log Z | P(reading \\| data), equal prior odds | converged |
|---|---|---|---|---|
{chr(10).join(rows)}

| Bayes factor | log B | B | Jeffreys |
|---|---|---|---|
{chr(10).join(pairs)}

Locked against rolling: B = {rolling['bayes_factor']:.3g}, {odds(rolling)}: {rolling['grade']},
for {rolling['favours']}. Printed 182° against 178°: B = {yaw['bayes_factor']:.3g},
{odds(yaw)}: {yaw['grade']}, for {yaw['favours']}.

How often the reading that made the data wins, on twins made with the wheels locked, is in
[pre_impact_validation.md](pre_impact_validation.md).
"""


def main() -> None:
    restart_pinned()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out/worked"))
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--pre-impact-only", action="store_true",
                        help="run the posterior and write docs/pre_impact.md alone (the "
                             "compare step's log Z does not depend on the pre-impact draws)")
    args = parser.parse_args()
    if args.pre_impact_only:
        posterior = run_posterior(args.out, args.workers)
        save_diagram(args.out / "braking")
    else:
        posterior, compared = run(args.out, args.workers)
        Path("docs/compare.md").write_text(compare_doc(compared, args.out), encoding="utf-8")
    Path("docs/pre_impact.md").write_text(pre_impact_doc(posterior, args.out), encoding="utf-8")


if __name__ == "__main__":
    main()
