"""Prove a pick-and-place plan in a physics simulation (MuJoCo, headless).

The desk is a static slab whose top is z = 0; every object is a free rigid
body, a cylinder when its shape is ``cylinder`` and a box otherwise, with its
footprint, height and mass from the plan (defaults when the scene gave none).
Containers are solid, so what goes IN one rests on its top, as the planner
assumes.  The gripper is a mocap-driven end-effector: it moves along straight
segments at a fixed speed, and grasping switches on a weld constraint between
it and the object (at their relative pose at that moment), releasing switches it
off.  After the last step the objects settle, and :class:`SimResult` says how far
each ended from its goal and whether the final desk, annotated, has the goal's
relations.

mujoco is imported only inside the functions here, so ``import deskorg`` works
without the ``robot`` extra.  Frames come from MuJoCo's offscreen renderer
(``MUJOCO_GL`` defaults to ``egl``; ``osmesa`` also works where installed); when
no GL backend works, frames are top-down drawings by :mod:`deskorg.render` of
the simulated positions, one per step, and :attr:`SimResult.renderer` says so.
"""

from __future__ import annotations

import io
import math
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from ..core.annotation import annotate_relations as relations
from ..core.domain import Scene
from ..core.files import atomic_write_bytes
from ..core.geometry import bounds, centre
from ..errors import InputError, RobotError
from .judge import (  # noqa: F401 (TILT_LIMIT: re-exported)
    ERROR_LIMIT,
    TILT_LIMIT,
    TURN_LIMIT,
    Body,
    Solid,
    body_yaw,
    centres_and_tilts,
    rest_problems,
    turn_deg,
)
from .judge import tilt_deg as judge_tilt
from .mjutil import gl_backend, import_mujoco
from .planner import Plan, resting_heights
from .profiles import RobotProfile, height, mass

DESK_THICKNESS = 0.03
#: gripper speed (m/s) and the pauses (s) around grasping and releasing
SPEED = 0.3
GRASP_PAUSE = 0.15
RELEASE_PAUSE = 0.3
SETTLE = 0.5
#: the released object is let go this far (m) above its resting height
DROP = 0.002

_RGBA = {"red": "0.84 0.15 0.16 1", "blue": "0.12 0.47 0.71 1", "black": "0.2 0.2 0.2 1",
         "green": "0.17 0.63 0.17 1", "yellow": "0.95 0.78 0.06 1"}
_GREY = "0.63 0.63 0.63 1"


@dataclass
class SimResult:
    """What the simulation found: final poses per object, errors against the goal, the relations check."""

    plan: Plan
    final: dict[str, tuple[float, float, float]]
    tilt_deg: dict[str, float]
    errors: dict[str, float]
    relations_match: bool
    mismatches: list[str]
    sim_time: float
    frames: list[np.ndarray] = field(default_factory=list, repr=False)
    renderer: str = "none"
    limit: float = ERROR_LIMIT
    n_frames: int = 0
    robot: str = "ideal"
    step_outcomes: list = field(default_factory=list)
    wall_time: float = 0.0
    #: per object, every way its final pose fails the 3-D check (:func:`judge_final`): ``(class, text)``
    object_problems: dict[str, list[tuple[str, str]]] = field(default_factory=dict)
    #: objects of the current desk the goal does not name (they stay where they were)
    goal_missing: tuple[str, ...] = ()
    #: objects the last video frame does not show (hidden by an arm, or out of view; MuJoCo frames only)
    last_frame_hides: list[str] = field(default_factory=list)
    #: with an arm: per step that ran (1-based), its validated motion (:func:`deskorg.robot.steps.motion_record`),
    #: which :func:`deskorg.robot.planfile.plan_to_dict` exports as the step's ``motion``
    motions: dict[int, dict] = field(default_factory=dict, repr=False)
    #: goal relations the end state lacks only within the plan's tolerance (:func:`relation_changes`): not mismatches
    within_tolerance: list[str] = field(default_factory=list)

    @property
    def max_error(self) -> float:
        return max(self.errors.values(), default=0.0)

    @property
    def ok(self) -> bool:
        """Every object where the goal wants it in 3-D (:func:`judge_final`: within ``limit`` in the plane, upright,
        resting on the desk or IN what the goal puts it in), the goal complete (naming every object of the desk),
        its relations exact, and every step ``ok``."""
        # the tilt is judged with the rest (object_problems): a pen standing IN its cup is upright there, not tilted
        return (self.max_error <= self.limit and self.relations_match and not self.goal_missing
                and not any(self.object_problems.values())
                and all(s.outcome == "ok" for s in self.step_outcomes))

    def final_scene(self) -> Scene:
        """The goal scene with every object at its simulated position (relations recomputed)."""
        return final_scene(self.plan.goal, self.final)

    def report(self) -> dict:
        """The ``--report`` mapping: ``{"objects": [{"id", "error_m", ..., "problems"}], "relations_match",
        "goal_missing", ...}``; ``objects`` covers the whole desk (an object the goal does not name is judged
        against where it was)."""
        objs = []
        for o in whole_goal(self.plan)[0].objects:
            x, y, z = self.final[o.id]
            objs.append({"id": o.id, "error_m": round(self.errors[o.id], 6), "x": round(x, 6), "y": round(y, 6),
                         "z": round(z, 6), "tilt_deg": round(self.tilt_deg[o.id], 3),
                         "problems": [f"{c}: {t}" for c, t in self.object_problems.get(o.id, [])]})
        return {"objects": objs, "relations_match": self.relations_match, "mismatches": self.mismatches,
                "relations_within_tolerance": list(self.within_tolerance),
                "goal_missing": list(self.goal_missing),
                "max_error_m": round(self.max_error, 6), "error_limit_m": self.limit, "ok": self.ok,
                "steps": len(self.plan.steps), "sim_time_s": round(self.sim_time, 3), "renderer": self.renderer,
                "frames": self.n_frames, "last_frame_hides": list(self.last_frame_hides), "robot": self.robot,
                "step_outcomes": [s.to_dict() for s in self.step_outcomes]}


