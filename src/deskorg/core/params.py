"""Declared parameter checks, shared by every estimator (the desk models, the place learners).

A class declares ``_parameter_constraints`` (name -> list of :class:`Constraint`, any of which may hold);
:func:`check_param` fails with the name, the value and what was expected.  Pure: no I/O, no scikit-learn.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import InvalidParameterError

__all__ = ["NONE", "Constraint", "check_param", "integer", "number", "one_of", "positive_number", "text"]


@dataclass(frozen=True)
class Constraint:
    """One acceptable form of a parameter value: ``test(value)`` holds; ``text`` says it in words."""

    text: str
    test: Callable[[Any], bool]


def _is_int(v) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, bool)


def integer(low: int, high: int | None = None) -> Constraint:
    """An integer ``>= low`` (and ``<= high``: every count a user can set is bounded before work starts;
    booleans are not integers here)."""
    if high is None:
        words = {0: "a non-negative integer", 1: "a positive integer"}.get(low, f"an integer >= {low}")
        return Constraint(words, lambda v: _is_int(v) and v >= low)
    return Constraint(f"an integer from {low:,} to {high:,}", lambda v: _is_int(v) and low <= v <= high)


def positive_number() -> Constraint:
    """A finite number ``> 0``."""
    return Constraint("a positive number",
                      lambda v: isinstance(v, (int, float, np.number)) and not isinstance(v, bool)
                      and bool(np.isfinite(v)) and v > 0)


def one_of(*values: str) -> Constraint:
    """One of the strings ``values``."""
    return Constraint(f"one of {', '.join(values)}", lambda v: isinstance(v, str) and v in values)


def text(words: str = "a string") -> Constraint:
    """Any string (``words`` says which)."""
    return Constraint(words, lambda v: isinstance(v, str))


NONE = Constraint("None", lambda v: v is None)


def number(low: float, high: float | None = None) -> Constraint:
    """A finite number ``>= low`` (and ``<= high``); booleans are not numbers here."""
    words = f"a number >= {low:g}" if high is None else f"a number from {low:g} to {high:g}"
    return Constraint(words, lambda v: isinstance(v, (int, float, np.number)) and not isinstance(v, bool)
                      and bool(np.isfinite(v)) and v >= low and (high is None or v <= high))


def check_param(name: str, value: Any, constraints: Sequence[Constraint]) -> None:
    """Raise :class:`InvalidParameterError` naming ``name`` and ``value`` unless one of ``constraints`` holds."""
    if not any(c.test(value) for c in constraints):
        raise InvalidParameterError(f"{name} {value!r}: expected {' or '.join(c.text for c in constraints)}")
