"""Helpers shared by the tests (import as `from tests.helpers import box`)."""

from __future__ import annotations

import itertools

from deskorg.core.domain import REL_INDEX, DeskObject, RelationProbs, Relations


def box(oid: str, x: float, y: float, w: float = 0.1, d: float = 0.1, **attrs) -> DeskObject:
    defaults = dict(color="red", shape="cube", size="small", weight="light", rigidity="hard", utility=4)
    defaults.update(attrs)
    return DeskObject(id=oid, name=oid, x=x, y=y, w=w, d=d, **defaults)


def joint_objective(probs: RelationProbs, rel: Relations) -> float:
    """What the default "joint" decoder maximises for the scene ``rel``: per object P(quadrant); per pair
    (i, j), i before j, the metric's P(i, j, r_ij) plus CONVERSE_TIE x P(j, i, r_ji), except that "j IN i"
    is scored by (1 + CONVERSE_TIE) x P(j, i, IN) rather than by P(i, j, NONE)."""
    from deskorg.organize.decoding import CONVERSE_TIE

    ids = probs.ids
    total = sum(float(probs.quad[i, rel.quad[o] - 1]) for i, o in enumerate(ids))
    for i, j in itertools.combinations(range(len(ids)), 2):
        rab, rba = rel.dir[(ids[i], ids[j])], rel.dir[(ids[j], ids[i])]
        if (rab, rba) == ("NONE", "IN"):
            total += (1 + CONVERSE_TIE) * float(probs.dir[j, i, REL_INDEX["IN"]])
        else:
            total += float(probs.dir[i, j, REL_INDEX[rab]] + CONVERSE_TIE * probs.dir[j, i, REL_INDEX[rba]])
    return total


def robot_arm():
    """``deskorg.robot.arm`` when the robot extra (mujoco, mink, the Panda's assets) is installed, else None."""
    try:
        from deskorg.robot import sim as robotsim

        robotsim.import_mujoco()
        import mink  # noqa: F401

        from deskorg.robot import arm as robotarm
        from deskorg.robot.mjcf import panda_assets

        panda_assets()
    except (RuntimeError, ImportError):  # pragma: no cover - the robot extra is not installed
        return None
    return robotarm


ARM_MISSING = "the robot extra (mujoco, mink, gymnasium-robotics) is not installed"
