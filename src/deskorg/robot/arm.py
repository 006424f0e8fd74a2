"""Execute a plan with a simulated Franka Panda arm in MuJoCo: IK control, finger-contact grasps, outcomes.

The Panda is the MJCF (meshes, joints, position servos, finger actuators) that
the ``gymnasium-robotics`` package ships (Apache-2.0, its ``kitchen_franka``
assets), read from the installed package at run time.  Each arm stands at its
profile's mount, gravity-compensated; every control tick (:data:`CTRL_DT`) a
``mink`` differential-IK solve on a kinematic copy of that arm turns the next
tool-centre waypoint into joint targets for the servos.  Objects are free rigid
bodies with their real shapes (:func:`deskorg.robot.profiles.primitive`: rotated
boxes, upright or lying cylinders, thin-walled cups for containers) and are held
only by finger contact and friction: no weld, no mocap object.

Per step the outcome is one of ``ok``, ``unreachable`` (no arm reaches, or IK
misses a waypoint by > 1 mm), ``too_wide``/``too_flat``/``too_heavy`` (the gripper
cannot hold it; not attempted), ``missed`` (the fingers closed on nothing),
``dropped`` (lost on the way), ``slipped`` (moved > 5 mm in the hand, or set down
> 2 cm off), ``knocked`` (a neighbour moved > 5 mm).

mujoco and mink are imported only inside functions here.
"""

from __future__ import annotations

import importlib.util
import math
import re
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from ..core.geometry import centre
from .planner import Plan
from .profiles import Arm, RobotProfile, arm_for, grasp_for, grasp_problem, height, mass, primitive

#: control period (s): one IK solve and one servo target per tick
CTRL_DT = 0.01
#: IK iterations per control tick (fewer save time but let the solution stray from the line mid-move: with two,
#: one 5-can demo run swung the hand down onto a can between two waypoints that both solved)
IK_ITERS = 3
#: tool speeds (m/s): carrying, and the last stretch down to a grasp or a set-down
SPEED = 0.3
SLOW = 0.1
CARRY_MARGIN = 0.05
#: the slow stretch (m) above a grasp or a set-down
NEAR = 0.04
#: how long the fingers take to close and to open (s)
CLOSE_TIME = 0.35
OPEN_TIME = 0.25
#: a waypoint counts as reached within this (m); IK worse than IK_LIMIT at rest is "unreachable"
REACHED = 0.002
IK_LIMIT = 0.001
#: a dry run's solution may stray this far off a move's line between its ends (see ArmIK._stray): half the
#: planner's 2 cm finger clearance; a held object reaches STRAY_LEVER below the TCP
STRAY_LIMIT = 0.01
STRAY_LEVER = 0.15
KNOCK_LIMIT = 0.005
SLIP_LIMIT = 0.005
PLACE_LIMIT = 0.02
HOME = (0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785)
FINGER_FRICTION = 0.5
FINGER_KP = 5000.0
#: the fastest a joint target moves (rad/s), inside what the servos can follow
JOINT_SPEED = 0.5
#: finger contact impedance and stiffness (time constant >= 2 physics steps)
FINGER_SOLIMP = (0.95, 0.99, 0.001)
FINGER_SOLREF = (0.005, 1.0)
READY_OUT, READY_Z = 0.45, 0.35
#: where an arm of several waits while another works: top-down, folded in over its own base and high (its links
#: then stay within ~0.15 m of the base)
PARK_OUT, PARK_Z = 0.15, 0.50
_TCP = "end_effector"


def panda_assets() -> Path:
    """The folder of the Franka Panda MJCF in the installed ``gymnasium-robotics`` (found without importing it:
    the package registers dozens of environments on import)."""
    spec = importlib.util.find_spec("gymnasium_robotics")
    if spec is None or not spec.submodule_search_locations:
        raise RuntimeError("--robot panda needs the Panda model from gymnasium-robotics: pip install 'deskorg[robot]'")
    d = Path(list(spec.submodule_search_locations)[0]) / "envs" / "assets" / "kitchen_franka" / "franka_assets"
    if not (d / "chain.xml").exists():
        raise RuntimeError(f"no Panda model at {d} (gymnasium-robotics changed its layout?)")
    return d


