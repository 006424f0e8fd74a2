"""Robot profiles: collision primitives, grasps, reach, finger clearance, and what `plan --robot` refuses."""

from __future__ import annotations

import math

import pytest
from click.testing import CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st

from deskorg.cli import main
from deskorg.core.catalogue import instance, load_catalogue
from deskorg.core.domain import Desk, DeskObject, Scene
from deskorg.core.geometry import centre
from deskorg.core.scenefile import write_scenes
from deskorg.robot.planner import PlanError, make_plan
from deskorg.robot.profiles import arm_for, finger_blockers, grasp_problem, primitive, reaches, robot_profile
from tests.helpers import box

DESK = Desk(1.6, 0.9)
CAT = {o.id: o for o in load_catalogue()}
PANDA = robot_profile("panda", DESK)


def item(name, oid, x, y):
    return instance(CAT[name], oid, x=x, y=y)


@settings(max_examples=60, deadline=None)
@given(st.floats(0.03, 0.3), st.floats(0.01, 0.2), st.floats(-math.pi, math.pi),
       st.floats(-0.5, 0.5), st.floats(-0.3, 0.3))
def test_a_rotated_rectangle_keeps_its_yaw_and_sides(length, width, yaw, x, y):
    if length < width * 1.05:
        length, width = width * 1.2, length / 1.2 if length / 1.2 > 0.005 else width
    c, s = math.cos(yaw), math.sin(yaw)
    pts = [(x + c * a - s * b, y + s * a + c * b) for a, b in
           ((-length / 2, -width / 2), (length / 2, -width / 2), (length / 2, width / 2), (-length / 2, width / 2))]
    o = DeskObject("r", shape="rectangle", polygon=tuple(pts), h=0.03)
    p = primitive(o)
    assert p.type == "box" and p.length == pytest.approx(length, abs=1e-6) and p.width == pytest.approx(width, abs=1e-6)
    # a rectangle's direction is defined up to a half turn
    d = (p.yaw - yaw) % math.pi
    assert min(d, math.pi - d) < 1e-6
    assert (p.x, p.y) == pytest.approx((x, y), abs=1e-6)


def test_catalogue_shapes_and_what_a_panda_hand_can_hold():
    assert primitive(item("marker-red", "m", 0, 0)).axis == "x"  # lying
    assert primitive(item("soda-can-red", "c", 0, 0)).axis == "z"
    assert primitive(item("pen-cup", "p", 0, 0)).hollow
    assert grasp_problem(item("soda-can-red", "c", 0, 0), PANDA) is None
    assert grasp_problem(item("marker-red", "m", 0, 0), PANDA) is None
    for name in ("mug", "pen-cup", "notebook"):
        msg = grasp_problem(item(name, "x", 0, 0), PANDA)
        assert msg is not None and msg.startswith("too_wide"), (name, msg)


def test_reach_is_a_ring_around_each_base():
    base = PANDA.arms[0].base
    assert base.y == pytest.approx(-0.55)
    assert reaches(PANDA.arms[0], PANDA, 0.0, 0.0, 0.05)
    assert not reaches(PANDA.arms[0], PANDA, 0.75, 0.4, 0.05)   # the far corner
    assert not reaches(PANDA.arms[0], PANDA, 0.0, -0.4, 0.05)   # too close to the base
    pair = robot_profile("panda-pair", DESK)
    assert not reaches(pair.arms[0], pair, 0.3, 0.3, 0.05) and reaches(pair.arms[1], pair, 0.3, 0.3, 0.05)


def test_two_arms_split_the_desk_and_keep_out_of_each_others_base():
    small = Desk(1.0, 0.6)
    pair = robot_profile("panda-pair", small)
    left, right = pair.arms
    # 0.62 m from the left base is within its reach, but 0.18 m from the right arm's base, where it waits
    assert reaches(robot_profile("panda", small).arms[0], robot_profile("panda", small), 0.04, 0.22, 0.1)
    assert not reaches(left, pair, 0.04, 0.22, 0.1)
    # a step both arms reach goes to the arm nearer its farther end
    near_left, near_right = (0.0, -0.05, 0.1), (0.0, 0.08, 0.1)
    assert reaches(left, pair, *near_right) and reaches(right, pair, *near_left)
    assert arm_for(pair, near_left, (0.1, -0.1, 0.1)) is left
    assert arm_for(pair, near_right, (0.1, 0.1, 0.1)) is right
    assert arm_for(pair, (0.0, -0.25, 0.1), (0.0, 0.25, 0.1)) is None  # neither reaches both ends


