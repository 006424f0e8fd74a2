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

Per step the outcome is the first of these that applies (:data:`OUTCOMES`; every one that applies is listed
in :attr:`StepOutcome.problems` and explained in its ``detail``):

* not attempted: ``too_wide``/``too_flat``/``too_heavy`` (the gripper cannot hold it), ``unreachable`` (no arm
  reaches both ends, or IK misses a waypoint by > 1 mm), ``blocked`` (every planned trajectory is collision-checked
  before it runs, :class:`PathChecker`: the arm, or the object it carries, would hit an object, the desk or the
  other arm, at the plan's carry height and at each higher one tried);
* the object: ``missed`` (the fingers closed on nothing), ``dropped`` (lost on the way), ``slipped`` (moved
  > 5 mm in the hand over the carry), and the 3-D verdict on the set-down (:mod:`deskorg.robot.judge`):
  ``misplaced`` (> 2 cm off its place in the plane), ``not_contained`` (not inside the cup it goes IN, or not
  resting on the object it goes IN), ``unsupported`` (its bottom off the desk top), ``tilted`` (> 20 deg);
* its neighbours, watched every control tick over the whole move: ``knocked`` (one was displaced > 5 mm at any
  moment), ``touched`` (the hand or the carried object touched one, which moved less).

Only ``ok`` is a success.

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

from ..core.annotation import is_in
from ..core.domain import Scene
from ..core.geometry import centre
from ..errors import MissingExtraError
from .judge import Body, Solid, centres_and_tilts, rest_problems
from .mjutil import import_mujoco
from .motion import NoRoute, plan_route, time_parameterise
from .planner import APPROACH_HEIGHT, Plan
from .profiles import Arm, RobotProfile, arm_for, grasp_for, grasp_problem, height, mass, primitive, tcp_xy
from .profiles import friction as object_friction

#: control period (s): one IK solve and one servo target per tick
CTRL_DT = 0.01
#: IK iterations per control tick (fewer save time but let the solution stray from the line mid-move: with two,
#: one 5-can demo run swung the hand down onto a can between two waypoints that both solved)
IK_ITERS = 3
#: a straight move's IK knots are this far apart (m) along its line (see ArmIK.path)
KNOT = 0.01
#: whether a transit or carry that cannot go straight is routed in joint space (the benchmark turns it off for
#: its straight-only baseline)
ROUTE = True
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
#: a step's outcomes, the first that applies naming it
OUTCOMES = ("too_wide", "too_flat", "too_heavy", "unreachable", "blocked", "missed", "dropped", "slipped", "misplaced",
            "not_contained", "unsupported", "tilted", "knocked", "touched", "ok")
#: control ticks the desk settles after a step's retreat, before the step is judged
STEP_SETTLE = 20
#: a cup's wall and base thickness (m)
CUP_WALL = 0.004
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
        raise MissingExtraError("--robot panda (the Panda model from gymnasium-robotics)", "robot", "gymnasium_robotics")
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


#: the standard Franka hand (franka_description; MuJoCo Menagerie's panda): the TCP (``panda_hand_tcp``) is
#: 0.1034 m beyond the flange, which is 0.107 m beyond link 7; each finger's body starts 0.0584 m beyond the flange
#: and carries a rubber pad 17 x 17 mm whose face is 1.5 mm off the centre plane with the fingers shut, spanning
#: 36-53 mm along the finger: the pads end 8 mm beyond the TCP.
HAND_TCP = 0.107 + 0.1034
FINGER_BASE = 0.107 + 0.0584
#: (half sizes, centre) in the left finger's frame (y: its closing direction); the right finger mirrors y
FINGER_GEOMS = (((0.0105, 0.006, 0.0185), (0.0, 0.0135, 0.0185)),  # the finger's body
                ((0.0085, 0.004, 0.0085), (0.0, 0.0055, 0.0445)))  # its pad
PAD_END = FINGER_BASE + 0.0445 + 0.0085 - HAND_TCP


def _franka_fingers(chain: str) -> str:
    """The kitchen model's finger collision geoms (capsules reaching 50 mm beyond its TCP site, ~4 cm longer than
    the real finger) replaced by the standard hand's finger and pad boxes (:data:`FINGER_GEOMS`), and its TCP site
    put where ``panda_hand_tcp`` is."""
    chain = re.sub(r"\s*<geom size=\"[^\"]*\" (?:fromto|pos)=[^>]*/>", "", chain)
    for name, sign in (("panda0_leftfinger", 1), ("panda0_rightfinger", -1)):
        geoms = "".join(f'<geom type="box" size="{a} {b} {c}" pos="{x} {sign * y} {z}"/>'
                        for (a, b, c), (x, y, z) in FINGER_GEOMS)
        chain = re.sub(rf'(<body name="{name}"[^>]*>)', lambda m: m.group(1) + geoms, chain)
    return chain.replace("<site name='end_effector' pos='0 0 .210'", f"<site name='end_effector' pos='0 0 {HAND_TCP}'")


def panda_xml() -> str:
    """One Panda as a standalone MJCF string (meshes by absolute path), with the standard Franka hand's finger
    geometry and TCP (:func:`_franka_fingers`)."""
    d = panda_assets()
    assets = _include(d, "assets.xml").replace('meshdir="franka_assets/meshes"', f'meshdir="{d / "meshes"}"')
    chain = _franka_fingers(_include(d, "chain.xml"))
    if chain.count('<geom type="box"') != 4 or f"pos='0 0 {HAND_TCP}'" not in chain:
        raise RuntimeError(f"the Panda model at {d} has changed: its fingers or TCP site were not found")
    return (f'<mujoco model="panda">{assets}<worldbody>{chain}</worldbody>'
            f'{_include(d, "actuator.xml")}</mujoco>')


def _quat_wxyz(yaw: float) -> list[float]:
    return [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]


def _object_geoms(body, o, friction: float, mujoco, hollow_ok: bool) -> None:
    """Add the object's geoms to ``body`` (its frame at the object's primitive centre, yaw applied).

    They outrank the pads and the desk (``priority``): MuJoCo then takes a contact's friction, condim and
    impedance from the object alone (equal priorities would take the larger friction, a floor under slippery
    objects), so they carry what the pad contacts need: torsional friction over a ~2 cm pad, the pads' stiff
    impedance (FINGER_SOLIMP, FINGER_SOLREF)."""
    p = primitive(o)
    m = mass(o)
    rgba = {"red": [0.84, 0.15, 0.16, 1], "blue": [0.12, 0.47, 0.71, 1], "black": [0.2, 0.2, 0.2, 1],
            "green": [0.17, 0.63, 0.17, 1], "yellow": [0.95, 0.78, 0.06, 1]}.get(o.color, [0.63, 0.63, 0.63, 1])
    # condim 6 adds rolling friction: without it a released marker (a lying cylinder) rolls away on the smallest push
    kw = dict(friction=[friction, 0.02, 0.002 if p.type == "cylinder" and p.axis == "x" else 0.0005], rgba=rgba,
              condim=6, priority=1, solimp=list(FINGER_SOLIMP) + [0.5, 2.0], solref=list(FINGER_SOLREF))
    G = mujoco.mjtGeom
    if p.type == "cylinder" and p.axis == "z" and p.hollow and hollow_ok:
        # a cup: a base and a ring of wall panels
        h, r = p.dimensions
        wall, n = CUP_WALL, 16
        body.add_geom(type=G.mjGEOM_CYLINDER, size=[r, wall / 2, 0], pos=[0, 0, -h / 2 + wall / 2], mass=m * 0.3, **kw)
        half = r * math.tan(math.pi / n) + 0.001
        for k in range(n):
            a = 2 * math.pi * k / n
            body.add_geom(type=G.mjGEOM_BOX, size=[wall / 2, half, h / 2],
                          pos=[(r - wall / 2) * math.cos(a), (r - wall / 2) * math.sin(a), 0],
                          quat=_quat_wxyz(a), mass=m * 0.7 / n, **kw)
    elif p.type == "cylinder" and p.axis == "z":
        h, r = p.dimensions
        body.add_geom(type=G.mjGEOM_CYLINDER, size=[r, h / 2, 0], mass=m, **kw)
    elif p.type == "cylinder":  # lying along the body's x
        length, r = p.dimensions
        body.add_geom(type=G.mjGEOM_CYLINDER, size=[r, length / 2, 0],
                      quat=[math.cos(math.pi / 4), 0, math.sin(math.pi / 4), 0], mass=m, **kw)
    else:
        lx, ly, lz = p.dimensions
        body.add_geom(type=G.mjGEOM_BOX, size=[lx / 2, ly / 2, lz / 2], mass=m, **kw)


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
                "plan_s": None if self.plan_s is None else round(self.plan_s, 4), "routed": list(self.routed)}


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
        ``speed`` (smoothstep timing), then a few more solves at the target to converge.  IK is solved at knots
        :data:`KNOT` apart along the line and the joints interpolated between them per tick (solving every tick,
        0.3-3 mm apart, cost 5-30x the solves for the same line: the chord of a 1 cm knot strays < 0.1 mm)."""
        start = self.tcp()
        dist = float(np.linalg.norm(target.translation() - start.translation()))
        # smoothstep peaks at 1.5x the mean speed: stretch the move so that the peak is ``speed``
        n = max(1, int(math.ceil(1.5 * dist / (speed * CTRL_DT))))
        k = max(1, min(n, int(math.ceil(dist / KNOT))))
        self.stray = 0.0
        a, b = start.translation(), target.translation()
        vertical = math.hypot(float(a[0] - b[0]), float(a[1] - b[1])) < IK_LIMIT
        knots = [self.cfg.q[:7].copy()]
        for j in range(1, k + 1):
            waypoint = start.interpolate(target, j / k)
            knots.append(self.solve(waypoint))
            self.stray = max(self.stray, self._stray(waypoint, vertical))
        for i in range(1, n + 1):
            u = i / n
            # zero speed at both ends, so the load is not jerked out of the fingers
            x = u * u * (3 - 2 * u) * k
            j = min(k - 1, int(x))
            yield knots[j] + (knots[j + 1] - knots[j]) * (x - j)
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


def tool_target(mink, x: float, y: float, z: float, closing_yaw: float):
    """The SE3 of a top-down TCP at (x, y, z) whose fingers close along ``closing_yaw``."""
    zax = np.array([0.0, 0.0, -1.0])
    yax = np.array([math.cos(closing_yaw), math.sin(closing_yaw), 0.0])
    xax = np.cross(yax, zax)
    rot = mink.SO3.from_matrix(np.stack([xax, yax, zax], axis=1))
    return mink.SE3.from_rotation_and_translation(rot, np.array([x, y, z]))


@dataclass
class ArmRun:
    """The arm simulation's raw result: per-step outcomes, timings, and each object's
    :class:`~deskorg.robot.judge.Body` at the end (for the 3-D verdict), its final pose and tilt derived from it."""

    steps: list[StepOutcome]
    sim_time: float
    wall_time: float
    ik_ms: list[float]
    bodies: dict[str, Body] = field(default_factory=dict, repr=False)
    #: per step that ran (1-based), its validated motion (:func:`motion_record`)
    motions: dict[int, dict] = field(default_factory=dict, repr=False)

    @property
    def final(self) -> dict[str, tuple[float, float, float]]:
        """Each object's centre at the end."""
        return centres_and_tilts(self.bodies)[0]

    @property
    def tilt_deg(self) -> dict[str, float]:
        """Each object's tilt (degrees) at the end."""
        return centres_and_tilts(self.bodies)[1]


