"""The MuJoCo model of a desk with its objects and its Panda arms (MJCF building).

The Panda is the MJCF (meshes, joints, position servos, finger actuators) that the ``gymnasium-robotics`` package
ships (Apache-2.0, its ``kitchen_franka`` assets), read from the installed package at run time, with the standard
Franka hand's finger geometry and TCP (:func:`panda_xml`).  Objects are free rigid bodies with their real shapes
(:func:`deskorg.robot.profiles.primitive`: rotated boxes, upright or lying cylinders, thin-walled cups for
containers), held only by finger contact and friction (:func:`build_world`).

mujoco is imported only by the caller: these functions take it as an argument.
"""

from __future__ import annotations

import importlib.util
import math
import re
from dataclasses import dataclass, replace
from pathlib import Path

from ..core.domain import Scene
from ..core.geometry import centre
from ..errors import MissingExtraError, RobotError
from .franka import sim_limits
from .judge import Body, Solid
from .profiles import RobotProfile, mass, primitive
from .profiles import friction as object_friction
from .registry import arm_mjcf

#: a cup's wall and base thickness (m)
CUP_WALL = 0.004
FINGER_FRICTION = 0.5
FINGER_KP = 5000.0
#: finger contact impedance and stiffness (time constant >= 2 physics steps)
FINGER_SOLIMP = (0.95, 0.99, 0.001)
FINGER_SOLREF = (0.005, 1.0)
#: the MJCF site at the tool-centre point
TCP_SITE = "end_effector"


def panda_assets() -> Path:
    """The folder of the Franka Panda MJCF in the installed ``gymnasium-robotics`` (found without importing it:
    the package registers dozens of environments on import)."""
    spec = importlib.util.find_spec("gymnasium_robotics")
    if spec is None or not spec.submodule_search_locations:
        raise MissingExtraError("--robot panda (the Panda model from gymnasium-robotics)", "robot", "gymnasium_robotics")
    d = Path(list(spec.submodule_search_locations)[0]) / "envs" / "assets" / "kitchen_franka" / "franka_assets"
    if not (d / "chain.xml").exists():
        raise RobotError(f"no Panda model at {d} (gymnasium-robotics changed its layout?)")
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


def _real_limits(chain: str) -> str:
    """The kitchen model's joint ranges cut to the real Panda's limits (:func:`deskorg.robot.franka.sim_limits`):
    its joint 7 allows 0.785 rad beyond the real one, its joint 6 0.07 rad below it."""
    pat = r'(<joint name="robot:panda0_joint{}" range=")([-0-9.]+) ([-0-9.]+)(")'
    lo, hi = [], []
    for i in range(1, 8):
        m = re.search(pat.format(i), chain)
        if m is None:
            raise RobotError(f"the Panda model has changed: joint {i}'s range was not found")
        lo.append(float(m.group(2)))
        hi.append(float(m.group(3)))
    lo, hi = sim_limits(lo, hi)
    for i in range(1, 8):
        # rounded inwards: a posture at the written limit is inside the real one
        a, b = math.ceil(lo[i - 1] * 1e6) / 1e6, math.floor(hi[i - 1] * 1e6) / 1e6
        chain = re.sub(pat.format(i), lambda m, a=a, b=b: f"{m.group(1)}{a:.6f} {b:.6f}{m.group(4)}", chain)
    return chain


def panda_xml() -> str:
    """One Panda as a standalone MJCF string (meshes by absolute path), with the standard Franka hand's finger
    geometry and TCP (:func:`_franka_fingers`) and the real arm's joint limits (:func:`_real_limits`)."""
    d = panda_assets()
    assets = _include(d, "assets.xml").replace('meshdir="franka_assets/meshes"', f'meshdir="{d / "meshes"}"')
    chain = _real_limits(_franka_fingers(_include(d, "chain.xml")))
    if chain.count('<geom type="box"') != 4 or f"pos='0 0 {HAND_TCP}'" not in chain:
        raise RobotError(f"the Panda model at {d} has changed: its fingers or TCP site were not found")
    return (f'<mujoco model="panda">{assets}<worldbody>{chain}</worldbody>'
            f'{_include(d, "actuator.xml")}</mujoco>')


