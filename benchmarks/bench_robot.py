"""Benchmark robot execution: the simulated Panda's grasp trials, the study's 5-can demo, IK and wall time,
and the ideal (mocap) backend's planning latency and speed.

Run: `python benchmarks/run.py robot` (or this file with `--picks N --demos N --workers N`; `--quick` for a
smoke run).  Every figure is measured in this run:

* picks: scenes of 4 graspable catalogue objects at random spots a Panda reaches, each moved ~20 cm, with
  friction drawn from U(0.1, 1.2) (each object's, known to the planner, which sizes the squeeze to it or
  refuses the grasp), masses scaled by U(0.7, 1.3) and every grasp offset by N(0, 3 mm) per axis; planned with
  `--robot panda` (every step feasible) and executed by the simulated arm.  Prints the outcome counts, grasp
  success (held: not missed, dropped or slipped), the final-error distribution, slip, how often a neighbour
  moved > 5 mm, how many steps marked feasible then failed IK (> 1 mm), and how many steps reported ``ok``
  fail the final 3-D check although nothing later moved their object (:func:`false_oks`) — the issue's
  targets are grasp success >= 95%, error median <= 5 mm and p95 <= 2 cm, 0 IK failures, unpicked objects
  moving <= 5 mm in >= 98% of steps, 0 false oks;
* hard set (``--hard``): crowded rows (3 cm between centres), heavy objects (1-3 kg), a lying marker or an
  eraser IN the pen cup, stacks on a notebook, boxes turned at random; outcomes, planner refusals, false oks;
* demo: the study's 5 soda cans from random starts on the right half of the desk (where the arm reaches)
  to a fixed row on the left, nominal friction and mass; success = every step ok and every can within
  2 cm; wall time per run;
* panda-pair: `--pair` runs of 5 cans from random spots to random goals over the whole desk, planned and
  executed with two arms facing each other (each step by the arm nearer it, the other parked; a hand-over where
  neither arm reaches both ends);
* 7-object desks: `--desks` scenes of 7 graspable objects randomised as the picks, each executed whole, one
  at a time after the worker pool has closed; wall per desk against the issue's 30 s target (with the load
  average, as the machine may be shared);
* IK: milliseconds per control tick (3 mink iterations), against one `mj_forward` of the same arm model
  (the baseline: what computing the arm's pose once costs);
* motion planning: wall seconds per step planning its motion (`plan_s`: IK at the knots of the straight
  moves, detours, joint-space routes, collision checks) for the picks, the demo and `panda-pair`, against the
  issue's median <= 1 s;
* route-around (``--route N``): a can carried past a 70 cm pole on the arc between pick and place (the
  straight carry runs through it, and over it no top-down hand reaches), executed with routing and, in the
  same run, with straight moves only (the baseline); every scene not refused going down beside the pole must
  come out ok, and the baseline never (a straight move stays within 1 cm of its line, so it cannot bow round the
  pole); ``--compare-ompl`` times OMPL's RRTConnect (``pip install ompl``) on the same routing problems;
* coverage (``--coverage N``): of N organised study desks from random messy starts, the steps each robot
  (``panda``, ``panda-pair``, ``panda-mobile``) executes by the planner's verdict, and why the rest are refused;
  the target is >= 95% by one robot;
* panda-mobile (``--mobile N``): the study desks ``panda-mobile`` executes whole (the coverage's goals from new messy
  starts) until N steps, simulated: outcomes, false oks, the planner's CPU per step (target median <= 0.2 s);
* upright (``--upright N``): the coverage's steps that stand a writing tool upright IN a cup, each simulated alone
  on the desk as the planner has it before that step: outcomes and false oks;
* exported motion: every simulated step of every section and profile exported as ``simulate-robot
  --trajectories`` writes it and replayed from the file alone (:func:`replay_export`; a mobile base where the file's
  drives take it) on franka_description's own kinematics and limits (``--franka-description PATH`` or
  ``$DESKORG_FRANKA_DESCRIPTION``, a checkout or bare git directory of it; else deskorg.robot.franka's
  transcription): per profile, each straight move's end against its target (<= 1 mm, 1 deg), its points' distance
  from its line (<= 11 mm: the planner's 1 cm stray limit and 1 mm for chords and spline), every point inside
  the datasheet limits;
* ideal backend: planning latency (against annotating the goal) and simulated seconds per wall second;
* ``--video`` (skip with ``--no-video``): ``deskorg simulate-robot`` of a 2-step plan as whole processes, with and
  without ``--video``, measured in the same run: the wall ratio against the issue's 3x (CPU beside it).

The picks' targets (motion planning's median among them), the false oks (picks, demo, hard set), the route-around
case, the 7-object desks' 30 s and IK's 5 ms are checked: a miss prints ``MISSED:`` and the
script exits 1 (``benchmarks/targets.py``).
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time
from dataclasses import replace
from multiprocessing import Pool
from pathlib import Path

import numpy as np

from deskorg.core.annotation import annotate
from deskorg.core.catalogue import instance, load_catalogue
from deskorg.core.domain import Desk, DeskObject, Scene
from deskorg.core.geometry import overlap_area
from deskorg.datasets.simulate import simulate_study
from deskorg.robot.handover import handover_arms
from deskorg.robot.planner import PlanError, make_plan
from deskorg.robot.profiles import MOUNT_OFFSET, finger_blockers, grasp_for, reaches, robot_profile
from deskorg.robot.sim import import_mujoco, simulate_plan

sys.path.insert(0, str(Path(__file__).resolve().parent))
from targets import Targets, quick_args  # noqa: E402

TARGETS = Targets()

DESK = Desk(1.6, 0.9)
GRASPABLE = ("soda-can-red", "soda-can-blue", "stapler", "marker-red", "marker-blue", "eraser-cube", "rubiks-cube",
             "mouse", "tape-dispenser", "paperclips")
CATALOGUE = {o.id: o for o in load_catalogue()}
DEMO_SPOTS = [(-0.36, -0.05), (-0.26, -0.05), (-0.16, -0.05), (-0.36, -0.2), (-0.26, -0.2)]


def _reachable(o, prof, x, y) -> bool:
    g = grasp_for(o, prof)
    return any(reaches(a, prof, x, y, g.tcp_height) for a in prof.arms)


def _spot(o, placed, prof, rng, xlim=(-0.75, 0.75), ylim=(-0.4, 0.4), tries=400):
    """A random spot for ``o`` that the arm reaches, clear of ``placed`` with finger room."""
    for _ in range(tries):
        x, y = rng.uniform(*xlim), rng.uniform(*ylim)
        c = o.moved(float(x), float(y))
        if not DESK.contains(c.x, c.y, c.w, c.d) or not _reachable(o, prof, c.x, c.y):
            continue
        if any(overlap_area(c, p) > 0 or math.dist((c.x, c.y), (p.x, p.y)) < 0.1 for p in placed):
            continue
        if finger_blockers(c, (c.x, c.y), placed, prof) or any(finger_blockers(p, (p.x, p.y), [c], prof)
                                                                for p in placed):
            continue
        return c
    return None


#: the friction coefficients drawn for the randomised picks
FRICTION = (0.1, 1.2)


def _with_friction(o, f: float):
    return replace(o, extra={**o.extra, "friction": f})


def false_oks(plan, r) -> list[str]:
    """Steps reported ``ok`` whose object fails the final 3-D check (SimResult.object_problems) although no later
    step moved it, knocked it or touched it: a step outcome that lied."""
    out = []
    for i, st in enumerate(r.step_outcomes):
        if st.outcome != "ok" or not r.object_problems.get(st.object):
            continue
        later = r.step_outcomes[i + 1:]
        if any(x.object == st.object or st.object in x.moved_neighbours or f"{st.object} touched" in x.detail
               for x in later):
            continue
        out.append(f"step {st.step} {st.object}: " + "; ".join(t for _, t in r.object_problems[st.object]))
    return out


def pick_scene(seed: int, k: int = 4):
    """One randomised k-pick trial: (plan, friction, masses) or None when no layout was found."""
    prof = robot_profile("panda", DESK)
    cat = {o.id: o for o in load_catalogue()}
    rng = np.random.default_rng(seed)
    for _ in range(20):
        names = rng.choice(GRASPABLE, k, replace=False)
        objs = []
        for i, n in enumerate(names):
            c = _spot(instance(cat[n], f"o{i}", x=0.0, y=0.0), objs, prof, rng)
            if c is None:
                break
            objs.append(c)
        if len(objs) < k:
            continue
        goal = []
        for o in objs:
            for _ in range(100):
                a = rng.uniform(-math.pi, math.pi)
                g = o.moved(o.x + 0.2 * math.cos(a), o.y + 0.2 * math.sin(a))
                others = [p for p in goal] + [p for p in objs if p.id != o.id and p.id not in {q.id for q in goal}]
                if (DESK.contains(g.x, g.y, g.w, g.d) and _reachable(o, prof, g.x, g.y)
                        and all(overlap_area(g, p) == 0 and math.dist((g.x, g.y), (p.x, p.y)) >= 0.1 for p in others)):
                    goal.append(g)
                    break
            else:
                break
        if len(goal) < k:
            continue
        # each object's friction (its material against pads and desk) is drawn and known to the planner, which
        # sizes the squeeze to it (profiles.grasp_for) or refuses a grasp the hand cannot hold
        friction = {o.id: float(rng.uniform(*FRICTION)) for o in objs}
        objs = [_with_friction(o, friction[o.id]) for o in objs]
        goal = [_with_friction(o, friction[o.id]) for o in goal]
        cur = Scene(scene=f"picks-{seed}", desk=DESK, objects=tuple(objs))
        try:
            plan = make_plan(cur, cur.with_objects(goal), robot=prof)
        except PlanError:
            continue
        masses = {o.id: float((o.mass or 0.1) * rng.uniform(0.7, 1.3)) for o in objs}
        return plan, friction, masses
    return None


class Chain:
    """A real Panda's forward kinematics (``panda_link0`` to ``panda_hand_tcp``) and position and velocity limits:
    franka_description's own, read from a checkout or a bare git directory of it (``robots/fer/kinematics.yaml``,
    ``robots/fer/joint_limits.yaml``, ``end_effectors/franka_hand/franka_hand_arguments.xacro``), else (``source``
    ``None``) deskorg.robot.franka's transcription of them."""

    def __init__(self, source: str | None = None):
        from deskorg.robot import franka

        self.source = source
        self.accel, self.jerk = franka.ACCELERATION, franka.JERK  # libfranka's, not in franka_description
        if source is None:
            self.fk, self.lower, self.upper, self.velocity = franka.fk, franka.LOWER, franka.UPPER, franka.VELOCITY
            return
        import yaml

        kin = yaml.safe_load(self._read("robots/fer/kinematics.yaml"))
        lim = yaml.safe_load(self._read("robots/fer/joint_limits.yaml"))
        xacro = self._read("end_effectors/franka_hand/franka_hand_arguments.xacro")
        self.lower = np.array([float(lim[f"joint{i}"]["limit"]["lower"]) for i in range(1, 8)])
        self.upper = np.array([float(lim[f"joint{i}"]["limit"]["upper"]) for i in range(1, 8)])
        self.velocity = np.array([float(lim[f"joint{i}"]["limit"]["velocity"]) for i in range(1, 8)])
        joints = [_origin([k[f] for f in ("x", "y", "z")], [k[f] for f in ("roll", "pitch", "yaw")])
                  for k in (kin[f"joint{i}"]["kinematic"] for i in range(1, 9))]
        hand = _origin(_xacro_arg(xacro, "xyz_ee"), _xacro_arg(xacro, "rpy_ee"))
        tcp = _origin(_xacro_arg(xacro, "tcp_xyz"), _xacro_arg(xacro, "tcp_rpy"))

        def fk(q):
            t = np.eye(4)
            for qi, origin in zip(np.asarray(q, dtype=float), joints[:7]):
                t = t @ origin @ _origin((0, 0, 0), (0, 0, float(qi)))
            return t @ joints[7] @ hand @ tcp

        self.fk = fk

    def _read(self, path: str) -> str:
        root = Path(self.source)
        if (root / path).is_file():
            return (root / path).read_text()
        import subprocess

        return subprocess.run(["git", "--git-dir", str(root), "show", f"HEAD:{path}"], check=True,
                              capture_output=True, text=True).stdout


