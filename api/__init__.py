"""crashrecon: reconstruction of two-vehicle road collisions from their rest positions.

The public API, for notebooks and scripts.  Each function returns the record the
matching command writes (``replay.json``, ``result.json``, ``posterior.json``), as the
dict ``json.load`` would give, and raises instead of exiting::

    import crashrecon

    scenario = crashrecon.load_scenario("scenarios/jari1.yaml")
    record = crashrecon.posterior(scenario, seed=0, exceed={"V_A": 13.89})
    record["parameters"]["V_A"]["interval_90"]

The record's ``command_line`` is the ``crashrecon`` command that makes the same record,
so a result computed here can be re-run from the shell.  docs/api.md has the details.

Errors: a malformed scenario raises ``ScenarioError`` (``.problems`` lists each file,
key and value); a bad option or an impossible request raises ``UsageError``.
"""

from __future__ import annotations

# First, before anything imports numpy: the pins that make a seed give the same answer
# on any x86-64 CPU (BLAS kernel, numpy SIMD level, numba target; docs/reproducibility.md).
from crashrecon import reproducible  # isort: skip  # noqa: F401

# isort: split
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from crashrecon.sim.scenario import Scenario, ScenarioError
from crashrecon.sim.scenario import load_scenario as _load
from crashrecon.tools.output import UsageError, crashrecon_version

__all__ = ["Scenario", "ScenarioError", "UsageError", "__version__", "load_scenario",
           "point_search", "posterior", "replay"]

