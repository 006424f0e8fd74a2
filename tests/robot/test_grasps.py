"""Ranked top-down grasps: the planner takes the first grasp whose fingers have room, the plan file states it
(``grasp.turn``), and the simulated Panda executes that grasp."""

from __future__ import annotations

import json
import math
from pathlib import Path

import jsonschema
import pytest

from deskorg.core.catalogue import instance, load_catalogue
from deskorg.core.domain import Desk, Scene
from deskorg.robot import mjcf
from deskorg.robot.planfile import plan_from_dict, plan_to_dict
from deskorg.robot.planner import PlanError, make_plan
from deskorg.robot.profiles import finger_blockers, grasp_candidates, grasp_for, robot_profile
from tests.helpers import ARM_MISSING, robot_arm

SCHEMA = json.loads((Path(__file__).resolve().parents[2] / "docs" / "plan.schema.json").read_text())
DESK = Desk(1.6, 0.9)
CAT = {o.id: o for o in load_catalogue()}
PANDA = robot_profile("panda", DESK)


def flanked(item: str):
    """``item`` with an eraser beside it along its default closing axis (y), 1.5 cm from its side: inside the
    fingers' 2 cm clearance that way, clear of them a quarter turn away."""
    o = instance(CAT[item], "obj", x=0.1, y=-0.1)
    e = instance(CAT["eraser-cube"], "er", x=0.1, y=-0.1 + o.d / 2 + 0.015 + 0.025)
    cur = Scene(scene="flanked", desk=DESK, objects=(o, e))
    return cur, cur.with_objects([o.moved(-0.15, -0.05), e])


def test_candidates_are_ranked_and_every_one_fits_the_hand():
    turns = {item: [round(g.turn, 4) for g in grasp_candidates(instance(CAT[item], "o", x=0, y=0), PANDA)]
             for item in ("soda-can-red", "rubiks-cube", "marker-red", "stapler")}
    q = round(math.pi / 2, 4)
    assert turns == {"soda-can-red": [0.0, round(math.pi / 4, 4), q, round(3 * math.pi / 4, 4)],
                     "rubiks-cube": [0.0, q], "marker-red": [0.0], "stapler": [0.0]}
    for item in ("soda-can-red", "rubiks-cube", "stapler"):
        o = instance(CAT[item], "o", x=0, y=0)
        first, *rest = grasp_candidates(o, PANDA)
        assert first == grasp_for(o, PANDA)
        assert all(g.width <= PANDA.stroke - 2 * PANDA.grasp_margin for g in (first, *rest))


@pytest.mark.parametrize("item", ["soda-can-red", "rubiks-cube"])
def test_a_neighbour_in_the_default_grasp_s_way_is_avoided_by_a_turned_grasp(item):
    cur, goal = flanked(item)
    o, e = cur.objects
    assert finger_blockers(o, (o.x, o.y), [e], PANDA) == ["er"]  # the default grasp would close on the eraser
    (step,) = make_plan(cur, goal, robot=PANDA).steps
    assert step.check.feasible and step.grasp_turn == pytest.approx(math.pi / 2, abs=1e-6)
    g = grasp_for(o, PANDA, step.grasp_turn)
    assert abs(math.cos(g.axis_yaw)) == pytest.approx(1.0)  # the fingers close along x, away from it


def test_a_grasp_no_turn_clears_is_still_refused():
    # a marker has one grasp (across it): a neighbour in its fingers' way is refused as before
    m = instance(CAT["marker-red"], "m", x=0.1, y=-0.1)
    e = instance(CAT["eraser-cube"], "er", x=0.1, y=-0.1 + 0.01 + 0.015 + 0.025)
    cur = Scene(scene="s", desk=DESK, objects=(m, e))
    with pytest.raises(PlanError, match="finger clearance at the pick: er"):
        make_plan(cur, cur.with_objects([m.moved(-0.15, -0.05), e]), robot=PANDA)


def test_the_plan_file_states_the_grasp_turn_and_reads_it_back():
    cur, goal = flanked("soda-can-red")
    plan = make_plan(cur, goal, robot=PANDA)
    data = json.loads(json.dumps(plan_to_dict(plan)))
    jsonschema.validate(data, SCHEMA)
    (rec,) = data["steps"]
    assert rec["grasp"]["turn"] == pytest.approx(math.pi / 2, abs=1e-6)
    assert abs(rec["grasp"]["axis"][0]) == pytest.approx(1.0, abs=1e-6)
    assert plan_from_dict(data).steps[0].grasp_turn == pytest.approx(math.pi / 2, abs=1e-6)
    rec["grasp"]["turn"] = "sideways"
    with pytest.raises(PlanError, match=r"steps\[0\]\.grasp\.turn .sideways. is not an angle"):
        plan_from_dict(data)


