"""Data generators: the study's synthetic scenes and study-shaped simulated participants.

Both generators place objects by rules, then annotate them with
:func:`deskorg.core.annotation.annotate`; ``docs/simulate.md`` documents the rules.
Every draw comes from one ``numpy.random.Generator`` seeded by the caller, so
a seed reproduces a data set exactly.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import Callable, Mapping

import numpy as np

from ..core.annotation import annotate
from ..core.catalogue import instance, load_catalogue
from ..core.domain import COLORS, DOMAINS, SHAPES, Desk, DeskObject, Scene
from ..core.packing import (
    STUDY_DESK,
    PlacementError,
    place_by_quadrant,
)
from ..errors import InputError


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

#: rule sets of :func:`simulate_synthetic` (``docs/simulate.md`` documents each)
SYNTHETIC_RULES = ("study", "lexicographic")


def synthetic_quadrant(o: DeskObject) -> int:
    """The synthetic rule for an object's quadrant (utility first, then shape); both rule sets share it."""
    if o.utility >= 6:
        return 4  # most useful: near, on the right
    if o.utility >= 4:
        return 1  # useful: far right
    return 2 if o.shape in ("cylinder", "cube") else 3


def synthetic_order(o: DeskObject) -> tuple:
    """West-to-east order within a quadrant: by colour, then shape, then utility (high first)."""
    return (COLORS.index(o.color), SHAPES.index(o.shape), -o.utility, o.extra.get("item", o.id))


def study_order(o: DeskObject) -> tuple:
    """The ``study`` rules' west-to-east order: colour, then shape, then utility (high first), then feel.

    Every step is a comparison of one attribute's two values, which the desk
    MLN's pair formulas weigh; the last steps (rigidity, weight) separate the
    catalogue items that look alike and are equally useful (eraser and Rubik's cube).
    """
    return (COLORS.index(o.color), SHAPES.index(o.shape), -o.utility, o.rigidity != "soft", o.weight != "light")


def _distinct_items(catalogue, k: int, rng) -> list[DeskObject]:
    """``k`` different catalogue items (with replacement only when the catalogue has fewer than ``k``)."""
    if k > len(catalogue):
        return _draw_items(catalogue, k, rng)
    return [catalogue[i] for i in rng.choice(len(catalogue), size=k, replace=False)]


def simulate_synthetic(n_scenes: int = 30, noise: float = 0.0, seed: int = 0, *, catalogue=None,
                       desk: Desk = STUDY_DESK, min_objects: int = 6, max_objects: int = 9,
                       rules: str = "study") -> list[Scene]:
    """The study's synthetic data: 6-9 objects per scene placed by fixed rules, then noise.

    ``rules="study"`` (default) draws different catalogue items per desk and
    orders them by :func:`study_order`: every relation is then fixed by the
    objects' attributes, which the desk MLN's formulas can weigh.
    ``rules="lexicographic"`` is deskorg's earlier generator (byte for byte):
    items drawn with replacement, so a desk often holds two identical objects
    whose west-east order only their position in the file decides.
    Attributes are corrupted with probability ``noise`` *after* placement: the
    positions follow the true attributes, the file records noisy annotations.
    """
    if not 0.0 <= noise <= 1.0:
        raise InputError(f"noise {noise!r} is not a probability in [0, 1]")
    if not 1 <= min_objects <= max_objects:
        raise InputError(f"objects: expected 1 <= min_objects ({min_objects}) <= max_objects ({max_objects})")
    if rules not in SYNTHETIC_RULES:
        raise InputError(f"rules {rules!r}: expected one of {', '.join(SYNTHETIC_RULES)}")
    catalogue = load_catalogue() if catalogue is None else catalogue
    draw, order = (_distinct_items, study_order) if rules == "study" else (_draw_items, synthetic_order)
    # Separate streams: the same seed gives the same desks at every noise level.
    scene_seq, noise_seq = np.random.SeedSequence(seed).spawn(2)
    rng, noise_rng = np.random.default_rng(scene_seq), np.random.default_rng(noise_seq)
    scenes = []
    for n in range(1, n_scenes + 1):
        for _attempt in range(100):
            k = int(rng.integers(min_objects, max_objects + 1))
            objs = [instance(it, f"o{i + 1}") for i, it in enumerate(draw(catalogue, k, rng))]
            quads = {o.id: synthetic_quadrant(o) for o in objs}
            try:
                placed = place_by_quadrant(desk, objs, quads, order_key=order, reverse=False, rng=None, into_container=False)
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
    probability each object follows the rule.  ``utilities`` are the person's
    ratings per catalogue item; ``feel`` orders look-alike objects by weight, then rigidity.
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
    feel: bool = False

    def quadrant(self, o: DeskObject) -> int:
        right = o.attribute(self.side_attr) in self.right_values
        far = o.attribute(self.row_attr) in self.far_values
        return (1 if right else 2) if far else (4 if right else 3)

    def order(self, o: DeskObject) -> tuple:
        if self.feel:  # look-alikes (same order value) told apart by feel: light before heavy, soft before hard
            return (self.order_rank.index(o.attribute(self.order_attr)), o.weight != "light", o.rigidity != "soft",
                    o.extra.get("item", o.id))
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
    """Draw one participant's habit, adherence and utility ratings from the ``uniform`` family."""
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


