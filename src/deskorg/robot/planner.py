"""Pick-and-place planning: the ordered moves that take a desk from its current state to a goal.

:func:`make_plan` orders one pick-and-place step per move so that

* containers reach their goal before anything that goes IN them;
* an object whose goal spot is occupied waits until the spot is clear, and when
  every remaining object waits (a cycle of blocked spots, e.g. two objects
  swapping places) one blocker is first set aside on a free *buffer* spot,
  found by a grid search over the desk's free space;
* objects already within ``tolerance`` of their goal are left alone;
* no object is ever set down overlapping another (except IN its goal container).

With a robot profile (:mod:`deskorg.robot.profiles`) every step also gets a
feasibility verdict (reachable by one arm at both ends, graspable, finger
clearance at pick and place), buffer spots are chosen where an arm reaches and
the fingers have room (failing that, any free spot, whose step is then refused),
a move whose every grasp has a still-to-move neighbour in the fingers' way waits
for it, with two arms a move neither arm does alone becomes a hand-over
(:mod:`deskorg.robot.handover`), and a plan with an infeasible step is refused
naming the objects.

Poses are object-centre poses ``(x, y, z, yaw)`` in the desk frame (origin at the
desk's centre, z up from the desk surface; see ``docs/plan.md``).  An object IN a
container is set down on the container's top (containers are solid here).

The plan file (JSON/YAML, read and written by :mod:`deskorg.robot.planfile`) is
what a robot program executes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Callable, Iterable, Mapping, Sequence

import numpy as np

from ..core.annotation import is_in
from ..core.domain import DeskObject, Scene
from ..core.geometry import bounds, centre, footprint, overlap_area
from ..core.scenefile import Problem
from ..errors import InputError, PlanError
from .poses import Pose
from .profiles import (
    DEFAULT_HEIGHT,
    DEFAULT_MASS,
    HAND_HALF_WIDTH,
    HAND_MARGIN,
    RIM_WALL,
    UPRIGHT_MAX_Z,
    WRIST_RADIUS,
    RobotProfile,
    arm_for,
    finger_blockers,
    grasp_candidates,
    grasp_for,
    grasp_problem,
    height,
    lying_tool,
    mass,
    primitive,
    reaches,
    tcp_xy,
    upright_heights,
    upright_problem,
)

__all__ = ["DEFAULT_HEIGHT", "DEFAULT_MASS", "Plan", "PlanError", "PlanStep", "Planner", "Pose", "StepCheck",
           "goal_problems", "height", "make_plan", "mass", "resting_heights", "step_problems"]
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
class PlanStep:
    """One pick-and-place: lift ``object`` from ``pick`` straight up by ``approach``, carry it at
    ``max(pick.z, place.z) + approach`` to above ``place``, lower it onto ``place`` and let go.

    ``kind`` is ``"goal"`` for a move to the object's goal, ``"buffer"`` for a move aside, ``"handover"`` for the
    first leg of a hand-over between two arms (:mod:`deskorg.robot.handover`): set down on a spot both reach, for
    the next step (the rest of the move) to pick up with the other arm.
    Poses are in the desk frame.
    """

    object: str
    pick: Pose
    place: Pose
    approach: float
    kind: str = "goal"
    check: "StepCheck | None" = None
    #: with a robot: the grasp's turn (rad) from the default top-down grasp across the narrower side
    #: (:func:`~deskorg.robot.profiles.grasp_candidates`), the same at pick and place
    grasp_turn: float = 0.0
    #: with a robot: ``"top"`` (the fingers either side of the object), ``"rim"`` (either side of an open cup's wall) or
    #: ``"upright"`` (across a lying writing tool near one end, the hand then turned level so that the tool hangs
    #: straight down, lowered into its cup and let go: :mod:`deskorg.robot.steps`)
    grasp_kind: str = "top"
    #: with a mobile robot: where its base stands (``base_link`` in the desk frame, :mod:`deskorg.robot.mobile`) for
    #: the pick and for the place; two poses: it drives while holding
    base: "tuple[Pose, Pose] | None" = None
    #: a push instead of a pick-and-place (:mod:`deskorg.robot.push`): its straight legs, in order
    push: "tuple | None" = None


@dataclass(frozen=True)
class StepCheck:
    """A step's feasibility verdict for a robot: which ``arm`` reaches both ends (``None``: none does),
    whether the gripper can hold the object, and the neighbours in the fingers' way at pick and place."""

    arm: str | None
    grasp_problem: str | None
    pick_blockers: tuple[str, ...] = ()
    place_blockers: tuple[str, ...] = ()
    insert_problem: str | None = None
    #: a mobile robot's base poses (``base_link`` in the desk frame, :mod:`deskorg.robot.mobile`): where it stands
    #: for the pick and for the place (the same pose: no drive while holding); ``None`` for fixed arms or unreachable
    base: "tuple[Pose, Pose] | None" = None
    #: an upright step (a writing tool stood in its cup): the level TCP's height (desk frame) where the fingers let
    #: the tool go (:func:`~deskorg.robot.profiles.upright_heights`' ``release``)
    release: float | None = None

    @property
    def reachable(self) -> bool:
        return self.arm is not None

    @property
    def feasible(self) -> bool:
        return (self.reachable and self.grasp_problem is None and not self.pick_blockers
                and not self.place_blockers and self.insert_problem is None)

    def reasons(self) -> list[str]:
        out = []
        if not self.reachable:
            out.append("unreachable: no arm reaches both its pick and its place")
        if self.grasp_problem:
            out.append(self.grasp_problem)
        if self.pick_blockers:
            out.append(f"finger clearance at the pick: {', '.join(self.pick_blockers)} in the way")
        if self.place_blockers:
            out.append(f"finger clearance at the place: {', '.join(self.place_blockers)} in the way")
        if self.insert_problem:
            out.append(self.insert_problem)
        return out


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
    robot: RobotProfile | None = None

    def final_positions(self) -> dict[str, tuple[float, float]]:
        """Where the plan's own bookkeeping leaves every object (desk frame x, y)."""
        pos = {o.id: centre(o) for o in self.current.objects}
        for s in self.steps:
            pos[s.object] = (s.place.x, s.place.y)
        return pos


