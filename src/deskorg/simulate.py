"""Deprecated: the data generators moved to :mod:`deskorg.datasets` (``deskorg.datasets.simulate``).
Every name here goes in deskorg 0.3.0."""

from ._deprecated import moved as _moved

__getattr__ = _moved(__name__, "deskorg.datasets.simulate")