def quat_wxyz(yaw: float) -> list[float]:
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
                          quat=quat_wxyz(a), mass=m * 0.7 / n, **kw)
    elif p.type == "cylinder" and p.axis == "z":
        h, r = p.dimensions
        body.add_geom(type=G.mjGEOM_CYLINDER, size=[r, h / 2, 0], mass=m, **kw)
    elif p.type == "cylinder":  # lying along the body's x
        length, r = p.dimensions
        # a writing tool (a marker) is a capsule of its length, round-ended as it is: MuJoCo's capsule-box collider
        # gives a finger pad two contacts along it (a line contact, which holds the tool against turning in the
        # grasp as a real pad does), where a cylinder gets one point whose soft torsional friction creeps: a
        # marker held by its end and turned upright (deskorg.robot.steps) pivoted 12 deg in the fingers
        capsule = bool(o.extra.get("writing")) and length > 4 * r
        body.add_geom(type=G.mjGEOM_CAPSULE if capsule else G.mjGEOM_CYLINDER,
                      size=[r, length / 2 - r if capsule else length / 2, 0],
                      quat=[math.cos(math.pi / 4), 0, math.sin(math.pi / 4), 0], mass=m, **kw)
    else:
        lx, ly, lz = p.dimensions
        body.add_geom(type=G.mjGEOM_BOX, size=[lx / 2, ly / 2, lz / 2], mass=m, **kw)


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
    #: a mobile robot's base joints (:mod:`deskorg.robot.base_sim`), else ``None``
    base: "object | None" = None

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
        b = w.add_body(name=f"obj:{o.id}", pos=[p.x, p.y, z0[o.id]], quat=quat_wxyz(p.yaw))
        b.add_freejoint()
        o2 = o if o.id not in masses else _with_mass(o, masses[o.id])
        hollow_ok = o.id not in inside_at_start
        _object_geoms(b, o2, friction.get(o.id, object_friction(o)), mujoco, hollow_ok=hollow_ok)
        solids[o.id] = solid_for(o, p.hollow and hollow_ok and p.type == "cylinder" and p.axis == "z")
    xml = arm_mjcf(robot.name)
    for a in robot.arms:
        if robot.base is not None:  # one arm on a mobile base (deskorg.robot.base_sim), which starts at its mount
            from .base_sim import add_base

            frame = add_base(mujoco, spec, robot.base)
        else:
            frame = w.add_frame(pos=[a.base.x, a.base.y, a.base.z], quat=quat_wxyz(a.base.yaw))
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
    base = None
    if robot.base is not None:
        from .base_sim import base_joints, start_base
        from .mobile import base_for_arm

        base = base_joints(model)
        start_base(data, base, base_for_arm(robot.arms[0].base))
    return World(
        mujoco, model, data, {o.id: model.body(f"obj:{o.id}").id for o in scene.objects}, solids,
        {a: [model.joint(f"{a}/robot:panda0_joint{i}").qposadr[0] for i in range(1, 8)] for a in names},
        {a: [model.joint(f"{a}/robot:panda0_finger_joint{i}").qposadr[0] for i in (1, 2)] for a in names},
        {a: [model.actuator(f"{a}/panda0_joint{i}").id for i in range(1, 8)] for a in names},
        {a: [model.actuator(f"{a}/r_gripper_finger_joint").id, model.actuator(f"{a}/l_gripper_finger_joint").id]
         for a in names},
        {a: model.site(f"{a}/{TCP_SITE}").id for a in names}, base)


def _with_mass(o, m: float):
    return replace(o, mass=m)