def solid_for(o, hollow: bool) -> Solid:
    """The :class:`~deskorg.robot.judge.Solid` that :func:`_object_geoms` builds for ``o`` (``hollow``: it was
    built as a cup)."""
    p = primitive(o)
    if p.type == "cylinder" and p.axis == "z":
        h, r = p.dimensions
        return Solid("cylinder", (r, h / 2), 2, hollow, CUP_WALL if hollow else 0.0)
    if p.type == "cylinder":
        length, r = p.dimensions
        return Solid("cylinder", (r, length / 2), 0)
    lx, ly, lz = p.dimensions
    return Solid("box", (lx / 2, ly / 2, lz / 2))


@dataclass
class World:
    """The MuJoCo model of a plan's desk, objects and arms, with the ids the controller needs."""

    mujoco: object
    model: object
    data: object
    bid: dict[str, int]
    solids: dict[str, Solid]
    qadr: dict[str, list[int]]
    fadr: dict[str, list[int]]
    act: dict[str, list[int]]
    fact: dict[str, list[int]]
    site: dict[str, int]

    def body(self, oid: str) -> Body:
        b = self.bid[oid]
        return Body(self.solids[oid], self.data.xpos[b].copy(), self.data.xmat[b].reshape(3, 3).copy())


def build_world(mujoco, scene: Scene, robot: RobotProfile, friction: dict[str, float],
                masses: dict[str, float]) -> World:
    """The desk slab, every object of ``scene`` (the desk as it physically is) as a free body at rest, and
    ``robot``'s arms at their mounts (gravity-compensated, finger pads stiffened, the squeeze force-limited)."""
    from .planner import resting_heights

    desk = scene.desk
    z0 = resting_heights(scene)
    # a container with something resting IN it at the start is built solid: the planner rests that on its top
    inside_at_start = {o.id for o in scene.objects for b in scene.objects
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
    solids = {}
    for o in scene.objects:
        p = primitive(o)
        b = w.add_body(name=f"obj:{o.id}", pos=[p.x, p.y, z0[o.id]], quat=_quat_wxyz(p.yaw))
        b.add_freejoint()
        o2 = o if o.id not in masses else _with_mass(o, masses[o.id])
        hollow_ok = o.id not in inside_at_start
        _object_geoms(b, o2, friction.get(o.id, object_friction(o)), mujoco, hollow_ok=hollow_ok)
        solids[o.id] = solid_for(o, p.hollow and hollow_ok and p.type == "cylinder" and p.axis == "z")
    xml = panda_xml()
    for a in robot.arms:
        frame = w.add_frame(pos=[a.base.x, a.base.y, a.base.z], quat=_quat_wxyz(a.base.yaw))
        # one spec per arm: attaching moves the body out of its spec (mujoco >= 3.3), so a second arm needs its own
        frame.attach_body(mujoco.MjSpec.from_string(xml).body("panda0_link0"), f"{a.name}/", "")
    for b in spec.bodies:
        if "/" in b.name:
            b.gravcomp = 1
    # MuJoCo takes the larger friction of two touching geoms of equal priority: the objects' geoms have the higher
    # priority (_object_geoms), so an object's own friction (its material against the pads and the desk) governs its
    # contacts with the pads and the desk, however low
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
    names = [a.name for a in robot.arms]
    return World(
        mujoco, model, data, {o.id: model.body(f"obj:{o.id}").id for o in scene.objects}, solids,
        {a: [model.joint(f"{a}/robot:panda0_joint{i}").qposadr[0] for i in range(1, 8)] for a in names},
        {a: [model.joint(f"{a}/robot:panda0_finger_joint{i}").qposadr[0] for i in (1, 2)] for a in names},
        {a: [model.actuator(f"{a}/panda0_joint{i}").id for i in range(1, 8)] for a in names},
        {a: [model.actuator(f"{a}/r_gripper_finger_joint").id, model.actuator(f"{a}/l_gripper_finger_joint").id]
         for a in names},
        {a: model.site(f"{a}/{_TCP}").id for a in names})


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
        ik, d, act = self.iks[arm], self.w.data, self.w.act[arm]
        target = tool_target(self.mink, *p, yaw)
        last = np.array(d.ctrl[act])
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
                d.ctrl[act] = last + (q - last) * (j / k)
                self.physics()
            last = q
        if settle:
            for _ in range(100):
                if np.linalg.norm(self.tcp(arm) - np.asarray(p)) < REACHED:
                    break
                self.physics()
        return ik.error(target) if ik_error is None else ik_error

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
        for q in path:
            d.ctrl[act] = q
            self.physics()
        self.physics(int(0.2 / CTRL_DT))
        q = ik.cfg.q.copy()
        q[:7] = q1
        ik.cfg.update(q)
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


#: a predicted contact deeper than this (m) is a collision (shallower ones are within MuJoCo's contact margin)
PENETRATION = 0.0005
#: how far (m) beside a blocked move's middle, in turn, a detour through one point is tried (ArmIK-solved, level)
DETOURS = (0.08, -0.08, 0.14, -0.14, 0.20, -0.20)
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
#: the planned moves of a step, by name (the dry run's order: down to the pick and back up, across, down)
MOVE_NAMES = ("transit", "descent", "grasp", "lift", "lift", "carry", "descent to the place", "set-down",
              "retreat", "retreat")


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
        site = w.site[arm]
        qadr = w.qadr[arm]
        hb = None if held is None else w.bid[held[0]]
        hadr = None if held is None else m.jnt_qposadr[m.body_jntadr[hb]]
        ignore_b = {w.bid[k] for k in ignore}
        allowed_b = {w.bid[k] for k in allowed}
        quat = np.zeros(4)

        def hit(q) -> str | None:
            d.qpos[:] = qpos
            d.qpos[qadr] = q
            mj.mj_kinematics(m, d)
            if held is not None:
                rot = d.site_xmat[site].reshape(3, 3)
                if -rot[2, 2] < HELD_COS:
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
        return None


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
        q = q_start.copy()
        q[:7] = ik.ready
        ik.cfg.update(q)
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
                    allowed) -> StepMotion:
        """The step's whole motion at carry height ``travel``, planned and collision-checked before anything runs:
        the pick leg (either twin of the top-down grasp), the place leg carrying the object, the retreat."""
        mink = self.ctl.mink
        (px, py, zp), (qx, qy, zq) = pick, place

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
        for y1 in twins(yaws[0], math.atan2(float(rot[1, 1]), float(rot[0, 1]))):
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
        try:
            place_run, fail = None, ("unreachable", "no grasp twin solves", 0.0)
            for y2 in twins(yaws[1], y1):
                place_run, info2 = self._leg(n, arm, ik, down(qx, qy, zq, y2), MOVE_NAMES[5:8], held=held_at(y1),
                                             ignore={s.object}, allowed=allowed)
                if place_run is not None:
                    break
                fail = info2 if fail[0] == "unreachable" else fail
            if place_run is None:
                return StepMotion(False, travel, outcome=fail[0],
                                  why=f"{fail[1]} (carry {travel * 1000:.0f} mm up)", ik_miss=fail[2])
            ik.cfg.update(place_run.ends[-1])
            retreat = ik.dry_run([(at(qx, qy, zq + NEAR, y2), SLOW), (at(qx, qy, travel, y2), SPEED)], IK_LIMIT)
        finally:
            ik.cfg.update(q0)
        if retreat.worst > IK_LIMIT:
            return StepMotion(False, travel, outcome="unreachable", ik_miss=retreat.worst,
                              why=f"IK cannot follow the retreat: misses by {retreat.worst * 1000:.1f} mm")
        hit = self.ctl.checker.first_hit(arm, retreat.joints, ignore={s.object})
        if hit is not None:
            return StepMotion(False, travel, outcome="blocked",
                              why=f"on the {MOVE_NAMES[8 + hit[0]]}, {hit[1]} (carry {travel * 1000:.0f} mm up)")
        routed += ("carry",) if info2 else ()
        up_p, up_q = min(travel, zp + NEAR), min(travel, zq + NEAR)
        targets = ((px, py, travel, y1), (px, py, up_p, y1), (px, py, zp, y1), (px, py, up_p, y1), (px, py, travel, y1),
                   (qx, qy, travel, y2), (qx, qy, up_q, y2), (qx, qy, zq, y2), (qx, qy, zq + NEAR, y2),
                   (qx, qy, travel, y2))
        return StepMotion(True, travel, y1, y2, pick_run + place_run, retreat, routed, names=MOVE_NAMES,
                          targets=targets)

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
        self.plan_s = None
        try:
            self.motion = None
            out = self._run(n, s, o, placed)
            out.plan_s = self.plan_s
            if self.motion is not None:
                out.routed = list(self.motion.routed)
                self.records[n]["outcome"] = out.outcome
            return out
        finally:
            self.state[s.object] = placed

    def _run(self, n, s, o, placed) -> StepOutcome:
        ctl, robot, mink = self.ctl, self.robot, self.ctl.mink
        # the plan's grasp (its turn from the default top-down grasp: profiles.grasp_candidates)
        g = grasp_for(o, robot, s.grasp_turn, s.grasp_kind)
        gp = grasp_for(placed, robot, s.grasp_turn, s.grasp_kind)
        # the TCP's offset from the object's centre (a rim grasp's, over the cup's wall)
        ox, oy = tcp_xy(0.0, 0.0, g)
        qox, qoy = tcp_xy(0.0, 0.0, gp)
        zp = s.pick.z - height(o) / 2 + g.tcp_height
        zq = s.place.z - height(o) / 2 + g.tcp_height
        # the planner's choice (profiles.arm_for), so that the verdict in the plan is about the arm that moves
        chosen = arm_for(robot, (s.pick.x + ox, s.pick.y + oy, zp), (s.place.x + qox, s.place.y + qoy, zq))
        arm = None if chosen is None else chosen.name
        bad = grasp_problem(o, robot, g)
        if bad is not None:  # what the hand cannot hold is its own outcome, reachable or not
            return StepOutcome(n, s.object, arm, bad.split(":")[0], detail=bad)
        if arm is None:
            return StepOutcome(n, s.object, None, "unreachable", detail="no arm reaches both ends")
        support = self.support_of(s.object, s)
        # what it stands on now (or holds) and what it goes IN are not neighbours it may not touch
        allowed = {k for k, v in self.state.items() if k != s.object and (is_in(o, v) or is_in(v, o))}
        allowed |= set(self.inside.get(s.object, ())) if s.kind == "goal" else set()
        ctl.watch(s.object, allowed)
        ctl.log.clear()
        for other in ctl.iks:
            if other != arm and not ctl.parked[other]:
                why = ctl.home(other, park=True)
                if why is not None:
                    return StepOutcome(n, s.object, arm, "blocked", detail=f"the {other} arm is in the way and "
                                       f"cannot move off: {why}", problems=["blocked"])
        ctl.parked[arm] = False
        # carry height: the object's bottom lifted by the plan's approach height above the higher end, plus
        # CARRY_MARGIN for what the plan does not model (servo lag, a swinging load, the arm's own links)
        base_travel = max(s.pick.z, s.place.z) - height(o) / 2 + s.approach + g.tcp_height + CARRY_MARGIN
        travel = base_travel
        dx, dy = self.rng.normal(0.0, self.pick_noise, 2) if self.pick_noise > 0 else (0.0, 0.0)
        px, py = s.pick.x + ox + dx, s.pick.y + oy + dy
        qx, qy = s.place.x + qox + dx, s.place.y + qoy + dy
        ik = ctl.iks[arm]
        # what the hand holds over the carry: the object at its pose relative to the grasp pose
        obj_now = ctl.w.body(s.object)

        def held_at(yw):
            tf = tool_target(mink, px, py, zp, yw)
            rot = tf.rotation().as_matrix()
            return (s.object, rot.T @ (obj_now.pos - tf.translation()), rot.T @ obj_now.rot)

        # carry heights tried in turn: the plan's, then (when the plan raised it to clear the tallest object on
        # the desk) the nominal one above the higher end, where a route goes around what it would not clear
        nominal = max(s.pick.z, s.place.z) - height(o) / 2 + min(s.approach, APPROACH_HEIGHT) + g.tcp_height \
            + CARRY_MARGIN
        travels = [base_travel] + ([nominal] if nominal < base_travel - 0.01 else [])
        t_plan = time.perf_counter()
        motion = None
        for travel in travels:
            motion = self.plan_motion(n, arm, s, ik, travel, (px, py, zp), (qx, qy, zq + 0.002),
                                      (g.axis_yaw, gp.axis_yaw), held_at, allowed)
            if motion.ok:
                break
        self.plan_s = time.perf_counter() - t_plan
        assert motion is not None
        if not motion.ok:
            # not attempted: IK cannot follow the moves (the hand would be dragged through the desk), or every
            # carry height tried collides and no joint-space route goes around
            if motion.outcome == "unreachable":
                return StepOutcome(n, s.object, arm, "unreachable", ik_error_m=motion.ik_miss, detail=motion.why)
            return StepOutcome(n, s.object, arm, "blocked", detail="the planned path collides: " + motion.why,
                               problems=["blocked"])
        travel, yaw, yaw_place, planned, retreat = (motion.travel, motion.yaw, motion.yaw_place, motion.run,
                                                    motion.retreat)
        self.motion = motion
        self.records[n] = motion_record(arm, motion, ctl.log, s.object, g, sorted(allowed))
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
            ctl.go(arm, (qx, qy, travel), yaw_place, SPEED, settle=False, planned=planned)
            ctl.go(arm, (qx, qy, min(travel, zq + 0.002 + NEAR)), yaw_place, SPEED, planned=planned)
            # slip is the load's shift in the hand over the carry, measured before the set-down, where the
            # desk pushing the object up into the fingers is not slip (a bad set-down shows in the final error)
            slip = float(np.linalg.norm(ctl.in_hand(arm, s.object) - rel0))
            ik_err = max(ik_err, ctl.go(arm, (qx, qy, zq + 0.002), yaw_place, SLOW, planned=planned))
            if slip > 0.05:
                problems.append(("dropped", f"shifted {slip * 1000:.0f} mm in the hand on the way"))
            elif slip > SLIP_LIMIT:
                problems.append(("slipped", f"shifted {slip * 1000:.1f} mm in the hand over the carry "
                                            f"(limit {SLIP_LIMIT * 1000:g} mm)"))
        ctl.fingers(arm, g.opening, OPEN_TIME)
        if not any(c == "missed" for c, _ in problems):
            # the planned retreat, checked with the rest before the step began (a missed grasp is already up)
            ctl.go(arm, (qx, qy, zq + 0.002 + NEAR), yaw_place, SLOW, settle=False, planned=retreat)
            ctl.go(arm, (qx, qy, travel), yaw_place, SPEED, settle=False, planned=retreat)
        ctl.physics(STEP_SETTLE)
        final = ctl.where(s.object)
        err = math.hypot(final[0] - s.place.x, final[1] - s.place.y)
        if not any(c in ("missed", "dropped") for c, _ in problems):
            # the 3-D verdict on the set-down: where, how high, how tilted, what holds it up
            sup = None if support is None else ctl.w.body(support)
            problems += rest_problems(ctl.w.body(s.object), (s.place.x, s.place.y), sup, support or "desk",
                                      limit=PLACE_LIMIT)
        if ik_err > IK_LIMIT:
            problems.append(("unreachable", f"IK misses the place by {ik_err * 1000:.1f} mm"))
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
        return StepOutcome(n, s.object, arm, result, slip, err, knocked, ik_err, detail, tracking,
                           [c for c, _ in problems])