# --- populations: people whose habits depend on the modalities ---------------------------

@dataclass(frozen=True)
class Population:
    """How a simulated population organises, as parameters (``docs/simulate.md``).

    ``quadrant_weights`` and ``order_weights`` give, per attribute, the relative
    chance that a person's side/row split (two different attributes) or
    within-quadrant order uses it: the strength of each modality.
    ``utility_sd`` spreads people's ratings of an item around the catalogue's
    typical utility (between people); ``rating_sd`` is the scene-to-scene noise
    of one person's rating of an item (utility is rated per desk, so it is not
    fixed by the item).  ``haptic_variation`` is the chance an object on a desk
    feels other than the catalogue says (a full mug is heavy, a squashed can
    soft).  ``feel`` is the share of people who order look-alike objects (same
    order value) by weight, then rigidity.  ``adherence`` is the range each
    person's adherence is drawn from; ``cup`` the share with the pen-cup habit.
    """

    name: str
    description: str
    quadrant_weights: Mapping[str, float]
    order_weights: Mapping[str, float]
    utility_sd: float = 1.2
    rating_sd: float = 0.0
    haptic_variation: float = 0.0
    feel: float = 0.0
    adherence: tuple[float, float] = (0.75, 0.98)
    cup: float = 0.7

    def __post_init__(self):
        for label, weights in (("quadrant_weights", self.quadrant_weights), ("order_weights", self.order_weights)):
            bad = sorted(set(weights) - set(PREFERENCE_ATTRIBUTES))
            if bad or any(w < 0 for w in weights.values()):
                raise InputError(f"population {self.name}: {label}: expected non-negative weights of "
                                 f"{', '.join(PREFERENCE_ATTRIBUTES)}; got {dict(weights)}")
        if sum(1 for w in self.quadrant_weights.values() if w > 0) < 2 or not any(self.order_weights.values()):
            raise InputError(f"population {self.name}: quadrant_weights needs two attributes with weight > 0 "
                             "and order_weights one")
        lo, hi = self.adherence
        for label, v in (("utility_sd", self.utility_sd), ("rating_sd", self.rating_sd)):
            if v < 0:
                raise InputError(f"population {self.name}: {label} {v!r}: expected >= 0")
        for label, v in (("haptic_variation", self.haptic_variation), ("feel", self.feel), ("cup", self.cup)):
            if not 0.0 <= v <= 1.0:
                raise InputError(f"population {self.name}: {label} {v!r}: expected a probability in [0, 1]")
        if not 0.0 <= lo <= hi <= 1.0:
            raise InputError(f"population {self.name}: adherence {self.adherence!r}: expected 0 <= low <= high <= 1")


def _weights(**w: float) -> Mapping[str, float]:
    return MappingProxyType({a: float(w.get(a, 0.0)) for a in PREFERENCE_ATTRIBUTES})


