"""A holonomic mobile base carrying one Panda (robot ``panda-mobile``): its stops around the desk, which stop a
step works from, and how the base drives between stops.

The study's robot (HERB) and TidyBot are mobile manipulators: a fixed arm beside a 1.6 x 0.9 m desk reaches at
most half of its reach ring over the desk, so two fixed Pandas cover at most 81% of its area (issue 22's proof),
while one Panda on a base that drives around the desk reaches every point of it.

Frames (all in the desk frame: origin at the desk top's centre, z up):

* ``base_link``: the base's centre, at desk-top height (its top plate, where the arm stands), x forward (towards
  the desk when at a stop), z up.  A base pose is a :class:`~deskorg.robot.poses.Pose` ``(x, y, 0, yaw)``.
* ``panda_link0``: the arm's base, :data:`ARM_MOUNT` ahead of ``base_link`` along its x, same yaw.

**Stops.**  The arm's base stands :data:`~deskorg.robot.registry.MOUNT_OFFSET` beyond the desk's edge (as the fixed
Pandas' mounts), facing the desk square to the edge, at :attr:`MobileBase.spacing` steps along each edge, or at a
corner facing the desk's centre.  The base's footprint (:attr:`MobileBase.length` x :attr:`MobileBase.width`)
then stays :attr:`MobileBase.desk_margin` or more clear of the desk (:func:`base_clear`, checked for every stop).

**Driving.**  Between stops the arm's base point follows the rectangle of stops (:func:`drive_path`): straight
along an edge, turning on the spot at a corner, so the base never passes over the desk; each stretch is timed with a
trapezoidal profile within the speed and acceleration limits (:func:`drive_time`).  The planner may drive while
holding (pick from one stop, place from another) when no single stop reaches both ends.

**Which stop.**  :func:`choose_stops`: a stop that reaches a step's pick and place TCPs (the profile's reach model,
:func:`~deskorg.robot.profiles.reaches`), the one whose worse end is nearest the middle of the reach ring (neither
stretched flat nor folded in), near-ties to the shorter drive from the previous stop; failing one, the pair (pick
stop, place stop) each nearest the ring's middle, the drive between them while holding counted the same way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..core.domain import Desk
from .poses import Pose, wrap_angle
from .registry import MOUNT_OFFSET

__all__ = ["ARM_MOUNT", "MobileBase", "Stops", "along", "arm_pose", "base_clear", "base_footprint", "base_for_arm",
           "choose_stops", "drive_path", "drive_time", "profile_at", "reach_mask", "ring_distance", "segment_time",
           "segment_fraction", "stops"]

#: the arm's base (panda_link0) this far (m) ahead of the base's centre, at the front of the base
ARM_MOUNT = 0.32
#: the farthest a TCP may lie to either side of a stop's facing direction (rad): the Panda's top-down reach was
#: measured at bearings -120..120 deg (deskorg.robot.profiles); a stop faces the desk, whose points lie within
#: +-90 deg of an edge stop and +-60 deg of a corner one, so this only guards odd profiles
MAX_BEARING = math.radians(120.0)


@dataclass(frozen=True)
class MobileBase:
    """A holonomic base (planar x, y, yaw): its footprint, limits and where it stops around a desk.

    The numbers follow a Clearpath Ridgeback-class omnidirectional base with a column raising the arm to desk
    height (a common Panda carrier), derated: the Ridgeback drives 1.1 m/s; here at most ``speed`` beside a desk."""

    frame_id: str = "base_link"
    #: footprint (m): along the base's x (forward) and across it
    length: float = 0.80
    width: float = 0.60
    #: planar limits: m/s, m/s^2, rad/s, rad/s^2
    speed: float = 0.5
    accel: float = 0.5
    yaw_speed: float = 1.0
    yaw_accel: float = 1.0
    #: stops every this far (m) along each edge
    spacing: float = 0.05
    #: the least gap (m) between the base's footprint and the desk, at a stop and on the way
    desk_margin: float = 0.01


def arm_pose(base: Pose) -> Pose:
    """The arm's base (``panda_link0``) pose in the desk frame for the base at ``base``."""
    return Pose(base.x + ARM_MOUNT * math.cos(base.yaw), base.y + ARM_MOUNT * math.sin(base.yaw), base.z, base.yaw)


