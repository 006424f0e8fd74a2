"""The core: domain types, the scene format, annotation, metrics, geometry and files; it imports no other layer.

* domain (:mod:`.domain`): :class:`Scene`, :class:`DeskObject`, :class:`Desk`, :class:`Relations`,
  :class:`RelationProbs`, the attribute domains and modality sets;
* the scene format (:mod:`.scenefile`, ``docs/format.md``): :func:`read_scenes`, :func:`parse_scenes`,
  :func:`write_scenes`, :class:`Problem`;
* annotation (:mod:`.annotation`): :func:`annotate`, :func:`annotate_all`, :func:`annotate_relations`, :func:`is_in`;
* metrics (:mod:`.metrics`): :func:`score_scenes`, :func:`count_correct` (one scene's :class:`Tally`);
* :func:`load_catalogue` (:mod:`.catalogue`), :func:`summarize` (:mod:`.describe`).

Names load on first use (PEP 562), so importing one core module does not import the others.
"""

from .._deprecated import lazy as _lazy

_DOMAIN = "deskorg.core.domain"
_LAZY = {
    **{n: _DOMAIN for n in ("ATTRIBUTES", "COLORS", "DIRECTIONS", "DOMAINS", "MODALITY_ATTRIBUTES", "MODALITY_SETS",
                            "QUADRANTS", "RELATIONS", "RIGIDITIES", "SHAPES", "SIZES", "UTILITIES", "WEIGHTS", "Desk",
                            "DeskObject", "RelationProbs", "Relations", "Scene", "modality_attributes", "opposite",
                            "parse_modalities")},
    **{n: "deskorg.core.scenefile" for n in ("parse_scenes", "read_scenes", "write_scenes")},
    "Problem": "deskorg.core.reading",
    **{n: "deskorg.core.annotation" for n in ("annotate", "annotate_all", "annotate_relations", "is_in")},
    **{n: "deskorg.core.metrics" for n in ("Tally", "count_correct", "score_scenes")},
    "load_catalogue": "deskorg.core.catalogue",
    "summarize": "deskorg.core.describe",
}
__all__ = sorted(_LAZY)
__getattr__, __dir__ = _lazy(__name__, _LAZY, __all__)