@pytest.mark.slow
def test_the_simulated_panda_executes_the_turned_grasp_without_touching_the_neighbour():
    from deskorg.robot import sim as robotsim

    robotarm = robot_arm()
    if robotarm is None:  # pragma: no cover - the robot extra is not installed
        pytest.skip(ARM_MISSING)
    cur, goal = flanked("soda-can-red")
    r = robotsim.simulate_plan(make_plan(cur, goal, robot=PANDA), robot=PANDA)
    (out,) = r.step_outcomes
    assert out.outcome == "ok" and not out.moved_neighbours and not out.problems, out.detail
    assert r.ok and r.object_problems == {"obj": [], "er": []}


def test_a_move_waits_for_a_neighbour_in_its_fingers_way_that_is_still_to_move():
    # the marker's goal is 1.5 cm from an eraser that goes elsewhere: moved first (the goal order), the marker's
    # fingers would come down on the eraser; moved after it, they have room
    m = instance(CAT["marker-red"], "m", x=-0.2, y=-0.15)
    e = instance(CAT["eraser-cube"], "er", x=0.1, y=-0.1 + 0.01 + 0.015 + 0.025)
    cur = Scene(scene="s", desk=DESK, objects=(m, e))
    goal = cur.with_objects([m.moved(0.1, -0.1), e.moved(-0.15, 0.1)])
    plan = make_plan(cur, goal, robot=PANDA)
    assert [s.object for s in plan.steps] == ["er", "m"]
    assert all(s.check.feasible for s in plan.steps)
    # without a robot the goal order stands (no fingers to make room for)
    assert [s.object for s in make_plan(cur, goal).steps] == ["m", "er"]


def cup_and_eraser(eraser_in_cup: bool = False):
    cup = instance(CAT["pen-cup"], "cup", x=0.1, y=-0.1)
    er = instance(CAT["eraser-cube"], "er", x=0.1 if eraser_in_cup else -0.1, y=-0.1 if eraser_in_cup else -0.25)
    cur = Scene(scene="cup", desk=DESK, objects=(cup, er))
    return cur, cur.with_objects([cup.moved(-0.15, -0.05), er.moved(-0.15, -0.05)])


def test_an_open_cup_too_wide_for_the_hand_is_grasped_by_its_rim():
    from deskorg.robot.profiles import RIM_WALL, grasp_problem

    cur, goal = cup_and_eraser()
    cup = cur.objects[0]
    cands = grasp_candidates(cup, PANDA)
    assert [g.kind for g in cands] == ["top"] * 4 + ["rim"] * 4
    assert all(grasp_problem(cup, PANDA, g) for g in cands[:4])  # 90 mm across: too wide every way
    rim = cands[4]
    assert grasp_problem(cup, PANDA, rim) is None
    assert (rim.width, rim.offset) == (RIM_WALL, pytest.approx(cup.w / 2 - RIM_WALL / 2))
    cup_step, er_step = make_plan(cur, goal, robot=PANDA).steps
    assert (cup_step.object, cup_step.grasp_kind, cup_step.check.feasible) == ("cup", "rim", True)
    assert er_step.grasp_kind == "top" and er_step.check.feasible


def test_a_cup_that_holds_something_at_the_start_is_not_grasped_by_its_rim():
    # the simulator builds a cup holding something at the start as a solid: no finger goes inside it
    cur, goal = cup_and_eraser(eraser_in_cup=True)
    with pytest.raises(PlanError, match="cup.*too_wide"):
        make_plan(cur, goal, robot=PANDA)


def test_the_plan_file_states_a_rim_grasp_with_its_tcp_over_the_wall():
    cur, goal = cup_and_eraser()
    plan = make_plan(cur, goal, robot=PANDA)
    data = json.loads(json.dumps(plan_to_dict(plan)))
    jsonschema.validate(data, SCHEMA)
    rec = data["steps"][0]
    assert rec["grasp"]["kind"] == "rim"
    tcp, pick = rec["grasp"]["pick_tcp"]["position"], rec["pick_pose"]["position"]
    assert math.hypot(tcp[0] - pick[0], tcp[1] - pick[1]) == pytest.approx(0.045 - 0.002, abs=1e-6)
    assert plan_from_dict(data).steps[0].grasp_kind == "rim"
    rec["grasp"]["kind"] = "pinch"
    with pytest.raises(PlanError, match=r"steps\[0\]\.grasp\.kind .pinch. is not 'top', 'rim' or 'upright'"):
        plan_from_dict(data)


@pytest.mark.slow
def test_the_simulated_panda_carries_a_cup_by_its_rim_and_fills_it():
    from deskorg.robot import sim as robotsim

    robotarm = robot_arm()
    if robotarm is None:  # pragma: no cover - the robot extra is not installed
        pytest.skip(ARM_MISSING)
    from deskorg.robot.profiles import RIM_WALL

    assert mjcf.CUP_WALL == RIM_WALL  # the grasp is sized to the wall the simulator builds
    cur, goal = cup_and_eraser()
    r = robotsim.simulate_plan(make_plan(cur, goal, robot=PANDA), robot=PANDA)
    assert [(s.object, s.outcome) for s in r.step_outcomes] == [("cup", "ok"), ("er", "ok")]
    assert r.ok and r.object_problems == {"cup": [], "er": []}
    assert r.errors["cup"] < 0.005
