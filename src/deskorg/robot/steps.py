"""One plan step executed by a simulated arm and judged (:class:`StepExecutor`); its motion planned and
collision-checked before it runs (:meth:`StepExecutor.plan_motion`) and kept for export (:func:`motion_record`).

Per step the outcome is the first of these that applies (:data:`OUTCOMES`; every one that applies is listed
in :attr:`StepOutcome.problems` and explained in its ``detail``):

* not attempted: ``too_wide``/``too_flat``/``too_heavy`` (the gripper cannot hold it), ``unreachable`` (no arm
  reaches both ends, or IK misses a waypoint by > 1 mm), ``blocked`` (every planned trajectory is collision-checked
  before it runs, :class:`~deskorg.robot.collision.PathChecker`: the arm, or the object it carries, would hit an
  object, the desk or the other arm, at the plan's carry height and at each higher one tried);
* the object: ``missed`` (the fingers closed on nothing), ``dropped`` (lost on the way), ``slipped`` (moved
  > 5 mm in the hand over the carry), and the 3-D verdict on the set-down (:mod:`deskorg.robot.judge`):
  ``misplaced`` (> 2 cm off its place in the plane), ``not_contained`` (not inside the cup it goes IN, or not
  resting on the object it goes IN), ``unsupported`` (its bottom off the desk top), ``tilted`` (> 20 deg);
* its neighbours, watched every control tick over the whole move: ``knocked`` (one was displaced > 5 mm at any
  moment), ``touched`` (the hand or the carried object touched one, which moved less).

Only ``ok`` is a success.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np

from ..core.annotation import is_in
from .collision import HELD_COS
from .controller import JOINT_SPEED, ArmController
from .ik import CARRY_MARGIN, CTRL_DT, IK_LIMIT, ArmIK, DryRun, tool_target
from .judge import rest_problems
from .mjcf import CUP_WALL
from .motion import NoRoute, plan_route, time_parameterise
from .planner import APPROACH_HEIGHT, Plan
from .profiles import (
    UPRIGHT_MAX_Z,
    Grasp,
    RobotProfile,
    arm_for,
    grasp_for,
    grasp_problem,
    height,
    primitive,
    tcp_xy,
    upright_heights,
)

#: whether a transit or carry that cannot go straight is routed in joint space (the benchmark turns it off for
#: its straight-only baseline)
ROUTE = True
#: tool speeds (m/s): carrying, and the last stretch down to a grasp or a set-down
SPEED = 0.3
SLOW = 0.1
#: the slow stretch (m) above a grasp or a set-down
NEAR = 0.04
#: how long the fingers take to close and to open (s)
CLOSE_TIME = 0.35
OPEN_TIME = 0.25
KNOCK_LIMIT = 0.005
#: a step's outcomes, the first that applies naming it
OUTCOMES = ("too_wide", "too_flat", "too_heavy", "unreachable", "blocked", "missed", "dropped", "slipped", "misplaced",
            "not_contained", "unsupported", "tilted", "knocked", "touched", "ok")
#: control ticks the desk settles after a step's retreat, before the step is judged
STEP_SETTLE = 20
SLIP_LIMIT = 0.005
PLACE_LIMIT = 0.02
#: an upright step lowers its tool at least this far (m) inside the cup's wall (what the servos lag, a tool held
#: off-centre by the pick's noise)
UPRIGHT_WALL = 0.012
#: how far (m) beside a blocked move's middle, in turn, a detour through one point is tried (ArmIK-solved, level)
DETOURS = (0.08, -0.08, 0.14, -0.14, 0.20, -0.20)
#: the planned moves of a step, by name (the dry run's order: down to the pick and back up, across, down)
MOVE_NAMES = ("transit", "descent", "grasp", "lift", "lift", "carry", "descent to the place", "set-down",
              "retreat", "retreat")


@dataclass
class StepOutcome:
    """What happened at one step."""

    step: int
    object: str
    arm: str | None
    outcome: str
    slip_m: float | None = None
    error_m: float | None = None
    moved_neighbours: dict[str, float] = field(default_factory=dict)
    ik_error_m: float = 0.0
    detail: str = ""
    #: how far the simulated tool was from the grasp pose when the fingers closed (servo lag, contacts)
    tracking_m: float | None = None
    #: every outcome class that applies, first the one named by ``outcome`` (empty when ok)
    problems: list[str] = field(default_factory=list)
    #: wall seconds spent planning the step's motion (IK dry runs and their collision checks; None: not planned)
    plan_s: float | None = None
    #: CPU seconds of the same on the planning thread (what the planning costs, whatever else the machine or another
    #: thread, such as --video's renderer, runs)
    plan_cpu_s: float | None = None
    #: the moves routed in joint space around an obstacle (``transit``, ``carry``) rather than straight
    routed: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return self.outcome == "ok"

    def to_dict(self) -> dict:
        return {"step": self.step, "object": self.object, "arm": self.arm, "outcome": self.outcome,
                "slip_m": None if self.slip_m is None else round(self.slip_m, 6),
                "error_m": None if self.error_m is None else round(self.error_m, 6),
                "knocked": {k: round(v, 6) for k, v in self.moved_neighbours.items()},
                "ik_error_m": round(self.ik_error_m, 6), "detail": self.detail,
                "tracking_m": None if self.tracking_m is None else round(self.tracking_m, 6),
                "problems": list(self.problems),
                "plan_s": None if self.plan_s is None else round(self.plan_s, 4),
                "plan_cpu_s": None if self.plan_cpu_s is None else round(self.plan_cpu_s, 4),
                "routed": list(self.routed)}


@dataclass
class StepMotion:
    """One step's motion as planned and checked before it runs: the pick leg (transit, descent, grasp, lift), the
    place leg (carry, descent, set-down) as one :class:`DryRun`, and the retreat; which moves were routed in joint
    space (:mod:`deskorg.robot.motion`) rather than straight.  When ``ok`` is false nothing runs: ``outcome``
    (``unreachable`` or ``blocked``) and ``why`` say why."""

    ok: bool
    travel: float = 0.0
    yaw: float = 0.0
    yaw_place: float = 0.0
    run: "DryRun | None" = None
    retreat: "DryRun | None" = None
    routed: tuple[str, ...] = ()
    outcome: str = ""
    why: str = ""
    ik_miss: float = 0.0
    #: the step's moves, by name, in order (the pick and place legs, then the retreat)
    names: tuple[str, ...] = ()
    #: each move's TCP goal (x, y, z, closing yaw) in the desk frame, in the same order
    targets: tuple[tuple[float, float, float, float], ...] = ()


class StepExecutor:
    """Executes one plan step with a :class:`ArmController` and judges it (:meth:`run`); keeps the planner's
    view of the desk (where each object is meant to be) from step to step."""

    def __init__(self, ctl: ArmController, plan: Plan, robot: RobotProfile, rng, pick_noise: float):
        from .planner import goal_containers

        self.ctl, self.plan, self.robot, self.rng, self.pick_noise = ctl, plan, robot, rng, pick_noise
        self.tgt = {o.id: o for o in plan.goal.objects}
        self.state = {o.id: o for o in plan.current.objects}
        self.inside = goal_containers(plan.goal)
        #: per step (1-based) that ran, its validated motion as :func:`motion_record` gives it (for export)
        self.records: dict[int, dict] = {}
        self.motion: StepMotion | None = None
        #: a mobile base: the stop it stands at as the planner counts them (deskorg.robot.mobile), the drive while
        #: holding of the step being planned (its path), and what the base touched in this step's drives
        self.stop: int | None = None
        self.drive_plan: list | None = None
        self.base_touched: list[str] = []
        #: a mobile base's drives in the step being run, for its export (motion_record's ``drives``)
        self.drives: dict = {}
        #: a mobile base's pose as the step being run began (start_step)
        self.base_start = None
        if robot.base is not None:
            from .mobile import base_for_arm, stops

            start = base_for_arm(robot.arms[0].base)
            bases = stops(plan.current.desk, robot.base).bases
            self.stop = min(range(len(bases)), key=lambda i: math.hypot(bases[i].x - start.x, bases[i].y - start.y)
                            + abs(bases[i].yaw - start.yaw))

    def _leg(self, n: int, arm: str, ik: "ArmIK", moves, names, held=None, ignore=(), allowed=()):
        """Plan one leg: ``moves`` ((target, speed) pairs; the first the horizontal move at the carry height, the
        rest straight down or up) from the IK copy's current solution.  Straight first; when the first move cannot
        be followed (IK) or would hit something, that move is routed in joint space to the same hover solution
        reached from the ready posture.  Every move is collision-checked.  Returns ``(DryRun, routed)`` or
        ``(None, (outcome, why, ik miss))``; the IK copy is left where it was."""
        ctl = self.ctl
        run = ik.dry_run(moves, IK_LIMIT)
        first = None
        if run.worst <= IK_LIMIT:
            hit = ctl.checker.first_hit(arm, run.joints[1:], ignore, held, allowed)
            if hit is not None:
                # going down or up beside the neighbours: no route changes that, but the posture the arm comes
                # down in (its elbow, from where it starts) may; tried again from the ready posture below
                first = f"on the {names[hit[0] + 1]}, {hit[1]}"
            else:
                hit = ctl.checker.first_hit(arm, run.joints[:1], ignore, held, allowed, clear=True)
                if hit is None:
                    return run, False
                first = f"on the {names[0]}, {hit[1]}"
                # a level detour steers the hand and its load; when a link above them hits (the forearm passing
                # a tall object), the posture is what must change: straight to the joint-space route
                low = any(k in hit[1].split(" would hit")[0] for k in ("carried", "hand", "finger"))
                detour = self._detour(arm, ik, moves, held, ignore, allowed) if ROUTE and low else None
                if detour is not None:
                    return detour, True

        if not ROUTE:
            return None, (("blocked", first, 0.0) if first is not None else
                          ("unreachable", f"IK cannot follow the {names[0]}: misses by {run.worst * 1000:.1f} mm",
                           run.worst))
        q_start = ik.cfg.q.copy()
        ik.set_arm(ik.ready)
        try:
            alt = ik.dry_run(moves, IK_LIMIT)
        finally:
            ik.cfg.update(q_start)
        if alt.worst > IK_LIMIT:
            if first is not None:
                return None, ("blocked", first, 0.0)
            return None, ("unreachable", f"IK cannot follow the {names[0]} and the moves after it: misses by "
                                         f"{max(run.worst, alt.worst) * 1000:.1f} mm", min(run.worst, alt.worst))
        hit = ctl.checker.first_hit(arm, alt.joints[1:], ignore, held, allowed)
        if hit is not None:
            return None, ("blocked", f"on the {names[hit[0] + 1]}, {hit[1]}", 0.0)
        lo, hi = ik.model.jnt_range[:7, 0], ik.model.jnt_range[:7, 1]
        try:
            way = plan_route(q_start[:7], alt.ends[0][:7], ctl.checker.hit_fn(arm, ignore, held, allowed, clear=True),
                             low=lo, high=hi, seed=n)
        except NoRoute as e:
            return None, ("blocked", (first or f"on the {names[0]}, IK cannot follow it straight")
                          + f"; no joint-space route: {e}", 0.0)
        traj = time_parameterise(way, vmax=JOINT_SPEED, dt=CTRL_DT)
        routed = DryRun([list(traj.positions[1:])] + alt.joints[1:], [alt.errors[0]] + alt.errors[1:],
                        [alt.ends[0]] + alt.ends[1:], [0.0] + alt.strays[1:])
        # the route as timed, checked as every executed move is
        hit = ctl.checker.first_hit(arm, routed.joints[:1], ignore, held, allowed, clear=True)
        if hit is not None:  # pragma: no cover - the timed samples lie on the checked segments
            return None, ("blocked", f"on the routed {names[0]}, {hit[1]}", 0.0)
        return routed, True

    def _detour(self, arm: str, ik: "ArmIK", moves, held, ignore, allowed) -> "DryRun | None":
        """The first of ``moves`` (across, at the carry height) by way of one point beside its line, DETOURS
        to either side of its middle, nearest first: the hand stays level and top-down, so a load rides as on a
        straight carry (a joint-space route may tilt it).  The first detour whose moves IK follows and the
        collision check clears (the two legs across keeping CLEARANCE), as one move; ``None`` when none does."""
        ctl = self.ctl
        start, goal = ik.tcp(), moves[0][0]
        a, b = start.translation(), goal.translation()
        span = float(np.hypot(*(b - a)[:2]))
        if span < 0.05:
            return None
        side = np.array([a[1] - b[1], b[0] - a[0], 0.0]) / span
        mid = start.interpolate(goal, 0.5)
        for off in DETOURS:
            via = self.ctl.mink.SE3.from_rotation_and_translation(mid.rotation(), (a + b) / 2 + side * off)
            legs = ik.dry_run([(via, SPEED), moves[0]], IK_LIMIT)
            if legs.worst > IK_LIMIT or ctl.checker.first_hit(arm, legs.joints, ignore, held, allowed,
                                                              clear=True) is not None:
                continue
            # the moves down from where the detour ends (the arm's posture there is the detour's)
            q0 = ik.cfg.q.copy()
            ik.cfg.update(legs.ends[-1])
            try:
                rest = ik.dry_run(moves[1:], IK_LIMIT)
            finally:
                ik.cfg.update(q0)
            if rest.worst > IK_LIMIT or ctl.checker.first_hit(arm, rest.joints, ignore, held, allowed) is not None:
                continue
            # the two legs across as one move, as the controller plays it
            return DryRun([legs.joints[0] + legs.joints[1]] + rest.joints, legs.errors[1:] + rest.errors,
                          legs.ends[1:] + rest.ends, [max(legs.strays)] + rest.strays)
        return None

    def plan_motion(self, n: int, arm: str, s, ik: "ArmIK", travel: float, pick, place, yaws, held_at,
                    allowed, hand: "SetDown | None" = None) -> StepMotion:
        """The step's whole motion at carry height ``travel``, planned and collision-checked before anything runs:
        the pick leg (either twin of the top-down grasp), the place leg carrying the object, the retreat, the place
        side as ``hand`` (:class:`SetDown`, default top-down at ``place``'s height) says: top-down, either twin of the
        place grasp; or level over a cup (a writing tool stood upright in it), the pick then by the twin that has the
        held end on the hand's x side."""
        mink = self.ctl.mink
        (px, py, zp), (qx, qy, zq) = pick, place
        hand = hand or SetDown(False, zq)

        def at(x, y, z, yw):
            return tool_target(mink, x, y, z, yw)

        def down(x, y, z, yw):
            return [(at(x, y, travel, yw), SPEED), (at(x, y, min(travel, z + NEAR), yw), SPEED), (at(x, y, z, yw), SLOW)]

        def twins(yaw, near):
            # a top-down grasp and its half-turn twin are equivalent: the one nearer the wrist's turn now first
            # (the other is usually the one that runs the wrist into its joint limit)
            return sorted((yaw, yaw + math.pi), key=lambda y: abs(math.remainder(y - near, 2 * math.pi)))

        rot = ik.tcp().rotation().as_matrix()
        fail = ("unreachable", "no grasp twin solves", 0.0)
        pick_run = None
        pick_yaws = [yaws[0] + math.pi] if hand.level else twins(yaws[0], math.atan2(float(rot[1, 1]), float(rot[0, 1])))
        for y1 in pick_yaws:
            moves = down(px, py, zp, y1) + [(at(px, py, min(travel, zp + NEAR), y1), SLOW), (at(px, py, travel, y1), SPEED)]
            pick_run, info = self._leg(n, arm, ik, moves, MOVE_NAMES[:5], ignore={s.object})
            if pick_run is not None:
                break
            fail = info if fail[0] == "unreachable" else fail  # a collision says more than an IK miss
        if pick_run is None:
            return StepMotion(False, travel, outcome=fail[0], why=f"{fail[1]} (carry {travel * 1000:.0f} mm up)",
                              ik_miss=fail[2])
        routed = ("transit",) if info else ()
        q0 = ik.cfg.q.copy()
        ik.cfg.update(pick_run.ends[-1])
        drive = self.drive_plan
        if drive is not None:
            # the drive while holding, the arm still at the lift's end: checked before anything runs, then the place
            # leg and the retreat planned and checked with the base (and the IK copy) where the drive leaves it
            from .base_sim import drive_hit

            why = drive_hit(self.ctl.w, self.ctl.checker, self.ctl.w.base, arm, pick_run.ends[-1][:7], drive,
                            held=held_at(y1), allowed=allowed, ignore={s.object})
            if why is not None:
                ik.cfg.update(q0)
                return StepMotion(False, travel, outcome="blocked", why=f"{why} (carry {travel * 1000:.0f} mm up)")
            self._base_at(ik, drive[-1])
        checker = self.ctl.checker
        over, low_fast, low, back_h = hand.heights(travel)
        try:
            if hand.level:
                # the tool held by its end swings down as the hand turns level: no tilt limit on this load (no cup to
                # pour out, a line contact along the pads holds it), the collision check still covers it; nor may it
                # touch the cup: it goes in 12 mm clear of the wall (into_cup)
                checker.held_cos, checker.held_desk = -1.0, True
                allowed = allowed - set(self.inside.get(s.object, ()))
            place_run, fail = None, ("unreachable", "no grasp twin solves", 0.0)
            for y2, pose in hand.options(mink, ik, qx, qy, twins(yaws[1], y1)):
                lv = [(pose(qx, qy, over), SPEED), (pose(qx, qy, low_fast), SPEED), (pose(qx, qy, low), SLOW)]
                place_run, info2 = self._leg(n, arm, ik, lv, MOVE_NAMES[5:8], held=held_at(y1), ignore={s.object},
                                             allowed=allowed)
                if place_run is not None:
                    break
                fail = info2 if fail[0] == "unreachable" else fail
            if place_run is None:
                return StepMotion(False, travel, outcome=fail[0], why=f"{fail[1]} ({hand.how(travel)})",
                                  ik_miss=fail[2])
            ik.cfg.update(place_run.ends[-1])
            # straight up clear of what it set down (a standing tool's top: level, the next move, a transit or the
            # move home planned with the tool standing in the cup, turns the hand top-down again; turned here,
            # checked against the tool where it lay before, the open fingers knocked it over in the cup)
            back = [(pose(qx, qy, back_h[0]), SLOW), (pose(qx, qy, back_h[1]), SPEED)]
            retreat = ik.dry_run(back, IK_LIMIT)
            hit = None if retreat.worst > IK_LIMIT else checker.first_hit(arm, retreat.joints, ignore={s.object})
        finally:
            ik.cfg.update(q0)
            checker.held_cos, checker.held_desk = HELD_COS, False
            if drive is not None:
                self._base_at(ik, drive[0])
        refused = _retreat_refused(travel, retreat, hit, " from the cup" if hand.level else "", hand.how(travel))
        if refused is not None:
            return refused
        routed += ("carry",) if info2 else ()
        up_p = min(travel, zp + NEAR)
        # an upright step's goals carry the level hand's orientation (x, y, z, closing yaw, then x, y, z, w)
        quat = _quaternion(back[0][0]) if hand.level else ()
        targets = ((px, py, travel, y1), (px, py, up_p, y1), (px, py, zp, y1), (px, py, up_p, y1), (px, py, travel, y1),
                   *((qx, qy, z, y2, *quat) for z in (over, low_fast, low, *back_h)))
        return StepMotion(True, travel, y1, y2, pick_run + place_run, retreat, routed, names=MOVE_NAMES,
                          targets=targets)

    def base_stops(self, s, pick, place, place_prof=None):
        """A mobile base's ``(pick stop, place stop)`` for step ``s`` (base_link poses): the plan's (its verdict's),
        else the planner's choice (:func:`deskorg.robot.mobile.choose_stops`) from the stop the last step left it at;
        ``None`` when no stop reaches the step's ends."""
        from .mobile import choose_stops, stops

        bases = stops(self.plan.current.desk, self.robot.base).bases
        if s.base is not None:  # the plan's (read back from a file, to the 6 decimals it writes)
            near = [min(range(len(bases)), key=lambda i, p=p: math.hypot(bases[i].x - p.x, bases[i].y - p.y)
                        + abs(math.remainder(bases[i].yaw - p.yaw, 2 * math.pi))) for p in s.base]
            self.stop = near[1]
            return bases[near[0]], bases[near[1]]
        ij = choose_stops(self.robot, self.plan.current.desk, pick, place, self.stop, place_prof=place_prof)
        if ij is None:
            return None
        self.stop = ij[1]
        return bases[ij[0]], bases[ij[1]]

    def _base_at(self, ik: "ArmIK", base) -> None:
        """The IK copy and the path checker with the base at ``base`` (the physical base stays where it is)."""
        from .base_sim import place_ik

        place_ik(ik, base)
        self.ctl.checker.base_at = (base.x, base.y, base.yaw)
        if base == self._base_now():
            self.ctl.checker.base_at = None

    def _base_now(self):
        from .base_sim import base_pose

        return base_pose(self.ctl.w.data, self.ctl.w.base)

    def _drive(self, arm: str, path) -> None:
        """Drive the base along ``path`` (already checked), the IK copy following; what the base touched is kept."""
        from .base_sim import drive, place_ik

        for name in drive(self.ctl, self.ctl.w.base, path, self.robot.base, CTRL_DT):
            if name not in self.base_touched:
                self.base_touched.append(name)
        place_ik(self.ctl.iks[arm], path[-1])

    def drive_to(self, arm: str, stop) -> str | None:
        """Drive the base (not holding anything) to ``stop``, the arm parked first; collision-checked before it
        runs.  Returns why it did not (``None``: it is there)."""
        from .base_sim import drive_hit, path_between

        now = self._base_now()
        if math.hypot(now.x - stop.x, now.y - stop.y) < 1e-6 and \
                abs(math.remainder(now.yaw - stop.yaw, 2 * math.pi)) < 1e-6:
            return None
        ctl = self.ctl
        why = ctl.home(arm, park=True)
        if why is not None:
            return f"driving to the next stop: {why}"
        path = path_between(self.plan.current.desk, self.robot.base, now, stop)
        why = drive_hit(ctl.w, ctl.checker, ctl.w.base, arm, ctl.iks[arm].park, path)
        if why is not None:
            return f"the planned drive collides: {why}"
        self._drive(arm, path)
        self.drives["before"] = path
        return None

    def support_of(self, oid: str, s) -> str | None:
        """What the step's object should rest on at its place: the innermost goal container (goal moves), else
        the desk (``None``)."""
        if s.kind != "goal" or not self.inside.get(oid):
            return None
        return min(self.inside[oid], key=lambda c: primitive(self.tgt[c]).length * primitive(self.tgt[c]).width)

    def run(self, n: int, s) -> StepOutcome:
        """Execute step ``n`` (1-based) ``s`` and say what happened (see the module docstring)."""
        o = self.state[s.object]
        placed = self.tgt[s.object].moved(s.place.x, s.place.y) if s.kind == "goal" else o.moved(s.place.x, s.place.y)
        self.plan_s = self.plan_cpu_s = None
        try:
            self.motion = None
            out = self._run(n, s, o, placed)
            out.plan_s, out.plan_cpu_s = self.plan_s, self.plan_cpu_s
            if self.motion is not None:
                out.routed = list(self.motion.routed)
                self.records[n]["outcome"] = out.outcome
            return out
        finally:
            self.state[s.object] = placed

    def _run(self, n, s, o, placed) -> StepOutcome:
        """Step ``n`` in four stages: choose (arm, grasp, what it may touch, the other arms parked), plan and
        check the whole motion, execute it (pick, carry, set-down, retreat), judge it."""
        job = self._begin(n, s, o, placed)
        if isinstance(job, StepOutcome):
            return job
        motion = self._plan(n, s, job)
        if not motion.ok:
            # not attempted: IK cannot follow the moves (the hand would be dragged through the desk), or every
            # carry height tried collides and no joint-space route goes around
            if motion.outcome == "unreachable":
                return StepOutcome(n, s.object, job.arm, "unreachable", ik_error_m=motion.ik_miss, detail=motion.why)
            return StepOutcome(n, s.object, job.arm, "blocked", detail="the planned path collides: " + motion.why,
                               problems=["blocked"])
        self.motion = motion
        if self.drive_plan is not None:
            self.drives["holding"] = self.drive_plan
        self.records[n] = motion_record(job.arm, motion, self.ctl.log, s.object, job.g, sorted(job.allowed),
                                        self.starts, self.drives)
        self.records[n]["base_start"] = self.base_start
        return self._execute(n, s, job, motion)

    def _begin(self, n, s, o, placed) -> "_Job | StepOutcome":
        """The step's arm (the planner's choice), grasp and the objects its moves may touch; the other arms
        parked.  A :class:`StepOutcome` when the step is not attempted."""
        ctl, robot, mink = self.ctl, self.robot, self.ctl.mink
        # the plan's grasp (its turn from the default top-down grasp: profiles.grasp_candidates)
        g = grasp_for(o, robot, s.grasp_turn, s.grasp_kind)
        gp = grasp_for(placed, robot, s.grasp_turn, s.grasp_kind)
        # the TCP's offset from the object's centre (a rim grasp's, over the cup's wall)
        ox, oy = tcp_xy(0.0, 0.0, g)
        qox, qoy = tcp_xy(0.0, 0.0, gp)
        zp = s.pick.z - height(o) / 2 + g.tcp_height
        zq = s.place.z - height(o) / 2 + g.tcp_height
        # the planner's choice (profiles.arm_for; a mobile base's stops, mobile.choose_stops), so that the verdict in
        # the plan is about the arm that moves from where it stands
        stops = None
        support = self.support_of(s.object, s)
        upright = self.upright_heights(s.object, support) if s.grasp_kind == "upright" else None
        place_tcp, place_prof = (s.place.x + qox, s.place.y + qoy, zq), robot
        if upright is not None:  # the level hand over the cup's centre (profiles.UPRIGHT_MAX_Z its reach)
            place_tcp, place_prof = (s.place.x, s.place.y, upright[0]), replace(robot, max_height=UPRIGHT_MAX_Z)
        if robot.base is not None:
            stops = self.base_stops(s, (s.pick.x + ox, s.pick.y + oy, zp), place_tcp, place_prof)
            arm = None if stops is None else robot.arms[0].name
        else:
            chosen = arm_for(robot, (s.pick.x + ox, s.pick.y + oy, zp), place_tcp, place_prof)
            arm = None if chosen is None else chosen.name
        bad = grasp_problem(o, robot, g)
        if bad is not None:  # what the hand cannot hold is its own outcome, reachable or not
            return StepOutcome(n, s.object, arm, bad.split(":")[0], detail=bad)
        if arm is None:
            return StepOutcome(n, s.object, None, "unreachable", detail="no arm reaches both ends" if robot.base is None
                               else "no base stop reaches its pick and its place")
        # what it stands on now (or holds) and what it goes IN are not neighbours it may not touch
        allowed = {k for k, v in self.state.items() if k != s.object and (is_in(o, v) or is_in(v, o))}
        allowed |= set(self.inside.get(s.object, ())) if s.kind == "goal" else set()
        out = self.start_step(n, s, arm, allowed)
        if out is not None:
            return out
        self.base_touched = []
        self.drives = {}  # this step's drives for the export: "before" (to the pick stop), "holding"
        if stops is not None:
            why = self.drive_to(arm, stops[0])
            if why is not None:
                return StepOutcome(n, s.object, arm, "blocked", detail=why, problems=["blocked"])
        ctl.parked[arm] = False
        dx, dy = self.rng.normal(0.0, self.pick_noise, 2) if self.pick_noise > 0 else (0.0, 0.0)
        px, py = s.pick.x + ox + dx, s.pick.y + oy + dy
        qx, qy = s.place.x + qox + dx, s.place.y + qoy + dy
        if upright is not None:
            qx, qy = self.into_cup(s.object, support, (s.place.x, s.place.y))
        # what the hand holds over the carry: the object at its pose relative to the grasp pose
        obj_now = ctl.w.body(s.object)

        def held_at(yw):
            tf = tool_target(mink, px, py, zp, yw)
            rot = tf.rotation().as_matrix()
            return (s.object, rot.T @ (obj_now.pos - tf.translation()), rot.T @ obj_now.rot)

        return _Job(arm, g, gp, (px, py, zp), (qx, qy, zq), support, allowed, held_at, height(o), stops, upright)

    def into_cup(self, oid: str, cup: str, goal: tuple[float, float]) -> tuple[float, float]:
        """Where an upright step lowers its tool: its goal spot, drawn in towards the axis of the cup as it stands in
        the world (a cup carried there by its rim lands within 2 cm of its goal) until the tool keeps UPRIGHT_WALL
        off the cup's inner wall; with something already standing in the cup, of that spot and the points of the
        circle the tool may reach, the one farthest from what stands there."""
        b = self.ctl.w.body(cup)
        tool = self.plan.current.objects[self.plan.current.ids.index(oid)]
        room = max(0.0, b.solid.half[0] - b.solid.wall - primitive(tool).width / 2 - UPRIGHT_WALL)
        cx, cy = float(b.pos[0]), float(b.pos[1])
        dx, dy = goal[0] - cx, goal[1] - cy
        off = math.hypot(dx, dy)
        k = 1.0 if off <= room else room / off
        spot = (cx + dx * k, cy + dy * k)
        # what already stands in the cup (a tool leaning on its rim): the spot, or one on the circle the tool may
        # reach, farthest from those
        there = [self.ctl.where(k2)[:2] for k2 in self.ctl.w.bid if k2 not in (oid, cup)
                 and math.hypot(*(self.ctl.where(k2)[:2] - b.pos[:2])) < b.solid.half[0]]
        if not there:
            return spot
        cands = [spot] + [(cx + room * math.cos(a), cy + room * math.sin(a)) for a in np.linspace(0, 2 * math.pi, 16,
                                                                                                   endpoint=False)]
        return max(cands, key=lambda p: min(math.hypot(p[0] - q[0], p[1] - q[1]) for q in there))

    def upright_heights(self, oid: str, cup: str | None) -> "tuple[float, float, float] | None":
        """An upright step's level TCP heights (:func:`~deskorg.robot.profiles.upright_heights`) over ``cup`` as it
        stands in the simulated world, what already stands in it included."""
        if cup is None:
            return None
        b = self.ctl.w.body(cup)
        floor = b.bottom + CUP_WALL
        r = b.solid.half[0]
        standing = [self.ctl.w.body(k).top for k in self.ctl.w.bid if k not in (oid, cup)
                    and math.hypot(*(self.ctl.where(k)[:2] - b.pos[:2])) < r]
        return upright_heights(self.plan.current.objects[self.plan.current.ids.index(oid)], b.top, floor,
                               max(standing, default=0.0))

    def start_step(self, n: int, s, arm: str, allowed) -> "StepOutcome | None":
        """Begin step ``n`` (``s``) with ``arm``: watch the neighbours (``allowed``: what its object may touch),
        keep every arm's joint targets (where its exported motion starts), park the other arms; a ``blocked``
        outcome when one of them cannot move off (also used by pushes, deskorg.robot.push_exec)."""
        ctl = self.ctl
        ctl.watch(s.object, allowed)
        ctl.log.clear()
        self.starts = {a: [float(v) for v in ctl.w.data.ctrl[ctl.w.act[a]]] for a in ctl.iks}
        #: a mobile base's pose as the step begins (where its arm's first moves are exported from)
        self.base_start = self._base_now() if self.robot.base is not None else None
        for other in ctl.iks:
            if other != arm and not ctl.parked[other]:
                why = ctl.home(other, park=True)
                if why is not None:
                    return StepOutcome(n, s.object, arm, "blocked", detail=f"the {other} arm is in the way and "
                                       f"cannot move off: {why}", problems=["blocked"])
        return None

    def _plan(self, n, s, job: "_Job") -> StepMotion:
        """The step's motion at the carry heights tried in turn: the plan's, then (when the plan raised it to
        clear the tallest object on the desk) the nominal one above the higher end, where a route goes around what
        it would not clear.  The first that plans, else the last refusal; its planning time in ``plan_s``."""
        g, (px, py, zp), (qx, qy, zq) = job.g, job.pick, job.place
        # carry height: the object's bottom lifted by the plan's approach height above the higher end, plus
        # CARRY_MARGIN for what the plan does not model (servo lag, a swinging load, the arm's own links)
        base_travel = max(s.pick.z, s.place.z) - job.height / 2 + s.approach + g.tcp_height + CARRY_MARGIN
        nominal = max(s.pick.z, s.place.z) - job.height / 2 + min(s.approach, APPROACH_HEIGHT) + g.tcp_height \
            + CARRY_MARGIN
        travels = [base_travel] + ([nominal] if nominal < base_travel - 0.01 else [])
        ik = self.ctl.iks[job.arm]
        self.drive_plan = None
        if job.stops is not None and job.stops[0] != job.stops[1]:
            from .base_sim import path_between

            self.drive_plan = path_between(self.plan.current.desk, self.robot.base, *job.stops)
        t_plan, c_plan = time.perf_counter(), time.thread_time()  # this thread's: not the renderer's meanwhile
        motion = None
        for travel in travels:
            motion = self.plan_motion(n, job.arm, s, ik, travel, (px, py, zp), (qx, qy, zq + 0.002),
                                      (g.axis_yaw, job.gp.axis_yaw), job.held_at, job.allowed, job.hand)
            if motion.ok:
                break
        self.plan_s = time.perf_counter() - t_plan
        self.plan_cpu_s = time.thread_time() - c_plan
        assert motion is not None
        return motion

    def _execute(self, n, s, job: "_Job", motion: StepMotion) -> StepOutcome:
        """Play the checked motion: down to the grasp, squeeze, lift, carry, set down, let go, retreat; then judge."""
        ctl, arm, g = self.ctl, job.arm, job.g
        (px, py, zp), (qx, qy, _) = job.pick, job.place
        travel, yaw, yaw_place, planned, retreat = (motion.travel, motion.yaw, motion.yaw_place, motion.run,
                                                    motion.retreat)
        ik_err = ctl.go(arm, (px, py, travel), yaw, SPEED, settle=False, planned=planned)
        ctl.fingers(arm, g.opening, OPEN_TIME)
        # fast down to just above the object, slow for the last stretch
        ctl.go(arm, (px, py, min(travel, zp + NEAR)), yaw, SPEED, planned=planned)
        ik_err = max(ik_err, ctl.go(arm, (px, py, zp), yaw, SLOW, planned=planned))
        if ik_err > IK_LIMIT:
            ctl.go(arm, (px, py, travel), yaw, SPEED)
            return StepOutcome(n, s.object, arm, "unreachable", ik_error_m=ik_err,
                               detail=f"IK misses the grasp by {ik_err * 1000:.1f} mm")
        tracking = float(np.linalg.norm(ctl.tcp(arm) - np.array([px, py, zp])))
        ctl.squeeze(arm, g.force)  # this grasp's squeeze (see grasp_for)
        ctl.fingers(arm, 0.0, CLOSE_TIME)
        gap = ctl.gap(arm)
        rel0 = ctl.in_hand(arm, s.object)
        z_before = ctl.where(s.object)[2]
        ctl.go(arm, (px, py, min(travel, zp + NEAR)), yaw, SLOW, settle=False, planned=planned)
        ctl.go(arm, (px, py, travel), yaw, SPEED, settle=False, planned=planned)
        lifted = ctl.where(s.object)[2] - z_before
        problems: list[tuple[str, str]] = []
        slip = None
        if gap < 0.003 or lifted < 0.5 * (travel - zp):
            problems.append(("missed", f"fingers closed to {gap * 1000:.1f} mm on a {g.width * 1000:.0f} mm grasp; "
                                       f"lifted {lifted * 1000:.0f} of {(travel - zp) * 1000:.0f} mm"))
        else:
            if self.drive_plan is not None:  # drive while holding, the arm still (checked with the motion)
                self._drive(arm, self.drive_plan)
            # top-down, or an upright step's level hand over the cup lowering the tool into it (SetDown)
            over, down, low, back = job.hand.heights(travel)
            ctl.go(arm, (qx, qy, over), yaw_place, SPEED, settle=False, planned=planned)
            ctl.go(arm, (qx, qy, down), yaw_place, SPEED, planned=planned)
            # slip is the load's shift in the hand over the carry, measured before the set-down, where the
            # desk pushing the object up into the fingers is not slip (a bad set-down shows in the final error)
            slip = float(np.linalg.norm(ctl.in_hand(arm, s.object) - rel0))
            ik_err = max(ik_err, ctl.go(arm, (qx, qy, low), yaw_place, SLOW, planned=planned))
            if slip > 0.05:
                problems.append(("dropped", f"shifted {slip * 1000:.0f} mm in the hand on the way"))
            elif slip > SLIP_LIMIT:
                problems.append(("slipped", f"shifted {slip * 1000:.1f} mm in the hand over the carry "
                                            f"(limit {SLIP_LIMIT * 1000:g} mm)"))
        ctl.fingers(arm, g.opening, OPEN_TIME)
        if not any(c == "missed" for c, _ in problems):
            # the planned retreat, checked with the rest before the step began (a missed grasp is already up)
            for z_back, v in zip(back, (SLOW, SPEED)):
                ctl.go(arm, (qx, qy, z_back), yaw_place, v, settle=False, planned=retreat)
        ctl.physics(STEP_SETTLE)
        return self._judge(n, s, job, problems, slip, ik_err, tracking)

    def _judge(self, n, s, job: "_Job", problems: list[tuple[str, str]], slip: float | None, ik_err: float,
               tracking: float) -> StepOutcome:
        """The step's verdict once the desk has settled: the problems seen on the way, the 3-D verdict on the
        set-down, the neighbours over the whole move; the first in :data:`OUTCOMES` order names it."""
        ctl = self.ctl
        final = ctl.where(s.object)
        err = math.hypot(final[0] - s.place.x, final[1] - s.place.y)
        if not any(c in ("missed", "dropped") for c, _ in problems):
            # the 3-D verdict on the set-down: where, how high, how tilted, what holds it up
            sup = None if job.support is None else ctl.w.body(job.support)
            problems += rest_problems(ctl.w.body(s.object), (s.place.x, s.place.y), sup, job.support or "desk",
                                      limit=PLACE_LIMIT)
        if ik_err > IK_LIMIT:
            problems.append(("unreachable", f"IK misses the place by {ik_err * 1000:.1f} mm"))
        if self.base_touched:  # MuJoCo's contacts of the base's own box on the way
            problems.append(("touched", "the base touched " + ", ".join(self.base_touched)))
        # the neighbours, judged over the whole move (not only where they ended)
        moved = ctl.displaced
        knocked = {k: v for k, v in moved.items() if v > KNOCK_LIMIT}
        if knocked:
            problems.append(("knocked", "moved " + ", ".join(
                f"{k} {v * 1000:.1f} mm" + (f" (touched by {ctl.hits[k]})" if k in ctl.hits else "")
                for k, v in sorted(knocked.items())) + f" (limit {KNOCK_LIMIT * 1000:g} mm)"))
        touched = {k: v for k, v in ctl.hits.items() if k not in knocked}
        if touched:
            problems.append(("touched", "; ".join(f"{k} touched by {v} (moved {moved.get(k, 0.0) * 1000:.1f} mm)"
                                                  for k, v in sorted(touched.items()))))
        problems.sort(key=lambda p: OUTCOMES.index(p[0]))
        result = problems[0][0] if problems else "ok"
        detail = "; ".join(f"{c}: {t}" for c, t in problems)
        return StepOutcome(n, s.object, job.arm, result, slip, err, knocked, ik_err, detail, tracking,
                           [c for c, _ in problems])


def _retreat_refused(travel: float, retreat: DryRun, hit, where: str, how: str) -> "StepMotion | None":
    """The refusal of a step whose retreat IK cannot follow or whose retreat ``hit`` something (``None``: neither)."""
    if retreat.worst > IK_LIMIT:
        return StepMotion(False, travel, outcome="unreachable", ik_miss=retreat.worst,
                          why=f"IK cannot follow the retreat{where}: misses by {retreat.worst * 1000:.1f} mm")
    if hit is not None:
        return StepMotion(False, travel, outcome="blocked", why=f"on the {MOVE_NAMES[8 + hit[0]]}, {hit[1]} ({how})")
    return None


@dataclass(frozen=True)
class _Job:
    """What a step's motion is planned and executed from (:meth:`StepExecutor._begin`): the arm, the grasp at
    the pick and at the place, the TCP at each (x, y, z; the pick noise applied), what the object rests on at the
    place (``None``: the desk), the objects it may touch, its pose in the hand (``held_at(yaw)``), its height."""

    arm: str
    g: Grasp
    gp: Grasp
    pick: tuple[float, float, float]
    place: tuple[float, float, float]
    support: str | None
    allowed: set
    held_at: Callable
    height: float
    #: a mobile base: where it stands for the pick and for the place (base_link poses; equal: no drive while holding)
    stops: tuple | None = None
    #: an upright step (a writing tool stood in its cup): the level TCP's over, release and out heights
    upright: "tuple[float, float, float] | None" = None

    @property
    def hand(self) -> "SetDown":
        """How the hand sets the object down (:class:`SetDown`): top-down at the place's TCP height (2 mm above
        its rest), or level over the cup."""
        if self.upright is None:
            return SetDown(False, self.place[2] + 0.002)
        return SetDown(True, self.place[2] + 0.002, *self.upright)


@dataclass(frozen=True)
class SetDown:
    """How the hand sets a step's object down, one description for the planner (:meth:`StepExecutor.plan_motion`)
    and the executor alike, for either grasp kind.  ``level`` false: top-down at the place grasp's closing yaw
    (either twin), from the carry height straight down to ``zq`` and back up to it.  ``level`` (an upright step, a
    writing tool stood IN its cup, :func:`~deskorg.robot.profiles.upright_heights`): the hand turned level over the
    cup, its z across the reach of the arm where it then stands, so that the tool held by its end hangs straight
    down; over the cup at ``over``, down to ``release``, back up to ``out``, level."""

    level: bool
    zq: float
    over: float = 0.0
    release: float = 0.0
    out: float = 0.0

    def heights(self, travel: float) -> tuple[float, float, float, tuple[float, float]]:
        """``(over, fast, low, (back slow, back fast))``: the TCP's heights where the carry ends, the fast stretch
        down ends, the set-down (or release) and the retreat's two."""
        if not self.level:
            return travel, min(travel, self.zq + NEAR), self.zq, (self.zq + NEAR, travel)
        return self.over, self.release + NEAR, self.release, (self.release + NEAR, self.out)

    def options(self, mink, ik: "ArmIK", x: float, y: float, yaws) -> list:
        """The hand's orientations at the place, tried in turn: ``(closing yaw, pose(x, y, z))``: top-down, each of
        ``yaws`` (the place grasp's twins); level, the one pointing across the reach of ``ik``'s arm where it
        stands now (mink solves it over the whole ring there), its closing yaw the top-down one it turns back to."""
        from .ik import tool_level

        if not self.level:
            return [(yw, lambda px, py, z, yw=yw: tool_target(mink, px, py, z, yw)) for yw in yaws]
        bx, by = float(ik.model.body_pos[1][0]), float(ik.model.body_pos[1][1])
        level = math.atan2(y - by, x - bx) + math.pi / 2
        return [(level - math.pi / 2, lambda px, py, z: tool_level(mink, px, py, z, level))]

    def how(self, travel: float) -> str:
        return "standing it upright" if self.level else f"carry {travel * 1000:.0f} mm up"


def _quaternion(tf) -> tuple[float, float, float, float]:
    """An SE3's orientation ``(x, y, z, w)``."""
    w, x, y, z = (float(v) for v in tf.rotation().wxyz)
    return (x, y, z, w)


def motion_record(arm: str, m: StepMotion, homes, oid: str, g, allowed, starts=None, drives=None) -> dict:
    """A step's validated motion as the simulator runs it, in the desk frame, for export
    (:func:`deskorg.robot.planfile.plan_to_dict`): ``segments`` in order, each a joint move (``type`` ``joint``:
    joint targets per control tick, routed or a joint-space move home), a straight tool move (``linear``: the same,
    plus its TCP goal ``(x, y, z, closing yaw)``), a gripper command, or an event on the object (``allow_touch``
    before the hand goes down beside it, ``attach`` once grasped, ``detach`` once let go, ``restore_touch`` after the
    retreat); ``starts``: each arm's joint targets as the step began (where its first move starts); ``drives``: a
    mobile base's drives (``"before"``: to the pick's stop, the arm parked, after the moves home; ``"holding"``:
    to the place's stop, after the lift), each a ``base`` segment with the stops it drives through (``path``:
    base_link poses in the desk frame)."""
    assert m.run is not None and m.retreat is not None
    segs: list[dict] = [{"name": name, "type": "joint", "arm": a, "routed": routed, "ticks": list(ticks)}
                        for a, name, routed, ticks in homes]
    moves = list(zip(m.names, m.targets, m.run.joints + m.retreat.joints))

    def move(i):
        name, goal, ticks = moves[i]
        routed = (name == "transit" and "transit" in m.routed) or (name == "carry" and "carry" in m.routed)
        return {"name": name, "type": "joint" if routed else "linear", "arm": arm, "routed": routed,
                "ticks": list(ticks), "goal": goal}

    touch = {"objects": [oid] + [k for k in allowed if k != oid], "arm": arm}
    drives = drives or {}

    def drive(name, key):
        path = drives.get(key)
        return [] if path is None else [{"name": name, "type": "base", "arm": arm, "path": list(path)}]

    segs += drive("drive", "before")
    segs += [move(0), {"name": "open", "type": "gripper", "arm": arm, "width": g.opening},
             {"name": "allow_touch", "type": "allow_touch", **touch}, move(1), move(2),
             {"name": "grasp", "type": "gripper", "arm": arm, "width": g.width, "force": g.force},
             {"name": "attach", "type": "attach", "arm": arm, "object": oid},
             move(3), move(4), *drive("drive while holding", "holding"), move(5), move(6), move(7),
             {"name": "open", "type": "gripper", "arm": arm, "width": g.opening},
             {"name": "detach", "type": "detach", "arm": arm, "object": oid}, move(8), move(9),
             {"name": "restore_touch", "type": "restore_touch", **touch}]
    return {"arm": arm, "carry_tcp_z": m.travel, "routed": list(m.routed), "segments": segs,
            "starts": dict(starts or {})}

