"""The fuzz profiles and the tally of fuzzed inputs, shared by the fuzz tests.

Two profiles, chosen by the environment variable ``CRASHRECON_FUZZ``:

* ``ci`` (default): what ``.ci/run`` runs, about 1,700 inputs in about a minute;
* ``long``: each test's long count, about 10,700 inputs in all (35 minutes on the shared
  two-core machine, under load); run it with
  ``CRASHRECON_FUZZ=long .venv/bin/python -m pytest -m fuzz``.

Both are derandomized (the same inputs on every run and machine) and keep no example
database.  Each test calls ``tally(kind)`` once per generated input; the terminal
summary of pytest lists the counts by kind (``conftest.py``).
"""

from __future__ import annotations

import os
from collections import Counter

from hypothesis import HealthCheck, Phase, settings

PROFILE = os.environ.get("CRASHRECON_FUZZ", "ci")
if PROFILE not in ("ci", "long"):
    raise ValueError(f"CRASHRECON_FUZZ={PROFILE!r}: expected 'ci' or 'long'")

TALLY: Counter[str] = Counter()
OUTCOMES: Counter[str] = Counter()  # how the command-line examples ended, by exit code
FORMS: Counter[str] = Counter()  # forms of the result files the examples generated


def examples(ci: int, long: int) -> int:
    """The example count of a test in the chosen profile."""
    return long if PROFILE == "long" else ci


def fuzz_settings(ci: int, long: int) -> settings:
    """Hypothesis settings of a fuzz test: ``ci`` examples, or ``long`` in the long profile."""
    return settings(
        derandomize=True,  # the same examples on every run and machine: CI is reproducible
        database=None,
        deadline=None,
        max_examples=examples(ci, long),
        # no shrinking: an example runs a whole command, shrinking one takes many minutes;
        # the first failing input is reported as it was drawn
        phases=[Phase.explicit, Phase.reuse, Phase.generate],
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                               HealthCheck.filter_too_much],
    )


def tally(kind: str) -> None:
    """Count one generated input of ``kind`` (e.g. "scenario document", "argv identify")."""
    TALLY[kind] += 1


def form(kind: str) -> None:
    """Count a form of a generated file (part of an example, not an example of its own)."""
    FORMS[kind] += 1


def outcome(kind: str, code: int) -> None:
    OUTCOMES[f"{kind}: exit {code}"] += 1
