"""A push step (:mod:`deskorg.robot.push`) executed by the simulated arm and judged like any step.

Per leg: the base drives to the leg's stop (a mobile robot; the arm parked), the arm moves over the leg's approach
point at the carry height, the fingers open to the leg's opening and hold it with the hand's full force, the hand goes
straight down behind the object, pushes it straight along the leg, backs off and lifts.  Every leg's motion is
planned and collision-checked before it runs (:meth:`~deskorg.robot.steps.StepExecutor._leg`, the pushed object the
one thing the fingers may touch).  The object moves only by the fingers' contact; once the desk has settled it is
judged by the same 3-D check as a set-down (:func:`~deskorg.robot.judge.rest_problems`: where, how high, how tilted),
plus how far it turned about the vertical (a push does not mean to turn it: over :data:`TURN_LIMIT` is
``misplaced``), and its neighbours over the whole move (``knocked``, ``touched``).
"""

from __future__ import annotations

import math
import time

from .ik import CARRY_MARGIN, IK_LIMIT, tool_target
from .judge import TURN_LIMIT, body_yaw, rest_problems, turn_deg
from .steps import (
    KNOCK_LIMIT,
    NEAR,
    OPEN_TIME,
    OUTCOMES,
    PLACE_LIMIT,
    SLOW,
    SPEED,
    STEP_SETTLE,
    StepExecutor,
    StepOutcome,
)

__all__ = ["PUSH_SPEED", "TURN_LIMIT", "push_record", "run_push", "turn_deg"]

#: the tool's speed (m/s) while pushing: slow, so the push stays quasi-static (friction, not momentum, moves it)
PUSH_SPEED = 0.05
#: the moves of one push leg, by name
LEG_NAMES = ("transit", "descent", "touch down", "push", "back off", "lift")


def run_push(ex: StepExecutor, n: int, s) -> StepOutcome:
    """Execute push step ``n`` (1-based) ``s`` with ``ex`` (which keeps the planner's view of the desk: the object
    is where the step's place says once it has run, as after a pick-and-place) and judge it."""
    try:
        out = _run_push(ex, n, s)
        if n in ex.records:
            ex.records[n]["outcome"] = out.outcome
        return out
    finally:
        ex.state[s.object] = ex.state[s.object].moved(s.place.x, s.place.y)