# --- object properties --------------------------------------------------------------------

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
                clearance: float = BUFFER_CLEARANCE, grid: float = BUFFER_GRID,
                accept: Callable[[float, float], bool] | None = None) -> tuple[float, float] | None:
    """The free spot for ``obj`` nearest ``near``: a grid search over desk positions whose footprint stays
    ``clearance`` away from every obstacle's bounding box and from the desk edge, and (when given) for which
    ``accept(x, y)`` holds; ``None`` if there is none."""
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
    d2 = (gx - near[0]) ** 2 + (gy - near[1]) ** 2
    d2[~free] = np.inf
    # nearest first; the (costlier) acceptance test only on the free candidates, in order
    for i in np.argsort(d2, axis=None):
        if not np.isfinite(d2.flat[i]):
            return None
        x, y = float(gx.flat[i]), float(gy.flat[i])
        if accept is None or accept(x, y):
            return x, y
    return None


class Planner:
    """Orders the pick-and-place steps from a current desk to a goal (see the module docstring).

    ``tolerance``: an object this close (m) to its goal is left alone; ``approach_height``: the least lift
    (m) above pick and place; ``robot``: a :class:`~deskorg.robot.profiles.RobotProfile` whose arms must
    execute every step (``None``: no robot check, the v1 behaviour).
    """

    def __init__(self, tolerance: float = TOLERANCE, approach_height: float = APPROACH_HEIGHT,
                 robot: RobotProfile | None = None):
        self.tolerance = tolerance
        self.approach_height = approach_height
        self.robot = robot

    def plan(self, current: Scene, goal: Scene, desk_pose: Pose | None = None,
             where: tuple[str, str] = ("current", "goal")) -> Plan:
        """The plan from ``current`` to ``goal``; raises :class:`PlanError` listing every problem when the
        goal is unreachable (an object missing from the current desk, a goal off the desk, two objects sent
        to one spot, no free buffer spot) or, with a robot, when a step cannot be executed.  ``where`` names
        the two inputs in messages (e.g. their file names)."""
        for name, v in (("tolerance", self.tolerance), ("approach_height", self.approach_height)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise InputError(f"{name} {v!r} is not a positive number")
        problems = goal_problems(current, goal, where)
        if problems:
            raise PlanError(problems)
        run = _Run(self, current, goal, where)
        steps = run.steps()
        if self.robot is not None:
            steps = run.checked(steps)
            bad = [(n, s) for n, s in enumerate(steps, start=1) if not s.check.feasible]
            if bad:
                raise PlanError([Problem(where[1], None, f"step {n} ({s.kind} move of {s.object}) cannot be "
                                                         f"executed by {self.robot.name}: "
                                                         + "; ".join(s.check.reasons()), goal.scene, s.object)
                                 for n, s in bad])
        plan = Plan(current, goal, tuple(steps), self.tolerance, desk_pose, run.unchanged, self.robot)
        bad = step_problems(current, goal, plan.steps, self.tolerance, "<planner>")
        if bad:  # pragma: no cover - the planner's own check; a failure here is a bug
            raise PlanError(bad)
        return plan


class _Run:
    """One planning run's state: where every object is now, and the steps so far."""

    def __init__(self, planner: Planner, current: Scene, goal: Scene, where: tuple[str, str]):
        self.p, self.current, self.goal, self.where = planner, current, goal, where
        self.tol = planner.tolerance
        self.cur = {o.id: o for o in current.objects}
        self.tgt = {o.id: o for o in goal.objects}
        self.order = {oid: i for i, oid in enumerate(goal.ids)}
        self.inside = goal_containers(goal)
        self.state: dict[str, DeskObject] = dict(self.cur)
        self.z = resting_heights(current)
        self.history: list[dict[str, DeskObject]] = []  # the desk before each step
        self.z_history: list[dict[str, float]] = []  # and every object's centre height then
        self.out: list[PlanStep] = []
        # An object is done when it is at its goal and so are the containers it goes IN (a pen already at
        # its spot must still make way for its cup); something resting IN an object that moves must move
        # too, since it can neither float nor ride along.
        self.pending = {oid for oid in self.tgt
                        if not self.at_goal(oid) or any(not self.at_goal(c) for c in self.inside[oid])}
        changed = True
        while changed:
            changed = False
            for oid in list(self.tgt):
                if oid not in self.pending and any(b in self.pending for b in self.state
                                                   if b != oid and is_in(self.state[oid], self.state[b])):
                    self.pending.add(oid)
                    changed = True
        self.unchanged = tuple(oid for oid in current.ids if oid not in self.pending)
        #: a mobile robot: the stop (index into mobile.stops) its base stands at before the step being checked
        self.stop: int | None = None
        if planner.robot is not None and planner.robot.base is not None:
            from .mobile import base_for_arm, stops

            st = stops(current.desk, planner.robot.base)
            start = base_for_arm(planner.robot.arms[0].base)
            self.stop = int(np.argmin([math.hypot(b.x - start.x, b.y - start.y) + abs(b.yaw - start.yaw)
                                       for b in st.bases]))

    def at_goal(self, oid: str) -> bool:
        return _dist(centre(self.state[oid]), centre(self.tgt[oid])) <= self.tol

    def holding(self, oid: str) -> list[str]:
        """What rests IN it now."""
        return [a for a in self.state if a != oid and is_in(self.state[a], self.state[oid])]

    def blockers(self, oid: str) -> list[str]:
        spot = self.tgt[oid]
        return [p for p, o in self.state.items() if p != oid and _overlaps(spot, o)
                and not (p in self.inside[oid] and self.at_goal(p))]

    def ready(self, oid: str) -> bool:
        return all(self.at_goal(c) for c in self.inside[oid]) and not self.holding(oid) and not self.blockers(oid)

    def step_for(self, oid: str, x: float, y: float, kind: str) -> tuple[PlanStep, DeskObject]:
        """The step that would move ``oid`` to ``(x, y)`` now, and the object as it would be set down there."""
        o = self.state[oid]
        pick = Pose(*centre(o), self.z[oid])
        placed = self.tgt[oid].moved(x, y) if kind == "goal" else self.cur[oid].moved(x, y)
        under = self.inside[oid] if kind == "goal" else []
        others = {k: v for k, v in self.state.items() if k != oid}
        pz = _support_z(placed, oid, others, self.z, under)
        tallest = max((self.z[k] + height(v) / 2 for k, v in others.items()), default=0.0)
        bottom = min(pick.z, pz) - height(o) / 2
        approach = max(self.p.approach_height, tallest + CARRY_CLEARANCE - bottom)
        return PlanStep(oid, pick, Pose(x, y, pz), round(approach, 6), kind), placed

    def move(self, oid: str, x: float, y: float, kind: str) -> None:
        step, placed = self.step_for(oid, x, y, kind)
        self.history.append(dict(self.state))
        self.z_history.append(dict(self.z))
        self.out.append(step)
        self.state[oid], self.z[oid] = placed, step.place.z

    def crowded(self, oid: str) -> bool:
        """With a robot: whether moving ``oid`` to its goal now would have a neighbour in every grasp's way (at the
        pick or the place) that is itself still to move, so that moving it later may find room."""
        prof = self.p.robot
        if prof is None:
            return False
        step, _ = self.step_for(oid, *centre(self.tgt[oid]), "goal")
        _, c = self.graspable(self.state, self.z, step)
        return any(b in self.pending and b != oid for b in c.pick_blockers + c.place_blockers)

    def buffer_ok(self, oid: str, x: float, y: float) -> bool:
        """With a robot: an arm reaches both the pick and the spot, and the fingers have room there."""
        prof = self.p.robot
        if prof is None:
            return True
        o = self.state[oid]
        g = grasp_for(o, prof)
        px, py = centre(o)
        zb = self.z[oid] - height(o) / 2 + g.tcp_height
        zs = g.tcp_height  # set down on the desk
        if prof.base is not None:
            from .mobile import choose_stops

            if choose_stops(prof, self.current.desk, (px, py, zb), (x, y, zs), self.stop) is None:
                return False
        elif not any(reaches(a, prof, px, py, zb) and reaches(a, prof, x, y, zs) for a in prof.arms):
            return False
        others = [v for k, v in self.state.items() if k != oid]
        tops = {k: self.z[k] + height(v) / 2 for k, v in self.state.items()}
        return not finger_blockers(self.cur[oid], (x, y), others, prof, zs, tops)

    def steps(self) -> list[PlanStep]:
        tgt, order, inside, pending = self.tgt, self.order, self.inside, self.pending
        for _ in range(4 * len(tgt) + 4):
            if not pending:
                break
            # containers first; then, with a robot, what its fingers have room for now before what waits on a
            # neighbour that is still to move (the neighbour may clear the way)
            go = sorted((oid for oid in pending if self.ready(oid)),
                        key=lambda a: (not any(a in inside[b] for b in tgt), self.crowded(a), order[a]))
            if go:
                oid = go[0]
                self.move(oid, *centre(tgt[oid]), "goal")
                pending.discard(oid)
                continue
            # Every remaining object waits: set one aside.  Prefer the object that blocks the most goal
            # spots; failing that, one resting IN a pending object (it holds that object up).
            blocking = {p: sum(p in self.blockers(o) for o in pending) for p in pending if not self.holding(p)}
            cands = [p for p, n in blocking.items() if n > 0]
            if not cands:
                cands = [p for p in pending if not self.holding(p)
                         and any(b in pending for b in self.state if b != p and is_in(self.state[p], self.state[b]))]
            if not cands:
                stuck = sorted(pending, key=order.get)
                detail = "; ".join(f"{o} waits for {', '.join(self.blockers(o) or self.holding(o) or inside[o])}"
                                   for o in stuck)
                raise PlanError([Problem(self.where[1], None, f"cannot order the moves: {detail}", self.goal.scene)])
            victim = max(cands, key=lambda p: (blocking.get(p, 0), -order[p]))
            obstacles = [o for k, o in self.state.items() if k != victim] + [tgt[k] for k in pending if k != victim]
            clearance = BUFFER_CLEARANCE if self.p.robot is None else max(BUFFER_CLEARANCE,
                                                                          self.p.robot.finger_clearance)
            spot = find_buffer(self.cur[victim], obstacles, self.current, centre(self.state[victim]), clearance,
                               accept=lambda x, y, v=victim: self.buffer_ok(v, x, y))
            if spot is None and self.p.robot is not None and find_buffer(
                    self.cur[victim], obstacles, self.current, centre(self.state[victim]), clearance) is not None:
                # No spot the robot can use, but a free one: set it aside there all the same, so that the plan's
                # verdicts name the step the robot cannot do and why (the victim out of reach, too wide...) and
                # every other step of the desk still gets its own verdict
                spot = find_buffer(self.cur[victim], obstacles, self.current, centre(self.state[victim]), clearance)
            if spot is None:
                why = "" if self.p.robot is None else f" that {self.p.robot.name} reaches with finger room"
                raise PlanError([Problem(self.where[1], None, f"no free buffer spot{why} on the "
                                                              f"{self.current.desk.width:g} x "
                                                              f"{self.current.desk.depth:g} desk to set it aside "
                                                              "while the blocked spots are cleared "
                                                              f"({', '.join(sorted(pending))})",
                                         self.goal.scene, victim)])
            self.move(victim, *spot, "buffer")
        else:  # pragma: no cover - each set-aside removes a blocker for good, so this cannot loop
            raise PlanError([Problem(self.where[1], None, "planning did not finish", self.goal.scene)])
        return self.out

    def checked(self, steps: Sequence[PlanStep]) -> list[PlanStep]:
        """``steps`` (this run's, in order) with the robot's verdict on each, hand-overs split in their legs
        (:meth:`legs`)."""
        return [leg for n, s in enumerate(steps) for leg in self.legs(n, s)]

    def legs(self, n: int, s: PlanStep) -> list[PlanStep]:
        """Step ``n`` (0-based) ``s`` with the robot's verdict: one step, or with several arms, when only one arm
        reaches its pick and only another its place, its two legs through a hand-over spot
        (:mod:`deskorg.robot.handover`) if there is one."""
        from .handover import split_step, spot_test

        prof = self.p.robot
        assert prof is not None
        before, zs = self.history[n], self.z_history[n]
        s, c = self.graspable(before, zs, s)
        if not c.feasible and c.reachable and c.insert_problem is None:
            from .push import push_legs

            pushed = push_legs(self, s, c, before, zs)  # a push where the hand cannot pick or place (issue 31)
            if pushed is not None:
                last = pushed[-1].check.base
                if last is not None:
                    from .mobile import stops

                    self.stop = stops(self.current.desk, prof.base).bases.index(last[1])
                return pushed
        if c.base is not None:  # a mobile base drives on from where this step leaves it
            from .mobile import stops

            assert prof.base is not None
            self.stop = stops(self.current.desk, prof.base).bases.index(c.base[1])
        if c.reachable or c.grasp_problem is not None or len(prof.arms) < 2:
            return [replace(s, check=c, base=c.base)]
        o = before[s.object]
        tops = {k: zs[k] + height(v) / 2 for k, v in before.items()}
        test = spot_test(prof, o, s, before, tops)
        others = [v for k, v in before.items() if k != s.object]
        spot = None if test is None else find_buffer(o, others, self.current, test[0],
                                                     max(BUFFER_CLEARANCE, prof.finger_clearance), accept=test[1])
        if spot is None:
            return [replace(s, check=c)]
        # grid multiples, rounded as the plan file writes them (so that a plan read back has the same poses)
        spot = (round(spot[0], 6), round(spot[1], 6))
        give, take = split_step(s, spot, o, others, tops, self.p.approach_height, CARRY_CLEARANCE)
        # between the legs the object waits on the spot; after the second leg the desk is as without the split
        mid, zmid = dict(before), dict(zs)
        mid[s.object], zmid[s.object] = o.moved(*spot), height(o) / 2
        give, c1 = self.graspable(before, zs, give)
        take, c2 = self.graspable(mid, zmid, take)
        return [replace(give, check=c1), replace(take, check=c2)]

    def graspable(self, before: Mapping[str, DeskObject], zs: Mapping[str, float],
                  s: PlanStep) -> tuple[PlanStep, StepCheck]:
        """``s`` with the first of the object's ranked grasps (:func:`~deskorg.robot.profiles.grasp_candidates`)
        that is feasible (reachable, held, with room for the fingers and the hand at both the pick and the place),
        and its verdict; failing that, the first the hand holds with room (a hand-over may still do it); failing
        that, the first grasp."""
        prof = self.p.robot
        assert prof is not None
        first = None
        # a rim grasp needs the cup open: the simulator builds a cup that holds something at the start as a solid
        cup = self.cur[s.object]
        hollow = not any(k != s.object and is_in(v, cup) for k, v in self.cur.items())
        held = None
        cands = grasp_candidates(before[s.object], prof, hollow)
        if self.stands_up(s, before[s.object]):
            # a writing tool IN a cup: by either end, to stand it upright (no top-down set-down puts it in)
            cands = [grasp_for(before[s.object], prof, t, "upright") for t in (0.0, math.pi)]
        for g in cands:
            t = replace(s, grasp_turn=g.turn, grasp_kind=g.kind)
            c = self.check_at(before, zs, t)
            if c.feasible:
                return t, c
            if first is None:
                first = (t, c)
            if held is None and c.grasp_problem is None and not (c.pick_blockers or c.place_blockers):
                held = (t, c)  # one the hand holds with room, though no single arm reaches both ends
        assert first is not None
        return held or first

    def stands_up(self, s: PlanStep, o: DeskObject) -> bool:
        """Whether step ``s`` takes a lying writing tool ``o`` IN a cup (it is then stood upright in it)."""
        return s.kind == "goal" and bool(self.inside[s.object]) and lying_tool(o)

    def upright_place(self, before: Mapping[str, DeskObject], zs: Mapping[str, float],
                      s: PlanStep) -> tuple[float, float, float, str | None]:
        """An upright step's level TCP heights (:func:`~deskorg.robot.profiles.upright_heights`) over its cup, and
        why it cannot be done (``None``: it can)."""
        o = before[s.object]
        cup_id = min(self.inside[s.object], key=lambda c: primitive(self.tgt[c]).length)
        cup = before[cup_id]
        top = zs[cup_id] + height(cup) / 2
        floor = zs[cup_id] - height(cup) / 2 + RIM_WALL
        standing = [floor + primitive(self.cur[k]).length for k, v in before.items()
                    if k not in (s.object, cup_id) and is_in(v, cup) and lying_tool(self.cur[k])]
        over, release, out = upright_heights(o, top, floor, max(standing, default=0.0))
        # the simulator builds a cup that holds something at the start as a solid (as for a rim grasp)
        hollow = not any(k != cup_id and is_in(v, self.cur[cup_id]) for k, v in self.cur.items())
        return over, release, out, upright_problem(o, cup, over, release, top, hollow)

    def check(self, n: int, s: PlanStep) -> StepCheck:
        """The robot's verdict on step ``n`` (0-based), against the desk as it is before that step."""
        return self.check_at(self.history[n], self.z_history[n], s)

    def check_at(self, before: Mapping[str, DeskObject], zs: Mapping[str, float], s: PlanStep) -> StepCheck:
        """The robot's verdict on step ``s`` against the desk ``before`` it (id -> object, ``zs``: centre
        heights)."""
        prof = self.p.robot
        assert prof is not None
        if s.push is not None:
            from .push import check_push

            arm, blockers, why = check_push(self, before, zs, s)
            return StepCheck(arm, None, place_blockers=blockers, insert_problem=why, base=s.base)
        o = before[s.object]
        placed = self.tgt[s.object].moved(s.place.x, s.place.y) if s.kind == "goal" else \
            self.cur[s.object].moved(s.place.x, s.place.y)
        g = grasp_for(o, prof, s.grasp_turn, s.grasp_kind)
        gp = grasp_for(placed, prof, s.grasp_turn, s.grasp_kind)
        zp = s.pick.z - height(o) / 2 + g.tcp_height
        zq = s.place.z - height(o) / 2 + g.tcp_height
        tcp_pick, tcp_place = (*tcp_xy(s.pick.x, s.pick.y, g), zp), (*tcp_xy(s.place.x, s.place.y, gp), zq)
        upright = s.grasp_kind == "upright"
        reach_place = prof
        if upright:  # the level hand over the cup's centre, the tool hanging below it (UPRIGHT_MAX_Z its reach)
            over, release, _, insert_up = self.upright_place(before, zs, s)
            tcp_place = (s.place.x, s.place.y, over)
            reach_place = replace(prof, max_height=UPRIGHT_MAX_Z)
        base = None
        if prof.base is not None:
            from .mobile import choose_stops, stops

            ij = choose_stops(prof, self.current.desk, tcp_pick, tcp_place, self.stop, place_prof=reach_place)
            arm = None if ij is None else prof.arms[0].name
            if ij is not None:
                bases = stops(self.current.desk, prof.base).bases
                base = (bases[ij[0]], bases[ij[1]])
        else:
            chosen = arm_for(prof, tcp_pick, tcp_place, place_prof=reach_place)
            arm = None if chosen is None else chosen.name
        others = [v for k, v in before.items() if k != s.object]
        tops = {k: zk + height(before[k]) / 2 for k, zk in zs.items()}
        pick_b = finger_blockers(o, (s.pick.x, s.pick.y), others, prof, zp, tops, s.grasp_turn, s.grasp_kind)
        if upright:
            from shapely.geometry import Point

            # the level hand over the cup: what stands taller than its lowest part within its reach
            place_b = [k for k, v in before.items() if k != s.object and tops[k] > release - HAND_HALF_WIDTH
                       - HAND_MARGIN and footprint(v).distance(Point(s.place.x, s.place.y)) < WRIST_RADIUS]
            return StepCheck(arm, grasp_problem(o, prof, g), tuple(pick_b), tuple(place_b), insert_up, base,
                             release=release)
        place_b = finger_blockers(placed, (s.place.x, s.place.y), others, prof, zq, tops, s.grasp_turn, s.grasp_kind)
        insert = None
        if s.kind == "goal" and self.inside[s.object] and o.extra.get("writing"):
            insert = (f"writing tool IN {', '.join(self.inside[s.object])}: standing it upright in a cup needs a "
                      "regrasp this planner does not make")
        return StepCheck(arm, grasp_problem(o, prof, g), tuple(pick_b), tuple(place_b), insert, base)


def make_plan(current: Scene, goal: Scene, tolerance: float = TOLERANCE, approach_height: float = APPROACH_HEIGHT,
              desk_pose: Pose | None = None, where: tuple[str, str] = ("current", "goal"),
              robot: RobotProfile | None = None) -> Plan:
    """``Planner(tolerance, approach_height, robot).plan(current, goal, desk_pose, where)``."""
    return Planner(tolerance, approach_height, robot).plan(current, goal, desk_pose, where)


def with_verdicts(plan: Plan, robot: RobotProfile) -> Plan:
    """``plan`` with ``robot`` and each step's verdict for it (its arm, whether it reaches, holds and has finger
    room), as :func:`make_plan` gives them: for a plan read back from a file, whose steps carry no verdict.  The
    steps themselves (poses, grasps, hand-over legs) are kept as they are."""
    run = _Run(Planner(plan.tolerance, robot=robot), plan.current, plan.goal, ("current", "goal"))
    steps = []
    for s in plan.steps:
        placed = run.tgt[s.object].moved(s.place.x, s.place.y) if s.kind == "goal" else \
            run.cur[s.object].moved(s.place.x, s.place.y)
        steps.append(replace(s, check=run.check_at(run.state, run.z, s)))
        run.state[s.object], run.z[s.object] = placed, s.place.z
    return replace(plan, steps=tuple(steps), robot=robot)
