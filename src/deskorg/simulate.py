"""Data generators: the study's synthetic scenes and study-shaped simulated participants.

Both generators place objects by rules, then annotate them with
:func:`deskorg.core.annotation.annotate`; ``docs/simulate.md`` documents the rules.
Every draw comes from one ``numpy.random.Generator`` seeded by the caller, so
a seed reproduces a data set exactly.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from .core.annotation import annotate
from .core.catalogue import instance, load_catalogue
from .core.domain import COLORS, DOMAINS, SHAPES, Desk, DeskObject, Scene
from .core.packing import (
    STUDY_DESK,
    PlacementError,
    place_by_quadrant,
)


def _draw_items(catalogue, k: int, rng) -> list[DeskObject]:
    idx = rng.integers(0, len(catalogue), size=k)
    return [catalogue[i] for i in idx]


def corrupt(obj: DeskObject, p: float, rng: np.random.Generator) -> DeskObject:
    """With probability ``p`` per attribute, replace it by a different value of its domain."""
    changes = {}
    for attr, domain in DOMAINS.items():
        v = obj.attribute(attr)
        if v is not None and rng.random() < p:
            others = [x for x in domain if x != v]
            changes[attr] = others[rng.integers(len(others))]
    return replace(obj, **changes) if changes else obj


# --- the study's synthetic data ---------------------------------------------------------

def synthetic_quadrant(o: DeskObject) -> int:
    """The synthetic rule for an object's quadrant (utility first, then shape)."""
    if o.utility >= 6:
        return 4  # most useful: near, on the right
    if o.utility >= 4:
        return 1  # useful: far right
    return 2 if o.shape in ("cylinder", "cube") else 3


def synthetic_order(o: DeskObject) -> tuple:
    """West-to-east order within a quadrant: by colour, then shape, then utility (high first)."""
    return (COLORS.index(o.color), SHAPES.index(o.shape), -o.utility, o.extra.get("item", o.id))


def simulate_synthetic(n_scenes: int = 30, noise: float = 0.0, seed: int = 0, catalogue=None,
                       desk: Desk = STUDY_DESK, min_objects: int = 6, max_objects: int = 9) -> list[Scene]:
    """The study's synthetic data: 6-9 objects per scene placed by fixed rules, then noise.

    Attributes are corrupted with probability ``noise`` *after* placement: the
    positions follow the true attributes, the file records noisy annotations.
    """
    if not 0.0 <= noise <= 1.0:
        raise ValueError(f"noise {noise!r} is not a probability in [0, 1]")
    if not 1 <= min_objects <= max_objects:
        raise ValueError(f"objects: expected 1 <= min_objects ({min_objects}) <= max_objects ({max_objects})")
    catalogue = load_catalogue() if catalogue is None else catalogue
    # Separate streams: the same seed gives the same desks at every noise level.
    scene_seq, noise_seq = np.random.SeedSequence(seed).spawn(2)
    rng, noise_rng = np.random.default_rng(scene_seq), np.random.default_rng(noise_seq)
    scenes = []
    for n in range(1, n_scenes + 1):
        for _attempt in range(100):
            k = int(rng.integers(min_objects, max_objects + 1))
            objs = [instance(it, f"o{i + 1}") for i, it in enumerate(_draw_items(catalogue, k, rng))]
            quads = {o.id: synthetic_quadrant(o) for o in objs}
            try:
                placed = place_by_quadrant(desk, objs, quads, synthetic_order, False, None, into_container=False)
                break
            except PlacementError:
                continue
        else:  # pragma: no cover - the default catalogue always fits within a few draws
            raise PlacementError(f"could not place scene {n} after 100 draws")
        scene = annotate(Scene(scene=f"syn-s{n:02d}", objects=tuple(placed), desk=desk, person="synthetic",
                               extra={"noise": noise}))
        if noise > 0:
            scene = replace(scene, objects=tuple(corrupt(o, noise, noise_rng) for o in scene.objects))
        scenes.append(scene)
    return scenes


# --- simulated study participants -----------------------------------------------------

#: attributes a participant may organise by (utility is each person's own rating)
PREFERENCE_ATTRIBUTES = ("color", "shape", "size", "weight", "rigidity", "utility")


