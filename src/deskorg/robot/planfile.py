"""The plan file (``docs/plan.md``, schema ``docs/plan.schema.json``): write a :class:`Plan`, read one back.

Version 2 is additive over version 1: every v1 key is still written with its v1
meaning, and beside them come ROS/MoveIt-ready records (TF frame names, poses as
``{frame_id, position, orientation}``, tool-centre grasp and place poses,
approach/retreat vectors, gripper openings, supports, collision primitives and,
with a robot, each step's feasibility verdict).  Version 3 is additive over 2:
object pose records carry the object's orientation, collision yaws are in the
file's frame, the desk is a collision object, a valid TF tree for any number of
arms, and each grasp states the wrist's turn between pick and place and the
Franka Grasp action's speed and tolerances.  The reader accepts versions 1-3
and validates a file whole, replaying every step, before anything uses it.

YAML is read with a safe loader that keeps dates as text and refuses aliases
(``*name``), so a small file cannot expand into a huge one.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ..core.annotation import is_in
from ..core.files import atomic_write_text
from ..core.geometry import bounds, centre
from ..core.reading import load_json, read_text
from ..core.scenefile import Problem, SceneFileError, parse_scenes, scene_to_dict
from .planner import (
    TOLERANCE,
    Plan,
    PlanError,
    PlanStep,
    goal_containers,
    goal_problems,
    height,
    mass,
    resting_heights,
    step_problems,
)
from .poses import (
    DESK_FRAME,
    Pose,
    base_to_desk,
    desk_to_base,
    matrix_quaternion,
    pose_record,
    quat_mul,
    tool_down_quaternion,
    wrap_angle,
    yaw_quaternion,
)
from .profiles import MOUNT_OFFSET, grasp_for, primitive, robot_profile, tcp_xy

PLAN_FORMAT = "deskorg-plan"
PLAN_VERSION = 3
READ_VERSIONS = (1, 2, 3)
#: a step's kinds: to its goal, set aside on a buffer spot, set down on a hand-over spot for the other arm
STEP_KINDS = ("goal", "buffer", "handover", "stage")
#: the kinds of step a push may be (deskorg.robot.push: to the goal, a buffer spot or a stage spot)
PUSH_KINDS = ("goal", "buffer", "stage")
#: the desk slab's thickness (m) in its collision object
DESK_THICKNESS = 0.03
#: the Franka Grasp action's closing speed (m/s) and its width tolerances (m) either way
GRASP_SPEED = 0.1
GRASP_EPSILON = 0.005
#: the largest plan file read (bytes): far above any desk's plan, far below what hurts
MAX_BYTES = 20_000_000

__all__ = ["PLAN_FORMAT", "PLAN_VERSION", "dumps_plan", "plan_from_dict", "plan_to_dict", "read_plan", "write_plan"]


def _show(v: Any) -> str:
    """A value as it appeared, for messages (never raises)."""
    try:
        return json.dumps(v, default=str)[:80]
    except (TypeError, ValueError):
        return repr(v)[:80]


# --- writing --------------------------------------------------------------------------------

class _Frame:
    """Maps desk-frame poses into the frame the file is written in (the desk's, or a robot base's)."""

    def __init__(self, plan: Plan):
        self.desk_pose = plan.desk_pose
        if plan.desk_pose is None:
            self.frame_id = DESK_FRAME
        elif plan.robot is not None:
            self.frame_id = plan.robot.arms[0].frame_id
        else:
            self.frame_id = "base"
        self.q = yaw_quaternion(plan.desk_pose.yaw) if plan.desk_pose is not None else (0.0, 0.0, 0.0, 1.0)
        self.yaw = plan.desk_pose.yaw if plan.desk_pose is not None else 0.0

    def pose(self, p: Pose) -> Pose:
        return desk_to_base(p, self.desk_pose) if self.desk_pose is not None else p

    def v1(self, p: Pose) -> dict[str, float]:
        return self.pose(p).to_dict()

    def record(self, p: Pose, orientation=None) -> dict:
        """A desk-frame pose as a pose record in the file's frame; ``orientation`` (desk frame) overrides yaw."""
        q = yaw_quaternion(p.yaw) if orientation is None else orientation
        return pose_record(self.pose(p), self.frame_id, quat_mul(self.q, q))

    def vector(self, v: tuple[float, float, float]) -> list[float]:
        if self.desk_pose is None:
            return [round(c, 9) for c in v]
        c, s = math.cos(self.desk_pose.yaw), math.sin(self.desk_pose.yaw)
        return [round(c * v[0] - s * v[1], 9), round(s * v[0] + c * v[1], 9), round(v[2], 9)]


def _collision(o, at: Pose, fr: _Frame) -> dict:
    p = primitive(o)
    q = yaw_quaternion(p.yaw)
    if p.type == "cylinder" and p.axis == "x":  # lying: the cylinder's z axis turned onto the long side
        q = quat_mul(q, (0.0, math.sin(math.pi / 4), 0.0, math.cos(math.pi / 4)))
    dx, dy = p.x - centre(o)[0], p.y - centre(o)[1]
    # v3: the yaw in the file's frame, as the pose is (v2 wrote the desk frame's yaw beside base-frame poses)
    return {"type": p.type, "dimensions": [round(v, 6) for v in p.dimensions], "axis": p.axis,
            "yaw": round(wrap_angle(p.yaw + fr.yaw), 6), "hollow": p.hollow,
            "pose": fr.record(Pose(at.x + dx, at.y + dy, at.z), q)}


def _orientation(o) -> tuple[float, float, float, float]:
    """The object's orientation (desk frame): its footprint rectangle's yaw about z."""
    return yaw_quaternion(primitive(o).yaw)


