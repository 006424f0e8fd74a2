"""The mobile base in the MuJoCo simulation (robot ``panda-mobile``, :mod:`deskorg.robot.mobile`): planar joints,
their servos, the drives between stops, and the collision check of a drive before it runs.

The base is a body with three joints (``base_x``, ``base_y`` slides and ``base_yaw`` hinge: the ``base_link`` pose in
the desk frame, :mod:`deskorg.robot.mobile`) driven by stiff position servos, carrying a box for its footprint (top
just below the desk top, where the arm's ``panda_link0`` stands :data:`~deskorg.robot.mobile.ARM_MOUNT` ahead of the
base's centre).  A drive plays the profile of :func:`~deskorg.robot.mobile.segment_fraction` per control tick, within
the base's speed and acceleration limits; it is collision-checked before it runs on the world's own model (the arm
held still at its posture, the carried object in the hand), and during it every contact of the base with the desk or
an object is recorded: MuJoCo's state judges the drive, not the planner's footprint test.

mujoco is imported only by the callers (the world is built by :func:`deskorg.robot.mjcf.build_world`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .mobile import ARM_MOUNT, MobileBase, along, arm_pose, drive_path, segment_fraction, segment_time
from .poses import Pose, wrap_angle

__all__ = ["BASE_BODY", "BaseJoints", "add_base", "base_joints", "base_pose", "drive", "drive_hit", "path_between",
           "place_ik", "start_base"]

BASE_BODY = "base"
#: the base's mass (kg) and its servos' stiffness: stiff enough that it tracks a drive's profile to ~1 mm
BASE_MASS = 80.0
BASE_KP, BASE_KV = 4.0e5, 1.2e4
YAW_KP, YAW_KV = 4.0e4, 2.0e3
#: the base's box reaches from this far below the desk top to just under it (m)
BASE_DEPTH = 0.70
#: a drive is checked at base poses at most this far apart (m, rad)
CHECK_STEP = 0.02
#: a drive ends when the base is within this of its goal (m), or after SETTLE_TICKS control ticks
ARRIVED = 0.001
SETTLE_TICKS = 50


@dataclass
class BaseJoints:
    """The base's joints in a compiled world: qpos addresses, dof addresses and servo ids (x, y, yaw), its body,
    its geom."""

    qadr: list[int]
    dadr: list[int]
    act: list[int]
    body: int
    geom: int


def add_base(mujoco, spec, mb: MobileBase):
    """Add the base (joints, servos, footprint box) to ``spec``; returns the frame on it where the arm's
    ``panda_link0`` is attached."""
    G = mujoco.mjtGeom
    body = spec.worldbody.add_body(name=BASE_BODY, pos=[0.0, 0.0, 0.0])
    for name, axis, kind in (("base_x", [1, 0, 0], mujoco.mjtJoint.mjJNT_SLIDE),
                             ("base_y", [0, 1, 0], mujoco.mjtJoint.mjJNT_SLIDE),
                             ("base_yaw", [0, 0, 1], mujoco.mjtJoint.mjJNT_HINGE)):
        body.add_joint(name=name, type=kind, axis=axis, armature=1.0, damping=0.0)
    # the footprint box; its top 2 mm under the desk top (the arm's link0 stands on it at z = 0)
    body.add_geom(name="base_box", type=G.mjGEOM_BOX, size=[mb.length / 2, mb.width / 2, BASE_DEPTH / 2],
                  pos=[0.0, 0.0, -BASE_DEPTH / 2 - 0.002], mass=BASE_MASS, rgba=[0.25, 0.27, 0.3, 1])
    for name, joint, kp, kv in (("base_x", "base_x", BASE_KP, BASE_KV), ("base_y", "base_y", BASE_KP, BASE_KV),
                                ("base_yaw", "base_yaw", YAW_KP, YAW_KV)):
        ac = spec.add_actuator(name=name, target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        ac.gaintype = mujoco.mjtGain.mjGAIN_FIXED
        ac.biastype = mujoco.mjtBias.mjBIAS_AFFINE
        ac.gainprm[0] = kp
        ac.biasprm[1] = -kp
        ac.biasprm[2] = -kv
    # the joints read the base_link pose itself (the body's origin at the desk frame's): build_world puts the base at
    # its start (start_base) before anything runs
    return body.add_frame(pos=[ARM_MOUNT, 0.0, 0.0])


def base_joints(model) -> BaseJoints:
    """The base's ids in a compiled world."""
    names = ("base_x", "base_y", "base_yaw")
    return BaseJoints([int(model.joint(n).qposadr[0]) for n in names], [int(model.joint(n).dofadr[0]) for n in names],
                      [int(model.actuator(n).id) for n in names], int(model.body(BASE_BODY).id),
                      int(model.geom("base_box").id))


def start_base(data, bj: BaseJoints, start: Pose) -> None:
    """Put the base at ``start`` at rest, its servos holding it there."""
    data.qpos[bj.qadr] = (start.x, start.y, start.yaw)
    data.qvel[bj.dadr] = 0.0
    data.ctrl[bj.act] = (start.x, start.y, start.yaw)


