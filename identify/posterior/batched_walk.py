"""dynesty's samplers for a whole queue at once: the same proposals, one batch per round.

dynesty's ``RWalkSampler.sample`` walks one live point at a time, calling the
likelihood once per step. ``walk_together`` runs the queued walks side by side
instead: each walk keeps the generator dynesty seeds it with and draws its
proposals as dynesty's ``propose_ball_point`` does (``ball_point``), in the same
order, so it takes exactly the steps it would take alone; only the likelihood
calls are gathered, one batch of the engine per round.

Until this module, ``identify.posterior.lockstep`` did the gathering with one thread per
walk. The answers are the same bit for bit; the threads cost more than the
crashes: about 80 % of the proposals of a JARI 1 run land outside the unit cube
and are redrawn without a crash, and every thread hand-off took some 0.1 ms.

The loop mirrors ``dynesty.internal_samplers.generic_random_walk`` (dynesty
3.2) line for line; ``tests/test_nested.py`` checks the two give equal results.

``cube_together`` does the same for ``UnitCubeSampler.sample``, the rejection
sampling from the whole cube that dynesty runs before its first bound: each
point keeps drawing from its own generator until it beats the likelihood bound.
The 288 new points it makes in a JARI 1 run took 1.25-1.40 s through the threads
and take 0.91-1.19 s batched; most of that is the crashes themselves, drawn from
the whole prior.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence

import numpy as np


def is_random_walk(function: Callable) -> bool:
    """Whether dynesty's pool was handed its random-walk sampler."""
    from dynesty.internal_samplers import RWalkSampler

    return function is RWalkSampler.sample


def is_unit_cube(function: Callable) -> bool:
    """Whether dynesty's pool was handed its sampler of the whole unit cube."""
    from dynesty.internal_samplers import UnitCubeSampler

    return function is UnitCubeSampler.sample


def is_log_likelihood(function: Callable) -> bool:
    """Whether dynesty's pool was handed its likelihood wrapper itself (the first live points)."""
    from dynesty.utils import LogLikelihood

    return isinstance(function, LogLikelihood)


def cube_together(arguments: Sequence, prefetch: Callable[[np.ndarray], None]) -> list:
    """dynesty's ``UnitCubeSampler.sample`` over every argument, the likelihood calls batched.

    Mirrors dynesty 3.2's loop: a point drawn uniformly (its own generator), its
    likelihood, until one beats ``loglstar``.  ``prefetch`` as for ``walk_together``.
    """
    from dynesty.internal_samplers import SamplerReturn
    from dynesty.utils import SamplerHistoryItem, get_random_generator

    generators = [get_random_generator(argument.rseed) for argument in arguments]
    histories: list[list] = [[] for _ in arguments]
    results: list = [None] * len(arguments)
    active = list(range(len(arguments)))
    while active:
        round_ = []
        for i in active:
            u = generators[i].uniform(size=arguments[i].kwargs.get("ndim"))
            round_.append((i, u, arguments[i].prior_transform(np.asarray(u))))
        prefetch(np.array([v for _, _, v in round_]))
        active = []
        for i, u, v in round_:
            logl = arguments[i].loglikelihood(np.asarray(v))
            histories[i].append(SamplerHistoryItem(u=u, v=v, logl=logl))
            if logl > arguments[i].loglstar:
                calls = len(histories[i])
                results[i] = SamplerReturn(u=u, v=v, logl=logl, ncalls=calls, tuning_info=None,
                                           evaluation_history=histories[i],
                                           proposal_stats={"n_proposals": calls})  # fmt: skip
            else:
                active.append(i)
    return results


@functools.cache
def _nrm2():
    """The BLAS Euclidean norm scipy.linalg.norm calls for a 1-D float64 array (dynesty's)."""
    from scipy.linalg import get_blas_funcs

    return get_blas_funcs("nrm2", dtype=np.float64, ilp64="preferred")


