"""Judge a simulated object's final pose in 3-D: where it is, how high, how tilted, what holds it up.

Both simulators (the ideal gripper of :mod:`deskorg.robot.sim` and the Panda of :mod:`deskorg.robot.arm`) hand
this module each object's solid (:class:`Solid`: its shape in its body frame, as that simulator built it) and
its pose, and ask :func:`rest_problems` whether it rests where the goal wants it:

* **position**: its centre within ``limit`` (2 cm, the study's criterion) of the target in the plane (a long thin
  thing standing IN a cup: inside the cup, as below);
* **tilt**: its upright axis (a lying cylinder: its long axis in the desk plane) within :data:`TILT_LIMIT`; a long
  thin thing IN a hollow cup (a pen) stands in it: its long axis off the vertical at most as the cup lets it lean
  (:func:`lean_limit`);
* **support**: on the desk, its bottom at the desk top (within :data:`HEIGHT_LIMIT`); IN a solid object, its
  bottom on that one's top and its centre over it; IN a hollow container (a cup), its centre inside the
  container's wall and its bottom below the rim (a marker lying across a cup's rim is not IN the cup).

Each problem is ``(outcome class, text)``: ``misplaced``, ``tilted``, ``not_contained``, ``unsupported``.
Pure numpy, no physics engine.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: an object's centre this far (m) off its target in the plane is misplaced (the study's demonstration criterion)
ERROR_LIMIT = 0.02
#: an object tilted more than this (degrees) has fallen over
TILT_LIMIT = 20.0
#: a resting object's bottom this far (m) from the top that should hold it up is not resting on it
HEIGHT_LIMIT = 0.005
#: a pushed object turned more than this (degrees) about the vertical is misplaced (a push does not mean to turn it)
TURN_LIMIT = 10.0


@dataclass(frozen=True)
class Solid:
    """An object's shape in its body frame: ``kind`` ``box`` (``half`` = half sizes along the body's x, y, z) or
    ``cylinder`` (``half`` = radius, half length, its axis along body ``axis``: 0 = x, lying, 2 = z, upright);
    ``hollow``: an open-topped shell of wall ``wall`` (a cup)."""

    kind: str
    half: tuple[float, ...]
    axis: int = 2
    hollow: bool = False
    wall: float = 0.0


@dataclass(frozen=True)
class Body:
    """A solid at a world pose: ``pos`` its centre, ``rot`` its 3x3 rotation (body to world)."""

    solid: Solid
    pos: np.ndarray
    rot: np.ndarray

    def half_height(self) -> float:
        """Half its vertical extent in the world."""
        s, r = self.solid, self.rot
        if s.kind == "box":
            return float(sum(abs(r[2, i]) * s.half[i] for i in range(3)))
        radius, half_len = s.half
        uz = abs(float(r[2, s.axis]))
        return uz * half_len + radius * math.sqrt(max(0.0, 1.0 - uz * uz))

    @property
    def bottom(self) -> float:
        return float(self.pos[2]) - self.half_height()

    @property
    def top(self) -> float:
        return float(self.pos[2]) + self.half_height()

    def tilt_deg(self) -> float:
        """How far it is from its resting orientation: a lying cylinder's axis out of the desk plane (it may
        roll about it), else its body z axis off the world's."""
        if self.solid.kind == "cylinder" and self.solid.axis == 0:
            return math.degrees(math.asin(min(1.0, abs(float(self.rot[2, 0])))))
        return math.degrees(math.acos(max(-1.0, min(1.0, float(self.rot[2, 2])))))

    def local(self, p) -> np.ndarray:
        """World point ``p`` in this body's frame."""
        return self.rot.T @ (np.asarray(p, dtype=float) - self.pos)


def over(b: Body, support: Body) -> bool:
    """Whether ``b``'s centre lies over ``support``'s footprint (in its upright frame)."""
    x, y, _ = support.local(b.pos)
    s = support.solid
    if s.kind == "box":
        return abs(x) <= s.half[0] and abs(y) <= s.half[1]
    if s.axis == 2:
        return math.hypot(x, y) <= s.half[0]
    return abs(x) <= s.half[1] and abs(y) <= s.half[0]


def inside(b: Body, cup: Body) -> tuple[bool, str]:
    """Whether ``b`` is inside the hollow ``cup``: its centre within the wall, its bottom below the rim."""
    x, y, _ = cup.local(b.pos)
    s = cup.solid
    r_in = (s.half[0] if s.kind == "cylinder" else min(s.half[0], s.half[1])) - s.wall
    off = math.hypot(x, y) if s.kind == "cylinder" else max(abs(x) - (s.half[0] - s.wall),
                                                             abs(y) - (s.half[1] - s.wall), 0.0)
    if (s.kind == "cylinder" and off > r_in) or (s.kind == "box" and off > 0):
        return False, f"its centre is {off * 1000:.0f} mm from the axis, outside the {r_in * 1000:.0f} mm interior"
    if b.bottom > cup.top - HEIGHT_LIMIT:
        return False, (f"it rests on the rim (its bottom at {b.bottom * 1000:.0f} mm, the rim at "
                       f"{cup.top * 1000:.0f} mm)")
    return True, ""


def long_axis(s: Solid) -> int | None:
    """The body axis a long thin solid (a writing tool: its length at least 3x its other sides) lies along, else
    ``None``."""
    if s.kind == "cylinder":
        radius, half_len = s.half
        return s.axis if half_len >= 3 * radius else None
    i = max(range(3), key=lambda k: s.half[k])
    return i if all(s.half[i] >= 3 * s.half[k] for k in range(3) if k != i) else None