def _tf_tree(plan: Plan, fr: _Frame) -> list[dict]:
    """The static transforms that place the desk and every arm base in one tree (tf2 allows one parent per
    frame): the first arm's base is the root and the desk its child; every other arm's base a child of the desk.
    Without a robot: the base given by ``--desk-pose`` as the desk's parent, else nothing."""
    if plan.robot is not None and plan.robot.base is not None:
        # a mobile robot: the desk is the root (the base localises in it); base_link -> panda_link0 is the fixed mount,
        # desk -> base_link moves (each step's ``base`` gives it; here where the base starts)
        from .mobile import ARM_MOUNT, base_for_arm

        arm = plan.robot.arms[0]
        return [{"parent": DESK_FRAME, "child": plan.robot.base.frame_id,
                 "pose": pose_record(base_for_arm(arm.base), DESK_FRAME), "static": False},
                {"parent": plan.robot.base.frame_id, "child": arm.frame_id,
                 "pose": pose_record(Pose(ARM_MOUNT, 0.0, 0.0, 0.0), plan.robot.base.frame_id), "static": True}]
    if plan.robot is not None:
        first, *others = plan.robot.arms
        edges = [{"parent": first.frame_id, "child": DESK_FRAME,
                  "pose": pose_record(base_to_desk(Pose(0, 0, 0, 0), first.base), first.frame_id)}]
        edges += [{"parent": DESK_FRAME, "child": a.frame_id, "pose": pose_record(a.base, DESK_FRAME)}
                  for a in others]
        return edges
    if plan.desk_pose is not None:
        return [{"parent": fr.frame_id, "child": DESK_FRAME, "pose": pose_record(plan.desk_pose, fr.frame_id)}]
    return []


def _support(oid: str, o, where: Pose, scene_objs: Mapping, z: Mapping[str, float]) -> str:
    """The id of the object ``oid`` rests on at ``where`` (the top it stands on), else ``"desk"``."""
    bottom = where.z - height(o) / 2
    for k, b in scene_objs.items():
        if k != oid and abs(z[k] + height(b) / 2 - bottom) < 1e-6:
            if is_in(o.moved(where.x, where.y), b):
                return k
    return "desk"


def tcp_in_desk(base: Pose, q_real) -> tuple[Pose, tuple[float, float, float, float]]:
    """Where the real Panda standing at ``base`` (desk frame) puts ``panda_hand_tcp`` at joint positions
    ``q_real`` (:func:`deskorg.robot.franka.fk`): its position (desk frame) and orientation ``(x, y, z, w)``."""
    from . import franka

    t = franka.fk(q_real)
    c, s = math.cos(base.yaw), math.sin(base.yaw)
    rz = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
    p = [sum(rz[i][k] * float(t[k, 3]) for k in range(3)) for i in range(3)]
    r = [[sum(rz[i][k] * float(t[k, j]) for k in range(3)) for j in range(3)] for i in range(3)]
    return Pose(base.x + p[0], base.y + p[1], base.z + p[2]), matrix_quaternion(r)


def _upright_release(plan: Plan, s) -> tuple[Pose, tuple[float, float, float, float]]:
    """An upright step's release pose (desk frame): the level TCP over the tool's goal at the release height, its z
    axis across the reach of the arm where it stands for the place (deskorg.robot.steps' plan_motion, the tool then
    hanging straight down below the fingers, the TCP's x up), and its orientation ``(x, y, z, w)``."""
    from .mobile import arm_pose

    assert plan.robot is not None and s.check is not None and s.check.release is not None
    arm = next(a for a in plan.robot.arms if a.name == s.check.arm).base
    if s.check.base is not None:
        arm = arm_pose(s.check.base[1])
    a = math.atan2(s.place.y - arm.y, s.place.x - arm.x) + math.pi / 2
    z = np.array([math.cos(a), math.sin(a), 0.0])
    x = np.array([0.0, 0.0, 1.0])
    rot = np.stack([x, np.cross(z, x), z], axis=1)
    return Pose(s.place.x, s.place.y, s.check.release), matrix_quaternion(rot.tolist())


def _base_drive(path, prof, fr: "_Frame") -> dict[str, Any]:
    """A mobile base's drive along ``path`` (base_link poses, desk frame) as the simulator drives it
    (:func:`deskorg.robot.mobile.segment_time`: each stretch rest to rest within the base's speed, acceleration, turn
    rate and turn acceleration), sampled every EXPORT_DT s and at each stop: ``base_points`` with
    ``time_from_start``, ``pose`` (``[x, y, yaw]`` of base_link in the file's frame) and ``velocity``
    (``[vx, vy, yaw rate]`` along the file frame's axes, not base_link's: central differences, zero at the stops)."""
    from .mobile import along, segment_fraction, segment_time
    from .timing import EXPORT_DT

    mb = prof.base
    t0, times, poses = 0.0, [0.0], [path[0]]
    for a, b in zip(path, path[1:]):
        total = segment_time(mb, a, b)
        n = max(1, int(math.ceil(total / EXPORT_DT - 1e-9)))
        for k in range(1, n + 1):
            t = total * k / n
            times.append(t0 + t)
            poses.append(along(a, b, segment_fraction(mb, a, b, t)))
        t0 += total
    xyz = [fr.pose(p) for p in poses]
    q = np.array([[p.x, p.y, p.yaw] for p in xyz])
    q[:, 2] = np.unwrap(q[:, 2])
    t = np.array(times)
    v = np.zeros_like(q)
    if len(q) > 2:
        v[1:-1] = (q[2:] - q[:-2]) / (t[2:] - t[:-2])[:, None]
    stops = {round(x, 9) for x in np.cumsum([0.0] + [segment_time(mb, a, b) for a, b in zip(path, path[1:])])}
    for i, ti in enumerate(t):
        if round(ti, 9) in stops:
            v[i] = 0.0
    return {"frame_id": fr.frame_id, "child_frame_id": mb.frame_id, "duration": round(float(t[-1]), 4),
            "base_points": [{"time_from_start": round(float(ti), 4),
                             "pose": [round(float(x), 6) for x in (qi[0], qi[1], wrap_angle(float(qi[2])))],
                             "velocity": [round(float(x), 6) for x in vi]} for ti, qi, vi in zip(t, q, v)]}


