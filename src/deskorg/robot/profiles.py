"""Robot profiles: where an arm is mounted, how far it reaches, what its gripper can hold, and how objects
are grasped and modelled for collision checking.

A profile is plain data; the checks here are geometric and need no physics engine:

* **reach**: a top-down grasp at tool-centre point (TCP) ``p`` is reachable when the horizontal
  distance from the arm's base axis to ``p`` lies in ``[min_reach, reach]`` and ``p`` is at most
  ``max_height`` above the base.  The Panda's numbers are measured with its MuJoCo model and mink IK
  (``tests/robot/test_arm.py`` re-checks them: every pose called reachable solves to <= 1 mm);
* **graspable**: the object's narrower side across the grasp axis fits the gripper's stroke with
  ``grasp_margin`` to spare, its top is high enough for the finger pads, and it is not too heavy;
* **finger clearance**: no neighbour comes within ``finger_clearance`` of the object along the grasp
  axis, where the fingers go down beside it.

Objects are modelled as the collision primitive a MoveIt planning scene takes (:func:`primitive`):
a box on the footprint's minimum-area rectangle (so a rotated polygon keeps its yaw), or a cylinder,
upright when its footprint is round and lying along its long side otherwise (a marker on the desk).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Sequence

from ..core.domain import Desk, DeskObject
from ..core.geometry import centre, footprint
from ..errors import InputError
from .poses import Pose, wrap_angle
from .registry import MOUNT_OFFSET, describe, robot_names  # noqa: F401  (MOUNT_OFFSET: re-exported)

#: default object height (m) and mass (kg) when a scene gives none
DEFAULT_HEIGHT = 0.05
DEFAULT_MASS = 0.1


def height(o: DeskObject) -> float:
    """The object's height (m), or :data:`DEFAULT_HEIGHT`."""
    return float(o.h) if o.h is not None else DEFAULT_HEIGHT


def mass(o: DeskObject) -> float:
    """The object's mass (kg), or :data:`DEFAULT_MASS`."""
    return float(o.mass) if o.mass is not None else DEFAULT_MASS


#: the coefficient of friction of an object against the finger pads and the desk when the scene states none
DEFAULT_FRICTION = 0.6
#: a grasp squeezes hard enough to hold this many times the object's weight by friction (carry accelerations,
#: a grasp off the centre of mass); an object that would need more than the hand's force is refused
GRASP_SAFETY = 4.0


def friction(o: DeskObject) -> float:
    """The object's coefficient of friction (its ``friction`` field: its material against the rubber pads and the
    desk), or :data:`DEFAULT_FRICTION`."""
    v = o.extra.get("friction")
    if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0:
        return float(v)
    return DEFAULT_FRICTION


def squeeze_needed(o: DeskObject) -> float:
    """The squeeze (N) two pads need to hold :data:`GRASP_SAFETY` times the object's weight at its friction."""
    return GRASP_SAFETY * mass(o) * 9.81 / (2 * friction(o))


@dataclass(frozen=True)
class Arm:
    """One arm: its name, its base TF frame, and the base's pose in the desk frame (yaw: where it faces)."""

    name: str
    frame_id: str
    base: Pose


@dataclass(frozen=True)
class RobotProfile:
    """A named robot: its arms and the limits every step is checked against (metres, newtons, kg)."""

    name: str
    arms: tuple[Arm, ...]
    reach: float
    min_reach: float
    max_height: float
    stroke: float
    force: float
    payload: float
    grasp_margin: float = 0.005
    min_force: float = 10.0
    #: a lying cylinder (a marker) gets a lighter least squeeze: at min_force the round fingertips push it ~5 mm
    #: up the fingers during a carry (of five benchmark marker picks that slipped so at 10 N, four held at 5 N)
    min_force_round: float = 5.0
    finger_clearance: float = 0.02
    #: the finger pads reach this far below the TCP (m): the standard Franka hand's ``panda_hand_tcp``, whose pads
    #: end 8 mm beyond it (deskorg.robot.mjcf.PAD_END; the simulated hand is built to match)
    pad_depth: float = 0.008
    #: the TCP goes this far below the object's top (m), and never closer than ``min_tcp_z`` to its bottom
    #: (the pads then stay 2 mm above what it stands on)
    grasp_depth: float = 0.025
    min_tcp_z: float = 0.010
    #: a mobile robot's base (:class:`deskorg.robot.mobile.MobileBase`): its one arm's ``base`` is then where the base
    #: stands now, and the planner chooses a stop per step (``None``: the arms are fixed at their mounts)
    base: "object | None" = None

    def with_mount(self, bases: Sequence[Pose]) -> "RobotProfile":
        """The profile with its arms' bases moved (one pose per arm, desk frame)."""
        if len(bases) != len(self.arms):
            raise InputError(f"robot {self.name} has {len(self.arms)} arm(s); got {len(bases)} mount pose(s)")
        return replace(self, arms=tuple(replace(a, base=b) for a, b in zip(self.arms, bases)))


