"""Small organizer doubles for the evaluate/report/CLI/dask tests (no tests here).

They follow the organizer interface (fit/predict over scenes, modalities and
random_state in __init__) but are tiny and deterministic, so the tests do not
depend on the real models' speed or accuracy.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

import numpy as np
from sklearn.base import BaseEstimator

from deskorg.core.domain import QUADRANTS, RELATIONS, Relations, modality_attributes
from deskorg.errors import UnsupportedConditionError
from deskorg.models.base import DECODES


def _key(obj, attrs):
    return tuple(obj.attribute(a) for a in attrs)


class MajorityOrganizer(BaseEstimator):
    """Predicts the most common quadrant / relation seen for the same attribute values (modalities only)."""

    def __init__(self, modalities: str = "HUV", random_state: int | None = 0):
        self.modalities = modalities
        self.random_state = random_state

    def fit(self, scenes, y=None):
        attrs = modality_attributes(self.modalities)
        quad, rel = {}, {}
        allq, allr = Counter(), Counter()
        for s in scenes:
            objs = {o.id: o for o in s.objects}
            for o in s.objects:
                quad.setdefault(_key(o, attrs), Counter())[s.relations.quad[o.id]] += 1
                allq[s.relations.quad[o.id]] += 1
            for (a, b), r in s.relations.dir.items():
                rel.setdefault((_key(objs[a], attrs), _key(objs[b], attrs)), Counter())[r] += 1
                allr[r] += 1
        self.attrs_ = attrs
        self.quad_ = {k: c.most_common(1)[0][0] for k, c in quad.items()}
        self.rel_ = {k: c.most_common(1)[0][0] for k, c in rel.items()}
        self.default_quad_ = allq.most_common(1)[0][0]
        self.default_rel_ = allr.most_common(1)[0][0]
        return self

    def predict(self, scenes):
        out = []
        for s in scenes:
            keys = {o.id: _key(o, self.attrs_) for o in s.objects}
            quad = {o: self.quad_.get(k, self.default_quad_) for o, k in keys.items()}
            rel = {(a, b): self.rel_.get((keys[a], keys[b]), self.default_rel_)
                   for a in keys for b in keys if a != b}
            out.append(Relations(quad, rel))
        return out


class CoinOrganizer(BaseEstimator):
    """Uniformly random quadrants and relations from ``random_state`` (ignores modalities)."""

    def __init__(self, modalities: str = "HUV", random_state: int | None = 0):
        self.modalities = modalities
        self.random_state = random_state

    def fit(self, scenes, y=None):
        self.n_scenes_ = len(scenes)
        return self

    def predict(self, scenes):
        rng = np.random.default_rng(self.random_state)
        out = []
        for s in scenes:
            quad = {o: int(rng.choice(QUADRANTS)) for o in s.ids}
            rel = {(a, b): str(rng.choice(RELATIONS)) for a in s.ids for b in s.ids if a != b}
            out.append(Relations(quad, rel))
        return out


class FixedKOrganizer(MajorityOrganizer):
    """Like MajorityOrganizer but, like a fixed-K model, refuses scenes of different sizes."""

    def fit(self, scenes, y=None):
        ks = sorted({s.k for s in scenes})
        if len(ks) > 1:
            raise UnsupportedConditionError(f"scenes have {ks} objects; this model needs one fixed K")
        return super().fit(scenes)


@dataclass
class _Decoded:
    relations: Relations
    conflicts: int
    resolved: int


class DecodingOrganizer(MajorityOrganizer):
    """Reports one conflict per scene, resolved, through the optional ``decode_scenes`` it declares."""

    provides = frozenset({DECODES})

    def decode_scenes(self, scenes):
        return [_Decoded(r, 1, 1) for r in self.predict(scenes)]


class BuggyOrganizer(MajorityOrganizer):
    """Has a bug (TypeError), which must stop the run rather than be skipped."""

    def fit(self, scenes, y=None):
        raise TypeError("a bug")


DOUBLES = {"majority": MajorityOrganizer(), "random": CoinOrganizer()}
