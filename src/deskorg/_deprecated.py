"""Old import paths that keep working for one release, with a :class:`DeprecationWarning`.

A module whose names moved sets ``__getattr__ = moved(__name__, {"Name": "new.module", ...})``: the
first use of an old name imports the new home (by its string, so the old module does not import it, and
the one-way layers stay one-way), warns once per use site, and returns the same object.
"""

from __future__ import annotations

import warnings
from importlib import import_module
from typing import Callable, Mapping


def moved(old: str, names: Mapping[str, str], *, computed: Mapping[str, Callable[[], object]] | None = None,
          removed_in: str = "the next release") -> Callable[[str], object]:
    """A module ``__getattr__`` for ``old`` that forwards each name in ``names`` (name -> its new module).

    ``computed`` holds the module's own lazily computed names (name -> a function of no arguments), which
    are current, not deprecated.
    """

    def __getattr__(name: str):
        if computed and name in computed:
            return computed[name]()
        try:
            new = names[name]
        except KeyError:
            raise AttributeError(f"module {old!r} has no attribute {name!r}") from None
        warnings.warn(f"{old}.{name} moved to {new}.{name}; the old name goes in {removed_in}",
                      DeprecationWarning, stacklevel=2)
        return getattr(import_module(new), name)

    return __getattr__
