"""The study's design: which catalogue items each participant's scenes hold.

A participant's scene ``n`` holds ``objects_per_scene`` items drawn with replacement from the study's
catalogue, reproducibly from the study's seed and the participant's position (their order of
invitation), so that the same study invites the same scenes whatever the database.  The database
(:meth:`deskorg.web.db.Database.invite`) stores what this draws.
"""

from __future__ import annotations

from typing import Protocol, Sequence

import numpy as np

from ..core.domain import DeskObject


class Design(Protocol):
    """What a study's design is drawn from (:class:`deskorg.web.db.Study` is one)."""

    seed: int
    catalogue: Sequence[DeskObject]
    scenes_per_participant: int
    objects_per_scene: int


def scene_items_of(study: Design, position: int) -> list[list[str]]:
    """The catalogue item ids of each scene (1..``scenes_per_participant``, in order) of the participant at
    ``position`` in ``study``: ``objects_per_scene`` ids each, drawn with replacement."""
    rng = np.random.default_rng([study.seed, position])
    ids = [it.id for it in study.catalogue]
    return [[ids[i] for i in rng.integers(0, len(ids), size=study.objects_per_scene)]
            for _ in range(study.scenes_per_participant)]