def _run_push(ex: StepExecutor, n: int, s) -> StepOutcome:
    ctl, robot, mink = ex.ctl, ex.robot, ex.ctl.mink
    arm = s.push[0].arm
    out = ex.start_step(n, s, arm, ())  # it stands on the desk with nothing in or on it: it may touch nothing
    if out is not None:
        return out
    ex.base_touched = []
    ik = ctl.iks[arm]
    o = ex.state[s.object]
    # over everything on the desk, as a carry: the plan's approach height above the push height, plus the margin
    z_push = s.push[0].approach[2]
    travel = z_push + s.approach + CARRY_MARGIN
    yaw0 = body_yaw(ctl.w.body(s.object).rot)
    plan_s = plan_cpu = 0.0
    legs_rec = []
    ik_err = 0.0
    for k, leg in enumerate(s.push):
        ex.drives = {}  # this leg's drive to its stop, for the export
        if leg.base is not None:
            why = ex.drive_to(arm, leg.base)
            if why is not None:
                return StepOutcome(n, s.object, arm, "blocked", detail=f"push leg {k + 1}: {why}",
                                   problems=["blocked"], plan_s=plan_s, plan_cpu_s=plan_cpu)
        ctl.parked[arm] = False
        (ax, ay, az), (ex_, ey, ez), (bx, by, bz) = leg.approach, leg.tcp_end, leg.retreat
        rot = ik.tcp().rotation().as_matrix()
        near = math.atan2(float(rot[1, 1]), float(rot[0, 1]))
        t0, c0 = time.perf_counter(), time.thread_time()  # the planning thread's CPU, as steps.plan_cpu_s
        run = None
        why = ("unreachable", "no grasp twin solves", 0.0)
        for yw in sorted((leg.axis_yaw, leg.axis_yaw + math.pi), key=lambda y: abs(math.remainder(y - near, 2 * math.pi))):
            at = lambda x, y, z, yw=yw: tool_target(mink, x, y, z, yw)  # noqa: E731
            moves = [(at(ax, ay, travel), SPEED), (at(ax, ay, min(travel, az + NEAR)), SPEED), (at(ax, ay, az), SLOW),
                     (at(ex_, ey, ez), PUSH_SPEED), (at(bx, by, bz), SLOW), (at(bx, by, travel), SPEED)]
            run, info = ex._leg(n, arm, ik, moves, LEG_NAMES, ignore={s.object})
            if run is not None:
                break
            why = info if why[0] == "unreachable" else why
        plan_s += time.perf_counter() - t0
        plan_cpu += time.thread_time() - c0
        if run is None:
            return StepOutcome(n, s.object, arm, why[0], ik_error_m=why[2],
                               detail=f"push leg {k + 1}: {why[1]}", problems=[why[0]], plan_s=plan_s,
                               plan_cpu_s=plan_cpu)
        targets = [(ax, ay, travel, yw), (ax, ay, min(travel, az + NEAR), yw), (ax, ay, az, yw), (ex_, ey, ez, yw),
                   (bx, by, bz, yw), (bx, by, travel, yw)]
        # the moves as planned (playing them back below consumes the dry run)
        legs_rec.append((list(ctl.log), [list(j) for j in run.joints], targets, info, leg, ex.drives.get("before")))
        ctl.log.clear()
        ctl.squeeze(arm, robot.force)  # the fingers hold their opening against the push
        ik_err = max(ik_err, ctl.go(arm, (ax, ay, travel), yw, SPEED, settle=False, planned=run))
        ctl.fingers(arm, leg.opening, OPEN_TIME)
        ctl.go(arm, (ax, ay, min(travel, az + NEAR)), yw, SPEED, planned=run)
        ik_err = max(ik_err, ctl.go(arm, (ax, ay, az), yw, SLOW, planned=run))
        ik_err = max(ik_err, ctl.go(arm, (ex_, ey, ez), yw, PUSH_SPEED, planned=run))
        ctl.go(arm, (bx, by, bz), yw, SLOW, settle=False, planned=run)
        ctl.go(arm, (bx, by, travel), yw, SPEED, settle=False, planned=run)
    ctl.physics(STEP_SETTLE)
    ex.records[n] = push_record(arm, legs_rec, s.object, travel, ex.starts)
    ex.records[n]["base_start"] = ex.base_start
    body = ctl.w.body(s.object)
    problems = rest_problems(body, (s.place.x, s.place.y), None, "desk", limit=PLACE_LIMIT)
    turned = turn_deg(o, yaw0, body_yaw(body.rot))
    if turned > TURN_LIMIT:
        problems.append(("misplaced", f"turned {turned:.0f} deg about the vertical (limit {TURN_LIMIT:g})"))
    if ik_err > IK_LIMIT:
        problems.append(("unreachable", f"IK misses the push by {ik_err * 1000:.1f} mm"))
    if ex.base_touched:
        problems.append(("touched", "the base touched " + ", ".join(ex.base_touched)))
    moved = ctl.displaced
    knocked = {k: v for k, v in moved.items() if v > KNOCK_LIMIT}
    if knocked:
        problems.append(("knocked", "moved " + ", ".join(f"{k} {v * 1000:.1f} mm" for k, v in sorted(knocked.items()))
                         + f" (limit {KNOCK_LIMIT * 1000:g} mm)"))
    touched = {k: v for k, v in ctl.hits.items() if k not in knocked}
    if touched:
        problems.append(("touched", "; ".join(f"{k} touched by {v}" for k, v in sorted(touched.items()))))
    problems.sort(key=lambda p: OUTCOMES.index(p[0]))
    err = math.hypot(float(body.pos[0]) - s.place.x, float(body.pos[1]) - s.place.y)
    result = problems[0][0] if problems else "ok"
    return StepOutcome(n, s.object, arm, result, None, err, knocked, ik_err, "; ".join(f"{c}: {t}" for c, t in problems),
                       None, [c for c, _ in problems], plan_s, plan_cpu,
                       [f"push leg {i + 1} transit" for i, r in enumerate(legs_rec) if r[3]])


def push_record(arm: str, legs, oid: str, travel: float, starts) -> dict:
    """A push step's validated motion for export, as :func:`~deskorg.robot.steps.motion_record` gives a
    pick-and-place's (the same segment types): per leg, the joint-space moves home that ran before it (a drive's
    parking), the transit (``joint`` when routed), the fingers opened to the leg's opening, ``allow_touch`` of the
    pushed object, the straight moves down, along the push, back and up, ``restore_touch``; no attach or detach
    (the hand never holds it).  A mobile base's drive to a leg's stop (after the moves home that parked the arm,
    before the transit) is a ``base`` segment, as a pick-and-place's."""
    segs: list[dict] = []
    for homes, joints, targets, routed, leg, drive in legs:
        segs += [{"name": name, "type": "joint", "arm": a, "routed": r, "ticks": list(ticks)}
                 for a, name, r, ticks in homes]
        if drive is not None:
            segs.append({"name": "drive", "type": "base", "arm": arm, "path": list(drive)})
        for i, (name, goal, ticks) in enumerate(zip(LEG_NAMES, targets, joints)):
            joint = i == 0 and bool(routed)
            segs.append({"name": name, "type": "joint" if joint else "linear", "arm": arm, "routed": joint,
                         "ticks": list(ticks), "goal": goal})
            if i == 0:
                segs += [{"name": "open", "type": "gripper", "arm": arm, "width": leg.opening},
                         {"name": "allow_touch", "type": "allow_touch", "objects": [oid], "arm": arm}]
        segs.append({"name": "restore_touch", "type": "restore_touch", "objects": [oid], "arm": arm})
    return {"arm": arm, "carry_tcp_z": travel, "routed": [f"leg {i + 1} transit" for i, r in enumerate(legs) if r[3]],
            "segments": segs, "starts": dict(starts or {})}