def base_pose(data, bj: BaseJoints) -> Pose:
    """Where the base's servos hold it now (its commanded pose: the last drive's goal)."""
    x, y, yaw = (float(v) for v in data.ctrl[bj.act])
    return Pose(x, y, 0.0, wrap_angle(yaw))


def place_ik(ik, base: Pose) -> None:
    """Move the kinematic copy ``ik`` (:class:`deskorg.robot.ik.ArmIK`) of the arm to where the base at ``base``
    carries it, its joints unchanged (the arm rides on the base)."""
    a = arm_pose(base)
    ik.model.body_pos[1] = (a.x, a.y, a.z)
    ik.model.body_quat[1] = (math.cos(a.yaw / 2), 0.0, 0.0, math.sin(a.yaw / 2))
    ik.cfg.update(ik.cfg.q.copy())


def _samples(path: list[Pose]) -> list[Pose]:
    out = [path[0]]
    for a, b in zip(path, path[1:]):
        pa, pb = arm_pose(a), arm_pose(b)
        span = math.hypot(pb.x - pa.x, pb.y - pa.y) + (ARM_MOUNT + 0.8) * abs(wrap_angle(b.yaw - a.yaw))
        n = max(1, int(math.ceil(span / CHECK_STEP)))
        out += [along(a, b, k / n) for k in range(1, n + 1)]
    return out


def _base_contacts(m, d, geom: int):
    """The contacts in ``d`` that involve the base's geom ``geom``: (the other geom's name, or its body's when the
    geom has none; the contact's distance, < 0 when they penetrate), in MuJoCo's contact order."""
    for i in range(d.ncon):
        g1, g2 = int(d.contact.geom[i][0]), int(d.contact.geom[i][1])
        if geom in (g1, g2):
            other = g2 if g1 == geom else g1
            yield m.geom(other).name or m.body(int(m.geom_bodyid[other])).name, d.contact.dist[i]


def drive_hit(world, checker, bj: BaseJoints, arm: str, q_arm, path: list[Pose], held=None, allowed=(),
              ignore=()) -> str | None:
    """What the drive along ``path`` would hit, the arm held at joints ``q_arm`` (and ``held``, the carried object in
    the hand as :meth:`deskorg.robot.collision.PathChecker.hit_fn` takes it), checked on the world's own model at
    poses :data:`CHECK_STEP` apart (coming within the checker's clearance counts); the base's own box against the desk
    or an object too.  ``None``: clear."""
    m = world.model
    saved = world.data.qpos[bj.qadr].copy()
    try:
        for p in _samples(path):
            world.data.qpos[bj.qadr] = (p.x, p.y, p.yaw)
            why = checker.hit_fn(arm, ignore, held, allowed, clear=True)(np.asarray(q_arm))
            if why is not None:
                return f"driving the base to ({p.x:.2f}, {p.y:.2f}), {why}"
            d = checker.d_clear  # the data hit_fn(clear=True) just ran the collision check on
            for name, dist in _base_contacts(m, d, bj.geom):
                if dist < 0:
                    return f"the base at ({p.x:.2f}, {p.y:.2f}) would hit {name}"
    finally:
        world.data.qpos[bj.qadr] = saved
    return None


def drive(ctl, bj: BaseJoints, path: list[Pose], mb: MobileBase, dt: float) -> list[str]:
    """Drive the base along ``path`` (its stretches timed by :func:`~deskorg.robot.mobile.segment_time`, the servos
    following :func:`~deskorg.robot.mobile.segment_fraction` per control tick of ``dt`` s), the arm's servos holding
    their targets; returns what the base touched on the way (the desk, an object: MuJoCo's contacts)."""
    w = ctl.w
    m, d = w.model, w.data
    touched: list[str] = []
    yaw0 = float(d.ctrl[bj.act][2])
    for a, b in zip(path, path[1:]):
        total = segment_time(mb, a, b)
        n = max(1, int(math.ceil(total / dt)))
        turn = wrap_angle(b.yaw - a.yaw)
        for k in range(1, n + 1):
            u = segment_fraction(mb, a, b, k * total / n)
            p = along(a, b, u)
            # the yaw servo's target is unwrapped: a turn through +-pi must not spin the base the long way
            d.ctrl[bj.act] = (p.x, p.y, yaw0 + turn * u)
            ctl.physics()
            for name, _dist in _base_contacts(m, d, bj.geom):
                if name not in touched:
                    touched.append(name)
        yaw0 += turn
    for _ in range(SETTLE_TICKS):
        if np.linalg.norm(d.qpos[bj.qadr][:2] - d.ctrl[bj.act][:2]) < ARRIVED:
            break
        ctl.physics()
    return touched


def path_between(desk, mb: MobileBase, a: Pose, b: Pose) -> list[Pose]:
    """The drive from stop ``a`` to stop ``b`` (:func:`~deskorg.robot.mobile.drive_path`)."""
    from .registry import MOUNT_OFFSET

    return drive_path(desk, mb, a, b, MOUNT_OFFSET)
