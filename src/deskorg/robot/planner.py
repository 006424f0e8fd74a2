"""Pick-and-place planning: the ordered moves that take a desk from its current state to a goal.

:func:`make_plan` orders one pick-and-place step per move so that

* containers reach their goal before anything that goes IN them;
* an object whose goal spot is occupied waits until the spot is clear, and when
  every remaining object waits (a cycle of blocked spots, e.g. two objects
  swapping places) one blocker is first set aside on a free *buffer* spot,
  found by a grid search over the desk's free space;
* objects already within ``tolerance`` of their goal are left alone;
* no object is ever set down overlapping another (except IN its goal container).

Poses are object-centre poses ``(x, y, z, yaw)`` in the desk frame (origin at the
desk's centre, z up from the desk surface; see ``docs/plan.md``).  The simulator
(:mod:`deskorg.robot.sim`) models every object as a solid box or cylinder, so an
object IN a container is set down on the container's top.

:func:`plan_to_dict` / :func:`write_plan` write the plain JSON/YAML a robot
program reads without deskorg, optionally with poses in a robot's base frame;
:func:`read_plan` validates such a file whole, replaying every step, before
anything uses it.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from ..core.annotation import is_in
from ..core.domain import DeskObject, Scene
from ..core.files import atomic_write_text
from ..core.geometry import bounds, centre, overlap_area
from ..core.scenefile import Problem, SceneFileError, parse_scenes, scene_to_dict
from ..errors import PlanError  # noqa: F401  (re-exported: defined in deskorg.errors)

PLAN_FORMAT = "deskorg-plan"
PLAN_VERSION = 1
#: height (m) and mass (kg) assumed for objects whose scene gives none
DEFAULT_HEIGHT = 0.05
DEFAULT_MASS = 0.1
#: an object this close (m) to its goal centre is at its goal
TOLERANCE = 0.005
#: default vertical lift above pick and place poses (m)
APPROACH_HEIGHT = 0.10
#: how far (m) a carried object's bottom stays above the tallest object on the desk
CARRY_CLEARANCE = 0.02
#: gap (m) kept around a buffer spot, and the spacing of the buffer search grid
BUFFER_CLEARANCE = 0.01
BUFFER_GRID = 0.01
#: overlap areas up to this (m^2) count as touching, not overlapping
_EPS_AREA = 1e-9


@dataclass(frozen=True)
class Pose:
    """An object-centre pose: position (m) and rotation about z (rad)."""

    x: float
    y: float
    z: float
    yaw: float = 0.0

    def to_dict(self) -> dict[str, float]:
        return {"x": round(self.x, 6), "y": round(self.y, 6), "z": round(self.z, 6), "yaw": round(self.yaw, 6)}


def desk_to_base(p: Pose, desk_pose: Pose) -> Pose:
    """``p`` (desk frame) in the robot base frame, where the desk frame sits at ``desk_pose``."""
    c, s = math.cos(desk_pose.yaw), math.sin(desk_pose.yaw)
    return Pose(desk_pose.x + c * p.x - s * p.y, desk_pose.y + s * p.x + c * p.y, desk_pose.z + p.z,
                _wrap(p.yaw + desk_pose.yaw))


def base_to_desk(p: Pose, desk_pose: Pose) -> Pose:
    """The inverse of :func:`desk_to_base`."""
    c, s = math.cos(desk_pose.yaw), math.sin(desk_pose.yaw)
    dx, dy = p.x - desk_pose.x, p.y - desk_pose.y
    return Pose(c * dx + s * dy, -s * dx + c * dy, p.z - desk_pose.z, _wrap(p.yaw - desk_pose.yaw))


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def parse_pose(text: str) -> Pose:
    """``"x,y,z,yaw"`` (metres, radians) as a :class:`Pose`; ``ValueError`` naming the bad text."""
    parts = [p.strip() for p in text.split(",")]
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        vals = []
    if len(vals) != 4 or not all(math.isfinite(v) for v in vals):
        raise ValueError(f"desk pose {text!r} is not 'x,y,z,yaw': four numbers (metres, radians) separated by commas")
    return Pose(*vals)


@dataclass(frozen=True)
class PlanStep:
    """One pick-and-place: lift ``object`` from ``pick`` straight up by ``approach``, carry it at
    ``max(pick.z, place.z) + approach`` to above ``place``, lower it onto ``place`` and let go.

    ``kind`` is ``"goal"`` for a move to the object's goal, ``"buffer"`` for a move aside.
    Poses are in the desk frame.
    """

    object: str
    pick: Pose
    place: Pose
    approach: float
    kind: str = "goal"


@dataclass(frozen=True)
class Plan:
    """The steps from ``current`` to ``goal`` (both desk-frame scenes) and how to write them.

    ``desk_pose`` (the desk frame's pose in a robot base frame) only changes how
    the plan is written: with it, the file's poses are in the base frame.
    """

    current: Scene
    goal: Scene
    steps: tuple[PlanStep, ...]
    tolerance: float = TOLERANCE
    desk_pose: Pose | None = None
    unchanged: tuple[str, ...] = field(default=())

    def final_positions(self) -> dict[str, tuple[float, float]]:
        """Where the plan's own bookkeeping leaves every object (desk frame x, y)."""
        pos = {o.id: centre(o) for o in self.current.objects}
        for s in self.steps:
            pos[s.object] = (s.place.x, s.place.y)
        return pos


# --- object properties --------------------------------------------------------------------

def height(o: DeskObject) -> float:
    return float(o.h) if o.h is not None else DEFAULT_HEIGHT


def mass(o: DeskObject) -> float:
    return float(o.mass) if o.mass is not None else DEFAULT_MASS


def _dist(a: tuple[float, float], b: tuple[float, float]) -> float:
    return math.hypot(a[0] - b[0], a[1] - b[1])


def _overlaps(a: DeskObject, b: DeskObject) -> bool:
    return overlap_area(a, b) > _EPS_AREA


def _on_desk(o: DeskObject, scene: Scene) -> bool:
    x0, y0, x1, y1 = bounds(o)
    hw, hd = scene.desk.width / 2 + 1e-9, scene.desk.depth / 2 + 1e-9
    return x0 >= -hw and x1 <= hw and y0 >= -hd and y1 <= hd


def goal_containers(goal: Scene) -> dict[str, list[str]]:
    """id -> the goal objects it goes IN."""
    return {a.id: [b.id for b in goal.objects if b.id != a.id and is_in(a, b)] for a in goal.objects}


# --- checks ---------------------------------------------------------------------------------

def goal_problems(current: Scene, goal: Scene, where: tuple[str, str] = ("current", "goal")) -> list[Problem]:
    """Every reason the goal cannot be reached from ``current``, located (empty when fine)."""
    cf, gf = where
    out: list[Problem] = []
    for s, f in ((current, cf), (goal, gf)):
        for o in s.objects:
            if not o.placed and o.polygon is None:
                out.append(Problem(f, None, "is not placed (no x, y); a plan needs every position", s.scene, o.id))
    if out:
        return out
    if (current.desk.width, current.desk.depth) != (goal.desk.width, goal.desk.depth):
        out.append(Problem(gf, None, f"desk {goal.desk.width:g} x {goal.desk.depth:g} differs from the current "
                                     f"desk {current.desk.width:g} x {current.desk.depth:g}, expected the same desk",
                           goal.scene))
    cur_ids = set(current.ids)
    cur_by_id = {o.id: o for o in current.objects}
    for o in goal.objects:
        if o.id not in cur_ids:
            out.append(Problem(gf, None, "is in the goal but missing from the current desk "
                                         f"(current scene {current.scene} has {', '.join(current.ids)})",
                               goal.scene, o.id))
        else:
            # the same id naming another thing (e.g. a goal organised from another scene) is not a plan
            c = cur_by_id[o.id]
            for key, a, b in (("name", c.name, o.name), ("item", c.extra.get("item"), o.extra.get("item"))):
                if a is not None and b is not None and a != b:
                    out.append(Problem(gf, None, f"{key} {b!r} differs from the current desk's {a!r} "
                                                 f"(current scene {current.scene}), expected the same object",
                                       goal.scene, o.id))
                    break
        if not _on_desk(o, goal):
            x0, y0, x1, y1 = bounds(o)
            out.append(Problem(gf, None, f"goal footprint x {x0:.3f}..{x1:.3f}, y {y0:.3f}..{y1:.3f} is off the "
                                         f"{goal.desk.width:g} x {goal.desk.depth:g} desk, expected it wholly on it",
                               goal.scene, o.id))
    objs = goal.objects
    for i, a in enumerate(objs):
        for b in objs[i + 1:]:
            if _overlaps(a, b) and not (is_in(a, b) or is_in(b, a)):
                out.append(Problem(gf, None, f"objects {a.id} and {b.id} are sent to one spot (footprints overlap by "
                                             f"{overlap_area(a, b) * 1e4:.1f} cm^2), expected one object per spot "
                                             "or one IN the other", goal.scene))
    goal_ids = set(goal.ids)
    for o in current.objects:
        if o.id in goal_ids:
            continue
        for g in objs:
            if _overlaps(o, g):
                out.append(Problem(cf, None, f"is not in the goal, so it stays, but it sits on the goal spot of "
                                             f"{g.id}; expected the goal to name every object to move",
                                   current.scene, o.id))
    return out


def _shape_at(oid: str, x: float, y: float, cur: Mapping[str, DeskObject], tgt: Mapping[str, DeskObject],
              tol: float) -> DeskObject:
    """The object's footprint centred at (x, y): its goal footprint at the goal, else its current one."""
    g = tgt.get(oid)
    if g is not None and _dist((x, y), centre(g)) <= tol:
        return g.moved(x, y)
    return cur[oid].moved(x, y)


def step_problems(current: Scene, goal: Scene, steps: Sequence[PlanStep], tolerance: float = TOLERANCE,
                  file: str = "<plan>") -> list[Problem]:
    """Replay ``steps`` from ``current``: every pick where the object is, every place on the desk and clear
    of all others (save its goal container), and every goal object at its goal at the end."""
    out: list[Problem] = []
    cur = {o.id: o for o in current.objects}
    tgt = {o.id: o for o in goal.objects}
    inside = goal_containers(goal)
    state = dict(cur)
    for n, s in enumerate(steps, start=1):
        where = f"steps[{n - 1}] (step {n})"
        if s.object not in state:
            out.append(Problem(file, None, f"{where}: object {s.object!r} is not on the current desk "
                                           f"(objects: {', '.join(state)})", current.scene))
            continue
        here = centre(state[s.object])
        if _dist(here, (s.pick.x, s.pick.y)) > tolerance:
            out.append(Problem(file, None, f"{where}: pick ({s.pick.x:.3f}, {s.pick.y:.3f}) is not where the object "
                                           f"is ({here[0]:.3f}, {here[1]:.3f})", current.scene, s.object))
        on_it = [a for a, o in state.items() if a != s.object and _overlaps(o, state[s.object])
                 and is_in(o, state[s.object])]
        if on_it:
            out.append(Problem(file, None, f"{where}: picked while {', '.join(on_it)} is IN it", current.scene,
                               s.object))
        if not (s.approach > 0 and math.isfinite(s.approach)):
            out.append(Problem(file, None, f"{where}: approach_height {s.approach!r} is not a positive number",
                               current.scene, s.object))
        placed = _shape_at(s.object, s.place.x, s.place.y, cur, tgt, tolerance)
        if not _on_desk(placed, current):
            out.append(Problem(file, None, f"{where}: place ({s.place.x:.3f}, {s.place.y:.3f}) puts the object off "
                                           "the desk", current.scene, s.object))
        at_goal = s.object in tgt and _dist((s.place.x, s.place.y), centre(tgt[s.object])) <= tolerance
        for other, o in state.items():
            if other == s.object or not _overlaps(placed, o):
                continue
            ok_in = (at_goal and other in inside.get(s.object, ())
                     and _dist(centre(o), centre(tgt[other])) <= tolerance)
            if not ok_in:
                out.append(Problem(file, None, f"{where}: place ({s.place.x:.3f}, {s.place.y:.3f}) overlaps object "
                                               f"{other} at ({centre(o)[0]:.3f}, {centre(o)[1]:.3f}); two objects "
                                               "cannot share a spot", current.scene, s.object))
        state[s.object] = placed
    for oid, g in tgt.items():
        if oid in state and _dist(centre(state[oid]), centre(g)) > tolerance:
            x, y = centre(state[oid])
            out.append(Problem(file, None, f"ends at ({x:.3f}, {y:.3f}), not at its goal ({g.x:.3f}, {g.y:.3f})",
                               goal.scene, oid))
    return out


# --- planning -------------------------------------------------------------------------------

def _support_z(o: DeskObject, oid: str, state: Mapping[str, DeskObject], z: Mapping[str, float],
               under: Iterable[str] | None = None) -> float:
    """Centre height of ``o`` resting on the desk or, when IN another, on that one's top."""
    cands = under if under is not None else [b for b in state if b != oid]
    tops = [z[b] + height(state[b]) / 2 for b in cands if b in state and is_in(o, state[b])]
    return (max(tops) if tops else 0.0) + height(o) / 2


def resting_heights(scene: Scene) -> dict[str, float]:
    """Centre height of every object of a placed scene: on the desk, or on top of what it is IN."""
    objs = {o.id: o for o in scene.objects}
    z: dict[str, float] = {}
    # Outermost first, so that a container's height is known before what rests IN it.
    for oid in sorted(objs, key=lambda a: sum(1 for b in objs if b != a and is_in(objs[a], objs[b]))):
        z[oid] = _support_z(objs[oid], oid, objs, z, list(z))
    return {oid: z[oid] for oid in objs}


def find_buffer(obj: DeskObject, obstacles: Sequence[DeskObject], scene: Scene, near: tuple[float, float],
                clearance: float = BUFFER_CLEARANCE, grid: float = BUFFER_GRID) -> tuple[float, float] | None:
    """The free spot for ``obj`` nearest ``near``: a grid search over desk positions whose footprint stays
    ``clearance`` away from every obstacle's bounding box and from the desk edge; ``None`` if there is none."""
    x0, y0, x1, y1 = bounds(obj)
    hw, hd = (x1 - x0) / 2, (y1 - y0) / 2
    lim_x, lim_y = scene.desk.width / 2 - hw - clearance, scene.desk.depth / 2 - hd - clearance
    if lim_x < 0 or lim_y < 0:
        return None
    xs = np.arange(-math.floor(lim_x / grid), math.floor(lim_x / grid) + 1) * grid
    ys = np.arange(-math.floor(lim_y / grid), math.floor(lim_y / grid) + 1) * grid
    gx, gy = np.meshgrid(xs, ys)
    free = np.ones(gx.shape, dtype=bool)
    for ob in obstacles:
        bx0, by0, bx1, by1 = bounds(ob)
        free &= ~((gx > bx0 - hw - clearance) & (gx < bx1 + hw + clearance)
                  & (gy > by0 - hd - clearance) & (gy < by1 + hd + clearance))
    if not free.any():
        return None
    d2 = (gx - near[0]) ** 2 + (gy - near[1]) ** 2
    d2[~free] = np.inf
    i = np.unravel_index(int(np.argmin(d2)), d2.shape)
    return float(gx[i]), float(gy[i])


def make_plan(current: Scene, goal: Scene, tolerance: float = TOLERANCE, approach_height: float = APPROACH_HEIGHT,
              desk_pose: Pose | None = None, where: tuple[str, str] = ("current", "goal")) -> Plan:
    """The ordered pick-and-place steps from ``current`` to ``goal`` (see the module docstring).

    Raises :class:`PlanError` listing every problem when the goal is unreachable
    (an object missing from the current desk, a goal off the desk, two objects
    sent to one spot, no free buffer spot).  ``where`` names the two inputs in
    messages (e.g. their file names).
    """
    for name, v in (("tolerance", tolerance), ("approach_height", approach_height)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"{name} {v!r} is not a positive number")
    problems = goal_problems(current, goal, where)
    if problems:
        raise PlanError(problems)
    cur = {o.id: o for o in current.objects}
    tgt = {o.id: o for o in goal.objects}
    order = {oid: i for i, oid in enumerate(goal.ids)}
    inside = goal_containers(goal)
    state: dict[str, DeskObject] = dict(cur)
    z = resting_heights(current)

    def at_goal(oid: str) -> bool:
        return _dist(centre(state[oid]), centre(tgt[oid])) <= tolerance

    def holding(oid: str) -> list[str]:  # what rests IN it now
        return [a for a in state if a != oid and is_in(state[a], state[oid])]

    # An object is done when it is at its goal and so are the containers it goes IN (a pen already at
    # its spot must still make way for its cup); something resting IN an object that moves must move
    # too, since it can neither float nor ride along.
    pending = {oid for oid in tgt if not at_goal(oid) or any(not at_goal(c) for c in inside[oid])}
    changed = True
    while changed:
        changed = False
        for oid in list(tgt):
            if oid not in pending and any(b in pending for b in state if b != oid and is_in(state[oid], state[b])):
                pending.add(oid)
                changed = True
    unchanged = tuple(oid for oid in current.ids if oid not in pending)

    def blockers(oid: str) -> list[str]:
        spot = tgt[oid]
        return [p for p, o in state.items() if p != oid and _overlaps(spot, o)
                and not (p in inside[oid] and at_goal(p))]

    def ready(oid: str) -> bool:
        return (all(at_goal(c) for c in inside[oid]) and not holding(oid) and not blockers(oid))

    steps: list[PlanStep] = []

    def move(oid: str, x: float, y: float, kind: str) -> None:
        o = state[oid]
        pick = Pose(*centre(o), z[oid])
        placed = tgt[oid].moved(x, y) if kind == "goal" else cur[oid].moved(x, y)
        under = inside[oid] if kind == "goal" else []
        others = {k: v for k, v in state.items() if k != oid}
        pz = _support_z(placed, oid, others, z, under)
        tallest = max((z[k] + height(v) / 2 for k, v in others.items()), default=0.0)
        bottom = min(pick.z, pz) - height(o) / 2
        approach = max(approach_height, tallest + CARRY_CLEARANCE - bottom)
        steps.append(PlanStep(oid, pick, Pose(x, y, pz), round(approach, 6), kind))
        state[oid], z[oid] = placed, pz

    for _ in range(4 * len(tgt) + 4):
        if not pending:
            break
        go = sorted((oid for oid in pending if ready(oid)),
                    key=lambda a: (not any(a in inside[b] for b in tgt), order[a]))
        if go:
            oid = go[0]
            move(oid, *centre(tgt[oid]), "goal")
            pending.discard(oid)
            continue
        # Every remaining object waits: set one aside.  Prefer the object that blocks the most goal
        # spots; failing that, one resting IN a pending object (it holds that object up).
        blocking = {p: sum(p in blockers(o) for o in pending) for p in pending if not holding(p)}
        cands = [p for p, n in blocking.items() if n > 0]
        if not cands:
            cands = [p for p in pending if not holding(p)
                     and any(b in pending for b in state if b != p and is_in(state[p], state[b]))]
        if not cands:
            stuck = sorted(pending, key=order.get)
            detail = "; ".join(f"{o} waits for {', '.join(blockers(o) or holding(o) or inside[o])}" for o in stuck)
            raise PlanError([Problem(where[1], None, f"cannot order the moves: {detail}", goal.scene)])
        victim = max(cands, key=lambda p: (blocking.get(p, 0), -order[p]))
        obstacles = [o for k, o in state.items() if k != victim] + [tgt[k] for k in pending if k != victim]
        spot = find_buffer(cur[victim], obstacles, current, centre(state[victim]))
        if spot is None:
            raise PlanError([Problem(where[1], None, f"no free buffer spot on the {current.desk.width:g} x "
                                                     f"{current.desk.depth:g} desk to set it aside while the "
                                                     f"blocked spots are cleared ({', '.join(sorted(pending))})",
                                     goal.scene, victim)])
        move(victim, *spot, "buffer")
    else:  # pragma: no cover - each set-aside removes a blocker for good, so this cannot loop
        raise PlanError([Problem(where[1], None, "planning did not finish", goal.scene)])
    plan = Plan(current, goal, tuple(steps), tolerance, desk_pose, unchanged)
    bad = step_problems(current, goal, plan.steps, tolerance, "<planner>")
    if bad:  # pragma: no cover - the planner's own check; a failure here is a bug
        raise PlanError(bad)
    return plan


# --- the plan file --------------------------------------------------------------------------

def _pose_out(p: Pose, plan: Plan) -> dict[str, float]:
    return (desk_to_base(p, plan.desk_pose) if plan.desk_pose is not None else p).to_dict()


def plan_to_dict(plan: Plan) -> dict[str, Any]:
    """The plan as the plain mapping of ``docs/plan.md`` (JSON/YAML-ready)."""
    zs = {s.object: s.place.z for s in plan.steps}
    start_z = resting_heights(plan.current)
    tgt = {o.id: o for o in plan.goal.objects}
    objects = []
    for o in plan.current.objects:
        sx, sy = centre(o)
        sz = start_z[o.id]
        entry: dict[str, Any] = {"id": o.id, "name": o.label, "shape": o.shape or "other"}
        x0, y0, x1, y1 = bounds(o)
        entry.update(w=round(x1 - x0, 6), d=round(y1 - y0, 6), h=height(o), mass=mass(o))
        entry["defaults"] = [k for k in ("h", "mass") if getattr(o, k) is None]
        entry["start"] = _pose_out(Pose(sx, sy, sz), plan)
        if o.id in tgt:
            gx, gy = centre(tgt[o.id])
            entry["goal"] = _pose_out(Pose(gx, gy, zs.get(o.id, sz)), plan)
        objects.append(entry)
    return {
        "format": PLAN_FORMAT,
        "version": PLAN_VERSION,
        "scene": plan.goal.scene,
        "frame": "robot" if plan.desk_pose is not None else "desk",
        "desk_pose": plan.desk_pose.to_dict() if plan.desk_pose is not None else None,
        "units": {"length": "m", "angle": "rad", "mass": "kg"},
        "desk": {"width": plan.current.desk.width, "depth": plan.current.desk.depth},
        "tolerance": plan.tolerance,
        "objects": objects,
        "steps": [{"step": n, "object": s.object, "kind": s.kind, "pick": _pose_out(s.pick, plan),
                   "place": _pose_out(s.place, plan), "approach_height": s.approach}
                  for n, s in enumerate(plan.steps, start=1)],
        "unchanged": list(plan.unchanged),
        "current": scene_to_dict(plan.current),
        "goal": scene_to_dict(plan.goal),
    }


def _is_yaml(path: str | os.PathLike) -> bool:
    return Path(path).suffix.lower() in (".yaml", ".yml")


def dumps_plan(plan: Plan, yaml_format: bool = False) -> str:
    """The plan file's text, JSON or YAML."""
    data = plan_to_dict(plan)
    if yaml_format:
        import yaml

        return yaml.safe_dump(data, sort_keys=False, allow_unicode=True)
    return json.dumps(data, indent=2, ensure_ascii=False) + "\n"


def write_plan(plan: Plan, path: str | os.PathLike) -> None:
    """Write the plan atomically: YAML for ``.yaml``/``.yml``, else JSON (``"-"``: JSON on stdout)."""
    atomic_write_text(path, dumps_plan(plan, str(path) != "-" and _is_yaml(path)))


def _num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _pose_in(raw: Any, what: str, file: str, problems: list[Problem], obj: str | None = None) -> Pose | None:
    if not isinstance(raw, Mapping):
        problems.append(Problem(file, None, f"{what} is {json.dumps(raw)}, expected {{x, y, z, yaw}}", None, obj))
        return None
    vals = {}
    for k in ("x", "y", "z", "yaw"):
        v = raw.get(k, 0.0 if k == "yaw" else None)
        if not _num(v):
            problems.append(Problem(file, None, f"{what}.{k} {json.dumps(v)} is not a finite number", None, obj))
        else:
            vals[k] = float(v)
    return Pose(**vals) if len(vals) == 4 else None


def _scene_in(raw: Any, key: str, file: str, problems: list[Problem]) -> Scene | None:
    if not isinstance(raw, Mapping):
        problems.append(Problem(file, None, f"{key} is missing or not a scene object (docs/format.md)"))
        return None
    try:
        return parse_scenes([json.dumps(raw)], file)[0]
    except SceneFileError as e:
        problems.extend(Problem(file, None, f"{key}: {p.message}", p.scene, p.object) for p in e.problems)
        return None


def plan_from_dict(raw: Any, file: str = "<plan>") -> Plan:
    """Validate a plan mapping whole and return the :class:`Plan` (desk-frame poses).

    Checks the schema, the two scenes, that the goal is reachable, that the
    ``objects`` table agrees with the current scene, and replays every step.
    Raises :class:`PlanError` listing every problem.
    """
    problems: list[Problem] = []
    if not isinstance(raw, Mapping):
        raise PlanError([Problem(file, None, "is not a plan: expected a JSON/YAML object (docs/plan.md)")])
    if raw.get("format") != PLAN_FORMAT:
        problems.append(Problem(file, None, f"format {json.dumps(raw.get('format'))} is not {PLAN_FORMAT!r}"))
    if raw.get("version") != PLAN_VERSION:
        problems.append(Problem(file, None, f"version {json.dumps(raw.get('version'))} is not {PLAN_VERSION}"))
    frame = raw.get("frame")
    desk_pose = None
    if frame not in ("desk", "robot"):
        problems.append(Problem(file, None, f"frame {json.dumps(frame)} is not 'desk' or 'robot'"))
    elif frame == "robot":
        desk_pose = _pose_in(raw.get("desk_pose"), "desk_pose", file, problems)
    tol = raw.get("tolerance", TOLERANCE)
    if not (_num(tol) and tol > 0):
        problems.append(Problem(file, None, f"tolerance {json.dumps(tol)} is not a positive number"))
        tol = TOLERANCE
    current = _scene_in(raw.get("current"), "current", file, problems)
    goal = _scene_in(raw.get("goal"), "goal", file, problems)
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
            problems.append(Problem(file, None, f"{what}.object {json.dumps(oid)} is not an object id"))
            continue
        n = len(problems)
        pick = _pose_in(rs.get("pick"), f"{what}.pick", file, problems, oid)
        place = _pose_in(rs.get("place"), f"{what}.place", file, problems, oid)
        appr = rs.get("approach_height")
        if not (_num(appr) and appr > 0):
            problems.append(Problem(file, None, f"{what}.approach_height {json.dumps(appr)} is not a positive "
                                                "number", None, oid))
        kind = rs.get("kind", "goal")
        if kind not in ("goal", "buffer"):
            problems.append(Problem(file, None, f"{what}.kind {json.dumps(kind)} is not 'goal' or 'buffer'", None, oid))
        if len(problems) > n:
            continue
        if desk_pose is not None:
            pick, place = base_to_desk(pick, desk_pose), base_to_desk(place, desk_pose)
        steps.append(PlanStep(oid, pick, place, float(appr), kind))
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
            problems.append(Problem(file, None, f"objects[{i}] id {json.dumps(oid)} is not in the current scene"))
            continue
        o = cur[oid]
        x0, y0, x1, y1 = bounds(o)
        want = {"w": x1 - x0, "d": y1 - y0, "h": height(o), "mass": mass(o)}
        for k, v in want.items():
            if k in ro and not (_num(ro[k]) and abs(ro[k] - v) <= 1e-6):
                problems.append(Problem(file, None, f"objects[{i}].{k} {json.dumps(ro[k])} disagrees with the "
                                                    f"current scene ({v:g})", None, oid))
    if not problems:
        problems.extend(step_problems(current, goal, steps, tol, file))
    if problems:
        raise PlanError(problems)
    moved = {s.object for s in steps}
    return Plan(current, goal, tuple(steps), float(tol), desk_pose,
                tuple(o for o in current.ids if o not in moved))


def read_plan(path: str | os.PathLike) -> Plan:
    """Read and validate a plan file (JSON, or YAML for ``.yaml``/``.yml``); raises :class:`PlanError`."""
    name = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise PlanError([Problem(name, None, "file not found")]) from None
    except (UnicodeDecodeError, IsADirectoryError) as e:
        raise PlanError([Problem(name, None, f"cannot read a plan file ({e.__class__.__name__})")]) from None
    if _is_yaml(path):
        import yaml

        try:
            raw = yaml.safe_load(text)
        except yaml.YAMLError as e:
            mark = getattr(e, "problem_mark", None)
            raise PlanError([Problem(name, mark.line + 1 if mark else None, f"not valid YAML ({e})")]) from None
    else:
        try:
            raw = json.loads(text)
        except json.JSONDecodeError as e:
            raise PlanError([Problem(name, e.lineno, f"not valid JSON ({e.msg} at column {e.colno})")]) from None
    return plan_from_dict(raw, name)
