"""Accuracy of predicted relations against the truth, as the study measured it.

Quadrant accuracy counts objects, relation accuracy counts the unordered pairs
i < j of each scene, and the study's combined accuracy weighs the two by K and
K(K-1)/2, i.e. it is the share of all (quad + pair) groundings predicted right.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Sequence

from .._deprecated import renamed as _renamed
from ..core.domain import Relations, Scene
from ..errors import InputError, NotFoundError


@dataclass(frozen=True)
class Tally:
    """Correct/total counts; add tallies to pool scenes, folds or people."""

    quad_correct: int = 0
    quad_total: int = 0
    rel_correct: int = 0
    rel_total: int = 0
    exact: int = 0
    scenes: int = 0

    def __add__(self, other: "Tally") -> "Tally":
        return Tally(*(a + b for a, b in zip(self.astuple(), other.astuple())))

    def astuple(self) -> tuple[int, ...]:
        return (self.quad_correct, self.quad_total, self.rel_correct, self.rel_total, self.exact, self.scenes)

    @property
    def quad_accuracy(self) -> float:
        return self.quad_correct / self.quad_total if self.quad_total else float("nan")

    @property
    def rel_accuracy(self) -> float:
        return self.rel_correct / self.rel_total if self.rel_total else float("nan")

    @property
    def accuracy(self) -> float:
        """The study's combined accuracy (quadrants weighted K, pairs K(K-1)/2)."""
        n = self.quad_total + self.rel_total
        return (self.quad_correct + self.rel_correct) / n if n else float("nan")

    @property
    def exact_accuracy(self) -> float:
        """Share of scenes predicted exactly (every quadrant and every ordered pair)."""
        return self.exact / self.scenes if self.scenes else float("nan")

    def as_dict(self) -> dict[str, float]:
        return {"accuracy": self.accuracy, "quad_accuracy": self.quad_accuracy, "rel_accuracy": self.rel_accuracy,
                "exact_accuracy": self.exact_accuracy, "scenes": self.scenes}


def count_correct(ids: Sequence[str], truth: Relations, pred: Relations) -> Tally:
    """Compare one scene's predicted relations with the truth.

    Raises :class:`~deskorg.errors.NotFoundError` (a ``KeyError``) naming the object or pair the prediction lacks.
    """
    qc = 0
    for o in ids:
        if o not in pred.quad:
            raise NotFoundError(f"prediction has no quadrant for object {o!r}")
        qc += pred.quad[o] == truth.quad[o]
    rc = rt = 0
    exact = qc == len(ids)
    for i, a in enumerate(ids):
        for b in ids[i + 1:]:
            if (a, b) not in pred.dir:
                raise NotFoundError(f"prediction has no relation for pair {a!r} {b!r}")
            ok = pred.dir[(a, b)] == truth.dir[(a, b)]
            rc += ok
            rt += 1
            exact = exact and ok and pred.dir.get((b, a)) == truth.dir[(b, a)]
    return Tally(qc, len(ids), rc, rt, int(exact), 1)


def score_scenes(truth: Iterable[Scene], pred: Iterable[Relations]) -> Tally:
    """Pool the tallies of annotated ``truth`` scenes against predictions in the same order."""
    total = Tally()
    for s, p in zip(truth, pred, strict=True):
        if s.relations is None:
            raise InputError(f"scene {s.scene}: has no relations to score against (annotate it first)")
        total = total + count_correct(s.ids, s.relations, p)
    return total


# renamed: `tally` (a function) beside `Tally` (its result's class) differed only by case
__getattr__ = _renamed(__name__, {"tally": "count_correct"})
