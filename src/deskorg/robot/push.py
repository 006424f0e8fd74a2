"""Non-prehensile moves: pushing an object along the desk with the fingers, planned as a step like a pick-and-place.

Three uses (issue 31), chosen by the planner (:func:`push_legs`) when the top-down pick-and-place of a step is refused:

* **too wide for the hand** (a notebook, a sticky-note pad): pushed all the way from where it is to its place, along
  a straight or piecewise path (:func:`push_path`);
* **no finger room at the pick**: pushed clear into free space first (a ``stage`` step), then picked;
* **no finger room at the place**: set down beside its place where the fingers have room (a ``stage`` step), then
  pushed in.

Why a push all the way rather than a slide to overhang the desk's edge and an edge grasp: the edge grasp needs the
hand turned to grasp from the side, below the desk top, which a top-down hand over a desk with a mobile base beside it
cannot do without a second kinematic mode (and the object would still have to come back from the edge); a push
along the desk is one straight tool move per leg that the same IK, collision check and export follow.

**The pusher.**  The hand comes down top-down behind the object (:data:`STANDOFF` behind its face), the fingers open
to the :func:`pusher`'s opening across the push direction (two pads against a flat face, or cradling a round one), the TCP
at :func:`push_height`; it pushes straight along one of the object's own axes (a flat pusher square to a face keeps a
box from turning: quasi-static pushing with a line contact is stable), stops, backs off :data:`BACK_OFF` and lifts.
Only objects low enough for the hand's bottom to pass over them (:data:`~deskorg.robot.profiles.HAND_BOTTOM` above
the TCP), that do not tip at the push height, stand on the desk with nothing in or on them (:func:`push_problem`)
and keep their footprint (:func:`same_footprint`: a push does not turn them) are pushed; a lying cylinder only end-on
(:func:`_direction_ok`: pushed across its axis it rolls).

**Feasibility**, in the same 2-D model as the pick-and-place verdicts: per leg, the object's footprint swept along
the leg keeps :data:`SWEEP_CLEARANCE` from every other object; the fingers' footprint swept from the standoff to the
back-off keeps :data:`FINGER_MARGIN`; the hand's and the wrist's footprints pass over everything lower than them
(:data:`~deskorg.robot.profiles.HAND_BOTTOM`, :data:`~deskorg.robot.profiles.WRIST_BOTTOM`); and one arm (one base
stop of a mobile robot, the base still while it pushes) reaches every TCP along the leg.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Mapping, Sequence

import numpy as np

from ..core.annotation import is_in
from ..core.domain import DeskObject
from ..core.geometry import bounds, centre, footprint
from .poses import Pose, wrap_angle
from .profiles import (
    HAND_BOTTOM,
    HAND_HALF_LENGTH,
    HAND_HALF_WIDTH,
    HAND_MARGIN,
    WRIST_BOTTOM,
    WRIST_RADIUS,
    RobotProfile,
    friction,
    height,
    min_rect,
    primitive,
    reaches,
)

__all__ = ["BACK_OFF", "FINGER_MARGIN", "MODES", "PushLeg", "Pusher", "STANDOFF", "SWEEP_CLEARANCE", "check_push", "push_height",
           "push_legs", "push_path", "push_problem", "pusher", "same_footprint"]

#: the fingers come down this far (m) behind the face they push, and back off this far after the push
STANDOFF = 0.02
BACK_OFF = 0.01
#: the pushed object's swept footprint keeps this (m) from every other object (it may drift a little sideways)
SWEEP_CLEARANCE = 0.01
#: the fingers' swept footprint keeps this (m) from every other object
FINGER_MARGIN = 0.005
#: a shut finger pair, seen from above (deskorg.robot.mjcf.FINGER_GEOMS): each finger's body reaches 10.5 mm either
#: side of the finger's axis across the closing axis and out to 19.5 mm from the hand's centre plane along it; the
#: pad's face 8.5 mm across, and the body starts 8 mm above the TCP (below that only the pads push)
FINGER_HALF = 0.0105
PAD_HALF = 0.0085
FINGER_OUT = 0.0195
PAD_OUT = 0.0095
PAD_IN = 0.0015
BODY_ABOVE_TCP = 0.008
#: the highest push (m, TCP above the desk): higher, the pads would push a tall object over
MAX_PUSH_Z = 0.045
#: the hand's bottom passes this far (m) over the pushed object's top
OWN_MARGIN = 0.003
#: the pads keep this far (m) inside a flat face's ends
FACE_MARGIN = 0.005
#: a push does not tip the object: desk friction x push height stays under this share of its half-depth along the push
TIP_SHARE = 0.7
#: the offsets (m) tried for a stage spot (set down beside the place, or pushed clear of the pick), nearest first
STAGE_OFFSETS = (0.03, 0.05, 0.08, 0.12, 0.16)
#: a push's TCP path is checked for reach at this spacing (m)
REACH_STEP = 0.02
#: the intermediate offsets (m) tried for a three-leg path (out sideways, along, back), nearest first
DETOUR_OFFSETS = (0.08, -0.08, 0.15, -0.15, 0.25, -0.25)


@dataclass(frozen=True)
class PushLeg:
    """One straight push: the object's centre from ``start`` to ``end`` (desk frame, m), pushed along ``direction``
    (rad, the push's heading); the fingers open to ``opening`` across it (closing axis ``axis_yaw``), first touching
    the object at ``contact`` (desk frame x, y, z: the point of its face in line with the TCP); the TCP goes down at
    ``approach`` (``STANDOFF`` behind the touch), pushes to ``tcp_end`` and backs off to ``retreat`` before lifting.
    ``arm``: the arm that pushes; ``base``: a mobile robot's base pose (``base_link``), still for the whole leg."""

    start: tuple[float, float]
    end: tuple[float, float]
    direction: float
    axis_yaw: float
    opening: float
    contact: tuple[float, float, float]
    approach: tuple[float, float, float]
    tcp_end: tuple[float, float, float]
    retreat: tuple[float, float, float]
    arm: str
    base: Pose | None = None

    @property
    def length(self) -> float:
        return math.hypot(self.end[0] - self.start[0], self.end[1] - self.start[1])

    def to_dict(self) -> dict:
        r6 = lambda v: [round(float(c), 6) for c in v]  # noqa: E731
        out = {"start": r6(self.start), "end": r6(self.end), "direction": round(self.direction, 6),
               "axis_yaw": round(self.axis_yaw, 6), "opening": round(self.opening, 6), "contact": r6(self.contact),
               "approach_tcp": r6(self.approach), "end_tcp": r6(self.tcp_end), "retreat_tcp": r6(self.retreat),
               "arm": self.arm}
        return out


def same_footprint(a: DeskObject, b: DeskObject) -> bool:
    """Whether ``a`` and ``b`` have the same footprint up to a translation (a push moves, it does not turn)."""
    _, _, la, wa, ya = min_rect(a)
    _, _, lb, wb, yb = min_rect(b)
    turn = abs(math.remainder(ya - yb, math.pi))
    return abs(la - lb) < 1e-6 and abs(wa - wb) < 1e-6 and (turn < 1e-4 or abs(la - wa) < 1e-6 and
                                                             abs(math.remainder(ya - yb, math.pi / 2)) < 1e-4)


def push_height(o: DeskObject, prof: RobotProfile) -> float:
    """The TCP's height (m above the desk) for pushing ``o``: at half its height (at most 3 cm), no lower than the
    pads allow (``min_tcp_z``), high enough for the hand's bottom to pass over its top, at most :data:`MAX_PUSH_Z`."""
    return min(MAX_PUSH_Z, max(prof.min_tcp_z, min(0.5 * height(o), 0.03), height(o) - HAND_BOTTOM + 2 * OWN_MARGIN))


def push_problem(o: DeskObject, oid: str, state: Mapping[str, DeskObject], zs: Mapping[str, float],
                 prof: RobotProfile) -> str | None:
    """Why ``o`` (``oid``, on the desk ``state`` with centre heights ``zs``) cannot be pushed; ``None`` when it can."""
    if abs(zs[oid] - height(o) / 2) > 1e-3:
        return "it does not stand on the desk"
    if any(k != oid and (is_in(v, o) or is_in(o, v)) for k, v in state.items()):
        return "something is in or on it"
    z = push_height(o, prof)
    if height(o) > z + HAND_BOTTOM - OWN_MARGIN:
        return f"{height(o) * 1000:.0f} mm tall: the hand's bottom would hit its top"
    return None


@dataclass(frozen=True)
class Pusher:
    """How the shut (or opened) fingers push along a direction: the closing axis ``axis_yaw``, the ``opening``, the
    TCP's distance ``offset`` behind the object's centre when they touch, the fingers' footprint half extents along
    the push and across it, and the hand's."""

    axis_yaw: float
    opening: float
    offset: float
    face: float
    fingers: tuple[float, float]
    hand: tuple[float, float]


#: the pusher's two modes: ``"across"`` (the closing axis across the push: the two pads against a face, or either side
#: of a round one) and ``"along"`` (the closing axis along it, fingers shut: the leading finger's outer face pushes;
#: the hand's narrower side across the push, for a way between tall neighbours)
MODES = ("across", "along")


def pusher(o: DeskObject, direction: float, prof: RobotProfile, mode: str = "across") -> "Pusher | None":
    """The :class:`Pusher` for ``o`` along ``direction`` in ``mode`` (:data:`MODES`); ``None`` where that mode does
    not hold the object square (an upright cylinder's round side is only cradled, ``"across"``)."""
    p = primitive(o)
    z = push_height(o, prof)
    low = height(o) <= z + BODY_ABOVE_TCP  # only the pads reach it
    m = HAND_MARGIN
    if mode == "along":
        if p.type == "cylinder" and p.axis == "z":
            return None
        face = PAD_OUT if low else FINGER_OUT  # the leading pad's outer face, or its finger body's
        along, _ = _extents(o, direction)
        return Pusher(wrap_angle(direction), 0.0, along / 2 + face, face, (FINGER_OUT, FINGER_HALF),
                      (HAND_HALF_LENGTH + m, HAND_HALF_WIDTH + m))
    face = PAD_HALF if low else FINGER_HALF
    axis = wrap_angle(direction + math.pi / 2)
    if p.type == "cylinder" and p.axis == "x":  # lying: end-on, the shut pads square to its flat end
        opening, off = 0.0, p.length / 2 + face
    elif p.type == "cylinder":  # upright: cradled between the two pads
        r = p.dimensions[1]
        opening = min(prof.stroke - 0.01, r)
        yc = opening / 2 + PAD_IN
        off = math.sqrt(max(r * r - yc * yc, 0.0)) + face
    else:
        along, across = _extents(o, direction)
        opening = min(prof.stroke - 0.01, max(0.0, across - 2 * (FINGER_OUT + FACE_MARGIN)))
        off = along / 2 + face
    return Pusher(axis, round(opening, 6), off, face, (FINGER_HALF, opening / 2 + FINGER_OUT),
                  (HAND_HALF_WIDTH + m, HAND_HALF_LENGTH + m))


def _extents(o: DeskObject, direction: float) -> tuple[float, float]:
    """The footprint's extent along ``direction`` and across it (m)."""
    pts = np.asarray(footprint(o).exterior.coords)
    u = np.array([math.cos(direction), math.sin(direction)])
    v = np.array([-u[1], u[0]])
    return float(np.ptp(pts @ u)), float(np.ptp(pts @ v))


def _strip(a: tuple[float, float], b: tuple[float, float], half_width: float, ahead: float, behind: float):
    """The rectangle swept by a box ``half_width`` either side of the line from ``a`` to ``b``, reaching ``ahead``
    beyond ``b`` and ``behind`` before ``a``."""
    from shapely.geometry import Polygon

    d = math.hypot(b[0] - a[0], b[1] - a[1])
    ux, uy = ((b[0] - a[0]) / d, (b[1] - a[1]) / d) if d > 1e-12 else (1.0, 0.0)
    vx, vy = -uy, ux
    p0 = (a[0] - ux * behind, a[1] - uy * behind)
    p1 = (b[0] + ux * ahead, b[1] + uy * ahead)
    return Polygon([(p0[0] + vx * half_width, p0[1] + vy * half_width), (p1[0] + vx * half_width, p1[1] + vy * half_width),
                    (p1[0] - vx * half_width, p1[1] - vy * half_width), (p0[0] - vx * half_width, p0[1] - vy * half_width)])


def _stop_for(prof: RobotProfile, desk, pts: np.ndarray, previous: int | None):
    """``(arm name, base pose or None, stop index or None)`` of the arm (a mobile robot: the base stop) that reaches
    every TCP of ``pts`` (n x 3, desk frame); ``None`` when none does."""
    if prof.base is not None:
        from .mobile import DRIVE_WEIGHT, reach_mask, ring_distance, stops

        st = stops(desk, prof.base)
        ok = np.ones(len(st.s), dtype=bool)
        for p in pts:
            ok &= reach_mask(st, prof, tuple(p))
            if not ok.any():
                return None
        mid = (prof.min_reach + prof.reach) / 2
        worst = np.zeros(len(st.s))
        for p in pts:
            worst = np.maximum(worst, np.abs(np.hypot(p[0] - st.arm_xy[:, 0], p[1] - st.arm_xy[:, 1]) - mid))
        come = np.zeros(len(st.s)) if previous is None else ring_distance(st, st.s, st.s[previous])
        cost = np.where(ok, worst + DRIVE_WEIGHT * come, np.inf)
        i = int(np.argmin(cost))
        return prof.arms[0].name, st.bases[i], i
    for a in prof.arms:
        if all(reaches(a, prof, *p) for p in pts):
            return a.name, None, None
    return None


def _blockers_of_leg(o: DeskObject, start, end, direction: float, others: Sequence[DeskObject],
                     tops: Mapping[str, float], prof: RobotProfile, pz: Pusher) -> tuple[list[str], tuple]:
    """The objects in the way of pushing ``o`` (standing at ``start``) to ``end`` along ``direction`` with pusher
    ``pz``, and the leg's ``(contact, approach, tcp_end, retreat)``."""
    from shapely.geometry import LineString

    z = push_height(o, prof)
    off = pz.offset
    ux, uy = math.cos(direction), math.sin(direction)
    t0 = (start[0] - ux * off, start[1] - uy * off)
    t1 = (end[0] - ux * off, end[1] - uy * off)
    app = (t0[0] - ux * STANDOFF, t0[1] - uy * STANDOFF)
    back = (t1[0] - ux * BACK_OFF, t1[1] - uy * BACK_OFF)
    body0 = footprint(o.moved(*start))
    sweep = body0.union(footprint(o.moved(*end))).convex_hull
    fingers = _strip(app, back, pz.fingers[1], pz.fingers[0], pz.fingers[0])
    hand = _strip(app, back, pz.hand[1], pz.hand[0], pz.hand[0])
    wrist = LineString([app, back]).buffer(WRIST_RADIUS + HAND_MARGIN)
    ahead = sweep.difference(body0)  # what the object sweeps beyond where it stands
    out = []
    for b in others:
        if b.id == o.id:
            continue
        fb = footprint(b)
        top = tops.get(b.id, height(b))
        # a neighbour already closer than SWEEP_CLEARANCE (what crowds a pick) only must not be in the way ahead
        near = fb.distance(body0) < SWEEP_CLEARANCE
        gap = (ahead.distance(fb) if not ahead.is_empty else math.inf) if near else fb.distance(sweep)
        if (gap < SWEEP_CLEARANCE or fb.distance(fingers) < FINGER_MARGIN
                or (top > z + HAND_BOTTOM - HAND_MARGIN and fb.intersects(hand))
                or (top > z + WRIST_BOTTOM - HAND_MARGIN and fb.intersects(wrist))):
            out.append(b.id)
    contact = (start[0] - ux * (off - pz.face), start[1] - uy * (off - pz.face), z)
    return out, (contact, (*app, z), (*t1, z), (*back, z))


def plan_leg(o: DeskObject, start, end, others, tops, prof: RobotProfile, desk, previous: int | None
             ) -> tuple[PushLeg | None, list[str], int | None]:
    """One straight push of ``o`` from ``start`` to ``end`` (object centres), the pusher in the first of
    :data:`MODES` whose way is clear: ``(leg, [], stop)`` when the way is clear and an arm (a base stop) reaches it,
    else ``(None, blockers, None)`` (no blockers: out of reach, or it would tip)."""
    d = math.hypot(end[0] - start[0], end[1] - start[1])
    direction = math.atan2(end[1] - start[1], end[0] - start[0])
    dx, dy = end[0] - start[0], end[1] - start[1]
    for a in _axes(o):  # square to a face when the end is off its axis by a rounding (1 um) only
        if abs(-dx * math.sin(a) + dy * math.cos(a)) < 1e-6:
            direction = wrap_angle(a if dx * math.cos(a) + dy * math.sin(a) > 0 else a + math.pi)
    along, _ = _extents(o, direction)
    if not _direction_ok(o, direction) or friction(o) * push_height(o, prof) > TIP_SHARE * along / 2:
        return None, [], None
    seen: list[str] = []
    for mode in MODES:
        pz = pusher(o, direction, prof, mode)
        if pz is None:
            continue
        blockers, (contact, app, t1, back) = _blockers_of_leg(o, start, end, direction, others, tops, prof, pz)
        if blockers:
            seen += [b for b in blockers if b not in seen]
            continue
        n = max(2, int(math.ceil((d + STANDOFF + BACK_OFF) / REACH_STEP)) + 1)
        got = _stop_for(prof, desk, np.vstack([np.linspace(app, t1, n), [back]]), previous)
        if got is None:
            continue
        arm, base, idx = got
        f = lambda v: tuple(float(c) for c in v)  # noqa: E731
        leg = PushLeg(f(start), f(end), direction, pz.axis_yaw, pz.opening, f(contact), f(app), f(t1),
                      f(back), arm, base)
        return leg, [], idx
    return None, seen, None


def _axes(o: DeskObject) -> tuple[float, float]:
    """The object's own axes (rad): along its footprint's long side and across it."""
    _, _, _, _, yaw = min_rect(o)
    return yaw, yaw + math.pi / 2


def push_path(o: DeskObject, start, end, others, tops, prof: RobotProfile, desk, previous: int | None
              ) -> tuple[tuple[PushLeg, ...] | None, list[str]]:
    """The legs that push ``o`` (standing at ``start``) to ``end``, each along one of its own axes (a flat pusher
    square to a face): one leg when ``end`` lies on an axis through ``start``, else two (along one axis then the
    other, either order), else three (out sideways, along, back in).  ``(legs, [])``, or ``(None, blockers)``."""
    ua, va = _axes(o)
    u = np.array([math.cos(ua), math.sin(ua)])
    v = np.array([math.cos(va), math.sin(va)])
    s, e = np.asarray(start, float), np.asarray(end, float)
    du, dv = float((e - s) @ u), float((e - s) @ v)
    seen: list[str] = []
    cands: list[list[np.ndarray]] = []
    if abs(du) < 1e-6 or abs(dv) < 1e-6:
        cands.append([s, e])
    else:
        cands += [[s, s + du * u, e], [s, s + dv * v, e]]
    for off in DETOUR_OFFSETS:  # out sideways, along, back in
        for side, main, d_main in ((v, u, du), (u, v, dv)):
            if abs(d_main) < 1e-6:
                continue
            a = s + off * side
            b = a + d_main * main
            cands.append([s, a, b, e])
    grid = _grid_path(o, s, e, u, v, du, dv, others, tops, prof, desk)
    if grid is not None:
        cands.insert(0, grid)
    for way in cands:
        legs = _legs_along(o, way, others, tops, prof, desk, previous, seen)
        if legs:
            return tuple(legs), []
    return None, seen


def _legs_along(o, way, others, tops, prof, desk, previous, seen, depth: int = 0) -> list[PushLeg] | None:
    """The checked legs through the waypoints ``way`` (object centres); a leg that no one stop reaches is split in
    two (the base drives between the halves).  ``None`` when a leg is blocked (its blockers added to ``seen``)."""
    legs, prev = [], previous
    for a, b in zip(way, way[1:]):
        if math.hypot(*(b - a)) < 1e-6:
            continue
        if not _on_desk(o.moved(*b), desk):
            return None
        leg, blk, idx = plan_leg(o.moved(*a), tuple(a), tuple(b), others, tops, prof, desk, prev)
        if leg is None:
            if blk:
                seen += [k for k in blk if k not in seen]
                return None
            if depth >= 3 or math.hypot(*(b - a)) < 0.1:
                return None
            halves = _legs_along(o, [a, (a + b) / 2, b], others, tops, prof, desk, prev, seen, depth + 1)
            if halves is None:
                return None
            legs += halves
            prev = _stop_index(prof, desk, halves[-1].base)
            continue
        legs.append(leg)
        prev = idx if idx is not None else prev
    return legs or None


#: the grid search's spacing (m) and what starting a new leg costs (m of path): a lift, an approach, a re-touch
GRID = 0.02
TURN_COST = 0.25
#: the grid keeps this much (m) beyond the exact check's margins, so that its paths pass that check
GRID_SLACK = 0.001


def _grid_path(o, s, e, u, v, du, dv, others, tops, prof, desk) -> list[np.ndarray] | None:
    """Waypoints of the shortest push path (fewest legs first, :data:`TURN_COST`) on a grid along the object's axes
    ``u``, ``v`` through ``s`` and ``e`` (:class:`_Grid`); ``None`` when the grid has no path."""
    nu = max(1, int(round(abs(du) / GRID))) if abs(du) > 1e-6 else 0
    nv = max(1, int(round(abs(dv) / GRID))) if abs(dv) > 1e-6 else 0
    g = _Grid(o, s, u, v, abs(du / nu) if nu else GRID, abs(dv / nv) if nv else GRID, others, tops, prof, desk)
    target = (g.i0 + int(round(du / g.su)), g.j0 + int(round(dv / g.sv)))
    g.search(target)
    way = g.way(target)
    if way is None:
        return None
    way[-1] = e.copy()
    return way


class _Grid:
    """Push paths on a grid of object centres along the object's axes ``u``, ``v`` (spacings ``su``, ``sv``) through
    ``s``: each cell checked for the object's footprint (on the desk, :data:`SWEEP_CLEARANCE` from the others) and, per
    push direction, the fingers' and the hand's footprints behind it, the approach included (others as their
    footprints' bounds in the object's frame, so conservative); :meth:`search` is Dijkstra over (cell, direction),
    each new leg costing :data:`TURN_COST`."""

    def __init__(self, o, s, u, v, su, sv, others, tops, prof, desk):
        self.s, self.u, self.v, self.su, self.sv = s, u, v, su, sv
        corners = np.array([(x, y) for x in (-desk.width / 2, desk.width / 2)
                            for y in (-desk.depth / 2, desk.depth / 2)])
        cu, cv = (corners - s) @ u, (corners - s) @ v
        ku = np.arange(int(math.floor(cu.min() / su)), int(math.ceil(cu.max() / su)) + 1) * su
        kv = np.arange(int(math.floor(cv.min() / sv)), int(math.ceil(cv.max() / sv)) + 1) * sv
        gu, gv = np.meshgrid(ku, kv, indexing="ij")
        self.pts = s + gu[..., None] * u + gv[..., None] * v
        self.i0, self.j0 = int(np.argmin(np.abs(ku))), int(np.argmin(np.abs(kv)))
        fp = np.asarray(footprint(o).exterior.coords) - s
        hu, hv = float(np.abs(fp @ u).max()), float(np.abs(fp @ v).max())
        boxes = []  # others' bounds in the object's frame, with their tops
        for b in others:
            q = np.asarray(footprint(b).exterior.coords) - s
            boxes.append(((q @ u).min(), (q @ u).max(), (q @ v).min(), (q @ v).max(), tops.get(b.id, height(b))))
        ok = np.ones(gu.shape, dtype=bool)
        for cx, cy in ((hu, hv), (hu, -hv), (-hu, hv), (-hu, -hv)):
            p = self.pts + cx * u + cy * v
            ok &= (np.abs(p[..., 0]) <= desk.width / 2 + 1e-9) & (np.abs(p[..., 1]) <= desk.depth / 2 + 1e-9)
        clr = SWEEP_CLEARANCE + GRID_SLACK
        for bu0, bu1, bv0, bv1, _ in boxes:
            ok &= ~((gu > bu0 - hu - clr) & (gu < bu1 + hu + clr) & (gv > bv0 - hv - clr) & (gv < bv1 + hv + clr))
        self.free = ok
        z = push_height(o, prof)
        self.dirs = []
        for ax, sign in ((0, 1), (0, -1), (1, 1), (1, -1)):
            yaw = math.atan2(*(sign * (u if ax == 0 else v))[::-1])
            okd = np.zeros(gu.shape, dtype=bool)
            pzs = [pusher(o, yaw, prof, mode) for mode in MODES] if _direction_ok(o, yaw) else []
            along, side = (gu, gv) if ax == 0 else (gv, gu)
            for pz in (q for q in pzs if q is not None):
                okm = np.ones(gu.shape, dtype=bool)
                # the fingers behind the object along the push, STANDOFF deeper for the approach
                back0, back1 = pz.offset + pz.fingers[0] + STANDOFF, pz.offset - pz.fingers[0]
                half = pz.fingers[1]
                hand_back, hand_front = pz.offset + pz.hand[0] + STANDOFF, pz.offset - pz.hand[0]
                hand_half = pz.hand[1]
                for bu0, bu1, bv0, bv1, top in boxes:
                    a0, a1, s0, s1 = (bu0, bu1, bv0, bv1) if ax == 0 else (bv0, bv1, bu0, bu1)
                    if sign < 0:
                        a0, a1 = -a1, -a0
                    al = along * sign
                    m = FINGER_MARGIN + GRID_SLACK
                    okm &= ~((al - back0 < a1 + m) & (al - back1 > a0 - m) & (side - half < s1 + m)
                             & (side + half > s0 - m))
                    if top > z + HAND_BOTTOM - HAND_MARGIN:
                        okm &= ~((al - hand_back < a1) & (al - hand_front > a0) & (side - hand_half < s1)
                                 & (side + hand_half > s0))
                okd |= okm
            # where it stands it may be crowded (that is why it is pushed): the fingers' room alone counts there
            start_ok = bool(okd[self.i0, self.j0])
            okd &= ok
            okd[self.i0, self.j0] = start_ok
            self.dirs.append(okd)
        self.best: dict = {}

    def search(self, target=None, limit: float = math.inf) -> None:
        """Dijkstra from the start cell (to ``target`` when given, else every cell up to cost ``limit``)."""
        import heapq

        steps = ((1, 0), (-1, 0), (0, 1), (0, -1))
        n_i, n_j = self.free.shape
        best, heap = self.best, []
        for k in range(4):
            if self.dirs[k][self.i0, self.j0]:
                heapq.heappush(heap, (TURN_COST, self.i0, self.j0, k))
                best[(self.i0, self.j0, k)] = (TURN_COST, None)
        while heap:
            cost, i, j, k = heapq.heappop(heap)
            if best.get((i, j, k), (math.inf,))[0] < cost - 1e-12 or cost > limit:
                continue
            if (i, j) == target:
                return
            di, dj = steps[k]
            moves = [((i + di, j + dj, k), cost + (self.su if di else self.sv))]
            moves += [((i, j, k2), cost + TURN_COST) for k2 in range(4) if k2 != k]
            for (a, b, k2), c2 in moves:
                if not (0 <= a < n_i and 0 <= b < n_j) or not self.dirs[k2][a, b]:
                    continue
                if c2 < best.get((a, b, k2), (math.inf,))[0] - 1e-12:
                    best[(a, b, k2)] = (c2, (i, j, k))
                    heapq.heappush(heap, (c2, a, b, k2))

    def reached(self) -> list[tuple[float, tuple[int, int]]]:
        """``(cost, cell)`` of every cell the last search reached where the object may rest, cheapest first."""
        out: dict[tuple[int, int], float] = {}
        for (i, j, _), (c, _) in self.best.items():
            if self.free[i, j] and c < out.get((i, j), math.inf):
                out[(i, j)] = c
        return sorted((c, ij) for ij, c in out.items())

    def way(self, cell) -> list[np.ndarray] | None:
        """The waypoints (object centres) of the cheapest path found to ``cell``, or ``None``."""
        ends = [(self.best[(cell[0], cell[1], k)][0], (cell[0], cell[1], k)) for k in range(4)
                if (cell[0], cell[1], k) in self.best]
        if not ends:
            return None
        node = min(ends)[1]
        chain = []
        while node is not None:
            chain.append(node)
            node = self.best[node][1]
        chain.reverse()
        way = [self.s.copy()]
        for (a, b, k), (_, _, k2) in zip(chain, chain[1:]):
            if k2 != k and (a, b) != (self.i0, self.j0):
                way.append(self.pts[a, b].copy())
        way.append(self.pts[cell[0], cell[1]].copy())
        return way


def _direction_ok(o: DeskObject, direction: float) -> bool:
    """Whether ``o`` may be pushed along ``direction``: anything upright, a lying cylinder only end-on (along its
    axis; pushed across it, it rolls)."""
    p = primitive(o)
    if p.type == "cylinder" and p.axis == "x":
        return abs(math.sin(direction - p.yaw)) < 1e-6
    return True


def _on_desk(o: DeskObject, desk) -> bool:
    x0, y0, x1, y1 = bounds(o)
    hw, hd = desk.width / 2 + 1e-9, desk.depth / 2 + 1e-9
    return x0 >= -hw and x1 <= hw and y0 >= -hd and y1 <= hd


def _stop_index(prof: RobotProfile, desk, base: Pose | None) -> int | None:
    if base is None or prof.base is None:
        return None
    from .mobile import stops

    return stops(desk, prof.base).bases.index(base)


def _push_step(run, s, o: DeskObject, start, end, kind: str, before, zs, previous: int | None, verdict):
    """A push step of ``o`` from ``start`` to ``end`` on the desk ``before`` (with its verdict), or ``(None,
    blockers)``."""
    prof = run.p.robot
    assert prof is not None
    others = [v for k, v in before.items() if k != s.object]
    tops = {k: zs[k] + height(before[k]) / 2 for k in before}
    legs, blk = push_path(o.moved(*start), start, end, others, tops, prof, run.current.desk, previous)
    if legs is None:
        return None, blk
    return _as_push(s, legs, start, end, kind, height(o) / 2, verdict), []


def _as_push(s, legs, start, end, kind: str, z: float, verdict):
    """Plan step ``s`` made a push from ``start`` to ``end`` (object centres at height ``z``) along ``legs``, its
    verdict ``verdict`` (a planner verdict, the step's as a pick-and-place) made the push's: feasible, the legs
    having been checked (this module sits below the planner and builds its records from the ones it is given)."""
    base = None if legs[0].base is None else (legs[0].base, legs[-1].base)
    check = replace(verdict, arm=legs[0].arm, grasp_problem=None, pick_blockers=(), place_blockers=(),
                    insert_problem=None, base=base)
    return replace(s, pick=Pose(*start, z), place=Pose(*end, z), kind=kind, check=check, base=base, push=tuple(legs),
                   grasp_turn=0.0, grasp_kind="top")


def push_legs(run, s, c, before: Mapping[str, DeskObject], zs: Mapping[str, float]) -> list | None:
    """Step ``s`` (refused as a pick-and-place with verdict ``c`` on the desk ``before`` it) done with pushes, as
    the module docstring says; ``None`` when no push makes it feasible.  Each returned step carries its verdict."""
    prof = run.p.robot
    assert prof is not None
    o = before[s.object]
    placed = run.tgt[s.object].moved(s.place.x, s.place.y) if s.kind == "goal" else \
        run.cur[s.object].moved(s.place.x, s.place.y)
    if not same_footprint(o, placed) or (s.kind == "goal" and run.inside[s.object]):
        return None
    if push_problem(o, s.object, before, zs, prof) is not None:
        return None
    if abs(s.place.z - height(o) / 2) > 1e-3:  # set down on something: not a push
        return None
    start, end = (s.pick.x, s.pick.y), (s.place.x, s.place.y)
    previous = run.stop
    if c.grasp_problem is not None:
        if not c.grasp_problem.startswith(("too_wide", "too_flat")):
            return None
        step, _ = _push_step(run, s, o, start, end, s.kind, before, zs, previous, c)
        return None if step is None else [step]
    if c.pick_blockers:
        return _push_clear(run, s, o, start, end, before, zs, previous, bool(c.place_blockers))
    if c.place_blockers:
        return _set_beside(run, s, o, start, end, before, zs, previous)
    return None


def _spots(o: DeskObject, at, desk) -> list[tuple[float, float]]:
    """Spots around ``at`` on a grid along ``o``'s axes (:data:`STAGE_OFFSETS` each way, and their combinations),
    nearest first, where ``o`` lies on the desk; a lying cylinder's only along its axis (it is pushed end-on)."""
    ua, va = _axes(o)
    u, v = np.array([math.cos(ua), math.sin(ua)]), np.array([math.cos(va), math.sin(va)])
    offs = (0.0,) + tuple(x for d in STAGE_OFFSETS for x in (d, -d))
    lying = not _direction_ok(o, va)
    cands = sorted(((a, b) for a in offs for b in offs if (a or b) and not (lying and b)),
                   key=lambda ab: (math.hypot(*ab), bool(ab[0] and ab[1])))
    out = []
    for a, b in cands:
        p = (round(at[0] + a * u[0] + b * v[0], 6), round(at[1] + a * u[1] + b * v[1], 6))
        if _on_desk(o.moved(*p), desk):
            out.append(p)
    return out


def _free(o: DeskObject, at, before, oid: str) -> bool:
    body = footprint(o.moved(*at))
    return all(footprint(v).distance(body) >= SWEEP_CLEARANCE for k, v in before.items() if k != oid)


#: at most this many stage spots are tried per step (each costs a push search)
MAX_STAGES = 12


def _set_beside(run, s, o, start, end, before, zs, previous) -> "list | None":
    """Set ``o`` down beside its place (a ``stage`` step with finger room), then push it in."""
    tried = 0
    for spot in _spots(o, end, run.current.desk):
        if not _free(o, spot, before, s.object):
            continue
        stage = replace(s, place=replace(s.place, x=spot[0], y=spot[1]), kind="stage", check=None, base=None)
        saved = run.stop
        stage, c1 = run.graspable(before, zs, stage)
        run.stop = saved
        if not c1.feasible:
            continue
        tried += 1
        mid = dict(before)
        mid[s.object] = o.moved(*spot)
        prev = _stop_index(run.p.robot, run.current.desk, None if c1.base is None else c1.base[1])
        step, _ = _push_step(run, s, o, spot, end, s.kind, mid, zs, prev if prev is not None else previous, c1)
        if step is not None:
            return [replace(stage, check=c1, base=c1.base), step]
        if tried >= MAX_STAGES:
            break
    return None


def _push_clear(run, s, o, start, end, before, zs, previous, place_blocked: bool) -> "list | None":
    """Push ``o`` clear of what crowds its pick (a ``stage`` push to the nearest spot, by push path, where the fingers
    have room), then pick it there (and, when its place is crowded too, set it down beside the place and push it
    in)."""
    prof = run.p.robot
    others = [v for k, v in before.items() if k != s.object]
    tops = {k: zs[k] + height(before[k]) / 2 for k in before}
    ua, va = _axes(o)
    g = _Grid(o, np.asarray(start, float), np.array([math.cos(ua), math.sin(ua)]),
              np.array([math.cos(va), math.sin(va)]), GRID, GRID, others, tops, prof, run.current.desk)
    g.search(limit=3 * TURN_COST + max(STAGE_OFFSETS))
    tried = 0
    for _, cell in g.reached():
        if cell == (g.i0, g.j0):
            continue
        spot = tuple(round(float(c), 6) for c in g.pts[cell])
        mid = dict(before)
        mid[s.object] = o.moved(*spot)
        rest = replace(s, pick=replace(s.pick, x=spot[0], y=spot[1]), check=None, base=None)
        saved = run.stop
        try:
            rest, c2 = run.graspable(mid, zs, rest)
            if c2.pick_blockers or c2.grasp_problem is not None or not c2.reachable:
                continue
            if not c2.feasible and not (place_blocked and not c2.insert_problem):
                continue
            tried += 1
            if tried > MAX_STAGES:
                return None
            way = g.way(cell)
            seen: list[str] = []
            legs = None if way is None else _legs_along(o, way, others, tops, prof, run.current.desk, previous, seen)
            if legs is None:
                continue
            first = _as_push(s, legs, start, spot, "stage", height(o) / 2, c2)
            run.stop = _stop_index(prof, run.current.desk, None if first.base is None else first.base[1])
            rest, c2 = run.graspable(mid, zs, rest)
            if c2.feasible:
                return [first, replace(rest, check=c2, base=c2.base)]
            if c2.place_blockers and not c2.pick_blockers and c2.grasp_problem is None:
                more = _set_beside(run, rest, o.moved(*spot), spot, end, mid, zs, run.stop)
                if more is not None:
                    return [first] + more
        finally:
            run.stop = saved
    return None


def check_push(run, before: Mapping[str, DeskObject], zs: Mapping[str, float], s
               ) -> tuple[str | None, tuple[str, ...], str | None]:
    """The verdict on a push step ``s`` (its legs as given, e.g. read back from a plan file) against the desk
    ``before`` it: every leg clear and reached, each starting where the last ended.  ``(arm, blockers, why)``: the
    arm (``None``: out of reach), the objects in a leg's way and what else is wrong (``None``: nothing)."""
    prof = run.p.robot
    assert prof is not None and s.push
    o = before[s.object]
    others = [v for k, v in before.items() if k != s.object]
    tops = {k: zs[k] + height(before[k]) / 2 for k in before}
    why = push_problem(o, s.object, before, zs, prof)
    at = centre(o)
    blockers: list[str] = []
    arm: str | None = s.push[0].arm
    for leg in s.push:
        if math.hypot(leg.start[0] - at[0], leg.start[1] - at[1]) > 1e-4:
            why = why or f"a push leg starts at ({leg.start[0]:.3f}, {leg.start[1]:.3f}), not where the object is"
        got, blk, _ = plan_leg(o.moved(*leg.start), leg.start, leg.end, others, tops, prof, run.current.desk, None)
        blockers += [b for b in blk if b not in blockers]
        if got is None and not blk:
            arm = None
        if got is not None:
            why = why or _leg_differs(leg, got)
        at = leg.end
    if math.hypot(at[0] - s.place.x, at[1] - s.place.y) > 1e-4:
        why = why or "the push legs do not end at the step's place"
    return arm, tuple(blockers), None if why is None else f"push: {why}"


def _leg_differs(leg: PushLeg, planned: PushLeg) -> str | None:
    """How ``leg`` (as given, e.g. read from a plan file) differs from the leg the push planner gives for its start
    and end (``planned``): the pusher's closing axis (either twin), opening, contact and TCP poses are what the hand
    runs, so they must be the planner's, not only its start and end; ``None`` when they agree."""
    if abs(math.remainder(leg.direction - planned.direction, 2 * math.pi)) > 1e-4:
        return f"a push leg's direction {leg.direction:.4f} is not its start-to-end heading {planned.direction:.4f}"
    if abs(math.remainder(leg.axis_yaw - planned.axis_yaw, math.pi)) > 1e-4:
        return f"a push leg's axis_yaw {leg.axis_yaw:.4f} is not the pusher's {planned.axis_yaw:.4f}"
    if abs(leg.opening - planned.opening) > 1e-5:
        return f"a push leg's opening {leg.opening:.4f} m is not the pusher's {planned.opening:.4f} m"
    for name, a, b in (("contact", leg.contact, planned.contact), ("approach_tcp", leg.approach, planned.approach),
                       ("end_tcp", leg.tcp_end, planned.tcp_end), ("retreat_tcp", leg.retreat, planned.retreat)):
        if math.dist(a, b) > 1e-4:
            return (f"a push leg's {name} ({', '.join(f'{v:.4f}' for v in a)}) is not the pusher's "
                    f"({', '.join(f'{v:.4f}' for v in b)})")
    return None