def _origin(xyz, rpy) -> np.ndarray:
    """A URDF ``<origin xyz rpy>`` as a 4x4 transform (fixed-axis roll, pitch, yaw: R = Rz Ry Rx)."""
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    t = np.eye(4)
    t[:3, :3] = [[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                 [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                 [-sp, cp * sr, cp * cr]]
    t[:3, 3] = [float(v) for v in xyz]
    return t


def _xacro_arg(text: str, name: str) -> list[float]:
    """The default of xacro argument ``name`` (three numbers; ``${...}`` of numbers and ``pi`` evaluated)."""
    import re

    m = re.search(rf'<xacro:arg\s+name="{name}"\s+default=\s*"([^"]*)"', text)
    if m is None:
        raise ValueError(f"franka_description: no xacro:arg {name}")
    out = []
    for tok in m.group(1).split():
        expr = tok[2:-1] if tok.startswith("${") and tok.endswith("}") else tok
        if not re.fullmatch(r"[0-9.eE+\-*/() ]*(pi)?[0-9.eE+\-*/() ]*", expr):
            raise ValueError(f"franka_description: xacro:arg {name}: cannot read {tok!r}")
        out.append(float(eval(expr, {"__builtins__": {}}, {"pi": math.pi})))  # noqa: S307 (digits and pi only)
    return out


def _pose_matrix(rec) -> np.ndarray:
    """A plan file's pose record (``position``, ``orientation`` x, y, z, w) as a 4x4 transform."""
    x, y, z, w = rec["orientation"]
    t = np.eye(4)
    t[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                 [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                 [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    t[:3, 3] = rec["position"]
    return t


def _off_line(pts: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """How far (m) ``pts`` stray from the straight move ``a``-``b`` as the planner bounds it (deskorg.robot.ik's
    stray): a vertical move's in full; any other's sideways, in the plane (its sag at the carry height is bounded
    apart, by what the carry margin absorbs)."""
    d = b - a
    if float(np.hypot(*d[:2])) < 1e-3:
        u = np.clip((pts - a) @ d / max(float(d @ d), 1e-12), 0.0, 1.0)
        return float(np.max(np.linalg.norm(pts - (a + u[:, None] * d), axis=1)))
    h = d[:2] / float(np.hypot(*d[:2]))
    return float(np.max(np.abs(h[0] * (pts[:, 1] - a[1]) - h[1] * (pts[:, 0] - a[0]))))


def _planar(x: float, y: float, yaw: float) -> np.ndarray:
    t = np.eye(4)
    t[:2, :2] = [[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]]
    t[:2, 3] = [x, y]
    return t


def replay_export(data: dict, chain: "Chain") -> dict:
    """A plan file with motion (``simulate-robot --trajectories``, desk frame) replayed as a real consumer would, from
    the file alone: each arm stands where the file says (a fixed arm at its ``base_pose``; a mobile base's arm at the
    ``tf_tree``'s mount on ``base_link``, which starts where the tree puts it and goes where each ``base`` segment's last
    point takes it), and ``chain`` (franka_description's kinematics) says where the last point of each straight tool
    move puts ``panda_hand_tcp``.  Per step in order, every ``joint`` and ``linear`` segment: the worst distance (mm)
    and angle (deg) of a straight move's end from its ``target_tcp``; per exported point, the largest share of the
    position, velocity, acceleration and jerk limits (jerk between consecutive points) and how many points are
    outside them."""
    if data.get("frame") != "desk":
        raise ValueError("replay_export reads a plan file written in the desk frame (no --desk-pose)")
    robot = data["robot"]
    tree = {(e["parent"], e["child"]): e["pose"] for e in data.get("tf_tree") or []}
    arm_frame = {a["name"]: a["frame_id"] for a in robot["arms"]}
    if robot.get("base"):
        bl = robot["base"]["frame_id"]
        base = _pose_matrix(tree[("desk", bl)])
        mount = {a: _pose_matrix(tree[(bl, f)]) for a, f in arm_frame.items()}
    else:
        fixed = {a["name"]: _pose_matrix(a["base_pose"]) for a in robot["arms"]}
    out = {"linear": 0, "pos_mm": 0.0, "ang_deg": 0.0, "points": 0, "outside": 0, "share": [0.0, 0.0, 0.0, 0.0],
           "line_mm": 0.0}
    span = chain.upper - chain.lower
    for st in data["steps"]:
        for sg in st.get("motion", {}).get("segments", []):
            if sg["type"] == "base":
                base = _planar(*sg["base_points"][-1]["pose"])
                continue
            if sg["type"] not in ("joint", "linear"):
                continue
            q = np.array([p["positions"] for p in sg["points"]])
            v = np.array([p["velocities"] for p in sg["points"]])
            a = np.array([p["accelerations"] for p in sg["points"]])
            t = np.array([p["time_from_start"] for p in sg["points"]])
            j = np.diff(a, axis=0) / np.diff(t)[:, None] if len(t) > 1 else np.zeros((1, 7))
            # position: how far inside (0 at the middle of the range, 1 at a limit)
            shares = [np.max(np.abs(q - (chain.upper + chain.lower) / 2) / (span / 2)),
                      np.max(np.abs(v) / chain.velocity), np.max(np.abs(a) / chain.accel),
                      np.max(np.abs(j) / chain.jerk)]
            out["share"] = [max(x, float(y)) for x, y in zip(out["share"], shares)]
            out["points"] += len(q)
            bad = (np.any(q < chain.lower - 1e-9, axis=1) | np.any(q > chain.upper + 1e-9, axis=1)
                   | np.any(np.abs(v) > chain.velocity, axis=1) | np.any(np.abs(a) > chain.accel, axis=1))
            out["outside"] += int(np.sum(bad)) + int(np.sum(np.any(np.abs(j) > chain.jerk, axis=1)))
            if sg["type"] == "linear":
                arm = base @ mount[sg["arm"]] if robot.get("base") else fixed[sg["arm"]]
                got = arm @ chain.fk(q[-1])
                want = _pose_matrix(sg["target_tcp"])
                out["linear"] += 1
                out["pos_mm"] = max(out["pos_mm"], 1e3 * float(np.linalg.norm(got[:3, 3] - want[:3, 3])))
                # a straight move is one: every exported point's TCP near the line from where it starts to its target
                tcp = np.array([(arm @ chain.fk(qi))[:3, 3] for qi in q])
                out["line_mm"] = max(out["line_mm"], 1e3 * _off_line(tcp, tcp[0], want[:3, 3]))
                c = (np.trace(want[:3, :3].T @ got[:3, :3]) - 1) / 2
                out["ang_deg"] = max(out["ang_deg"], math.degrees(math.acos(max(-1.0, min(1.0, c)))))
    return out


#: the kinematics the export is replayed on (main sets it from --franka-description before the workers fork)
CHAIN: Chain | None = None


def export_check(plan, r, robot=None) -> dict:
    """The simulated run's motion as ``simulate-robot --trajectories`` exports it, replayed on the real Panda
    (:func:`replay_export` with :data:`CHAIN`): every step of every profile, a mobile base where the file's drives
    take it.  ``robot``: the profile that ran it (default the plan's)."""
    from deskorg.robot.planfile import plan_to_dict
    from deskorg.robot.planner import with_verdicts

    robot = robot or plan.robot
    data = plan_to_dict(with_verdicts(replace(plan, robot=robot), robot), r.motions)
    return dict(replay_export(data, CHAIN or Chain()), profile=robot.name)


def _merge_exports(parts) -> dict:
    out = {"linear": 0, "pos_mm": 0.0, "ang_deg": 0.0, "points": 0, "outside": 0, "share": [0.0, 0.0, 0.0, 0.0],
           "line_mm": 0.0}
    for p in parts:
        for k in ("linear", "points", "outside"):
            out[k] += p[k]
        for k in ("pos_mm", "ang_deg", "line_mm"):
            out[k] = max(out[k], p[k])
        out["share"] = [max(x, y) for x, y in zip(out["share"], p["share"])]
    return out


def report_export(parts) -> None:
    """Per profile and in all: the exported motion replayed on the real Panda (:func:`replay_export`)."""
    source = "franka_description's own files at " + CHAIN.source if CHAIN is not None and CHAIN.source else \
        "deskorg.robot.franka's transcription of franka_description (--franka-description PATH reads its own files)"
    print(f"exported motion (every simulated step, every profile) replayed from the file alone on {source}:")
    for prof in sorted({p["profile"] for p in parts}):
        e = _merge_exports(p for p in parts if p["profile"] == prof)
        print(f"  {prof}: {e['linear']} straight tool moves, worst end {e['pos_mm']:.3f} mm / {e['ang_deg']:.3f} deg "
              f"from the planned pose, worst {e['line_mm']:.1f} mm off its line (sideways; a vertical move in full); "
              f"{e['points']} points, {e['outside']} outside the datasheet limits; largest "
              f"share of the position, velocity, acceleration, jerk limits " + " / ".join(f"{x:.2f}" for x in e["share"]))
    e = _merge_exports(parts)
    print(f"  all: {e['linear']} straight tool moves, worst end {e['pos_mm']:.3f} mm / {e['ang_deg']:.3f} deg (target "
          f"<= 1 mm, 1 deg), worst {e['line_mm']:.1f} mm off its line; {e['points']} points, {e['outside']} outside")
    TARGETS.check("exported motion: every straight move within 1 mm and 1 deg of its goal on the real Panda, every "
                  "point inside the datasheet limits",
                  e["linear"] > 0 and e["pos_mm"] <= 1.0 and e["ang_deg"] <= 1.0 and e["outside"] == 0,
                  f"{e['pos_mm']:.3f} mm, {e['ang_deg']:.3f} deg, {e['outside']}/{e['points']} outside")
    from deskorg.robot.ik import STRAY_LIMIT

    # the planner bounds a knot's sideways stray at STRAY_LIMIT; 1 mm more for the chords between knots and the
    # exported spline through them
    TARGETS.check(f"exported motion: every straight move's points within {STRAY_LIMIT * 1000 + 1:g} mm of its line on "
                  "the real Panda (what replaying the line sweeps is what was checked)",
                  e["line_mm"] <= STRAY_LIMIT * 1000 + 1.0, f"{e['line_mm']:.1f} mm")


def run_picks(seed: int):
    made = pick_scene(seed)
    if made is None:
        return None
    plan, friction, masses = made
    t = time.perf_counter()
    r = simulate_plan(plan, robot=plan.robot, friction=friction, masses=masses, pick_noise=0.003,
                      random_state=seed)
    base = plan.robot.arms[0].base
    out = []
    lies = {int(x.split()[1].rstrip(":")) for x in false_oks(plan, r)}
    for st, s in zip(r.step_outcomes, plan.steps):
        d = st.to_dict()
        d["false_ok"] = st.step in lies
        d["friction"] = friction[s.object]
        d["item"] = plan.current.object(s.object).extra.get("item")
        d["reach"] = max(math.hypot(s.pick.x - base.x, s.pick.y - base.y), math.hypot(s.place.x - base.x,
                                                                                      s.place.y - base.y))
        out.append(d)
    return out, time.perf_counter() - t, len(plan.current.objects), export_check(plan, r)


def video_ratio() -> None:
    """``deskorg simulate-robot`` of a 2-step plan (two cans, ``--robot panda``) as a user runs it, whole processes,
    without and then with ``--video`` (480 x 320, 10 fps): wall and CPU seconds (the process and its children: the
    encoder), and the wall ratio against the issue's 3x."""
    import resource
    import subprocess
    import tempfile

    from deskorg.robot.planfile import write_plan

    cat = {o.id: o for o in load_catalogue()}
    a, b = instance(cat["soda-can-red"], "a", x=0.1, y=0.0), instance(cat["soda-can-blue"], "b", x=0.2, y=-0.1)
    cur = Scene(scene="video", desk=DESK, objects=(a, b))
    plan = make_plan(cur, cur.with_objects([a.moved(-0.1, 0.08), b.moved(-0.2, -0.05)]), robot=robot_profile("panda", DESK))
    out = {}
    with tempfile.TemporaryDirectory() as d:
        write_plan(plan, Path(d) / "plan.json")
        for name, extra in (("without", []), ("with", ["--video", str(Path(d) / "run.mp4")])):
            r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
            t = time.perf_counter()
            subprocess.run([sys.executable, "-m", "deskorg", "simulate-robot", str(Path(d) / "plan.json"), "--robot",
                            "panda", *extra], check=False, capture_output=True)
            r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
            out[name] = (time.perf_counter() - t, r1.ru_utime + r1.ru_stime - r0.ru_utime - r0.ru_stime)
        size = (Path(d) / "run.mp4").stat().st_size if (Path(d) / "run.mp4").exists() else 0
    ratio = out["with"][0] / out["without"][0]
    print(f"simulate-robot --video (a 2-step plan, 480 x 320 at 10 fps, {size / 1e6:.1f} MB): wall {out['with'][0]:.1f} s "
          f"against {out['without'][0]:.1f} s without = {ratio:.2f}x (target <= 3x); CPU {out['with'][1]:.1f} s against "
          f"{out['without'][1]:.1f} s = {out['with'][1] / max(out['without'][1], 1e-9):.2f}x; load {os.getloadavg()[0]:.1f}",
          flush=True)
    TARGETS.check("simulate-robot --video within 3x of the run without it (wall)", size > 0 and ratio <= 3.0,
                  f"{ratio:.2f}x")


def seven_objects(seeds) -> None:
    """Wall time of whole 7-object desks (7 moves each, randomised as the picks), one at a time in this process
    (MuJoCo steps on one core), against the issue's 30 s target."""
    walls, oks, sims, n_steps = [], 0, 0.0, 0
    load = os.getloadavg()[0]
    for seed in seeds:
        made = pick_scene(50_000 + seed, k=7)
        if made is None:
            continue
        plan, friction, masses = made
        t = time.perf_counter()
        r = simulate_plan(plan, robot=plan.robot, friction=friction, masses=masses, pick_noise=0.003,
                          random_state=seed)
        walls.append(time.perf_counter() - t)
        oks += sum(s.outcome == "ok" for s in r.step_outcomes)
        n_steps += len(r.step_outcomes)  # 7 moves, a crowded one as two (a push clear or a set-down beside)
        sims += r.sim_time
    if not walls:
        return
    w = statistics.median(walls)
    print(f"7-object desks: {len(walls)} desks, wall per desk median {w:.1f} s, max {max(walls):.1f} s "
          f"(target <= 30 s; median / target = {w / 30:.2f}); {sims / len(walls):.0f} simulated s per desk; "
          f"{oks}/{n_steps} steps ok; load average {load:.1f} -> {os.getloadavg()[0]:.1f}", flush=True)
    TARGETS.check("7-object desk wall per desk median <= 30 s", w <= 30, f"{w:.1f} s")


def _five_cans(cat, prof, rng, **spot) -> list | None:
    """Five soda cans (red and blue in turn) at free random spots, or ``None`` if they did not fit."""
    objs: list = []
    for i in range(5):
        item = cat["soda-can-red" if i % 2 == 0 else "soda-can-blue"]
        c = _spot(instance(item, f"can{i + 1}", x=0.0, y=0.0), objs, prof, rng, **spot)
        if c is None:
            return None
        objs.append(c)
    return objs


def demo_scene(seed: int):
    prof = robot_profile("panda", DESK)
    cat = {o.id: o for o in load_catalogue()}
    rng = np.random.default_rng(10_000 + seed)
    for _ in range(50):
        objs = _five_cans(cat, prof, rng, xlim=(0.05, 0.75))
        if objs is None:
            continue
        cur = annotate(Scene(scene="soda-cans", desk=DESK, objects=tuple(objs)))
        goal = annotate(cur.with_objects(o.moved(x, y) for o, (x, y) in zip(cur.objects, DEMO_SPOTS)))
        try:
            return make_plan(cur, goal, robot=prof)
        except PlanError:
            continue
    return None


def pair_scene(seed: int):
    """Five soda cans at random spots over the whole desk to random goals, planned for ``panda-pair``."""
    prof = robot_profile("panda-pair", DESK)
    cat = {o.id: o for o in load_catalogue()}
    rng = np.random.default_rng(20_000 + seed)
    for _ in range(50):
        objs = _five_cans(cat, prof, rng)
        goal: list = []
        for o in objs or ():
            g = _spot(o, goal, prof, rng)
            if g is None:
                break
            goal.append(g)
        if len(goal) < 5:
            continue
        cur = annotate(Scene(scene="soda-cans-pair", desk=DESK, objects=tuple(objs)))
        try:
            return make_plan(cur, annotate(cur.with_objects(goal)), robot=prof)
        except PlanError:
            continue
    return None


def _execute(plan):
    """(step outcomes, worst final error, all ok, wall seconds, relations match) of one simulated plan."""
    if plan is None:
        return None
    t = time.perf_counter()
    r = simulate_plan(plan, robot=plan.robot)
    lies = {int(x.split()[1].rstrip(":")) for x in false_oks(plan, r)}
    wall = time.perf_counter() - t
    return ([dict(s.to_dict(), false_ok=s.step in lies, kind=st.kind) for s, st in zip(r.step_outcomes, plan.steps)],
            max(r.errors.values()), r.ok, wall, r.relations_match, export_check(plan, r))


def run_pair(seed: int):
    out = _execute(pair_scene(seed))
    return None if out is None else out[:4] + out[5:]


def run_demo(seed: int):
    return _execute(demo_scene(seed))


def pct(xs, q):
    return float(np.percentile(np.asarray(xs), q)) if xs else float("nan")


def report_steps(steps: list[dict], label: str, check: bool = False) -> None:
    counts: dict[str, int] = {}
    for s in steps:
        counts[s["outcome"]] = counts.get(s["outcome"], 0) + 1
    n = len(steps)
    ok = counts.get("ok", 0)
    # held: picked, carried and set down without a > 5 mm slip in the hand
    grasped = sum(s["outcome"] not in ("missed", "dropped", "slipped", "unreachable", "blocked", "too_wide",
                                       "too_flat", "too_heavy") for s in steps)
    errs = [s["error_m"] for s in steps if s["error_m"] is not None]
    slips = [s["slip_m"] for s in steps if s["slip_m"] is not None]
    calm = sum(not s["knocked"] for s in steps)
    ik_fail = sum(s["ik_error_m"] > 0.001 and s["outcome"] != "unreachable" for s in steps)
    lies = sum(s.get("false_ok", False) for s in steps)
    plan_s = [s["plan_s"] for s in steps if s.get("plan_s") is not None]
    plan_cpu = [s["plan_cpu_s"] for s in steps if s.get("plan_cpu_s") is not None]
    print(f"{label}: {n} picks; outcomes " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())))
    print(f"  grasp success {grasped}/{n} = {100 * grasped / max(n, 1):.1f}% (target >= 95%); all ok {ok}/{n}")
    print(f"  final error median {pct(errs, 50) * 1e3:.2f} mm (target <= 5), p95 {pct(errs, 95) * 1e3:.2f} mm "
          f"(target <= 20), max {max(errs, default=float('nan')) * 1e3:.2f} mm")
    print(f"  slip in hand median {pct(slips, 50) * 1e3:.2f} mm, p95 {pct(slips, 95) * 1e3:.2f} mm")
    print(f"  steps with no neighbour moved > 5 mm: {calm}/{n} = {100 * calm / max(n, 1):.1f}% (target >= 98%)")
    print(f"  steps marked feasible that failed IK (> 1 mm): {ik_fail} (target 0)")
    print(f"  steps reported ok that the final 3-D check fails: {lies} (target 0)")
    if plan_s:
        print(f"  motion planning per step (IK dry runs + collision checks): median {pct(plan_s, 50):.3f} s, "
              f"p95 {pct(plan_s, 95):.3f} s, max {max(plan_s):.3f} s (target: median <= 1 s); CPU median "
              f"{pct(plan_cpu, 50):.3f} s, p95 {pct(plan_cpu, 95):.3f} s (target: median <= 0.2 s)")
    blocked = [s for s in steps if s["outcome"] == "blocked"]
    if blocked:
        print(f"  blocked by the collision check: {len(blocked)}, e.g. {blocked[0]['detail'][:140]}")
    if "friction" in (steps[0] if steps else {}):
        for lo, hi in ((0.1, 0.3), (0.3, 0.6), (0.6, 1.2)):
            band = [s for s in steps if lo <= s["friction"] < hi or (hi == 1.2 and s["friction"] == hi)]
            g = sum(s["outcome"] not in ("missed", "dropped", "slipped") for s in band)
            print(f"  friction {lo}-{hi}: {len(band)} picks, held {g} ({100 * g / max(len(band), 1):.0f}%), "
                  f"ok {sum(s['outcome'] == 'ok' for s in band)}")
    if check:
        TARGETS.check(f"{label}: no step reported ok fails the final 3-D check", lies == 0, f"{lies}")
        if plan_s:
            TARGETS.check(f"{label}: motion planning median <= 1 s per step", pct(plan_s, 50) <= 1.0,
                          f"{pct(plan_s, 50):.3f} s")
            TARGETS.check(f"{label}: motion planning median <= 0.2 s CPU per step", pct(plan_cpu, 50) <= 0.2,
                          f"{pct(plan_cpu, 50):.3f} s")
        TARGETS.check(f"{label}: grasp success >= 95%", grasped >= 0.95 * n, f"{100 * grasped / max(n, 1):.1f}%")
        TARGETS.check(f"{label}: final error median <= 5 mm and p95 <= 20 mm",
                      pct(errs, 50) <= 0.005 and pct(errs, 95) <= 0.020,
                      f"{pct(errs, 50) * 1e3:.2f} / {pct(errs, 95) * 1e3:.2f} mm")
        TARGETS.check(f"{label}: no neighbour moved > 5 mm in >= 98% of steps", calm >= 0.98 * n,
                      f"{100 * calm / max(n, 1):.1f}%")
        TARGETS.check(f"{label}: no step marked feasible failed IK", ik_fail == 0, f"{ik_fail}")
    bad = [s for s in steps if s["outcome"] != "ok" and "item" in s]
    if bad:
        by: dict[str, list[str]] = {}
        for s in bad:
            by.setdefault(s["item"], []).append(f"{s['outcome']}@{s['reach']:.2f}m")
        print("  not ok, by item (outcome@farther end's distance from the base): "
              + "; ".join(f"{k}: {', '.join(v)}" for k, v in sorted(by.items())))


def _rotated(o, yaw: float):
    """``o`` (placed, a w x d box) turned by ``yaw`` about its centre: a polygon footprint."""
    c, s_ = math.cos(yaw), math.sin(yaw)
    pts = [(o.x + c * dx - s_ * dy, o.y + s_ * dx + c * dy)
           for dx, dy in ((-o.w / 2, -o.d / 2), (o.w / 2, -o.d / 2), (o.w / 2, o.d / 2), (-o.w / 2, o.d / 2))]
    return replace(o, polygon=tuple(pts))


HARD = ("crowded", "heavy", "in-cup", "stack", "rotated")


def hard_scene(seed: int):
    """One scene of the hard set: ``(kind, plan or None, masses, refusal)``; kinds cycle through :data:`HARD`:
    crowded rows (3 cm between centres, planned without the robot check), heavy objects (1-3 kg), things IN the pen
    cup (an eraser, a lying marker; no robot check), stacks (on a notebook) and boxes turned at random."""
    kind = HARD[seed % len(HARD)]
    cat = {o.id: o for o in load_catalogue()}
    prof = robot_profile("panda", DESK)
    rng = np.random.default_rng(30_000 + seed)
    x0, y0 = float(rng.uniform(-0.15, 0.15)), float(rng.uniform(-0.12, 0.0))
    masses: dict[str, float] = {}
    robot = None
    if kind == "crowded":
        item = str(rng.choice(["marker-red", "eraser-cube"]))
        gap = cat[item].d + 0.03 if item == "eraser-cube" else 0.03
        objs = [instance(cat[item], f"o{i}", x=x0 + 0.2, y=y0 + gap * i) for i in range(3)]
        goal = [o.moved(o.x - 0.35, o.y + float(rng.uniform(-0.01, 0.01))) for o in objs]
    elif kind == "heavy":
        item = str(rng.choice(["eraser-cube", "rubiks-cube", "stapler", "tape-dispenser"]))
        m = float(rng.uniform(1.0, 3.0))
        o = replace(instance(cat[item], "o0", x=x0, y=y0), mass=m)
        objs, goal, robot = [o], [o.moved(x0 - 0.2, y0 + 0.05)], prof
    elif kind == "in-cup":
        cup = instance(cat["pen-cup"], "cup", x=x0 - 0.15, y=y0)
        item = ("eraser-cube", "marker-red")[(seed // len(HARD)) % 2]
        o = instance(cat[item], "o0", x=x0 + 0.15, y=y0 + 0.05)
        objs, goal = [cup, o], [cup, o.moved(cup.x, cup.y)]
    elif kind == "stack":
        book = instance(cat["notebook"], "book", x=x0 - 0.15, y=y0)
        item = str(rng.choice(["eraser-cube", "sticky-notes", "rubiks-cube"]))
        o = instance(cat[item], "o0", x=x0 + 0.15, y=y0)
        objs, goal, robot = [book, o], [book, o.moved(book.x, book.y + 0.03)], prof
    else:
        # boxes the hand can hold (the 76 mm sticky notes cannot), turned at random, moved where the arm reaches
        item = str(rng.choice(["stapler", "rubiks-cube", "eraser-cube", "tape-dispenser"]))
        o = _rotated(instance(cat[item], "o0", x=x0, y=y0), float(rng.uniform(-math.pi / 2, math.pi / 2)))
        g = _rotated(instance(cat[item], "o0", x=x0 - 0.15, y=y0 + 0.05), float(rng.uniform(-math.pi / 2, math.pi / 2)))
        objs, goal, robot = [o], [g], prof
    cur = annotate(Scene(scene=f"hard-{kind}-{seed}", desk=DESK, objects=tuple(objs)))
    try:
        return kind, make_plan(cur, annotate(cur.with_objects(goal)), robot=robot), masses, None
    except PlanError as e:
        return kind, None, masses, str(e).splitlines()[0]


def run_hard(seed: int):
    kind, plan, masses, refused = hard_scene(seed)
    if plan is None:
        return kind, [], [], refused, None
    prof = robot_profile("panda", DESK)
    r = simulate_plan(plan, robot=prof, masses=masses, random_state=seed)
    return kind, [s.to_dict() for s in r.step_outcomes], false_oks(plan, r), None, export_check(plan, r, prof)


def report_hard(results) -> int:
    """Per kind: outcomes, refusals, and the steps reported ok that the final 3-D check fails (the target: 0)."""
    lies = 0
    for kind in HARD:
        rs = [r for r in results if r[0] == kind]
        counts: dict[str, int] = {}
        for _, steps, _, _, _ in rs:
            for st in steps:
                counts[st["outcome"]] = counts.get(st["outcome"], 0) + 1
        refused = [r[3] for r in rs if r[3]]
        bad = [x for r in rs for x in r[2]]
        lies += len(bad)
        print(f"  {kind}: {len(rs)} scenes, {len(refused)} refused by the planner; step outcomes "
              + (", ".join(f"{k} {v}" for k, v in sorted(counts.items())) or "none")
              + f"; reported ok but failing the 3-D check: {len(bad)}" + (f" ({'; '.join(bad[:3])})" if bad else ""))
        if refused:
            print(f"    e.g. refused: {refused[0][:160]}")
    return lies


def ik_timing() -> None:
    """IK per control tick against one forward kinematics pass of the same model."""
    import mink

    from deskorg.robot import ik as arm
    from deskorg.robot.poses import Pose
    from deskorg.robot.profiles import Arm

    mujoco = import_mujoco()
    ik = arm.ArmIK(mujoco, mink, Arm("p", "p", Pose(0, 0, 0, 0)))
    rng = np.random.default_rng(0)
    for _ in range(20):
        r, b = rng.uniform(0.32, 0.72), rng.uniform(-1.5, 1.5)
        t = arm.tool_target(mink, r * math.cos(b), r * math.sin(b), rng.uniform(0.05, 0.3), b + math.pi / 2)
        start = ik.tcp()
        for i in range(1, 51):
            ik.solve(start.interpolate(t, i / 50))
    data = mujoco.MjData(ik.model)
    t0 = time.perf_counter()
    for _ in range(2000):
        mujoco.mj_forward(ik.model, data)
    fwd = (time.perf_counter() - t0) / 2000
    ms = np.asarray(ik.times[50:]) * 1e3
    print(f"IK per control tick ({arm.IK_ITERS} mink iterations): median {np.median(ms):.3f} ms, "
          f"p95 {np.percentile(ms, 95):.3f} ms, max {ms.max():.3f} ms (target <= 5 ms per waypoint); "
          f"mj_forward {fwd * 1e3:.3f} ms; ratio {np.median(ms) / (fwd * 1e3):.1f}x")
    TARGETS.check("IK per control tick median <= 5 ms", np.median(ms) <= 5, f"{np.median(ms):.3f} ms")


def route_scene(seed: int):
    """A can picked and placed on an arc around the Panda's base, a 70 cm pole (a desk lamp's) on the arc midway:
    the straight carry runs through the pole, and over it no top-down hand reaches.  Radius U(0.45, 0.55) m, the
    pole 30-50 degrees to either side of the base's forward axis,
    the two ends 45-60 degrees apart, the pole's 6 cm square halfway between the chord's middle and the arc
    (+- 1 cm)."""
    prof = robot_profile("panda", DESK)
    base = prof.arms[0].base
    rng = np.random.default_rng(30_000 + seed)
    cat = {o.id: o for o in load_catalogue()}
    for _ in range(50):
        # the pole 30-50 degrees off the base's forward axis: the arm starts in its ready pose on that axis
        r, mid, gap = rng.uniform(0.45, 0.55), 90 + rng.choice([-1, 1]) * rng.uniform(30, 50), rng.uniform(45, 60)

        def at(deg, rad=r):
            return base.x + rad * math.cos(math.radians(deg)), base.y + rad * math.sin(math.radians(deg))

        a, b = at(mid - gap / 2), at(mid + gap / 2)
        px, py = at(mid, r * (1 + math.cos(math.radians(gap / 2))) / 2 + rng.uniform(-0.01, 0.01))
        can = instance(cat["soda-can-red"], "can", x=a[0], y=a[1])
        pole = DeskObject(id="pole", name="desk lamp pole", shape="cube", x=px, y=py, w=0.06, d=0.06, h=0.70,
                          mass=1.5)
        cur = Scene(scene=f"route-{seed}", desk=DESK, objects=(can, pole))
        try:
            return make_plan(cur, cur.with_objects([can.moved(*b), pole]), robot=prof)
        except PlanError:
            continue
    return None


def run_route(args):
    """One route scene simulated with routing on (or off: the straight-only baseline); its step's outcome."""
    from deskorg.robot import steps

    seed, route = args
    plan = route_scene(seed)
    if plan is None:
        return None
    steps.ROUTE = route
    try:
        r = simulate_plan(plan, robot=plan.robot)
    finally:
        steps.ROUTE = True
    return dict(r.step_outcomes[0].to_dict(), export=export_check(plan, r))


def report_route(routed: list[dict], straight: list[dict]) -> None:
    n = len(routed)
    ok = sum(s["outcome"] == "ok" for s in routed)
    # refused going down beside the pole (the forearm over it): no route across changes that
    down = sum(s["outcome"] == "blocked" and not any(f"on the {m}," in s["detail"] for m in ("transit", "carry"))
               for s in routed)
    base = sum(s["outcome"] == "ok" for s in straight)
    by = sorted({s["outcome"] for s in straight})
    ps = [s["plan_s"] for s in routed if s["plan_s"] is not None]
    print(f"route around a 70 cm pole between pick and place: {n} scenes; with joint-space routes {ok}/{n} ok "
          f"({sum(bool(s['routed']) for s in routed)} routed); baseline with straight moves only (no detour, no "
          f"joint-space route) {base}/{len(straight)} ok ({', '.join(by)}); motion planning per routed step median "
          f"{pct(ps, 50):.3f} s, max {max(ps, default=float('nan')):.3f} s; load {os.getloadavg()[0]:.1f}")
    bad = [s for s in routed if s["outcome"] != "ok"]
    if bad:
        print(f"  not ok: {len(bad)}, {down} of them refused going down beside the pole; e.g. {bad[0]['outcome']}: "
              f"{bad[0]['detail'][:160]}")
    TARGETS.check("route-around: every pole scene not refused going down beside the pole is ok", ok == n - down,
                  f"{ok}/{n - down}")
    # the case tests routing only where the straight carry cannot pass: a "straight" carry that bowed round the
    # pole (SE3 screw interpolation, up to 0.2 m off its line) once made the baseline ok
    TARGETS.check("route-around: the straight-only baseline is never ok (the pole stands in the straight way)",
                  base == 0, f"{base}/{len(straight)}")


def compare_ompl(seeds) -> None:
    """Our RRT-Connect against OMPL's (``ompl`` from PyPI, when installed) on the same routing problems (every
    joint-space route the executor asked for in the route scenes, captured), the same collision check, in CPU
    seconds, at equal settings: both searching with edges checked every motion.COARSE rad and the route then
    checked every motion.RESOLUTION rad (searched again at RESOLUTION when that fails: what plan_route does), and
    both searching at RESOLUTION throughout.  Collision checks and waypoints after shortcutting / simplifying."""
    try:
        from ompl import util as ou
    except ImportError:
        print("ompl comparison: skipped (pip install ompl to run it)")
        return
    from deskorg.robot import controller, motion, steps

    problems = []
    real = motion.plan_route

    def capture(q0, q1, hit, **kw):
        problems.append((np.array(q0), np.array(q1), hit, kw["low"], kw["high"]))
        return real(q0, q1, hit, **kw)

    steps.plan_route = controller.plan_route = capture
    try:
        for seed in seeds:
            plan = route_scene(seed)
            if plan is not None:
                simulate_plan(plan, robot=plan.robot)
    finally:
        steps.plan_route = controller.plan_route = real
    if not problems:
        print("ompl comparison: no routed carry to compare")
        return
    ou.setLogLevel(ou.LOG_ERROR) if hasattr(ou, "setLogLevel") else None

    def fine_ok(way, hit):
        return way is not None and all(motion.edge_hit(hit, p, q, motion.RESOLUTION) is None
                                       for p, q in zip(way, way[1:]))

    def ours(q0, q1, hit, lo, hi, coarse):
        try:
            return motion.plan_route(q0, q1, hit, low=lo, high=hi, seed=1, coarse=coarse, planner="ours")
        except motion.NoRoute:
            return None

    def theirs(q0, q1, hit, lo, hi, coarse):
        # OMPL as plan_route runs it (motion._ompl_search: RRTConnect, an exact solution only, simplified)
        way = motion._ompl_search(q0, q1, hit, lo, hi, 1, motion.TIME_LIMIT, coarse)
        if coarse > motion.RESOLUTION and not fine_ok(way, hit):
            way = motion._ompl_search(q0, q1, hit, lo, hi, 1, motion.TIME_LIMIT, motion.RESOLUTION)
        return way

    rows = {}
    for label, fn, coarse in (("ours, coarse 0.05 + fine 0.015", ours, motion.COARSE),
                              ("OMPL, coarse 0.05 + fine 0.015", theirs, motion.COARSE),
                              ("ours, 0.015 throughout", ours, motion.RESOLUTION),
                              ("OMPL, 0.015 throughout", theirs, motion.RESOLUTION)):
        cpu, checks, points, solved = [], [], [], 0
        for q0, q1, hit, lo, hi in problems:
            calls = [0]

            def counted(q, hit=hit):
                calls[0] += 1
                return hit(q)

            c = time.process_time()
            way = fn(q0, q1, counted, lo, hi, coarse)
            cpu.append(time.process_time() - c)
            checks.append(calls[0])
            if way is not None and fine_ok(way, hit):
                solved += 1
                points.append(len(way))
        rows[label] = (sum(cpu), pct(cpu, 50), pct(checks, 50), pct(points, 50), solved)
    print(f"route search on the same {len(problems)} problems (the same collision check, CPU seconds, every route "
          f"found checked every {motion.RESOLUTION} rad):")
    for label, (total, med, chk, pts, solved) in rows.items():
        print(f"  {label:<32} total {total:.3f} s, median {med:.4f} s, {chk:.0f} checks, {pts:.0f} waypoints, "
              f"{solved}/{len(problems)} solved")


def ideal_backend(quick: bool, rng) -> None:
    from deskorg.datasets.study import load_study

    print("ideal backend: planning latency per scene (median), ratio = plan / annotate")
    for k in (5, 7, 10):
        goals = simulate_study(participants=1, scenes=3 if quick else 10, objects=k, seed=k)
        t_plan, t_ann = [], []
        for g in goals:
            cur = messy_start(g, rng)
            if cur is None:
                continue
            t = time.perf_counter()
            try:
                make_plan(cur, g)
            except PlanError:
                continue
            t_plan.append(time.perf_counter() - t)
            t = time.perf_counter()
            annotate(g)
            t_ann.append(time.perf_counter() - t)
        if t_plan:
            mp, ma = statistics.median(t_plan), statistics.median(t_ann)
            print(f"  K={k:2d}: plan {mp * 1e3:7.1f} ms, annotate {ma * 1e3:6.2f} ms, ratio {mp / ma:6.1f}x")
    study = load_study()[:: (45 if quick else 15)]
    ok = n = 0
    sim_s = wall_s = 0.0
    for goal in study:
        cur = messy_start(goal, rng)
        if cur is None:
            continue
        plan = make_plan(cur, goal)
        t = time.perf_counter()
        r = simulate_plan(plan)
        wall_s += time.perf_counter() - t
        sim_s += r.sim_time
        n += 1
        ok += r.ok
    print(f"  ideal gripper on study scenes: {ok}/{n} ok, {sim_s / wall_s:.1f} simulated s per wall s")


def coverage(n_desks: int, rng) -> None:
    """How many steps of organised study desks (the bundled study's scenes, 1.6 x 0.9 m, from random messy
    starts) a robot can execute, by the planner's verdict per step (reach, grasp, finger clearance), for one
    Panda and for ``panda-pair``; the issue's target is >= 95% with panda-pair.  Planning only, no physics."""
    from deskorg.datasets import load_study
    from deskorg.robot.planner import Planner, _Run

    if n_desks <= 0:
        return
    study = load_study()
    desks = study[:: max(1, len(study) // n_desks)][:n_desks]
    starts = [(g, messy_start(g, rng)) for g in desks]
    shares = {}
    for name in ("panda", "panda-pair", "panda-mobile"):
        prof = robot_profile(name, DESK)
        total = ok = handovers = both = 0
        why: dict[str, int] = {}
        pushed: dict[str, int] = {}
        t = time.perf_counter()
        for goal, cur in starts:
            if cur is None:
                continue
            run = _Run(Planner(robot=prof), cur, goal, ("current", "goal"))
            to_move = len(run.pending)
            try:
                steps = run.steps()
            except PlanError:
                # a desk with no plan: each of its moves counts as a step not executed
                why["no plan (ordering or buffer)"] = why.get("no plan (ordering or buffer)", 0) + to_move
                total += to_move
                continue
            for i, st in enumerate(steps):
                legs = run.legs(i, st)
                total += 1
                feasible = all(x.check.feasible for x in legs)
                ok += feasible
                handovers += any(x.kind == "handover" for x in legs)
                if feasible and any(x.push for x in legs):
                    how = ("push" if len(legs) == 1 else "push clear, then pick" if legs[0].push
                           else "set down beside, then push in")
                    pushed[how] = pushed.get(how, 0) + 1
                o = run.history[i][st.object]
                both += bool(handover_arms(prof, o, st)) or all(x.check.reachable for x in legs)
                for r in dict.fromkeys(r for x in legs for r in x.check.reasons()):
                    key = "writing tool IN a cup" if r.startswith("writing tool IN") else r.split(":")[0]
                    why[key] = why.get(key, 0) + 1
        share = ok / max(total, 1)
        shares[name] = share
        print(f"coverage, {name}: {ok}/{total} steps of {len(starts)} study desks executable = {100 * share:.1f}% ({handovers} by a hand-over); "
              "not: " + ", ".join(f"{k} {v}" for k, v in sorted(why.items(), key=lambda kv: -kv[1])[:6])
              + f" ({time.perf_counter() - t:.0f} s)", flush=True)
        if pushed:
            print(f"  of which by pushes (deskorg.robot.push), {name}: "
                  + ", ".join(f"{k} {v}" for k, v in sorted(pushed.items(), key=lambda kv: -kv[1])), flush=True)
        if name == "panda-pair":
            print(f"  reach ceiling, {name}: {both}/{total} steps = {100 * both / max(total, 1):.1f}% have a pick some arm "
                  f"reaches and a place some arm reaches (what hand-overs can make of them at best); "
                  f"{100 * reach_area(prof):.1f}% of the desk's area is within some arm's reach", flush=True)
    best = max(shares, key=shares.get)
    TARGETS.check("study desks: >= 95% of steps executable by one robot", shares[best] >= 0.95,
                  f"{100 * shares[best]:.1f}% ({best})")
    best = best_mounts(robot_profile("panda-pair", DESK))
    print(f"  no two mounts do much better: of every pair of base spots on a 5 cm grid along the line "
          f"{MOUNT_OFFSET:.2f} m beyond the desk's edges, the best reaches {100 * best[0]:.1f}% of its area "
          f"(bases at {best[1][0]:+.2f}, {best[1][1]:+.2f} and {best[2][0]:+.2f}, {best[2][1]:+.2f})", flush=True)


def upright_plans(n_desks: int, rng, most: int):
    """The coverage's steps that stand a writing tool upright IN a cup (the same study desks and messy starts), each
    as a one-step plan on the desk as the planner has it just before that step (the steps before it may include
    refused ones, which a plan of the whole desk could not simulate): ``(scene, plan)`` for at most ``most`` of
    those the planner calls feasible whose cup holds nothing yet (the simulator builds a cup holding something at
    the start as a solid), and how many it refused."""
    from deskorg.core.annotation import is_in
    from deskorg.datasets import load_study
    from deskorg.robot.planner import Plan, Planner, _Run

    study = load_study()
    desks = study[:: max(1, len(study) // n_desks)][:n_desks]
    prof = robot_profile("panda-mobile", DESK)
    out, refused = [], 0
    for goal in desks:
        cur = messy_start(goal, rng)
        if cur is None:
            continue
        run = _Run(Planner(robot=prof), cur, goal, ("current", "goal"))
        try:
            steps = run.steps()
        except PlanError:
            continue
        for k, st in enumerate(steps):
            leg = run.legs(k, st)[0]
            if leg.grasp_kind != "upright":
                continue
            before = run.history[k]
            cup = run.inside[st.object][0]
            if not leg.check.feasible:
                refused += 1
            elif not any(is_in(v, before[cup]) for kk, v in before.items() if kk != cup) and len(out) < most:
                out.append((goal.scene, Plan(cur.with_objects(list(before.values())), goal, (replace(leg, base=None),),
                                             robot=prof)))
    return out, refused


def run_upright(item):
    scene, plan = item
    r = simulate_plan(plan, robot=plan.robot)
    (st,) = r.step_outcomes
    return scene, st.outcome, st.detail, bool(false_oks(plan, r)), export_check(plan, r)


def report_upright(results, refused: int) -> None:
    ok = sum(o == "ok" for _, o, _, _, _ in results)
    lies = sum(f for _, _, _, f, _ in results)
    by = {}
    for _, o, _, _, _ in results:
        by[o] = by.get(o, 0) + 1
    print(f"writing tools stood upright IN a cup (panda-mobile, the coverage's desks, each step alone on the desk as "
          f"planned before it): {ok}/{len(results)} ok (" + ", ".join(f"{k} {v}" for k, v in sorted(by.items()))
          + f"); {refused} such steps refused by the planner", flush=True)
    for scene, o, detail, _, _ in results:
        if o != "ok":
            print(f"  {scene}: {o}: {detail[:160]}")
    TARGETS.check("upright steps: no step reported ok fails the final 3-D check", lies == 0, f"{lies}")


def mobile_plans(n_desks: int, n_steps: int, rng):
    """Plans of the coverage's study desks (the same goals and messy starts as :func:`coverage`) that ``panda-mobile``
    executes whole (every step feasible), then the same goals from further messy starts, until they hold
    ``n_steps`` steps; with the planner's CPU seconds per step of each.  A desk with a refused step cannot be
    simulated as a plan (its later steps assume that one done), so the sample is of wholly feasible desks."""
    from deskorg.datasets import load_study

    study = load_study()
    desks = study[:: max(1, len(study) // n_desks)][:n_desks]
    prof = robot_profile("panda-mobile", DESK)
    plans, cpu = [], []
    for _ in range(20):  # passes over the desks, each from new messy starts
        for goal in desks:
            cur = messy_start(goal, rng)
            if cur is None:
                continue
            t = time.process_time()
            try:
                plan = make_plan(cur, goal, robot=prof)
            except PlanError:
                continue
            cpu.append((time.process_time() - t) / max(1, len(plan.steps)))
            plans.append(plan)
            if sum(len(p.steps) for p in plans) >= n_steps:
                return plans, cpu
    return plans, cpu


def step_kind(st) -> str:
    """What a plan step does, for the report: ``push`` (deskorg.robot.push), ``stage`` (set down beside its place,
    or pushed clear, before the push or pick that finishes the move), ``pick-place``."""
    if st.push:
        return "push" if st.kind != "stage" else "push clear (stage)"
    return "set down beside (stage)" if st.kind == "stage" else "pick-place"


def report_mobile(results, cpu, seconds: float, wanted: int) -> None:
    steps = [s for r in results for s in r[0]]
    drives = sum(bool(s["drive"]) for s in steps)
    kinds: dict[str, list[int]] = {}
    for s in steps:
        k = kinds.setdefault(s["step_kind"], [0, 0, 0])
        k[0] += s["outcome"] == "ok"
        k[1] += s["outcome"] != "ok"
        k[2] += bool(s["false_ok"])

    print(f"panda-mobile on study desks it executes whole: {len(results)} desks, {len(steps)} steps "
          f"({drives} driving while holding); {sum(r[2] for r in results)}/{len(results)} desks ok end to end; "
          f"planner CPU per step median {pct(cpu, 50):.3f} s (target <= 0.2 s); {seconds:.0f} s in all")
    report_steps(steps, "  panda-mobile steps")
    print("  by step kind (ok / not ok / reported ok but failing the 3-D check): "
          + "; ".join(f"{k} {v[0]}/{v[1]}/{v[2]}" for k, v in sorted(kinds.items())))
    for s in steps:
        if s["outcome"] != "ok":
            print(f"  not ok: step {s['step']} {s['object']} ({s['step_kind']}): {s['detail'][:160]}")
    ok = sum(s["outcome"] == "ok" for s in steps)
    lies = sum(s["false_ok"] for s in steps)
    TARGETS.check("panda-mobile study desks: >= 95% of the simulated steps ok", ok >= 0.95 * len(steps),
                  f"{ok}/{len(steps)}")
    if wanted >= 100:  # the sample size (a --quick pass simulates a few)
        TARGETS.check("panda-mobile study desks: >= 100 steps simulated", len(steps) >= 100, f"{len(steps)}")
    TARGETS.check("panda-mobile study desks: no step reported ok fails the final 3-D check", lies == 0, f"{lies}")
    TARGETS.check("panda-mobile: planning <= 0.2 s CPU per step (median)", pct(cpu, 50) <= 0.2, f"{pct(cpu, 50):.3f} s")


def run_mobile(plan):
    out = _execute(plan)
    if out is None:
        return None
    # which steps drove while holding (the plan's two base poses differ)
    for s, st in zip(out[0], plan.steps):
        s["drive"] = st.base is not None and st.base[0] != st.base[1] and not st.push
        s["step_kind"] = step_kind(st)
    return out


def _grid(desk, step: float = 0.02):
    """Points on a ``step`` grid over the desk (centres of its cells)."""
    xs = np.arange(-desk.width / 2 + step / 2, desk.width / 2, step)
    ys = np.arange(-desk.depth / 2 + step / 2, desk.depth / 2, step)
    gx, gy = np.meshgrid(xs, ys)
    return np.c_[gx.ravel(), gy.ravel()]


def _in_reach(prof, base, pts) -> np.ndarray:
    r = np.hypot(pts[:, 0] - base[0], pts[:, 1] - base[1])
    return (r >= prof.min_reach) & (r <= prof.reach)


def reach_area(prof) -> float:
    """The share of the desk's area where some arm of ``prof`` reaches a top-down grasp on the desk (the profile's
    reach ring; neither arm within ``min_reach`` of the other's base)."""
    pts = _grid(DESK)
    ok = np.zeros(len(pts), bool)
    for a in prof.arms:
        mine = _in_reach(prof, (a.base.x, a.base.y), pts)
        for b in prof.arms:
            if b is not a:
                mine &= np.hypot(pts[:, 0] - b.base.x, pts[:, 1] - b.base.y) >= prof.min_reach
        ok |= mine
    return float(ok.mean())


def best_mounts(prof, step: float = 0.05):
    """``(share, base 1, base 2)``: the two base spots on a ``step`` grid along the line MOUNT_OFFSET beyond the desk's
    edges whose reach rings cover the most desk area (bases off the desk, as a desk's user needs its whole top)."""
    hw, hd = DESK.width / 2 + MOUNT_OFFSET, DESK.depth / 2 + MOUNT_OFFSET
    spots = [(x, y) for x in np.arange(-hw, hw + 1e-9, step) for y in (-hd, hd)]
    spots += [(x, y) for y in np.arange(-hd + step, hd - 1e-9, step) for x in (-hw, hw)]
    pts = _grid(DESK)
    reach = [_in_reach(prof, s, pts) for s in spots]
    best = (0.0, spots[0], spots[0])
    for i in range(len(spots)):
        for j in range(i + 1, len(spots)):
            share = float((reach[i] | reach[j]).mean())
            if share > best[0]:
                best = (share, spots[i], spots[j])
    return best


def lying(o):
    """``o`` as it lies on a desk: a writing tool the goal stands upright IN a cup (its footprint the catalogue's
    ``upright`` one) gets its catalogue item's lying footprint and height; anything else is as it is."""
    item = CATALOGUE.get(o.extra.get("item"))
    if not o.extra.get("writing") or item is None or max(o.w, o.d) >= 2 * min(o.w, o.d):
        return o
    return replace(o, w=item.w, d=item.d, h=item.h)


def messy_start(goal, rng):
    """The goal's objects at random, non-overlapping spots (rejection sampling), or None; writing tools lying
    (:func:`lying`: a pen does not stand on a desk by itself)."""
    objs = []
    hw, hd = goal.desk.width / 2, goal.desk.depth / 2
    for o in map(lying, goal.objects):
        for _ in range(2000):
            c = o.moved(rng.uniform(-hw + o.w / 2, hw - o.w / 2), rng.uniform(-hd + o.d / 2, hd - o.d / 2))
            if all(overlap_area(c, p) == 0 for p in objs):
                objs.append(c)
                break
        else:
            return None
    return goal.with_objects(objs)


def report_demo(demo: list, seconds: float) -> None:
    dsteps = [s for r in demo for s in r[0]]
    errs = [r[1] for r in demo]
    n_ok = sum(r[2] for r in demo)
    print(f"5-can demo: {n_ok}/{len(demo)} runs ok (every step ok, every can <= 2 cm, relations "
          f"{sum(r[4] for r in demo)}/{len(demo)} exact); worst can per run: median {pct(errs, 50) * 1e3:.2f} mm, "
          f"p95 {pct(errs, 95) * 1e3:.2f} mm, max {max(errs, default=float('nan')) * 1e3:.2f} mm; wall per run "
          f"median {statistics.median(r[3] for r in demo):.1f} s")
    report_steps(dsteps, "  demo steps")
    lies = sum(s["false_ok"] for s in dsteps)
    TARGETS.check("5-can demo: no step reported ok fails the final 3-D check", lies == 0, f"{lies}")
    print(f"  {seconds:.0f} s in all", flush=True)


def _count_from(low: int):
    """An argparse type: a whole number >= ``low`` (a negative count is refused, not silently run as none)."""

    def count(text: str) -> int:
        try:
            n = int(text)
        except ValueError:
            n = None
        if n is None or n < low:
            raise argparse.ArgumentTypeError(f"{text!r} is not a whole number >= {low}")
        return n

    return count


_count = _count_from(0)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--picks", type=_count, default=200, help="randomised picks (in scenes of 4)")
    ap.add_argument("--demos", type=_count, default=100, help="5-can demo runs from random starts")
    ap.add_argument("--workers", type=_count_from(1), default=2, help="processes")
    ap.add_argument("--desks", type=_count, default=5, help="7-object desks timed one at a time")
    ap.add_argument("--pair", type=_count, default=10, help="panda-pair runs of 5 cans")
    ap.add_argument("--skip-ideal", action="store_true", help="skip the ideal-backend section")
    ap.add_argument("--hard", type=_count, default=25, help="scenes of the hard set (cycling through its kinds)")
    ap.add_argument("--coverage", type=_count, default=90, help="organised study desks for the coverage count")
    ap.add_argument("--route", type=_count, default=10, help="scenes of the route-around case (a pole in the way)")
    ap.add_argument("--mobile", type=_count, default=100,
                    help="steps of study desks simulated with panda-mobile (whole desks, at least this many steps)")
    ap.add_argument("--compare-ompl", action="store_true", help="time OMPL's RRTConnect on the route problems too")
    ap.add_argument("--upright", type=_count, default=100,
                    help="at most this many of the coverage's writing-tool-into-a-cup steps simulated")
    ap.add_argument("--no-video", dest="video", action="store_false",
                    help="skip timing simulate-robot with and without --video")
    ap.add_argument("--franka-description", default=os.environ.get("DESKORG_FRANKA_DESCRIPTION"),
                    help="a franka_description checkout (or bare git directory): the exported motion is replayed on "
                         "its own kinematics and limits (default: $DESKORG_FRANKA_DESCRIPTION, else deskorg's "
                         "transcription)")
    args = quick_args(ap, "4 picks, 1 demo, 1 pair run, 1 desk, 5 hard scenes").parse_args(argv)
    global CHAIN
    CHAIN = Chain(args.franka_description)  # before the workers fork: they replay on it
    if args.quick:
        args.picks, args.demos, args.pair, args.desks, args.hard, args.coverage, args.route = 4, 1, 1, 1, 5, 10, 2
        args.mobile, args.upright = 5, 3
    coverage(args.coverage, np.random.default_rng(0))
    mplans, mcpu = mobile_plans(max(args.coverage, 1), args.mobile, np.random.default_rng(1)) if args.mobile > 0 \
        else ([], [])
    import_mujoco()
    ik_timing()
    t0 = time.perf_counter()
    steps, walls, n_scenes, exports = [], [], 0, []
    with Pool(args.workers) as pool:
        seed_iter = iter(range(10 * args.picks))
        while len(steps) < args.picks:
            batch = [next(seed_iter) for _ in range(max(1, min(args.workers * 2, (args.picks - len(steps) + 3) // 4)))]
            for res in pool.map(run_picks, batch):
                if res is None:
                    continue
                s, w, k, ex = res
                exports.append(ex)
                steps += s
                walls.append((w, k))
                n_scenes += 1
        if steps:
            report_steps(steps, f"randomised picks ({n_scenes} scenes of 4 objects, friction U{FRICTION})", check=True)
            print(f"  wall per 4-object scene: median {statistics.median(w for w, _ in walls):.1f} s "
                  f"({args.workers} workers on this machine); {time.perf_counter() - t0:.0f} s in all", flush=True)
        t0 = time.perf_counter()
        demo = [r for r in pool.map(run_demo, range(args.demos)) if r is not None]
        if demo:
            report_demo(demo, time.perf_counter() - t0)
        pair = [r for r in pool.map(run_pair, range(args.pair)) if r is not None]
        t0 = time.perf_counter()
        hard = pool.map(run_hard, range(args.hard))
        routed = [r for r in pool.map(run_route, [(i, True) for i in range(args.route)]) if r is not None]
        straight = [r for r in pool.map(run_route, [(i, False) for i in range(args.route)]) if r is not None]
        t_mobile = time.perf_counter()
        mobile = [r for r in pool.map(run_mobile, mplans) if r is not None]
        t_mobile = time.perf_counter() - t_mobile
        uplans, urefused = upright_plans(max(args.coverage, 1), np.random.default_rng(0), args.upright) \
            if args.upright > 0 else ([], 0)
        upright = pool.map(run_upright, uplans)
    if routed:
        report_route(routed, straight)
    exports += [r[5] for r in demo] + [r[4] for r in pair] + [r[5] for r in mobile] + [r[4] for r in upright]
    exports += [r[4] for r in hard if r[4] is not None] + [r["export"] for r in routed + straight]
    if exports:
        report_export(exports)
    if args.compare_ompl:
        compare_ompl(range(min(args.route, 5)))
    if hard:
        print(f"hard set: {len(hard)} scenes ({time.perf_counter() - t0:.0f} s)")
        lies = report_hard(hard)
        TARGETS.check("hard set: no step reported ok fails the final 3-D check", lies == 0, f"{lies}")
    if pair:
        psteps = [s for r in pair for s in r[0]]
        arms: dict[str, int] = {}
        for s in psteps:
            arms[s["arm"]] = arms.get(s["arm"], 0) + 1
        print(f"panda-pair, 5 cans from random spots to random goals over the whole desk: {sum(r[2] for r in pair)}/"
              f"{len(pair)} runs ok; steps per arm " + ", ".join(f"{k} {v}" for k, v in sorted(arms.items()))
              + f"; wall per run median {statistics.median(r[3] for r in pair):.1f} s")
        legs = [s for s in psteps if s["kind"] == "handover"]
        print(f"  hand-overs: {len(legs)} (set down on a spot for the other arm: {sum(s['outcome'] == 'ok' for s in legs)} "
              "ok)")
        report_steps(psteps, "  panda-pair steps")
    if mobile:
        report_mobile(mobile, mcpu, t_mobile, args.mobile)
    if upright:
        report_upright(upright, urefused)
    seven_objects(range(args.desks))
    if args.video:
        video_ratio()
    if not args.skip_ideal:
        ideal_backend(args.quick, np.random.default_rng(0))
    return TARGETS.exit_code()


if __name__ == "__main__":
    sys.exit(main())
