"""Named places on a person's desk: learn which place each object goes to, then lay the objects out there.

A scene may name its places (docs/format.md: ``places`` with a ``kind`` - region, container, off-desk - and
an optional footprint) and each object its ``place``.  :class:`DeskPlacer` learns from a person's organised
scenes (the objects' names and the places they were in, derived from the footprints where not labelled) and,
for a new scene with the same kind of places, predicts a place for every object with the learner
``deskorg tidy`` uses (:class:`~deskorg.semantic.evidence.ExplainedPlacer`: by what things are, so objects
never seen before go where similar things went, or by an attribute - the study's colour, size, weight,
... an object carries, or what its name states - where the examples say so), then :func:`lay_out` puts each object inside its place: spread over a region's footprint, at the
centre of a container's (so it is IN what stands there), and without coordinates in an off-desk place.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from deskorg.core.annotation import annotate, derive_places
from deskorg.core.domain import Scene
from deskorg.errors import InputError

__all__ = ["DeskPlacer", "fit_places", "has_places", "lay_out", "place_scenes"]

#: at most this many examples in a stored place learner (a bound for a model file's state, checked on loading)
MAX_PLACE_EXAMPLES = 1_000_000


def _as_example(o) -> dict | str:
    """An object as the place learners take it: its name, with the study's attributes it carries."""
    from deskorg.core.domain import ATTRIBUTES

    attrs = {a: str(o.attribute(a)) for a in ATTRIBUTES if o.attribute(a) is not None}
    return {"name": o.label, **attrs} if attrs else o.label