def _include(d: Path, name: str) -> str:
    t = (d / name).read_text(encoding="utf-8")
    t = re.sub(r"<!--.*?-->", "", t, flags=re.S)
    # the kitchen's per-actuator user data and its size block clash when two arms are attached
    t = re.sub(r'\suser="[^"]*"', "", t)
    t = re.sub(r"<size[^>]*/>", "", t)
    return t.replace("<mujocoinclude>", "").replace("</mujocoinclude>", "")


def panda_xml() -> str:
    """One Panda as a standalone MJCF string (meshes by absolute path)."""
    d = panda_assets()
    assets = _include(d, "assets.xml").replace('meshdir="franka_assets/meshes"', f'meshdir="{d / "meshes"}"')
    return (f'<mujoco model="panda">{assets}<worldbody>{_include(d, "chain.xml")}</worldbody>'
            f'{_include(d, "actuator.xml")}</mujoco>')


def _quat_wxyz(yaw: float) -> list[float]:
    return [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]


def _object_geoms(body, o, friction: float, mujoco, hollow_ok: bool) -> None:
    """Add the object's geoms to ``body`` (its frame at the object's primitive centre, yaw applied)."""
    p = primitive(o)
    m = mass(o)
    fr = [friction, 0.01, 0.0005]
    rgba = {"red": [0.84, 0.15, 0.16, 1], "blue": [0.12, 0.47, 0.71, 1], "black": [0.2, 0.2, 0.2, 1],
            "green": [0.17, 0.63, 0.17, 1], "yellow": [0.95, 0.78, 0.06, 1]}.get(o.color, [0.63, 0.63, 0.63, 1])
    G = mujoco.mjtGeom
    if p.type == "cylinder" and p.axis == "z" and p.hollow and hollow_ok:
        # a cup: a base and a ring of wall panels
        h, r = p.dimensions
        wall, n = 0.004, 16
        body.add_geom(type=G.mjGEOM_CYLINDER, size=[r, wall / 2, 0], pos=[0, 0, -h / 2 + wall / 2],
                      mass=m * 0.3, friction=fr, rgba=rgba, condim=4)
        half = r * math.tan(math.pi / n) + 0.001
        for k in range(n):
            a = 2 * math.pi * k / n
            body.add_geom(type=G.mjGEOM_BOX, size=[wall / 2, half, h / 2],
                          pos=[(r - wall / 2) * math.cos(a), (r - wall / 2) * math.sin(a), 0],
                          quat=_quat_wxyz(a), mass=m * 0.7 / n, friction=fr, rgba=rgba, condim=4)
    elif p.type == "cylinder" and p.axis == "z":
        h, r = p.dimensions
        body.add_geom(type=G.mjGEOM_CYLINDER, size=[r, h / 2, 0], mass=m, friction=fr, rgba=rgba, condim=4)
    elif p.type == "cylinder":  # lying along the body's x
        length, r = p.dimensions
        # condim 6 adds rolling friction: without it a released marker rolls away on the smallest push
        body.add_geom(type=G.mjGEOM_CYLINDER, size=[r, length / 2, 0], quat=[math.cos(math.pi / 4), 0,
                      math.sin(math.pi / 4), 0], mass=m, friction=[friction, 0.01, 0.002], rgba=rgba, condim=6)
    else:
        lx, ly, lz = p.dimensions
        body.add_geom(type=G.mjGEOM_BOX, size=[lx / 2, ly / 2, lz / 2], mass=m, friction=fr, rgba=rgba, condim=4)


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

    def to_dict(self) -> dict:
        return {"step": self.step, "object": self.object, "arm": self.arm, "outcome": self.outcome,
                "slip_m": None if self.slip_m is None else round(self.slip_m, 6),
                "error_m": None if self.error_m is None else round(self.error_m, 6),
                "knocked": {k: round(v, 6) for k, v in self.moved_neighbours.items()},
                "ik_error_m": round(self.ik_error_m, 6), "detail": self.detail,
                "tracking_m": None if self.tracking_m is None else round(self.tracking_m, 6)}


