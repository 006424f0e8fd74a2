"""The positional annotator: from a placed desk to its spatial relations.

Definitions (also in ``docs/format.md``):

* ``quad``: 1 if x >= 0 and y >= 0; 2 if x < 0 and y >= 0; 3 if x < 0 and
  y < 0; 4 if x >= 0 and y < 0 (of the object's centre).
* ``dir (a, b)``: **IN** if a's footprint is smaller than b's and at least
  half of a's footprint lies on b's; else **NONE** if b is IN a; else **NONE**
  if a and b are in different quadrants; else the 8-way direction of a's
  centre seen from b's centre (E covers (-22.5 deg, 22.5 deg], then NE, N, ...
  counter-clockwise).  Coincident centres have no direction and give NONE.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Iterable, Iterator

from .._deprecated import renamed as _renamed
from ..errors import InputError
from .domain import Relations, Scene
from .geometry import area, centre, direction, overlap_area, quadrant

#: fraction of the smaller footprint that must lie on the larger for IN
IN_FRACTION = 0.5


def is_in(a, b) -> bool:
    """Whether object a is IN object b (a smaller, and at least half of a on b)."""
    aa, ab = area(a), area(b)
    return aa < ab and overlap_area(a, b) >= IN_FRACTION * aa


def off_desk_ids(scene: Scene) -> set[str]:
    """The ids of the objects in the scene's off-desk places (they have no position, quadrant or relations)."""
    off = {p.name for p in scene.places if p.kind == "off-desk"}
    return {o.id for o in scene.objects if o.place in off}


def derive_places(scene: Scene) -> Scene:
    """The scene with each placed object's ``place`` filled in from the places' footprints, where missing.

    An object is in the place whose footprint holds its centre; a container wins over a region, and a
    smaller footprint over a larger one (a pen cup on the left of the desk).  Objects already labelled,
    and objects in no footprint, keep their ``place``.
    """
    fps = sorted((p for p in scene.places if p.has_footprint),
                 key=lambda p: (p.kind != "container", p.w * p.d))
    if not fps:
        return scene
    objs = []
    for o in scene.objects:
        if o.place is None and (o.placed or o.polygon is not None):
            cx, cy = centre(o)
            hit = next((p for p in fps if p.contains(cx, cy)), None)
            if hit is not None:
                o = replace(o, place=hit.name)
        objs.append(o)
    return replace(scene, objects=tuple(objs))


def annotate_relations(scene: Scene) -> Relations:
    """The relations of a placed scene; raises ``ValueError`` naming an unplaced object.

    Objects in an off-desk place are left out (they have no position).
    """
    off = off_desk_ids(scene)
    objs = [o for o in scene.objects if o.id not in off]
    for o in objs:
        if not o.placed and o.polygon is None:
            raise InputError(f"scene {scene.scene} object {o.id}: not placed (no x/y), cannot annotate")
    centres = {o.id: centre(o) for o in objs}
    quad = {o.id: quadrant(*centres[o.id]) for o in objs}
    inside = {(a.id, b.id) for a in objs for b in objs if a.id != b.id and is_in(a, b)}
    rel: dict[tuple[str, str], str] = {}
    for a in objs:
        for b in objs:
            if a.id == b.id:
                continue
            if (a.id, b.id) in inside:
                rel[(a.id, b.id)] = "IN"
            elif (b.id, a.id) in inside or quad[a.id] != quad[b.id]:
                rel[(a.id, b.id)] = "NONE"
            else:
                (ax, ay), (bx, by) = centres[a.id], centres[b.id]
                rel[(a.id, b.id)] = direction(ax - bx, ay - by) or "NONE"
    return Relations(quad=quad, dir=rel)


def annotate(scene: Scene) -> Scene:
    """The scene with its ``relations`` (re)computed from the positions, and each object's ``place`` derived
    from the places' footprints where it was not given (:func:`derive_places`)."""
    scene = derive_places(scene)
    return replace(scene, relations=annotate_relations(scene))


def annotate_all(scenes: Iterable[Scene]) -> Iterator[Scene]:
    """Annotate every scene, lazily."""
    for s in scenes:
        yield annotate(s)


def changed_labels(old: Relations | None, new: Relations) -> int:
    """How many of ``old``'s quadrant and pair labels ``new`` gives differently (0 when ``old`` is None)."""
    if old is None:
        return 0
    return (sum(new.quad.get(k) != v for k, v in old.quad.items())
            + sum(new.dir.get(k) != v for k, v in old.dir.items()))


def relation_conflicts(scene: Scene) -> list[str]:
    """The scene's given relations that contradict its positions, one description each.

    Empty when the scene has no relations, is not fully placed, or agrees with
    :func:`relations` on every quadrant and pair.  A quadrant that is not the
    object's and a pair such as ``a N b`` with ``b N a`` both show up here, as
    labels that differ from the recomputed ones.
    """
    given = scene.relations
    if given is None or any(not o.placed and o.polygon is None for o in scene.objects):
        return []
    truth = annotate_relations(scene)
    out = [f"quad of {oid!r} is {q}, its centre is in quadrant {truth.quad[oid]}"
           for oid, q in given.quad.items() if oid in truth.quad and truth.quad[oid] != q]
    out += [f"'{a} {b}' is {r}, the positions give {truth.dir[(a, b)]}"
            for (a, b), r in given.dir.items() if (a, b) in truth.dir and truth.dir[(a, b)] != r]
    return out


def check_relations(scenes: Iterable[Scene], file: str, recompute: bool = False) -> tuple[list[Scene], int]:
    """The scenes, and how many relation labels contradicted the positions.

    With ``recompute`` those scenes get relations recomputed from the
    positions; without it any contradiction raises
    :class:`~deskorg.core.scenefile.SceneFileError` naming each scene and its
    first pairs, since training or scoring on them would use wrong labels.
    """
    from .scenefile import Problem, SceneFileError

    out, problems, n = [], [], 0
    for s in scenes:
        bad = relation_conflicts(s)
        n += len(bad)
        if bad and recompute:
            s = annotate(s)
        elif bad:
            more = f" and {len(bad) - 3} more" if len(bad) > 3 else ""
            problems.append(Problem(file, None, f"relations contradict the positions: {'; '.join(bad[:3])}{more}; "
                                                "fix them, or recompute them (deskorg annotate, or "
                                                "--recompute-relations)", s.scene))
        out.append(s)
    if problems:
        raise SceneFileError(problems)
    return out, n


# renamed: `relations` (a function) beside `Relations` (its result's class) differed only by case
__getattr__ = _renamed(__name__, {"relations": "annotate_relations"})
