"""The closed loop on a simulated desk: photograph a messy desk, perceive it, organise it with a trained model,
plan for a robot, execute the plan on the simulated arm, photograph and perceive the result, and score it.

What is real and what is not: the photos are drawn here (:func:`desk_photo`: a camera straight above, each
object's footprint in its colour, sensor noise), not rendered by MuJoCo, and the "after" photo draws each true
object's footprint at the position the physics left it (its simulated yaw is not drawn).  Perception
(:func:`deskorg.perceive.perceive`) sees only the pixels; a top-down photo cannot see heights and masses, so
those come from the catalogue object under each perceived one (what the robot's touch would tell it).

The plan is made from the perceived desk, but the physics simulates the TRUE desk the photo was drawn from
(its objects' real shapes, sizes and positions, under the perceived ids): a perception error (a can seen as a
cube, a centre seen 1 cm off) shows as a failed step, and each failed step says whether the perceived object
differed from the true one (:func:`perception_error`) - a perception-caused failure - or not.  The
model is a vision-only ``forest-anyk`` (any number of objects) trained on the bundled study, so it needs nothing perception cannot give.

perceive, the models and MuJoCo are imported inside functions: this module is an edge, like the CLI.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from ..core.annotation import annotate
from ..core.annotation import annotate_relations as relations
from ..core.catalogue import instance, load_catalogue
from ..core.domain import Desk, DeskObject, Scene
from ..core.geometry import centre, footprint
from ..errors import PlanError, RobotError
from .poses import Pose
from .profiles import RobotProfile, grasp_problem, robot_profile

#: catalogue items a Panda hand holds, with colours a photo tells apart from the desk
#: (compact ones: a long stapler turned on a small desk does not fit a quadrant's layout)
ITEMS = ("soda-can-red", "soda-can-blue", "eraser-cube", "rubiks-cube")
#: the demo's desk and how far (m) the arm's base stands back from its near edge: a single Panda reaches
#: (0.30-0.68 m, top-down) every object centre on this desk, so any layout the model chooses is executable
DEMO_DESK = Desk(0.75, 0.35)
DEMO_SETBACK = 0.27
#: pixels per metre of the drawn photos
PHOTO_PPM = 400.0
#: the desk's colour in the photos (B, G, R): light wood, as synth_photo draws it
DESK_BGR = (120, 150, 175)
#: a perceived object this far (m) off the true one (centre, or a side of its primitive), or of another primitive
#: type, is a perception error a failed step is blamed on
PERCEPTION_TOL = 0.005


def perception_error(seen: DeskObject, true: DeskObject) -> str | None:
    """How the perceived object differs from the true one beyond :data:`PERCEPTION_TOL` (``None``: it does not)."""
    from .profiles import primitive

    ps, pt = primitive(seen), primitive(true)
    out = []
    off = math.dist((ps.x, ps.y), (pt.x, pt.y))
    if off > PERCEPTION_TOL:
        out.append(f"centre seen {off * 1000:.0f} mm off")
    if (ps.type, ps.axis) != (pt.type, pt.axis):
        out.append(f"seen as a {ps.type} ({'upright' if ps.axis == 'z' else 'lying'}), truly a {pt.type} "
                   f"({'upright' if pt.axis == 'z' else 'lying'})")
    size = max(abs(ps.length - pt.length), abs(ps.width - pt.width))
    if size > PERCEPTION_TOL:
        out.append(f"seen {ps.length * 1000:.0f} x {ps.width * 1000:.0f} mm, truly {pt.length * 1000:.0f} x "
                   f"{pt.width * 1000:.0f} mm")
    return "; ".join(out) or None


def desk_photo(scene: Scene, seed: int = 0, noise: float = 3.0) -> tuple[np.ndarray, np.ndarray]:
    """An overhead photo (BGR uint8) of ``scene`` and the desk's corners in it (near-left, near-right,
    far-right, far-left, pixels): a grey floor, the desk, each footprint filled in its colour, Gaussian noise."""
    import cv2

    from ..perceive.synth import PALETTE

    desk = scene.desk
    margin = 40
    w, h = int(round(desk.width * PHOTO_PPM)), int(round(desk.depth * PHOTO_PPM))
    img = np.full((h + 2 * margin, w + 2 * margin, 3), 70, np.float32)
    img[margin:margin + h, margin:margin + w] = DESK_BGR

    def px(x: float, y: float) -> tuple[float, float]:
        return margin + (x + desk.width / 2) * PHOTO_PPM, margin + (desk.depth / 2 - y) * PHOTO_PPM

    for o in scene.objects:
        poly = np.array([px(x, y) for x, y in footprint(o).exterior.coords], np.float64)
        cv2.fillPoly(img, [np.round(poly * 16).astype(np.int32)], PALETTE[o.color][0], cv2.LINE_AA, shift=4)
    img += np.random.default_rng(seed).normal(0.0, noise, img.shape).astype(np.float32)
    corners = np.array([px(-desk.width / 2, -desk.depth / 2), px(desk.width / 2, -desk.depth / 2),
                        px(desk.width / 2, desk.depth / 2), px(-desk.width / 2, desk.depth / 2)])
    return np.clip(img, 0, 255).astype(np.uint8), corners


def messy_desk(desk: Desk, robot: RobotProfile, n: int, rng: np.random.Generator) -> Scene:
    """``n`` catalogue objects of :data:`ITEMS` at random spots an arm reaches, apart enough to be photographed
    as separate objects and to leave finger room."""
    from .profiles import grasp_for, reaches

    cat = {o.id: o for o in load_catalogue()}
    objs: list[DeskObject] = []
    for i, item in enumerate(rng.choice(ITEMS, n, replace=len(ITEMS) < n)):
        base = instance(cat[str(item)], f"t{i + 1}", x=0.0, y=0.0)
        for _ in range(2000):
            c = base.moved(float(rng.uniform(-desk.width / 2, desk.width / 2)),
                           float(rng.uniform(-desk.depth / 2, desk.depth / 2)))
            if not desk.contains(c.x, c.y, c.w, c.d):
                continue
            if not any(reaches(a, robot, c.x, c.y, grasp_for(c, robot).tcp_height) for a in robot.arms):
                continue
            if all(math.dist(centre(c), centre(p)) > 0.13 for p in objs):
                objs.append(c)
                break
        else:
            raise RobotError(f"could not place {n} objects where {robot.name} reaches")
    return Scene(scene="messy", desk=desk, objects=tuple(objs))


def _match(perceived: Scene, truth: Scene) -> dict[str, str]:
    """Perceived id -> the truth id nearest to it, one to one (Hungarian on centre distances; with unequal
    counts the extra ones stay unmatched)."""
    from scipy.optimize import linear_sum_assignment

    cost = np.array([[math.dist(centre(p), centre(t)) for t in truth.objects] for p in perceived.objects])
    rows, cols = linear_sum_assignment(cost)
    return {perceived.objects[r].id: truth.objects[c].id for r, c in zip(rows, cols)}


def relation_accuracy(goal: Scene, got: Scene) -> tuple[float, int, int]:
    """``(accuracy, matching, total)`` over the goal's quadrants and ordered pairwise directions; one that
    ``got`` lacks (an object missing from it) counts as not matching."""
    want, have = relations(goal), relations(got)
    total = len(want.quad) + len(want.dir)
    same = sum(have.quad.get(k) == v for k, v in want.quad.items()) + sum(
        have.dir.get(k) == v for k, v in want.dir.items())
    return same / max(total, 1), same, total


@dataclass
class LoopResult:
    """What one closed loop did; photos are BGR arrays."""

    seed: int
    tries: int
    refusals: list[str]
    truth: Scene
    perceived: Scene
    #: the true desk under the perceived ids: what the physics simulated
    world: Scene
    goal: Scene
    executed: Scene
    perceived_after: Scene | None
    plan: object
    sim: object
    before_photo: np.ndarray
    after_photo: np.ndarray
    accuracy_executed: tuple[float, int, int]
    accuracy_perceived: tuple[float, int, int] | None

    def causes(self) -> list[str | None]:
        """Per step: ``None`` when ok, else ``"perception: ..."`` when the perceived object differed from the
        true one (:func:`perception_error`), else ``"execution"``."""
        true = {o.id: o for o in self.world.objects}
        out: list[str | None] = []
        for st in self.sim.step_outcomes:
            if st.outcome == "ok":
                out.append(None)
                continue
            why = perception_error(self.perceived.object(st.object), true[st.object])
            out.append("execution" if why is None else f"perception: {why}")
        return out

    def report(self) -> dict:
        """A JSON-ready summary."""
        acc = self.accuracy_executed
        pa = self.accuracy_perceived
        causes = self.causes()
        steps = [dict(s.to_dict(), cause=c) for s, c in zip(self.sim.step_outcomes, causes)]
        return {"seed": self.seed, "tries": self.tries, "refused": self.refusals, "robot": self.sim.robot,
                "objects": len(self.goal.objects), "steps": len(self.plan.steps),
                "simulated": "the true desk (plan from the perceived one)",
                "perception_caused_failures": sum(c is not None and c.startswith("perception") for c in causes),
                "perception_errors": {o.id: e for o in self.perceived.objects
                                      if (e := perception_error(o, self.world.object(o.id))) is not None},
                "step_outcomes": steps,
                "max_error_m": round(self.sim.max_error, 6), "sim_ok": self.sim.ok,
                "relation_accuracy_executed": round(acc[0], 4), "relations_executed": f"{acc[1]}/{acc[2]}",
                "relation_accuracy_perceived_after": None if pa is None else round(pa[0], 4),
                "relations_perceived_after": None if pa is None else f"{pa[1]}/{pa[2]}",
                "perceived_objects_before": len(self.perceived.objects),
                "perceived_objects_after": None if self.perceived_after is None else len(self.perceived_after.objects),
                "wall_time_s": round(self.sim.wall_time, 2)}


def closed_loop(robot: str = "panda", n_objects: int = 5, seed: int = 0, desk: Desk = DEMO_DESK,
                setback: float | None = DEMO_SETBACK, model=None, max_tries: int = 20,
                on_stage: Callable[[str], None] | None = None) -> LoopResult:
    """Run the closed loop (module docstring) for ``n_objects`` objects from seed ``seed``.

    ``setback``: the single ``panda``'s base stands this far behind the desk's near edge, facing it (``None``:
    the profile's default mounts).  ``model``: a fitted organizer that needs only vision attributes (default: a V-only forest fitted on the
    bundled study).  The model may lay the desk out where ``robot`` cannot execute it (the planner refuses);
    then the next seed is tried, up to ``max_tries``, and every refusal is kept in the result: an honest
    demo, not a claim that every desk is executable.
    """
    from ..perceive import perceive
    from .planner import make_plan
    from .sim import final_scene_all, simulate_plan

    say = on_stage or (lambda _m: None)
    if model is None:
        from ..datasets.study import load_study
        from ..models.registry import make_model

        say("training a vision-only forest on the bundled study")
        model = make_model("forest-anyk", modalities="V", random_state=seed).fit(load_study())
    mounts = None
    if robot == "panda" and setback is not None:
        mounts = [Pose(0.0, -desk.depth / 2 - setback, 0.0, math.pi / 2)]
    prof = robot_profile(robot, desk, mounts)
    refusals: list[str] = []
    for k in range(max_tries):
        s = seed + k
        rng = np.random.default_rng(s)
        truth = messy_desk(desk, prof, n_objects, rng)
        say(f"seed {s}: photographing and perceiving a messy desk of {n_objects} objects")
        photo, corners = desk_photo(truth, seed=s)
        seen = perceive(photo, desk, corners=corners, scene_id=f"desk-{s}")
        if len(seen.objects) != len(truth.objects):
            refusals.append(f"seed {s}: perceived {len(seen.objects)} objects of {len(truth.objects)}")
            continue
        match = _match(seen, truth)
        tobj = {o.id: o for o in truth.objects}
        # heights and masses are not in a top-down photo: they come from the object under each perceived one
        seen = annotate(seen.with_objects(replace(o, h=tobj[match[o.id]].h, mass=tobj[match[o.id]].mass)
                                          for o in seen.objects))
        bad = [f"{o.id} ({p})" for o in seen.objects if (p := grasp_problem(o, prof)) is not None]
        if bad:
            refusals.append(f"seed {s}: perceived objects the gripper cannot hold: {'; '.join(bad)}")
            continue
        say(f"seed {s}: organising with the model and planning for {robot}")
        goal = model.organize([seen])[0]
        try:
            plan = make_plan(seen, goal, robot=prof)
        except PlanError as e:
            refusals.append(f"seed {s}: {e}")
            continue
        # the physics runs on the true desk, its objects under the ids perception gave them
        world = truth.with_objects(replace(tobj[match[o.id]], id=o.id) for o in seen.objects)
        say(f"seed {s}: executing {len(plan.steps)} steps on the simulated {robot} (the true desk)")
        sim = simulate_plan(plan, robot=prof, random_state=s, world=world)
        executed = sim.final_scene()
        after, after_corners = desk_photo(final_scene_all(world, sim.final), seed=s + 1)
        say(f"seed {s}: photographing and perceiving the result")
        try:
            seen_after = perceive(after, desk, corners=after_corners, scene_id=f"desk-{s}-after")
        except Exception as e:  # noqa: BLE001 - perception of the result failing is itself a finding
            refusals.append(f"seed {s}: the result could not be perceived: {e}")
            seen_after = None
        acc_p = None
        if seen_after is not None:
            # a goal object the photo does not show (merged with a neighbour, knocked off) scores as wrong
            m2 = _match(seen_after, goal)
            ids = {o.id: o for o in goal.objects}
            placed = goal.with_objects(ids[m2[o.id]].moved(o.x, o.y) for o in seen_after.objects if o.id in m2)
            acc_p = relation_accuracy(goal, placed)
        return LoopResult(s, k + 1, refusals, truth, seen, world, goal, executed, seen_after, plan, sim, photo, after,
                          relation_accuracy(goal, executed), acc_p)
    raise RobotError(f"no executable desk in {max_tries} seeds from {seed}; last refusals: "
                       + " | ".join(refusals[-3:]))


#: the side-by-side figure draws the photos at this many times their pixels, its labels at these sizes (px)
SBS_ZOOM = 2
SBS_FONT = 0.8
SBS_TITLE_H = 56
_MARGIN = 40  # desk_photo's floor margin (px), around the desk


def _text_box(img, text: str, centre: tuple[float, float], scale: float, boxes: list | None, kind: str,
              fg=(0, 0, 0), bg=(255, 255, 255)) -> tuple[int, int, int, int]:
    """Draw ``text`` centred at ``centre`` on a filled box; returns the box (x0, y0, x1, y1), also noted in
    ``boxes`` as ``(kind, text, box)``."""
    import cv2

    font, thick = cv2.FONT_HERSHEY_SIMPLEX, 2
    (tw, th), base = cv2.getTextSize(text, font, scale, thick)
    x0, y0 = int(round(centre[0] - tw / 2)) - 4, int(round(centre[1] - th / 2)) - 4
    box = (x0, y0, x0 + tw + 8, y0 + th + base + 8)
    cv2.rectangle(img, box[:2], box[2:], bg, -1)
    cv2.putText(img, text, (x0 + 4, y0 + 4 + th), font, scale, fg, thick, cv2.LINE_AA)
    if boxes is not None:
        boxes.append((kind, text, box))
    return box


def _panel(img: np.ndarray, desk: Desk, objects: list[tuple[str, DeskObject]], title: str, boxes: list | None,
           fill: bool) -> np.ndarray:
    """One panel: ``img`` (a desk_photo, or a drawn desk) zoomed by SBS_ZOOM, each object's footprint outlined
    (``fill``: filled in its colour) with its one name above it, the quadrant numbers in the floor margin beside the desk's
    corners (where no object can cover them), a title strip above."""
    import cv2

    from ..perceive.synth import PALETTE

    k = SBS_ZOOM
    img = cv2.resize(img, None, fx=k, fy=k, interpolation=cv2.INTER_LINEAR)
    m = _MARGIN * k
    ppm = PHOTO_PPM * k

    def px(x: float, y: float) -> tuple[float, float]:
        return m + (x + desk.width / 2) * ppm, m + (desk.depth / 2 - y) * ppm

    (l, t), (r, b) = px(-desk.width / 2, desk.depth / 2), px(desk.width / 2, -desk.depth / 2)
    mid_x, mid_y = px(0.0, 0.0)
    cv2.line(img, (int(mid_x), int(t)), (int(mid_x), int(b)), (90, 110, 140), 2, cv2.LINE_AA)
    cv2.line(img, (int(l), int(mid_y)), (int(r), int(mid_y)), (90, 110, 140), 2, cv2.LINE_AA)
    for q, (cx, cy) in ((2, (l - m / 2, t - m / 2)), (1, (r + m / 2, t - m / 2)), (3, (l - m / 2, b + m / 2)),
                        (4, (r + m / 2, b + m / 2))):
        _text_box(img, str(q), (cx, cy), SBS_FONT, boxes, "quadrant", fg=(255, 255, 255), bg=(70, 70, 70))
    for name, o in objects:
        pts = np.round(np.array([px(x, y) for x, y in footprint(o).exterior.coords]) * 16).astype(np.int32)
        if fill:
            cv2.fillPoly(img, [pts], PALETTE.get(o.color or "other", PALETTE["other"])[0], cv2.LINE_AA, shift=4)
        cv2.polylines(img, [pts], True, (0, 255, 255) if not fill else (20, 20, 20), 2, cv2.LINE_AA, shift=4)
        xs, ys = pts[:, 0] / 16, pts[:, 1] / 16
        if boxes is not None:
            boxes.append(("object", name, (int(xs.min()), int(ys.min()), int(xs.max()), int(ys.max()))))
        # the name just above the footprint, which stays visible (the photos keep objects 13 cm apart)
        _text_box(img, name, (float(xs.mean()), float(ys.min()) - 18), SBS_FONT, boxes, "label")
    strip = np.full((SBS_TITLE_H, img.shape[1], 3), 40, np.uint8)
    cv2.putText(strip, title, (16, SBS_TITLE_H - 18), cv2.FONT_HERSHEY_SIMPLEX, 1.0, (255, 255, 255), 2, cv2.LINE_AA)
    return cv2.vconcat([strip, img])


def side_by_side(result: LoopResult, boxes: list | None = None) -> bytes:
    """A PNG: the perceived messy desk, the model's goal, and the perceived executed desk, side by side at the
    same scale, every object named once by its perceived id (the after photo's objects by the goal object each
    matches), quadrant numbers outside the desk.  ``boxes``, when given, receives every drawn text and footprint
    box as ``(kind, text, (x0, y0, x1, y1))`` per panel, a ``("panel", title, ...)`` entry first."""
    import cv2

    desk = result.goal.desk
    blank, _ = desk_photo(result.goal.with_objects(()), seed=result.seed, noise=0.0)
    panels = []
    after_objs: list[tuple[str, DeskObject]] = []
    if result.perceived_after is not None:
        m2 = _match(result.perceived_after, result.goal)
        after_objs = [(m2.get(o.id, "?"), o) for o in result.perceived_after.objects]
    for img, objs, title, fill in (
            (result.before_photo, [(o.id, o) for o in result.perceived.objects], "before (perceived)", False),
            (blank, [(o.id, o) for o in result.goal.objects], "the model's goal", True),
            (result.after_photo, after_objs, "after execution (perceived)"
             if result.perceived_after is not None else "after execution (not perceived)", False)):
        mine: list | None = [] if boxes is not None else None
        panels.append(_panel(img, desk, objs, title, mine, fill))
        if boxes is not None:
            boxes.append(("panel", title, (0, 0, panels[-1].shape[1], panels[-1].shape[0])))
            boxes.extend(mine)
    ok, png = cv2.imencode(".png", cv2.hconcat(panels))
    return png.tobytes()
