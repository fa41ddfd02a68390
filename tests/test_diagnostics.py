"""identify.ported.diagnostics against arviz itself (the reference) and closed forms."""

from __future__ import annotations

import numpy as np
import pytest
from crashrecon.identify.ported.diagnostics import (
    ess_bulk,
    mcse_mean,
    mcse_median,
    mcse_quantile,
    rhat_rank,
)

az = pytest.importorskip("arviz")  # in the test extra


def ar1_chains(rng, chains: int, draws: int, phi: float, shift: float = 0.0) -> np.ndarray:
    """AR(1) chains with autocorrelation phi; the last chain offset by ``shift``."""
    out = np.empty((chains, draws))
    x = rng.normal(size=chains)
    for t in range(draws):
        x = phi * x + np.sqrt(1 - phi * phi) * rng.normal(size=chains)
        out[:, t] = x
    out[-1] += shift
    return out


@pytest.mark.parametrize("phi, shift", [(0.0, 0.0), (0.5, 0.0), (0.9, 0.0), (0.9, 1.0)])
def test_equal_to_arviz(phi: float, shift: float) -> None:
    rng = np.random.default_rng(7)
    chains = ar1_chains(rng, 16, 400, phi, shift)
    assert rhat_rank(chains) == pytest.approx(float(az.rhat(chains)), rel=1e-12)
    assert ess_bulk(chains) == pytest.approx(float(az.ess(chains)), rel=1e-12)
    assert mcse_median(chains) == pytest.approx(float(az.mcse(chains, method="median")),
                                                rel=1e-12)
    for prob in (0.025, 0.25, 0.95):
        assert mcse_quantile(chains, prob) == pytest.approx(
            float(az.mcse(chains, method="quantile", prob=prob)), rel=1e-12)
    indicator = (chains > 0.5).astype(float)
    assert mcse_mean(indicator) == pytest.approx(np.ravel(az.mcse(indicator, method="mean"))[0],
                                                 rel=1e-12)


def test_ar1_ess_matches_its_closed_form() -> None:
    """For AR(1) the integrated autocorrelation time is (1 + phi) / (1 - phi)."""
    rng = np.random.default_rng(3)
    phi = 0.8
    chains = ar1_chains(rng, 32, 4000, phi)
    expected = chains.size * (1 - phi) / (1 + phi)
    assert ess_bulk(chains) == pytest.approx(expected, rel=0.1)


def test_rhat_flags_a_chain_in_another_place() -> None:
    rng = np.random.default_rng(5)
    assert rhat_rank(ar1_chains(rng, 8, 1000, 0.3)) < 1.01
    assert rhat_rank(ar1_chains(rng, 8, 1000, 0.3, shift=2.0)) > 1.05


def test_rhat_of_chains_with_no_spread_in_the_tail_is_infinite_not_nan() -> None:
    """Draws of two values, +-1 (an equal-weight resample of two importance draws): the bulk
    R-hat is near 1, but the folded chains |x - median| are all 1, so the tail R-hat is 0 / 0.
    That must say "not converged", not a nan that max() drops in favour of the bulk value."""
    chains = np.random.default_rng(3).choice([-1.0, 1.0], size=(4, 200))
    assert rhat_rank(chains) == float("inf")