def base_for_arm(arm: Pose) -> Pose:
    """The base pose whose arm stands at ``arm`` (the inverse of :func:`arm_pose`)."""
    return Pose(arm.x - ARM_MOUNT * math.cos(arm.yaw), arm.y - ARM_MOUNT * math.sin(arm.yaw), arm.z, arm.yaw)


def base_footprint(base: Pose, mb: MobileBase) -> np.ndarray:
    """The base's footprint corners (4 x 2, desk frame) at pose ``base``."""
    c, s = math.cos(base.yaw), math.sin(base.yaw)
    hl, hw = mb.length / 2, mb.width / 2
    local = np.array([(hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw)])
    return np.c_[base.x + c * local[:, 0] - s * local[:, 1], base.y + s * local[:, 0] + c * local[:, 1]]


def _rect_gap(corners: np.ndarray, desk: Desk) -> float:
    """The distance (m) between a convex quadrilateral and the desk's rectangle (0 when they overlap)."""
    from shapely.geometry import Polygon
    from shapely.geometry import box as sbox

    return float(Polygon(corners).distance(sbox(-desk.width / 2, -desk.depth / 2, desk.width / 2, desk.depth / 2)))


def base_clear(base: Pose, mb: MobileBase, desk: Desk) -> bool:
    """Whether the base at ``base`` keeps ``mb.desk_margin`` clear of the desk."""
    return _rect_gap(base_footprint(base, mb), desk) >= mb.desk_margin - 1e-9


@dataclass(frozen=True)
class Stops:
    """A desk's stops: per stop the base pose, the arm's base (x, y, yaw) and its place along the rectangle of stops
    (``s``: arc length from the near edge's left end, anticlockwise) for the drive distance."""

    bases: tuple[Pose, ...]
    arm_xy: np.ndarray
    arm_yaw: np.ndarray
    s: np.ndarray
    perimeter: float
    offset: float
    desk: Desk


def _corners(desk: Desk, offset: float) -> list[tuple[float, float]]:
    hw, hd = desk.width / 2 + offset, desk.depth / 2 + offset
    return [(-hw, -hd), (hw, -hd), (hw, hd), (-hw, hd)]


@lru_cache(maxsize=32)
def _stops(width: float, depth: float, mb: MobileBase, offset: float) -> Stops:
    desk = Desk(width, depth)
    corners = _corners(desk, offset)
    bases, arms, ss = [], [], []
    s0 = 0.0
    for k in range(4):
        (x0, y0), (x1, y1) = corners[k], corners[(k + 1) % 4]
        length = math.hypot(x1 - x0, y1 - y0)
        ux, uy = (x1 - x0) / length, (y1 - y0) / length
        facing = math.atan2(ux, -uy)  # the edge's inward normal (the corners run anticlockwise)
        n = max(1, int(math.floor(length / mb.spacing + 1e-9)))
        for j in range(n + 1):
            t = min(length, j * mb.spacing) if j < n else length
            px, py = x0 + ux * t, y0 + uy * t
            for yaw in ((facing,) if 0 < t < length else ()):
                arms.append((px, py, yaw))
                ss.append(s0 + t)
        # the corner at the edge's start, facing the desk's centre
        arms.append((x0, y0, math.atan2(-y0, -x0)))
        ss.append(s0)
        s0 += length
    out_arm, out_s = [], []
    for (px, py, yaw), s in zip(arms, ss):
        b = base_for_arm(Pose(px, py, 0.0, wrap_angle(yaw)))
        if base_clear(b, mb, desk):
            bases.append(b)
            out_arm.append((px, py, wrap_angle(yaw)))
            out_s.append(s)
    a = np.array(out_arm)
    return Stops(tuple(bases), a[:, :2].copy(), a[:, 2].copy(), np.array(out_s), s0, offset, desk)


