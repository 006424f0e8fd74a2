"""The place learners by name: what ``deskorg tidy --method`` offers, read without importing numpy.

:data:`PLACE_LEARNERS` maps a name to ``"module:Class"`` (imported on first use); every entry follows the
:class:`~deskorg.semantic.places.PlaceLearner` protocol, and ``tests/semantic/test_place_contract.py``
checks each one, so a learner registered here is covered without a new test.
"""

from __future__ import annotations

from importlib import import_module

from deskorg.errors import InputError

__all__ = ["DEFAULT_PLACE_LEARNER", "PLACE_LEARNERS", "make_place_learner", "place_learner_class"]

#: name -> "module:Class"; the first is the default
PLACE_LEARNERS: dict[str, str] = {
    "explained": "deskorg.semantic.evidence:ExplainedPlacer",
    "combined": "deskorg.semantic.places:CombinedPlacer",
    "transductive": "deskorg.semantic.places:TransductivePlacer",
    "prototype": "deskorg.semantic.places:PrototypePlacer",
    "nearest": "deskorg.semantic.places:NearestPlacer",
    "forest": "deskorg.semantic.places:ForestPlacer",
    "rule": "deskorg.semantic.places:RulePlacer",
}
DEFAULT_PLACE_LEARNER = "explained"


def place_learner_class(name: str) -> type:
    """The class registered as ``name``; :class:`~deskorg.errors.InputError` naming an unknown one."""
    try:
        module, _, cls = PLACE_LEARNERS[name].partition(":")
    except (KeyError, TypeError):
        raise InputError(f"place learner {name!r} is not known; expected one of {', '.join(PLACE_LEARNERS)}") from None
    return getattr(import_module(module), cls)


def make_place_learner(name: str, **params):
    """A new, unfitted place learner by name (its hyper-parameters are checked at ``fit``)."""
    return place_learner_class(name)(**params)