__version__ = crashrecon_version()


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file (format: scenarios/README.md)."""
    return _load(path)


def replay(scenario: Scenario | str | Path, parameters: Mapping[str, float] | None = None, *,
           engine: str = "pymunk") -> dict[str, Any]:
    """One simulated case: replay.json's record (``crashrecon replay``).

    ``parameters`` may set any of the 13 unknowns (names in ``crashrecon.sim.conditions``);
    the rest take the middle of their scenario bounds, as in the command.
    """
    from crashrecon.sim.conditions import PARAMETER_NAMES
    from crashrecon.tools.commands.replay import replay_record

    scenario = _scenario(scenario)
    given = dict(parameters or {})
    unknown = sorted(set(given) - set(PARAMETER_NAMES))
    if unknown:
        raise UsageError(f"unknown parameter {unknown[0]!r}; expected one of "
                         f"{', '.join(PARAMETER_NAMES)}")
    if engine not in ("pymunk", "batch"):
        raise UsageError(f"engine {engine!r}: expected 'pymunk' or 'batch'")
    values = {**scenario.middle(), **{k: float(v) for k, v in given.items()}}
    argv = ["replay", scenario.path, *[f"--set={k}={v!r}" for k, v in given.items()],
            f"--engine={engine}"]
    record, _, _ = replay_record(scenario, values, engine, scenario.path, command_line=argv)
    return _as_written(record)


def point_search(scenario: Scenario | str | Path, *, seed: int = 0, samples: int = 4096,
             starts: int = 10, workers: int = 1, bounds: str | None = None) -> dict[str, Any]:
    """The paper's point search: result.json's record (``crashrecon identify``).

    (Named apart from the command: ``crashrecon.identify`` is the sub-package.)

    ``bounds`` is ``"scenario"`` or ``"auto"`` (centred on the momentum estimate); by
    default the scenario's own choice, as in the command.
    """
    import math

    from crashrecon.identify.search.driver import IdentifyOptions, identify
    from crashrecon.identify.search.sample import check_sample_count
    from crashrecon.tools.commands.identify import choose_bounds, confirm_and_record
    from crashrecon.tools.output import provenance

    scenario = _scenario(scenario)
    try:
        check_sample_count(samples)
    except ValueError as exc:
        raise UsageError(f"samples {samples}: {exc}") from None
    _at_least("starts", starts, 1)
    _at_least("workers", workers, 1)
    _at_least("seed", seed, 0)
    mode = _bounds_mode(bounds or scenario.bounds_mode)
    box, box_source = choose_bounds(scenario, mode)
    options = IdentifyOptions(samples=samples, seed=seed, starts=starts, workers=workers)
    found = identify(scenario, box, options)
    if not math.isfinite(found.best_cost):
        raise UsageError(f"{scenario.path}: no physically consistent sample: widen the bounds")
    record, _, _ = confirm_and_record(scenario, found, box, box_source)
    record["interrupted_by"] = None
    argv = ["identify", scenario.path, f"--seed={seed}", f"--samples={samples}",
            f"--starts={starts}", f"--workers={workers}", f"--bounds={mode}"]
    record.update(provenance(scenario_path=scenario.path, scenario_sha256=scenario.sha256,
                             seed=seed, kind="result", command_line=argv))
    return _as_written(record)


def posterior(scenario: Scenario | str | Path, *, sampler: str = "nested", seed: int = 0,
              workers: int = 1, exceed: Mapping[str, float] | None = None,
              bounds: str = "scenario", **budget: float) -> dict[str, Any]:
    """The answer as a distribution: posterior.json's record (``crashrecon posterior``).

    ``sampler`` is ``"nested"`` (the default), ``"emcee"`` or ``"importance"``; ``exceed``
    asks for P(name > value), e.g. ``{"V_A": 13.89}`` (or a pre_impact column,
    ``{"V0_A": 13.89}``).  ``budget`` takes the command's budget options by their Python
    names, each with the command's default: ``draws``, ``target_ess``, and ``live_points``,
    ``walks``, ``max_runs`` (nested), ``walkers``, ``max_steps``, ``start_points`` (emcee) or
    ``repeats``, ``max_rounds``, ``handover`` (importance).
    """
    from crashrecon.identify.posterior.likelihood import PosteriorError
    from crashrecon.identify.posterior.run import sample_posterior
    from crashrecon.tools.commands.identify import choose_bounds
    from crashrecon.tools.commands.posterior import (
        exceedance_names,
        options_record,
        posterior_record,
    )

    scenario = _scenario(scenario)
    _at_least("seed", seed, 0)
    _at_least("workers", workers, 1)
    questions = {str(k): float(v) for k, v in (exceed or {}).items()}
    unknown = sorted(set(questions) - set(exceedance_names(scenario)))
    if unknown:
        raise UsageError(f"exceed: unknown parameter {unknown[0]!r}")
    options = _sampler_options(sampler, seed, workers, budget)
    box, box_source = choose_bounds(scenario, _bounds_mode(bounds))
    try:
        sampled = sample_posterior(scenario, options, bounds=box)
    except PosteriorError as exc:
        raise UsageError(f"{scenario.path}: {exc}") from None
    argv = ["posterior", scenario.path, f"--sampler={sampler}", f"--seed={seed}",
            f"--workers={workers}", f"--bounds={bounds}",
            *[f"--{k.replace('_', '-')}={v!r}" for k, v in budget.items() if k != "handover"],
            *(["--no-handover"] if budget.get("handover") is False else []),
            *[f"--exceed={k}={v!r}" for k, v in questions.items()]]
    record, _ = posterior_record(scenario, sampled, box, box_source, questions,
                                 options_record(options, None), scenario.path,
                                 command_line=argv)
    return _as_written(record)


# the budget options of each sampler: the command's flag (Python name) -> the options field
_BUDGET = {
    "nested": {"draws": "draws", "target_ess": "target_ess", "live_points": "live_points",
               "walks": "walks", "max_runs": "max_runs"},
    "emcee": {"draws": "draws", "target_ess": "target_ess", "walkers": "walkers",
              "max_steps": "max_steps", "start_points": "sobol_points"},
    "importance": {"draws": "draws", "target_ess": "target_ess", "repeats": "repeats",
                   "max_rounds": "max_rounds", "handover": "handover"},
}


def _sampler_options(sampler: str, seed: int, workers: int, budget: Mapping[str, float]):
    """The sampler's options from the budget, checked as the command checks its flags."""
    import dataclasses
    import math

    from crashrecon.identify.posterior.options import (
        EmceeOptions,
        ImportanceOptions,
        NestedOptions,
    )
    from crashrecon.identify.search.sample import check_sample_count

    if sampler not in _BUDGET:
        raise UsageError(f"sampler {sampler!r}: expected one of {', '.join(_BUDGET)}")
    fields = _BUDGET[sampler]
    for name, value in budget.items():
        if name not in fields:
            raise UsageError(f"{name}: not a budget option of the {sampler} sampler (those "
                             f"are {', '.join(fields)})")
        if name == "target_ess":
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise UsageError(f"target_ess {value!r}: must be a positive number")
        elif name == "handover":
            if not isinstance(value, bool):
                raise UsageError(f"handover {value!r}: must be True or False")
        else:
            _at_least(name, value, {"walkers": 4, "max_steps": 8, "max_runs": 2,
                                    "live_points": 2, "start_points": 2}.get(name, 1))
    if sampler == "emcee":
        walkers = budget.get("walkers", EmceeOptions.walkers)
        if walkers % 2:
            raise UsageError(f"walkers {walkers}: must be an even number")
        try:
            check_sample_count(int(budget.get("start_points", EmceeOptions.sobol_points)))
        except ValueError as exc:
            raise UsageError(f"start_points: {exc}") from None
    base = {"nested": NestedOptions, "emcee": EmceeOptions,
            "importance": ImportanceOptions}[sampler]()
    return dataclasses.replace(base, seed=seed, workers=workers,
                               **{fields[k]: v for k, v in budget.items()})


def _scenario(scenario: Scenario | str | Path) -> Scenario:
    return scenario if isinstance(scenario, Scenario) else _load(scenario)


def _bounds_mode(bounds: str) -> str:
    if bounds not in ("scenario", "auto"):
        raise UsageError(f"bounds {bounds!r}: expected 'scenario' or 'auto'")
    return bounds


def _at_least(name: str, value: int, least: int) -> None:
    if not isinstance(value, int) or isinstance(value, bool) or value < least:
        raise UsageError(f"{name} {value!r}: must be an integer >= {least}")


def _as_written(record: dict) -> dict[str, Any]:
    """The record exactly as its JSON file holds it (nan and inf as None, numpy as float)."""
    from crashrecon.tools.output import json_text

    return json.loads(json_text(record))