def ball_point(u: np.ndarray, scale: float, axes: np.ndarray, rstate, periodic=None):
    """dynesty's ``propose_ball_point``: the same draws in the same order, the same arithmetic.

    A point uniform in the ellipsoid ``scale * axes`` about ``u`` (dynesty's
    ``randsphere``: a normal direction, radius ``random() ** (1 / n)``), or None when
    it falls outside the unit cube.  Written out here without dynesty's per-call
    bookkeeping: 80 % of a JARI 1 run's proposals leave the cube, and each went
    through five functions (0.68 s of a 5.7 s run).  tests/test_nested.py checks it
    against dynesty's function draw for draw.
    """
    n, n_cluster = len(u), axes.shape[0]
    rest = rstate.random(n - n_cluster) if n_cluster < n else None  # random(0) draws nothing
    z = rstate.standard_normal(size=n_cluster)
    direction = z * (rstate.random() ** (1.0 / n_cluster) / _nrm2()(z))
    u_prop = u[:n_cluster] + scale * np.dot(axes, direction)
    if rest is not None:
        u_prop = np.concatenate([u_prop, rest])
    if periodic is not None:
        u_prop[periodic] = np.mod(u_prop[periodic], 1)
    return u_prop if u_prop.min() > 0 and u_prop.max() < 1 else None


class _Walk:
    """One walk's state: where it is, what it has counted, its own generator."""

    def __init__(self, argument) -> None:
        from dynesty.utils import get_random_generator

        self.argument = argument
        self.rstate = get_random_generator(argument.rseed)
        self.u = argument.u
        self.v = None
        self.logl = None
        self.walks = argument.kwargs["walks"]
        self.periodic = argument.kwargs.get("periodic")
        self.n_accept = self.n_reject = self.ncall = 0
        self.history: list = []

    def propose(self):
        """The next proposal inside the unit cube, or None when the walk ran out of steps.

        A proposal outside the cube is a step without a likelihood call, as in dynesty.
        """
        argument = self.argument
        while self.ncall < self.walks:
            u_prop = ball_point(self.u, argument.scale, argument.axes, self.rstate, self.periodic)
            if u_prop is None:
                self.n_reject += 1
                self.ncall += 1
                continue
            return u_prop
        return None

    def take(self, u_prop, v_prop, logl_prop) -> None:
        from dynesty.utils import SamplerHistoryItem

        self.ncall += 1
        self.history.append(SamplerHistoryItem(u=u_prop, v=v_prop, logl=logl_prop))
        if logl_prop > self.argument.loglstar:
            self.u, self.v, self.logl = u_prop, v_prop, logl_prop
            self.n_accept += 1
        else:
            self.n_reject += 1

    def result(self):
        from dynesty.internal_samplers import SamplerReturn

        return SamplerReturn(u=self.u, v=self.v, logl=self.logl, ncalls=self.ncall,
                             tuning_info={"accept": self.n_accept, "reject": self.n_reject,
                                          "scale": self.argument.scale},
                             evaluation_history=self.history,
                             proposal_stats={"n_accept": self.n_accept,
                                             "n_reject": self.n_reject})  # fmt: skip


def walk_together(arguments: Sequence, prefetch: Callable[[np.ndarray], None]) -> list:
    """dynesty's ``RWalkSampler.sample`` over every argument, the likelihood calls batched.

    ``prefetch(points)`` evaluates the (n, d) points of one round in one batch, so that
    each walk's own call of dynesty's likelihood wrapper (which keeps the blob) only reads
    the answer back.
    """
    walks = [_Walk(argument) for argument in arguments]
    active = walks
    while active:
        round_ = []
        for walk in active:
            u_prop = walk.propose()
            if u_prop is not None:
                round_.append((walk, u_prop, walk.argument.prior_transform(u_prop)))
        if round_:
            prefetch(np.array([v_prop for _, _, v_prop in round_]))
            for walk, u_prop, v_prop in round_:
                walk.take(u_prop, v_prop, walk.argument.loglikelihood(v_prop))
        active = [walk for walk in active if walk.ncall < walk.walks]
    # A walk that never moved ends where it started, its likelihood recomputed (as dynesty).
    stuck = [walk for walk in walks if walk.n_accept == 0]
    if stuck:
        starts = [walk.argument.prior_transform(walk.u) for walk in stuck]
        prefetch(np.array(starts))
        for walk, v in zip(stuck, starts, strict=True):
            walk.v, walk.logl = v, walk.argument.loglikelihood(v)
            walk.ncall += 1
    return [walk.result() for walk in walks]
