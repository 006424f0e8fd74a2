"""The installed deskorg's version, read once from the package metadata.

Modules that record the version (model files, results, power runs) import
:func:`version` from here, never ``__version__`` from the package front page,
so no module depends on ``deskorg/__init__``.
"""

from __future__ import annotations

from functools import lru_cache


@lru_cache(maxsize=None)
def version() -> str:
    """The version of the installed distribution (``"0.0.0"`` in a source tree that was never installed)."""
    # importlib.metadata costs ~50 ms, which every CLI start would pay; read it on first use
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as _dist_version

    try:
        return _dist_version("deskorg")
    except PackageNotFoundError:  # pragma: no cover - running from a source tree without install
        return "0.0.0"
