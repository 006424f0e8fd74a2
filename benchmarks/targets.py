"""The one convention every benchmark follows for its targets.

A benchmark calls :meth:`Targets.check` once per target; a met target prints
``met: ...``, a missed one ``MISSED: ...``; :meth:`Targets.exit_code` prints a
last line and returns the exit status: 1 when any target was missed, else 0.
``benchmarks/run.py`` reads only that status.  ``quick_args`` adds the
``--quick`` flag every benchmark takes (``run.py --quick`` passes it on).
"""

from __future__ import annotations

import argparse
import os


class Targets:
    """Records each target's verdict as it is checked."""

    def __init__(self) -> None:
        self.missed: list[str] = []
        self.met: list[str] = []

    def check(self, what: str, ok: bool, got: str = "") -> bool:
        """Print ``met: WHAT (GOT)`` or ``MISSED: WHAT (GOT)``; returns ``ok``."""
        line = what + (f" ({got})" if got else "")
        (self.met if ok else self.missed).append(line)
        print(f"{'met' if ok else 'MISSED'}: {line}", flush=True)
        return bool(ok)

    def exit_code(self) -> int:
        """Print the summary line and return 1 if any target was missed, else 0."""
        if self.missed:
            print(f"{len(self.missed)} of {len(self.missed) + len(self.met)} targets MISSED", flush=True)
            return 1
        print(f"all {len(self.met)} targets met" if self.met else "no targets checked", flush=True)
        return 0


def quick_args(ap: argparse.ArgumentParser, what: str) -> argparse.ArgumentParser:
    """Add ``--quick`` (``what``: what the quick pass does) to ``ap``."""
    ap.add_argument("--quick", action="store_true", help=f"a short pass for benchmarks/run.py --quick: {what}")
    return ap


def load() -> str:
    """The load average now, for the header of a benchmark's output."""
    return f"load average {' '.join(f'{x:.1f}' for x in os.getloadavg())} on {os.cpu_count()} cores"