def final_scene(goal: Scene, final: dict[str, tuple[float, float, float]]) -> Scene:
    """``goal`` with its objects moved to ``final`` x, y, annotated."""
    objs = tuple(o.moved(final[o.id][0], final[o.id][1]) for o in goal.objects)
    moved = goal.with_objects(objs)
    return moved.with_objects(objs, relations(moved))


def relation_changes(goal: Scene, final: Scene, tolerance: float = 0.0) -> tuple[list[str], list[str]]:
    """The quadrant and pairwise relations of the goal placement that ``final`` does not have, split in two: those
    that are mismatches, and those within ``tolerance`` (m): every object the label names ends within that of its
    goal in the plane, so the goal itself stood within it of the label's boundary (a quadrant line, a direction's
    sector edge, the IN overlap) and the label flipped on a displacement the plan counts as "at the goal"."""
    want, got = relations(goal), relations(final)
    where = {o.id: centre(o) for o in goal.objects}
    there = {o.id: centre(o) for o in final.objects}

    def near(*ids) -> bool:
        return tolerance > 0 and all(math.dist(where[i], there[i]) <= tolerance for i in ids)

    bad: list[str] = []
    ok: list[str] = []
    for oid, q in want.quad.items():
        if got.quad[oid] != q:
            (ok if near(oid) else bad).append(f"{oid}: quadrant {q} wanted, got {got.quad[oid]}")
    for (a, b), r in want.dir.items():
        if got.dir[(a, b)] != r:
            (ok if near(a, b) else bad).append(f"{a} {b}: {r} wanted, got {got.dir[(a, b)]}")
    return bad, ok


def compare_relations(goal: Scene, final: Scene, tolerance: float = 0.0) -> list[str]:
    """Every quadrant and pairwise relation of the goal placement that ``final`` does not have, but those within
    ``tolerance`` (:func:`relation_changes`)."""
    return relation_changes(goal, final, tolerance)[0]


def stated_problems(goal: Scene) -> list[str]:
    """What is wrong with the relations the goal states (when it states any): contradictions (a IN b and b IN a)
    and relations its own positions do not have (the robot executes positions, so those cannot come true)."""
    if goal.relations is None:
        return []
    st, geo = goal.relations, relations(goal)
    out = [f"goal states {a} IN {b} and {b} IN {a}, a contradiction" for (a, b), r in st.dir.items()
           if r == "IN" and a < b and st.dir.get((b, a)) == "IN"]
    out += [f"goal states {oid} in quadrant {q}, its position is in {geo.quad[oid]}" for oid, q in st.quad.items()
            if oid in geo.quad and geo.quad[oid] != q]
    out += [f"goal states {a} {b}: {r}, its positions give {geo.dir[(a, b)]}" for (a, b), r in st.dir.items()
            if (a, b) in geo.dir and geo.dir[(a, b)] != r]
    return out


def whole_goal(plan: Plan) -> tuple[Scene, tuple[str, ...]]:
    """The goal with every object it does not name kept where it is on the current desk, and those ids."""
    named = set(plan.goal.ids)
    missing = tuple(o.id for o in plan.current.objects if o.id not in named)
    whole = plan.goal.with_objects(list(plan.goal.objects) + [o for o in plan.current.objects if o.id not in named])
    return whole, missing


