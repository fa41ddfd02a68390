"""identify.ported.truncnorm against scipy's truncnorm, bit for bit, in every tail case.

The other ports have their tests beside their callers (identify/ported/README.md lists them):
test_nelder_mead.py, test_nested.py (the random walk), test_diagnostics.py.
"""

from __future__ import annotations

import numpy as np
import pytest
from crashrecon.identify.ported.truncnorm import TruncatedNormalColumns, log_gauss_mass
from scipy.special import ndtr
from scipy.stats import truncnorm

# (a, b) in standard units: across 0 (scipy's central case), wholly left of 0, wholly right
# of 0, far out in either tail, and a = 0 or b = 0 exactly (where the cases meet)
INTERVALS = [(-10.0, 10.0), (-15.0, 15.0), (-1.0, 2.5), (-3.0, -0.5), (0.5, 4.0),
             (-40.0, -30.0), (30.0, 40.0), (0.0, 1.0), (-2.0, 0.0), (-0.2, 0.1)]


@pytest.mark.parametrize("a, b", INTERVALS)
def test_the_log_mass_is_the_mass(a, b):
    mass = float(log_gauss_mass(np.array([a]), np.array([b]))[0])
    if max(abs(a), abs(b)) < 8:
        assert mass == pytest.approx(np.log(ndtr(b) - ndtr(a)), rel=1e-12, abs=1e-15)
    else:
        assert np.isfinite(mass) and mass < 0.0


def test_quantiles_equal_scipys_truncnorm_bit_for_bit():
    a, b = (np.array(column) for column in zip(*INTERVALS, strict=True))
    rng = np.random.default_rng(11)
    loc, scale = rng.normal(0.0, 50.0, a.size), rng.uniform(0.01, 20.0, a.size)
    columns = TruncatedNormalColumns(a, b, loc, scale)
    q = rng.random((500, a.size))
    q[0], q[1], q[2] = 1e-300, 1.0 - 1e-16, 0.5
    ours = columns.ppf(q)
    theirs = truncnorm.ppf(q, a, b, loc=loc, scale=scale)
    assert np.array_equal(ours, theirs)
    # quantiles 0 and 1 go to scipy itself: the bounds
    edges = columns.ppf(np.array([np.zeros(a.size), np.ones(a.size)]))
    assert np.array_equal(edges, truncnorm.ppf([[0.0], [1.0]], a, b, loc=loc, scale=scale))
