"""Hand-overs between two arms: a step whose pick only one arm reaches and whose place only the other does.

The planner (:mod:`deskorg.robot.planner`) splits such a step in two ordinary pick-and-place legs:

1. a ``"handover"`` leg: the arm that reaches the pick sets the object down on a *hand-over spot* on the desk;
2. the original move (``"goal"`` or ``"buffer"``) from that spot, by the arm that reaches the place.

The spot is on the desk, where both arms reach a top-down grasp of the object, clear of every other object by
the robot's finger clearance (the planner's grid search for a buffer spot, from the point between the two ends) and with room for the fingers (:func:`~deskorg.robot.profiles.finger_blockers`).
It is occupied only between the two legs, so the steps around them see the same desk as before the split.

Nothing about a hand-over is special to the simulator: each leg is executed, collision-checked and judged like
any other step (the other arm waits parked), so a hand-over that fails shows as its leg's outcome.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any, Callable, Mapping, Sequence

from ..core.domain import DeskObject
from .poses import Pose
from .profiles import RobotProfile, finger_blockers, grasp_for, height, reaches

__all__ = ["HANDOVER", "handover_arms", "split_step", "spot_test"]

#: the kind of a plan step that sets an object down on a hand-over spot for the other arm
HANDOVER = "handover"


def handover_arms(prof: RobotProfile, o: DeskObject, s: Any) -> list[tuple[str, str]]:
    """``(giver, taker)`` arm names for step ``s`` of object ``o`` (as it is at the pick): the giver reaches the
    pick, the taker the place, and they differ; empty when some arm reaches both ends (no hand-over needed) or
    no pair does."""
    g = grasp_for(o, prof)
    zp = s.pick.z - height(o) / 2 + g.tcp_height
    zq = s.place.z - height(o) / 2 + g.tcp_height
    at_pick = [a for a in prof.arms if reaches(a, prof, s.pick.x, s.pick.y, zp)]
    at_place = [a for a in prof.arms if reaches(a, prof, s.place.x, s.place.y, zq)]
    if set(at_pick) & set(at_place):
        return []
    return [(a.name, b.name) for a in at_pick for b in at_place if a is not b]


def spot_test(prof: RobotProfile, o: DeskObject, s: Any, before: Mapping[str, DeskObject],
              tops: Mapping[str, float]) -> tuple[tuple[float, float], Callable[[float, float], bool]] | None:
    """Where to look for step ``s``'s hand-over spot and what makes one (see the module docstring):
    ``(near, accept)`` for the planner's free-spot search, or ``None`` when the step needs no hand-over or no
    pair of arms can make one.

    ``before``: the desk before the step (id -> object); ``tops``: every object's top height then.  ``accept(x, y)``
    holds where a giver and a taker both reach the object set down on the desk and its neighbours leave the
    fingers room."""
    pairs = handover_arms(prof, o, s)
    if not pairs:
        return None
    arms = {a.name: a for a in prof.arms}
    zs = grasp_for(o, prof).tcp_height  # set down on the desk
    others = [v for k, v in before.items() if k != s.object]

    def accept(x: float, y: float) -> bool:
        if not any(reaches(arms[a], prof, x, y, zs) and reaches(arms[b], prof, x, y, zs) for a, b in pairs):
            return False
        return not finger_blockers(o, (x, y), others, prof, zs, dict(tops))

    return ((s.pick.x + s.place.x) / 2, (s.pick.y + s.place.y) / 2), accept


def split_step(s: Any, spot: tuple[float, float], o: DeskObject, others: Sequence[DeskObject],
               tops: Mapping[str, float], approach_height: float, clearance: float) -> tuple[Any, Any]:
    """Step ``s`` as its two legs through ``spot``: ``(handover leg, the original move from the spot)``, each
    lifted to clear the tallest of ``others`` (their ``tops``) by ``clearance``, at least ``approach_height``."""
    h = height(o)
    at = Pose(spot[0], spot[1], h / 2, s.pick.yaw)
    tallest = max((tops[v.id] for v in others), default=0.0)

    def lift(z_a: float, z_b: float) -> float:
        return round(max(approach_height, tallest + clearance - (min(z_a, z_b) - h / 2)), 6)

    first = replace(s, place=at, approach=lift(s.pick.z, at.z), kind=HANDOVER, check=None)
    second = replace(s, pick=at, approach=lift(at.z, s.place.z), check=None)
    return first, second

