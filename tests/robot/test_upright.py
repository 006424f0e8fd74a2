"""A writing tool stood upright in a cup: grasped across near one end, the hand turned level so that the tool hangs
straight down, lowered into the cup and let go (planner verdict, heights, the 3-D judge, the level hand's reach,
the plan file, and the simulated Panda doing it with its exported motion replayed on the real kinematics)."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import jsonschema
import numpy as np
import pytest

from deskorg.core.annotation import annotate
from deskorg.core.catalogue import instance, load_catalogue
from deskorg.core.domain import Desk, Scene
from deskorg.robot.judge import Body, Solid, lean_limit, rest_problems
from deskorg.robot.planfile import plan_from_dict, plan_to_dict
from deskorg.robot.planner import make_plan
from deskorg.robot.profiles import (
    HAND_HALF_WIDTH,
    UPRIGHT_END,
    UPRIGHT_MAX_Z,
    grasp_for,
    lying_tool,
    primitive,
    robot_profile,
    tcp_xy,
    upright_heights,
)
from tests.helpers import ARM_MISSING, robot_arm

SCHEMA = json.loads((Path(__file__).resolve().parents[2] / "docs" / "plan.schema.json").read_text())
DESK = Desk(1.6, 0.9)
CAT = {o.id: o for o in load_catalogue()}
PANDA = robot_profile("panda", DESK)


def into_cup(item="marker-red", at=(0.15, -0.05), cup_at=(-0.1, -0.1)):
    """A lying ``item`` and an open pen cup; the goal stands it IN the cup (its catalogue ``upright`` footprint)."""
    cup = instance(CAT["pen-cup"], "cup", x=cup_at[0], y=cup_at[1])
    tool = instance(CAT[item], "t", x=at[0], y=at[1])
    up = CAT[item].extra["upright"]
    cur = annotate(Scene(scene="cup", desk=DESK, objects=(cup, tool)))
    return cur, annotate(cur.with_objects([cup, replace(tool, w=up[0], d=up[1]).moved(cup.x, cup.y)]))


@pytest.mark.parametrize("item", ["marker-red", "pencil"])
def test_the_planner_stands_a_lying_writing_tool_upright_held_near_its_end(item):
    cur, goal = into_cup(item)
    (step,) = make_plan(cur, goal, robot=PANDA).steps
    assert step.grasp_kind == "upright" and step.check.feasible
    tool = cur.objects[1]
    assert lying_tool(tool) and not lying_tool(goal.objects[1])
    g = grasp_for(tool, PANDA, step.grasp_turn, "upright")
    # across the tool (as a top-down grasp) and UPRIGHT_END from one of its ends
    p = primitive(tool)
    tx, ty = tcp_xy(tool.x, tool.y, g)
    assert math.hypot(tx - tool.x, ty - tool.y) == pytest.approx(p.length / 2 - UPRIGHT_END, abs=1e-6)
    assert abs(math.cos(g.axis_yaw - p.yaw)) < 1e-9  # closing across the long side


def test_a_lying_tool_on_the_desk_is_moved_as_before():
    # not into a cup: a top-down pick and place
    tool = instance(CAT["marker-red"], "t", x=0.15, y=-0.05)
    cur = Scene(scene="s", desk=DESK, objects=(tool,))
    (step,) = make_plan(cur, cur.with_objects([tool.moved(0.0, -0.1)]), robot=PANDA).steps
    assert step.grasp_kind == "top"


@pytest.mark.parametrize("item", ["marker-red", "pencil"])
def test_the_heights_keep_the_hand_over_the_rim_and_let_go_inside_the_cup(item):
    tool = instance(CAT[item], "t", x=0.0, y=0.0)
    length = primitive(tool).length
    rim, floor = 0.10, 0.004
    over, release, out = upright_heights(tool, rim, floor)
    hang = length - UPRIGHT_END
    assert over - hang > rim  # the hanging tool clears the rim coming over the cup
    assert release - HAND_HALF_WIDTH > rim  # the level hand stays above the rim
    assert floor < release - hang < rim - 0.01  # let go with its bottom inside the cup
    assert out >= floor + length + 0.02  # the open fingers rise clear of its top before turning down
    # something taller already standing in it lifts the hand over that too
    assert upright_heights(tool, rim, floor, 0.2)[1] - HAND_HALF_WIDTH > 0.2


def _cup(at=(0.0, 0.0)):
    return Body(Solid("cylinder", (0.045, 0.05), 2, True, 0.004), np.array([*at, 0.05]), np.eye(3))


def _pen(lean_deg: float, bottom: float = 0.004, x: float = 0.0):
    """A 130 mm marker (a lying cylinder's solid, axis x) stood up and leaning by ``lean_deg`` about y."""
    a = -math.radians(90 - lean_deg)  # about y: the body's x axis to (sin lean, 0, cos lean), leaning towards +x
    rot = np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])
    centre = np.array([x, 0.0, 0.0]) + rot[:, 0] * 0.065
    b = Body(Solid("cylinder", (0.01, 0.065), 0), centre, rot)
    return replace(b, pos=b.pos + np.array([0, 0, bottom - b.bottom]))


