"""Differential IK for one Panda on a kinematic copy of it (mink): straight tool moves solved at knots, dry runs.

Every control tick (:data:`CTRL_DT`) of a straight move the controller plays joint targets that :class:`ArmIK`
solved for the next tool-centre waypoint (:meth:`ArmIK.path`); a dry run (:meth:`ArmIK.dry_run`) solves a step's
moves before anything runs, so that they can be collision-checked and then played back as solved.

mink is imported by the caller and passed in.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .franka import READY, to_sim
from .mjcf import TCP_SITE, panda_xml, quat_wxyz
from .profiles import Arm

#: control period (s): one IK solve and one servo target per tick
CTRL_DT = 0.01
#: IK iterations per control tick (fewer save time but let the solution stray from the line mid-move: with two,
#: one 5-can demo run swung the hand down onto a can between two waypoints that both solved)
IK_ITERS = 3
#: a straight move's IK knots are this far apart (m) along its line (see ArmIK.path)
KNOT = 0.01
#: a move that tilts the tool axis (a writing tool stood upright in the hand, deskorg.robot.steps) turns it at most
#: this fast (rad/s) and has an IK knot every KNOT_TURN (rad) of the turn; top-down moves (yaw only) are timed by
#: their distance alone, as before
TURN_SPEED = 1.0
KNOT_TURN = 0.05
#: the carry runs this far (m) above the plan's carry height (what the plan does not model: servo lag, a swinging
#: load, the arm's own links); a stray below the carry height counts only beyond it (ArmIK._stray)
CARRY_MARGIN = 0.05
#: IK worse than this (m) at rest is "unreachable"
IK_LIMIT = 0.001
#: a dry run's solution may stray this far off a move's line between its ends (see ArmIK._stray): half the
#: planner's 2 cm finger clearance; a held object reaches STRAY_LEVER below the TCP
STRAY_LIMIT = 0.01
STRAY_LEVER = 0.15
#: where the IK starts: franka_description's "ready" posture (top-down, the hand's y along the base's -y, every joint
#: mid-range), in the simulated model's convention
HOME = tuple(float(v) for v in to_sim(READY))
#: the ready pose: top-down, READY_OUT in front of the base at READY_Z
READY_OUT, READY_Z = 0.45, 0.35
#: where an arm of several waits while another works: top-down, folded in over its own base and high (its links
#: then stay within ~0.15 m of the base)
PARK_OUT, PARK_Z = 0.15, 0.50


class ArmIK:
    """mink IK on a kinematic copy of one arm standing at its mount."""

    def __init__(self, mujoco, _mink, arm: Arm, xml: str | None = None):
        # ``xml``: the arm's MJCF (its robot's registry entry); default the Panda's
        spec = mujoco.MjSpec.from_string(panda_xml() if xml is None else xml)
        spec.worldbody.first_body().pos = [arm.base.x, arm.base.y, arm.base.z]
        spec.worldbody.first_body().quat = quat_wxyz(arm.base.yaw)
        self.model = spec.compile()
        self.mink = _mink
        self.cfg = _mink.Configuration(self.model)
        q = np.zeros(self.model.nq)
        q[:7] = HOME
        self.cfg.update(q)
        self.task = _mink.FrameTask(TCP_SITE, "site", position_cost=1.0, orientation_cost=0.5)
        self.posture = _mink.PostureTask(self.model, cost=1e-3)
        self.posture.set_target(q)
        self.limits = [_mink.ConfigurationLimit(self.model)]
        self.times: list[float] = []
        self.stray = 0.0
        # From HOME to a top-down "ready" pose READY_OUT in front of the base at READY_Z, found kinematically, its
        # fingers closing along the base's y as at HOME (the wrist mid-range), and keep the posture task there.
        c, s = math.cos(arm.base.yaw), math.sin(arm.base.yaw)
        ready = tool_target(_mink, arm.base.x + READY_OUT * c, arm.base.y + READY_OUT * s, arm.base.z + READY_Z,
                            arm.base.yaw - math.pi / 2)
        start = self.tcp()
        for i in range(1, 101):
            self.solve(start.interpolate(ready, i / 100))
        for _ in range(20):
            self.solve(ready)
        self.ready = self.cfg.q[:7].copy()
        self.ready_tcp, self.ready_yaw = ready, arm.base.yaw - math.pi / 2
        park = tool_target(_mink, arm.base.x + PARK_OUT * c, arm.base.y + PARK_OUT * s, arm.base.z + PARK_Z,
                           arm.base.yaw - math.pi / 2)
        for i in range(1, 101):
            self.solve(ready.interpolate(park, i / 100))
        for _ in range(20):
            self.solve(park)
        self.park = self.cfg.q[:7].copy()
        self.set_arm(self.ready)
        self.times.clear()
        self.posture.set_target(self.cfg.q.copy())

    def set_arm(self, q7) -> None:
        """Put the kinematic copy at the arm's 7-joint posture ``q7``, its other joints (the fingers) unchanged."""
        q = self.cfg.q.copy()
        q[:7] = q7
        self.cfg.update(q)

    def tcp(self):
        return self.cfg.get_transform_frame_to_world(TCP_SITE, "site")

    def solve(self, target, iters: int = IK_ITERS) -> np.ndarray:
        t0 = time.perf_counter()
        self.task.set_target(target)
        for _ in range(iters):
            v = self.mink.solve_ik(self.cfg, [self.task, self.posture], CTRL_DT, "daqp", damping=1e-3,
                                   limits=self.limits)
            self.cfg.integrate_inplace(v, CTRL_DT)
        self.times.append(time.perf_counter() - t0)
        return self.cfg.q[:7].copy()

    def error(self, target) -> float:
        return float(np.linalg.norm(self.tcp().translation() - target.translation()))

    def path(self, target, speed: float):
        """Joint targets, one per control tick, that take the TCP along a straight line to ``target`` at
        ``speed`` (smoothstep timing), then a few more solves at the target to converge.  IK is solved at knots
        :data:`KNOT` apart along the line and the joints interpolated between them per tick (solving every tick,
        0.3-3 mm apart, cost 5-30x the solves for the same line: the chord of a 1 cm knot strays < 0.1 mm)."""
        start = self.tcp()
        dist = float(np.linalg.norm(target.translation() - start.translation()))
        # smoothstep peaks at 1.5x the mean speed: stretch the move so that the peak is ``speed``
        n = max(1, int(math.ceil(1.5 * dist / (speed * CTRL_DT))))
        k = max(1, min(n, int(math.ceil(dist / KNOT))))
        turn = _axis_turn(start, target)
        if turn > 1e-6:  # the tool axis tilts: the turn's own time and knots
            n = max(n, int(math.ceil(1.5 * turn / (TURN_SPEED * CTRL_DT))))
            k = max(k, min(n, int(math.ceil(turn / KNOT_TURN))))
        self.stray = 0.0
        a, b = start.translation(), target.translation()
        vertical = math.hypot(float(a[0] - b[0]), float(a[1] - b[1])) < IK_LIMIT
        knots = [self.cfg.q[:7].copy()]
        for j in range(1, k + 1):
            waypoint = along_line(self.mink, start, target, j / k)
            knots.append(self.solve(waypoint))
            self.stray = max(self.stray, self._stray(waypoint, vertical, a, b))
        for i in range(1, n + 1):
            u = i / n
            # zero speed at both ends, so the load is not jerked out of the fingers
            x = u * u * (3 - 2 * u) * k
            j = min(k - 1, int(x))
            yield knots[j] + (knots[j + 1] - knots[j]) * (x - j)
        for _ in range(3):
            yield self.solve(target)

    def _stray(self, waypoint, vertical: bool, a, b) -> float:
        """How far the solution strays off ``waypoint`` (on the line from ``a`` to ``b``), as it counts against
        STRAY_LIMIT: in full on a vertical move (down to or up from an object, beside its neighbours); on any other
        (the carry and the moves between, at or above the carry height, CARRY_MARGIN above the planner's clearance
        over everything) its sideways distance from the line in the plane (the move is exported as straight: a real
        arm replaying the line must sweep what was checked), and the sinking of the hand and what it holds (the
        TCP's drop plus its tilt over STRAY_LEVER) beyond what that margin absorbs."""
        if vertical:
            return self.error(waypoint)
        tf = self.tcp()
        p = tf.translation()
        drop = float(waypoint.translation()[2] - p[2])
        d = (b - a)[:2] / float(np.hypot(*(b - a)[:2]))
        side = abs(float(d[0] * (p[1] - a[1]) - d[1] * (p[0] - a[0])))
        # the tilt off the waypoint's own tool axis (top-down for every move but a stood-up writing tool's)
        axis = tf.rotation().as_matrix()[:, 2] @ waypoint.rotation().as_matrix()[:, 2]
        tilt = math.acos(max(-1.0, min(1.0, float(axis))))
        sink = max(0.0, max(0.0, drop) + STRAY_LEVER * math.sin(tilt) - (CARRY_MARGIN - STRAY_LIMIT))
        # within the limit a sideways stray counts as nothing (the sinking alone decides), as before
        return max(sink, side if side > STRAY_LIMIT else 0.0)

    def dry_run(self, moves, give_up: float = math.inf) -> "DryRun":
        """``moves`` ((target, speed) pairs) solved exactly as the controller would solve them live (IK is
        kinematic and deterministic), from the current solution, which is then restored.  The result keeps every
        move's joint targets, so the controller can play them back instead of solving twice.  It stops at the
        first move that misses by more than ``give_up`` (its worst error then says so)."""
        q0 = self.cfg.q.copy()
        run = DryRun([], [], [], [])
        try:
            for t, speed in moves:
                run.joints.append(list(self.path(t, speed)))
                run.errors.append(self.error(t))
                run.strays.append(self.stray)
                run.ends.append(self.cfg.q.copy())
                if run.worst > give_up:
                    break
        finally:
            self.cfg.update(q0)
        return run

    def trial(self, moves) -> float:
        """The worst IK error at the ends of ``moves`` in a dry run (:meth:`dry_run`); not counted in
        :attr:`times`."""
        n_times = len(self.times)
        try:
            return self.dry_run(moves).worst
        finally:
            del self.times[n_times:]