def _motion_record(rec: Mapping[str, Any], plan: Plan, fr: "_Frame") -> dict[str, Any]:
    """A step's validated motion (:func:`deskorg.robot.steps.motion_record`, desk frame, the simulated model's
    joints) as the plan file's ``motion`` record (docs/plan.md): the real Panda's joints (franka_description's
    names, convention and limits, :func:`deskorg.robot.franka.to_real`), each move retimed within its velocity,
    acceleration and jerk limits (:func:`deskorg.robot.timing.retime`), TCP goals in the file's frame."""
    from . import franka
    from .controller import JOINT_SPEED
    from .ik import CTRL_DT
    from .motion import tick_times
    from .timing import retime

    assert plan.robot is not None
    arms = {a.name: a for a in plan.robot.arms}
    prefix = {a.name: a.frame_id[: -len("link0")] for a in plan.robot.arms}
    segments = []
    # each arm's joint targets before the step, then after each of its moves (simulated and real convention)
    last = {a: np.asarray(q, dtype=float) for a, q in rec.get("starts", {}).items()}
    # where each arm's base stands (desk frame): a mobile base's arm where the base stood as the step began, then
    # where each drive took it (its goal_tcp is the real arm's forward kinematics from there)
    from .mobile import arm_pose

    mount = {a: arms[a].base for a in arms}
    if rec.get("base_start") is not None:
        mount = {a: arm_pose(rec["base_start"]) for a in arms}
    for sg in rec["segments"]:
        arm = sg["arm"]
        p = prefix[arm]
        out: dict[str, Any] = {"name": sg["name"], "type": sg["type"], "arm": arm}
        if sg["type"] in ("joint", "linear"):
            ticks = np.asarray(sg["ticks"], dtype=float)
            # the real arm is never faster than the simulated one: the move lasts at least as long as it did there
            sim_s = float(tick_times(ticks, dt=CTRL_DT, vmax=JOINT_SPEED, start=last.get(arm))[-1])
            before = last.get(arm)
            tr = retime(franka.to_real(ticks), curve=sg["type"] == "linear", min_duration=sim_s,
                        start=None if before is None else franka.to_real(before))
            last[arm] = ticks[-1]
            out.update(routed=bool(sg["routed"]), joint_names=[f"{p}joint{i}" for i in range(1, 8)],
                       duration=round(tr.duration, 4),
                       points=[{"time_from_start": round(float(t), 4), "positions": [round(float(x), 6) for x in q],
                                "velocities": [round(float(x), 6) for x in v],
                                "accelerations": [round(float(x), 6) for x in a]}
                               for t, q, v, a in zip(tr.times, tr.positions, tr.velocities, tr.accelerations)])
            if sg["type"] == "linear":
                x, y, z, yaw = sg["goal"][:4]
                # the planned tool pose (fingers closing along ``yaw``: the TCP frame's y; an upright step's level
                # hand: its quaternion x, y, z, w after that), and where the exported joints put the real arm's
                # panda_hand_tcp (its forward kinematics at the move's last point)
                quat = tuple(sg["goal"][4:]) if len(sg["goal"]) == 8 else tool_down_quaternion(yaw + math.pi / 2)
                out["target_tcp"] = fr.record(Pose(x, y, z), quat)
                out["goal_tcp"] = fr.record(*tcp_in_desk(mount[arm], [round(float(v), 6) for v in tr.positions[-1]]))
        elif sg["type"] == "base":
            out.update(_base_drive(sg["path"], plan.robot, fr))
            mount = {a: arm_pose(sg["path"][-1]) for a in arms}
        elif sg["type"] == "gripper":
            out["width"] = round(float(sg["width"]), 6)
            if "force" in sg:  # franka_msgs/action/Grasp; an opening is a franka_msgs/action/Move
                out.update(action="grasp", force=sg["force"], speed=GRASP_SPEED,
                           epsilon={"inner": GRASP_EPSILON, "outer": GRASP_EPSILON})
            else:
                out.update(action="move", speed=GRASP_SPEED)
        else:  # attach / detach / allow_touch / restore_touch
            links = [f"{p}hand", f"{p}leftfinger", f"{p}rightfinger"]
            if "object" in sg:
                out.update(object=sg["object"], link=f"{p}hand", touch_links=links)
            else:
                out.update(objects=list(sg["objects"]), links=links)
        segments.append(out)
    return {"arm": rec["arm"], "source": "simulate-robot", "joints": "franka_description",
            "outcome": rec.get("outcome"), "carry_height": round(float(rec["carry_tcp_z"]), 6),
            "routed": list(rec["routed"]), "segments": segments}


def joint_limits() -> dict[str, list[float]]:
    """The real Panda's joint limits as the plan file states them (:mod:`deskorg.robot.franka`)."""
    from . import franka

    return {k: [float(x) for x in v] for k, v in (("lower", franka.LOWER), ("upper", franka.UPPER),
                                                   ("velocity", franka.VELOCITY),
                                                   ("acceleration", franka.ACCELERATION), ("jerk", franka.JERK))}


