"""The organizers (scikit-learn-style estimators that learn a person's desk) and how to make, save and explain them.

* the interface (:mod:`.base`): :class:`Organizer`, :class:`DecodingOrganizer`, :func:`capabilities`;
* the models: :class:`ForestOrganizer`, :class:`AnyKForestOrganizer` (:mod:`.forest`), :class:`RandomOrganizer`
  (:mod:`.random`), :class:`MLNOrganizer` (:mod:`.mln`, on the engine in :mod:`deskorg.mln`);
* by name (:mod:`.registry`): :func:`make_model`, :func:`model_names`, :func:`model_class`, :func:`model_name`;
* model files (:mod:`.persistence`, ``docs/model-format.md``): :func:`save_model`, :func:`load_model`,
  :func:`read_meta`;
* :func:`explain` (:mod:`.explanations`): what a fitted model learned, in words.

Names load on first use: ``from deskorg.models import RandomOrganizer`` loads neither scipy nor the MLN engine.
"""

from .._deprecated import lazy as _lazy

_LAZY = {
    **{n: "deskorg.models.base" for n in ("DecodingOrganizer", "Organized", "Organizer", "capabilities")},
    "AnyKForestOrganizer": "deskorg.models.forest", "ForestOrganizer": "deskorg.models.forest",
    "RandomOrganizer": "deskorg.models.random", "place_uniform": "deskorg.models.random",
    "MLNOrganizer": "deskorg.models.mln",
    **{n: "deskorg.models.registry" for n in ("k_range", "make_model", "model_class", "model_name", "model_names")},
    **{n: "deskorg.models.persistence" for n in ("load_model", "read_meta", "save_model")},
    "Explanation": "deskorg.models.explanations", "explain": "deskorg.models.explanations",
}
__all__ = sorted(_LAZY)
__getattr__, __dir__ = _lazy(__name__, _LAZY, __all__)