def stops(desk: Desk, mb: MobileBase, offset: float = MOUNT_OFFSET) -> Stops:
    """The stops around ``desk`` (see the module docstring), the arm's base ``offset`` beyond each edge (by default
    :data:`~deskorg.robot.registry.MOUNT_OFFSET`, as a fixed arm stands)."""
    return _stops(float(desk.width), float(desk.depth), mb, float(offset))


def _reach_mask(st: Stops, prof, tcp: tuple[float, float, float]) -> np.ndarray:
    dx, dy = tcp[0] - st.arm_xy[:, 0], tcp[1] - st.arm_xy[:, 1]
    r = np.hypot(dx, dy)
    bearing = np.abs(np.angle(np.exp(1j * (np.arctan2(dy, dx) - st.arm_yaw))))
    return (r >= prof.min_reach) & (r <= prof.reach) & (tcp[2] <= prof.max_height) & (bearing <= MAX_BEARING)


def _ring_dist(st: Stops, a: np.ndarray | float, b: np.ndarray | float) -> np.ndarray:
    d = np.abs(np.asarray(a) - np.asarray(b))
    return np.minimum(d, st.perimeter - d)


#: how much a metre of driving counts against a metre of stretch when choosing stops: stretch first (an arm near
#: its reach limit fails more), the drive only breaking near-ties
DRIVE_WEIGHT = 0.05


def choose_stops(prof, desk: Desk, pick: tuple[float, float, float], place: tuple[float, float, float],
                 previous: int | None = None, place_prof=None) -> tuple[int, int] | None:
    """``(pick stop, place stop)`` indices into :func:`stops` for a step from TCP ``pick`` to TCP ``place`` (desk
    frame) by the mobile robot ``prof`` (see the module docstring), or ``None`` when no stop reaches one of them.
    Equal indices: no drive while holding.  ``previous``: where the base stands before the step.  ``place_prof``: the
    place TCP's reach limits when they differ (an upright grasp's level hand)."""
    st = stops(desk, prof.base)
    mp, mq = _reach_mask(st, prof, pick), _reach_mask(st, place_prof or prof, place)
    if not mp.any() or not mq.any():
        return None
    # how far each end is from the middle of the reach ring: an arm stretched flat near its outer reach, or folded
    # in near its inner one, follows a straight tool line worst (in the benchmark's study desks both failed carries
    # from a stop that put the place 0.301 m out, at the inner edge)
    mid = (prof.min_reach + prof.reach) / 2
    rp = np.abs(np.hypot(pick[0] - st.arm_xy[:, 0], pick[1] - st.arm_xy[:, 1]) - mid)
    rq = np.abs(np.hypot(place[0] - st.arm_xy[:, 0], place[1] - st.arm_xy[:, 1]) - mid)
    come = np.zeros(len(st.s)) if previous is None else _ring_dist(st, st.s, st.s[previous])
    both = mp & mq
    if both.any():
        cost = np.maximum(rp, rq) + DRIVE_WEIGHT * come
        cost[~both] = np.inf
        i = int(np.argmin(cost))
        return i, i
    # drive while holding: the pick stop, then the place stop, each nearest the ring's middle (drives counted lightly)
    cp = np.where(mp, rp + DRIVE_WEIGHT * come, np.inf)
    cq = np.where(mq, rq, np.inf)
    total = cp[:, None] + cq[None, :] + DRIVE_WEIGHT * _ring_dist(st, st.s[:, None], st.s[None, :])
    i, j = np.unravel_index(int(np.argmin(total)), total.shape)
    return int(i), int(j)