def motion_record(arm: str, m: StepMotion, homes, oid: str, g, allowed) -> dict:
    """A step's validated motion as the simulator runs it, in the desk frame, for export
    (:func:`deskorg.robot.planfile.plan_to_dict`): ``segments`` in order, each a joint move (``type`` ``joint``:
    joint targets per control tick, routed or a joint-space move home), a straight tool move (``linear``: the same,
    plus its TCP goal ``(x, y, z, closing yaw)``), a gripper command, or an event on the object (``allow_touch``
    before the hand goes down beside it, ``attach`` once grasped, ``detach`` once let go, ``restore_touch`` after the
    retreat)."""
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
    segs += [move(0), {"name": "open", "type": "gripper", "arm": arm, "width": g.opening},
             {"name": "allow_touch", "type": "allow_touch", **touch}, move(1), move(2),
             {"name": "grasp", "type": "gripper", "arm": arm, "width": g.width, "force": g.force},
             {"name": "attach", "type": "attach", "arm": arm, "object": oid},
             move(3), move(4), move(5), move(6), move(7),
             {"name": "open", "type": "gripper", "arm": arm, "width": g.opening},
             {"name": "detach", "type": "detach", "arm": arm, "object": oid}, move(8), move(9),
             {"name": "restore_touch", "type": "restore_touch", **touch}]
    return {"arm": arm, "carry_tcp_z": m.travel, "routed": list(m.routed), "segments": segs}