def lean_limit(cup: Body) -> float:
    """The most (degrees) a long thing standing IN the hollow ``cup`` leans: from its floor's edge to the opposite rim
    (the interior's diagonal), plus :data:`LEAN_MARGIN`."""
    s = cup.solid
    r_in = (s.half[0] if s.kind == "cylinder" else min(s.half[0], s.half[1])) - s.wall
    deep = 2 * (s.half[1] if s.kind == "cylinder" else s.half[2]) - s.wall
    return math.degrees(math.atan2(2 * r_in, deep)) + LEAN_MARGIN


#: what a long thing standing IN a cup may lean beyond the cup's own diagonal (deg): its thickness, the wall's facets
LEAN_MARGIN = 3.0


def stands_in(b: Body, support: Body | None) -> bool:
    """Whether ``b`` is judged as standing IN ``support``: a long thin thing (:func:`long_axis`) too long to lie in
    a cup (an upright hollow cylinder; not any open container: a pen lying in a tray lies)."""
    axis = long_axis(b.solid)
    return (support is not None and support.solid.hollow and support.solid.kind == "cylinder"
            and support.solid.axis == 2 and axis is not None
            # too long to lie in it (a pen); a shorter thing (a USB stick) may lie on the cup's floor as set down
            and 2 * (b.solid.half[1] if b.solid.kind == "cylinder" else b.solid.half[axis])
            > 2 * (support.solid.half[0] - support.solid.wall))


def tilt_deg(b: Body, support: Body | None) -> float:
    """How far (degrees) ``b`` leans from how it should rest on ``support`` (``None``: the desk): standing IN it
    (:func:`stands_in`), its long axis off the vertical; else :meth:`Body.tilt_deg` (a pen lying on the desk: its
    axis out of the desk plane)."""
    if stands_in(b, support):
        axis = long_axis(b.solid)
        return math.degrees(math.acos(min(1.0, abs(float(b.rot[2, axis])))))
    return b.tilt_deg()


def rest_problems(b: Body, target_xy: tuple[float, float], support: Body | None, support_name: str = "desk",
                  limit: float = ERROR_LIMIT, desk_top: float = 0.0) -> list[tuple[str, str]]:
    """Every way ``b`` does not rest as wanted: at ``target_xy`` (within ``limit``), upright, held up by
    ``support`` (``None``: the desk, its top at ``desk_top``) as the module docstring says."""
    out: list[tuple[str, str]] = []
    err = math.hypot(float(b.pos[0]) - target_xy[0], float(b.pos[1]) - target_xy[1])
    standing = stands_in(b, support)
    # a long thing standing IN a cup is where it should be when it is inside the cup (below): leaning on the rim, a
    # 13 cm pen's centre lies up to ~3 cm off the cup's axis
    if err > limit and not standing:
        out.append(("misplaced", f"{err * 1000:.1f} mm from its target in the plane (limit {limit * 1000:g} mm)"))
    if standing:
        # a long thing IN a cup (a pen in a pen cup) stands in it, leaning on the rim at most as the cup lets it
        lean = tilt_deg(b, support)
        if lean > lean_limit(support):
            out.append(("tilted", f"leans {lean:.0f} deg off upright IN {support_name} (the cup lets it lean "
                                  f"{lean_limit(support):.0f})"))
    else:
        tilt = b.tilt_deg()
        if tilt > TILT_LIMIT:
            out.append(("tilted", f"tilted {tilt:.0f} deg (limit {TILT_LIMIT:g})"))
    if support is None:
        gap = b.bottom - desk_top
        if abs(gap) > HEIGHT_LIMIT:
            where = "below the desk top (fell off?)" if gap < 0 else "above the desk top (resting on something)"
            out.append(("unsupported", f"its bottom is {abs(gap) * 1000:.0f} mm {where}"))
    elif support.solid.hollow:
        ok, why = inside(b, support)
        if not ok:
            out.append(("not_contained", f"not IN {support_name}: {why}"))
    else:
        gap, on_top = b.bottom - support.top, over(b, support)
        if abs(gap) > HEIGHT_LIMIT or not on_top:
            out.append(("not_contained", f"not resting on {support_name}: its bottom is {gap * 1000:+.0f} mm from "
                                         f"that one's top" + ("" if on_top else ", its centre beside it")))
    return out


def body_yaw(rot: np.ndarray) -> float:
    """The yaw (rad) of a body's x axis in the desk plane (``rot``: its 3x3 rotation, body to world)."""
    return math.atan2(float(rot[1, 0]), float(rot[0, 0]))


def turn_deg(o, yaw0: float, yaw1: float) -> float:
    """How far (degrees) ``o`` (a desk object) turned about the vertical from body yaw ``yaw0`` to ``yaw1``, up to
    its footprint's symmetry: none for an upright cylinder (round), a quarter turn for a square box, a half turn
    otherwise (a lying cylinder, a marker, is symmetric only end for end: turned 90 deg it lies across its place)."""
    from .profiles import primitive

    p = primitive(o)
    if p.type == "cylinder" and p.axis == "z":
        return 0.0
    period = math.pi / 2 if p.type == "box" and abs(p.length - p.width) < 1e-6 else math.pi
    return abs(math.degrees(math.remainder(yaw1 - yaw0, period)))


def centres_and_tilts(bodies: dict[str, Body]) -> tuple[dict[str, tuple[float, float, float]], dict[str, float]]:
    """Each body's centre ``(x, y, z)`` and its tilt in degrees (:meth:`Body.tilt_deg`), as the results report them."""
    return ({oid: tuple(float(v) for v in b.pos) for oid, b in bodies.items()},
            {oid: b.tilt_deg() for oid, b in bodies.items()})