def test_one_set_down_description_gives_the_planner_and_the_executor_the_same_heights():
    from deskorg.robot.steps import NEAR, SetDown

    # top-down: from the carry height down to the set-down and back up to it
    over, fast, low, back = SetDown(False, 0.05).heights(0.3)
    assert (over, fast, low, *back) == pytest.approx((0.3, 0.05 + NEAR, 0.05, 0.05 + NEAR, 0.3))
    assert SetDown(False, 0.28).heights(0.3)[1] == 0.3  # the fast stretch never starts above the carry
    # level over a cup: over it, down to the release, back up to out
    over, fast, low, back = SetDown(True, 0.05, 0.32, 0.25, 0.36).heights(0.3)
    assert (over, fast, low, *back) == pytest.approx((0.32, 0.25 + NEAR, 0.25, 0.25 + NEAR, 0.36))
    assert SetDown(True, 0.05).how(0.3) == "standing it upright" and SetDown(False, 0.05).how(0.3) == "carry 300 mm up"


def test_the_judge_takes_a_pen_standing_or_leaning_in_its_cup_as_in_it_and_one_across_the_rim_as_not():
    cup = _cup()
    assert 35 < lean_limit(cup) < 45
    assert rest_problems(_pen(0.0), (0.0, 0.0), cup, "cup") == []
    assert rest_problems(_pen(30.0, x=-0.03), (0.0, 0.0), cup, "cup") == []
    kinds = [k for k, _ in rest_problems(_pen(80.0, bottom=0.1), (0.0, 0.0), cup, "cup")]
    assert "tilted" in kinds and "not_contained" in kinds
    # on the desk a pen still lies: standing it up there is tilted
    assert [k for k, _ in rest_problems(_pen(0.0, bottom=0.0), (0.0, 0.0), None)] == ["tilted"]


def test_a_pen_standing_in_its_cup_is_reported_tilted_by_its_lean_not_by_lying():
    from deskorg.robot.judge import tilt_deg

    cup = _cup()
    # the report's (and the CLI's) tilt: 20 deg off the vertical standing in the cup; it said 70 (off lying flat)
    assert tilt_deg(_pen(20.0), cup) == pytest.approx(20.0, abs=1e-6)
    assert _pen(20.0).tilt_deg() == pytest.approx(70.0, abs=1e-6)
    assert tilt_deg(_pen(90.0, bottom=0.0), None) == pytest.approx(0.0, abs=1e-6)  # lying on the desk


def test_a_pen_lying_in_a_tray_is_still_held_to_its_target():
    # a hollow box (a tray, 30 x 20 cm, 3 cm deep), not a cup: the pen lies in it 6 cm from where it should
    tray = Body(Solid("box", (0.15, 0.10, 0.015), 2, True, 0.004), np.array([0.0, 0.0, 0.015]), np.eye(3))
    pen = Body(Solid("cylinder", (0.01, 0.065), 0), np.array([0.06, 0.0, 0.014]), np.eye(3))
    assert [k for k, _ in rest_problems(pen, (0.0, 0.0), tray, "tray")] == ["misplaced"]
    assert rest_problems(replace(pen, pos=np.array([0.005, 0.0, 0.014])), (0.0, 0.0), tray, "tray") == []


def test_a_short_thing_lying_on_a_cup_s_floor_is_judged_as_set_down():
    # a 6 cm USB stick (long and thin, but shorter than the cup's 82 mm inside) lying flat in the cup: in it, not
    # "leaning 90 deg"; 5 cm off its target it is misplaced
    cup = _cup()
    stick = Body(Solid("box", (0.03, 0.01, 0.005)), np.array([0.0, 0.0, 0.009]), np.eye(3))
    assert rest_problems(stick, (0.0, 0.0), cup, "cup") == []
    assert [k for k, _ in rest_problems(stick, (0.05, 0.0), cup, "cup")] == ["misplaced"]


def test_the_plan_file_states_an_upright_grasp_and_reads_it_back():
    cur, goal = into_cup()
    data = json.loads(json.dumps(plan_to_dict(make_plan(cur, goal, robot=PANDA))))
    jsonschema.validate(data, SCHEMA)
    assert data["steps"][0]["grasp"]["kind"] == "upright"
    assert plan_from_dict(data).steps[0].grasp_kind == "upright"
    # place_tcp is where the level hand lets the tool go (it was the top-down pose over the cup, a pose the hand
    # never takes): over the tool's goal at the planner's release height, the TCP's x up (the tool hangs below)
    plan = make_plan(cur, goal, robot=PANDA)
    (s,) = plan.steps
    rel = data["steps"][0]["grasp"]["place_tcp"]
    assert rel["position"] == pytest.approx([s.place.x, s.place.y, s.check.release], abs=1e-6)
    assert s.check.release > goal.objects[0].h  # above the cup's rim
    x, y, z, w = rel["orientation"]
    assert 2 * (x * z - w * y) == pytest.approx(1.0, abs=1e-6)