def test_finger_clearance_looks_along_the_grasp_axis_only():
    can = item("soda-can-red", "c", 0.0, 0.0)
    # a can 1 cm beside another: the fingers cannot go down between them (an upright can is grasped along y)
    near = box("n", 0.0, 0.033 + 0.01 + 0.025, w=0.05, d=0.05)
    assert finger_blockers(can, centre(can), [near], PANDA) == ["n"]
    far = box("f", 0.0, 0.033 + 0.03 + 0.025, w=0.05, d=0.05)
    assert finger_blockers(can, centre(can), [far], PANDA) == []


def test_the_hand_keeps_clear_of_taller_neighbours_beside_it():
    # a 5 x 5.2 cm cube is grasped along x: the 21 cm long hand spans x +-10 cm, 3.7 cm above the TCP
    cube = box("c", 0.0, 0.0, w=0.05, d=0.052, h=0.05)
    # beyond the open fingers' outer faces (0.058 m out: the 80 mm opening plus 18 mm of finger behind each pad; at
    # x = 0.09 a finger clipped its corner), under the hand's end
    beside = box("n", 0.095, 0.04, w=0.066, d=0.066, h=0.12)
    assert finger_blockers(cube, (0.0, 0.0), [beside], PANDA, tops={"n": 0.05}) == []   # lower than the hand
    assert finger_blockers(cube, (0.0, 0.0), [beside], PANDA, tops={"n": 0.24}) == ["n"]  # a stack of two cans
    assert finger_blockers(cube, (0.0, 0.0), [beside], PANDA) == ["n"]  # 12 cm tall on the desk
    # far enough along y, only the wrist (14 cm round the tool axis) could reach it, and only if much taller
    aside = box("a", 0.0, 0.12, w=0.06, d=0.06, h=0.12)
    assert finger_blockers(cube, (0.0, 0.0), [aside], PANDA) == []
    assert finger_blockers(cube, (0.0, 0.0), [aside], PANDA, tops={"a": 0.3}) == ["a"]


def test_plan_with_a_robot_refuses_what_it_cannot_do_naming_the_objects():
    cur = Scene(scene="s", desk=DESK, objects=(item("notebook", "book", 0.1, 0.0),
                                               item("soda-can-red", "can", -0.1, 0.0), item("stapler", "st", 0.3, 0.0)))
    # the book turned a quarter turn in its goal: no push turns it (deskorg.robot.push), so it stays too wide
    goal = cur.with_objects([_turned(cur.objects[0], 0.1, 0.2), cur.objects[1].moved(0.75, 0.4),
                             cur.objects[2].moved(0.3, 0.0)])
    with pytest.raises(PlanError) as e:
        make_plan(cur, goal, robot=PANDA)
    msgs = [str(p) for p in e.value.problems]
    assert any("object book" in m and "too_wide: 150 mm" in m for m in msgs), msgs
    assert any("object can" in m and "unreachable" in m for m in msgs), msgs
    # the same goal without a robot is a plan
    assert len(make_plan(cur, goal).steps) == 2


def test_a_writing_tool_into_a_cup_is_stood_upright_and_refused_when_the_cup_is_not_open():
    cup = item("pen-cup", "cup", 0.0, 0.1)
    marker = item("marker-red", "mk", 0.2, 0.0)
    cur = Scene(scene="s", desk=DESK, objects=(cup, marker))
    upright = instance(CAT["marker-red"], "mk", x=0.0, y=0.1, w=0.02, d=0.02, h=0.13)
    goal = Scene(scene="s", desk=DESK, objects=(cup, upright))
    make_plan(cur, goal)  # fine without a robot
    (step,) = make_plan(cur, goal, robot=PANDA).steps
    assert step.grasp_kind == "upright" and step.check.feasible
    # an eraser IN the cup from the start: the simulator builds that cup solid, nothing drops into it
    er = item("eraser-cube", "er", 0.018, 0.1)
    full = Scene(scene="s", desk=DESK, objects=(cup, marker, er))
    with pytest.raises(PlanError, match="object mk.*writing tool IN cup: the cup is not open"):
        make_plan(full, full.with_objects([cup, upright.moved(-0.025, 0.1), er]), robot=PANDA)


