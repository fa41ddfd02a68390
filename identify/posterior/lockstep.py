"""Several sequential searches in lockstep, their objective calls batched into one.

A search written as a plain loop (dynesty's slice samplers, its sampling of the
whole unit cube before the first bound) asks for one point at a time, and the batch
engine's cost per call is mostly its fixed overhead: one case costs almost as much
as a batch of them.  ``run_lockstep`` runs each search in its own thread; a
search that asks for its objective blocks until every live search has asked
too (or ended), and the whole round is then
evaluated by one call of ``evaluate_rows`` in the calling thread.

Each search still sees exactly the values it would see alone: a row's value is
a pure function of the row (the batch engine advances every case by itself, in
the same arithmetic, whatever else is in the batch), so running searches in
lockstep changes the wall time and nothing else.  The threads never run
numerical work at the same time (each waits while the batch is evaluated), so
the GIL costs nothing here.  The hand-offs do cost, one per objective call, so a search
that can be written as a generator is better driven without threads (the
refinement's Nelder-Mead, ``identify.ported.nelder_mead``; dynesty's random walk,
``identify.ported.batched_walk``).
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np


class _Aborted(Exception):
    """Raised in a waiting search when the batch evaluation failed in the caller."""


class _Rounds:
    """The meeting point: rows asked for, values handed back, searches still running.

    Each search waits on its own event and the caller on one of its own, so a round
    wakes each thread once.  (One shared condition would wake every waiting thread at
    every ask: n searches would cost n x n wake-ups and GIL hand-overs per round.)
    """

    def __init__(self, searches: int) -> None:
        self.lock = threading.Lock()
        self.round_ready = threading.Event()  # every running search has asked (or none runs)
        self.answered = [threading.Event() for _ in range(searches)]
        self.asked: dict[int, np.ndarray] = {}
        self.answers: dict[int, float] = {}
        self.running = searches
        self.failed = False

    def _note_progress(self) -> None:
        """Under the lock: wake the caller once the round is complete."""
        if len(self.asked) >= self.running:
            self.round_ready.set()

    def ask(self, k: int, row: np.ndarray) -> float:
        with self.lock:
            self.asked[k] = row
            self._note_progress()
        # only the caller sets this event, after it has taken row k into a round, and only
        # search k clears it, before it can ask again
        self.answered[k].wait()
        self.answered[k].clear()
        if self.failed:
            raise _Aborted
        return self.answers.pop(k)

    def ended(self) -> None:
        with self.lock:
            self.running -= 1
            self._note_progress()

    def next_round(self) -> list[tuple[int, np.ndarray]] | None:
        """Wait until every running search has asked; None once all have ended."""
        self.round_ready.wait()
        with self.lock:
            self.round_ready.clear()
            if self.running == 0:
                return None
            batch = sorted(self.asked.items())  # by search index: a fixed row order
            self.asked.clear()
            return batch

    def answer(self, batch: list[tuple[int, np.ndarray]], values: np.ndarray) -> None:
        for (k, _), value in zip(batch, values, strict=True):
            self.answers[k] = float(value)
        for k, _ in batch:
            self.answered[k].set()

    def fail(self) -> None:
        self.failed = True
        for event in self.answered:
            event.set()


def run_lockstep(
    searches: Sequence[Callable[[Callable[[np.ndarray], float]], Any]],
    evaluate_rows: Callable[[np.ndarray], np.ndarray],
) -> list[Any]:
    """Run every ``search(objective)`` at once; their objectives share batched rounds.

    ``search`` receives ``objective(row) -> float`` (``row`` a 1-D array) and
    returns its result; ``evaluate_rows`` maps an (n, d) array to n values.
    Results come back in the order of ``searches``.  An exception raised by a
    search is re-raised here after the others have ended; one raised by
    ``evaluate_rows`` ends every search and is re-raised too.
    """
    if not searches:
        return []
    rounds = _Rounds(len(searches))
    results: list[Any] = [None] * len(searches)
    errors: list[BaseException | None] = [None] * len(searches)

    def body(k: int) -> None:
        try:
            results[k] = searches[k](lambda row: rounds.ask(k, np.asarray(row, dtype=float)))
        except _Aborted:
            pass
        except BaseException as error:  # handed to the caller below
            errors[k] = error
        finally:
            rounds.ended()

    threads = [threading.Thread(target=body, args=(k,), daemon=True) for k in range(len(searches))]
    for thread in threads:
        thread.start()
    try:
        while (batch := rounds.next_round()) is not None:
            rounds.answer(batch, evaluate_rows(np.vstack([row for _, row in batch])))
    except BaseException:
        rounds.fail()
        raise
    finally:
        for thread in threads:
            thread.join()
    for error in errors:
        if error is not None:
            raise error
    return results