@dataclass
class DryRun:
    """A dry run of moves: per move, the joint targets one per control tick, the IK error at its end and the
    full configuration there (to put the kinematic copy where the live run leaves it)."""

    joints: list[list[np.ndarray]]
    errors: list[float]
    ends: list[np.ndarray]
    #: per move, how far the solution strayed from the line at worst between its ends
    strays: list[float] = field(default_factory=list)

    @property
    def worst(self) -> float:
        """The largest miss at a move's end, or mid-move where the solution strayed more than STRAY_LIMIT
        off the line (the arm would sweep where nothing was checked)."""
        return max(max(self.errors, default=0.0), max((x for x in self.strays if x > STRAY_LIMIT), default=0.0))

    def __add__(self, other: "DryRun") -> "DryRun":
        return DryRun(self.joints + other.joints, self.errors + other.errors, self.ends + other.ends,
                      self.strays + other.strays)


def along_line(mink, start, target, u: float):
    """The pose ``u`` (0..1) of the way from SE3 ``start`` to ``target`` on the straight line between their
    positions, the orientation turned as far (slerp).  Not ``SE3.interpolate``: that is a screw motion, whose
    position sweeps an arc when the hand turns about the vertical (a carry turning the wrist a quarter turn bowed
    ~0.1 m off its line)."""
    a, b = start.translation(), target.translation()
    return mink.SE3.from_rotation_and_translation(start.rotation().interpolate(target.rotation(), u), a + (b - a) * u)