class DeskPlacer:
    """Which named place each object goes to, learned from organised scenes (scikit-learn style).

    ``fit(scenes)`` takes every object with a ``place`` (given, or derived from footprints), with the
    study's attributes it carries; ``predict(scene)`` gives a place for each of the scene's objects, among
    the scene's own places (one without an example is reached by its name, at lower confidence).  The rule
    :meth:`describe` says for each place is the one :meth:`predict` applies.
    """

    def __init__(self, *, encoder=None):
        self.encoder = encoder

    def fit(self, scenes: Sequence[Scene]) -> DeskPlacer:
        names, places, attrs = [], [], []
        for s in scenes:
            for o in derive_places(s).objects:
                if o.place is not None:
                    names.append(o.label)
                    places.append(o.place)
                    ex = _as_example(o)
                    attrs.append({k: v for k, v in ex.items() if k != "name"} if isinstance(ex, dict) else {})
        if not names:
            raise InputError("no object of the training scenes is in a named place: give objects a 'place', or "
                             "the scenes 'places' with footprints that hold them (docs/format.md)")
        self.names_, self.places_, self.attributes_ = names, places, attrs
        self.classes_ = np.array(sorted(set(places)))
        self.rules_ = None
        self._whole = None
        return self

    def _examples(self) -> list:
        attrs = getattr(self, "attributes_", None) or [{}] * len(self.names_)
        return [{"name": n, **a} if a else n for n, a in zip(self.names_, attrs)]

    def fit_rules(self) -> DeskPlacer:
        """Induce each place's rule now (:meth:`describe`; it needs the encoder), so it can be stored."""
        self.rules_ = self.describe()
        return self

    def to_state(self) -> dict:
        """The learner as JSON (its examples, and its rules when :meth:`fit_rules` has run), for a model file."""
        out = {"learner": "explained", "names": list(self.names_), "places": list(self.places_),
               "rules": dict(self.rules_) if self.rules_ is not None else None}
        if any(getattr(self, "attributes_", None) or ()):
            out["attributes"] = [dict(a) for a in self.attributes_]
        return out

    @classmethod
    def from_state(cls, state, *, encoder=None) -> DeskPlacer:
        """The learner :meth:`to_state` stored; :class:`InputError` saying what is wrong with a bad state."""
        if not isinstance(state, dict):
            raise InputError("places: expected an object with names, places and rules")
        # 'prototype' is what files written before the explained placer say; their examples are read the same
        if state.get("learner") not in ("explained", "prototype"):
            raise InputError(f"places: learner {state.get('learner')!r} is not known (expected 'explained')")
        names, places, rules = state.get("names"), state.get("places"), state.get("rules")
        for key, v in (("names", names), ("places", places)):
            if not isinstance(v, list) or not v or not all(isinstance(x, str) for x in v):
                raise InputError(f"places: {key} is not a non-empty list of strings")
        attrs = state.get("attributes", [{}] * len(names))
        if not (isinstance(attrs, list) and all(isinstance(a, dict) and all(
                isinstance(k, str) and isinstance(v, str) for k, v in a.items()) for a in attrs)):
            raise InputError("places: attributes is not a list of objects of strings")
        if not (len(names) == len(places) == len(attrs)):
            raise InputError(f"places: {len(names)} names but {len(places)} places and {len(attrs)} attributes")
        if len(names) > MAX_PLACE_EXAMPLES:
            raise InputError(f"places: {len(names):,} examples, more than {MAX_PLACE_EXAMPLES:,}")
        if rules is not None and not (isinstance(rules, dict) and all(isinstance(v, str) for v in rules.values())
                                      and set(rules) == set(places)):
            raise InputError("places: rules is not one string per place")
        out = cls(encoder=encoder)
        out.names_, out.places_, out.attributes_ = list(names), list(places), [dict(a) for a in attrs]
        out.classes_ = np.array(sorted(set(places)))
        out.rules_ = dict(rules) if rules is not None else None
        out._whole = None
        return out

    def _whole_learner(self):
        """The learner fitted on every example, with no scene to place: what :meth:`describe` and
        :meth:`explanation` report.  Fitted once (a leave-one-out over every example), not once for each."""
        if getattr(self, "_whole", None) is None:
            self._whole = self._learner()
        return self._whole

    def _learner(self, unlabeled=(), places=None):
        from .evidence import ExplainedPlacer

        return ExplainedPlacer(encoder=self.encoder).fit(self._examples(), self.places_, unlabeled=unlabeled,
                                                         places=places)

    def predict_proba(self, scene: Scene) -> tuple[list[str], np.ndarray]:
        """The candidate places (the scene's own) and, per object, their probabilities."""
        if not scene.places:
            raise InputError(f"scene {scene.scene}: has no places to put the objects in (docs/format.md)")
        candidates = [p.name for p in scene.places]
        if not set(candidates) & set(self.places_):
            raise InputError(f"scene {scene.scene}: none of its places ({', '.join(candidates)}) "
                             f"appears in the training scenes ({', '.join(self.classes_)})")
        keep = [i for i, p in enumerate(self.places_) if p in candidates]
        attrs = getattr(self, "attributes_", None) or [{}] * len(self.names_)
        sub = DeskPlacer(encoder=self.encoder)
        sub.names_, sub.places_ = [self.names_[i] for i in keep], [self.places_[i] for i in keep]
        sub.attributes_ = [attrs[i] for i in keep]
        objects = [_as_example(o) for o in scene.objects]
        est = sub._learner(unlabeled=objects, places=candidates)
        proba = est.predict_proba(objects)
        cols = [list(est.classes_).index(c) for c in candidates]
        return candidates, proba[:, cols]

    def describe(self) -> dict[str, str]:
        """Each learned place's rule, in the examples' own words, from the training examples alone (the rule
        :meth:`predict` applies, :class:`~deskorg.semantic.evidence.ExplainedPlacer`), e.g.
        ``{"drawer": "things like chocolate bar, tea bags and chewing gum (snack or sweets or candy)"}``."""
        if getattr(self, "rules_", None) is not None:
            return dict(self.rules_)
        if len(self.classes_) < 2:
            return {str(c): "everything" for c in self.classes_}
        rules = self._whole_learner().describe()
        return {str(c): rules[str(c)] for c in self.classes_}

    def explanation(self) -> str:
        """What the examples support, in words (``"sorts by colour"``)."""
        if len(self.classes_) < 2:
            return "one place for everything"
        return self._whole_learner().explanation_

    def predict(self, scene: Scene) -> list[str]:
        """A place for each object of ``scene`` (its own places only)."""
        candidates, proba = self.predict_proba(scene)
        return [candidates[j] for j in proba.argmax(1)]