def supports(plan: Plan) -> dict[str, str | None]:
    """Per object of the whole goal (:func:`whole_goal`), the innermost object the goal puts it IN (``None``: the
    desk): what its final pose is judged resting on."""
    from .planner import goal_containers

    whole, _ = whole_goal(plan)
    inside = goal_containers(whole)
    area = {o.id: bounds(o) for o in whole.objects}

    def size(k):
        x0, y0, x1, y1 = area[k]
        return (x1 - x0) * (y1 - y0)

    return {o.id: min(inside[o.id], key=size) if inside[o.id] else None for o in whole.objects}


def judged_tilts(plan: Plan, bodies: dict[str, Body]) -> dict[str, float]:
    """Each object's tilt (degrees) as :func:`judge_final` judges it (:func:`deskorg.robot.judge.tilt_deg`: a pen
    standing IN its cup leans off the vertical, not off lying)."""
    sup = supports(plan)
    return {oid: judge_tilt(b, bodies[sup[oid]] if sup.get(oid) else None) for oid, b in bodies.items()}


def judge_final(plan: Plan, bodies: dict[str, Body], limit: float = ERROR_LIMIT,
                turns: bool = False) -> dict[str, list[tuple[str, str]]]:
    """Per object of the desk, every way its final pose (``bodies``) fails the 3-D check of
    :func:`deskorg.robot.judge.rest_problems` against the whole goal (:func:`whole_goal`): at its goal in the plane,
    upright, resting IN the innermost object the goal puts it in, else on the desk.  With ``turns`` (``bodies``' frames
    are the objects' own axes, as the arm simulator builds them): an object whose last step pushes it (a push does not
    turn it; the planner pushes only an object whose goal footprint is its own) turned more than
    :data:`~deskorg.robot.judge.TURN_LIMIT` from its goal's heading is ``misplaced``, judged from the goal, not from
    the step's own measure of the turn."""
    from .profiles import primitive

    whole, _ = whole_goal(plan)
    under = supports(plan)
    last = {s.object: s for s in plan.steps}
    pushed = {oid for oid, s in last.items() if s.push} if turns else set()
    out = {}
    for o in whole.objects:
        sup = under[o.id]
        out[o.id] = rest_problems(bodies[o.id], centre(o), None if sup is None else bodies[sup], sup or "desk",
                                  limit=limit)
        if o.id in pushed:
            turned = turn_deg(o, primitive(o).yaw, body_yaw(bodies[o.id].rot))
            if turned > TURN_LIMIT:
                out[o.id].append(("misplaced", f"turned {turned:.0f} deg about the vertical from its goal's heading "
                                               f"(limit {TURN_LIMIT:g})"))
    return out


def _ideal_solid(o) -> Solid:
    """The solid :func:`build_mjcf` builds: a box on the bounding box, or an upright cylinder."""
    bx0, by0, bx1, by1 = bounds(o)
    w, d, h = bx1 - bx0, by1 - by0, height(o)
    if o.shape == "cylinder":
        return Solid("cylinder", (min(w, d) / 2, h / 2), 2)
    return Solid("box", (w / 2, d / 2, h / 2))


def _verdict(plan: Plan, final, bodies, limit: float, turns: bool = False):
    """``(errors, relations match, mismatches, object problems, goal missing)`` of a simulated end state."""
    whole, missing = whole_goal(plan)
    errors = {o.id: math.hypot(final[o.id][0] - centre(o)[0], final[o.id][1] - centre(o)[1]) for o in whole.objects}
    # the plan's tolerance (an object that close to its goal is at its goal) is the dead band at the relations'
    # boundaries: an object set down on a quadrant line may land a micrometre on either side of it
    bad, within = relation_changes(whole, final_scene(whole, final), plan.tolerance)
    mism = stated_problems(plan.goal) + bad
    return errors, not mism, mism, judge_final(plan, bodies, limit, turns), missing, within