@pytest.mark.slow
def test_the_level_hand_reaches_over_the_reach_ring_up_to_its_height_limit():
    robotarm = robot_arm()
    if robotarm is None:  # pragma: no cover - the robot extra is not installed
        pytest.skip(ARM_MISSING)
    import mink

    from deskorg.robot import ik as robotik
    from deskorg.robot.poses import Pose
    from deskorg.robot.profiles import Arm
    from deskorg.robot.sim import import_mujoco

    ik = robotik.ArmIK(import_mujoco(), mink, Arm("p", "p", Pose(0.0, 0.0, 0.0, 0.0)))
    for bearing in (-60, 0, 60):
        b = math.radians(bearing)
        for r in (PANDA.min_reach, PANDA.reach):
            for z in (0.15, UPRIGHT_MAX_Z):
                x, y = r * math.cos(b), r * math.sin(b)
                worst = min(ik.trial([(robotik.tool_target(mink, x, y, z + 0.1, yw), 0.3),
                                      (robotik.tool_level(mink, x, y, z, b + math.pi / 2), 0.3)])
                            for yw in (b + math.pi / 2, b - math.pi / 2))
                assert worst <= 0.001, (bearing, r, z, worst)


@pytest.mark.slow
@pytest.mark.parametrize("item", ["marker-red", "pencil"])
def test_the_simulated_panda_stands_it_in_the_cup_and_its_motion_replays_on_the_real_kinematics(item):
    robotarm = robot_arm()
    if robotarm is None:  # pragma: no cover - the robot extra is not installed
        pytest.skip(ARM_MISSING)
    from deskorg.robot import franka
    from deskorg.robot import sim as robotsim
    from deskorg.robot.planfile import tcp_in_desk

    cur, goal = into_cup(item)
    plan = make_plan(cur, goal, robot=PANDA)
    r = robotsim.simulate_plan(plan, robot=PANDA)
    (out,) = r.step_outcomes
    assert out.outcome == "ok", out.detail
    assert r.ok and r.relations_match and r.object_problems == {"cup": [], "t": []}
    # its lean in the cup, as the report and the CLI say it (they said ~70 deg, off lying flat)
    assert r.tilt_deg["t"] < 30 and {o["id"]: o["tilt_deg"] for o in r.report()["objects"]}["t"] < 30
    # MuJoCo's own state: the tool's bottom inside the cup, its long axis near vertical
    sim = r.final["t"]
    assert math.hypot(sim[0] - goal.objects[0].x, sim[1] - goal.objects[0].y) < 0.04
    segs = plan_to_dict(plan, r.motions)["steps"][0]["motion"]["segments"]
    level = [s for s in segs if s["type"] == "linear" and s["name"] in ("descent to the place", "set-down")]
    assert level, [s["name"] for s in segs]
    for s in level + [s for s in segs if s["type"] == "linear"]:
        q = np.array([p["positions"] for p in s["points"]])
        assert np.all(q >= franka.LOWER - 1e-9) and np.all(q <= franka.UPPER + 1e-9)
        where, quat = tcp_in_desk(PANDA.arms[0].base, q[-1])
        tgt = s["target_tcp"]
        assert math.dist(tgt["position"], (where.x, where.y, where.z)) < 0.001, s["name"]
        dot = min(1.0, abs(sum(a * b for a, b in zip(tgt["orientation"], quat))))
        assert 2 * math.degrees(math.acos(dot)) < 1.0, s["name"]
    # the plan file's place_tcp is the release the simulated hand ran (its set-down's target, drawn in to the cup's
    # axis as the cup stands: within 2 cm and 5 deg)
    rel = plan_to_dict(plan)["steps"][0]["grasp"]["place_tcp"]
    setdown = level[-1]["target_tcp"]
    assert math.dist(rel["position"], setdown["position"]) < 0.02
    dot = min(1.0, abs(sum(a * b for a, b in zip(rel["orientation"], setdown["orientation"]))))
    assert 2 * math.degrees(math.acos(dot)) < 5.0
    # the level moves point the tool axis sideways: x up, so the tool hangs below the fingers
    tgt = level[-1]["target_tcp"]["orientation"]
    x, y, z, w = tgt
    x_axis_z = 2 * (x * z - w * y)
    assert x_axis_z == pytest.approx(1.0, abs=1e-3)