def default_mounts(name: str, desk: Desk) -> tuple[Pose, ...]:
    """The documented default base poses (desk frame) of robot ``name`` at ``desk`` (its registry entry's
    ``mounts``: ``panda`` at the middle of the near edge facing the desk; ``panda-pair`` that arm plus one at the
    middle of the far edge facing it)."""
    return describe(name).mounts(desk)


def __getattr__(name: str):
    # ROBOTS is read from the registry when asked for: a robot registered later is in it
    if name == "ROBOTS":
        return robot_names() + ("ideal",)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def robot_profile(name: str, desk: Desk, mounts: Sequence[Pose] | None = None) -> RobotProfile:
    """The profile of registered robot ``name`` (:mod:`deskorg.robot.registry`) at ``desk``, with its default
    mounts or ``mounts``."""
    d = describe(name)
    bases = d.mounts(desk)
    prof = RobotProfile(name, tuple(Arm(a, frame, b) for (a, frame), b in zip(d.arms, bases)), reach=d.reach,
                        min_reach=d.min_reach, max_height=d.max_height, stroke=d.hand.stroke, force=d.hand.force,
                        payload=d.hand.payload, pad_depth=d.hand.pad_depth)
    if d.base == "mobile":
        from .mobile import MobileBase

        # a holonomic base carrying the arm (deskorg.robot.mobile): the mount is where it starts
        prof = replace(prof, base=MobileBase())
    return prof.with_mount(mounts) if mounts is not None else prof


# --- object geometry ------------------------------------------------------------------------

@dataclass(frozen=True)
class Primitive:
    """A MoveIt ``SolidPrimitive`` for an object: ``type`` box (``dimensions`` = x, y, z sizes) or cylinder
    (``dimensions`` = height, radius, its axis along ``axis``: ``z`` upright, ``x`` lying along the yaw).

    ``x, y`` is the centre of the footprint's minimum-area rectangle and ``yaw`` that rectangle's long side's
    direction (desk frame); ``length, width`` its sides (length >= width); ``hollow`` marks an open
    container (a cup), modelled as a thin-walled shell in the simulator."""

    type: str
    dimensions: tuple[float, ...]
    axis: str
    x: float
    y: float
    yaw: float
    length: float
    width: float
    height: float
    hollow: bool = False


def min_rect(o: DeskObject) -> tuple[float, float, float, float, float]:
    """``(cx, cy, length, width, yaw)`` of the footprint's minimum-area rectangle (length along yaw)."""
    if o.polygon is None:
        x, y = centre(o)
        w, d = float(o.w), float(o.d)
        return (x, y, w, d, 0.0) if w >= d else (x, y, d, w, math.pi / 2)
    rect = footprint(o).minimum_rotated_rectangle
    pts = list(rect.exterior.coords)[:4]
    e1 = (pts[1][0] - pts[0][0], pts[1][1] - pts[0][1])
    e2 = (pts[2][0] - pts[1][0], pts[2][1] - pts[1][1])
    l1, l2 = math.hypot(*e1), math.hypot(*e2)
    long_e, length, width = (e1, l1, l2) if l1 >= l2 else (e2, l2, l1)
    yaw = math.atan2(long_e[1], long_e[0])
    # a rectangle's direction is defined up to pi: keep yaw in (-pi/2, pi/2]
    if yaw <= -math.pi / 2:
        yaw += math.pi
    elif yaw > math.pi / 2:
        yaw -= math.pi
    c = rect.centroid
    return float(c.x), float(c.y), length, width, yaw


#: catalogue items that are open vessels though nothing is put IN them (a scene's ``vessel`` flag says the same of any
#: object): the simulator builds them as thin-walled cups and the hand may hold them by the rim
OPEN_VESSELS = ("mug",)