def build_mjcf(plan: Plan) -> str:
    """The MuJoCo model (MJCF XML) of the plan's desk and objects at their start poses, and the gripper."""
    desk = plan.current.desk
    z0 = resting_heights(plan.current)
    bodies, welds = [], []
    for o in plan.current.objects:
        x, y = centre(o)
        bx0, by0, bx1, by1 = bounds(o)
        w, d, h = bx1 - bx0, by1 - by0, height(o)
        rgba = _RGBA.get(o.color, _GREY)
        if o.shape == "cylinder":
            geom = f'type="cylinder" size="{min(w, d) / 2:.6f} {h / 2:.6f}"'
        else:
            geom = f'type="box" size="{w / 2:.6f} {d / 2:.6f} {h / 2:.6f}"'
        bodies.append(f'<body name="obj:{o.id}" pos="{x:.6f} {y:.6f} {z0[o.id]:.6f}"><freejoint/>'
                      f'<geom {geom} mass="{mass(o):.6f}" rgba="{rgba}" friction="1 0.01 0.001" condim="4"/></body>')
        welds.append(f'<weld name="grasp:{o.id}" body1="gripper" body2="obj:{o.id}" active="false" '
                     'solref="0.01 1"/>')
    size = max(desk.width, desk.depth)
    return f"""<mujoco model="deskorg">
  <option timestep="0.002" gravity="0 0 -9.81"/>
  <visual><global offwidth="1280" offheight="960"/><quality shadowsize="1024"/></visual>
  <asset><texture name="grid" type="2d" builtin="checker" rgb1=".85 .85 .85" rgb2=".8 .8 .8" width="64" height="64"/>
    <material name="floor" texture="grid" texrepeat="8 8"/></asset>
  <worldbody>
    <light pos="0 {-size:.3f} {2 * size:.3f}" dir="0 0.4 -1" diffuse=".8 .8 .8"/>
    <geom name="floor" type="plane" size="{2 * size:.3f} {2 * size:.3f} 0.1" pos="0 0 -0.75" material="floor"/>
    <geom name="desk" type="box" size="{desk.width / 2:.6f} {desk.depth / 2:.6f} {DESK_THICKNESS / 2}"
          pos="0 0 {-DESK_THICKNESS / 2}" rgba=".95 .91 .85 1" friction="1 0.01 0.001"/>
    <geom name="quad-x" type="box" size="{desk.width / 2:.6f} 0.002 0.0005" pos="0 0 0.0005" rgba=".55 .43 .28 1"
          contype="0" conaffinity="0"/>
    <geom name="quad-y" type="box" size="0.002 {desk.depth / 2:.6f} 0.0005" pos="0 0 0.0005" rgba=".55 .43 .28 1"
          contype="0" conaffinity="0"/>
    <body name="gripper" mocap="true" pos="0 0 0.4">
      <geom type="box" size="0.02 0.02 0.01" pos="0 0 0.01" rgba=".2 .2 .25 .8" contype="0" conaffinity="0"/>
      <geom type="cylinder" size="0.006 0.15" pos="0 0 0.17" rgba=".5 .5 .55 .8" contype="0" conaffinity="0"/>
    </body>
    {chr(10).join('    ' + b for b in bodies)}
  </worldbody>
  <equality>
    {chr(10).join('    ' + w for w in welds)}
  </equality>
</mujoco>
"""


class _Frames:
    """Collects frames at a fixed rate of simulated time from MuJoCo's renderer, or by deskorg.render.

    With MuJoCo's renderer the frames are drawn on a thread of their own (:class:`_RenderThread`), overlapping the
    physics: a frame due copies the pose (qpos, mocap, time) and the physics goes on while the thread draws it and
    hands it to the sink, in order."""

    def __init__(self, mujoco, model, data, plan: Plan, fps: int, size: tuple[int, int], body_ids, sink=None,
                 robot: RobotProfile | None = None):
        self.mujoco, self.model = mujoco, model
        self.data, self.plan = data, plan
        self.fps, self.frames, self.next_t = fps, [], 0.0
        self.sink, self.count = sink, 0
        self.body_ids = body_ids
        self.renderer = None
        self.kind = "none"
        if fps <= 0:
            return
        w, h = size
        fallback = "deskorg.render top-down, one frame per step (no MuJoCo GL backend"
        self.cam = camera(mujoco, plan.current.desk, robot, w / h)
        if gl_backend() is None:
            self.kind = fallback + ")"
        else:
            try:
                # no multisampling: on a CPU rasteriser it doubles a frame's cost (0.11 s against 0.05 s, measured)
                model.vis.quality.offsamples = 0
                self.renderer = _RenderThread(mujoco, model, (w, h), self.cam, self._emit)
                self.kind = f"mujoco ({gl_backend()})"
            except Exception as e:  # the GL backend failed after all
                self.kind = f"{fallback}: {type(e).__name__})"

    def tick(self, force: bool = False) -> None:
        """Take a frame if one is due (MuJoCo renderer), or when ``force`` (either)."""
        if self.fps <= 0:
            return
        if self.renderer is not None:
            if force or self.data.time + 1e-9 >= self.next_t:
                self.renderer.draw(self.data)
                self.next_t += 1.0 / self.fps
        elif force:
            self._emit(self._topdown())

    def _emit(self, frame: np.ndarray) -> None:
        # With a sink (a video or PNG writer) frames stream out instead of piling up in memory.
        if self.sink is not None:
            self.sink(frame)
        else:
            self.frames.append(frame)
        self.count += 1

    def _topdown(self) -> np.ndarray:
        import imageio.v3 as iio

        from ..render import scene_png

        final = {oid: tuple(self.data.xpos[b]) for oid, b in self.body_ids.items()}
        now = final_scene_all(self.plan.current, final)
        return iio.imread(io.BytesIO(scene_png(now, f"{self.plan.goal.scene}  t = {self.data.time:.1f} s")))

    def hidden(self) -> list[str]:
        """The objects no pixel of the current view shows (a segmentation render): hidden by the arm, or out of
        view.  Empty without a MuJoCo renderer."""
        if self.renderer is None:
            return []
        seg = self.renderer.draw(self.data, segmentation=True)
        geoms = seg[..., 0][seg[..., 1] == int(self.mujoco.mjtObj.mjOBJ_GEOM)]
        seen = set(self.model.geom_bodyid[np.unique(geoms[geoms >= 0])].tolist())
        return [oid for oid, b in self.body_ids.items() if b not in seen]

    def close(self) -> None:
        if self.renderer is not None:
            self.renderer.close()


