"""The identification procedure, step by step as in the paper's Table 1.

    1. model ............ sim (impulse at O, tyre run-out)
    2. parameters ....... the 13 unknowns, some possibly fixed  (identify.space)
    3. feasible domain .. the scenario's bounds                  (identify.space)
    4. sampling ......... Sobol' points, consistency filter, run-out of the consistent ones
    5. sorting/refining . Pareto set, starts nearest to utopia, Nelder-Mead from each

The driver only sequences the steps; every step is a named function.  It
does no file or terminal I/O: progress, stopping and checkpoints come in as
callables and a ``Checkpoint`` store from the command layer.
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from crashrecon.identify.checkpoint import Checkpoint, NoCheckpoint
from crashrecon.identify.parallel import count_evaluation, run_ordered, stop_requested
from crashrecon.identify.search.evidence import EvidenceSet
from crashrecon.identify.search.pareto import nearest_to_utopia, pareto_front
from crashrecon.identify.search.refine import RefineResult, penalised_costs, refine, refine_lockstep
from crashrecon.identify.search.sample import sobol_samples
from crashrecon.identify.space import ParameterSpace
from crashrecon.sim.batch import kernel_threads, set_kernel_threads, warm_up
from crashrecon.sim.case import simulate_cases
from crashrecon.sim.scenario import Scenario

SAMPLING_CHUNK = 256  # rows per sampling task: small enough for a live progress bar
DEFAULT_MAX_EVALUATIONS = 800  # Nelder-Mead evaluations per start


@dataclass(frozen=True)
class IdentifyOptions:
    samples: int = 4096
    seed: int = 0
    starts: int = 10
    workers: int = 1
    engine: str = "batch"
    max_evaluations: int = DEFAULT_MAX_EVALUATIONS


@dataclass
class SamplingStage:
    """Step 4 over all samples; arrays indexed like ``rows``."""

    rows: np.ndarray  # (N, 13)
    consistent: np.ndarray  # bool (N,)
    costs: np.ndarray  # (N,) penalised cost (eq. 6 for consistent samples that stopped)
    errors: np.ndarray  # (N, 6) eq. (5), NaN where not simulated
    finished: np.ndarray  # bool (N,): chunks done (False where stopped before)

    @property
    def simulations(self) -> int:
        return int((self.consistent & self.finished).sum())


@dataclass
class Identification:
    """What the procedure found; the command layer turns it into result.json."""

    options: IdentifyOptions
    space: ParameterSpace
    sampling: SamplingStage
    front: np.ndarray  # indices of the Pareto set
    start_indices: np.ndarray  # sample indices used as starts
    refinements: list[RefineResult | None]
    evidence: EvidenceSet
    best_row: np.ndarray
    best_cost: float
    sampling_best_row: np.ndarray
    sampling_best_cost: float
    partial: bool
    wall_s: float
    refinement_evaluations: int = 0
    notes: list[str] = field(default_factory=list)
    phase_wall_s: dict[str, float] = field(default_factory=dict)  # sampling, starts, refinement


# ---- step 4 -----------------------------------------------------------------------------------


def _sampling_task(task: tuple) -> dict[str, np.ndarray]:
    scenario, rows, engine = task
    batch = simulate_cases(scenario, rows, engine=engine)
    errors = np.full((rows.shape[0], 6), np.nan)
    if batch.errors is not None:
        errors[batch.consistent] = batch.errors.as_matrix()
    count_evaluation(int(batch.consistent.sum()))
    return {"consistent": batch.consistent, "costs": penalised_costs(scenario, batch),
            "errors": errors}


def run_sampling(
    scenario: Scenario,
    rows: np.ndarray,
    options: IdentifyOptions,
    checkpoint: Checkpoint,
    should_stop: Callable[[], bool],
    progress: Callable[[str, int, int], None],
) -> SamplingStage:
    """Filter every sample (eqs. 2-4) and run out the consistent ones, in chunks."""
    n = rows.shape[0]
    stage = SamplingStage(rows=rows, consistent=np.zeros(n, bool), costs=np.full(n, np.inf),
                          errors=np.full((n, 6), np.nan), finished=np.zeros(n, bool))
    chunks = [slice(i, min(i + SAMPLING_CHUNK, n)) for i in range(0, n, SAMPLING_CHUNK)]

    def store(i: int, out: dict[str, np.ndarray]) -> None:
        part = chunks[i]
        stage.consistent[part] = out["consistent"]
        stage.costs[part] = out["costs"]
        stage.errors[part] = out["errors"]
        stage.finished[part] = True

    todo = []
    for i, part in enumerate(chunks):
        saved = checkpoint.load(f"sampling-{i:04d}")
        if saved is not None and saved["costs"].shape[0] == part.stop - part.start:
            store(i, saved)
        else:
            todo.append(i)
    done_before = int(stage.finished.sum())
    progress("sampling", done_before, n)

    def arrived(k: int, out: dict[str, np.ndarray]) -> None:
        store(todo[k], out)
        checkpoint.save(f"sampling-{todo[k]:04d}", out)
        progress("sampling", int(stage.finished.sum()), n)

    run_ordered(
        _sampling_task,
        [(scenario, rows[chunks[i]], options.engine) for i in todo],
        workers=options.workers,
        should_stop=should_stop,
        on_result=arrived,
    )
    return stage


# ---- step 5 -----------------------------------------------------------------------------------


def sorting_objectives(scenario: Scenario, errors: np.ndarray) -> np.ndarray:
    """|e| per component, normalised by the admissible errors (the Pareto objectives)."""
    scale = np.array([scenario.admissible_position, scenario.admissible_position,
                      math.degrees(scenario.admissible_yaw)] * 2)
    return np.abs(errors) / scale


def choose_starts(
    scenario: Scenario, stage: SamplingStage, count: int
) -> tuple[np.ndarray, np.ndarray]:
    """Pareto set of the feasible samples and up to ``count`` starts nearest to utopia."""
    feasible = np.flatnonzero(stage.finished & np.isfinite(stage.costs) & (stage.costs < 1e3))
    if feasible.size == 0 or count <= 0:
        return np.array([], dtype=int), np.array([], dtype=int)
    objectives = sorting_objectives(scenario, stage.errors[feasible])
    front_local = pareto_front(objectives)
    starts_local = nearest_to_utopia(objectives, front_local, count)
    return feasible[front_local], feasible[starts_local]


def _refine_task(task: tuple) -> RefineResult:
    scenario, space, row, cost, max_evaluations, engine = task
    return refine(scenario, space, row, cost, max_evaluations=max_evaluations, engine=engine,
                  should_stop=stop_requested, on_evaluation=count_evaluation)


def run_refinement(
    scenario: Scenario,
    space: ParameterSpace,
    stage: SamplingStage,
    start_indices: np.ndarray,
    options: IdentifyOptions,
    checkpoint: Checkpoint,
    should_stop: Callable[[], bool],
    progress: Callable[[str, int, int], None],
) -> list[RefineResult | None]:
    """Nelder-Mead from each start; finished starts come from the checkpoint."""
    results: list[RefineResult | None] = [None] * len(start_indices)
    todo = []
    for k, index in enumerate(start_indices):
        saved = checkpoint.load(f"start-{k:02d}")
        if saved is not None and int(saved["sample_index"]) == int(index):
            results[k] = _result_from_saved(saved)
        else:
            todo.append(k)
    budget = len(start_indices) * options.max_evaluations
    done = sum(r.nfev for r in results if r is not None)
    progress("refinement", done, budget)

    if options.engine == "batch":
        return _refine_in_lockstep(scenario, space, stage, start_indices, todo, results, options,
                                   checkpoint, should_stop, lambda n: progress("refinement",
                                                                               done + n, budget))
    if options.workers <= 1:
        # in-process: stop mid-start and keep its best point so far
        for k in todo:
            if should_stop():
                break
            counter = [0]

            def tick(counter=counter, base=done) -> None:
                counter[0] += 1
                progress("refinement", base + counter[0], budget)

            index = start_indices[k]
            result = refine(scenario, space, stage.rows[index], float(stage.costs[index]),
                            max_evaluations=options.max_evaluations, engine=options.engine,
                            should_stop=should_stop, on_evaluation=tick)
            results[k] = result
            done += result.nfev
            if not result.stopped:
                checkpoint.save(f"start-{k:02d}", _result_to_saved(result, int(index)))
        return results

    def arrived(j: int, result: RefineResult) -> None:
        k = todo[j]
        results[k] = result
        if not result.stopped:  # a start cut short is redone on --resume
            checkpoint.save(f"start-{k:02d}", _result_to_saved(result, int(start_indices[k])))

    run_ordered(
        _refine_task,
        [(scenario, space, stage.rows[start_indices[k]], float(stage.costs[start_indices[k]]),
          options.max_evaluations, options.engine) for k in todo],
        workers=options.workers,
        should_stop=should_stop,
        on_result=arrived,
        on_tick=lambda evaluations: progress("refinement", done + evaluations, budget),
    )
    return results


def _refine_in_lockstep(scenario, space, stage, start_indices, todo, results, options, checkpoint,
                        should_stop, report) -> list[RefineResult | None]:
    """Every unfinished start at once, one batch call per round, the kernel on the workers'
    threads: the same answer as one start after another, whatever ``options.workers``."""
    evaluations, lock = [0], threading.Lock()

    def counted() -> None:
        with lock:  # the search threads wake together after each round
            evaluations[0] += 1

    def finished(j: int, result: RefineResult) -> None:
        k = todo[j]
        with lock:
            results[k] = result
            if not result.stopped:  # a start cut short is redone on --resume
                checkpoint.save(f"start-{k:02d}", _result_to_saved(result, int(start_indices[k])))

    previous = kernel_threads()
    set_kernel_threads(options.workers)
    try:
        starts = [(stage.rows[start_indices[k]], float(stage.costs[start_indices[k]]))
                  for k in todo]
        with _reporting(report, evaluations):
            refine_lockstep(scenario, space, starts, max_evaluations=options.max_evaluations,
                            should_stop=should_stop, on_evaluation=counted,
                            on_finished=finished)
    finally:
        set_kernel_threads(previous)
    return results


@contextlib.contextmanager
def _reporting(report: Callable[[int], None], evaluations: list[int]):
    """Report ``evaluations[0]`` a few times a second from a side thread while the block runs."""
    finished = threading.Event()

    def loop() -> None:
        while not finished.wait(0.25):
            report(evaluations[0])

    reporter = threading.Thread(target=loop, daemon=True)
    reporter.start()
    try:
        yield
    finally:
        finished.set()
        reporter.join()
        report(evaluations[0])


def _result_to_saved(result: RefineResult, index: int) -> dict[str, Any]:
    ev = result.evidence
    return {
        "sample_index": np.array(index),
        "start_row": result.start_row,
        "start_cost": np.array(result.start_cost),
        "row": result.row,
        "cost": np.array(result.cost),
        "nfev": np.array(result.nfev),
        "nit": np.array(result.nit),
        "message": np.array(result.message),
        "evidence_count": np.array(ev.count),
        "evidence_low": ev.low if ev.low is not None else np.full(result.row.shape, np.nan),
        "evidence_high": ev.high if ev.high is not None else np.full(result.row.shape, np.nan),
    }


def _result_from_saved(saved: dict[str, Any]) -> RefineResult:
    count = int(saved["evidence_count"])
    evidence = EvidenceSet(count=count,
                           low=saved["evidence_low"] if count else None,
                           high=saved["evidence_high"] if count else None)
    return RefineResult(start_row=saved["start_row"], start_cost=float(saved["start_cost"]),
                        row=saved["row"], cost=float(saved["cost"]), nfev=int(saved["nfev"]),
                        nit=int(saved["nit"]), message=str(saved["message"]),
                        evidence=evidence)


# ---- the procedure ----------------------------------------------------------------------------


def identify(
    scenario: Scenario,
    bounds: dict[str, tuple[float, float]] | None = None,
    options: IdentifyOptions = IdentifyOptions(),
    *,
    should_stop: Callable[[], bool] = lambda: False,
    progress: Callable[[str, int, int], None] = lambda stage, done, total: None,
    checkpoint: Checkpoint | None = None,
) -> Identification:
    """Identify the 13 unknowns of ``scenario`` from its measured rest positions."""
    started = time.perf_counter()
    if options.engine == "batch":
        warm_up()  # before any worker is forked, so they inherit the compiled kernel
    checkpoint = checkpoint or NoCheckpoint()
    space = ParameterSpace.from_bounds(bounds or scenario.bounds)  # steps 2-3
    rows = sobol_samples(space, options.samples, options.seed)  # step 4
    clock = time.perf_counter()
    stage = run_sampling(scenario, rows, options, checkpoint, should_stop, progress)
    phases = {"sampling": time.perf_counter() - clock}

    evidence = EvidenceSet()
    done = stage.finished
    evidence.add(rows[done], stage.costs[done])
    sampled = np.where(done, stage.costs, np.inf)
    best_sample = int(np.argmin(sampled))  # first of equal minima: deterministic
    partial = not bool(done.all())

    clock = time.perf_counter()
    front, start_indices = choose_starts(scenario, stage, options.starts)  # step 5
    phases["starts"] = time.perf_counter() - clock
    refinements: list[RefineResult | None] = []
    if not partial and start_indices.size:
        clock = time.perf_counter()
        refinements = run_refinement(scenario, space, stage, start_indices, options, checkpoint,
                                     should_stop, progress)
        phases["refinement"] = time.perf_counter() - clock
        partial = any(r is None or r.stopped for r in refinements)

    best_row, best_cost = rows[best_sample].copy(), float(sampled[best_sample])
    for result in refinements:
        if result is None:
            continue
        evidence.merge(result.evidence)
        if result.cost < best_cost:
            best_row, best_cost = result.row.copy(), result.cost
    return Identification(
        options=options,
        space=space,
        sampling=stage,
        front=front,
        start_indices=start_indices,
        refinements=refinements,
        evidence=evidence,
        best_row=best_row,
        best_cost=best_cost,
        sampling_best_row=rows[best_sample].copy(),
        sampling_best_cost=float(sampled[best_sample]),
        partial=partial,
        wall_s=time.perf_counter() - started,
        refinement_evaluations=sum(r.nfev for r in refinements if r is not None),
        phase_wall_s=phases,
    )
