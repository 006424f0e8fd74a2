"""Simulated people whose habits are not deskorg's simulator's: data shaped differently, to test on.

Written apart from :mod:`deskorg.datasets.simulate` (no shared placement code): each
object gets a target point from its person's rule, jittered, and is dropped
by rejection sampling until its footprint overlaps no other; the scene is
then annotated from positions alone (:func:`deskorg.annotate`), so relations
come from geometry exactly as for a photographed desk.  Nothing is ever put
IN a container, unlike the bundled simulator, and objects are drawn without
replacement with their own ids (``a``, ``b``, ...).

Populations (:data:`POPULATIONS`), each person drawing their own details:

``seat``
    utility near the seat: objects the person uses most (their own utility,
    the catalogue's plus a personal offset) go in the front half (south,
    y < 0), on their handed side (right-handers east), the rest at the back;
    within a half, x follows utility (the most used closest to the hand).
``weight``
    weight-based zones: heavy objects at the back, light at the front; a
    personal attribute (rigidity, colour or shape) splits east from west;
    within a quadrant, large objects sit further from the desk's centre.
``priority``
    per-person attribute priorities: each person ranks three attributes;
    the first decides east/west, the second north/south, and the third
    orders objects along x within the quadrant.

Every person follows their rule with an adherence in [0.8, 0.95]; otherwise
the object goes to a random quadrant.  ``foreign_people(population, ...)``
is deterministic for a seed.
"""

from __future__ import annotations

import numpy as np

from deskorg import annotate
from deskorg.core import load_catalogue
from deskorg.core.domain import Desk, Scene

POPULATIONS: tuple[str, ...] = ("seat", "weight", "priority")
DESK = Desk(1.6, 0.9)
_EDGE = 0.03  # keep footprints this far inside the desk and off the centre lines
_ORDINAL = {"size": ("small", "large"), "weight": ("light", "heavy"), "rigidity": ("soft", "hard")}


def _rank(value, attr: str, person_rng_order: dict) -> float:
    """An attribute value's place in [0, 1]: ordinal attributes in their order, others in a personal order."""
    if attr in _ORDINAL:
        return float(_ORDINAL[attr].index(value))
    if attr == "utility":
        return (float(value) - 1.0) / 6.0
    order = person_rng_order[attr]
    return order.index(value) / max(len(order) - 1, 1) if value in order else 0.5


class _Person:
    def __init__(self, population: str, name: str, catalogue, rng: np.random.Generator):
        self.population, self.name = population, name
        self.adherence = float(rng.uniform(0.8, 0.95))
        self.right = bool(rng.random() < 0.8)  # handedness (seat)
        self.utility = {it.id: int(np.clip(it.utility + rng.integers(-2, 3), 1, 7)) for it in catalogue}
        self.split = str(rng.choice(["rigidity", "color", "shape"]))  # weight: east/west attribute
        self.flip = bool(rng.random() < 0.5)
        self.priority = [str(a) for a in rng.permutation(["color", "shape", "size", "weight", "rigidity"])[:3]]
        values = {a: sorted({getattr(it, a) for it in catalogue}) for a in ("color", "shape")}
        self.order = {a: [values[a][i] for i in rng.permutation(len(values[a]))] for a in values}

    def target(self, o, rng) -> tuple[int, float, float]:
        """(quadrant, x fraction, y fraction) of an object: fractions in [0, 1] within the quadrant,
        x measured from the centre line outwards and y from the centre line outwards."""
        if self.population == "seat":
            u = self.utility[o.extra["item"]]
            front = u >= 4
            east = self.right if u >= 4 else not self.right
            quad = (4 if east else 3) if front else (1 if east else 2)
            fx, fy = 1.0 - (u - 1) / 6.0, 0.3 if front else 0.7
        elif self.population == "weight":
            back = o.weight == "heavy"
            east = (_rank(getattr(o, self.split), self.split, self.order) >= 0.5) != self.flip
            quad = (1 if east else 2) if back else (4 if east else 3)
            fx, fy = (0.8 if o.size == "large" else 0.3), (0.7 if o.size == "large" else 0.35)
        else:
            a1, a2, a3 = self.priority
            east = _rank(getattr(o, a1), a1, self.order) >= 0.5
            north = _rank(getattr(o, a2), a2, self.order) < 0.5
            quad = {(True, True): 1, (False, True): 2, (False, False): 3, (True, False): 4}[(east, north)]
            fx, fy = _rank(getattr(o, a3), a3, self.order), 0.5
        if rng.random() > self.adherence:
            quad, fx, fy = int(rng.integers(1, 5)), float(rng.random()), float(rng.random())
        return quad, fx, fy


def _point(desk: Desk, quad: int, fx: float, fy: float, w: float, d: float) -> tuple[float, float]:
    hw, hd = desk.width / 2, desk.depth / 2
    x = _EDGE + w / 2 + fx * (hw - 2 * _EDGE - w)
    y = _EDGE + d / 2 + fy * (hd - 2 * _EDGE - d)
    return (x if quad in (1, 4) else -x), (y if quad in (1, 2) else -y)


def _overlaps(a, b) -> bool:
    return abs(a.x - b.x) < (a.w + b.w) / 2 + 0.004 and abs(a.y - b.y) < (a.d + b.d) / 2 + 0.004


def _scene(person: _Person, n: int, objects: int, catalogue, rng, desk: Desk) -> Scene | None:
    from deskorg.core.catalogue import instance

    items = [catalogue[i] for i in rng.choice(len(catalogue), size=objects, replace=False)]
    placed = []
    for idx, it in enumerate(items):
        o = instance(it, chr(ord("a") + idx), utility=person.utility[it.id])
        quad, fx, fy = person.target(o, rng)
        for _ in range(60):
            jx = float(np.clip(fx + rng.normal(0, 0.15), 0, 1))
            jy = float(np.clip(fy + rng.normal(0, 0.15), 0, 1))
            cand = o.moved(*_point(desk, quad, jx, jy, o.w, o.d))
            if not any(_overlaps(cand, p) for p in placed):
                placed.append(cand)
                break
        else:
            return None
    return annotate(Scene(scene=f"{person.name}-s{n:02d}", objects=tuple(placed), desk=desk, person=person.name))


def foreign_people(population: str, people: int = 6, scenes: int = 30, objects: int = 7, seed: int = 0,
                   desk: Desk = DESK) -> list[Scene]:
    """``people`` x ``scenes`` placed, annotated scenes of ``objects`` objects from one population."""
    if population not in POPULATIONS:
        raise ValueError(f"population {population!r}: expected one of {', '.join(POPULATIONS)}")
    catalogue = load_catalogue()
    if not 1 <= objects <= len(catalogue):
        raise ValueError(f"objects {objects}: expected 1 to {len(catalogue)} (drawn without replacement)")
    rng = np.random.default_rng([seed, POPULATIONS.index(population)])
    out = []
    for p in range(1, people + 1):
        person = _Person(population, f"{population}{p:02d}", catalogue, rng)
        for n in range(1, scenes + 1):
            for _ in range(200):
                s = _scene(person, n, objects, catalogue, rng, desk)
                if s is not None:
                    out.append(s)
                    break
            else:  # pragma: no cover - 7 small objects always fit
                raise RuntimeError(f"{person.name}: could not place scene {n}")
    return out