class _RenderThread:
    """MuJoCo's offscreen renderer on a thread of its own (its GL context is made there): :meth:`draw` queues the
    world's pose and returns at once (a segmentation render waits for its image); the thread poses its own copy of
    the model's data (kinematics only), draws it without shadows, reflections or skybox and passes each frame to
    ``emit`` in order.  The queue is short, so the physics never runs more than a few frames ahead and memory stays
    bounded; an error on the thread is raised by the next :meth:`draw` or :meth:`close`."""

    #: frames the physics may run ahead of the drawing
    AHEAD = 4

    def __init__(self, mujoco, model, size: tuple[int, int], cam, emit):
        import copy
        import queue
        import threading

        # the arms drawn by their collision meshes (MJCF group 3, 2,300 triangles an arm, what the physics touches),
        # not their visual ones (group 0, 134,000): on a CPU rasteriser a frame costs 7 ms CPU against 26 (480 x 320,
        # measured); on a copy of the model, so the physics' own is untouched
        model = copy.deepcopy(model)
        arm = np.array(["/" in model.body(b).name for b in range(model.nbody)])[model.geom_bodyid]
        mesh = model.geom_type == mujoco.mjtGeom.mjGEOM_MESH
        model.geom_group[arm & mesh & (model.geom_group == 0)] = 2
        model.geom_rgba[arm & (model.geom_group == 3)] = (0.9, 0.9, 0.92, 1.0)
        self.option = mujoco.MjvOption()
        self.option.geomgroup[:] = (1, 0, 0, 1, 0, 0)
        self.mujoco, self.model, self.cam, self.emit = mujoco, model, cam, emit
        self.jobs: "queue.Queue" = queue.Queue(maxsize=self.AHEAD)
        self.error: BaseException | None = None
        ready: "queue.Queue" = queue.Queue()
        self.thread = threading.Thread(target=self._run, args=(size, ready), daemon=True, name="mujoco-render")
        self.thread.start()
        made = ready.get()
        if isinstance(made, BaseException):  # the GL context could not be made
            self.thread.join()
            raise RobotError(f"MuJoCo's renderer could not start: {type(made).__name__}: {made}") from made

    def _run(self, size, ready) -> None:
        mj = self.mujoco
        try:
            w, h = size
            renderer = mj.Renderer(self.model, height=h, width=w)
        except BaseException as e:  # reported to the constructor
            ready.put(e)
            return
        ready.put(None)
        data = mj.MjData(self.model)
        rf = mj.mjtRndFlag
        # no shadow map, reflections or skybox: offscreen on a CPU (EGL's software rasteriser) they cost 8x a frame
        # (1.79 s against 0.21 s at 480 x 320, measured at load 12)
        off = (rf.mjRND_SHADOW, rf.mjRND_REFLECTION, rf.mjRND_SKYBOX)
        try:
            while True:
                job = self.jobs.get()
                if job is None:
                    return
                qpos, mocap_pos, mocap_quat, t, answer = job
                if self.error is not None:
                    if answer is not None:
                        answer.put(None)
                    continue
                try:
                    data.qpos[:], data.time = qpos, t
                    data.mocap_pos[:], data.mocap_quat[:] = mocap_pos, mocap_quat
                    mj.mj_kinematics(self.model, data)
                    mj.mj_camlight(self.model, data)
                    if answer is not None:
                        renderer.enable_segmentation_rendering()
                    try:
                        renderer.update_scene(data, camera=self.cam, scene_option=self.option)
                        for flag in off:
                            renderer.scene.flags[flag] = False
                        image = renderer.render().copy()
                    finally:
                        if answer is not None:
                            renderer.disable_segmentation_rendering()
                    if answer is not None:
                        answer.put(image)
                    else:
                        self.emit(image)
                except BaseException as e:  # kept for the caller; later jobs are dropped
                    self.error = e
                    if answer is not None:
                        answer.put(None)
        finally:
            renderer.close()

    def _raise(self) -> None:
        if self.error is not None:
            e, self.error = self.error, None
            raise RobotError(f"drawing a video frame failed: {type(e).__name__}: {e}") from e

    def draw(self, data, segmentation: bool = False):
        """Queue a frame of ``data``'s pose; ``segmentation``: a segmentation render, waited for and returned."""
        import queue

        self._raise()
        answer = queue.Queue() if segmentation else None
        self.jobs.put((data.qpos.copy(), data.mocap_pos.copy(), data.mocap_quat.copy(), float(data.time), answer))
        if answer is None:
            return None
        image = answer.get()
        self._raise()
        return image

    def close(self) -> None:
        """Draw what is queued, stop the thread and release its GL context; raises what went wrong on it."""
        if self.thread.is_alive():
            self.jobs.put(None)
            self.thread.join()
        self._raise()