def plan_to_dict(plan: Plan, motions: Mapping[int, Mapping[str, Any]] | None = None) -> dict[str, Any]:
    """The plan as the plain mapping of ``docs/plan.md`` (JSON/YAML-ready, version 3).  ``motions``: per step
    (1-based) the validated motion a simulated run found (``SimResult.motions``), written as the step's
    ``motion`` record."""
    fr = _Frame(plan)
    zs = {s.object: s.place.z for s in plan.steps}
    start_z = resting_heights(plan.current)
    tgt = {o.id: o for o in plan.goal.objects}
    objects = []
    for o in plan.current.objects:
        sx, sy = centre(o)
        start = Pose(sx, sy, start_z[o.id])
        entry: dict[str, Any] = {"id": o.id, "name": o.label, "shape": o.shape or "other"}
        x0, y0, x1, y1 = bounds(o)
        entry.update(w=round(x1 - x0, 6), d=round(y1 - y0, 6), h=height(o), mass=mass(o))
        entry["defaults"] = [k for k in ("h", "mass") if getattr(o, k) is None]
        entry["start"] = fr.v1(start)
        entry["start_pose"] = fr.record(start, _orientation(o))
        entry["collision"] = _collision(o, start, fr)
        if o.id in tgt:
            gx, gy = centre(tgt[o.id])
            goal = Pose(gx, gy, zs.get(o.id, start.z))
            entry["goal"] = fr.v1(goal)
            entry["goal_pose"] = fr.record(goal, _orientation(tgt[o.id]))
            entry["goal_collision"] = _collision(tgt[o.id], goal, fr)
        objects.append(entry)
    inside = goal_containers(plan.goal)
    state = {o.id: o for o in plan.current.objects}
    z = dict(start_z)
    steps = []
    for n, s in enumerate(plan.steps, start=1):
        o = state[s.object]
        placed = tgt[s.object].moved(s.place.x, s.place.y) if s.kind == "goal" else o.moved(s.place.x, s.place.y)
        sup_pick = _support(s.object, o, s.pick, state, z)
        sup_place = _support(s.object, placed, s.place, state, z)
        touch = sorted({t for t in (sup_pick, sup_place) if t != "desk"}
                       | (set(inside[s.object]) if s.kind == "goal" else set()))
        rec: dict[str, Any] = {
            "step": n, "object": s.object, "kind": s.kind, "pick": fr.v1(s.pick), "place": fr.v1(s.place),
            "approach_height": s.approach,
            "pick_pose": fr.record(s.pick, _orientation(o)), "place_pose": fr.record(s.place, _orientation(placed)),
            # the gripper comes down onto the object and goes back up: straight along the desk's z
            "approach": {"direction": fr.vector((0.0, 0.0, -1.0)), "distance": s.approach},
            "retreat": {"direction": fr.vector((0.0, 0.0, 1.0)), "distance": s.approach},
            "support": {"pick": sup_pick, "place": sup_place},
            "allowed_touch": touch,
        }
        if plan.robot is not None and s.push is not None:
            # v3: a push (deskorg.robot.push): its straight legs instead of a grasp
            rec["action"] = "push"
            rec["push"] = {"legs": [_push_leg_record(leg, fr) for leg in s.push]}
            c = s.check
            if c is not None:
                rec["arm"] = c.arm
                rec["verdict"] = {"feasible": c.feasible, "reachable": c.reachable, "graspable": True,
                                  "finger_clearance": not (c.pick_blockers or c.place_blockers),
                                  "reasons": c.reasons()}
        elif plan.robot is not None:
            prof = plan.robot
            g = grasp_for(o, prof, s.grasp_turn, s.grasp_kind)
            gp = grasp_for(placed, prof, s.grasp_turn, s.grasp_kind)
            # TCP frame: z into the desk, y along the finger closing axis (Franka hand convention)
            tcp_pick = Pose(*tcp_xy(s.pick.x, s.pick.y, g), s.pick.z - height(o) / 2 + g.tcp_height)
            tcp_place = Pose(*tcp_xy(s.place.x, s.place.y, gp), s.place.z - height(o) / 2 + g.tcp_height)
            ax = (math.cos(g.axis_yaw), math.sin(g.axis_yaw), 0.0)
            place_q = tool_down_quaternion(gp.axis_yaw - math.pi / 2)
            if g.kind == "upright" and s.check is not None and s.check.release is not None and s.check.arm:
                tcp_place, place_q = _upright_release(plan, s)
            rec["grasp"] = {
                "pick_tcp": fr.record(tcp_pick, tool_down_quaternion(g.axis_yaw - math.pi / 2)),
                "place_tcp": fr.record(tcp_place, place_q),
                "axis": fr.vector(ax), "pre_grasp_opening": round(g.opening, 6), "width": round(g.width, 6),
                "force": g.force,
                # v3: the object keeps its pose in the hand; the wrist turns by this about the tool's z between
                # pick and place (the object's own turn, up to the grasp's half-turn symmetry)
                "in_hand_rotation": 0.0,
                "wrist_rotation": round(wrap_angle(gp.axis_yaw - g.axis_yaw), 6),
                # v3: which of the ranked top-down grasps (profiles.grasp_candidates): the closing axis turned by this
                # (rad) from the default one, across the footprint's narrower side
                "turn": g.turn,
                # v3: "top" (the fingers either side of the object) or "rim" (either side of an open cup's wall, the
                # TCP over the wall, off the object's centre)
                "kind": g.kind,
                # the Franka Grasp action's other parameters (franka_msgs/action/Grasp)
                "speed": GRASP_SPEED, "epsilon": {"inner": GRASP_EPSILON, "outer": GRASP_EPSILON},
            }
            if s.base is not None and prof.base is not None:
                # v3: a mobile base's pose (base_link in the file's frame) for the pick and for the place; between two
                # stops it drives along the rectangle of stops (deskorg.robot.mobile.drive_path), holding the object
                # when the two differ
                from .mobile import drive_path

                path = drive_path(plan.current.desk, prof.base, s.base[0], s.base[1], MOUNT_OFFSET) \
                    if s.base[0] != s.base[1] else [s.base[0]]
                rec["base"] = {"frame_id": fr.frame_id, "child_frame_id": prof.base.frame_id,
                               "pick": fr.v1(s.base[0]), "place": fr.v1(s.base[1]),
                               "pick_pose": fr.record(s.base[0]), "place_pose": fr.record(s.base[1]),
                               "drive_while_holding": s.base[0] != s.base[1],
                               "drive": [fr.record(p) for p in path]}
            c = s.check
            if c is not None:
                rec["arm"] = c.arm
                rec["verdict"] = {"feasible": c.feasible, "reachable": c.reachable,
                                  "graspable": c.grasp_problem is None,
                                  "finger_clearance": not (c.pick_blockers or c.place_blockers),
                                  "reasons": c.reasons()}
        if motions and n in motions and plan.robot is not None:
            rec["motion"] = _motion_record(motions[n], plan, fr)
        steps.append(rec)
        state[s.object], z[s.object] = placed, s.place.z
    robot = None
    if plan.robot is not None:
        prof = plan.robot
        robot = {"name": prof.name, "reach": prof.reach, "min_reach": prof.min_reach, "stroke": prof.stroke,
                 "force": prof.force, "payload": prof.payload, "finger_clearance": prof.finger_clearance,
                 "joint_limits": joint_limits(),
                 "arms": [{"name": a.name, "frame_id": a.frame_id, "base": a.base.to_dict(),
                           "base_pose": pose_record(a.base, DESK_FRAME),
                           "desk_pose": pose_record(base_to_desk(Pose(0, 0, 0, 0), a.base), a.frame_id)}
                          for a in prof.arms]}
        if prof.base is not None:
            from .mobile import ARM_MOUNT

            b = prof.base
            robot["base"] = {"frame_id": b.frame_id, "type": "holonomic", "length": b.length, "width": b.width,
                             "arm_mount": ARM_MOUNT, "speed": b.speed, "accel": b.accel, "yaw_speed": b.yaw_speed,
                             "yaw_accel": b.yaw_accel}
    desk_pose_rec = None
    if plan.desk_pose is not None:
        desk_pose_rec = pose_record(plan.desk_pose, fr.frame_id)
    return {
        "format": PLAN_FORMAT,
        "version": PLAN_VERSION,
        "scene": plan.goal.scene,
        "frame": "robot" if plan.desk_pose is not None else "desk",
        "desk_pose": plan.desk_pose.to_dict() if plan.desk_pose is not None else None,
        "frames": {"desk": DESK_FRAME, "poses": fr.frame_id,
                   "base": fr.frame_id if plan.desk_pose is not None else None},
        "desk_pose_full": desk_pose_rec,
        "units": {"length": "m", "angle": "rad", "mass": "kg", "force": "N"},
        "desk": {"width": plan.current.desk.width, "depth": plan.current.desk.depth},
        "tolerance": plan.tolerance,
        "robot": robot,
        "tf_tree": _tf_tree(plan, fr),
        "desk_collision": {"id": "desk", "type": "box",
                           "dimensions": [plan.current.desk.width, plan.current.desk.depth, DESK_THICKNESS],
                           "pose": fr.record(Pose(0.0, 0.0, -DESK_THICKNESS / 2))},
        "objects": objects,
        "steps": steps,
        "unchanged": list(plan.unchanged),
        "current": scene_to_dict(plan.current),
        "goal": scene_to_dict(plan.goal),
    }