def open_vessel(o: DeskObject) -> bool:
    """Whether ``o`` is open-topped: a container (others go IN it), a ``vessel``, or a catalogue item of
    :data:`OPEN_VESSELS`."""
    return bool(o.extra.get("container") or o.extra.get("vessel") or o.extra.get("item") in OPEN_VESSELS)


def primitive(o: DeskObject) -> Primitive:
    """The collision primitive of a placed object (see :class:`Primitive`)."""
    cx, cy, length, width, yaw = min_rect(o)
    h = height(o)
    hollow = open_vessel(o)
    if o.shape == "cylinder":
        if length - width <= 0.1 * length:  # round footprint: an upright cylinder
            r = (length + width) / 4
            return Primitive("cylinder", (h, r), "z", cx, cy, 0.0, 2 * r, 2 * r, h, hollow)
        # lying along its long side: radius from the footprint's width (its height should agree)
        return Primitive("cylinder", (length, width / 2), "x", cx, cy, yaw, length, width, width, False)
    return Primitive("box", (length, width, h), "z", cx, cy, yaw, length, width, h, hollow)


# --- grasps and verdicts --------------------------------------------------------------------

@dataclass(frozen=True)
class Grasp:
    """A top-down grasp: fingers close along ``axis_yaw`` (desk frame) on an object ``width`` wide, opened
    to ``opening`` beforehand; the TCP goes ``tcp_height`` above the object's bottom.  ``turn``: how far (rad) the
    closing axis is turned from the default one, across the footprint's narrower side (:func:`grasp_candidates`);
    ``across``: the object's extent across the closing axis (where the pads sit)."""

    axis_yaw: float
    width: float
    opening: float
    tcp_height: float
    force: float
    turn: float = 0.0
    across: float = 0.0
    #: ``"top"``: the fingers either side of the object; ``"rim"``: either side of an open cup's wall, one inside;
    #: ``"upright"``: across a lying writing tool near one end, to stand it upright in a cup (:func:`grasp_for`)
    kind: str = "top"
    #: the TCP's distance (m) from the object's centre along ``axis_yaw`` (a rim grasp's: to the middle of the wall)
    offset: float = 0.0
    #: the TCP's distance (m) from the object's centre along its long side, at ``axis_yaw - pi/2`` (an upright
    #: grasp's: to the end it is held by)
    along: float = 0.0


def _round(p: Primitive) -> bool:
    return p.type == "cylinder" and p.axis == "z"


#: an open cup's wall (m), as the simulator builds it (deskorg.robot.mjcf.CUP_WALL)
RIM_WALL = 0.004
#: the most a rim grasp's squeeze is (N): the wall is thin, and what holds the cup is friction at one spot
RIM_FORCE = 20.0


def rim_graspable(o: DeskObject) -> bool:
    """Whether ``o`` is an open cup (a hollow upright cylinder) whose wall the fingers can straddle."""
    p = primitive(o)
    return p.hollow and _round(p) and p.dimensions[1] > RIM_WALL + 0.025


def tcp_xy(x: float, y: float, g: Grasp) -> tuple[float, float]:
    """Where the TCP goes in the plane for grasp ``g`` of an object centred at ``(x, y)``."""
    c, s = math.cos(g.axis_yaw), math.sin(g.axis_yaw)
    return x + g.offset * c + g.along * s, y + g.offset * s - g.along * c


#: an upright grasp (a writing tool stood in a cup) holds the tool this far (m) from its end: the ~18 mm pads on it
UPRIGHT_END = 0.015
#: what the level hand keeps clear of (m): the hand's lowest part (HAND_HALF_WIDTH below its TCP) above the cup's rim
#: and what stands in it, and the hanging tool's bottom above the rim as it comes over the cup
UPRIGHT_CLEARANCE = 0.015
#: the level TCP (the hand turned a quarter turn about its closing axis, pointing across the arm's reach) is asked
#: to go at most this high above the arm's base (m): mink IK on the MJCF solves it over the whole top-down reach ring
#: up to 0.30 m (tests/robot/test_upright.py re-checks the corners)
UPRIGHT_MAX_Z = 0.30
#: the tool's bottom is let go at least this far (m) above the cup's floor
UPRIGHT_DROP = 0.005