def test_buffer_spots_are_reachable_with_finger_room():
    a, b = item("soda-can-red", "a", -0.1, 0.0), item("soda-can-blue", "b", 0.1, 0.0)
    cur = Scene(scene="s", desk=DESK, objects=(a, b))
    goal = cur.with_objects([a.moved(0.1, 0.0), b.moved(-0.1, 0.0)])
    plan = make_plan(cur, goal, robot=PANDA)
    buf = [s for s in plan.steps if s.kind == "buffer"]
    assert len(buf) == 1 and all(s.check.feasible for s in plan.steps)
    s = buf[0]
    arm = PANDA.arms[0]
    assert PANDA.min_reach <= math.hypot(s.place.x - arm.base.x, s.place.y - arm.base.y) <= PANDA.reach


def _turned(o, x: float, y: float):
    """``o`` (a w x d box) at ``(x, y)`` turned a quarter turn."""
    from dataclasses import replace

    return replace(o.moved(x, y), w=o.d, d=o.w)


def _one_move(tmp_path, name: str, oid: str, turn: bool = False):
    """Write a one-object current desk and its goal (the object moved; ``turn``: and turned a quarter turn) to
    tmp_path; the plan's path."""
    cur = Scene(scene="s", desk=DESK, objects=(item(name, oid, 0.1, 0.0),))
    write_scenes([cur], tmp_path / "cur.jsonl")
    o = cur.objects[0]
    write_scenes([cur.with_objects([_turned(o, -0.1, 0.1) if turn else o.moved(-0.1, 0.1)])], tmp_path / "goal.jsonl")
    return tmp_path / "plan.json"


def test_cli_plan_robot_refuses_with_a_clear_message(tmp_path):
    out = _one_move(tmp_path, "notebook", "nb", turn=True)
    r = CliRunner().invoke(main, ["plan", "--current", str(tmp_path / "cur.jsonl"), "--goal",
                                  str(tmp_path / "goal.jsonl"), "--robot", "panda", "-o", str(out)])
    assert r.exit_code == 2, r.output
    assert "object nb" in r.output and "too_wide: 150 mm" in r.output
    assert not out.exists()
    r = CliRunner().invoke(main, ["plan", "--current", str(tmp_path / "cur.jsonl"), "--goal",
                                  str(tmp_path / "goal.jsonl"), "--robot", "panda", "--mount", "0,0,0", "-o", str(out)])
    assert r.exit_code == 2 and "--mount" in r.output and "x,y,z,yaw" in r.output


def test_cli_desk_pose_places_the_arm_and_the_file_is_in_its_base_frame(tmp_path):
    import json

    out = _one_move(tmp_path, "soda-can-red", "can")
    # the desk's centre 0.55 m in front of the base (+x), the desk's +y along the base's +x
    r = CliRunner().invoke(main, ["plan", "--current", str(tmp_path / "cur.jsonl"), "--goal",
                                  str(tmp_path / "goal.jsonl"), "--robot", "panda", "--desk-pose",
                                  f"0.55,0,0,{-math.pi / 2}", "-o", str(out)])
    assert r.exit_code == 0, r.output
    data = json.loads(out.read_text())
    base = data["robot"]["arms"][0]["base"]
    assert (base["x"], base["y"]) == pytest.approx((0.0, -0.55), abs=1e-6)
    assert math.cos(base["yaw"] - math.pi / 2) == pytest.approx(1.0)
    assert data["frames"]["poses"] == "panda_link0"
    # the can at desk (0.1, 0): in the base frame 0.55 m ahead and 0.1 m to the right
    assert data["steps"][0]["pick_pose"]["position"][:2] == pytest.approx([0.55, -0.1], abs=1e-6)