def camera(mujoco, desk, robot: RobotProfile | None, aspect: float = 1.5):
    """The video's free camera: the whole desk in view, in the top-down pictures' orientation (deskorg.render: the
    desk's x to the right, its far edge at the top), from above the near edge and steep (70 degrees down), so that
    the arms, which stand at the edges, do not hide the desk's middle."""
    cam = mujoco.MjvCamera()
    cam.lookat[:] = (0.0, 0.0, 0.0)
    half_fov = math.radians(45.0 / 2)  # MuJoCo's default vertical field of view
    half_h = math.atan(math.tan(half_fov) * aspect)
    # azimuth 90: the camera looks along +y, so the image's right is +x and its top the far edge
    cam.azimuth, cam.elevation = 90.0, -70.0
    pts = [(sx * desk.width / 2, sy * desk.depth / 2) for sx in (-1, 1) for sy in (-1, 1)]
    pts += [(arm.base.x, arm.base.y) for arm in (robot.arms if robot is not None else ())]
    if robot is not None and robot.base is not None:
        from .mobile import stops

        # a mobile base drives around the desk: every stop it may drive to in view, so the camera keeps it whole
        pts += [(b.x, b.y) for b in stops(desk, robot.base).bases]
    across = max(abs(x) for x, _ in pts) + (0.1 if robot is not None else 0.0)
    # back far enough that the desk's near edge, nearer the camera than the middle, stays in view too
    az = math.radians(cam.azimuth)
    along = max(abs(sx * desk.width / 2 * math.cos(az) + sy * desk.depth / 2 * math.sin(az))
                for sx in (-1, 1) for sy in (-1, 1))
    cam.distance = 1.1 * across / math.tan(half_h) + 1.2 * along
    return cam


def final_scene_all(scene: Scene, final: dict[str, tuple[float, float, float]]) -> Scene:
    """``scene`` with its objects at the simulated x, y (no relations)."""
    return scene.with_objects(o.moved(final[o.id][0], final[o.id][1]) for o in scene.objects)


