"""crashrecon compare: which reading of the same evidence is more probable (compare.json).

Each scenario's nested posterior is run (into ``DIR/<k>-<name>/``, as ``crashrecon
posterior`` writes it) or read (``--from``, matched to its scenario by the SHA-256 the
record holds); their evidences log Z give the posterior probability of each reading and the
Bayes factor of each pair (identify.posterior.model_comparison, docs/compare.md).
Everything is checked before any work: scenarios whose data differ, a record that is not a
finished nested (or importance) posterior of one of the scenarios, bad prior odds, all end
with exit 2.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import sys
from pathlib import Path

from crashrecon.identify.posterior.model_comparison import (
    bayes_factors,
    data_difference,
    posterior_probabilities,
)
from crashrecon.identify.posterior.options import NestedOptions
from crashrecon.sim.scenario import Scenario, load_scenario
from crashrecon.tools.outdir import claim_output_folder
from crashrecon.tools.output import (
    UsageError,
    check_schema,
    finite_number,
    provenance,
    read_json,
    write_json,
)

# the budget of a posterior compare runs: crashrecon posterior's default (a Bayes factor from
# log Z needs the runs to agree, which the default's convergence rule checks)
RUN_OPTIONS = NestedOptions()
# samplers whose records carry the evidence log Z with its error; a posterior compare runs
# itself is nested (the importance sampler's calibration on JARI 1 is not in band yet,
# docs/calibration.md), but a finished importance record may be read with --from
EVIDENCE_SAMPLERS = ("nested", "importance")
NAME = "compare"
HELP = ("Compare readings of the same evidence (scenarios that differ only in how the data are "
        "read) by their nested-sampling evidence: posterior probabilities and Bayes factors.")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenarios", nargs="+", metavar="SCENARIO",
                        help="two or more scenario files with the same data (rest poses, error "
                        "model, evidence)")  # fmt: skip
    parser.add_argument("--from", dest="records", action="append", default=[],
                        metavar="POSTERIOR.json",
                        help="a nested (or importance) posterior.json of one of the scenarios "
                        "(matched by its "
                        "scenario_sha256), read instead of running it; repeatable")  # fmt: skip
    parser.add_argument("--prior-odds", default=None, metavar="LIST",
                        help="prior odds of the scenarios, comma-separated, one each, e.g. "
                        "2,1 (default: equal)")  # fmt: skip
    parser.add_argument("--seed", type=int, default=0,
                        help="seed of the posteriors that are run (default 0)")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                        help="processes of the nested runs (default: all cores); the answer "
                        "does not depend on it")  # fmt: skip
    parser.add_argument("--out", default=None, metavar="DIR",
                        help="output folder (default out/compare)")


def prior_weights(text: str | None, count: int) -> list[float]:
    if text is None:
        return [1.0] * count
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != count:
        raise UsageError(f"--prior-odds {text!r}: {len(parts)} value(s) for {count} scenarios "
                         "(one each)")
    weights = [finite_number(p, f"--prior-odds {text!r}") for p in parts]
    if any(w <= 0 for w in weights):
        raise UsageError(f"--prior-odds {text!r}: every prior odds must be positive")
    return weights


def check_same_data(scenarios: list[Scenario]) -> None:
    """A Bayes factor compares readings of one data set: refuse scenarios whose data differ."""
    problems = [f"{s.path}: {why}" for s in scenarios[1:]
                if (why := data_difference(scenarios[0], s)) is not None]
    seen: dict[str, str] = {}
    for s in scenarios:
        if s.sha256 in seen:
            problems.append(f"{s.path}: the same file as {seen[s.sha256]}: nothing to compare")
        seen.setdefault(s.sha256, s.path)
    if problems:
        raise UsageError("the scenarios are not readings of the same data, so no Bayes factor "
                         "compares them:\n  " + "\n  ".join(problems))


def evidence_of_record(path: str, scenarios: list[Scenario]) -> tuple[int, dict]:
    """The scenario a --from record belongs to and its evidence; refuses what has none."""
    data = read_json(path, "posterior")
    check_schema(data, path, ("posterior",))
    if data.get("kind") != "posterior":
        raise UsageError(f"{path}: not a posterior record (kind = {data.get('kind')!r})")
    sha = data.get("scenario_sha256")
    matches = [k for k, s in enumerate(scenarios) if s.sha256 == sha]
    if not matches:
        raise UsageError(f"{path}: scenario_sha256 = {str(sha)[:12]}...: the posterior of none "
                         "of the scenarios given (the file changed, or another scenario)")
    options = data.get("options") if isinstance(data.get("options"), dict) else {}
    diagnostics = data.get("diagnostics") if isinstance(data.get("diagnostics"), dict) else {}
    sampler = options.get("sampler")
    if sampler not in EVIDENCE_SAMPLERS:
        raise UsageError(f"{path}: options.sampler = {sampler!r}: only the nested and "
                         "the importance samplers give the evidence log Z a comparison "
                         "needs (emcee gives none); run crashrecon posterior --sampler "
                         "nested")  # fmt: skip
    if data.get("partial"):
        raise UsageError(f"{path}: partial = true: the log Z of an interrupted run is not the "
                         "evidence; resume it first")
    log_z, error = diagnostics.get("log_evidence"), diagnostics.get("log_evidence_error")
    if not all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
               for v in (log_z, error)):
        raise UsageError(f"{path}: diagnostics.log_evidence = {log_z!r}, log_evidence_error = "
                         f"{error!r}: not finite numbers")
    # an importance run handed over to the nested sampler reports the nested run's evidence
    used = (diagnostics["sampler"] if diagnostics.get("sampler") in EVIDENCE_SAMPLERS
            else sampler)
    return matches[0], {"log_evidence": float(log_z), "log_evidence_error": float(error),
                        "converged": bool(diagnostics.get("converged")), "posterior": path,
                        "source": "read", "sampler": used}


def run(args: argparse.Namespace) -> int:
    if len(args.scenarios) < 2:
        raise UsageError(f"compare needs at least two scenarios, got {len(args.scenarios)}")
    if args.seed < 0:
        raise UsageError(f"--seed {args.seed}: must not be negative")
    if args.workers < 1:
        raise UsageError(f"--workers {args.workers}: must be at least 1")
    scenarios = [load_scenario(path) for path in args.scenarios]
    check_same_data(scenarios)
    weights = prior_weights(args.prior_odds, len(scenarios))
    known: dict[int, dict] = {}
    for path in args.records:
        k, evidence = evidence_of_record(path, scenarios)
        if k in known:
            raise UsageError(f"{path}: a second posterior of {scenarios[k].path} (the first: "
                             f"{known[k]['posterior']})")
        known[k] = evidence
    out = Path(args.out) if args.out else Path("out") / "compare"
    with claim_output_folder(out, NAME):
        for k, scenario in enumerate(scenarios):
            if k not in known:
                evidence = run_posterior(scenario, k, args, out)
                if evidence is None:
                    print("stopped: compare.json not written", file=sys.stderr)
                    return 130
                known[k] = evidence
        record = compare_record(scenarios, [known[k] for k in range(len(scenarios))], weights,
                                args)
        write_json(out / "compare.json", record)
    print(terminal_table(record, out))
    return 0


def run_posterior(scenario: Scenario, k: int, args, out: Path) -> dict | None:
    """The scenario's nested posterior at the command's defaults, written as posterior writes it."""
    from crashrecon.identify.posterior.likelihood import PosteriorError
    from crashrecon.identify.posterior.run import sample_posterior
    from crashrecon.tools.commands.identify import choose_bounds
    from crashrecon.tools.commands.posterior import options_record, posterior_record, write_outputs
    from crashrecon.tools.interrupt import stop_on_signals

    folder = out / f"{k + 1}-{Path(scenario.path).stem}"
    folder.mkdir(parents=True, exist_ok=True)
    options = dataclasses.replace(RUN_OPTIONS, seed=args.seed, workers=args.workers)
    bounds, bounds_source = choose_bounds(scenario, "scenario")
    print(f"{scenario.path}: running its nested posterior into {folder}", file=sys.stderr)
    with stop_on_signals() as stop:
        try:
            posterior = sample_posterior(scenario, options, bounds=bounds, should_stop=stop)
        except PosteriorError as exc:
            raise UsageError(f"{scenario.path}: {exc}") from None
    if posterior.partial or stop():
        return None
    command = ["posterior", scenario.path, f"--seed={args.seed}", f"--workers={args.workers}",
               f"--out={folder}"]
    record, _ = posterior_record(scenario, posterior, bounds, bounds_source, {},
                                 options_record(options, None), scenario.path,
                                 command_line=command)
    write_outputs(folder, scenario, posterior, record)
    d = record["diagnostics"]
    return {"log_evidence": d["log_evidence"], "log_evidence_error": d["log_evidence_error"],
            "converged": bool(d["converged"]), "posterior": str(folder / "posterior.json"),
            "source": "run", "sampler": "nested"}


def compare_record(scenarios: list[Scenario], evidences: list[dict], weights: list[float],
                   args) -> dict:
    names = [s.name for s in scenarios]
    log_z = [e["log_evidence"] for e in evidences]
    errors = [e["log_evidence_error"] for e in evidences]
    p, p_error = posterior_probabilities(log_z, errors, weights)
    total = sum(weights)
    models = [{"name": s.name, "scenario": s.path, "scenario_sha256": s.sha256,
               "log_evidence": e["log_evidence"], "log_evidence_error": e["log_evidence_error"],
               "prior_probability": w / total, "posterior_probability": float(pk),
               "posterior_probability_error": float(ek), "converged": e["converged"],
               "posterior": e["posterior"], "source": e["source"], "sampler": e["sampler"],
               "scenario_document": s.document}
              for s, e, w, pk, ek in zip(scenarios, evidences, weights, p, p_error, strict=True)]
    warnings = [f"{m['name']}: its posterior has not converged; its log Z is less sure than "
                "its error says" for m in models if not m["converged"]]
    record = {
        "models": models,
        "bayes_factors": bayes_factors(names, log_z, errors),
        "prior_odds": "equal" if args.prior_odds is None else args.prior_odds,
        "data": "the same rest poses, error model and evidence in every scenario (checked)",
        "warnings": warnings,
        **provenance(scenario_path=None, scenario_sha256=None, seed=args.seed, kind="compare"),
    }
    record["scenario"] = [s.path for s in scenarios]
    record["scenario_sha256"] = [s.sha256 for s in scenarios]
    return record


def terminal_table(record: dict, out: Path) -> str:
    width = max(len(m["name"]) for m in record["models"]) + 2
    lines = [f"{'model':<{width}}{'log Z':>10}{'+-':>7}{'prior':>8}{'P(model | data)':>18}"]
    for m in record["models"]:
        lines.append(f"{m['name']:<{width}}{m['log_evidence']:>10.2f}"
                     f"{m['log_evidence_error']:>7.2f}{m['prior_probability']:>8.2f}"
                     f"{m['posterior_probability']:>11.3f} +- "
                     f"{m['posterior_probability_error']:.3f}")
    for b in record["bayes_factors"]:
        lines.append(f"B({b['numerator']} : {b['denominator']}) = exp({b['log_bayes_factor']:.2f}"
                     f" +- {b['log_bayes_factor_error']:.2f}) = {b['bayes_factor']:.3g}: "
                     f"{b['grade']}, for {b['favours']}")
    lines += [f"warning: {w}" for w in record["warnings"]]
    lines.append(f"wrote {out}/compare.json")
    return "\n".join(lines)