def _is_yaml(path: str | os.PathLike) -> bool:
    return Path(path).suffix.lower() in (".yaml", ".yml")


def dumps_plan(plan: Plan, yaml_format: bool = False, motions: Mapping[int, Mapping[str, Any]] | None = None) -> str:
    """The plan file's text, JSON or YAML (``motions``: as :func:`plan_to_dict`)."""
    data = plan_to_dict(plan, motions)
    if yaml_format:
        import yaml

        class NoAliases(yaml.SafeDumper):  # the reader refuses aliases, so never write one
            def ignore_aliases(self, data):
                return True

        return yaml.dump(data, Dumper=NoAliases, sort_keys=False, allow_unicode=True)
    return json.dumps(data, indent=2, ensure_ascii=False) + "\n"


def write_plan(plan: Plan, path: str | os.PathLike, motions: Mapping[int, Mapping[str, Any]] | None = None) -> None:
    """Write the plan atomically: YAML for ``.yaml``/``.yml``, else JSON (``"-"``: JSON on stdout); ``motions``:
    as :func:`plan_to_dict`."""
    atomic_write_text(path, dumps_plan(plan, str(path) != "-" and _is_yaml(path), motions))


# --- reading --------------------------------------------------------------------------------

def _num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _pose_in(raw: Any, what: str, file: str, problems: list[Problem], obj: str | None = None) -> Pose | None:
    if not isinstance(raw, Mapping):
        problems.append(Problem(file, None, f"{what} is {_show(raw)}, expected {{x, y, z, yaw}}", None, obj))
        return None
    vals = {}
    for k in ("x", "y", "z", "yaw"):
        v = raw.get(k, 0.0 if k == "yaw" else None)
        if not _num(v):
            problems.append(Problem(file, None, f"{what}.{k} {_show(v)} is not a finite number", None, obj))
        else:
            vals[k] = float(v)
    return Pose(**vals) if len(vals) == 4 else None


def _scene_in(raw: Any, key: str, file: str, problems: list[Problem]) -> Any:
    if not isinstance(raw, Mapping):
        problems.append(Problem(file, None, f"{key} is missing or not a scene object (docs/format.md)"))
        return None
    try:
        return parse_scenes([json.dumps(raw, default=str)], file)[0]
    except SceneFileError as e:
        problems.extend(Problem(file, None, f"{key}: {p.message}", p.scene, p.object) for p in e.problems)
        return None


def _push_leg_record(leg, fr: "_Frame") -> dict[str, Any]:
    """One push leg (:class:`deskorg.robot.push.PushLeg`, desk frame) as the plan file's record, in the file's
    frame: the object's centre from ``start`` to ``end``, the push's heading, the fingers' closing axis and opening,
    where they first touch it, and the TCP poses where the hand comes down, where the push ends and where it lifts."""

    def pt(p):
        q = fr.pose(Pose(p[0], p[1], p[2] if len(p) == 3 else 0.0))
        return [round(q.x, 6), round(q.y, 6)] + ([round(q.z, 6)] if len(p) == 3 else [])

    def tcp(p):
        return fr.record(Pose(*p), tool_down_quaternion(leg.axis_yaw - math.pi / 2))

    out = {"start": pt(leg.start), "end": pt(leg.end), "direction": round(wrap_angle(leg.direction + fr.yaw), 6),
           "axis_yaw": round(wrap_angle(leg.axis_yaw + fr.yaw), 6), "opening": round(leg.opening, 6),
           "contact": pt(leg.contact), "approach_tcp": tcp(leg.approach), "end_tcp": tcp(leg.tcp_end),
           "retreat_tcp": tcp(leg.retreat), "arm": leg.arm}
    if leg.base is not None:
        out["base"] = {"frame_id": fr.frame_id, "pose": fr.v1(leg.base), "pose_record": fr.record(leg.base)}
    return out


