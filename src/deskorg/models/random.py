"""The study's baseline organizer: every object placed uniformly at random on the desk.

:func:`place_uniform` is the placement itself (the study app reuses it for
its "Random" desks); :class:`RandomOrganizer` wraps it in the organizer
interface shared by all models (see :mod:`deskorg.models.registry`).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Sequence

import numpy as np

from ..core.annotation import annotate
from ..core.domain import RelationProbs, Scene
from ..core.geometry import bounds
from ..errors import InputError
from .base import MODALITIES, SEED, Organizer, as_scenes, learn_places
from .features import fingerprint


def _extent(obj) -> tuple[float, float, float, float]:
    """(left, below, right, above): how far the footprint reaches from the centre in each direction."""
    if obj.polygon is not None and obj.placed:
        x0, y0, x1, y1 = bounds(obj)
        return obj.x - x0, obj.y - y0, x1 - obj.x, y1 - obj.y
    return obj.w / 2, obj.d / 2, obj.w / 2, obj.d / 2


def place_uniform(scene: Scene, rng: np.random.Generator) -> Scene:
    """``scene`` with every object's centre drawn uniformly at random, footprint kept on the desk, annotated.

    Positions already in ``scene`` are ignored (a polygon footprint moves with
    its object).  Objects may overlap, as in the study's random positioner.
    Raises ``ValueError`` naming the objects that have no footprint (w, d) or
    that are larger than the desk.
    """
    missing = [o.id for o in scene.objects if (o.w is None or o.d is None) and not (o.polygon is not None and o.placed)]
    if missing:
        raise InputError(f"scene {scene.scene}: objects {', '.join(missing)} have no footprint (w and d), "
                         "which placing them on the desk needs")
    hw, hd = scene.desk.width / 2, scene.desk.depth / 2
    placed = []
    too_big = []
    for o in scene.objects:
        left, below, right, above = _extent(o)
        if left + right > 2 * hw + 1e-12 or below + above > 2 * hd + 1e-12:
            too_big.append(o.id)
            continue
        x = rng.uniform(-hw + left, hw - right)
        y = rng.uniform(-hd + below, hd - above)
        placed.append(o.moved(x, y) if o.placed else replace(o, x=float(x), y=float(y)))
    if too_big:
        raise InputError(f"scene {scene.scene}: objects {', '.join(too_big)} are larger than the "
                         f"{scene.desk.width:g} x {scene.desk.depth:g} desk")
    return annotate(scene.with_objects(placed))


class RandomOrganizer(Organizer):
    """The study's "random" model: objects placed uniformly at random on the desk, then annotated.

    It learns nothing, so it predicts without ``fit`` (``requires_fit`` is
    False, as its scikit-learn tag says); ``modalities`` is accepted (and
    checked) only so that it is interchangeable with the learned models.  Each
    call of ``predict_proba``, ``predict`` or ``organize`` draws from a fresh
    generator seeded by ``random_state``, so with an integer seed the three
    agree on the same input (``predict_proba`` is one-hot on the sampled
    scene's relations).  ``random_state=None`` draws fresh randomness each call.
    """

    _name = "random"
    _parameter_constraints = {"modalities": [MODALITIES], "random_state": SEED}
    requires_fit = False

    def __init__(self, modalities: str = "HUV", random_state: int | None = 0):
        self.modalities = modalities
        self.random_state = random_state

    def fit(self, scenes: Sequence[Scene], y=None) -> "RandomOrganizer":
        """Check the parameters and remember how many scenes were seen; nothing is learned but the named places."""
        self.modalities_ = self.checked_modalities()
        data = as_scenes(scenes, "random.fit")
        self.places_ = learn_places(data)
        self.n_scenes_ = len(data)
        self.fingerprint_ = fingerprint(data)
        return self

    def organize(self, scenes: Sequence[Scene]) -> list[Scene]:
        """The scenes placed uniformly at random, with their relations."""
        self.check_params()
        rng = np.random.default_rng(self.random_state)
        return [place_uniform(s, rng) for s in as_scenes(scenes, "random.organize")]

    def predict_proba(self, scenes: Sequence[Scene]) -> list[RelationProbs]:
        return [RelationProbs.from_relations(s.ids, s.relations) for s in self.organize(scenes)]

    # Persistence hooks (see deskorg.models.registry): nothing learned beyond the scene count.
    def _to_state(self) -> tuple[dict, dict[str, np.ndarray]]:
        return {"n_scenes": self.n_scenes_, "fingerprint": self.fingerprint_}, {}

    def _from_state(self, state: dict, arrays: dict[str, np.ndarray]) -> None:
        self.modalities_ = self.checked_modalities()
        self.n_scenes_ = int(state["n_scenes"])
        self.fingerprint_ = str(state["fingerprint"])