def has_places(scenes: Sequence[Scene]) -> bool:
    """Whether any of ``scenes`` names places or puts an object in one."""
    return any(s.places or any(o.place is not None for o in s.objects) for s in scenes)


def fit_places(scenes: Sequence[Scene], *, encoder=None) -> DeskPlacer | None:
    """The place learner of organised ``scenes`` with its rules induced (when the semantic extra's weights are
    installed), or None when no object is in a place.

    A desk model calls this in ``fit`` so its file carries where the person puts things and why (the rule
    per place), for ``deskorg organize`` and ``deskorg explain``.
    """
    if not has_places(scenes):
        return None
    if not any(o.place is not None for s in scenes for o in derive_places(s).objects):
        return None
    placer = DeskPlacer(encoder=encoder).fit(scenes)
    from deskorg.errors import MissingExtraError

    try:
        placer.fit_rules()
    except MissingExtraError:
        # training needs no weights: the rules are induced when they are first asked for (placing the
        # objects needs the weights anyway, and says so)
        pass
    return placer


def lay_out(scene: Scene, places: Sequence[str]) -> Scene:
    """``scene`` with object i in place ``places[i]``: spread on a grid over a region's footprint, at the
    centre of a container's, no coordinates in an off-desk place; an object whose place has no footprint
    keeps its position.  Relations are recomputed when every on-desk object has a position."""
    by_name = {p.name: p for p in scene.places}
    unknown = sorted(set(places) - set(by_name))
    if unknown:
        raise InputError(f"scene {scene.scene}: {', '.join(unknown)} is not one of its places")
    objs = [replace(o, place=p) for o, p in zip(scene.objects, places)]
    for name, p in by_name.items():
        members = [i for i, o in enumerate(objs) if o.place == name]
        if not members:
            continue
        if p.kind == "off-desk":
            for i in members:
                objs[i] = replace(objs[i], x=None, y=None, polygon=None)
        elif p.has_footprint and p.kind == "container":
            for i in members:
                objs[i] = replace(objs[i], x=p.x, y=p.y, polygon=None)
        elif p.has_footprint:
            cols = math.ceil(math.sqrt(len(members) * p.w / p.d))
            rows = math.ceil(len(members) / cols)
            for n, i in enumerate(members):
                r, c = divmod(n, cols)
                objs[i] = replace(objs[i], x=p.x - p.w / 2 + (c + 0.5) * p.w / cols,
                                  y=p.y + p.d / 2 - (r + 0.5) * p.d / rows, polygon=None)
    out = replace(scene, objects=tuple(objs), relations=None)
    off = {p.name for p in scene.places if p.kind == "off-desk"}
    if all(o.placed for o in out.objects if o.place not in off):
        out = annotate(out)
    return out


def place_scenes(train: Sequence[Scene], scenes: Sequence[Scene], *, encoder=None,
                 placer: DeskPlacer | None = None) -> list[Scene]:
    """Each of ``scenes`` with every object put in the place :class:`DeskPlacer` learned from ``train``
    (or ``placer``, already fitted; an object whose ``place`` is given keeps it) and laid out there
    (:func:`lay_out`)."""
    placer = placer if placer is not None else DeskPlacer(encoder=encoder).fit(train)
    return [lay_out(s, [o.place or p for o, p in zip(s.objects, placer.predict(s))]) for s in scenes]
