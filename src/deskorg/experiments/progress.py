"""Progress of long work, for the Python API and the command line alike.

:func:`deskorg.experiments.run.run_experiment` and
:func:`deskorg.experiments.power.power_analysis` take ``progress=``, one of:

* a **callback** of one argument: it gets a :class:`ProgressUpdate` when a stage
  starts (``done == 0``) and after every step of it, e.g.
  ``run_experiment(..., progress=lambda u: print(u.line()))``;
* an **iterator wrapper** ``progress(iterable, description, total=...)`` that
  yields the items (as ``deskorg.cli._common.progress`` does, drawing a bar).

The core never prints: what is shown, and where, is the caller's choice.
"""

from __future__ import annotations

import inspect
import time
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Iterator


@dataclass(frozen=True)
class ProgressUpdate:
    """Where one stage of long work stands: ``done`` of ``total`` steps after ``elapsed`` seconds."""

    stage: str
    done: int
    total: int
    elapsed: float

    @property
    def fraction(self) -> float:
        return self.done / self.total if self.total else 1.0

    @property
    def remaining(self) -> float | None:
        """Seconds left at the rate so far (None before the first step is done)."""
        if not self.done or not self.total:
            return None
        return self.elapsed / self.done * (self.total - self.done)

    def line(self) -> str:
        """One plain line, e.g. ``evaluating: 12/600 (2%), 15 s, about 12 min left``."""
        left = self.remaining
        eta = "" if left is None or self.done >= self.total else f", about {duration(left)} left"
        pct = f" ({100 * self.fraction:.0f}%)" if self.total else ""
        return f"{self.stage}: {self.done}/{self.total}{pct}, {duration(self.elapsed)}{eta}"


def duration(seconds: float) -> str:
    """``42 s``, ``3 min 5 s``, ``1 h 02 min``: a duration as a person reads it."""
    s = int(round(seconds))
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60} s" if s < 600 else f"{round(s / 60)} min"
    return f"{s // 3600} h {(s % 3600) // 60:02d} min"


def _is_callback(fn: Callable) -> bool:
    try:
        params = [p for p in inspect.signature(fn).parameters.values()
                  if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD, p.VAR_POSITIONAL)]
    except (TypeError, ValueError):  # a builtin without a signature: treat it as a callback
        return True
    return len(params) == 1 and params[0].kind != params[0].VAR_POSITIONAL


def as_wrapper(progress: Callable | None) -> Callable[..., Iterable]:
    """``progress`` (None, a callback or an iterator wrapper: see the module docstring) as an iterator wrapper."""
    if progress is None:
        return lambda items, description, total=None: items
    if not _is_callback(progress):
        return progress

    def wrap(items: Iterable[Any], description: str, total: int | None = None) -> Iterator[Any]:
        n = total if total is not None else len(items)  # type: ignore[arg-type]
        start = time.monotonic()
        progress(ProgressUpdate(description, 0, n, 0.0))
        done = 0
        for item in items:
            yield item
            done += 1
            progress(ProgressUpdate(description, done, n, time.monotonic() - start))

    return wrap