def _push_in(raw: Any, what: str, file: str, problems: list[Problem], oid: str, desk_pose, robot, current):
    """A step's push legs (desk frame) from its ``push`` record, or ``None`` when it has none; each leg's numbers
    checked, each starting where the last ended."""
    from .push import PushLeg

    if raw is None:
        return None
    legs_raw = raw.get("legs") if isinstance(raw, Mapping) else None
    if not isinstance(legs_raw, list) or not legs_raw:
        problems.append(Problem(file, None, f"{what}.push is {_show(raw)}, expected {{legs: [...]}} with at least "
                                            "one leg", None, oid))
        return None
    to_desk = (lambda p: base_to_desk(p, desk_pose)) if desk_pose is not None else (lambda p: p)
    yaw0 = desk_pose.yaw if desk_pose is not None else 0.0
    stroke = robot.stroke if robot is not None else 0.08
    out = []
    for k, lr in enumerate(legs_raw):
        w = f"{what}.push.legs[{k}]"
        if not isinstance(lr, Mapping):
            problems.append(Problem(file, None, f"{w} is not an object", None, oid))
            return None
        vals = {}
        for key, n in (("start", 2), ("end", 2), ("contact", 3)):
            v = lr.get(key)
            if not (isinstance(v, list) and len(v) == n and all(_num(c) for c in v)):
                problems.append(Problem(file, None, f"{w}.{key} {_show(v)} is not {n} numbers", None, oid))
                return None
            vals[key] = v
        for key in ("direction", "axis_yaw"):
            v = lr.get(key)
            if not (_num(v) and abs(v) <= math.pi + 1e-4):
                problems.append(Problem(file, None, f"{w}.{key} {_show(v)} is not an angle in [-pi, pi]", None, oid))
                return None
            vals[key] = float(v)
        op = lr.get("opening")
        if not (_num(op) and 0 <= op <= stroke + 1e-9):
            problems.append(Problem(file, None, f"{w}.opening {_show(op)} is not a width in [0, {stroke:g}] m", None,
                                    oid))
            return None
        tcps = []
        for key in ("approach_tcp", "end_tcp", "retreat_tcp"):
            pos = lr.get(key, {}).get("position") if isinstance(lr.get(key), Mapping) else None
            if not (isinstance(pos, list) and len(pos) == 3 and all(_num(c) for c in pos)):
                problems.append(Problem(file, None, f"{w}.{key}.position {_show(pos)} is not [x, y, z]", None, oid))
                return None
            p = to_desk(Pose(*map(float, pos)))
            tcps.append((p.x, p.y, p.z))
        arm = lr.get("arm")
        if robot is not None and arm not in [a.name for a in robot.arms]:
            problems.append(Problem(file, None, f"{w}.arm {_show(arm)} is not one of the robot's arms", None, oid))
            return None
        base = None
        if lr.get("base") is not None:
            b = lr["base"].get("pose") if isinstance(lr["base"], Mapping) else None
            base = _pose_in(b, f"{w}.base.pose", file, problems, oid)
            if base is None:
                return None
            base = to_desk(base)
            if robot is None or robot.base is None:
                problems.append(Problem(file, None, f"{w}.base is given, but the plan's robot has no mobile base",
                                        None, oid))
                return None
            from .mobile import stops

            near = [c for c in stops(current.desk, robot.base).bases
                    if math.hypot(c.x - base.x, c.y - base.y) <= 1e-5 and abs(wrap_angle(c.yaw - base.yaw)) <= 1e-5]
            if not near:
                problems.append(Problem(file, None, f"{w}.base ({base.x:g}, {base.y:g}, yaw {base.yaw:g}) is not a "
                                                    f"stop of {robot.name}, expected one (docs/plan.md, Mobile base)",
                                        None, oid))
                return None
            base = near[0]
        s_, e_, c_ = (to_desk(Pose(*vals["start"], 0.0)), to_desk(Pose(*vals["end"], 0.0)),
                      to_desk(Pose(*vals["contact"])))
        out.append(PushLeg((s_.x, s_.y), (e_.x, e_.y), wrap_angle(vals["direction"] - yaw0),
                           wrap_angle(vals["axis_yaw"] - yaw0), float(op), (c_.x, c_.y, c_.z), *tcps, str(arm), base))
    for k, (a, b) in enumerate(zip(out, out[1:])):
        if math.hypot(a.end[0] - b.start[0], a.end[1] - b.start[1]) > 1e-4:
            problems.append(Problem(file, None, f"{what}.push.legs[{k + 1}].start does not continue from the leg "
                                                "before it, expected its end", None, oid))
            return None
    return tuple(out)


def _base_in(raw: Any, what: str, file: str, problems: list[Problem], oid: str, robot, current):
    """A step's mobile-base poses ``(pick, place)`` (the file's frame), or ``None`` (no ``base``); each must be one of
    the stops around the desk (deskorg.robot.mobile.stops), where the base is known to keep clear of it."""
    if raw is None:
        return None
    if robot is None or robot.base is None:
        problems.append(Problem(file, None, f"{what}.base is given, but the plan's robot has no mobile base", None, oid))
        return None
    if not isinstance(raw, Mapping):
        problems.append(Problem(file, None, f"{what}.base is {_show(raw)}, expected {{pick, place}}", None, oid))
        return None
    out = []
    for key in ("pick", "place"):
        p = _pose_in(raw.get(key), f"{what}.base.{key}", file, problems, oid)
        if p is None:
            return None
        out.append(p)
    return out[0], out[1]