def drive_path(desk: Desk, mb: MobileBase, a: Pose, b: Pose, offset: float) -> list[Pose]:
    """The base poses a drive from stop ``a`` to stop ``b`` passes through, both ends included: along the
    rectangle of stops the shorter way round, each straight stretch square to the edge it runs along and each turn on
    the spot about the arm's base point (:func:`along`), so that the base stays clear of the desk all the way
    (the tests check :func:`base_clear` along every stretch)."""
    st = stops(desk, mb, offset)
    pa, pb = arm_pose(a), arm_pose(b)
    sa, sb = _arc(st, pa), _arc(st, pb)
    corners = _corners(desk, offset)
    per = st.perimeter
    cs = [0.0]
    for k in range(4):
        cs.append(cs[-1] + math.dist(corners[k], corners[(k + 1) % 4]))
    fwd = (sb - sa) % per
    direction = 1 if fwd <= per - fwd else -1
    togo = fwd if direction == 1 else per - fwd

    def facing(k: int) -> float:
        (x0, y0), (x1, y1) = corners[k], corners[(k + 1) % 4]
        n = math.hypot(x1 - x0, y1 - y0)
        return math.atan2((x1 - x0) / n, -(y1 - y0) / n)

    def edge_at(pos: float) -> int:
        # the edge the base runs along leaving arc position ``pos`` in the direction of travel
        for k in range(4):
            lo, hi = cs[k], cs[k + 1]
            if (direction == 1 and lo - 1e-9 <= pos < hi - 1e-9) or (direction == -1 and lo + 1e-9 < pos <= hi + 1e-9):
                return k
        return 3 if direction == -1 else 0

    arm = [pa]
    pos = sa
    while togo > 1e-9:
        if direction == -1 and pos < 1e-9:
            pos = per  # the near edge's left end, reached going clockwise
        k = edge_at(pos)
        end = cs[k + 1] if direction == 1 else cs[k]
        run = (end - pos) if direction == 1 else (pos - end)
        yaw = facing(k)
        here = arm[-1]
        arm.append(Pose(here.x, here.y, 0.0, yaw))  # turn on the spot to face the edge
        if run >= togo - 1e-9:
            arm.append(Pose(pb.x, pb.y, 0.0, yaw))
            break
        cx, cy = corners[(k + 1) % 4] if direction == 1 else corners[k]
        arm.append(Pose(cx, cy, 0.0, yaw))
        pos, togo = end % per if direction == 1 else end, togo - run
    arm.append(pb)
    out = [base_for_arm(p) for p in arm]
    dedup = [out[0]]
    for p in out[1:]:
        if math.hypot(p.x - dedup[-1].x, p.y - dedup[-1].y) > 1e-9 or abs(wrap_angle(p.yaw - dedup[-1].yaw)) > 1e-9:
            dedup.append(p)
    # the ends exactly as given (the arm-point round trip and yaw wrapping leave them a rounding off)
    dedup[0] = a
    if len(dedup) > 1:
        dedup[-1] = b
    elif b != a:
        dedup.append(b)
    return dedup


def _arc(st: Stops, arm: Pose) -> float:
    """Arc length along the rectangle of stops of the arm base point ``arm`` (on that rectangle)."""
    corners = _corners(st.desk, st.offset)
    s0 = 0.0
    best = (math.inf, 0.0)
    for k in range(4):
        (x0, y0), (x1, y1) = corners[k], corners[(k + 1) % 4]
        length = math.hypot(x1 - x0, y1 - y0)
        t = max(0.0, min(length, ((arm.x - x0) * (x1 - x0) + (arm.y - y0) * (y1 - y0)) / length))
        d = math.hypot(x0 + (x1 - x0) * t / length - arm.x, y0 + (y1 - y0) * t / length - arm.y)
        if d < best[0]:
            best = (d, s0 + t)
        s0 += length
    return best[1]


