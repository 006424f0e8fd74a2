"""The organizer interface every model shares, and the one place its parameters are checked.

:class:`Organizer` follows scikit-learn's estimator conventions (hyper-parameters
only in ``__init__``, learned state in trailing-underscore attributes,
``get_params``/``set_params``, ``__sklearn_tags__``) without importing
scikit-learn, so a loaded model predicts in a process that never loads it;
``clone``, ``cross_val_score`` and ``GridSearchCV`` work on it as on any
estimator.  :class:`DecodingOrganizer` adds what the probabilistic models
(forests, MLN) have in common: a ``decode`` parameter, ``decode_scenes``,
``predict``, ``organize`` by layout, and :meth:`organize_counted`.

Capabilities: callers ask :func:`capabilities` (``DECODES``: has
``decode_scenes`` and a ``decode`` parameter; ``TREES``: ``quad_trees_`` and
``rel_trees_`` node arrays; ``FORMULAS``: ``weighted_formulas()``) instead of
probing attributes.

Parameters are declared once per class in ``_parameter_constraints``
(name -> list of :class:`Constraint`, any of which may hold) and checked by
:meth:`Organizer.check_params` at ``fit`` and before prediction; a bad value
fails with its name, its value and what was expected.
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from ..core.annotation import annotate, off_desk_ids
from ..core.domain import Relations, Scene, parse_modalities
from ..core.metrics import score_scenes
from ..core.params import NONE, Constraint, check_param, integer, one_of, positive_number, text
from ..errors import InputError, InvalidParameterError

#: the most objects one scene may have for any model (a file or a request claiming more is refused)
MAX_STORED_K = 1000

#: capability names (see :func:`capabilities`)
DECODES, TREES, FORMULAS = "decodes", "trees", "formulas"


# --- declared parameter checks -----------------------------------------------------------------

#: the joint decoder's quadrant budget (expected quadrant score per object it may give away for relations,
#: :data:`deskorg.organize.decoding.QUAD_SLACK`): a number from 0 to 1
QUAD_SLACK_PARAM = [Constraint("a number from 0 to 1", lambda v: isinstance(v, (int, float, np.integer, np.floating))
                               and not isinstance(v, bool) and 0 <= v <= 1)]
#: a modality string; its letters are checked by :func:`deskorg.core.domain.parse_modalities`
MODALITIES = Constraint("a string of S, H, U, V", lambda v: isinstance(v, str))
#: a seed numpy takes (its legacy generators stop at 2**32 - 1)
SEED = [integer(0, 2**32 - 1), NONE]
#: the most trees a forest may grow (the default, "auto", grows at most 100; 10,000 take hours and gigabytes)
MAX_TREES = 10_000


# --- scene helpers shared by the models ----------------------------------------------------------

def as_scenes(scenes, what: str) -> list[Scene]:
    """``scenes`` as a list, accepting any sequence (list, tuple, numpy object array from CV splitters).

    Raises ``ValueError`` (naming ``what`` and the item) for one bare Scene or an item that is not a Scene.
    """
    if isinstance(scenes, Scene):
        raise InputError(f"{what}: expected a sequence of Scene, got one Scene (wrap it in a list)")
    out = list(scenes)
    for i, s in enumerate(out):
        if not isinstance(s, Scene):
            raise InputError(f"{what}: item {i} is {type(s).__name__}, expected a Scene")
    return out


def truth_scenes(scenes: Sequence[Scene], what: str) -> list[Scene]:
    """Scenes with complete relations: annotated when placed but not annotated; ``ValueError`` otherwise.

    Objects in an off-desk place (docs/format.md) are left out: they have no position to learn from.
    """
    out = []
    for s in scenes:
        off = off_desk_ids(s)
        if off:
            s = s.with_objects([o for o in s.objects if o.id not in off], s.relations)
        if s.relations is None:
            if not all(o.placed or o.polygon is not None for o in s.objects):  # a polygon places (format.md)
                raise InputError(f"{what}: scene {s.scene} has neither relations nor positions to learn from")
            s = annotate(s)
        r = s.relations
        missing = [o for o in s.ids if o not in r.quad]
        missing += [f"{a} {b}" for a in s.ids for b in s.ids if a != b and (a, b) not in r.dir]
        if missing:
            raise InputError(f"{what}: scene {s.scene} relations lack {', '.join(missing[:6])}"
                             f"{' ...' if len(missing) > 6 else ''}; annotate the scene first")
        out.append(s)
    return out


def learn_places(scenes: Sequence[Scene]):
    """Where the person of ``scenes`` puts things in named places (a fitted
    :class:`deskorg.semantic.desk.DeskPlacer`), or None when no object of theirs is in a place.

    Every model's ``fit`` keeps it as ``places_``; the model file stores it (docs/model-format.md).
    """
    from ..semantic.desk import fit_places, has_places

    return fit_places(scenes) if has_places(scenes) else None


def capabilities(model) -> frozenset[str]:
    """What ``model`` offers beyond fit/predict/organize/score: a subset of DECODES, TREES, FORMULAS.

    Read from the class attribute ``provides``; models that are not :class:`Organizer` subclasses may declare
    it too (one that still declares the attribute by its old name, ``capabilities``, is read as well).
    """
    provided = getattr(model, "provides", None)
    if provided is None:
        old = getattr(model, "capabilities", ())
        provided = old if isinstance(old, (set, frozenset, tuple, list)) else ()
    return frozenset(provided)


@dataclass
class Organized:
    """What :meth:`Organizer.organize_counted` gives: the placed scenes and what the decoder met."""

    scenes: list[Scene]
    conflicts: int = 0
    resolved: int = 0
    #: (scene id, reason) for scenes left out because they could not be laid out (``keep_going``)
    left_out: list[tuple[str, str]] = field(default_factory=list)
    method: str | None = None


# --- the base classes ---------------------------------------------------------------------------

class Organizer:
    """The organizer interface: ``fit(scenes)``, ``predict`` (relations), ``organize`` (placed scenes), ``score``.

    Subclasses declare ``_parameter_constraints`` and, when fitting learns
    something, keep ``requires_fit = True`` (``predict`` before ``fit`` then
    raises :class:`~deskorg.errors.NotFittedError`, which is also scikit-learn's).
    """

    _name = "organizer"
    _parameter_constraints: dict[str, list[Constraint]] = {}
    provides: frozenset[str] = frozenset()  #: what the model offers, read by :func:`capabilities`
    #: False when the model predicts without fitting (``random``); scikit-learn's tag says the same
    requires_fit = True

    # -- scikit-learn's estimator protocol ------------------------------------------------------------
    @classmethod
    def _get_param_names(cls) -> list[str]:
        sig = inspect.signature(cls.__init__)
        return sorted(p.name for p in sig.parameters.values() if p.name != "self" and p.kind != p.VAR_KEYWORD)

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        """The hyper-parameters (``__init__`` arguments) and their values."""
        return {name: getattr(self, name) for name in self._get_param_names()}

    def set_params(self, **params) -> "Organizer":
        """Set hyper-parameters by name; :class:`~deskorg.errors.InvalidParameterError` naming an unknown one.
        Returns ``self``."""
        valid = self._get_param_names()
        for name, value in params.items():
            if name not in valid:
                raise InvalidParameterError(f"{type(self).__name__}: no parameter {name!r}; its parameters are "
                                 f"{', '.join(valid)}")
            setattr(self, name, value)
        return self

    def __repr__(self) -> str:
        defaults = {p.name: p.default for p in inspect.signature(type(self).__init__).parameters.values()}
        changed = [f"{k}={v!r}" for k, v in self.get_params().items() if defaults.get(k, inspect.Parameter.empty) != v]
        return f"{type(self).__name__}({', '.join(changed)})"

    def __sklearn_tags__(self):
        # only scikit-learn's tooling calls this, so scikit-learn is already loaded
        from sklearn.utils import Tags, TargetTags

        return Tags(estimator_type=None, target_tags=TargetTags(required=False), transformer_tags=None,
                    regressor_tags=None, classifier_tags=None, requires_fit=self.requires_fit)

    def __sklearn_is_fitted__(self) -> bool:
        return not self.requires_fit or hasattr(self, "n_scenes_")

    def check_is_fitted(self) -> None:
        """Raise :class:`~deskorg.errors.NotFittedError` (also scikit-learn's) unless the model is fitted."""
        if not self.__sklearn_is_fitted__():
            from ..errors import NotFittedError  # made on first use: it derives from scikit-learn's

            raise NotFittedError(f"This {type(self).__name__} instance is not fitted yet: call 'fit' with "
                                 "scenes before using it")

    def check_params(self) -> None:
        """Check every declared hyper-parameter (:class:`~deskorg.errors.InvalidParameterError` naming a bad one)."""
        for name, constraints in self._parameter_constraints.items():
            check_param(name, getattr(self, name), constraints)

    def checked_modalities(self) -> str:
        """:meth:`check_params`, then the normalised modality string (e.g. ``"huv"`` -> ``"HUV"``)."""
        self.check_params()
        return parse_modalities(self.modalities)

    # -- the interface ------------------------------------------------------------------------------
    def fit(self, scenes: Sequence[Scene], y=None) -> "Organizer":  # pragma: no cover - abstract
        raise NotImplementedError

    def organize(self, scenes: Sequence[Scene]) -> list[Scene]:  # pragma: no cover - abstract
        raise NotImplementedError

    def predict(self, scenes: Sequence[Scene]) -> list[Relations]:
        """Relations per scene (those of the organised scene)."""
        return [s.relations for s in self.organize(scenes)]

    def score(self, scenes: Sequence[Scene], y=None) -> float:
        """The study's combined accuracy (:mod:`deskorg.core.metrics`) of :meth:`predict` on annotated ``scenes``."""
        data = truth_scenes(as_scenes(scenes, f"{self._name}.score"), f"{self._name}.score")
        return score_scenes(data, self.predict(data)).accuracy

    def organize_counted(self, scenes: Sequence[Scene], *, method: str | None = None,
                         keep_going: bool = False, progress=None) -> Organized:
        """:meth:`organize`, plus the decoder's conflicts (none for a model that does not decode)."""
        return Organized(self.organize(scenes))


class DecodingOrganizer(Organizer):
    """An organizer that predicts probabilities (``predict_proba``) and decodes them to consistent relations.

    ``decode`` (one of :data:`deskorg.organize.decoding.DECODERS`) picks the decoder; :mod:`deskorg.organize.layouts` turns relations into positions.
    """

    provides = frozenset({DECODES})

    def predict_proba(self, scenes):  # pragma: no cover - abstract
        raise NotImplementedError

    def _decode_method(self, method: str | None) -> str:
        """``method``, or the ``decode`` parameter when None, checked (with every parameter) before any work."""
        from ..organize.decoding import DECODERS

        self.check_params()
        method = self.decode if method is None else method
        check_param("decode", method, [one_of(*DECODERS)])
        return method

    def decode_probs(self, probs: Sequence, scenes: Sequence[Scene], method: str | None = None) -> list:
        """Decode ``probs`` (one :class:`~deskorg.core.domain.RelationProbs` per scene of ``scenes``) by ``method``
        or ``decode``; "joint" within the model's quadrant budget ``quad_slack``."""
        from ..organize.decoding import decode

        method = self._decode_method(method)
        slack = float(self.quad_slack) if method == "joint" else None
        return [decode(p, s, method, quad_slack=slack) for p, s in zip(probs, scenes)]

    def decode_scenes(self, scenes: Sequence[Scene], method: str | None = None) -> list:
        """Decoded results (``.relations``, ``.conflicts``, ``.resolved``) per scene, by ``method`` or ``decode``."""
        method = self._decode_method(method)
        data = as_scenes(scenes, f"{self._name}.predict")
        return self.decode_probs(self.predict_proba(data), data, method)

    def predict(self, scenes: Sequence[Scene]) -> list[Relations]:
        """Consistent relations per scene (the decoded :meth:`predict_proba`)."""
        return [r.relations for r in self.decode_scenes(scenes)]

    def organize(self, scenes: Sequence[Scene]) -> list[Scene]:
        """The scenes placed on their desks (x, y) so that they show the predicted relations."""
        from ..organize.layouts import layout

        data = as_scenes(scenes, f"{self._name}.organize")
        return [layout(s, rel) for s, rel in zip(data, self.predict(data))]

    def organize_counted(self, scenes: Sequence[Scene], *, method: str | None = None,
                         keep_going: bool = False, progress=None) -> Organized:
        """Organise ``scenes`` counting the conflicts the decoder met and resolved.

        Every scene is predicted first, so attribute and size problems surface
        before any decoding.  A scene that cannot be laid out raises
        :class:`deskorg.errors.LayoutError` (saying when unresolved conflicts are
        the cause) or, with ``keep_going``, is left out and listed in ``left_out``.
        ``progress(items, description)`` may wrap the per-scene loop.
        """
        from ..errors import LayoutError
        from ..organize.layouts import layout

        method = self._decode_method(method)
        data = as_scenes(scenes, f"{self._name}.organize")
        probs = self.predict_proba(data)
        pairs = list(zip(data, probs))
        res = Organized([], method=method)
        for s, p in (progress(pairs, "organizing") if progress is not None else pairs):
            r = self.decode_probs([p], [s], method)[0]
            res.conflicts += r.conflicts
            res.resolved += r.resolved
            try:
                res.scenes.append(layout(s, r.relations))
            except InputError as e:
                if r.resolved < r.conflicts:  # say why first: the layout error alone lists pairs, not the cause
                    e = LayoutError(f"scene {s.scene}: the {method} decoder could not resolve "
                                    f"{r.conflicts - r.resolved} of its {r.conflicts} conflicts, so the scene "
                                    f"cannot be laid out (a crowded desk?); --keep-going organises the others. "
                                    f"Layout: {e}")
                elif not isinstance(e, LayoutError):
                    e = LayoutError(str(e))
                if not keep_going:
                    raise e from None
                res.left_out.append((s.scene, str(e)))
        return res


__all__ = ["DECODES", "FORMULAS", "MODALITIES", "NONE", "SEED", "TREES", "Constraint", "DecodingOrganizer",
           "Organized", "Organizer", "QUAD_SLACK_PARAM", "as_scenes", "capabilities", "check_param", "integer", "one_of",
           "positive_number", "text", "truth_scenes"]