def _axis_turn(a, b) -> float:
    """The angle (rad) between the tool axes (z) of SE3 poses ``a`` and ``b``."""
    dot = float(a.rotation().as_matrix()[:, 2] @ b.rotation().as_matrix()[:, 2])
    return math.acos(max(-1.0, min(1.0, dot)))


def tool_level(mink, x: float, y: float, z: float, approach_yaw: float):
    """The SE3 of a level TCP at (x, y, z) pointing along ``approach_yaw`` in the plane, its fingers closing
    horizontally and its x axis up: the top-down tool turned a quarter turn about its closing axis, so that what it
    held lying along its x (a writing tool grasped across, :func:`deskorg.robot.profiles.grasp_for` ``"upright"``)
    now hangs straight down below the fingers."""
    zax = np.array([math.cos(approach_yaw), math.sin(approach_yaw), 0.0])
    xax = np.array([0.0, 0.0, 1.0])
    yax = np.cross(zax, xax)
    rot = mink.SO3.from_matrix(np.stack([xax, yax, zax], axis=1))
    return mink.SE3.from_rotation_and_translation(rot, np.array([x, y, z]))


def tool_target(mink, x: float, y: float, z: float, closing_yaw: float):
    """The SE3 of a top-down TCP at (x, y, z) whose fingers close along ``closing_yaw``."""
    zax = np.array([0.0, 0.0, -1.0])
    yax = np.array([math.cos(closing_yaw), math.sin(closing_yaw), 0.0])
    xax = np.cross(yax, zax)
    rot = mink.SO3.from_matrix(np.stack([xax, yax, zax], axis=1))
    return mink.SE3.from_rotation_and_translation(rot, np.array([x, y, z]))

