"""identify.ported.nelder_mead against scipy.optimize.minimize("Nelder-Mead"), bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from crashrecon.identify.ported.nelder_mead import MAXFEV_MESSAGE, SUCCESS_MESSAGE, nelder_mead
from crashrecon.identify.search.refine import initial_simplex
from scipy.optimize import minimize


def rosenbrock(x: np.ndarray) -> float:
    """Minimum at 0.7 in every coordinate, inside the unit cube."""
    y = 4.0 * (x - 0.7) + 1.0
    return float(np.sum(100.0 * (y[1:] - y[:-1] ** 2) ** 2 + (1.0 - y[:-1]) ** 2))


def corner(x: np.ndarray) -> float:
    """Minimum beyond the upper bound of every coordinate: the clipped moves are exercised."""
    return float(np.sum((x - 1.3) ** 2) + 0.1 * np.sum(np.sin(9.0 * x)))


def plateau(x: np.ndarray) -> float:
    """A flat penalty region (like refine's INFEASIBLE) beside a bowl: shrink steps and ties."""
    if x[0] + x[1] > 1.2:
        return 1.0e3 + float(x[0])
    return float(np.round(np.sum((x - 0.3) ** 2), 3))


def scipy_points(function, x0, simplex, maxfev, adaptive):
    asked: list[np.ndarray] = []

    def objective(x):
        asked.append(np.array(x))
        return function(x)

    outcome = minimize(objective, x0, method="Nelder-Mead", bounds=[(0.0, 1.0)] * x0.size,
                       options={"initial_simplex": simplex, "maxfev": maxfev, "xatol": 1e-4,
                                "fatol": 1e-4, "adaptive": adaptive})
    return asked, int(outcome.nit), str(outcome.message)


def generator_points(function, simplex, maxfev, adaptive):
    n = simplex.shape[1]
    steps = nelder_mead(simplex, np.zeros(n), np.ones(n), maxfev=maxfev, xatol=1e-4, fatol=1e-4,
                        adaptive=adaptive)
    asked: list[np.ndarray] = []
    try:
        point = next(steps)
        while True:
            asked.append(point)
            point = steps.send(function(point))
    except StopIteration as end:
        return asked, end.value.nit, end.value.message


@pytest.mark.parametrize("function", [rosenbrock, corner, plateau])
@pytest.mark.parametrize("adaptive", [True, False])
@pytest.mark.parametrize("maxfev", [7, 300, 5000])
def test_asks_for_the_points_scipy_evaluates_in_its_order(function, adaptive, maxfev):
    rng = np.random.default_rng(3)
    for dimension in (2, 5, 11):
        x0 = rng.uniform(0.0, 1.0, dimension)
        x0[0] = 0.98  # the simplex steps down from the upper bound on this axis
        simplex = initial_simplex(x0)
        ours, nit, message = generator_points(function, simplex, maxfev, adaptive)
        theirs, scipy_nit, scipy_message = scipy_points(function, x0, simplex, maxfev, adaptive)
        assert len(ours) == len(theirs) <= maxfev
        for a, b in zip(ours, theirs, strict=True):
            assert np.array_equal(a, b)
        assert (nit, message) == (scipy_nit, scipy_message)


def test_ends_by_convergence_or_by_the_evaluation_cap():
    simplex = initial_simplex(np.full(3, 0.2))
    converged = generator_points(rosenbrock, simplex, 5000, True)
    capped = generator_points(rosenbrock, simplex, 40, True)
    assert converged[2] == SUCCESS_MESSAGE and len(converged[0]) < 5000
    assert np.max(np.abs(converged[0][-1] - 0.7)) < 1e-3  # the minimum, found
    assert capped[2] == MAXFEV_MESSAGE and len(capped[0]) == 40
