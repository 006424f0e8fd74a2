"""Deprecated: the desk MLN and the ``mln`` organizer moved to :mod:`deskorg.models.mln` (the engine in
:mod:`deskorg.mln` depends on :mod:`deskorg.core` alone).  These names go in deskorg 0.3.0."""

from .._deprecated import moved as _moved

_NEW = "deskorg.models.mln"
__getattr__ = _moved(__name__, {n: _NEW for n in ("MLNOrganizer", "QUERY", "desk_mln", "desk_mln_text",
                                                 "organizer_from_mln", "scene_database")})
