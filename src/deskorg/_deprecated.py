"""Old import paths that keep working for one release, with a :class:`DeprecationWarning`, and lazy exports.

Every deprecated name goes in deskorg :data:`REMOVED_IN` (its warning says so; CHANGELOG.md lists them).

A module whose names moved sets ``__getattr__ = moved(__name__, {"Name": "new.module", ...})`` (or
``moved(__name__, "new.module")`` for a whole module that moved): the first use of an old name imports the
new home (by its string, so the old module does not import it, and the one-way layers stay one-way), warns,
and returns the same object.  A package's ``__init__`` that exports names of its submodules without
importing them sets ``__getattr__, __dir__ = lazy(__name__, {"Name": "package.module", ...}, __all__)``.
"""

from __future__ import annotations

import sys
import warnings
from importlib import import_module
from typing import Callable, Iterable, Mapping

#: the release that removes every name deprecated in 0.2.0
REMOVED_IN = "0.3.0"


def moved(old: str, names: Mapping[str, str] | str, *, computed: Mapping[str, Callable[[], object]] | None = None,
          removed_in: str = REMOVED_IN) -> Callable[[str], object]:
    """A module ``__getattr__`` for ``old`` that forwards each name in ``names`` (name -> its new module), or
    every name of the module ``names`` names.

    ``computed`` holds the module's own lazily computed names (name -> a function of no arguments), which
    are current, not deprecated.
    """

    def __getattr__(name: str):
        if computed and name in computed:
            return computed[name]()
        new = names if isinstance(names, str) else names.get(name)
        if new is None or name.startswith("__"):
            raise AttributeError(f"module {old!r} has no attribute {name!r}")
        module = import_module(new)
        if not hasattr(module, name):
            raise AttributeError(f"module {old!r} has no attribute {name!r}")
        warnings.warn(f"{old}.{name} moved to {new}.{name}; the old name goes in deskorg {removed_in}",
                      DeprecationWarning, stacklevel=2)
        return getattr(module, name)

    return __getattr__


def lazy(package: str, exports: Mapping[str, str], public: Iterable[str],
         *, deprecated: Mapping[str, str] | None = None) -> tuple[Callable[[str], object], Callable[[], list[str]]]:
    """``__getattr__`` and ``__dir__`` for ``package``: each name in ``exports`` (name -> the module that
    defines it) is imported on first use and then kept; ``deprecated`` names (name -> their new home) warn."""
    old = moved(package, dict(deprecated or {}))
    public = list(public)

    def __getattr__(name: str):
        if name in exports:
            value = getattr(import_module(exports[name]), name)
            setattr(sys.modules[package], name, value)  # later lookups skip __getattr__
            return value
        return old(name)

    def __dir__() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(public))

    return __getattr__, __dir__


def renamed(module: str, names: Mapping[str, str], *, removed_in: str = REMOVED_IN) -> Callable[[str], object]:
    """A module ``__getattr__`` for ``module`` that answers each old name in ``names`` (old -> new name in the
    same module) with the new one's value, and a :class:`DeprecationWarning`."""

    def __getattr__(name: str):
        if name not in names:
            raise AttributeError(f"module {module!r} has no attribute {name!r}")
        warnings.warn(f"{module}.{name} is now {module}.{names[name]}; the old name goes in deskorg {removed_in}",
                      DeprecationWarning, stacklevel=2)
        return getattr(sys.modules[module], names[name])

    return __getattr__