def simulate_plan(plan: Plan, fps: int = 0, size: tuple[int, int] = (480, 320), speed: float = SPEED,
                  settle: float = SETTLE, limit: float = ERROR_LIMIT, place_noise: float = 0.0,
                  random_state: int | None = 0, on_step: Callable[[int, int], None] | None = None,
                  on_frame: Callable[[np.ndarray], None] | None = None, robot: RobotProfile | None = None,
                  friction: dict[str, float] | None = None, masses: dict[str, float] | None = None,
                  pick_noise: float = 0.0, world: Scene | None = None) -> SimResult:
    """Execute ``plan`` in MuJoCo and measure the outcome (see the module docstring).

    With ``robot`` (a profile, e.g. ``panda``) the plan is executed by that robot's simulated arms
    (:mod:`deskorg.robot.arm`; ``friction``, ``masses`` and ``pick_noise`` apply there); without it by the
    ideal mocap gripper below (the fast logic check).

    ``fps`` > 0 records frames at that many per simulated second (``size`` = width, height).
    ``place_noise`` > 0 models an imprecise arm: every set-down lands off its place pose by a
    Gaussian offset of that standard deviation (m) per axis, drawn from ``random_state``.
    ``on_step(done, total)`` is called after each executed step (for progress bars); with
    ``on_frame(frame)`` each frame goes there instead of into :attr:`SimResult.frames`.
    ``world`` (with ``robot`` only): the desk as it physically is when the plan was made from another view of it
    (a perceived one, same ids): the arm executes the plan's poses on ``world``'s objects.
    """
    w, h = size
    if fps > 0 and not (16 <= w <= 1280 and 16 <= h <= 960):
        raise InputError(f"frame size {w}x{h} is outside 16x16 .. 1280x960")
    if not (place_noise >= 0 and math.isfinite(place_noise)):
        raise InputError(f"place_noise {place_noise!r} must be a non-negative number (metres)")
    if robot is not None:
        return _simulate_arm(plan, robot, fps, size, limit, friction, masses, pick_noise, random_state, on_step,
                             on_frame, world)
    if world is not None:
        raise InputError("world (a physical desk other than the plan's) needs a robot; the ideal gripper welds")
    rng = np.random.default_rng(random_state)
    mujoco = import_mujoco()
    if speed <= 0 or settle < 0:
        raise InputError(f"speed {speed!r} must be positive and settle {settle!r} non-negative")
    model = mujoco.MjModel.from_xml_string(build_mjcf(plan))
    data = mujoco.MjData(model)
    dt = model.opt.timestep
    bid = {o.id: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"obj:{o.id}") for o in plan.current.objects}
    eid = {o.id: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_EQUALITY, f"grasp:{o.id}") for o in plan.current.objects}
    grip = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "gripper")
    mocap = model.body_mocapid[grip]
    mujoco.mj_forward(model, data)
    frames = _Frames(mujoco, model, data, plan, fps, size, bid, on_frame)

    def run(seconds: float) -> None:
        for _ in range(max(1, int(round(seconds / dt)))):
            mujoco.mj_step(model, data)
            frames.tick()

    def go(target: Sequence[float]) -> None:
        start = data.mocap_pos[mocap].copy()
        target = np.asarray(target, dtype=float)
        n = max(1, int(math.ceil(float(np.linalg.norm(target - start)) / (speed * dt))))
        for i in range(1, n + 1):
            data.mocap_pos[mocap] = start + (target - start) * (i / n)
            mujoco.mj_step(model, data)
            frames.tick()

    def grasp(oid: str) -> None:
        # Weld at the current relative pose: the object's pose in the gripper frame.
        b = bid[oid]
        qe_inv = np.zeros(4)
        mujoco.mju_negQuat(qe_inv, data.xquat[grip])
        rel = np.zeros(3)
        mujoco.mju_rotVecQuat(rel, data.xpos[b] - data.xpos[grip], qe_inv)
        rq = np.zeros(4)
        mujoco.mju_mulQuat(rq, qe_inv, data.xquat[b])
        e = eid[oid]
        model.eq_data[e, 0:3] = 0.0
        model.eq_data[e, 3:6] = rel
        model.eq_data[e, 6:10] = rq
        data.eq_active[e] = 1

    run(0.2)  # let the start scene come to rest
    frames.tick(force=True)
    for n, s in enumerate(plan.steps, start=1):
        h = height(plan.current.object(s.object))
        top = h / 2  # the gripper holds the object at its top face
        travel = max(s.pick.z, s.place.z) + s.approach + top
        go((s.pick.x, s.pick.y, travel))
        go((s.pick.x, s.pick.y, s.pick.z + top))
        grasp(s.object)
        run(GRASP_PAUSE)
        go((s.pick.x, s.pick.y, travel))
        dx, dy = rng.normal(0.0, place_noise, 2) if place_noise > 0 else (0.0, 0.0)
        px, py = s.place.x + dx, s.place.y + dy
        go((px, py, travel))
        go((px, py, s.place.z + top + DROP))
        run(RELEASE_PAUSE)
        data.eq_active[eid[s.object]] = 0
        run(GRASP_PAUSE)
        go((px, py, travel))
        frames.tick(force=frames.renderer is None)
        if on_step is not None:
            on_step(n, len(plan.steps))
    run(settle)
    frames.tick(force=True)
    frames.close()

    bodies = {o.id: Body(_ideal_solid(o), data.xpos[bid[o.id]].copy(), data.xmat[bid[o.id]].reshape(3, 3).copy())
              for o in plan.current.objects}
    final, _ = centres_and_tilts(bodies)
    tilt = judged_tilts(plan, bodies)
    errors, match, mism, problems, missing, within = _verdict(plan, final, bodies, limit)
    return SimResult(plan, final, tilt, errors, match, mism, float(data.time), frames.frames, frames.kind, limit,
                     frames.count, object_problems=problems, goal_missing=missing, within_tolerance=within)