@dataclass(frozen=True)
class Preference:
    """One simulated participant's organising habit (see ``docs/simulate.md``).

    ``side_attr`` values in ``right_values`` go to the right half, ``row_attr``
    values in ``far_values`` to the far half; within a quadrant objects are
    ordered along x by ``order_attr`` ranked by ``order_rank``, reversed when
    ``reverse``.  ``cup`` puts writing tools IN a pen cup of the same quadrant.
    ``axis`` is ``"x"`` for rows, ``"y"`` for columns.  ``adherence`` is the
    probability each object follows the rule.
    """

    person: str
    side_attr: str
    right_values: frozenset
    row_attr: str
    far_values: frozenset
    order_attr: str
    order_rank: tuple
    reverse: bool
    cup: bool
    adherence: float
    axis: str = "x"
    utilities: dict = field(default_factory=dict)

    def quadrant(self, o: DeskObject) -> int:
        right = o.attribute(self.side_attr) in self.right_values
        far = o.attribute(self.row_attr) in self.far_values
        return (1 if right else 2) if far else (4 if right else 3)

    def order(self, o: DeskObject) -> tuple:
        return (self.order_rank.index(o.attribute(self.order_attr)), o.extra.get("item", o.id))


def _split(attr: str, rng) -> frozenset:
    domain = DOMAINS[attr]
    if attr == "utility":
        t = int(rng.integers(3, 6))  # threshold 3, 4 or 5
        return frozenset(u for u in domain if u >= t)
    while True:
        mask = rng.random(len(domain)) < 0.5
        if 0 < mask.sum() < len(domain):
            return frozenset(v for v, m in zip(domain, mask) if m)


def draw_preference(person: str, catalogue, rng: np.random.Generator) -> Preference:
    """Draw one participant's habit, adherence and utility ratings."""
    side, row = rng.choice(len(PREFERENCE_ATTRIBUTES), size=2, replace=False)
    side_attr, row_attr = PREFERENCE_ATTRIBUTES[side], PREFERENCE_ATTRIBUTES[row]
    order_attr = ("utility", "color", "shape", "size")[int(rng.integers(4))]
    rank = tuple(DOMAINS[order_attr][i] for i in rng.permutation(len(DOMAINS[order_attr])))
    if order_attr == "utility":  # people order by usefulness monotonically
        rank = tuple(sorted(DOMAINS["utility"], reverse=bool(rng.random() < 0.5)))
    utilities = {it.id: int(np.clip(round(it.utility + rng.normal(0, 1.2)), 1, 7)) for it in catalogue}
    return Preference(person=person, side_attr=side_attr, right_values=_split(side_attr, rng), row_attr=row_attr,
                      far_values=_split(row_attr, rng), order_attr=order_attr, order_rank=rank,
                      reverse=bool(rng.random() < 0.5), cup=bool(rng.random() < 0.7),
                      adherence=float(rng.uniform(0.75, 0.98)), axis=("x", "y")[int(rng.integers(2))],
                      utilities=utilities)


def simulate_study(participants: int = 11, scenes: int = 30, objects: int = 7, seed: int = 0, catalogue=None,
                   desk: Desk = STUDY_DESK) -> list[Scene]:
    """Scenes shaped like the study's human data: per participant, ``scenes`` desks of ``objects`` objects."""
    if participants < 1 or scenes < 1 or objects < 1:
        raise ValueError("participants, scenes and objects must each be at least 1")
    catalogue = load_catalogue() if catalogue is None else catalogue
    rng = np.random.default_rng(seed)
    out = []
    for p in range(1, participants + 1):
        pref = draw_preference(f"p{p:02d}", catalogue, rng)
        for n in range(1, scenes + 1):
            for _attempt in range(100):
                items = _draw_items(catalogue, objects, rng)
                objs = [instance(it, f"o{i + 1}", utility=pref.utilities[it.id]) for i, it in enumerate(items)]
                quads = {o.id: (pref.quadrant(o) if rng.random() < pref.adherence else int(rng.integers(1, 5)))
                         for o in objs}
                if rng.random() < pref.adherence:
                    key = pref.order
                else:  # this scene's order ignores the habit
                    shuffled = dict(zip((o.id for o in objs), rng.permutation(len(objs))))
                    key = lambda o, s=shuffled: (s[o.id],)  # noqa: E731
                try:
                    placed = place_by_quadrant(desk, objs, quads, key, pref.reverse, rng, into_container=pref.cup,
                                               axis=pref.axis)
                    break
                except PlacementError:
                    continue
            else:  # pragma: no cover
                raise PlacementError(f"could not place scene {n} of {pref.person} after 100 draws")
            out.append(annotate(Scene(scene=f"{pref.person}-s{n:02d}", objects=tuple(placed), desk=desk,
                                      person=pref.person)))
    return out
