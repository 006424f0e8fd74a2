"""Domain types: attribute domains, objects, desks, scenes and their spatial relations.

Everything here is small, immutable and free of I/O.  File formats live in
:mod:`deskorg.core.scenefile`; geometry and the annotator in :mod:`deskorg.core.geometry`
and :mod:`deskorg.core.annotation`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import Any, Iterable, Mapping

import numpy as np

from ..errors import InputError, NotFoundError

# Attribute domains, in the study's order (the order fixes one-hot columns).
COLORS: tuple[str, ...] = ("red", "blue", "black", "green", "yellow", "other")
SHAPES: tuple[str, ...] = ("rectangle", "cylinder", "cube", "other")
SIZES: tuple[str, ...] = ("small", "large")
WEIGHTS: tuple[str, ...] = ("light", "heavy")
RIGIDITIES: tuple[str, ...] = ("soft", "hard")
UTILITIES: tuple[int, ...] = (1, 2, 3, 4, 5, 6, 7)

#: attribute name -> its domain (every value an attribute may take)
DOMAINS: Mapping[str, tuple] = MappingProxyType(
    {
        "color": COLORS,
        "shape": SHAPES,
        "size": SIZES,
        "weight": WEIGHTS,
        "rigidity": RIGIDITIES,
        "utility": UTILITIES,
    }
)
ATTRIBUTES: tuple[str, ...] = tuple(DOMAINS)

#: modality letter -> the attributes it covers
MODALITY_ATTRIBUTES: Mapping[str, tuple[str, ...]] = MappingProxyType(
    {"V": ("color", "shape", "size"), "H": ("weight", "rigidity"), "U": ("utility",)}
)
#: the study's seven modality sets, in the study's order of presentation
MODALITY_SETS: tuple[str, ...] = ("H", "U", "V", "HU", "HV", "UV", "HUV")

QUADRANTS: tuple[int, ...] = (1, 2, 3, 4)
#: the eight compass directions counter-clockwise from east, then IN and NONE
DIRECTIONS: tuple[str, ...] = ("E", "NE", "N", "NW", "W", "SW", "S", "SE")
RELATIONS: tuple[str, ...] = DIRECTIONS + ("IN", "NONE")
QUAD_INDEX: Mapping[int, int] = MappingProxyType({q: i for i, q in enumerate(QUADRANTS)})
REL_INDEX: Mapping[str, int] = MappingProxyType({r: i for i, r in enumerate(RELATIONS)})


def opposite(relation: str) -> str:
    """The relation of b to a given that of a to b, for the eight directions.

    IN and NONE have no unique opposite (the converse of IN is NONE), so they
    raise ``ValueError``.
    """
    i = DIRECTIONS.index(relation) if relation in DIRECTIONS else -1
    if i < 0:
        raise InputError(f"relation {relation!r} has no opposite direction")
    return DIRECTIONS[(i + 4) % 8]


def parse_modalities(spec: str) -> str:
    """Normalise a modality set such as ``"vh"`` or ``"SHUV"`` to canonical ``"SHUV"`` order.

    H (haptics), U (utility) and V (vision) are attributes of the objects; S (semantic) is the embedding
    of each object's name (:mod:`deskorg.semantic`).  Raises :class:`InputError` naming the bad letter when
    ``spec`` contains anything else, or is empty.
    """
    letters = spec.strip().upper()
    if not letters:
        raise InputError("modalities: expected a non-empty combination of S, H, U, V")
    bad = sorted(set(letters) - set("SHUV"))
    if bad:
        raise InputError(
            f"modalities {spec!r}: {', '.join(repr(b) for b in bad)} is not a modality; "
            "expected letters from S (semantic: the object's name), H (haptics), U (utility), V (vision)"
        )
    return "".join(m for m in "SHUV" if m in letters)


def modality_attributes(modalities: str) -> tuple[str, ...]:
    """The attributes a modality set uses, in :data:`ATTRIBUTES` order."""
    mods = parse_modalities(modalities)
    # S reads the object's name, not an attribute
    wanted = {a for m in mods for a in MODALITY_ATTRIBUTES.get(m, ())}
    return tuple(a for a in ATTRIBUTES if a in wanted)


@dataclass(frozen=True)
class Desk:
    """A rectangular desk centred on the origin: ``width`` along x (east), ``depth`` along y."""

    width: float = 1.0
    depth: float = 1.0

    def contains(self, x: float, y: float, w: float = 0.0, d: float = 0.0) -> bool:
        """Whether a box centred at (x, y) with extents w x d lies on the desk."""
        return abs(x) + w / 2 <= self.width / 2 + 1e-12 and abs(y) + d / 2 <= self.depth / 2 + 1e-12


@dataclass(frozen=True)
class DeskObject:
    """One object of a scene.

    Attributes are ``None`` when unknown (e.g. a photo gives no weight).  A
    placed object has a centre ``x, y``; its footprint is either the axis-aligned
    box ``w x d`` around the centre or ``polygon`` (desk coordinates).
    ``extra`` holds unknown keys from the file, passed through untouched.
    """

    id: str
    name: str | None = None
    color: str | None = None
    shape: str | None = None
    size: str | None = None
    weight: str | None = None
    rigidity: str | None = None
    utility: int | None = None
    x: float | None = None
    y: float | None = None
    w: float | None = None
    d: float | None = None
    h: float | None = None
    mass: float | None = None
    polygon: tuple[tuple[float, float], ...] | None = None
    #: the name of the scene's place (:class:`Place`) the object is in, when known
    place: str | None = None
    extra: Mapping[str, Any] = field(default_factory=dict, compare=False)

    @property
    def label(self) -> str:
        """Human-readable name: ``name`` when given, else ``id``."""
        return self.name or self.id

    @property
    def placed(self) -> bool:
        return self.x is not None and self.y is not None

    def attribute(self, name: str):
        """The value of attribute ``name`` (one of :data:`ATTRIBUTES`); :class:`~deskorg.errors.NotFoundError` for
        another name."""
        if name not in DOMAINS:
            raise NotFoundError(f"unknown attribute {name!r}; expected one of {', '.join(ATTRIBUTES)}")
        return getattr(self, name)

    def moved(self, x: float, y: float) -> "DeskObject":
        """A copy centred at (x, y); a polygon footprint is translated with it."""
        poly = self.polygon
        if poly is not None and self.placed:
            dx, dy = x - self.x, y - self.y
            poly = tuple((px + dx, py + dy) for px, py in poly)
        return replace(self, x=float(x), y=float(y), polygon=poly)

    def unplaced(self) -> "DeskObject":
        """A copy without position (and without a polygon, which is positional)."""
        return replace(self, x=None, y=None, polygon=None)


@dataclass(frozen=True)
class Relations:
    """A scene's spatial relations.

    ``quad`` maps object id to quadrant 1-4; ``dir`` maps an ordered pair
    ``(a, b)`` of distinct ids to the relation of a relative to b (one of
    :data:`RELATIONS`).  A complete annotation has every ordered pair.
    """

    quad: Mapping[str, int]
    dir: Mapping[tuple[str, str], str]

    def pair(self, a: str, b: str) -> str:
        return self.dir[(a, b)]


#: the kinds of a named place: part of the desk, a container on it, or somewhere off the desk
PLACE_KINDS: tuple[str, ...] = ("region", "container", "off-desk")


@dataclass(frozen=True)
class Place:
    """A place people name ("pen cup", "left of the monitor", "top drawer").

    ``kind`` is ``region`` (part of the desk), ``container`` (something on the desk objects go in) or
    ``off-desk`` (a drawer, a shelf: objects there have no desk coordinates).  A region or container may
    have a footprint, the box ``w x d`` centred at ``x, y`` in desk coordinates.
    """

    name: str
    kind: str = "region"
    x: float | None = None
    y: float | None = None
    w: float | None = None
    d: float | None = None

    @property
    def has_footprint(self) -> bool:
        return self.x is not None and self.w is not None

    def contains(self, x: float, y: float) -> bool:
        """Whether the point (x, y) lies in the footprint (False without one)."""
        return self.has_footprint and abs(x - self.x) <= self.w / 2 and abs(y - self.y) <= self.d / 2


@dataclass(frozen=True)
class Scene:
    """A desk with objects, optionally placed and annotated, and optionally its named places."""

    scene: str
    objects: tuple[DeskObject, ...]
    desk: Desk = Desk()
    person: str | None = None
    relations: Relations | None = None
    places: tuple[Place, ...] = ()
    extra: Mapping[str, Any] = field(default_factory=dict, compare=False)

    @property
    def ids(self) -> tuple[str, ...]:
        return tuple(o.id for o in self.objects)

    @property
    def k(self) -> int:
        """Number of objects."""
        return len(self.objects)

    @property
    def placed(self) -> bool:
        return all(o.placed for o in self.objects)

    def object(self, oid: str) -> DeskObject:
        """The object with id ``oid``; :class:`~deskorg.errors.NotFoundError` when the scene has none."""
        for o in self.objects:
            if o.id == oid:
                return o
        raise NotFoundError(f"scene {self.scene}: no object {oid!r}")

    def with_objects(self, objects: Iterable[DeskObject], relations: Relations | None = None) -> "Scene":
        return replace(self, objects=tuple(objects), relations=relations)

    def unplaced(self) -> "Scene":
        """The same objects with positions and relations removed: the input to organising."""
        return replace(self, objects=tuple(o.unplaced() for o in self.objects), relations=None)


@dataclass(frozen=True)
class RelationProbs:
    """A model's belief about one scene's relations, the common currency of all models.

    ``quad[i, q]`` is P(object i in quadrant ``QUADRANTS[q]``), shape (K, 4);
    ``dir[i, j, r]`` is P(relation of i to j is ``RELATIONS[r]``), shape (K, K, 10),
    diagonal ignored.  Rows follow ``ids``.  Decoders turn this into a
    consistent :class:`Relations`.
    """

    ids: tuple[str, ...]
    quad: np.ndarray
    dir: np.ndarray

    @classmethod
    def from_relations(cls, ids: Iterable[str], relations: Relations) -> "RelationProbs":
        """Probabilities that put all their mass on ``relations`` (the diagonal stays zero)."""
        ids = tuple(ids)
        k = len(ids)
        quad = np.zeros((k, len(QUADRANTS)))
        rel = np.zeros((k, k, len(RELATIONS)))
        for i, a in enumerate(ids):
            quad[i, QUAD_INDEX[relations.quad[a]]] = 1.0
            for j, b in enumerate(ids):
                if i != j:
                    rel[i, j, REL_INDEX[relations.dir[(a, b)]]] = 1.0
        return cls(ids, quad, rel)

    def __post_init__(self):
        k = len(self.ids)
        if self.quad.shape != (k, len(QUADRANTS)):
            raise InputError(f"quad probabilities: shape {self.quad.shape}, expected {(k, len(QUADRANTS))}")
        if self.dir.shape != (k, k, len(RELATIONS)):
            raise InputError(f"dir probabilities: shape {self.dir.shape}, expected {(k, k, len(RELATIONS))}")
