"""Collision checks of planned joint trajectories before they run (:class:`PathChecker`), on the simulated world's
own MuJoCo model: geometry only (``mj_kinematics`` + ``mj_collision``)."""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from .mjcf import World

#: a predicted contact deeper than this (m) is a collision (shallower ones are within MuJoCo's contact margin)
PENETRATION = 0.0005
#: the moves across (transit, carry, routes, joint moves home) keep this clear (m) of everything: they pass
#: beside a tall object, and the arm tracks its targets to ~2 mm and a carried load swings (a pole passed at
#: 0.5 mm was knocked over)
CLEARANCE = 0.015
#: the most a carried load is tilted (deg) on a route: a joint-space route between two top-down postures may turn
#: the hand over on the way, and a load turned over slips (or pours) out of a friction grasp
HELD_TILT = 20.0
HELD_COS = math.cos(math.radians(HELD_TILT))
#: every how many control ticks of a planned move the path checker samples (and always the move's last)
CHECK_EVERY = 3


class PathChecker:
    """Collision checks of planned joint trajectories before they run, on a kinematic copy of the world's state:
    the arm's joints set to each sampled target, the held object (if any) carried at its grasp pose in the hand,
    everything else where it is now; a contact deeper than :data:`PENETRATION` between an arm and an object, the
    desk or another arm, or between the held object and another object, is a collision."""

    def __init__(self, world: World):
        import copy

        self.w = world
        self.d = world.mujoco.MjData(world.model)
        # a copy of the model whose contacts start CLEARANCE apart, for the moves that must keep clear (the
        # physics model keeps its own margins: a margin there would change the contacts simulated)
        self.m_clear = copy.deepcopy(world.model)
        self.m_clear.geom_margin[:] = CLEARANCE
        self.m_clear.geom_gap[:] = 0.0
        self.d_clear = world.mujoco.MjData(self.m_clear)
        m = world.model
        self.arm_of = np.array([m.body(b).name.split("/")[0] if "/" in m.body(b).name else "" for b in range(m.nbody)])
        self.obj_of = {b: oid for oid, b in world.bid.items()}
        self.desk = m.geom("desk").id
        #: a mobile base: check as if it stood at this (x, y, yaw) rather than where it is now (a drive planned ahead)
        self.base_at: tuple[float, float, float] | None = None
        #: a held load tilted further than this (the cosine of HELD_TILT) is a collision; -1 turns the check off (a
        #: writing tool held by its end, turned to hang upright: deskorg.robot.steps)
        self.held_cos = HELD_COS
        #: whether the held load touching the desk is a collision (a writing tool hanging below the level hand, which
        #: no set-down puts on the desk)
        self.held_desk = False

    def first_hit(self, arm: str, moves, ignore=(), held: tuple[str, np.ndarray, np.ndarray] | None = None,
                  allowed=(), clear: bool = False) -> tuple[int, str] | None:
        """The first collision of ``arm`` along ``moves`` (per move, its joint targets): ``(move index, what hit
        what)``, or ``None``.  Contacts of the arm with ``ignore`` (the object it goes to grasp) and of the held
        object (``(id, position, rotation)`` of it in the TCP frame) with ``allowed`` are not collisions.
        ``clear``: coming within :data:`CLEARANCE` counts as a collision (the moves across, which nothing needs
        to come near)."""
        hit = self.hit_fn(arm, ignore, held, allowed, clear)
        for i, qs in enumerate(moves):
            for k in sorted(set(range(CHECK_EVERY - 1, len(qs), CHECK_EVERY)) | {len(qs) - 1}):
                why = hit(qs[k])
                if why is not None:
                    return i, why
        return None

    def hit_fn(self, arm: str, ignore=(), held: tuple[str, np.ndarray, np.ndarray] | None = None,
               allowed=(), clear: bool = False) -> Callable[[np.ndarray], str | None]:
        """``hit(q)``: what ``arm`` at joint configuration ``q`` would hit (as :meth:`first_hit` judges it), or
        ``None``; everything else stays where the world is now (a snapshot taken here)."""
        w = self.w
        mj, m, d = w.mujoco, (self.m_clear if clear else w.model), (self.d_clear if clear else self.d)
        limit = -CLEARANCE if clear else PENETRATION
        qpos = w.data.qpos.copy()
        if self.base_at is not None and w.base is not None:
            qpos[w.base.qadr] = self.base_at
        site = w.site[arm]
        qadr = w.qadr[arm]
        hb = None if held is None else w.bid[held[0]]
        hadr = None if held is None else m.jnt_qposadr[m.body_jntadr[hb]]
        ignore_b = {w.bid[k] for k in ignore}
        allowed_b = {w.bid[k] for k in allowed}
        quat = np.zeros(4)
        held_cos = self.held_cos

        def hit(q) -> str | None:
            d.qpos[:] = qpos
            d.qpos[qadr] = q
            mj.mj_kinematics(m, d)
            if held is not None:
                rot = d.site_xmat[site].reshape(3, 3)
                if -rot[2, 2] < held_cos:
                    tilt = math.degrees(math.acos(max(-1.0, min(1.0, -float(rot[2, 2])))))
                    return f"the hand would tilt the carried {held[0]} {tilt:.0f} deg (limit {HELD_TILT:g})"
                d.qpos[hadr:hadr + 3] = d.site_xpos[site] + rot @ held[1]
                mj.mju_mat2Quat(quat, (rot @ held[2]).reshape(-1))
                d.qpos[hadr + 3:hadr + 7] = quat
                mj.mj_kinematics(m, d)
            # collision detection needs only the geoms' poses: no dynamics (mj_fwdPosition would add the
            # inertia, its factorisation and the constraints, ~3x the cost)
            mj.mj_collision(m, d)
            return self._hit(d, arm, hb, ignore_b, allowed_b, limit)

        return hit

    def _hit(self, d, arm: str, hb, ignore_b, allowed_b, limit: float = PENETRATION) -> str | None:
        m = self.w.model
        n = d.ncon
        if n == 0:
            return None
        deep = np.flatnonzero(d.contact.dist[:n] < -limit)
        for g1, g2 in d.contact.geom[:n][deep]:
            g1, g2 = int(g1), int(g2)
            b1, b2 = int(m.geom_bodyid[g1]), int(m.geom_bodyid[g2])
            for (ga, ba), (gb, bb) in (((g1, b1), (g2, b2)), ((g2, b2), (g1, b1))):
                if self.arm_of[ba] == arm:
                    if bb in self.obj_of and bb not in ignore_b and bb != hb:
                        return f"{m.body(ba).name} would hit {self.obj_of[bb]}"
                    if gb == self.desk:
                        return f"{m.body(ba).name} would hit the desk"
                    if self.arm_of[bb] and self.arm_of[bb] != arm:
                        return f"{m.body(ba).name} would hit the other arm ({m.body(bb).name})"
                if hb is not None and ba == hb and bb in self.obj_of and bb not in allowed_b:
                    return f"the carried {self.obj_of[hb]} would hit {self.obj_of[bb]}"
                if hb is not None and ba == hb and gb == self.desk and self.held_desk:
                    return f"the carried {self.obj_of[hb]} would hit the desk"
        return None

