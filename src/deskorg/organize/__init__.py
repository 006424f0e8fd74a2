"""From predicted probabilities to a desk: consistent relations (decoding) and positions (layouts).

* :func:`decode` (:mod:`.decoding`, ``docs/decoding.md``) turns a model's probabilities into relations
  that one desk can satisfy; :data:`DECODERS` names the decoders, :class:`DecodeResult` is what one returns;
* :func:`layout` (:mod:`.layouts`) places the objects so that they show those relations;
* :mod:`.constraints`: which relations can hold together (sectors, IN fits, realisability).
"""

from .._deprecated import lazy as _lazy

_LAZY = {"DECODERS": "deskorg.organize.decoding", "DecodeResult": "deskorg.organize.decoding",
         "decode": "deskorg.organize.decoding", "layout": "deskorg.organize.layouts"}
__all__ = sorted(_LAZY)
__getattr__, __dir__ = _lazy(__name__, _LAZY, __all__)