def _trapezoid(dist: float, vmax: float, amax: float) -> float:
    """The time (s) to cover ``dist`` from rest to rest within speed ``vmax`` and acceleration ``amax``."""
    if dist <= 0:
        return 0.0
    if dist <= vmax * vmax / amax:
        return 2 * math.sqrt(dist / amax)
    return dist / vmax + vmax / amax


def along(a: Pose, b: Pose, u: float) -> Pose:
    """The base pose a fraction ``u`` of the way through one stretch of a drive from ``a`` to ``b``: the arm's base
    point moves straight and the yaw turns evenly (at a corner the base turns about the arm's base point, which
    stays on the corner, so the base swings away from the desk rather than across its corner)."""
    pa, pb = arm_pose(a), arm_pose(b)
    return base_for_arm(Pose(pa.x + (pb.x - pa.x) * u, pa.y + (pb.y - pa.y) * u, a.z + (b.z - a.z) * u,
                             wrap_angle(a.yaw + wrap_angle(b.yaw - a.yaw) * u)))


def _limits(mb: MobileBase, a: Pose, b: Pose) -> tuple[float, float]:
    """The most speed and acceleration of the stretch's parameter ``u`` (:func:`along`, 0 to 1) within every limit:
    the base's centre travels at most the arm point's distance plus :data:`ARM_MOUNT` times the turn."""
    turn = abs(wrap_angle(b.yaw - a.yaw))
    pa, pb = arm_pose(a), arm_pose(b)
    length = math.hypot(pb.x - pa.x, pb.y - pa.y) + ARM_MOUNT * turn
    v = min(mb.speed / length if length > 0 else math.inf, mb.yaw_speed / turn if turn > 0 else math.inf)
    acc = min(mb.accel / length if length > 0 else math.inf, mb.yaw_accel / turn if turn > 0 else math.inf)
    return v, acc


def segment_time(mb: MobileBase, a: Pose, b: Pose) -> float:
    """The time (s) of one stretch of a drive (:func:`along`): a rest-to-rest trapezoidal profile of its parameter,
    the base's speed, acceleration, turn rate and turn acceleration each within its limit."""
    v, acc = _limits(mb, a, b)
    return 0.0 if math.isinf(v) else _trapezoid(1.0, v, acc)


def segment_fraction(mb: MobileBase, a: Pose, b: Pose, t: float) -> float:
    """How far (0 to 1) through the stretch from ``a`` to ``b`` the base is ``t`` seconds in (the profile
    :func:`segment_time` times)."""
    v, acc = _limits(mb, a, b)
    total = segment_time(mb, a, b)
    if total <= 0 or t >= total:
        return 1.0
    if t <= 0:
        return 0.0
    ta = min(v / acc, total / 2)  # accelerating (a triangle when the stretch never reaches full speed)
    peak = acc * ta
    if t < ta:
        return 0.5 * acc * t * t
    if t <= total - ta:
        return 0.5 * acc * ta * ta + peak * (t - ta)
    r = total - t
    return 1.0 - 0.5 * acc * r * r


def drive_time(mb: MobileBase, path: list[Pose]) -> float:
    """The time (s) of a drive along ``path`` (:func:`drive_path`), stopping at each pose."""
    return sum(segment_time(mb, a, b) for a, b in zip(path, path[1:]))


def profile_at(prof, stop: Pose):
    """``prof`` (a mobile profile) with its arm where the base at ``stop`` carries it."""
    return prof.with_mount([arm_pose(stop)])


def reach_mask(st: Stops, prof, tcp: tuple[float, float, float]) -> np.ndarray:
    """Per stop of ``st``, whether the arm there reaches a top-down TCP at ``tcp`` (desk frame) by ``prof``'s reach
    model (a push's legs are checked point by point with it, deskorg.robot.push)."""
    return _reach_mask(st, prof, tcp)


def ring_distance(st: Stops, a, b) -> np.ndarray:
    """The drive distance (m) along the rectangle of stops between arc positions ``a`` and ``b``, the shorter way."""
    return _ring_dist(st, a, b)
