"""Reading a scenario document: the problems it collects and the typed accessors.

``Reader`` walks the parsed YAML and records every problem (a ``Problem``
naming the file, the key path and the value) instead of raising, so that one
``ScenarioError`` can list them all.  ``sim.scenario`` builds on it.
"""

from __future__ import annotations

import math
import re
import reprlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Problem:
    """One thing wrong with a scenario file."""

    path: str  # the file
    key: str  # dotted key path, e.g. "vehicles.A.mass_kg"
    value: Any  # the offending value (or a "<marker>" such as "<missing>")
    message: str  # what is wrong

    def __str__(self) -> str:
        """One line, whatever the file holds: control and format characters are escaped."""
        return (f"{_printable(self.path)}: {_printable(self.key)} = {_shown(self.value)}: "
                f"{_printable(self.message)}")


def _printable(text: str) -> str:
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)  # \r, \x00, \u202e


_REPR = reprlib.Repr()
_REPR.maxlevel = 3
_REPR.maxstring = 60
_REPR.maxother = 60
_REPR.maxlist = _REPR.maxdict = _REPR.maxtuple = _REPR.maxset = 6


def _shown(value: Any) -> str:
    """A short, bounded rendering of any parsed value (aliases make huge graphs cheap)."""
    if isinstance(value, str) and value.startswith("<") and value.endswith(">"):
        return value  # a marker, not a value of the file
    try:
        shown = _REPR.repr(value)
    except Exception:  # e.g. an int too long to print; the type still helps
        shown = f"<{type(value).__name__}>"
    return shown if len(shown) <= 80 else shown[:77] + "..."


class ScenarioError(ValueError):
    """A scenario file that cannot be used; ``problems`` lists every finding.

    ``warnings`` holds the soft findings made before the loader gave up, so that
    ``crashrecon check`` can list those as well.
    """

    def __init__(self, problems: list[Problem], warnings: list[Problem] | None = None) -> None:
        self.problems = list(problems)
        self.warnings = list(warnings or ())
        super().__init__("\n".join(str(p) for p in self.problems))

def _interval(low: float | None, high: float | None) -> str:
    if low is None:
        return f"must be at most {high}"
    if high is None:
        return f"must be at least {low}"
    return f"must lie in [{low}, {high}]"