def lying_tool(o: DeskObject) -> bool:
    """Whether ``o`` is a writing tool lying on the desk (its footprint at least 3x as long as wide)."""
    p = primitive(o)
    return bool(o.extra.get("writing")) and p.length >= 3 * p.width


def upright_heights(tool: DeskObject, cup_top: float, cup_floor: float, standing_top: float = 0.0,
                    ) -> tuple[float, float, float]:
    """``(over, release, out)``: the level TCP's heights (desk frame) to stand the lying writing ``tool`` upright in a
    cup whose rim is at ``cup_top`` and floor at ``cup_floor``, what already stands in it reaching ``standing_top``:
    ``over`` the cup (the tool hanging below the fingers clears the rim), where the fingers let it go (the hand above
    the rim and what stands in the cup, the tool's bottom inside the cup, at least UPRIGHT_DROP above its floor),
    and ``out``: where the open hand has risen clear of the tool's top, standing."""
    length = primitive(tool).length
    hang = length - UPRIGHT_END  # below the TCP
    above = max(cup_top, standing_top) + HAND_HALF_WIDTH + UPRIGHT_CLEARANCE
    release = max(above, cup_floor + UPRIGHT_DROP + hang)
    over = max(release, cup_top + UPRIGHT_CLEARANCE + hang)
    return over, release, max(over, cup_floor + length + 2 * UPRIGHT_CLEARANCE)


def upright_problem(tool: DeskObject, cup: DeskObject, over: float, release: float, cup_top: float,
                    hollow: bool) -> str | None:
    """Why the hand cannot stand ``tool`` upright in ``cup`` (:func:`upright_heights`' ``over`` and ``release``);
    ``None`` when it can."""
    p, c = primitive(tool), primitive(cup)
    name = f"writing tool IN {cup.id}: "
    if not (hollow and c.type == "cylinder" and c.axis == "z"):
        return name + "the cup is not open (something rests IN it from the start: the simulator builds it solid)"
    if p.width + 0.01 > 2 * (c.dimensions[1] - RIM_WALL):
        return name + f"{p.width * 1000:.0f} mm thick, the cup's opening is {2 * (c.dimensions[1] - RIM_WALL) * 1000:.0f} mm"
    if release - (p.length - UPRIGHT_END) > cup_top - 0.01:
        return name + f"{p.length * 1000:.0f} mm long: let go over the rim, it would not drop in"
    return None


def grasp_for(o: DeskObject, prof: RobotProfile, turn: float = 0.0, kind: str = "top") -> Grasp:
    """The grasp across the object's narrower side (the only one a parallel gripper has a chance on), or with
    ``turn`` (rad) that closing axis turned about the vertical (:func:`grasp_candidates` says which turns hold).

    ``kind="rim"`` (an open cup, :func:`rim_graspable`): the fingers straddle the cup's wall where the closing axis
    (``turn`` from the default one) leaves the centre, one finger inside, the TCP over the middle of the wall."""
    p = primitive(o)
    axis = wrap_angle(p.yaw + math.pi / 2 + turn)  # across the long side, turned
    if kind == "upright":
        # across a lying writing tool near the end at axis - pi/2 (turn pi: the other end), to stand it upright
        g = grasp_for(o, prof)
        return replace(g, axis_yaw=axis, turn=round(turn, 6), kind="upright",
                       along=round(max(0.0, p.length / 2 - UPRIGHT_END), 6))
    if kind == "rim":
        r = p.dimensions[1]
        force = min(RIM_FORCE, max(prof.min_force, squeeze_needed(o)))
        return Grasp(axis, RIM_WALL, RIM_WALL + 2 * prof.finger_clearance,
                     max(prof.min_tcp_z, p.height - prof.grasp_depth), round(force, 3), round(turn, 6), 0.02,
                     "rim", r - RIM_WALL / 2)
    if _round(p) or abs(math.sin(turn)) < 1e-9:
        width, across = p.width, p.length
    else:  # a quarter turn: across the long side
        width, across = p.length, p.width
    opening = min(prof.stroke, width + 2 * prof.finger_clearance)
    # squeeze: enough to hold GRASP_SAFETY x the weight at the object's friction, at least min_force
    # (min_force_round for a lying cylinder; a hard squeeze pops small round things out of the fingertips), at most
    # the gripper's force (grasp_problem refuses what needs more)
    least = prof.min_force_round if p.type == "cylinder" and p.axis == "x" else prof.min_force
    force = min(prof.force, max(least, squeeze_needed(o)))
    return Grasp(axis, width, opening, max(prof.min_tcp_z, p.height - prof.grasp_depth), round(force, 3),
                 round(turn, 6), across)


