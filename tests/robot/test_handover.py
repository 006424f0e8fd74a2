"""Hand-overs between the two arms of ``panda-pair``: planned where neither arm reaches both ends of a move, written
to the plan file (kind ``handover``, schema-validated, read back) and simulated leg by leg in MuJoCo."""

from __future__ import annotations

import json
import math
from pathlib import Path

import jsonschema
import pytest

from deskorg.core.catalogue import instance, load_catalogue
from deskorg.core.domain import Desk, Scene
from deskorg.robot.handover import HANDOVER, handover_arms
from deskorg.robot.planfile import plan_from_dict, plan_to_dict
from deskorg.robot.planner import PlanError, make_plan, step_problems
from deskorg.robot.profiles import grasp_for, reaches, robot_profile
from tests.helpers import ARM_MISSING, robot_arm

SCHEMA = json.loads((Path(__file__).resolve().parents[2] / "docs" / "plan.schema.json").read_text())
DESK = Desk(1.6, 0.9)
CAT = {o.id: o for o in load_catalogue()}
PAIR = robot_profile("panda-pair", DESK)
# the near arm (left, base at y = -0.55) reaches the start, only the far one (right, y = +0.55) the goal
START, GOAL = (0.35, -0.35), (0.35, 0.35)


def across(item="soda-can-red", others=()):
    cur = Scene(scene="across", desk=DESK, objects=(instance(CAT[item], "obj", x=START[0], y=START[1]), *others))
    return cur, cur.with_objects([cur.objects[0].moved(*GOAL), *others])


def test_a_move_neither_arm_does_alone_is_planned_as_a_handover_through_a_spot_both_reach():
    cur, goal = across()
    plan = make_plan(cur, goal, robot=PAIR)
    give, take = plan.steps
    assert (give.kind, take.kind) == (HANDOVER, "goal")
    assert (give.check.arm, take.check.arm) == ("left", "right")
    assert give.check.feasible and take.check.feasible
    # the first leg ends where the second starts, on the desk, where both arms reach the grasp
    assert (give.place.x, give.place.y, give.place.z) == (take.pick.x, take.pick.y, take.pick.z)
    g = grasp_for(cur.objects[0], PAIR)
    assert all(reaches(a, PAIR, take.pick.x, take.pick.y, g.tcp_height) for a in PAIR.arms)
    assert (take.place.x, take.place.y) == GOAL
    assert step_problems(cur, goal, plan.steps) == []


def test_no_handover_where_one_arm_does_the_whole_move_or_for_one_arm():
    cur = Scene(scene="s", desk=DESK, objects=(instance(CAT["soda-can-red"], "obj", x=0.1, y=-0.2),))
    plan = make_plan(cur, cur.with_objects([cur.objects[0].moved(-0.1, -0.15)]), robot=PAIR)
    assert [s.kind for s in plan.steps] == ["goal"]
    assert handover_arms(PAIR, cur.objects[0], plan.steps[0]) == []
    cur, goal = across()
    with pytest.raises(PlanError, match="unreachable"):
        make_plan(cur, goal, robot=robot_profile("panda", DESK))


def test_the_handover_spot_keeps_clear_of_the_desk_s_objects():
    # books across the middle band where both arms reach: the spot must avoid them, with finger room
    books = tuple(instance(CAT["notebook"], f"book{i}", x=x, y=0.0) for i, x in enumerate((0.2, 0.4)))
    cur, goal = across(others=books)
    give, take = make_plan(cur, goal, robot=PAIR).steps
    spot = cur.objects[0].moved(give.place.x, give.place.y)
    for b in books:
        assert spot.x + spot.w / 2 + PAIR.finger_clearance <= b.x - b.w / 2 + 1e-9 or \
            spot.x - spot.w / 2 - PAIR.finger_clearance >= b.x + b.w / 2 - 1e-9 or \
            abs(spot.y - b.y) >= (spot.d + b.d) / 2 + PAIR.finger_clearance - 1e-9
    assert give.check.feasible and take.check.feasible


def test_a_move_whose_pick_no_arm_reaches_is_still_refused_with_the_reason():
    cur = Scene(scene="s", desk=DESK, objects=(instance(CAT["soda-can-red"], "obj", x=0.74, y=0.0),))
    with pytest.raises(PlanError, match="no arm reaches both"):
        make_plan(cur, cur.with_objects([cur.objects[0].moved(0.35, 0.35)]), robot=PAIR)


def test_a_handover_plan_file_validates_and_reads_back():
    cur, goal = across()
    plan = make_plan(cur, goal, robot=PAIR)
    data = json.loads(json.dumps(plan_to_dict(plan)))
    jsonschema.validate(data, SCHEMA)
    assert [(s["kind"], s["arm"]) for s in data["steps"]] == [("handover", "left"), ("goal", "right")]
    back = plan_from_dict(data)
    assert [(s.kind, s.pick, s.place) for s in back.steps] == [(s.kind, s.pick, s.place) for s in plan.steps]


@pytest.mark.slow
def test_a_handover_is_simulated_leg_by_leg_and_judged_in_3d():
    from deskorg.robot import sim as robotsim

    robotarm = robot_arm()
    if robotarm is None:  # pragma: no cover - the robot extra is not installed
        pytest.skip(ARM_MISSING)
    cur, goal = across()
    plan = make_plan(cur, goal, robot=PAIR)
    r = robotsim.simulate_plan(plan, robot=PAIR)
    assert [(s.arm, s.outcome) for s in r.step_outcomes] == [("left", "ok"), ("right", "ok")]
    assert r.ok and r.object_problems["obj"] == []
    x, y, _ = r.final["obj"]
    assert math.hypot(x - GOAL[0], y - GOAL[1]) < 0.01


def test_a_swap_the_robot_cannot_set_aside_is_refused_naming_the_step_and_why():
    # two cans swap places, one of them beyond every arm's reach: no buffer spot serves the robot, so the plan sets
    # one aside on a free spot all the same and refuses naming that step (and not only "no buffer spot")
    a = instance(CAT["soda-can-red"], "a", x=0.74, y=0.0)
    b = instance(CAT["soda-can-blue"], "b", x=0.62, y=0.0)
    cur = Scene(scene="swap", desk=DESK, objects=(a, b))
    goal = cur.with_objects([a.moved(0.62, 0.0), b.moved(0.74, 0.0)])
    with pytest.raises(PlanError, match=r"step 1 \(buffer move of \w\) cannot be executed by panda-pair: "
                                        "unreachable") as e:
        make_plan(cur, goal, robot=PAIR)
    assert "no free buffer spot" not in str(e.value)


def test_the_plan_command_says_how_many_handovers_it_planned(tmp_path):
    from click.testing import CliRunner

    from deskorg.cli import main
    from deskorg.core.scenefile import write_scenes

    cur, goal = across()
    write_scenes([cur], tmp_path / "now.jsonl")
    write_scenes([goal], tmp_path / "goal.jsonl")
    r = CliRunner().invoke(main, ["plan", "--current", str(tmp_path / "now.jsonl"), "--goal",
                                  str(tmp_path / "goal.jsonl"), "--robot", "panda-pair", "-o",
                                  str(tmp_path / "plan.json")])
    assert r.exit_code == 0, r.output
    assert "planned 2 steps (1 hand-over between the arms," in " ".join(r.output.split())
    steps = json.loads((tmp_path / "plan.json").read_text())["steps"]
    assert [s["kind"] for s in steps] == ["handover", "goal"]
