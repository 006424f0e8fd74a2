"""The collected data as scenes in deskorg's scene format.

As in the study, each participant's objects carry that participant's own
utility rating, while weight and size are the canonical values: the majority
of all participants' answers for the catalogue item (a tie, or no answers,
keeps the catalogue's value).  Scene ids are ``<participant label>-s<n>``.
"""

from __future__ import annotations

import json
from typing import Any, Mapping, Sequence

from ..core.annotation import annotate
from ..core.catalogue import instance
from ..core.domain import DeskObject, Scene
from .db import Database, Study
from .rules import check_placement


def canonical_attributes(study: Study, ratings: Mapping[int, Mapping[str, Mapping[str, Any]]]
                         ) -> dict[str, dict[str, str]]:
    """item id -> {"weight", "size"}: the majority answer over participants (ties keep the catalogue's)."""
    out = {}
    for it in study.catalogue:
        attrs = {}
        for attr, (lo, hi) in (("weight", ("light", "heavy")), ("size", ("small", "large"))):
            votes = [r[it.id][attr] for r in ratings.values() if it.id in r]
            n_hi = sum(v == hi for v in votes)
            n_lo = len(votes) - n_hi
            attrs[attr] = hi if n_hi > n_lo else lo if n_lo > n_hi else getattr(it, attr)
        out[it.id] = attrs
    return out


def scene_objects(study: Study, items: Sequence[str], utilities: Mapping[str, int] | None = None,
                  attributes: Mapping[str, Mapping[str, str]] | None = None) -> list[DeskObject]:
    """The unplaced objects o1..oK of a scene drawn as catalogue ``items``.

    ``utilities`` (item -> the participant's rating) and ``attributes`` (item ->
    canonical weight and size) replace the catalogue's values when given.
    """
    if not utilities and not attributes:  # a participant's page or submit: the same objects again and again
        return list(_plain_objects(study, tuple(items)))
    out = []
    for i, item_id in enumerate(items):
        item = study.item(item_id)
        changes: dict[str, Any] = {}
        if utilities and item_id in utilities:
            changes["utility"] = int(utilities[item_id])
        if attributes and item_id in attributes:
            changes.update(attributes[item_id])
        out.append(instance(item, f"o{i + 1}", **changes))
    return out


#: id(study) -> (the study, (item id, position) -> the object o<position+1> made from that item).  A study
#: never changes once created and a Database keeps one Study object per study; DeskObjects are frozen, so
#: sharing them is safe.  At most catalogue size x objects per scene entries per study.
_PLAIN: dict[int, tuple[Study, dict[tuple[str, int], DeskObject]]] = {}


def _plain_objects(study: Study, items: tuple[str, ...]) -> tuple[DeskObject, ...]:
    kept = _PLAIN.get(id(study))
    if kept is None or kept[0] is not study:
        if len(_PLAIN) >= 64:  # many databases in one process (tests): start over
            _PLAIN.clear()
        kept = _PLAIN[id(study)] = (study, {})
    cache = kept[1]
    out = []
    for i, item_id in enumerate(items):
        o = cache.get((item_id, i))
        if o is None:
            o = cache[(item_id, i)] = instance(study.item(item_id), f"o{i + 1}")
        out.append(o)
    return tuple(out)


def scene_id(label: str, n: int) -> str:
    """The exported scene id of a participant's scene ``n``: ``<label>-s<nn>``."""
    return f"{label}-s{n:02d}"


def collected_scenes(db: Database, study: Study) -> list[Scene]:
    """Every submitted scene of ``study``, placed and annotated, in participant and scene order."""
    ratings = db.study_ratings(study.id)
    attrs = canonical_attributes(study, ratings)
    out = []
    for row in db.study_placements(study.id):
        own = {item: r["utility"] for item, r in ratings.get(row["participant_id"], {}).items()}
        objs = scene_objects(study, json.loads(row["items_json"]), own, attrs)
        # Stored placements passed these rules when submitted; re-checking rebuilds the upright footprints.
        _, placed = check_placement(objs, json.loads(row["positions_json"]), study.desk)
        out.append(annotate(Scene(scene=scene_id(row["label"], row["n"]), objects=tuple(placed), desk=study.desk,
                                  person=row["label"], extra={"study": study.name})))
    return out