def _simulate_arm(plan, robot, fps, size, limit, friction, masses, pick_noise, random_state, on_step, on_frame,
                  world=None):
    from .arm import run_arm

    holder: list[_Frames] = []

    def frames(mujoco, model, data):
        bid = {o.id: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"obj:{o.id}") for o in plan.current.objects}
        f = _Frames(mujoco, model, data, plan, fps, size, bid, on_frame, robot)
        holder.append(f)
        f.tick(force=True)
        return f.tick

    def step_done(n, total):
        if holder and holder[0].renderer is None:
            holder[0].tick(force=True)  # the top-down fallback draws one frame per step
        if on_step is not None:
            on_step(n, total)

    run = run_arm(plan, robot, friction, masses, pick_noise, random_state, step_done, frames if fps > 0 else None,
                  world)
    hidden: list[str] = []
    if holder:
        holder[0].tick(force=True)
        hidden = holder[0].hidden()
        holder[0].close()
    errors, match, mism, problems, missing, within = _verdict(plan, run.final, run.bodies, limit, turns=True)
    f = holder[0] if holder else None
    return SimResult(plan, run.final, judged_tilts(plan, run.bodies), errors, match, mism, run.sim_time,
                     f.frames if f else [], f.kind if f else "none", limit, f.count if f else 0, robot.name,
                     run.steps, run.wall_time, problems, missing, hidden, run.motions, within)


class FrameWriter:
    """A frame sink writing ``frame-0000.png``, ``frame-0001.png``... into ``directory``, each atomically."""

    def __init__(self, directory: str | os.PathLike):
        self.directory, self.paths = Path(directory), []

    def __call__(self, frame: np.ndarray) -> None:
        import imageio.v3 as iio

        p = self.directory / f"frame-{len(self.paths):04d}.png"
        atomic_write_bytes(p, iio.imwrite("<bytes>", np.asarray(frame)[..., :3], extension=".png"))
        self.paths.append(p)


def write_frames(frames: Sequence[np.ndarray], directory: str | os.PathLike) -> list[Path]:
    """Write frames as PNGs into ``directory`` (see :class:`FrameWriter`); returns their paths."""
    sink = FrameWriter(directory)
    for f in frames:
        sink(f)
    return sink.paths


class VideoWriter:
    """A frame sink writing an mp4 (H.264 via imageio-ffmpeg); the file appears only on a clean ``close``.

    Use as a context manager; on an exception the partial video is removed and ``path`` is untouched.
    """

    def __init__(self, path: str | os.PathLike, fps: int = 10):
        self.path, self.fps, self.count = Path(path), fps, 0
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd, self.tmp = tempfile.mkstemp(prefix=f".{self.path.stem}.", suffix=".mp4", dir=self.path.parent)
        os.close(fd)
        self._writer, self._shape = None, None

    def __call__(self, frame: np.ndarray) -> None:
        import imageio.v2 as iio2

        f = np.asarray(frame)[..., :3]
        if self._writer is None:
            # H.264 wants one even frame size: every frame is fitted to the first's, rounded up to even.
            h, w = f.shape[:2]
            self._shape = (h + h % 2, w + w % 2)
            # x264's fastest preset: a simulation's video is a record, and at the default preset the encoder's
            # CPU was a fifth of the run's
            self._writer = iio2.get_writer(self.tmp, fps=self.fps, codec="libx264", macro_block_size=1,
                                           ffmpeg_log_level="error", output_params=["-preset", "ultrafast"])
        h, w = self._shape
        f = f[:h, :w]
        self._writer.append_data(np.pad(f, ((0, h - f.shape[0]), (0, w - f.shape[1]), (0, 0)), mode="edge"))
        self.count += 1

    def close(self) -> None:
        if self._writer is None:
            os.unlink(self.tmp)
            raise InputError("no frames to write")
        self._writer.close()
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(self.tmp, 0o666 & ~umask)
        os.replace(self.tmp, self.path)

    def abort(self) -> None:
        if self._writer is not None:
            self._writer.close()
        if os.path.exists(self.tmp):
            os.unlink(self.tmp)

    def __enter__(self) -> "VideoWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


def write_video(frames: Sequence[np.ndarray], path: str | os.PathLike, fps: int = 10) -> None:
    """Write frames as an mp4 (see :class:`VideoWriter`), atomically."""
    with VideoWriter(path, fps) as sink:
        for f in frames:
            sink(f)
