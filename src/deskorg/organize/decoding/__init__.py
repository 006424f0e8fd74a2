"""Decoding: a model's probabilities to one consistent, realisable set of relations.

A model gives, independently, P(quadrant) per object and P(relation) per
ordered pair (:class:`~deskorg.core.domain.RelationProbs`); the argmax of those
may be contradictory (``dir(a, b) = N`` and ``dir(b, a) = N``, a direction
between objects in different quadrants, an east-west cycle, ...).
:func:`decode` turns them into a complete :class:`~deskorg.core.domain.Relations`
that :func:`deskorg.organize.layouts.layout` can place.  ``docs/decoding.md`` has the
details; in short:

*Consistent* means: converses agree (opposite directions, IN <-> NONE,
NONE <-> NONE); objects in different quadrants are NONE to each other and
objects in one quadrant have a direction or IN; an object is IN at most one
container, into a footprint that holds it (upright for writing tools), and
never IN something that is itself IN something or holds something (no chains).
*Realisable* means: there are centres inside each object's quadrant (with the
layout's margin) such that every direction lies in its compass sector
(narrowed by :data:`~deskorg.organize.layouts.ANGLE_MARGIN` degrees, at least
:data:`~deskorg.organize.constraints.SECTOR_CLEARANCE` from its edges), every IN object's footprint lies
inside its container, and the other pairs are :data:`~deskorg.organize.constraints.LAYOUT_GAP`
apart along their sector's main axis.  That is one LP (each sector is a
cone), so it is decided exactly; it implies acyclic east-west and north-south
orders and is stronger, and it is exactly the layout's first LP, so a decoded
scene always lays out.

``method="study"``: the study's procedure (quadrant argmax; for pairs in one
quadrant the relation argmax, most confident first; a relation that conflicts
with those already accepted is dropped and replaced by that ordered pair's next
most probable relation that is consistent, else NONE).

``method="joint"`` (the default): the realisable scene with the highest
*expected score of the study's metric* under the model's probabilities
(minimum Bayes risk): ``sum_i P(quad_i) + sum_{a<b} P(a, b, r_ab)``, the
expected number of correct groundings, each quadrant and each pair (in id
order, as :mod:`deskorg.core.metrics` counts them) weighing one.  When the
independent argmax is realisable it is the answer, so decoding then costs
nothing in expectation.  ``method="joint-logprob"``: the mode of the
independence model, ``sum_i log P(quad_i) + sum_{a<b} [log P(a, b, r) +
log P(b, a, conv r)]`` (probabilities floored at :data:`PROB_FLOOR`), the
decoder before issue 12; one pair value the model thinks impossible costs
more than any quadrant, so it trades quadrants for relations.  Both are
maximised
over realisable scenes, found exactly: the unconstrained argmax when it is
realisable (one LP); otherwise a branch and bound over quadrant assignments
(bounded by the geometry-free optimum) whose leaves solve each quadrant's
pair options exactly, by an enumeration best first or a small MILP (HiGHS,
:func:`scipy.optimize.milp`), with geometry added lazily as cuts (a quadrant
too big for both is decided by a greedy and not proven optimal).  Why this
split rather than one MILP: HiGHS needs seconds on the quadrant part (objects pulled into and pushed out
of each other's quadrant), which the branch and bound settles in
milliseconds; the geometric MILPs left are small.  ``docs/decoding.md`` has
the details, the budget and what happens past it, and the exact shortcuts
(a two-object quadrant decided by a polygon clip, remembered core LPs) that
spare LPs without changing any result.
"""


from __future__ import annotations

import math

from ...core.domain import RelationProbs, Scene
from ..constraints import Geometry
from .quadrants import decode_joint
from .scores import (
    CAP_ROUNDS,
    CONVERSE_TIE,
    DECODERS,
    ENUM_MAX_COMBOS,
    ENUM_START_GAP,
    JOINT_TIME_LIMIT,
    MAX_CUT_ROUNDS,
    MAX_NODES,
    MILP_MAX_OPTIONS,
    MILP_NODES,
    OBJECTIVES,
    PROB_FLOOR,
    QUAD_SLACK,
    TIE_COST,
    DecodeResult,
    Scores,
    argmax_relations,
    check_probs,
    make_result,
    quad_cost,
    realisable,
)
from .study import decode_study

# The package: scores (settings, DecodeResult, the objective's terms, checks), study (the study's decoder and
# its greedy), pairs (the joint decoder's per-quadrant pair search), quadrants (its branch and bound over
# quadrant assignments); decode() below picks one.

__all__ = ["CAP_ROUNDS", "CONVERSE_TIE", "DECODERS", "ENUM_MAX_COMBOS", "ENUM_START_GAP", "JOINT_TIME_LIMIT",
           "MAX_CUT_ROUNDS", "MAX_NODES", "MILP_MAX_OPTIONS", "MILP_NODES", "OBJECTIVES", "PROB_FLOOR", "QUAD_SLACK",
           "TIE_COST", "DecodeResult", "argmax_relations", "decode", "quad_cost", "realisable"]


# --- entry point ------------------------------------------------------------------------

def decode(probs: RelationProbs, scene: Scene, method: str = "joint", *, quad_slack: float | None = None
           ) -> DecodeResult:
    """Turn ``probs`` (rows following ``scene.ids``) into complete, consistent, realisable relations.

    ``method``: ``"joint"`` (the realisable scene with the highest expected score of the study's
    metric), ``"joint-logprob"`` (the most probable realisable scene under independent
    probabilities) or ``"study"`` (the study's greedy procedure).  ``quad_slack``: how much
    expected quadrant score per object a joint decoder may give away for relations (default
    :data:`QUAD_SLACK` for "joint", unlimited for "joint-logprob").  Raises ``ValueError`` for an
    unknown method, probabilities for other objects, or invalid probabilities.
    """
    check_probs(probs, scene, method)
    sc = Scores(probs, scene, OBJECTIVES.get(method, "logprob"))
    geo = Geometry(scene)
    if scene.k < 2:
        return make_result(sc, dict(sc.raw_quad), {}, unresolved=0, exact=method != "study", method=method)
    if method == "study":
        return decode_study(sc, geo)
    if quad_slack is None:
        quad_slack = QUAD_SLACK if method == "joint" else math.inf
    return decode_joint(sc, geo, method, quad_slack=float(quad_slack))

