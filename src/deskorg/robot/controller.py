"""The controller of a simulated world's arms: physics ticks, straight tool moves (IK per control tick), joint-space
moves home or to the parking posture, the fingers; and the bookkeeping of what the arm touched and moved."""

from __future__ import annotations

import math

import numpy as np

from .collision import PathChecker
from .ik import CTRL_DT, ArmIK, DryRun, tool_target
from .mjcf import World
from .motion import NoRoute, plan_route, substeps, time_parameterise

#: a waypoint counts as reached within this (m)
REACHED = 0.002
#: the fastest a joint target moves (rad/s), inside what the servos can follow
JOINT_SPEED = 0.5


class ArmController:
    """Drives a :class:`World`'s arms: physics ticks, straight tool moves (IK per control tick), joint-space
    moves, the fingers.  While a step runs (:meth:`watch`) it records, every control tick, which neighbour the
    arm or the carried object touched and how far each neighbour was ever displaced from where it stood."""

    def __init__(self, world: World, iks: dict[str, "ArmIK"], mink, tick=None):
        self.w, self.iks, self.mink, self.tick = world, iks, mink, tick
        self.checker = PathChecker(world)
        m = world.model
        self.sub = max(1, int(round(CTRL_DT / m.opt.timestep)))
        self.obj_of_body = {b: oid for oid, b in world.bid.items()}
        self.is_arm = np.array(["/" in m.body(b).name for b in range(m.nbody)])
        self.is_obj = np.zeros(m.nbody, dtype=bool)
        self.is_obj[list(world.bid.values())] = True
        self.parked = {a: len(iks) > 1 for a in iks}
        #: the joint-space moves home() ran since it was last cleared: (arm, "park" or "ready", routed, targets)
        self.log: list[tuple[str, str, bool, list[np.ndarray]]] = []
        self.hits: dict[str, str] = {}  # neighbour -> what touched it first during this step
        self.moved: dict[str, float] = {}  # neighbour -> its largest displacement (m) during this step
        self.current, self.allowed = "", set()
        self._ids, self._bids, self._start = [], np.zeros(0, dtype=int), np.zeros((0, 3))
        self._max = np.zeros(0)

    def watch(self, oid: str, allowed=()) -> None:
        """Start watching the neighbours of ``oid`` (the object this step moves); contacts between it and
        ``allowed`` (what it stands on or goes IN) are not touches."""
        self.current, self.allowed = oid, set(allowed)
        self.hits.clear()
        self._ids = [k for k in self.w.bid if k != oid]
        self._bids = np.array([self.w.bid[k] for k in self._ids], dtype=int)
        self._start = self.w.data.xpos[self._bids].copy()
        self._max = np.zeros(len(self._ids))

    @property
    def displaced(self) -> dict[str, float]:
        """Each neighbour's largest displacement (m) since :meth:`watch`, over the whole move."""
        return {k: float(v) for k, v in zip(self._ids, self._max)}

    def physics(self, n: int = 1) -> None:
        """``n`` control ticks of physics (frames taken as they fall due), then the contact and displacement
        bookkeeping of the tick."""
        mujoco, m, d = self.w.mujoco, self.w.model, self.w.data
        for _ in range(n * self.sub):
            mujoco.mj_step(m, d)
            if self.tick is not None:
                self.tick()
        if len(self._bids):
            self._max = np.maximum(self._max, np.linalg.norm(d.xpos[self._bids] - self._start, axis=1))
        if d.ncon:
            b = m.geom_bodyid[d.contact.geom[:d.ncon]]
            held = self.w.bid.get(self.current, -1)
            for ob, other in ((b[:, 0], b[:, 1]), (b[:, 1], b[:, 0])):
                for k in np.flatnonzero(self.is_obj[ob] & (self.is_arm[other] | (other == held))):
                    oid = self.obj_of_body[int(ob[k])]
                    if oid != self.current and (int(other[k]) != held or oid not in self.allowed):
                        self.hits.setdefault(oid, m.body(int(other[k])).name)

    def tcp(self, arm: str) -> np.ndarray:
        return self.w.data.site_xpos[self.w.site[arm]].copy()

    def where(self, oid: str) -> np.ndarray:
        return self.w.data.xpos[self.w.bid[oid]].copy()

    def in_hand(self, arm: str, oid: str) -> np.ndarray:
        """The object's centre in the tool frame (so that turning the wrist is not counted as slip)."""
        rot = self.w.data.site_xmat[self.w.site[arm]].reshape(3, 3)
        return rot.T @ (self.where(oid) - self.tcp(arm))

    def go(self, arm: str, p, yaw: float, speed: float, settle: bool = True, planned: "DryRun | None" = None) -> float:
        """Move the TCP in a straight line to p; returns the IK error at p (kinematic copy).  ``planned``: the
        dry run of this very move (its first move is played back, then dropped from it), else IK solves live."""
        ik = self.iks[arm]
        target = tool_target(self.mink, *p, yaw)
        if planned is not None:
            qs, ik_error, end = planned.joints.pop(0), planned.errors.pop(0), planned.ends.pop(0)
            ik.cfg.update(end)
        else:
            qs, ik_error = ik.path(target, speed), None
        self.play(arm, qs)
        if settle:
            for _ in range(100):
                if np.linalg.norm(self.tcp(arm) - np.asarray(p)) < REACHED:
                    break
                self.physics()
        return ik.error(target) if ik_error is None else ik_error

    def play(self, arm: str, qs) -> None:
        """Play joint targets ``qs`` (one per control tick) on ``arm``: the servos follow at most ~0.9 rad/s (force
        limit over joint damping) and a straight tool line can need a fast swing of the redundant joints, so a tick
        whose targets would move a joint faster than JOINT_SPEED is split (:func:`~deskorg.robot.motion.substeps`,
        the count the export times the move by), else the arm lags off the line (and lands a finger on the
        object)."""
        d, act = self.w.data, self.w.act[arm]
        last = np.array(d.ctrl[act])
        for q in qs:
            k = substeps(q, last, dt=CTRL_DT, vmax=JOINT_SPEED)
            for j in range(1, k + 1):
                d.ctrl[act] = last + (q - last) * (j / k)
                self.physics()
            last = q

    def _joint_path(self, arm: str, q1) -> list[np.ndarray]:
        """Joint targets, one per control tick, from the arm's current target to ``q1`` (smoothstep, JOINT_SPEED)."""
        q0 = np.array(self.w.data.ctrl[self.w.act[arm]])
        k = max(1, int(math.ceil(float(np.max(np.abs(q1 - q0))) / (JOINT_SPEED * CTRL_DT))))
        return [q0 + (q1 - q0) * (u * u * (3 - 2 * u)) for u in (j / k for j in range(1, k + 1))]

    def home(self, arm: str, park: bool = False) -> str | None:
        """Joint-space move of the arm (and its kinematic copy) to the ready posture (or the parking one), at
        JOINT_SPEED, collision-checked before it runs (:class:`PathChecker`): when the straight joint move would hit
        something it is routed around (:func:`~deskorg.robot.motion.plan_route`).  Returns why it did not move
        (``None``: it did)."""
        ik, d, act = self.iks[arm], self.w.data, self.w.act[arm]
        q1 = ik.park if park else ik.ready
        path = self._joint_path(arm, q1)
        hit = self.checker.first_hit(arm, [path])
        if hit is not None:
            lo, hi = ik.model.jnt_range[:7, 0], ik.model.jnt_range[:7, 1]
            try:
                way = plan_route(np.array(d.ctrl[act]), q1, self.checker.hit_fn(arm), low=lo, high=hi)
            except NoRoute as e:
                return f"{'parking' if park else 'going back to ready'}: {hit[1]}; no joint-space route: {e}"
            path = list(time_parameterise(way, vmax=JOINT_SPEED, dt=CTRL_DT).positions[1:])
        self.log.append((arm, "park" if park else "ready", hit is not None, path))
        self.play(arm, path)  # as every move, and as exported (its smoothstep peaks faster than JOINT_SPEED)
        self.physics(int(0.2 / CTRL_DT))
        ik.set_arm(q1)
        self.parked[arm] = park
        return None

    def fingers(self, arm: str, opening: float, seconds: float) -> None:
        self.w.data.ctrl[self.w.fact[arm]] = opening / 2
        self.physics(max(1, int(round(seconds / CTRL_DT))))

    def gap(self, arm: str) -> float:
        """How far apart the fingers are (m)."""
        return float(sum(self.w.data.qpos[self.w.fadr[arm]]))

    def squeeze(self, arm: str, force: float) -> None:
        """Limit the finger servos to ``force`` (N): the grasp action's force."""
        self.w.model.actuator_forcerange[self.w.fact[arm]] = [-force, force]


