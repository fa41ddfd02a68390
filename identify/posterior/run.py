"""The one entry point of the posterior: the options choose the sampler.

``NestedOptions`` run dynesty's nested sampling (``nested``, the default of the command
line), ``EmceeOptions`` emcee's ensemble (``emcee_sampler``), ``ImportanceOptions`` adaptive
importance sampling (``importance``, which hands over to the nested sampler when it has
not converged).  All return a ``Posterior`` that ``summary.summarise`` reads the same way.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np
from crashrecon.identify.checkpoint import Checkpoint
from crashrecon.identify.posterior.options import EmceeOptions, ImportanceOptions, NestedOptions
from crashrecon.identify.posterior.result import Posterior
from crashrecon.sim.scenario import Scenario


def sample_posterior(
    scenario: Scenario,
    options: NestedOptions | EmceeOptions | ImportanceOptions = NestedOptions(),
    *,
    bounds: Mapping[str, tuple[float, float]] | None = None,
    seed_rows: np.ndarray | None = None,
    should_stop: Callable[[], bool] = lambda: False,
    progress: Callable[[str, int, int], None] = lambda stage, done, total: None,
    checkpoint: Checkpoint | None = None,
) -> Posterior:
    """Sample p(theta | evidence) of ``scenario`` with the sampler ``options`` name.

    ``seed_rows`` (a previous identification's answers) join emcee's starting pass; the
    nested and importance samplers draw their start from the prior alone and do not use them.
    With the scenario's ``evidence:``, each draw's predicted value of every item is kept
    too (``Posterior.evidence_predicted``).
    """
    posterior = _sample(scenario, options, bounds, seed_rows, should_stop, progress, checkpoint)
    if scenario.evidence is not None:
        from crashrecon.identify.posterior.evidence_summary import draw_predictions

        posterior.evidence_predicted = draw_predictions(scenario, posterior.draws)
    return posterior


def _sample(scenario, options, bounds, seed_rows, should_stop, progress, checkpoint
            ) -> Posterior:
    if isinstance(options, NestedOptions):
        from crashrecon.identify.posterior.nested import sample_nested  # loads dynesty

        return sample_nested(scenario, options, bounds=bounds, should_stop=should_stop,
                             progress=progress, checkpoint=checkpoint)  # fmt: skip
    if isinstance(options, EmceeOptions):
        from crashrecon.identify.posterior.emcee_sampler import sample_emcee  # loads emcee

        return sample_emcee(scenario, options, bounds=bounds, seed_rows=seed_rows,
                            should_stop=should_stop, progress=progress,
                            checkpoint=checkpoint)  # fmt: skip
    if isinstance(options, ImportanceOptions):
        from crashrecon.identify.posterior.importance import sample_importance

        return sample_importance(scenario, options, bounds=bounds, should_stop=should_stop,
                                 progress=progress, checkpoint=checkpoint)  # fmt: skip
    raise TypeError(f"no sampler takes options of type {type(options).__name__}")