def grasp_candidates(o: DeskObject, prof: RobotProfile, hollow: bool = True) -> list[Grasp]:
    """The top-down grasps the hand can close on ``o``, best first: across its narrower side (the most stroke to
    spare), then that axis turned a quarter turn where the longer side fits the stroke too (a cube, a square
    box), and for an upright cylinder (a can) the closing axis turned by 45, 90 and 135 degrees (its section is the
    same every way); last, for an open cup (``hollow``: nothing stands IN it, so the simulator models it as a shell),
    rim grasps at four points of its wall.  The planner takes the first the hand can hold whose fingers and hand
    have room at both the pick and the place.

    A lying cylinder (a marker, a pencil) has only the first: across it.  Standing one upright, into a cup, needs
    a grasp from the side or a regrasp, which the executor does not make (the planner refuses with that reason).
    """
    p = primitive(o)
    if _round(p):
        turns = [0.0, math.pi / 4, math.pi / 2, 3 * math.pi / 4]
    elif p.type == "box" and p.length <= prof.stroke - 2 * prof.grasp_margin:
        turns = [0.0, math.pi / 2]
    else:
        turns = [0.0]
    out = [grasp_for(o, prof, t) for t in turns]
    if hollow and rim_graspable(o):
        out += [grasp_for(o, prof, k * math.pi / 2, "rim") for k in range(4)]
    return out


def grasp_problem(o: DeskObject, prof: RobotProfile, g: Grasp | None = None) -> str | None:
    """Why the gripper cannot hold ``o`` with grasp ``g`` (default: across its narrower side); ``None`` when it
    can."""
    g = grasp_for(o, prof) if g is None else g
    if g.width > prof.stroke - 2 * prof.grasp_margin:
        return (f"too_wide: {g.width * 1000:.0f} mm across its narrower side, the {prof.name} gripper opens "
                f"{prof.stroke * 1000:.0f} mm (needs {prof.grasp_margin * 1000:.0f} mm to spare each side)")
    h = primitive(o).height
    # the pads reach pad_depth below a TCP held at least min_tcp_z above the desk: they must meet the object
    need = prof.min_tcp_z - prof.pad_depth + 0.005
    if h < need:
        return f"too_flat: {h * 1000:.0f} mm tall, the finger pads need {need * 1000:.0f} mm"
    # a friction grasp: two pads at the object's friction must hold GRASP_SAFETY x its weight
    if mass(o) > prof.payload:
        return f"too_heavy: {mass(o):.2f} kg, the {prof.name} payload is {prof.payload:g} kg"
    if squeeze_needed(o) > prof.force:
        return (f"too_heavy: {mass(o):.2f} kg at friction {friction(o):.2f} needs a {squeeze_needed(o):.0f} N "
                f"squeeze to hold {GRASP_SAFETY:g}x its weight, the {prof.name} hand gives {prof.force:g} N")
    return None


def reaches(arm: Arm, prof: RobotProfile, x: float, y: float, z: float) -> bool:
    """Whether ``arm`` reaches a top-down TCP at desk-frame ``(x, y, z)``.  With several arms no arm works
    within ``min_reach`` of another's base: that arm waits folded in over its base (the simulator's parking
    pose, its links within ~0.15 m of the base), and a hand there would run into it."""
    r = math.hypot(x - arm.base.x, y - arm.base.y)
    if any(b is not arm and math.hypot(x - b.base.x, y - b.base.y) < prof.min_reach for b in prof.arms):
        return False
    return prof.min_reach <= r <= prof.reach and z - arm.base.z <= prof.max_height


def arm_for(prof: RobotProfile, pick: tuple[float, float, float], place: tuple[float, float, float],
            place_prof: RobotProfile | None = None) -> Arm | None:
    """The arm that does a step from TCP ``pick`` to TCP ``place`` (desk frame): of the arms that reach both,
    the one whose base is nearest the farther end (so that two arms split the desk between them and neither
    stretches across into the other's half); ``None`` when no arm reaches both.  ``place_prof``: the reach limits
    of the place's TCP when they differ (a level hand's, an upright grasp's)."""
    able = [a for a in prof.arms if reaches(a, prof, *pick) and reaches(a, place_prof or prof, *place)]
    return min(able, key=lambda a: max(math.hypot(pick[0] - a.base.x, pick[1] - a.base.y),
                                       math.hypot(place[0] - a.base.x, place[1] - a.base.y)), default=None)


