"""deskorg's version: :data:`VERSION`, which ``pyproject.toml`` reads too (``[tool.setuptools.dynamic]``).

Modules that record the version (model files, results, power runs) import :func:`version` from here, never
``__version__`` from the package front page, so no module depends on ``deskorg/__init__``.  CHANGELOG.md says
what each version changed.
"""

from __future__ import annotations

#: the version of this source tree (the installed distribution's metadata is made from it)
VERSION = "0.2.0"


def version() -> str:
    """This deskorg's version, e.g. ``"0.2.0"``."""
    return VERSION