#: the named populations; ``uniform`` is deskorg's earlier generator, kept byte for byte
POPULATIONS: Mapping[str, Population] = MappingProxyType({p.name: p for p in (
    Population("study", "modelled on what the paper reports of its participants: utility and haptics drive "
               "habits, ratings vary between people and between desks, look-alike items are told apart by feel",
               quadrant_weights=_weights(utility=4, weight=2.5, rigidity=1.5, color=1, shape=1, size=0.5),
               order_weights=_weights(utility=4, weight=1, rigidity=1, color=1, shape=1),
               utility_sd=1.2, rating_sd=1.0, haptic_variation=0.25, feel=0.7, adherence=(0.9, 1.0)),
    Population("vision-only", "people who organise by how objects look only (colour, shape, size); haptics and "
               "utility vary as in 'study' but nobody uses them",
               quadrant_weights=_weights(color=1, shape=1, size=1), order_weights=_weights(color=1, shape=1, size=1),
               utility_sd=1.2, rating_sd=1.0, haptic_variation=0.25, feel=0.0, adherence=(0.9, 1.0)),
    Population("utility-first", "people who put the most useful objects at hand: one split is almost always "
               "utility and so is the order",
               quadrant_weights=_weights(utility=20, weight=1, rigidity=1, color=1, shape=1, size=1),
               order_weights=_weights(utility=1), utility_sd=1.2, rating_sd=1.0, haptic_variation=0.25,
               feel=0.0, adherence=(0.9, 1.0)),
    Population("uniform", "deskorg's earlier generator: every attribute equally likely, utility fixed per item "
               "for a person, haptics fixed by the catalogue",
               quadrant_weights=_weights(**{a: 1 for a in PREFERENCE_ATTRIBUTES}),
               order_weights=_weights(utility=1, color=1, shape=1, size=1)),
)})


def get_population(population: str | Population) -> Population:
    """A population by name (one of :data:`POPULATIONS`) or the given one; ``ValueError`` names the choices."""
    if isinstance(population, Population):
        return population
    try:
        return POPULATIONS[population]
    except KeyError:
        raise InputError(f"population {population!r}: expected one of {', '.join(POPULATIONS)}") from None


def _pick(weights: Mapping[str, float], rng, k: int) -> list[str]:
    attrs = [a for a in PREFERENCE_ATTRIBUTES if weights.get(a, 0) > 0]
    w = np.array([weights[a] for a in attrs], dtype=float)
    idx = rng.choice(len(attrs), size=k, replace=False, p=w / w.sum())
    return [attrs[i] for i in idx]


def draw_person(person: str, population: Population, catalogue, *, rng: np.random.Generator) -> Preference:
    """Draw one person of ``population``: habit, adherence and base utility ratings."""
    side_attr, row_attr = _pick(population.quadrant_weights, rng, 2)
    (order_attr,) = _pick(population.order_weights, rng, 1)
    if order_attr == "utility":  # people order by usefulness monotonically
        rank = tuple(sorted(DOMAINS["utility"], reverse=bool(rng.random() < 0.5)))
    else:
        rank = tuple(DOMAINS[order_attr][i] for i in rng.permutation(len(DOMAINS[order_attr])))
    # base ratings are kept unrounded: each desk's rating adds its own noise, then rounds
    utilities = {it.id: float(it.utility + rng.normal(0, population.utility_sd)) for it in catalogue}
    lo, hi = population.adherence
    return Preference(person=person, side_attr=side_attr, right_values=_split(side_attr, rng), row_attr=row_attr,
                      far_values=_split(row_attr, rng), order_attr=order_attr, order_rank=rank,
                      reverse=bool(rng.random() < 0.5), cup=bool(rng.random() < population.cup),
                      adherence=float(rng.uniform(lo, hi)), axis=("x", "y")[int(rng.integers(2))],
                      utilities=utilities, feel=bool(rng.random() < population.feel))


_FLIP = {"weight": dict(zip(DOMAINS["weight"], reversed(DOMAINS["weight"]))),
         "rigidity": dict(zip(DOMAINS["rigidity"], reversed(DOMAINS["rigidity"])))}


