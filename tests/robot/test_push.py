"""Pushes (robot/push.py, robot/push_exec.py): the push planner's geometry, the planner's use of pushes where the
hand cannot pick or place, the plan file's push records, and the simulator's judging of a push."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import jsonschema
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from deskorg.core.catalogue import instance, load_catalogue
from deskorg.core.domain import Desk, Scene
from deskorg.core.geometry import footprint
from deskorg.errors import PlanError
from deskorg.robot import push as P
from deskorg.robot.planfile import plan_from_dict, plan_to_dict
from deskorg.robot.planner import make_plan, step_problems, with_verdicts
from deskorg.robot.profiles import HAND_BOTTOM, finger_blockers, friction, height, robot_profile
from tests.helpers import ARM_MISSING, box, robot_arm

DESK = Desk(1.6, 0.9)
CAT = {o.id: o for o in load_catalogue()}
MOBILE = robot_profile("panda-mobile", DESK)
PANDA = robot_profile("panda", DESK)
SCHEMA = json.loads((Path(__file__).resolve().parents[2] / "docs" / "plan.schema.json").read_text())


def item(name, oid, x, y):
    return instance(CAT[name], oid, x=x, y=y)


def _tops(objs):
    return {o.id: height(o) for o in objs}


# --- the push planner's geometry ------------------------------------------------------------

@settings(max_examples=40, deadline=None)
@given(st.floats(0.03, 0.25), st.floats(0.03, 0.25), st.floats(0.005, 0.045),
       st.floats(-0.5, 0.5), st.floats(-0.3, 0.3), st.floats(-0.5, 0.5), st.floats(-0.3, 0.3))
def test_push_legs_chain_along_the_object_s_axes_and_touch_its_back_face(w, d, h, x0, y0, x1, y1):
    o = box("o", x0, y0, w=w, d=d, h=h)
    if friction(o) * P.push_height(o, MOBILE) > P.TIP_SHARE * min(w, d) / 2:
        # pushed low on its side it would tip over its narrower base: no leg across that side
        across = P.plan_leg(o, (x0, y0), (x0, y0) if w < d else (x0, y0 + 0.1), [], {}, MOBILE, DESK, None)
        assert w < d or across[0] is None
        assume(False)
    legs, blockers = P.push_path(o, (x0, y0), (x1, y1), [], {}, MOBILE, DESK, None)
    if math.hypot(x1 - x0, y1 - y0) < 1e-6:
        assert legs is None
        return
    assert legs is not None and blockers == []
    at = (x0, y0)
    for leg in legs:
        assert leg.start == pytest.approx(at, abs=1e-9)
        ux, uy = math.cos(leg.direction), math.sin(leg.direction)
        # along one of the box's own axes (square to a face): the pusher does not turn it
        assert min(abs(ux), abs(uy)) < 1e-6
        assert (leg.end[0] - leg.start[0]) * ux + (leg.end[1] - leg.start[1]) * uy == pytest.approx(leg.length)
        half = (w if abs(ux) > 0.5 else d) / 2
        # the first touch lies on the back face, in line with the TCP, and the hand comes down STANDOFF behind it
        cx, cy, cz = leg.contact
        assert (leg.start[0] - cx) * ux + (leg.start[1] - cy) * uy == pytest.approx(half, abs=1e-9)
        ax, ay, az = leg.approach
        behind = (cx - ax) * ux + (cy - ay) * uy - P.STANDOFF  # the pusher's face ahead of the TCP
        assert min(abs(behind - f) for f in (P.PAD_HALF, P.FINGER_HALF, P.PAD_OUT, P.FINGER_OUT)) < 1e-6
        assert abs((cx - ax) * uy - (cy - ay) * ux) < 1e-9  # in line with the TCP
        assert az == cz == pytest.approx(P.push_height(o, MOBILE))
        # the hand's bottom passes over the object's top; the pads stay inside the face across the push
        assert height(o) <= az + HAND_BOTTOM
        across = d if abs(ux) > 0.5 else w
        assert leg.opening <= max(0.0, across - 2 * P.FINGER_OUT) + 1e-9 and leg.opening <= MOBILE.stroke
        # every TCP along the leg within the chosen stop's reach ring
        from deskorg.robot.mobile import arm_pose

        arm = arm_pose(leg.base)
        for px, py, _ in (leg.approach, leg.tcp_end, leg.retreat):
            assert MOBILE.min_reach - 1e-9 <= math.hypot(px - arm.x, py - arm.y) <= MOBILE.reach + 1e-9
        at = leg.end
    assert at == pytest.approx((x1, y1), abs=1e-9)


@settings(max_examples=30, deadline=None)
@given(st.floats(-0.35, 0.35), st.floats(0.01, 0.15))
def test_a_push_path_keeps_the_object_clear_of_what_stands_in_the_straight_way(x_wall, h_wall):
    # a wall across the straight way from the left to the right: the path goes round it, never through it
    book = box("book", -0.55, 0.0, w=0.15, d=0.2, h=0.015)
    wall = box("wall", x_wall, 0.0, w=0.04, d=0.3, h=h_wall)
    straight, blk, _ = P.plan_leg(book, (-0.55, 0.0), (0.55, 0.0), [wall], _tops([wall]), MOBILE, DESK, None)
    assert straight is None and "wall" in blk
    legs, _ = P.push_path(book, (-0.55, 0.0), (0.55, 0.0), [wall], _tops([wall]), MOBILE, DESK, None)
    assert legs is not None and len(legs) >= 2
    wf = footprint(wall)
    for leg in legs:
        swept = footprint(book.moved(*leg.start)).union(footprint(book.moved(*leg.end))).convex_hull
        assert swept.distance(wf) >= P.SWEEP_CLEARANCE - 1e-9
        fingers = P._strip(leg.approach[:2], leg.retreat[:2], leg.opening / 2 + P.FINGER_OUT, P.FINGER_HALF,
                           P.FINGER_HALF)
        assert fingers.distance(wf) >= P.FINGER_MARGIN - 1e-9 or abs(math.cos(leg.axis_yaw - leg.direction)) > 0.5


def test_what_cannot_be_pushed_says_why():
    tall = item("soda-can-red", "can", 0.0, 0.0)
    z = {"can": height(tall) / 2}
    assert "hand's bottom" in P.push_problem(tall, "can", {"can": tall}, z, MOBILE)
    book = item("notebook", "book", 0.0, 0.0)
    eraser = item("eraser-cube", "er", 0.0, 0.0)
    state = {"book": book, "er": eraser}
    assert P.push_problem(book, "book", state, {"book": 0.0075, "er": 0.04}, MOBILE) == "something is in or on it"
    # a lying cylinder only end-on: across its axis it would roll
    marker = item("marker-red", "mk", 0.0, 0.0)
    assert P.push_problem(marker, "mk", {"mk": marker}, {"mk": 0.01}, MOBILE) is None
    across, _, _ = P.plan_leg(marker, (0.0, 0.0), (0.0, 0.1), [], {}, MOBILE, DESK, None)
    along, _, _ = P.plan_leg(marker, (0.0, 0.0), (0.1, 0.0), [], {}, MOBILE, DESK, None)
    assert across is None and along is not None and along.opening == 0.0


# --- the planner's use of pushes ---------------------------------------------------------------

def test_a_notebook_too_wide_for_the_hand_is_pushed_to_its_goal():
    book = item("notebook", "book", -0.4, 0.1)
    can = item("soda-can-red", "can", 0.0, 0.1)  # tall, in the straight way
    cur = Scene("s", (book, can), DESK)
    goal = Scene("s", (book.moved(0.4, 0.1), can), DESK)
    with pytest.raises(PlanError, match="too_wide"):  # v1's verdict: the hand cannot hold it
        make_plan(cur, replace(goal, objects=(replace(book.moved(0.4, 0.1), w=0.2, d=0.15), can)), robot=MOBILE)
    plan = make_plan(cur, goal, robot=MOBILE)
    (s,) = plan.steps
    assert s.push is not None and s.check.feasible and s.kind == "goal"
    assert s.push[0].start == pytest.approx((-0.4, 0.1)) and s.push[-1].end == pytest.approx((0.4, 0.1))
    assert len(s.push) >= 2  # round the can, not through it
    assert step_problems(cur, goal, plan.steps) == []


def _pocket():
    """Three low boxes round a pocket at (0, -0.033), 3 cm clear of a 4 cm cube on three sides (open towards -x):
    no grasp of the cube there has finger room (the fingers reach ~6 cm out along their closing axis)."""
    return (box("a", 0.0, 0.05, w=0.1, d=0.066, h=0.03), box("b", 0.0, -0.116, w=0.1, d=0.066, h=0.03),
            box("c", 0.083, -0.033, w=0.066, d=0.3, h=0.03))


def test_no_finger_room_at_the_place_is_set_down_beside_then_pushed_in():
    a, b, c = _pocket()
    cube = box("cube", 0.3, 0.3, w=0.04, d=0.04, h=0.04)
    cur = Scene("s", (a, b, c, cube), DESK)
    goal = Scene("s", (a, b, c, cube.moved(0.0, -0.033)), DESK)
    for turn in (0.0, math.pi / 2):
        assert finger_blockers(cube, (0.0, -0.033), [a, b, c], MOBILE, turn=turn)
    plan = make_plan(cur, goal, robot=MOBILE)
    stage, push = plan.steps
    assert stage.kind == "stage" and stage.push is None and stage.check.feasible
    assert push.push is not None and push.kind == "goal" and push.check.feasible
    assert push.push[0].start == pytest.approx((stage.place.x, stage.place.y))
    assert push.push[-1].end == pytest.approx((0.0, -0.033))
    assert stage.place.x < -0.02  # beside the pocket's open side, pushed in from there
    assert step_problems(cur, goal, plan.steps) == []


def test_no_finger_room_at_the_pick_is_pushed_clear_then_picked():
    # a 10 x 4 cm bar between two low boxes 3 cm off its long sides: its one grasp (across it) has no finger room
    a, b, _ = _pocket()
    bar = box("bar", 0.0, -0.033, w=0.1, d=0.04, h=0.04)
    assert finger_blockers(bar, (0.0, -0.033), [a, b], MOBILE)
    cur = Scene("s", (a, b, bar), DESK)
    goal = Scene("s", (a, b, bar.moved(-0.4, 0.3)), DESK)
    plan = make_plan(cur, goal, robot=MOBILE)
    clear, pick = plan.steps
    assert clear.kind == "stage" and clear.push is not None and clear.check.feasible
    assert pick.push is None and pick.check.feasible
    assert (pick.pick.x, pick.pick.y) == pytest.approx(clear.push[-1].end)
    assert all(abs(math.sin(leg.direction)) < 1e-9 for leg in clear.push)  # out along its length
    assert not finger_blockers(bar, (pick.pick.x, pick.pick.y), [a, b], MOBILE)
    assert step_problems(cur, goal, plan.steps) == []


# --- the plan file ------------------------------------------------------------------------------

def _pushed_plan():
    book = item("notebook", "book", -0.4, 0.1)
    can = item("soda-can-red", "can", 0.0, 0.1)
    cur = Scene("s", (book, can), DESK)
    return make_plan(cur, Scene("s", (book.moved(0.4, 0.1), can), DESK), robot=MOBILE)


def test_a_push_step_validates_against_the_schema_and_reads_back_with_its_legs():
    plan = _pushed_plan()
    data = json.loads(json.dumps(plan_to_dict(plan)))
    jsonschema.validate(data, SCHEMA)
    rec = data["steps"][0]
    assert rec["action"] == "push" and "grasp" not in rec and len(rec["push"]["legs"]) == len(plan.steps[0].push)
    back = plan_from_dict(data)
    assert len(back.steps[0].push) == len(plan.steps[0].push)
    for a, b in zip(back.steps[0].push, plan.steps[0].push):
        assert a.base == b.base and a.arm == b.arm and a.opening == pytest.approx(b.opening, abs=1e-6)
        for f in ("start", "end", "contact", "approach", "tcp_end", "retreat"):
            assert getattr(a, f) == pytest.approx(getattr(b, f), abs=2e-6), f
        assert a.direction == pytest.approx(b.direction, abs=2e-6)
    assert with_verdicts(back, back.robot).steps[0].check.feasible


@pytest.mark.parametrize("path, value, message", [
    (("push", "legs", 0, "opening"), 0.5, r"steps\[0\].push.legs\[0\].opening 0.5 is not a width"),
    (("push", "legs", 0, "direction"), 7.0, r"steps\[0\].push.legs\[0\].direction 7.0 is not an angle"),
    (("action",), "shove", r'steps\[0\].action "shove" is not'),
    (("push", "legs", 0, "start"), [0.0], r"steps\[0\].push.legs\[0\].start \[0.0\] is not 2 numbers"),
    (("kind",), "handover", r'steps\[0\].kind "handover" is not a push\'s'),
])
def test_a_bad_push_record_is_refused_by_the_schema_and_the_reader_naming_it(path, value, message):
    data = json.loads(json.dumps(plan_to_dict(_pushed_plan())))
    rec = data["steps"][0]
    for k in path[:-1]:
        rec = rec[k]
    rec[path[-1]] = value
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(data, SCHEMA)
    with pytest.raises(PlanError, match=message):
        plan_from_dict(data)


@pytest.mark.parametrize("key, edit, message", [
    ("approach_tcp", lambda leg: leg["approach_tcp"]["position"].__setitem__(2, leg["approach_tcp"]["position"][2] - 0.02),
     "approach_tcp"),
    ("end_tcp", lambda leg: leg["end_tcp"]["position"].__setitem__(0, leg["end_tcp"]["position"][0] + 0.05), "end_tcp"),
    ("opening", lambda leg: leg.__setitem__("opening", 0.0 if leg["opening"] > 0.01 else 0.05), "opening"),
    ("axis_yaw", lambda leg: leg.__setitem__("axis_yaw", math.remainder(leg["axis_yaw"] + 0.5, 2 * math.pi)), "axis_yaw"),
])
def test_a_push_leg_whose_hand_poses_are_not_the_pushers_is_refused(key, edit, message):
    # what the hand runs (its TCP poses, closing axis, opening) is re-planned from the leg's start and end on
    # verifying: a file whose end_tcp pushes 5 cm past the place, or whose approach is 2 cm into the desk, is refused
    data = json.loads(json.dumps(plan_to_dict(_pushed_plan())))
    edit(data["steps"][0]["push"]["legs"][0])
    jsonschema.validate(data, SCHEMA)
    back = plan_from_dict(data)
    check = with_verdicts(back, back.robot).steps[0].check
    assert not check.feasible and f"push leg's {message}" in " ".join(check.reasons())


def test_push_legs_that_do_not_chain_are_refused():
    data = json.loads(json.dumps(plan_to_dict(_pushed_plan())))
    legs = data["steps"][0]["push"]["legs"]
    assert len(legs) >= 2
    legs[1]["start"] = [legs[1]["start"][0] + 0.05, legs[1]["start"][1]]
    with pytest.raises(PlanError, match=r"push.legs\[1\].start does not continue"):
        plan_from_dict(data)


# --- the simulation ---------------------------------------------------------------------------

def _one_push(dx=0.2):
    book = item("notebook", "book", -0.1, 0.0)
    cur = Scene("s", (book,), DESK)
    return make_plan(cur, Scene("s", (book.moved(-0.1 + dx, 0.0),), DESK), robot=PANDA)


@pytest.mark.slow
def test_the_simulated_fingers_push_a_notebook_to_its_goal_and_it_is_judged_there():
    if robot_arm() is None:
        pytest.skip(ARM_MISSING)
    from deskorg.robot.sim import simulate_plan

    plan = _one_push()
    (s,) = plan.steps
    assert s.push is not None
    r = simulate_plan(plan, robot=PANDA)
    (out,) = r.step_outcomes
    assert out.outcome == "ok", out.detail
    # MuJoCo's own body moved by contact 20 cm along x, ending within 2 cm of the goal
    assert out.error_m < 0.02 and r.max_error < 0.02
    # the exported motion: straight moves down, along the push, back and up; no grasp, attach or detach
    names = [sg["name"] for sg in r.motions[1]["segments"]]
    assert "push" in names and "attach" not in names and "grasp" not in names
    # as --trajectories writes it: valid, in the real Panda's joints, each straight move ending where it was planned
    # (forward kinematics of franka_description's chain) within 1 mm and 1 deg
    data = json.loads(json.dumps(plan_to_dict(with_verdicts(plan, PANDA), r.motions)))
    jsonschema.validate(data, SCHEMA)
    linear = [sg for sg in data["steps"][0]["motion"]["segments"] if sg["type"] == "linear"]
    assert [sg["name"] for sg in linear] == ["transit", "descent", "touch down", "push", "back off", "lift"]
    for sg in linear:
        tgt, got = sg["target_tcp"], sg["goal_tcp"]
        assert math.dist(tgt["position"], got["position"]) < 0.001
        dot = min(1.0, abs(sum(a * b for a, b in zip(tgt["orientation"], got["orientation"]))))
        assert math.degrees(2 * math.acos(dot)) < 1.0


@pytest.mark.slow
def test_a_mobile_push_exports_the_base_s_drive_to_each_leg_s_stop():
    if robot_arm() is None:
        pytest.skip(ARM_MISSING)
    from deskorg.robot.sim import simulate_plan

    # at y = 0.1 (1.5 mm from its goal); along y = 0 the notebook drifts sideways off the fingers, 18 mm in 1.1 m
    # before ik.along_line straightened the transits (a different arm posture at the touch-down), 24 mm after: a
    # push that long is marginal there, and this test is about the drives' export
    book = item("notebook", "book", -0.55, 0.1)
    cur = Scene("s", (book,), DESK)
    plan = make_plan(cur, Scene("s", (book.moved(0.55, 0.1),), DESK), robot=MOBILE)
    (s,) = plan.steps
    stops = [leg.base for leg in s.push]
    assert len(set(stops)) == 2  # two legs, two stops: the base drives between them
    r = simulate_plan(plan, robot=MOBILE)
    assert r.step_outcomes[0].outcome == "ok", r.step_outcomes[0].detail
    data = json.loads(json.dumps(plan_to_dict(with_verdicts(plan, MOBILE), r.motions)))
    jsonschema.validate(data, SCHEMA)
    segs = data["steps"][0]["motion"]["segments"]
    # each leg's transit is preceded by the drive to its stop (a replay without them pushes from the wrong place)
    drives = [sg for sg, nxt in zip(segs, segs[1:]) if sg["type"] == "base" and nxt["name"] == "transit"]
    assert len(drives) == len(stops) == sum(sg["type"] == "base" for sg in segs)
    for sg, stop in zip(drives, stops):
        assert sg["base_points"][-1]["pose"] == pytest.approx([stop.x, stop.y, math.remainder(stop.yaw, 2 * math.pi)],
                                                              abs=1e-6)
    # each straight move's goal_tcp is the real arm's forward kinematics from where the base stands, at its target
    # (from the profile's default mount it was 20-35 cm off)
    for sg in segs:
        if sg["type"] == "linear":
            assert math.dist(sg["target_tcp"]["position"], sg["goal_tcp"]["position"]) < 0.001, sg["name"]


@pytest.mark.slow
def test_a_push_that_stops_short_is_judged_where_the_object_is_not_where_the_plan_says():
    if robot_arm() is None:
        pytest.skip(ARM_MISSING)
    from deskorg.robot.sim import simulate_plan

    plan = _one_push(0.2)
    (s,) = plan.steps
    # the legs push 20 cm, the step claims 26: the judge must find it 6 cm short (no teleport to the place)
    short = replace(s, place=replace(s.place, x=s.place.x + 0.06))
    plan = replace(plan, steps=(short,))
    r = simulate_plan(plan, robot=PANDA)
    (out,) = r.step_outcomes
    assert out.outcome == "misplaced" and out.error_m == pytest.approx(0.06, abs=0.015)


@pytest.mark.parametrize("name, turn, expected", [
    ("marker-red", 90.0, 90.0),  # a lying marker turned across its place is turned, not symmetric
    ("marker-red", 180.0, 0.0),  # end for end it lies as planned
    ("soda-can-red", 30.0, 0.0),  # an upright can is round: its spin is no turn
    ("notebook", 90.0, 90.0),
])
def test_a_push_s_turn_is_judged_up_to_the_object_s_own_symmetry(name, turn, expected):
    from deskorg.robot.push_exec import turn_deg

    o = item(name, "o", 0.0, 0.0)
    assert turn_deg(o, 0.3, 0.3 + math.radians(turn)) == pytest.approx(expected, abs=1e-6)


def _at_goal(plan, turn_deg=0.0, turned=()):
    """Each object's body (as the arm simulator builds it, its frame along its own axes) resting at its goal,
    those in ``turned`` turned ``turn_deg`` about the vertical."""
    import numpy as np

    from deskorg.robot.judge import Body
    from deskorg.robot.mjcf import solid_for
    from deskorg.robot.profiles import primitive

    out = {}
    for o in plan.goal.objects:
        a = primitive(o).yaw + (math.radians(turn_deg) if o.id in turned else 0.0)
        rot = np.array([[math.cos(a), -math.sin(a), 0.0], [math.sin(a), math.cos(a), 0.0], [0.0, 0.0, 1.0]])
        p = primitive(o)
        out[o.id] = Body(solid_for(o, False), np.array([p.x, p.y, height(o) / 2]), rot)
    return out


@pytest.mark.parametrize("turn, turned", [(30.0, True), (-12.0, True), (8.0, False), (180.0, False)])
def test_the_final_judge_finds_a_pushed_notebook_that_ends_turned_from_its_goal(turn, turned):
    # the step judge measured the push's turn itself; the final 3-D judge (bench_robot's false-ok count) did not
    from deskorg.robot.sim import judge_final

    plan = _one_push()
    assert plan.steps[0].push is not None
    found = judge_final(plan, _at_goal(plan, turn, {"book"}), turns=True)["book"]
    assert [c for c, _ in found] == (["misplaced"] if turned else [])
    if turned:
        assert f"turned {abs(turn):.0f} deg" in found[0][1]
    # the ideal gripper's bodies are not built along the objects' axes: no turn judged there
    assert judge_final(plan, _at_goal(plan, turn, {"book"}))["book"] == []


def test_the_final_judge_leaves_a_picked_object_s_heading_alone():
    phone = item("cellphone", "phone", -0.1, 0.0)
    cur = Scene("s", (phone,), DESK)
    plan = make_plan(cur, Scene("s", (phone.moved(0.05, 0.05),), DESK), robot=PANDA)
    assert plan.steps and all(s.push is None for s in plan.steps)
    from deskorg.robot.sim import judge_final

    assert judge_final(plan, _at_goal(plan, 30.0, {"phone"}), turns=True)["phone"] == []


def test_cli_plan_writes_a_notebook_s_push_and_reads_it_back(tmp_path):
    from click.testing import CliRunner

    from deskorg.cli import main
    from deskorg.core.scenefile import write_scenes

    book = item("notebook", "nb", 0.3, 0.1)
    write_scenes([Scene("s", (book,), DESK)], tmp_path / "cur.jsonl")
    write_scenes([Scene("s", (book.moved(-0.3, 0.1),), DESK)], tmp_path / "goal.jsonl")
    out = tmp_path / "plan.json"
    r = CliRunner().invoke(main, ["plan", "--current", str(tmp_path / "cur.jsonl"), "--goal",
                                  str(tmp_path / "goal.jsonl"), "--robot", "panda-mobile", "-o", str(out)])
    assert r.exit_code == 0, r.output
    data = json.loads(out.read_text())
    jsonschema.validate(data, SCHEMA)
    (step,) = data["steps"]
    assert step["action"] == "push" and step["verdict"]["feasible"]
    legs = step["push"]["legs"]
    assert legs[0]["start"] == [0.3, 0.1] and legs[-1]["end"] == [-0.3, 0.1]
    from deskorg.robot.planfile import read_plan

    back = read_plan(out)
    assert with_verdicts(back, back.robot).steps[0].check.feasible
