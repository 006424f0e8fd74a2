"""The mobile base (robot/mobile.py): stops clear of the desk, drives that stay clear and within the limits, stop
choice that reaches what it claims, and the planner's use of it."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from deskorg.core.domain import Desk, DeskObject, Scene
from deskorg.robot.mobile import (
    ARM_MOUNT,
    MobileBase,
    along,
    arm_pose,
    base_clear,
    base_for_arm,
    choose_stops,
    drive_path,
    drive_time,
    segment_fraction,
    segment_time,
    stops,
)
from deskorg.robot.planfile import plan_from_dict, plan_to_dict
from deskorg.robot.planner import PlanError, make_plan
from deskorg.robot.poses import wrap_angle
from deskorg.robot.profiles import MOUNT_OFFSET, reaches, robot_profile
from tests.helpers import ARM_MISSING, robot_arm

DESK = Desk(1.6, 0.9)
MB = MobileBase()


def _gap(base, desk):
    from deskorg.robot.mobile import _rect_gap, base_footprint

    return _rect_gap(base_footprint(base, MB), desk)


desks = st.builds(Desk, st.floats(0.6, 2.2), st.floats(0.5, 1.2))


@settings(max_examples=15, deadline=None)
@given(desks)
def test_every_stop_keeps_clear_of_the_desk_and_faces_it(desk):
    s = stops(desk, MB, MOUNT_OFFSET)
    assert len(s.bases) >= 4
    for b, (ax, ay), yaw in zip(s.bases, s.arm_xy, s.arm_yaw):
        assert _gap(b, desk) >= MB.desk_margin - 1e-9
        # the arm's base MOUNT_OFFSET beyond an edge (or a corner), the desk's centre ahead of it
        assert max(abs(ax) - desk.width / 2, abs(ay) - desk.depth / 2) == pytest.approx(MOUNT_OFFSET)
        assert abs(wrap_angle(math.atan2(-ay, -ax) - yaw)) < math.pi / 2
        a = arm_pose(b)
        assert (a.x, a.y) == pytest.approx((ax, ay))


@settings(max_examples=25, deadline=None)
@given(desks, st.integers(0, 10_000), st.integers(0, 10_000))
def test_a_drive_between_any_two_stops_stays_clear_all_the_way(desk, i, j):
    s = stops(desk, MB, MOUNT_OFFSET)
    a, b = s.bases[i % len(s.bases)], s.bases[j % len(s.bases)]
    path = drive_path(desk, MB, a, b, MOUNT_OFFSET)
    assert path[0] == a and path[-1] == b
    for p, q in zip(path, path[1:]):
        for u in np.linspace(0.0, 1.0, 25):
            assert _gap(along(p, q, float(u)), desk) >= MB.desk_margin - 1e-6
    # never longer than half the way round plus the turns
    arm_len = sum(math.dist((arm_pose(p).x, arm_pose(p).y), (arm_pose(q).x, arm_pose(q).y))
                  for p, q in zip(path, path[1:]))
    assert arm_len <= s.perimeter / 2 + 1e-6


def test_a_stop_on_a_corner_turns_before_it_drives():
    s = stops(DESK, MB, MOUNT_OFFSET)
    corner = next(b for b, (ax, ay) in zip(s.bases, s.arm_xy)
                  if abs(abs(ax) - DESK.width / 2 - MOUNT_OFFSET) < 1e-9
                  and abs(abs(ay) - DESK.depth / 2 - MOUNT_OFFSET) < 1e-9)
    mid = min(s.bases, key=lambda b: math.hypot(b.x, b.y + 1))  # the near edge's middle
    path = drive_path(DESK, MB, corner, mid, MOUNT_OFFSET)
    # first a turn on the spot (the arm point stays), then straight along the edge square to it
    assert (arm_pose(path[1]).x, arm_pose(path[1]).y) == pytest.approx((arm_pose(corner).x, arm_pose(corner).y))
    assert path[1].yaw == pytest.approx(mid.yaw)


@settings(max_examples=40, deadline=None)
@given(st.floats(0.0, 2.0), st.floats(-math.pi, math.pi))
def test_a_stretch_keeps_within_the_speed_and_acceleration_limits(dist, turn):
    from deskorg.robot.poses import Pose

    a = base_for_arm(Pose(0.0, 0.0, 0.0, 0.3))
    b = base_for_arm(Pose(dist, 0.0, 0.0, 0.3 + turn))
    total = segment_time(MB, a, b)
    if total < 1e-6:
        assert dist + abs(turn) < 1e-6
        return
    dt = total / 400
    ts = np.arange(0.0, total + dt / 2, dt)
    poses = [along(a, b, segment_fraction(MB, a, b, float(t))) for t in ts]
    xy = np.array([(p.x, p.y) for p in poses])
    yaw = np.unwrap([p.yaw for p in poses])
    v = np.linalg.norm(np.diff(xy, axis=0), axis=1) / dt
    w = np.abs(np.diff(yaw)) / dt
    assert v.max() <= MB.speed * 1.02 + 1e-9
    assert w.max() <= MB.yaw_speed * 1.02 + 1e-9
    # the parameter's second difference bounds the acceleration along the path (the centre's arc adds no more than
    # ARM_MOUNT times the turn, which the limits count)
    u = np.array([segment_fraction(MB, a, b, float(t)) for t in ts])
    acc_u = np.abs(np.diff(u, 2)) / dt ** 2
    length = dist + ARM_MOUNT * abs(turn)
    assert (acc_u * length).max() <= MB.accel * 1.05 + 1e-9
    assert u[0] == 0.0 and u[-1] == 1.0 and np.all(np.diff(u) >= -1e-12)
    assert drive_time(MB, [a, b]) == pytest.approx(total)


@settings(max_examples=60, deadline=None)
@given(st.floats(-0.8, 0.8), st.floats(-0.45, 0.45), st.floats(-0.8, 0.8), st.floats(-0.45, 0.45))
def test_the_chosen_stops_reach_what_they_claim(x0, y0, x1, y1):
    prof = robot_profile("panda-mobile", DESK)
    s = stops(DESK, MB, MOUNT_OFFSET)
    ij = choose_stops(prof, DESK, (x0, y0, 0.02), (x1, y1, 0.02))
    assert ij is not None  # every point of the desk is in some stop's reach
    i, j = ij

    def reached_from(b, x, y):
        at = prof.with_mount([arm_pose(b)])
        return reaches(at.arms[0], at, x, y, 0.02)

    assert reached_from(s.bases[i], x0, y0) and reached_from(s.bases[j], x1, y1)
    if i != j:  # driving while holding only when no one stop reaches both
        assert not any(reached_from(b, x0, y0) and reached_from(b, x1, y1) for b in s.bases)


def test_nothing_is_reached_above_the_arm():
    prof = robot_profile("panda-mobile", DESK)
    assert choose_stops(prof, DESK, (0.0, 0.0, prof.max_height + 0.01), (0.1, 0.0, 0.02)) is None


def _obj(oid, x, y, **kw):
    return DeskObject(id=oid, name=oid, color="red", shape="cylinder", size="small", weight="light", rigidity="hard",
                      utility=3, x=x, y=y, w=0.066, d=0.066, h=0.12, mass=0.015, **kw)


def test_the_plan_gives_each_step_base_poses_and_drives_while_holding_across_the_desk():
    # from the near edge's left end to the far edge's right end: 1.6 m apart, beyond one Panda's reach ring
    cur = Scene("s", (_obj("a", -0.7, -0.35), _obj("b", 0.0, 0.0)), DESK)
    goal = Scene("s", (_obj("a", 0.7, 0.35), _obj("b", 0.05, 0.0)), DESK)
    with pytest.raises(PlanError):
        make_plan(cur, goal, robot=robot_profile("panda-pair", DESK))
    plan = make_plan(cur, goal, robot=robot_profile("panda-mobile", DESK))
    by = {s.object: s for s in plan.steps}
    pick, place = by["a"].check.base
    assert pick != place  # drives while holding
    for s in plan.steps:
        for b in s.check.base:
            assert base_clear(b, MB, DESK)
    near = by["b"].check.base
    assert near[0] == near[1]  # a short move from one stop


def test_panda_mobile_is_a_registered_robot_with_one_arm_on_a_base():
    prof = robot_profile("panda-mobile", DESK)
    assert prof.base is not None and len(prof.arms) == 1
    assert prof.arms[0].frame_id == "panda_link0" and prof.base.frame_id == "base_link"


# --- the plan file ----------------------------------------------------------------------------

SCHEMA = json.loads((Path(__file__).resolve().parents[2] / "docs" / "plan.schema.json").read_text())


def across():
    """A can from the near edge's left end to the right side's far half (no one stop reaches both), and one moved
    a little near the middle."""
    cur = Scene("s", (_obj("a", -0.7, -0.3), _obj("b", 0.05, 0.05)), DESK)
    goal = Scene("s", (_obj("a", 0.6, 0.3), _obj("b", 0.15, 0.1)), DESK)
    return cur, goal


def test_the_plan_file_gives_each_steps_base_pose_validates_and_reads_back():
    plan = make_plan(*across(), robot=robot_profile("panda-mobile", DESK))
    data = plan_to_dict(plan)
    jsonschema.validate(data, SCHEMA)
    assert data["robot"]["name"] == "panda-mobile" and data["robot"]["base"]["frame_id"] == "base_link"
    assert data["tf_tree"][0]["parent"] == "desk" and data["tf_tree"][0]["child"] == "base_link"
    first = data["steps"][0]["base"]
    assert first["drive_while_holding"] and len(first["drive"]) >= 3  # round a corner
    back = plan_from_dict(data)
    for s, t in zip(plan.steps, back.steps):
        for p, q in zip(s.base, t.base):
            assert (q.x, q.y, q.yaw) == pytest.approx((p.x, p.y, p.yaw), abs=1e-6)
    # a base pose that is no stop (on the desk) is refused, naming the step and the field
    data["steps"][1]["base"]["pick"] = {"x": 0.0, "y": 0.0, "z": 0.0, "yaw": 0.0}
    with pytest.raises(PlanError, match=r"steps\[1\]\.base\.pick .* is not a stop of panda-mobile"):
        plan_from_dict(data)


# --- the simulation ---------------------------------------------------------------------------

@pytest.mark.slow
def test_the_simulated_base_drives_while_holding_and_every_step_is_judged_ok(monkeypatch):
    robotarm = robot_arm()
    if robotarm is None:
        pytest.skip(ARM_MISSING)
    from deskorg.robot import base_sim
    from deskorg.robot.sim import simulate_plan

    prof = robot_profile("panda-mobile", DESK)
    plan = make_plan(*across(), robot=prof)
    drives = []
    real = base_sim.drive

    def logged(ctl, bj, path, mb, dt):
        t0 = ctl.w.data.time
        out = real(ctl, bj, path, mb, dt)
        drives.append((path, ctl.w.data.qpos[bj.qadr].copy(), ctl.w.data.time - t0, out))
        return out

    monkeypatch.setattr(base_sim, "drive", logged)
    r = simulate_plan(plan, robot=prof)
    assert [o.outcome for o in r.step_outcomes] == ["ok", "ok"] and r.max_error < 0.01
    # to the first pick stop, while holding to the place stop (round a corner), to the second step's stop
    assert len(drives) == 3
    for path, q, seconds, touched in drives:
        goal = path[-1]
        # MuJoCo's own base joints end where the plan put the base, within a millimetre, having touched nothing
        assert math.hypot(q[0] - goal.x, q[1] - goal.y) < 0.001
        assert abs(math.remainder(q[2] - goal.yaw, 2 * math.pi)) < 0.002
        assert touched == []
        # no faster than the base's limits allow
        assert seconds >= drive_time(MB, path) - 0.011
    assert drives[1][0][0] == plan.steps[0].base[0] and drives[1][0][-1] == plan.steps[0].base[1]
    # --trajectories exports each drive as a timed base segment: where the simulated base drove, within its limits,
    # lasting what the simulation took, the drive while holding between the lift and the carry
    data = json.loads(json.dumps(plan_to_dict(plan, r.motions)))
    jsonschema.validate(data, SCHEMA)
    exported = [(sg, names) for st in data["steps"] for names in [[x["name"] for x in st["motion"]["segments"]]]
                for sg in st["motion"]["segments"] if sg["type"] == "base"]
    assert len(exported) == 3
    for (sg, names), (path, _q, seconds, _t) in zip(exported, drives):
        pts = sg["base_points"]
        assert sg["frame_id"] == "desk" and sg["child_frame_id"] == MB.frame_id
        assert pts[0]["pose"][:2] == pytest.approx([path[0].x, path[0].y], abs=1e-6)
        assert pts[-1]["pose"] == pytest.approx([path[-1].x, path[-1].y, math.remainder(path[-1].yaw, 2 * math.pi)],
                                                abs=1e-6)
        assert sg["duration"] == pytest.approx(drive_time(MB, path), abs=1e-3) and sg["duration"] <= seconds + 1e-6
        t = [p["time_from_start"] for p in pts]
        assert all(b > a for a, b in zip(t, t[1:]))
        for p in pts:
            vx, vy, w = p["velocity"]
            assert math.hypot(vx, vy) <= MB.speed + 1e-6 and abs(w) <= MB.yaw_speed + 1e-6
    holding = exported[1][1]
    # the real arm's goal_tcp, by forward kinematics from where the base stood for that move, is at its target
    for step in data["steps"]:
        for sg in step["motion"]["segments"]:
            if sg["type"] == "linear":
                assert math.dist(sg["target_tcp"]["position"], sg["goal_tcp"]["position"]) < 0.001, sg["name"]
    assert holding.index("drive while holding") == holding.index("carry") - 1


def test_the_planner_s_fingers_are_the_simulated_fingers():
    # one finger geometry: the planner's finger zone reaches as far behind the pad as the simulated finger's body
    from deskorg.robot.mjcf import FINGER_GEOMS
    from deskorg.robot.profiles import FINGER_BEHIND_PAD, finger_blockers, grasp_for

    (body_half, body_c), (pad_half, pad_c) = FINGER_GEOMS
    assert body_c[1] + body_half[1] - (pad_c[1] - pad_half[1]) == pytest.approx(FINGER_BEHIND_PAD)
    prof = robot_profile("panda", DESK)
    marker = DeskObject(id="m", name="m", color="red", shape="cylinder", size="small", weight="light",
                        rigidity="hard", utility=3, x=0.0, y=-0.1, w=0.02, d=0.13, h=0.02, mass=0.015)
    g = grasp_for(marker, prof)
    # a neighbour just beyond the open finger's outer face is clear, one just inside it is in the way
    outer = g.opening / 2 + FINGER_BEHIND_PAD
    for gap, blocked in ((outer + 0.002, False), (outer - 0.002, True)):
        nb = marker.moved(gap + 0.01, -0.1)  # its near side at ``gap`` from the marker's centre along x
        assert bool(finger_blockers(marker, (0.0, -0.1), [replace(nb, id="n")], prof)) is blocked


def test_cli_plan_robot_panda_mobile_writes_each_steps_base_and_refuses_what_the_hand_cannot_hold(tmp_path):
    from click.testing import CliRunner

    from deskorg.cli import main
    from deskorg.core.scenefile import write_scenes

    cur, goal = across()
    write_scenes([cur], tmp_path / "cur.jsonl")
    write_scenes([goal], tmp_path / "goal.jsonl")
    out = tmp_path / "plan.json"
    args = ["plan", "--current", str(tmp_path / "cur.jsonl"), "--goal", str(tmp_path / "goal.jsonl"),
            "--robot", "panda-mobile", "-o", str(out)]
    r = CliRunner().invoke(main, args)
    assert r.exit_code == 0, r.output
    data = json.loads(out.read_text())
    jsonschema.validate(data, SCHEMA)
    assert [s["base"]["drive_while_holding"] for s in data["steps"]] == [True, False]
    # a notebook is too wide for the hand wherever the base stands, and turned in its goal no push takes it there:
    # refused, naming it, nothing written
    book = DeskObject(id="nb", name="notebook", color="blue", shape="rectangle", size="large", weight="heavy",
                      rigidity="soft", utility=5, x=0.3, y=0.1, w=0.15, d=0.2, h=0.015, mass=0.4)
    write_scenes([Scene("s", (book,), DESK)], tmp_path / "cur.jsonl")
    write_scenes([Scene("s", (replace(book.moved(-0.3, 0.1), w=0.2, d=0.15),), DESK)], tmp_path / "goal.jsonl")
    out.unlink()
    r = CliRunner().invoke(main, args)
    assert r.exit_code == 2 and "object nb" in r.output and "too_wide: 150 mm" in r.output
    assert not out.exists()


@pytest.mark.slow
def test_a_drive_that_would_run_the_base_into_the_desk_is_refused_before_it_runs():
    robotarm = robot_arm()
    if robotarm is None:
        pytest.skip(ARM_MISSING)
    import mink

    from deskorg.robot.base_sim import drive_hit
    from deskorg.robot.collision import PathChecker
    from deskorg.robot.ik import ArmIK
    from deskorg.robot.mjcf import build_world
    from deskorg.robot.mobile import base_for_arm
    from deskorg.robot.poses import Pose
    from deskorg.robot.registry import arm_mjcf
    from deskorg.robot.sim import import_mujoco

    mujoco = import_mujoco()
    prof = robot_profile("panda-mobile", DESK)
    cur, _ = across()
    world = build_world(mujoco, cur, prof, {}, {})
    ik = ArmIK(mujoco, mink, prof.arms[0], arm_mjcf(prof.name))
    world.data.qpos[world.qadr["panda"]] = ik.park
    mujoco.mj_forward(world.model, world.data)
    checker = PathChecker(world)
    start = base_for_arm(prof.arms[0].base)
    along_edge = Pose(start.x + 0.3, start.y, 0.0, start.yaw)
    into_desk = Pose(start.x, start.y + 0.2, 0.0, start.yaw)  # its front 18 cm over the desk's edge
    assert drive_hit(world, checker, world.base, "panda", ik.park, [start, along_edge]) is None
    why = drive_hit(world, checker, world.base, "panda", ik.park, [start, into_desk])
    # the arm on its front comes within the clearance of the desk first (the base box is checked too)
    assert why is not None and "desk" in why, why
