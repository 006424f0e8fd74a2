"""Deprecated: the haptic measurements moved to :mod:`deskorg.perceive` (``deskorg.perceive.haptics``).
Every name here goes in deskorg 0.3.0."""

from ._deprecated import moved as _moved

__getattr__ = _moved(__name__, "deskorg.perceive.haptics")