def _robot_in(raw: Any, desk, file: str, problems: list[Problem]):
    """The robot profile a v2 file names (with its arms' mounts), or ``None``."""
    if raw is None:
        return None
    if not isinstance(raw, Mapping) or not isinstance(raw.get("arms"), list):
        problems.append(Problem(file, None, f"robot is {_show(raw)}, expected null or {{name, arms: [...]}}"))
        return None
    mounts = []
    for i, a in enumerate(raw["arms"]):
        p = _pose_in(a.get("base") if isinstance(a, Mapping) else None, f"robot.arms[{i}].base", file, problems)
        mounts.append(p)
    if any(m is None for m in mounts):
        return None
    try:
        return robot_profile(str(raw.get("name")), desk, mounts)
    except ValueError as e:
        problems.append(Problem(file, None, f"robot: {e}"))
        return None


def plan_from_dict(raw: Any, file: str = "<plan>") -> Plan:
    """Validate a plan mapping (version 1, 2 or 3) whole and return the :class:`Plan` (desk-frame poses).

    Checks the schema, the two scenes, that the goal is reachable, that the
    ``objects`` table agrees with the current scene, and replays every step.
    Raises :class:`PlanError` listing every problem.
    """
    problems: list[Problem] = []
    if not isinstance(raw, Mapping):
        raise PlanError([Problem(file, None, "is not a plan: expected a JSON/YAML object (docs/plan.md)")])
    if raw.get("format") != PLAN_FORMAT:
        problems.append(Problem(file, None, f"format {_show(raw.get('format'))} is not {PLAN_FORMAT!r}"))
    version = raw.get("version")
    if version not in READ_VERSIONS or isinstance(version, bool):
        problems.append(Problem(file, None, f"version {_show(version)} is not one of "
                                            f"{', '.join(map(str, READ_VERSIONS))}"))
    frame = raw.get("frame")
    desk_pose = None
    if frame not in ("desk", "robot"):
        problems.append(Problem(file, None, f"frame {_show(frame)} is not 'desk' or 'robot'"))
    elif frame == "robot":
        desk_pose = _pose_in(raw.get("desk_pose"), "desk_pose", file, problems)
    tol = raw.get("tolerance", TOLERANCE)
    if not (_num(tol) and tol > 0):
        problems.append(Problem(file, None, f"tolerance {_show(tol)} is not a positive number"))
        tol = TOLERANCE
    current = _scene_in(raw.get("current"), "current", file, problems)
    goal = _scene_in(raw.get("goal"), "goal", file, problems)
    robot = _robot_in(raw.get("robot"), current.desk, file, problems) if current is not None else None
    steps: list[PlanStep] = []
    raw_steps = raw.get("steps")
    if not isinstance(raw_steps, list):
        problems.append(Problem(file, None, "steps is missing or not a list"))
        raw_steps = []
    for i, rs in enumerate(raw_steps):
        what = f"steps[{i}]"
        if not isinstance(rs, Mapping):
            problems.append(Problem(file, None, f"{what} is not an object"))
            continue
        oid = rs.get("object")
        if not isinstance(oid, str) or not oid:
            problems.append(Problem(file, None, f"{what}.object {_show(oid)} is not an object id"))
            continue
        n = len(problems)
        pick = _pose_in(rs.get("pick"), f"{what}.pick", file, problems, oid)
        place = _pose_in(rs.get("place"), f"{what}.place", file, problems, oid)
        appr = rs.get("approach_height")
        if not (_num(appr) and appr > 0):
            problems.append(Problem(file, None, f"{what}.approach_height {_show(appr)} is not a positive "
                                                "number", None, oid))
        kind = rs.get("kind", "goal")
        if kind not in STEP_KINDS:
            problems.append(Problem(file, None, f"{what}.kind {_show(kind)} is not one of "
                                                f"{', '.join(repr(k) for k in STEP_KINDS)}", None, oid))
        for key, v1 in (("pick_pose", pick), ("place_pose", place)):
            rec = rs.get(key)
            if v1 is None or rec is None:
                continue
            pos = rec.get("position") if isinstance(rec, Mapping) else None
            if not (isinstance(pos, list) and len(pos) == 3 and all(_num(c) for c in pos)):
                problems.append(Problem(file, None, f"{what}.{key}.position {_show(pos)} is not [x, y, z]", None, oid))
            elif max(abs(a - b) for a, b in zip(pos, (v1.x, v1.y, v1.z))) > 1e-5:
                problems.append(Problem(file, None, f"{what}.{key}.position {_show(pos)} disagrees with "
                                                    f"{what}.{key[:-5]} ({v1.x:g}, {v1.y:g}, {v1.z:g})", None, oid))
        grasp = rs.get("grasp")
        turn = grasp.get("turn", 0.0) if isinstance(grasp, Mapping) else 0.0
        gkind = grasp.get("kind", "top") if isinstance(grasp, Mapping) else "top"
        if gkind not in ("top", "rim", "upright"):
            problems.append(Problem(file, None, f"{what}.grasp.kind {_show(gkind)} is not 'top', 'rim' or 'upright'",
                                    None, oid))
        if not (_num(turn) and abs(turn) <= math.pi + 1e-4):
            problems.append(Problem(file, None, f"{what}.grasp.turn {_show(turn)} is not an angle in [-pi, pi]",
                                    None, oid))
        if len(problems) > n:
            continue
        action = rs.get("action", "pick_place")
        if action not in ("pick_place", "push"):
            problems.append(Problem(file, None, f"{what}.action {_show(action)} is not 'pick_place' or 'push'", None,
                                    oid))
            continue
        if action == "push" and kind not in PUSH_KINDS:
            problems.append(Problem(file, None, f"{what}.kind {_show(kind)} is not a push's: one of "
                                                f"{', '.join(repr(k) for k in PUSH_KINDS)} (a hand-over is a "
                                                "pick-and-place)", None, oid))
            continue
        push = _push_in(rs.get("push"), what, file, problems, oid, desk_pose, robot, current) \
            if action == "push" else None
        if action == "push" and push is None and len(problems) == n:
            problems.append(Problem(file, None, f"{what}.action is 'push' but it has no push record", None, oid))
        if len(problems) > n:
            continue
        if push is not None:
            pk, pl = base_to_desk(pick, desk_pose) if desk_pose is not None else pick, \
                base_to_desk(place, desk_pose) if desk_pose is not None else place
            if math.hypot(push[0].start[0] - pk.x, push[0].start[1] - pk.y) > 1e-4 or \
                    math.hypot(push[-1].end[0] - pl.x, push[-1].end[1] - pl.y) > 1e-4:
                problems.append(Problem(file, None, f"{what}.push.legs do not run from the step's pick to its place",
                                        None, oid))
                continue
            bases = (push[0].base, push[-1].base)
            steps.append(PlanStep(oid, pk, pl, float(appr), kind, base=None if bases[0] is None else bases,
                                  push=push))
            continue
        base = _base_in(rs.get("base"), what, file, problems, oid, robot, current)
        if len(problems) > n:
            continue
        if desk_pose is not None:
            pick, place = base_to_desk(pick, desk_pose), base_to_desk(place, desk_pose)
            if base is not None:
                base = (base_to_desk(base[0], desk_pose), base_to_desk(base[1], desk_pose))
        if base is not None and current is not None:
            from .mobile import stops

            bases = stops(current.desk, robot.base).bases
            for key, b in zip(("pick", "place"), base):
                if not any(math.hypot(c.x - b.x, c.y - b.y) <= 1e-5 and abs(wrap_angle(c.yaw - b.yaw)) <= 1e-5
                           for c in bases):
                    problems.append(Problem(file, None, f"{what}.base.{key} ({b.x:g}, {b.y:g}, yaw {b.yaw:g}) is not "
                                                        f"a stop of {robot.name} around the "
                                                        f"{current.desk.width:g} x {current.desk.depth:g} desk, "
                                                        "expected one (docs/plan.md, Mobile base)", None, oid))
            if len(problems) > n:
                continue
        steps.append(PlanStep(oid, pick, place, float(appr), kind, grasp_turn=float(turn), grasp_kind=gkind,
                              base=base))
    if problems or current is None or goal is None:
        raise PlanError(problems)
    problems.extend(goal_problems(current, goal, (f"{file} current", f"{file} goal")))
    table = raw.get("objects", [])
    if not isinstance(table, list):
        problems.append(Problem(file, None, "objects is not a list of objects"))
        table = []
    cur = {o.id: o for o in current.objects}
    for i, ro in enumerate(table):
        oid = ro.get("id") if isinstance(ro, Mapping) else None
        if oid not in cur:
            problems.append(Problem(file, None, f"objects[{i}] id {_show(oid)} is not in the current scene"))
            continue
        o = cur[oid]
        x0, y0, x1, y1 = bounds(o)
        want = {"w": x1 - x0, "d": y1 - y0, "h": height(o), "mass": mass(o)}
        for k, v in want.items():
            if k in ro and not (_num(ro[k]) and abs(ro[k] - v) <= 1e-6):
                problems.append(Problem(file, None, f"objects[{i}].{k} {_show(ro[k])} disagrees with the "
                                                    f"current scene ({v:g})", None, oid))
    if not problems:
        problems.extend(step_problems(current, goal, steps, tol, file))
    if problems:
        raise PlanError(problems)
    moved = {s.object for s in steps}
    return Plan(current, goal, tuple(steps), float(tol), desk_pose,
                tuple(o for o in current.ids if o not in moved), robot)