class ArmIK:
    """mink IK on a kinematic copy of one arm standing at its mount."""

    def __init__(self, mujoco, _mink, arm: Arm):
        spec = mujoco.MjSpec.from_string(panda_xml())
        spec.worldbody.first_body().pos = [arm.base.x, arm.base.y, arm.base.z]
        spec.worldbody.first_body().quat = _quat_wxyz(arm.base.yaw)
        self.model = spec.compile()
        self.mink = _mink
        self.cfg = _mink.Configuration(self.model)
        q = np.zeros(self.model.nq)
        q[:7] = HOME
        self.cfg.update(q)
        self.task = _mink.FrameTask(_TCP, "site", position_cost=1.0, orientation_cost=0.5)
        self.posture = _mink.PostureTask(self.model, cost=1e-3)
        self.posture.set_target(q)
        self.limits = [_mink.ConfigurationLimit(self.model)]
        self.times: list[float] = []
        self.stray = 0.0
        # The kitchen model's HOME points the hand forward; start instead from a top-down "ready" pose
        # READY_OUT in front of the base at READY_Z, found kinematically, and keep the posture task there.
        c, s = math.cos(arm.base.yaw), math.sin(arm.base.yaw)
        ready = tool_target(_mink, arm.base.x + READY_OUT * c, arm.base.y + READY_OUT * s, arm.base.z + READY_Z,
                            arm.base.yaw + math.pi / 2)
        start = self.tcp()
        for i in range(1, 101):
            self.solve(start.interpolate(ready, i / 100))
        for _ in range(20):
            self.solve(ready)
        self.ready = self.cfg.q[:7].copy()
        self.ready_tcp, self.ready_yaw = ready, arm.base.yaw + math.pi / 2
        park = tool_target(_mink, arm.base.x + PARK_OUT * c, arm.base.y + PARK_OUT * s, arm.base.z + PARK_Z,
                           arm.base.yaw + math.pi / 2)
        for i in range(1, 101):
            self.solve(ready.interpolate(park, i / 100))
        for _ in range(20):
            self.solve(park)
        self.park = self.cfg.q[:7].copy()
        q = self.cfg.q.copy()
        q[:7] = self.ready
        self.cfg.update(q)
        self.times.clear()
        self.posture.set_target(self.cfg.q.copy())

    def tcp(self):
        return self.cfg.get_transform_frame_to_world(_TCP, "site")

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
        ``speed`` (smoothstep timing), then a few more solves at the target to converge."""
        start = self.tcp()
        # smoothstep peaks at 1.5x the mean speed: stretch the move so that the peak is ``speed``
        n = max(1, int(math.ceil(1.5 * float(np.linalg.norm(target.translation() - start.translation())) /
                                 (speed * CTRL_DT))))
        self.stray = 0.0
        a, b = start.translation(), target.translation()
        vertical = math.hypot(float(a[0] - b[0]), float(a[1] - b[1])) < IK_LIMIT
        for i in range(1, n + 1):
            u = i / n
            # zero speed at both ends, so the load is not jerked out of the fingers
            waypoint = start.interpolate(target, u * u * (3 - 2 * u))
            q = self.solve(waypoint)
            self.stray = max(self.stray, self._stray(waypoint, vertical))
            yield q
        for _ in range(3):
            yield self.solve(target)

    def _stray(self, waypoint, vertical: bool) -> float:
        """How far the solution strays off ``waypoint``, as it counts against STRAY_LIMIT: in full on a vertical
        move (down to or up from an object, beside its neighbours); on any other (the carry and the moves
        between, at or above the carry height, CARRY_MARGIN above the planner's clearance over everything) only
        the sinking of the hand and what it holds (the TCP's drop plus its tilt over STRAY_LEVER) beyond what that
        margin absorbs: a sideways stray up there touches nothing."""
        if vertical:
            return self.error(waypoint)
        tf = self.tcp()
        drop = float(waypoint.translation()[2] - tf.translation()[2])
        tilt = math.acos(max(-1.0, min(1.0, -float(tf.rotation().as_matrix()[2, 2]))))
        return max(0.0, max(0.0, drop) + STRAY_LEVER * math.sin(tilt) - (CARRY_MARGIN - STRAY_LIMIT))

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


def tool_target(mink, x: float, y: float, z: float, closing_yaw: float):
    """The SE3 of a top-down TCP at (x, y, z) whose fingers close along ``closing_yaw``."""
    zax = np.array([0.0, 0.0, -1.0])
    yax = np.array([math.cos(closing_yaw), math.sin(closing_yaw), 0.0])
    xax = np.cross(yax, zax)
    rot = mink.SO3.from_matrix(np.stack([xax, yax, zax], axis=1))
    return mink.SE3.from_rotation_and_translation(rot, np.array([x, y, z]))


@dataclass
class ArmRun:
    """The arm simulation's raw result: final object poses, tilts, per-step outcomes, timings."""

    final: dict[str, tuple[float, float, float]]
    tilt_deg: dict[str, float]
    steps: list[StepOutcome]
    sim_time: float
    wall_time: float
    ik_ms: list[float]


def run_arm(plan: Plan, robot: RobotProfile, friction: dict[str, float] | None = None,
            masses: dict[str, float] | None = None, pick_noise: float = 0.0, random_state: int | None = 0,
            on_step: Callable[[int, int], None] | None = None, frames=None) -> ArmRun:
    """Execute ``plan`` with ``robot``'s arms (see the module docstring).

    ``friction`` / ``masses`` override per-object values (trials draw them); ``pick_noise`` (m) offsets every
    grasp by a Gaussian of that standard deviation per axis in the plane, drawn from ``random_state``.
    ``frames``, when given, is called as ``frames(mujoco, model, data)`` once and then ``tick()`` per physics step.
    """
    from .sim import import_mujoco

    mujoco = import_mujoco()
    try:
        import mink
    except ImportError as e:  # pragma: no cover - depends on the install
        raise RuntimeError("--robot panda needs mink: pip install 'deskorg[robot]'") from e
    rng = np.random.default_rng(random_state)
    friction = friction or {}
    masses = masses or {}
    desk = plan.current.desk
    from .planner import resting_heights

    z0 = resting_heights(plan.current)
    inside_at_start = {o.id for o in plan.current.objects for b in plan.current.objects
                       if b.id != o.id and z0[b.id] > z0[o.id] + 1e-6 and
                       math.dist(centre(b), centre(o)) < max(o.w or 0, o.d or 0) / 2}
    spec = mujoco.MjSpec()
    spec.option.timestep = 0.002
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = 10
    w = spec.worldbody
    G = mujoco.mjtGeom
    w.add_light(pos=[0, -desk.depth, 2.0], dir=[0, 0.4, -1], diffuse=[0.8, 0.8, 0.8])
    w.add_geom(name="desk", type=G.mjGEOM_BOX, size=[desk.width / 2, desk.depth / 2, 0.015], pos=[0, 0, -0.015],
               rgba=[0.95, 0.91, 0.85, 1], friction=[1.0, 0.01, 0.0005])
    w.add_geom(type=G.mjGEOM_PLANE, size=[3, 3, 0.1], pos=[0, 0, -0.75], rgba=[0.8, 0.8, 0.8, 1])
    for o in plan.current.objects:
        p = primitive(o)
        b = w.add_body(name=f"obj:{o.id}", pos=[p.x, p.y, z0[o.id]], quat=_quat_wxyz(p.yaw))
        b.add_freejoint()
        o2 = o if o.id not in masses else _with_mass(o, masses[o.id])
        _object_geoms(b, o2, friction.get(o.id, 1.0), mujoco, hollow_ok=o.id not in inside_at_start)
    xml = panda_xml()
    for a in robot.arms:
        frame = w.add_frame(pos=[a.base.x, a.base.y, a.base.z], quat=_quat_wxyz(a.base.yaw))
        # one spec per arm: attaching moves the body out of its spec (mujoco >= 3.3), so a second arm needs its own
        frame.attach_body(mujoco.MjSpec.from_string(xml).body("panda0_link0"), f"{a.name}/", "")
    for b in spec.bodies:
        if "/" in b.name:
            b.gravcomp = 1
    # MuJoCo takes the larger friction of two touching geoms: the finger pads get FINGER_FRICTION, below every
    # object's, so that an object's own (drawn) friction decides whether it slips
    for gm in spec.geoms:
        if "finger" in gm.parent.name:
            gm.friction = [FINGER_FRICTION, 0.02, 0.0001]  # torsional: a ~2 cm pad
            # The kitchen model's soft finger contacts (solimp 0.8-0.9) let a 10 N squeeze sink the pads ~6 mm
            # into a 20 mm marker, which then rides down onto the round fingertips and slips out: stiffen them
            gm.solimp[:3] = FINGER_SOLIMP
            gm.solref[:2] = FINGER_SOLREF
    # A force-limited squeeze, as the Franka hand's grasp action: the servo saturates at the profile's force
    for ac in spec.actuators:
        if ac.name.endswith("gripper_finger_joint"):
            ac.gainprm[0] = FINGER_KP
            ac.biasprm[1] = -FINGER_KP
            ac.forcerange = [-robot.force, robot.force]
    model = spec.compile()
    data = mujoco.MjData(model)
    sub = max(1, int(round(CTRL_DT / model.opt.timestep)))
    bid = {o.id: model.body(f"obj:{o.id}").id for o in plan.current.objects}
    iks = {a.name: ArmIK(mujoco, mink, a) for a in robot.arms}
    qadr = {a.name: [model.joint(f"{a.name}/robot:panda0_joint{i}").qposadr[0] for i in range(1, 8)]
            for a in robot.arms}
    fadr = {a.name: [model.joint(f"{a.name}/robot:panda0_finger_joint{i}").qposadr[0] for i in (1, 2)]
            for a in robot.arms}
    act = {a.name: [model.actuator(f"{a.name}/panda0_joint{i}").id for i in range(1, 8)] for a in robot.arms}
    fact = {a.name: [model.actuator(f"{a.name}/r_gripper_finger_joint").id,
                     model.actuator(f"{a.name}/l_gripper_finger_joint").id] for a in robot.arms}
    site = {a.name: model.site(f"{a.name}/{_TCP}").id for a in robot.arms}
    # With several arms each waits parked over its own edge (the ready pose hovers over the middle of the desk,
    # where the other arm works) until a step needs it.
    parked = {a.name: len(robot.arms) > 1 for a in robot.arms}
    for a in robot.arms:
        q0 = iks[a.name].park if parked[a.name] else iks[a.name].ready
        data.qpos[qadr[a.name]] = q0
        data.ctrl[act[a.name]] = q0
        q = iks[a.name].cfg.q.copy()
        q[:7] = q0
        iks[a.name].cfg.update(q)
        data.ctrl[fact[a.name]] = 0.04
    mujoco.mj_forward(model, data)
    tick = frames(mujoco, model, data) if frames is not None else None

    obj_of_body = {b: oid for oid, b in bid.items()}
    is_arm = np.array(["/" in model.body(b).name for b in range(model.nbody)])
    is_obj = np.zeros(model.nbody, dtype=bool)
    is_obj[list(bid.values())] = True
    hits: dict[str, str] = {}  # object -> the arm body that first touched it during this step
    current: list[str] = [""]

    def physics(n: int = 1) -> None:
        for _ in range(n * sub):
            mujoco.mj_step(model, data)
            if tick is not None:
                tick()
        # which arm link touched an object other than the one being moved (once per control tick)
        if data.ncon:
            b = model.geom_bodyid[data.contact.geom[:data.ncon]]
            for ob, other in ((b[:, 0], b[:, 1]), (b[:, 1], b[:, 0])):
                for k in np.flatnonzero(is_obj[ob] & is_arm[other]):
                    oid = obj_of_body[int(ob[k])]
                    if oid != current[0]:
                        hits.setdefault(oid, model.body(int(other[k])).name)

    def tcp(arm: str) -> np.ndarray:
        return data.site_xpos[site[arm]].copy()

    def go(arm: str, p, yaw: float, speed: float, settle: bool = True, planned: DryRun | None = None) -> float:
        """Move the TCP in a straight line to p; returns the IK error at p (kinematic copy).  ``planned``: the
        dry run of this very move (its first move is played back, then dropped from it), else IK solves live."""
        ik = iks[arm]
        target = tool_target(mink, *p, yaw)
        last = np.array(data.ctrl[act[arm]])
        if planned is not None:
            qs, ik_error, end = planned.joints.pop(0), planned.errors.pop(0), planned.ends.pop(0)
            ik.cfg.update(end)
        else:
            qs, ik_error = ik.path(target, speed), None
        for q in qs:
            # The servos follow at most ~0.9 rad/s (force limit over joint damping) and a straight tool line can
            # need a fast swing of the redundant joints: split such a tick so that no joint target moves faster
            # than JOINT_SPEED, else the arm lags off the line (and lands a finger on the object)
            k = max(1, int(math.ceil(float(np.max(np.abs(q - last))) / (JOINT_SPEED * CTRL_DT))))
            for j in range(1, k + 1):
                data.ctrl[act[arm]] = last + (q - last) * (j / k)
                physics()
            last = q
        if settle:
            for _ in range(100):
                if np.linalg.norm(tcp(arm) - np.asarray(p)) < REACHED:
                    break
                physics()
        return ik.error(target) if ik_error is None else ik_error

    def home(arm: str, park: bool = False) -> None:
        """Joint-space move of the arm (and its kinematic copy) to the ready posture (or the parking one), at
        JOINT_SPEED."""
        ik = iks[arm]
        q0, q1 = np.array(data.ctrl[act[arm]]), (ik.park if park else ik.ready)
        k = max(1, int(math.ceil(float(np.max(np.abs(q1 - q0))) / (JOINT_SPEED * CTRL_DT))))
        for j in range(1, k + 1):
            u = j / k
            data.ctrl[act[arm]] = q0 + (q1 - q0) * (u * u * (3 - 2 * u))
            physics()
        physics(int(0.2 / CTRL_DT))
        q = ik.cfg.q.copy()
        q[:7] = q1
        ik.cfg.update(q)
        parked[arm] = park

    def fingers(arm: str, opening: float, seconds: float) -> None:
        data.ctrl[fact[arm]] = opening / 2
        physics(max(1, int(round(seconds / CTRL_DT))))

    def where(oid: str) -> np.ndarray:
        return data.xpos[bid[oid]].copy()

    def in_hand(arm: str, oid: str) -> np.ndarray:
        """The object's centre in the tool frame (so that turning the wrist is not counted as slip)."""
        rot = data.site_xmat[site[arm]].reshape(3, 3)
        return rot.T @ (where(oid) - tcp(arm))

    outcomes: list[StepOutcome] = []
    physics(int(0.2 / CTRL_DT))
    tgt = {o.id: o for o in plan.goal.objects}
    state = {o.id: o for o in plan.current.objects}
    t_wall = time.perf_counter()
    for n, s in enumerate(plan.steps, start=1):
        o = state[s.object]
        placed = tgt[s.object].moved(s.place.x, s.place.y) if s.kind == "goal" else o.moved(s.place.x, s.place.y)
        g = grasp_for(o, robot)
        gp = grasp_for(placed, robot)
        zp = s.pick.z - height(o) / 2 + g.tcp_height
        zq = s.place.z - height(o) / 2 + g.tcp_height
        # the planner's choice (profiles.arm_for), so that the verdict in the plan is about the arm that moves
        chosen = arm_for(robot, (s.pick.x, s.pick.y, zp), (s.place.x, s.place.y, zq))
        arm = None if chosen is None else chosen.name
        bad = grasp_problem(o, robot)
        before = {k: where(k) for k in bid if k != s.object}
        current[0] = s.object
        hits.clear()
        if arm is None or bad is not None:
            out = "unreachable" if arm is None else bad.split(":")[0]
            outcomes.append(StepOutcome(n, s.object, arm, out, detail=bad or "no arm reaches both ends"))
            state[s.object] = placed
            if on_step:
                on_step(n, len(plan.steps))
            continue
        for other in robot.arms:
            if other.name != arm and not parked[other.name]:
                home(other.name, park=True)
        parked[arm] = False
        # carry height: the object's bottom lifted by the plan's approach height above the higher end, plus
        # CARRY_MARGIN for what the plan does not model (servo lag, a swinging load, the arm's own links)
        travel = max(s.pick.z, s.place.z) - height(o) / 2 + s.approach + g.tcp_height + CARRY_MARGIN
        dx, dy = rng.normal(0.0, pick_noise, 2) if pick_noise > 0 else (0.0, 0.0)
        px, py = s.pick.x + dx, s.pick.y + dy
        # A top-down grasp and the same grasp turned by a half turn are equivalent; which one IK can follow
        # depends on where the wrist is.  A kinematic dry run of the pick, then of the place, chooses.
        ik = iks[arm]

        def moves_to(x, y, z, yw, up=()):
            """The controller's moves (below) from travel height down to (x, y, z), then up through ``up``."""
            return ([(tool_target(mink, x, y, travel, yw), SPEED),
                     (tool_target(mink, x, y, min(travel, z + NEAR), yw), SPEED), (tool_target(mink, x, y, z, yw), SLOW)]
                    + [(tool_target(mink, x, y, u, yw), v) for u, v in up])

        def pick_targets(y):
            return moves_to(px, py, zp, y, ((min(travel, zp + NEAR), SLOW), (travel, SPEED)))

        def choose():
            # the first twin that a dry run solves (usually the first: one pick and one place replica); the place
            # is dry-run from where the pick's dry run ends, and the controller plays both back
            y1 = g.axis_yaw
            pick = ik.dry_run(pick_targets(y1), IK_LIMIT)
            if pick.worst > IK_LIMIT:
                y1 = g.axis_yaw + math.pi
                pick = ik.dry_run(pick_targets(y1), IK_LIMIT)
            if pick.worst > IK_LIMIT:
                return y1, y1, pick.worst, pick
            q0 = ik.cfg.q.copy()
            ik.cfg.update(pick.ends[-1])
            try:
                for y2 in (gp.axis_yaw, gp.axis_yaw + math.pi):
                    place = ik.dry_run(moves_to(s.place.x + dx, s.place.y + dy, zq + 0.002, y2), IK_LIMIT)
                    if place.worst <= IK_LIMIT:
                        break
            finally:
                ik.cfg.update(q0)
            both = pick + place
            return y1, y2, both.worst, both

        yaw, yaw_place, dry, planned = choose()
        if dry > IK_LIMIT:
            # From where the arm is, straight moves run into joint limits: go back to the ready posture in joint
            # space (a straight tool line from a tangled posture can fail too) and choose again from there.
            home(arm)
            yaw, yaw_place, dry, planned = choose()
        if dry > IK_LIMIT:
            # not attempted: a move IK cannot follow would only drag the hand through the desk
            outcomes.append(StepOutcome(n, s.object, arm, "unreachable", ik_error_m=dry,
                                        detail=f"IK cannot follow the pick and place: misses by {dry * 1000:.1f} mm"))
            state[s.object] = placed
            if on_step:
                on_step(n, len(plan.steps))
            continue
        ik_err = 0.0
        ik_err = max(ik_err, go(arm, (px, py, travel), yaw, SPEED, settle=False, planned=planned))
        fingers(arm, g.opening, OPEN_TIME)
        # fast down to just above the object, slow for the last stretch
        go(arm, (px, py, min(travel, zp + NEAR)), yaw, SPEED, planned=planned)
        ik_err = max(ik_err, go(arm, (px, py, zp), yaw, SLOW, planned=planned))
        if ik_err > IK_LIMIT:
            outcomes.append(StepOutcome(n, s.object, arm, "unreachable", ik_error_m=ik_err,
                                        detail=f"IK misses the grasp by {ik_err * 1000:.1f} mm"))
            go(arm, (px, py, travel), yaw, SPEED)
            state[s.object] = placed
            continue
        tracking = float(np.linalg.norm(tcp(arm) - np.array([px, py, zp])))
        model.actuator_forcerange[fact[arm]] = [-g.force, g.force]  # this grasp's squeeze (see grasp_for)
        fingers(arm, 0.0, CLOSE_TIME)
        gap = float(sum(data.qpos[fadr[arm]]))
        rel0 = in_hand(arm, s.object)
        z_before = where(s.object)[2]
        go(arm, (px, py, min(travel, zp + NEAR)), yaw, SLOW, settle=False, planned=planned)
        go(arm, (px, py, travel), yaw, SPEED, settle=False, planned=planned)
        lifted = where(s.object)[2] - z_before
        result = None
        missed = ""
        if gap < 0.003 or lifted < 0.5 * (travel - zp):
            result = "missed"
            missed = (f"fingers closed to {gap * 1000:.1f} mm on a {g.width * 1000:.0f} mm grasp; lifted "
                      f"{lifted * 1000:.0f} of {(travel - zp) * 1000:.0f} mm")
        if result is None:
            qx, qy = s.place.x + dx, s.place.y + dy
            go(arm, (qx, qy, travel), yaw_place, SPEED, settle=False, planned=planned)
            go(arm, (qx, qy, min(travel, zq + 0.002 + NEAR)), yaw_place, SPEED, planned=planned)
            # slip is the load's shift in the hand over the carry, measured before the set-down, where the
            # desk pushing the object up into the fingers is not slip (a bad set-down shows in the final error)
            rel1 = in_hand(arm, s.object)
            slip = float(np.linalg.norm(rel1 - rel0))
            ik_err = max(ik_err, go(arm, (qx, qy, zq + 0.002), yaw_place, SLOW, planned=planned))
            if slip > 0.05:
                result = "dropped"
        else:
            slip = None
        fingers(arm, g.opening, OPEN_TIME)
        here = tcp(arm)
        go(arm, (here[0], here[1], here[2] + NEAR), yaw_place, SLOW, settle=False)
        go(arm, (here[0], here[1], travel), yaw_place, SPEED, settle=False)
        physics(10)
        final = where(s.object)
        err = math.hypot(final[0] - s.place.x, final[1] - s.place.y)
        moved = {k: float(math.hypot(*(where(k) - p0)[:2])) for k, p0 in before.items()}
        knocked = {k: v for k, v in moved.items() if v > KNOCK_LIMIT}
        if result is None:
            if slip > SLIP_LIMIT or err > PLACE_LIMIT:
                result = "slipped"
            elif knocked:
                result = "knocked"
            elif ik_err > IK_LIMIT:
                result = "unreachable"
            else:
                result = "ok"
        detail = "; ".join([missed] * bool(missed) + [f"{k} touched by {v}" for k, v in sorted(hits.items())])
        outcomes.append(StepOutcome(n, s.object, arm, result, slip, err, knocked, ik_err, detail, tracking))
        state[s.object] = placed
        if on_step:
            on_step(n, len(plan.steps))
    # park the arms and let the desk settle
    physics(int(0.3 / CTRL_DT))
    final = {oid: tuple(float(v) for v in data.xpos[b]) for oid, b in bid.items()}
    tilt = {}
    for oid, b in bid.items():
        rot = data.xmat[b].reshape(3, 3)
        if primitive(state[oid]).axis == "x":  # a lying cylinder may roll: its tilt is its axis off the desk plane
            tilt[oid] = math.degrees(math.asin(min(1.0, abs(float(rot[2, 0])))))
        else:
            tilt[oid] = math.degrees(math.acos(max(-1.0, min(1.0, float(rot[2, 2])))))
    ik_ms = [t * 1000 for ik in iks.values() for t in ik.times]
    return ArmRun(final, tilt, outcomes, float(data.time), time.perf_counter() - t_wall, ik_ms)


def _with_mass(o, m: float):
    from dataclasses import replace

    return replace(o, mass=m)