#: the Panda hand above a top-down TCP (measured on the MJCF): its bottom HAND_BOTTOM above the TCP, HAND_HALF_LENGTH
#: either side along the closing axis and HAND_HALF_WIDTH across it (the wrist flange included); the links above
#: (link 6 at >= WRIST_BOTTOM) reach out to WRIST_RADIUS from the tool axis
HAND_BOTTOM = 0.037
HAND_HALF_LENGTH = 0.104
HAND_HALF_WIDTH = 0.044
WRIST_BOTTOM = 0.159
WRIST_RADIUS = 0.14
#: what the hand keeps clear of, beyond its own shape (m)
HAND_MARGIN = 0.01
#: how far (m) each finger reaches behind its pad's face along the closing axis: the simulated (standard Franka)
#: finger's body ends 19.5 mm from the hand's centre plane with the fingers shut, its pad's face 1.5 mm
#: (deskorg.robot.mjcf.FINGER_GEOMS; tests/robot/test_mobile.py checks the two agree).  Without it the planner passed
#: markers 3 cm apart whose neighbours the simulated fingers then hit (issue 31's audit)
FINGER_BEHIND_PAD = 0.018


def finger_blockers(o: DeskObject, at: tuple[float, float], others: Sequence[DeskObject],
                    prof: RobotProfile, tcp_z: float | None = None,
                    tops: dict[str, float] | None = None, turn: float = 0.0, kind: str = "top") -> list[str]:
    """Ids of ``others`` in the way of the hand grasping ``o`` (centred at ``at``; with ``turn``, the grasp of
    :func:`grasp_for` with that turn) or setting it down there: those
    whose footprint comes within ``finger_clearance`` of ``o`` on either side along its grasp axis (where the
    fingers go down), and those that stand taller than the hand's bottom (or the wrist's) within its reach.

    ``tcp_z``: the TCP's height there (default: ``o`` standing on the desk); ``tops``: the others' top heights
    (default: their heights, standing on the desk)."""
    from shapely import affinity
    from shapely.geometry import Point
    from shapely.geometry import box as sbox

    p = primitive(o)
    g = grasp_for(o, prof, turn, kind)
    z = g.tcp_height if tcp_z is None else tcp_z
    tx, ty = tcp_xy(at[0], at[1], g)  # the hand is centred on the TCP (off the centre for a rim grasp)
    # the fingers' swept zone: the object's extent across the axis (the pads are narrower than it), and along it
    # out to the open fingers' outer faces (the pre-grasp opening plus each finger's thickness behind its pad), at
    # least finger_clearance beyond the object's sides
    half_along = max(g.width / 2 + prof.finger_clearance, g.opening / 2 + FINGER_BEHIND_PAD)
    half_across = min(g.across / 2, 0.02)
    zone = sbox(-half_across, -half_along, half_across, half_along)  # local: x along the long side
    hand = sbox(-HAND_HALF_WIDTH - HAND_MARGIN, -HAND_HALF_LENGTH - HAND_MARGIN, HAND_HALF_WIDTH + HAND_MARGIN,
                HAND_HALF_LENGTH + HAND_MARGIN)
    # local y is the closing axis: turned from the long side's normal by the grasp's turn
    zone, hand = (affinity.translate(affinity.rotate(v, p.yaw + turn, origin=(0, 0), use_radians=True), tx, ty)
                  for v in (zone, hand))
    wrist = Point(tx, ty).buffer(WRIST_RADIUS + HAND_MARGIN)
    body = footprint(o.moved(*at)) if o.placed else None
    out = []
    for b in others:
        if b.id == o.id:
            continue
        fb = footprint(b)
        if body is not None and fb.intersection(body).area > 1e-9:
            continue  # what it stands IN (its container) or on is not a finger obstacle
        top = (tops or {}).get(b.id, height(b))
        if (fb.intersects(zone) or (top > z + HAND_BOTTOM - HAND_MARGIN and fb.intersects(hand))
                or (top > z + WRIST_BOTTOM - HAND_MARGIN and fb.intersects(wrist))):
            out.append(b.id)
    return out