def _yaml_loader():
    """A safe YAML loader that keeps timestamps as text and refuses aliases (no expansion bombs)."""
    import yaml

    class PlanLoader(yaml.SafeLoader):
        def compose_node(self, parent, index):
            if self.check_event(yaml.AliasEvent):
                ev = self.peek_event()
                raise yaml.composer.ComposerError(None, None, f"alias *{ev.anchor} is not allowed in a plan file "
                                                              "(write the value out)", ev.start_mark)
            return super().compose_node(parent, index)

    # dates stay strings: a plan has none, and a stray one must be reported, not crash the reader
    PlanLoader.yaml_implicit_resolvers = {
        k: [(tag, rx) for tag, rx in v if tag != "tag:yaml.org,2002:timestamp"]
        for k, v in yaml.SafeLoader.yaml_implicit_resolvers.items()}
    return PlanLoader


def loads_plan_text(text: str, name: str, yaml_format: bool) -> Any:
    """Parse a plan file's text (JSON or YAML) into plain data; :class:`PlanError` with the line on bad syntax."""
    if yaml_format:
        import yaml

        try:
            return yaml.load(text, Loader=_yaml_loader())  # noqa: S506 - a SafeLoader subclass
        except yaml.YAMLError as e:
            mark = getattr(e, "problem_mark", None)
            raise PlanError([Problem(name, mark.line + 1 if mark else None, f"not valid YAML ({e})")]) from None
        except RecursionError:
            raise PlanError([Problem(name, None, "YAML nested too deeply for a plan")]) from None
    # the shared JSON reader: located syntax errors, too-long integers and lone surrogates
    return load_json(text, name, PlanError)


def read_plan(path: str | os.PathLike) -> Plan:
    """Read and validate a plan file (JSON, or YAML for ``.yaml``/``.yml``); raises :class:`PlanError`."""
    text, name = read_text(path, "a plan file (JSON or YAML)", PlanError, max_bytes=MAX_BYTES)
    return plan_from_dict(loads_plan_text(text, name, _is_yaml(path)), name)
