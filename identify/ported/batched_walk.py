# Ported from dynesty 3.2.0 (https://github.com/joshspeagle/dynesty):
# dynesty/internal_samplers.py, generic_random_walk (RWalkSampler.sample).  Changed by the
# crashrecon authors: the walks of one queue advance side by side and their likelihood calls
# are gathered into one batch per round; each walk's steps are dynesty's.
# identify/ported/README.md says what was ported and how it is tested against dynesty.
#
# The MIT License (MIT)
#
# Copyright (c) 2017 - Present: Josh Speagle and contributors.
# Copyright (c) 2014 - 2017: Kyle Barbary and contributors.
#
# Permission is hereby granted, free of charge, to any person obtaining a copy
# of this software and associated documentation files (the "Software"), to deal
# in the Software without restriction, including without limitation the rights
# to use, copy, modify, merge, publish, distribute, sublicense, and/or sell
# copies of the Software, and to permit persons to whom the Software is
# furnished to do so, subject to the following conditions:
#
# The above copyright notice and this permission notice shall be included in all
# copies or substantial portions of the Software.
#
# THE SOFTWARE IS PROVIDED "AS IS", WITHOUT WARRANTY OF ANY KIND, EXPRESS OR
# IMPLIED, INCLUDING BUT NOT LIMITED TO THE WARRANTIES OF MERCHANTABILITY,
# FITNESS FOR A PARTICULAR PURPOSE AND NONINFRINGEMENT. IN NO EVENT SHALL THE
# AUTHORS OR COPYRIGHT HOLDERS BE LIABLE FOR ANY CLAIM, DAMAGES OR OTHER
# LIABILITY, WHETHER IN AN ACTION OF CONTRACT, TORT OR OTHERWISE, ARISING FROM,
# OUT OF OR IN CONNECTION WITH THE SOFTWARE OR THE USE OR OTHER DEALINGS IN THE
# SOFTWARE.

"""dynesty's random walk for a whole queue at once: the same proposals, one batch per round.

dynesty's ``RWalkSampler.sample`` walks one live point at a time, calling the
likelihood once per step. ``walk_together`` runs the queued walks side by side
instead: each walk keeps the generator dynesty seeds it with and draws its
proposals with dynesty's own ``propose_ball_point``, in the same order, so it takes
exactly the steps it would take alone; only the likelihood calls are gathered, one
batch of the engine per round, in the calling thread.  ``identify.posterior.lockstep``
can gather the calls of any search, with a thread per search and the same answers bit for
bit, but its thread hand-offs cost CPU time (measured in identify/ported/README.md).

The loop mirrors ``dynesty.internal_samplers.generic_random_walk`` (dynesty
3.2) line for line; ``tests/test_nested.py`` checks the two give equal results.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np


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
        from dynesty.internal_samplers import propose_ball_point

        argument = self.argument
        while self.ncall < self.walks:
            u_prop, fail = propose_ball_point(self.u, argument.scale, argument.axes, len(self.u),
                                              argument.axes.shape[0], rstate=self.rstate,
                                              periodic=self.periodic)
            if fail:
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
                                             "n_reject": self.n_reject})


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