def run_arm(plan: Plan, robot: RobotProfile, friction: dict[str, float] | None = None,
            masses: dict[str, float] | None = None, pick_noise: float = 0.0, random_state: int | None = 0,
            on_step: Callable[[int, int], None] | None = None, frames=None, world: Scene | None = None) -> ArmRun:
    """Execute ``plan`` with ``robot``'s arms (see the module docstring).

    ``world``: the desk as it physically is, when it differs from the plan's ``current`` (the closed loop plans
    from a perceived desk and executes on the true one); the same object ids.  Default: ``plan.current``.

    ``friction`` / ``masses`` override per-object values (trials draw them); ``pick_noise`` (m) offsets every
    grasp by a Gaussian of that standard deviation per axis in the plane, drawn from ``random_state``.
    ``frames``, when given, is called as ``frames(mujoco, model, data)`` once and then ``tick()`` per physics step.
    ``on_step(done, total)`` is called exactly once per step, whatever its outcome.
    """
    mujoco = import_mujoco()
    try:
        import mink
    except ImportError as e:  # pragma: no cover - depends on the install
        raise MissingExtraError("--robot panda", "robot", e.name) from e
    rng = np.random.default_rng(random_state)
    physical = plan.current if world is None else world
    if sorted(physical.ids) != sorted(plan.current.ids):
        raise ValueError(f"the simulated desk has objects {', '.join(physical.ids)}, the plan "
                         f"{', '.join(plan.current.ids)}: expected the same ids")
    world = build_world(mujoco, physical, robot, friction or {}, masses or {})
    iks = {a.name: ArmIK(mujoco, mink, a) for a in robot.arms}
    data = world.data
    # With several arms each waits parked over its own edge (the ready pose hovers over the middle of the desk,
    # where the other arm works) until a step needs it.
    for a in robot.arms:
        q0 = iks[a.name].park if len(robot.arms) > 1 else iks[a.name].ready
        data.qpos[world.qadr[a.name]] = q0
        data.ctrl[world.act[a.name]] = q0
        q = iks[a.name].cfg.q.copy()
        q[:7] = q0
        iks[a.name].cfg.update(q)
        data.ctrl[world.fact[a.name]] = 0.04
    mujoco.mj_forward(world.model, data)
    tick = frames(mujoco, world.model, data) if frames is not None else None
    ctl = ArmController(world, iks, mink, tick)
    ctl.physics(int(0.2 / CTRL_DT))
    steps = StepExecutor(ctl, plan, robot, rng, pick_noise)
    outcomes: list[StepOutcome] = []
    t_wall = time.perf_counter()
    for n, s in enumerate(plan.steps, start=1):
        outcomes.append(steps.run(n, s))
        if on_step is not None:
            on_step(n, len(plan.steps))
    # park the arms out of the way (nothing hidden under a hand in the last frame) and let the desk settle
    ctl.watch("", ())
    for a in iks:
        if not ctl.parked[a]:
            ctl.home(a, park=True)
    ctl.physics(int(0.3 / CTRL_DT))
    bodies = {oid: world.body(oid) for oid in world.bid}
    ik_ms = [t * 1000 for ik in iks.values() for t in ik.times]
    return ArmRun(outcomes, float(data.time), time.perf_counter() - t_wall, ik_ms, bodies, steps.records)


def _with_mass(o, m: float):
    from dataclasses import replace

    return replace(o, mass=m)