class Reader:
    """Typed access to the parsed YAML that records problems instead of raising."""

    def __init__(self, path: str) -> None:
        self.path = path
        self.problems: list[Problem] = []
        self.warnings: list[Problem] = []

    def fail(self, key: str, value: Any, message: str) -> None:
        self.problems.append(Problem(self.path, key, value, message))

    def warn(self, key: str, value: Any, message: str) -> None:
        self.warnings.append(Problem(self.path, key, value, message))

    def mapping(self, node: Any, key: str, *, optional: bool = False) -> dict | None:
        if node is None and optional:
            return None
        if not isinstance(node, dict):
            self.fail(key, "<missing>" if node is None else node, "expected a mapping")
            return None
        return node

    def section(self, parent: dict | None, name: str, key: str, *,
                optional: bool = False) -> dict | None:
        """The mapping ``parent[name]``; a missing one is reported once, as missing."""
        if parent is None:
            return None
        if name not in parent:
            if not optional:
                self.fail(key, "<missing>", "required key is missing")
            return None
        return self.mapping(parent[name], key, optional=optional)

    def known_keys(self, node: dict | None, key: str, known: set[str] | tuple[str, ...],
                   what: str = "key") -> None:
        """An unknown key is an error: a typo must not silently drop a value."""
        if node is None:
            return
        for k in node:
            if k not in known:
                self.fail(f"{key}.{k}" if key else str(k), node[k],
                          f"unknown {what} (expected one of "
                          f"{', '.join(sorted(map(str, known)))})")

    def per_vehicle(self, section: dict | None, key: str, sides: tuple[str, ...],
                    read: Callable[[Reader, dict, str], Any]) -> dict[str, Any]:
        """``read(self, entry, "<key>.<side>")`` of each vehicle's entry in ``section``
        (whose keys are the sides and ``notes``); a vehicle without an entry is absent."""
        if section is None:
            return {}
        self.known_keys(section, key, (*sides, "notes"), "vehicle (expected A or B)")
        records = {}
        for side in sides:
            entry = self.section(section, side, f"{key}.{side}", optional=True)
            if entry is not None and (record := read(self, entry, f"{key}.{side}")) is not None:
                records[side] = record
        return records

    def child(self, node: dict | None, name: str, key: str, *, optional: bool = False) -> Any:
        if node is None:
            return None
        if name not in node:
            if not optional:
                self.fail(key, "<missing>", "required key is missing")
            return None
        return node[name]

    def number(
        self,
        node: dict | None,
        name: str,
        key: str,
        *,
        optional: bool = False,
        default: float | None = None,
        positive: bool = False,
        nonnegative: bool = False,
        low: float | None = None,
        high: float | None = None,
        why: str = "",
    ) -> float | None:
        if node is not None and name not in node and optional:
            return default
        value = self.child(node, name, key)
        if value is None:
            if node is not None and name in node:
                self.fail(key, value, "expected a number, got nothing")
            return None
        return self.check_number(
            value, key, positive=positive, nonnegative=nonnegative, low=low, high=high, why=why
        )

    def check_number(
        self,
        value: Any,
        key: str,
        *,
        positive: bool = False,
        nonnegative: bool = False,
        low: float | None = None,
        high: float | None = None,
        why: str = "",
    ) -> float | None:
        if isinstance(value, bool) or not isinstance(value, int | float):
            self.fail(key, value, _not_a_number(value))
            return None
        try:
            number = float(value)
        except OverflowError:  # an int beyond the float range
            self.fail(key, value, "must be a finite number (too large)")
            return None
        if not math.isfinite(number):
            self.fail(key, value, "must be a finite number")
            return None
        if positive and number <= 0.0:
            self.fail(key, value, "must be positive")
            return None
        if nonnegative and number < 0.0:
            self.fail(key, value, "must not be negative")
            return None
        if low is not None and number < low or high is not None and number > high:
            self.fail(key, value, _interval(low, high) + (f": {why}" if why else ""))
            return None
        return number

    def pair(self, node: dict | None, name: str, key: str, *, optional: bool = False,
             default: tuple[float, float] | None = None,
             limit: float | None = None) -> tuple[float, float] | None:
        if node is not None and name not in node and optional:
            return default
        value = self.child(node, name, key)
        if value is None:
            if node is not None and name in node:
                self.fail(key, value, "expected a list of two numbers, got nothing")
            return None
        if not isinstance(value, list) or len(value) != 2:
            self.fail(key, value, "expected a list of two numbers")
            return None
        low = None if limit is None else -limit
        a = self.check_number(value[0], f"{key}[0]", low=low, high=limit)
        b = self.check_number(value[1], f"{key}[1]", low=low, high=limit)
        return None if a is None or b is None else (a, b)

    def text(self, node: dict | None, name: str, key: str, *, default: str) -> str:
        if node is None or name not in node:
            return default
        value = node[name]
        if not isinstance(value, str):
            self.fail(key, value, f"expected text, got {_type_name(value)}")
            return default
        return value


def _type_name(value: Any) -> str:
    if value is None:
        return "nothing"
    return {"str": "text", "dict": "a mapping", "list": "a list"}.get(
        type(value).__name__, type(value).__name__
    )


_EXPONENT = re.compile(r"^\s*([-+]?)(\d*)(?:\.(\d*))?[eE]([-+]?)(\d+)\s*$")


def _not_a_number(value: Any) -> str:
    message = f"expected a number, got {_type_name(value)}"
    match = _EXPONENT.match(value) if isinstance(value, str) else None
    if match is None or not (match[2] or match[3]):
        return message
    # YAML 1.1 (PyYAML) reads a number with an exponent only with a decimal point and a
    # signed exponent: 1e3 and 1.2e3 are text, 1.0e+3 and 1.2e+3 numbers
    sign, whole, fraction, exp_sign, exponent = match.groups()
    fixed = f"{sign}{whole or '0'}.{fraction or '0'}e{exp_sign or '+'}{exponent}"
    return message + f" (YAML reads {value.strip()} as text: write {fixed})"