def _desk_objects(pref: Preference, population: Population, items, rng) -> list[DeskObject]:
    """This desk's objects as the person perceives them: today's utility rating and how each feels."""
    out = []
    for i, it in enumerate(items):
        rating = pref.utilities[it.id] + (rng.normal(0, population.rating_sd) if population.rating_sd else 0.0)
        changes = {"utility": int(np.clip(round(rating), 1, 7))}
        if population.haptic_variation:
            for attr in ("weight", "rigidity"):
                v = it.attribute(attr)
                if v is not None and rng.random() < population.haptic_variation:
                    changes[attr] = _FLIP[attr][v]
        out.append(instance(it, f"o{i + 1}", **changes))
    return out


def _simulate_uniform(participants, scenes, objects, rng, catalogue, desk) -> list[Scene]:
    """deskorg's earlier generator (``population="uniform"``), draw for draw."""
    out = []
    for p in range(1, participants + 1):
        pref = draw_preference(f"p{p:02d}", catalogue, rng)

        def draw(pref=pref):
            items = _draw_items(catalogue, objects, rng)
            return [instance(it, f"o{i + 1}", utility=pref.utilities[it.id]) for i, it in enumerate(items)]

        out.extend(_person_scenes(pref, scenes, draw, desk, rng))
    return out


def _person_scenes(pref, scenes: int, draw: Callable[[], list[DeskObject]], desk: Desk, rng) -> list[Scene]:
    """``scenes`` annotated desks of one person; each desk's objects redrawn (``draw``) until they fit."""
    out = []
    for n in range(1, scenes + 1):
        for _attempt in range(100):
            placed = _place(pref, draw(), desk, rng)
            if placed is not None:
                break
        else:  # pragma: no cover
            raise PlacementError(f"could not place scene {n} of {pref.person} after 100 draws")
        out.append(annotate(Scene(scene=f"{pref.person}-s{n:02d}", objects=tuple(placed), desk=desk,
                                  person=pref.person)))
    return out


def _place(pref: Preference, objs, desk, rng) -> list[DeskObject] | None:
    quads = {o.id: (pref.quadrant(o) if rng.random() < pref.adherence else int(rng.integers(1, 5)))
             for o in objs}
    if rng.random() < pref.adherence:
        key = pref.order
    else:  # this scene's order ignores the habit
        shuffled = dict(zip((o.id for o in objs), rng.permutation(len(objs))))
        key = lambda o, s=shuffled: (s[o.id],)  # noqa: E731
    try:
        return place_by_quadrant(desk, objs, quads, order_key=key, reverse=pref.reverse, rng=rng, into_container=pref.cup, axis=pref.axis)
    except PlacementError:
        return None


def simulate_study(participants: int = 11, scenes: int = 30, objects: int = 7, *, seed: int = 0, catalogue=None,
                   desk: Desk = STUDY_DESK, population: str | Population = "study") -> list[Scene]:
    """Scenes shaped like the study's human data: per participant, ``scenes`` desks of ``objects`` objects.

    Each participant is drawn from ``population`` (a name in :data:`POPULATIONS`
    or a :class:`Population`).  A desk holds different catalogue items (drawn
    with replacement only when ``objects`` exceeds the catalogue), except for
    ``uniform``, deskorg's earlier generator, which always draws with replacement.
    What the data shows is what the population assumes; it is no evidence about real people.
    """
    if participants < 1 or scenes < 1 or objects < 1:
        raise InputError("participants, scenes and objects must each be at least 1")
    pop = get_population(population)
    catalogue = load_catalogue() if catalogue is None else catalogue
    rng = np.random.default_rng(seed)
    if pop.name == "uniform" and pop == POPULATIONS["uniform"]:
        return _simulate_uniform(participants, scenes, objects, rng, catalogue, desk)
    out = []
    for p in range(1, participants + 1):
        pref = draw_person(f"p{p:02d}", pop, catalogue, rng=rng)
        out.extend(_person_scenes(pref, scenes, lambda pref=pref: _desk_objects(
            pref, pop, _distinct_items(catalogue, objects, rng), rng), desk, rng))
    return out
