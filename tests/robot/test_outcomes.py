"""Outcomes that never lie: every step and every object judged in 3-D (position, height, tilt, containment,
support), neighbours watched over the whole move, and a goal that is partial or contradictory never "matches".

Each test here fails on the code before the 3-D judge (main 499c264): there the cup's rim, the touched
marker, the can pushed mid-move and the partial goal all came out ``ok``."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from deskorg.cli import main
from deskorg.core.annotation import annotate
from deskorg.core.annotation import annotate_relations as relations
from deskorg.core.catalogue import instance, load_catalogue
from deskorg.core.domain import Desk, Relations, Scene
from deskorg.robot import collision, judge, steps
from deskorg.robot import sim as robotsim
from deskorg.robot.planfile import write_plan
from deskorg.robot.planner import make_plan
from deskorg.robot.profiles import robot_profile
from tests.helpers import ARM_MISSING, box, robot_arm

DESK = Desk(1.6, 0.9)
CAT = {o.id: o for o in load_catalogue()}
UP = np.eye(3)


def _rot_y(deg):
    a = np.radians(deg)
    return np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])


# --- the judge, without physics -------------------------------------------------------------

def test_the_judge_measures_height_tilt_containment_and_support():
    can = judge.Solid("cylinder", (0.033, 0.06), 2)
    on_desk = judge.Body(can, np.array([0.1, 0.0, 0.06]), UP)
    assert judge.rest_problems(on_desk, (0.1, 0.0), None) == []
    # 2.5 cm off in the plane: misplaced; 3 cm above the desk: unsupported; fallen over: tilted
    assert [c for c, _ in judge.rest_problems(on_desk, (0.125, 0.0), None)] == ["misplaced"]
    floating = judge.Body(can, np.array([0.1, 0.0, 0.09]), UP)
    assert [c for c, _ in judge.rest_problems(floating, (0.1, 0.0), None)] == ["unsupported"]
    fallen = judge.Body(can, np.array([0.1, 0.0, 0.033]), _rot_y(90))
    assert fallen.bottom == pytest.approx(0.0, abs=1e-9)
    assert [c for c, _ in judge.rest_problems(fallen, (0.1, 0.0), None)] == ["tilted"]
    # a lying marker may roll about its own axis, but not stand up
    marker = judge.Solid("cylinder", (0.01, 0.065), 0)
    assert judge.Body(marker, np.zeros(3), UP).tilt_deg() == 0.0
    assert judge.Body(marker, np.zeros(3), _rot_y(-30)).tilt_deg() == pytest.approx(30.0)
    # a hollow cup: inside when below the rim and within the wall, not when across the rim
    cup = judge.Body(judge.Solid("cylinder", (0.045, 0.05), 2, hollow=True, wall=0.004), np.array([0, 0, 0.05]), UP)
    in_cup = judge.Body(judge.Solid("box", (0.025, 0.025, 0.025)), np.array([0.0, 0.0, 0.029]), UP)
    assert judge.rest_problems(in_cup, (0, 0), cup, "cup") == []
    on_rim = judge.Body(marker, np.array([0.0, 0.0, 0.11]), UP)
    found = dict(judge.rest_problems(on_rim, (0, 0), cup, "cup"))
    # on the rim, and lying across it rather than standing in it (a long thin thing IN a cup stands)
    assert sorted(found) == ["not_contained", "tilted"] and "rim" in found["not_contained"]
    # a solid support (a notebook): its bottom on that one's top and its centre over it
    book = judge.Body(judge.Solid("box", (0.075, 0.1, 0.0075)), np.array([0, 0, 0.0075]), UP)
    on_book = judge.Body(judge.Solid("box", (0.025, 0.025, 0.025)), np.array([0.0, 0.05, 0.04]), UP)
    assert judge.rest_problems(on_book, (0.0, 0.05), book, "book") == []
    beside = judge.Body(on_book.solid, np.array([0.0, 0.13, 0.025]), UP)
    assert [c for c, _ in judge.rest_problems(beside, (0.0, 0.13), book, "book")] == ["not_contained"]


# --- the ideal gripper: partial and contradictory goals -------------------------------------

def _four():
    return Scene("four", tuple(box(f"o{i}", -0.6 + 0.4 * i, 0.2, 0.06, 0.06, h=0.05) for i in range(4)), DESK)


def test_a_goal_naming_two_of_four_objects_is_not_reported_as_matching(tmp_path):
    cur = _four()
    goal = Scene("four", (cur.objects[0].moved(-0.6, -0.2), cur.objects[1].moved(-0.2, -0.2)), DESK)
    plan = make_plan(cur, goal)
    result = robotsim.simulate_plan(plan)
    assert result.goal_missing == ("o2", "o3") and not result.ok
    rep = result.report()
    assert {o["id"] for o in rep["objects"]} == {"o0", "o1", "o2", "o3"}  # the whole desk is judged
    write_plan(plan, tmp_path / "plan.json")
    r = CliRunner().invoke(main, ["simulate-robot", str(tmp_path / "plan.json")])
    assert r.exit_code == 1, r.output
    out = " ".join(r.output.split())  # the console wraps lines
    assert "goal relations match" not in out and "names 2 of 4 objects" in out


def test_a_goal_stating_o1_in_o2_and_o2_in_o1_never_matches(tmp_path):
    cur = annotate(_four())
    goal = annotate(cur.with_objects([cur.objects[0].moved(-0.6, -0.2)] + list(cur.objects[1:])))
    rel = relations(goal)
    stated = dict(rel.dir)
    stated[("o1", "o2")] = stated[("o2", "o1")] = "IN"
    bad = goal.with_objects(goal.objects, Relations(rel.quad, stated))
    result = robotsim.simulate_plan(make_plan(cur, bad))
    assert not result.relations_match and not result.ok
    assert any("o1 IN o2 and o2 IN o1" in m for m in result.mismatches)
    write_plan(make_plan(cur, bad), tmp_path / "plan.json")
    r = CliRunner().invoke(main, ["simulate-robot", str(tmp_path / "plan.json")])
    assert r.exit_code == 1 and "contradiction" in " ".join(r.output.split()), r.output


# --- the simulated Panda ----------------------------------------------------------------------

robotarm = robot_arm()
HAVE_ARM = robotarm is not None
arm_only = pytest.mark.skipif(not HAVE_ARM, reason=ARM_MISSING)
PANDA = robot_profile("panda", DESK)


@arm_only
def test_a_lying_marker_planned_in_the_cup_ends_across_its_rim_and_says_so():
    # the reproduction: planned without --robot, executed by the Panda; the marker rests on the rim
    cup = instance(CAT["pen-cup"], "cup", x=0.0, y=0.05)
    mk = instance(CAT["marker-red"], "mk", x=0.2, y=-0.05)
    cur = annotate(Scene("s", (cup, mk), DESK))
    plan = make_plan(cur, annotate(cur.with_objects([cup, mk.moved(0.0, 0.05)])))
    result = robotsim.simulate_plan(plan, robot=PANDA)
    (st,) = result.step_outcomes
    assert st.outcome == "not_contained" and "rim" in st.detail, st.to_dict()
    assert result.errors["mk"] < 0.02  # in the plane it is where it should be: only a 3-D check sees it
    # on the rim, lying across the cup rather than standing in it
    assert sorted(c for c, _ in result.object_problems["mk"]) == ["not_contained", "tilted"] and not result.ok


def _row(item, gap):
    objs = [instance(CAT[item], f"m{i}", x=0.25, y=-0.25 + 0.12 * i) for i in range(2)]
    cur = annotate(Scene("s", tuple(objs), DESK))
    return make_plan(cur, annotate(cur.with_objects([o.moved(-0.05, -0.1 + gap * i) for i, o in enumerate(objs)])))


@arm_only
def test_a_set_down_whose_planned_path_hits_a_neighbour_is_blocked_before_it_runs():
    # cans 9 cm apart along the closing axis (planned without the robot check): the collision check of the
    # planned trajectory sees the finger come down on the first can, and the step is not attempted
    result = robotsim.simulate_plan(_row("soda-can-red", 0.09), robot=PANDA)
    first, second = result.step_outcomes
    assert first.outcome == "ok"
    assert second.outcome == "blocked" and "on the set-down" in second.detail and "would hit m0" in second.detail
    assert result.errors["m0"] < 0.002 and not result.ok  # nothing was touched


@pytest.fixture
def unchecked(monkeypatch):
    """The executor without its collision pre-check: what the watch over the whole move sees on its own."""
    monkeypatch.setattr(collision.PathChecker, "first_hit", lambda self, *a, **k: None)


@arm_only
def test_fingers_that_touch_a_neighbour_make_the_step_touched_not_ok(unchecked):
    # the same cans, executed anyway: a finger brushes the first can (2-3 mm) setting down the second
    result = robotsim.simulate_plan(_row("soda-can-red", 0.09), robot=PANDA)
    first, second = result.step_outcomes
    assert first.outcome == "ok"
    assert second.outcome == "touched" and "m0 touched by" in second.detail, second.to_dict()
    assert not result.ok


@arm_only
def test_a_neighbour_pushed_mid_move_is_knocked_even_when_it_ends_near_its_spot(unchecked):
    # cans 8.5 cm apart: the hand shoves the first can 6 mm while setting the second down; it ends within 2 mm
    # of its goal, which a check at the end alone would call ok
    result = robotsim.simulate_plan(_row("soda-can-red", 0.085), robot=PANDA)
    second = result.step_outcomes[1]
    assert second.outcome == "knocked" and second.moved_neighbours["m0"] > steps.KNOCK_LIMIT, second.to_dict()
    assert result.errors["m0"] < steps.KNOCK_LIMIT


@arm_only
def test_what_is_too_wide_is_reported_too_wide_even_out_of_reach_and_progress_counts_every_step():
    # a mug beyond the arm's reach: before, the outcome read 'unreachable' with detail 'too_wide: 90 mm ...'
    cur = Scene("s", (instance(CAT["mug"], "mug", x=0.7, y=0.35), instance(CAT["soda-can-red"], "can", x=0.1, y=0)),
                DESK)
    plan = make_plan(cur, cur.with_objects([cur.objects[0].moved(0.7, 0.2), cur.objects[1].moved(-0.1, 0.05)]))
    calls = []
    result = robotsim.simulate_plan(plan, robot=PANDA, on_step=lambda n, total: calls.append((n, total)))
    mug = next(s for s in result.step_outcomes if s.object == "mug")
    assert mug.outcome == "too_wide" and mug.detail.startswith("too_wide: 90 mm")
    assert calls == [(1, 2), (2, 2)]
    assert json.loads(json.dumps(result.report()))["step_outcomes"][0]["problems"] is not None


@arm_only
def test_the_arm_executes_the_plan_on_the_true_desk_and_a_perception_error_is_blamed():
    from deskorg.robot.loop import perception_error

    true = instance(CAT["soda-can-red"], "can", x=0.1, y=0.0)
    seen = true.moved(0.1, 0.035)  # perceived 3.5 cm off along the closing axis
    cur = Scene("s", (seen,), DESK)
    plan = make_plan(cur, cur.with_objects([seen.moved(-0.1, 0.1)]), robot=PANDA)
    on_truth = robotsim.simulate_plan(plan, robot=PANDA, world=Scene("s", (true,), DESK))
    (st,) = on_truth.step_outcomes
    assert st.outcome != "ok", st.to_dict()  # the fingers came down on the can's side, not around it
    assert perception_error(seen, true) == "centre seen 35 mm off"
    assert perception_error(true, true) is None
    # a can seen as a box is a perception error too
    cube = box("can", 0.1, 0.0, 0.066, 0.066, h=0.12)
    assert "seen as a box" in perception_error(cube, true)
    with pytest.raises(ValueError, match="same ids"):
        robotsim.simulate_plan(plan, robot=PANDA, world=Scene("s", (box("x", 0, 0),), DESK))


# --- a faithful hand ----------------------------------------------------------------------------

def test_heavy_objects_are_refused_with_the_reason_or_squeezed_for_their_friction():
    from dataclasses import replace

    from deskorg.robot.profiles import grasp_for, grasp_problem

    stapler = instance(CAT["stapler"], "s", x=0.0, y=0.0)
    heavy = replace(stapler, mass=2.5)  # planned feasible before, and it slipped 9 mm
    why = grasp_problem(heavy, PANDA)
    assert why.startswith("too_heavy: 2.50 kg at friction 0.60 needs a 82 N squeeze"), why
    with pytest.raises(Exception, match="too_heavy"):
        cur = Scene("s", (heavy,), DESK)
        make_plan(cur, cur.with_objects([heavy.moved(-0.1, 0.1)]), robot=PANDA)
    # 1 kg at friction 0.6 holds with a squeeze for 4x its weight; the same at friction 0.15 needs more than 70 N
    kilo = replace(stapler, mass=1.0)
    assert grasp_problem(kilo, PANDA) is None and grasp_for(kilo, PANDA).force == pytest.approx(32.7)
    slippery = replace(kilo, extra={**kilo.extra, "friction": 0.15})
    assert grasp_problem(slippery, PANDA).startswith("too_heavy: 1.00 kg at friction 0.15")


@arm_only
def test_the_simulated_hand_is_the_standard_franka_hand_and_friction_has_no_floor():
    from deskorg.robot.mjcf import PAD_END, build_world

    assert PANDA.pad_depth == pytest.approx(PAD_END) and PAD_END == pytest.approx(0.008)
    # a 2 cm marker is grasped with the TCP at its middle, the pads ending 2 mm above the desk
    from deskorg.robot.profiles import grasp_for

    marker = instance(CAT["marker-red"], "m", x=0.1, y=0.0)
    assert grasp_for(marker, PANDA).tcp_height == pytest.approx(0.010)
    slippery = {"box": 0.1}
    cur = Scene("s", (box("box", 0.1, 0.0, 0.05, 0.05, h=0.05),), DESK)
    mujoco = robotsim.import_mujoco()
    w = build_world(mujoco, cur, PANDA, slippery, {})
    m, d = w.model, w.data
    # the fingertips, open, at rest: the pads' lowest point is PAD_END beyond the TCP along the tool axis
    mujoco.mj_forward(m, d)
    site = w.site["panda"]
    axis = d.site_xmat[site].reshape(3, 3)[:, 2]
    reach = []
    for g in range(m.ngeom):
        if "finger" in m.body(m.geom_bodyid[g]).name and m.geom_contype[g]:
            rot = d.geom_xmat[g].reshape(3, 3)
            corners = [d.geom_xpos[g] + rot @ (np.array(sg) * m.geom_size[g]) for sg in np.ndindex(2, 2, 2)
                       for sg in [tuple(2 * np.array(sg) - 1)]]
            reach.append(max(float((c - d.site_xpos[site]) @ axis) for c in corners))
    assert max(reach) == pytest.approx(PAD_END, abs=1e-4)
    for _ in range(50):
        mujoco.mj_step(m, d)
    fr = [d.contact.friction[i][0] for i in range(d.ncon)
          if {m.geom(d.contact.geom[i][0]).name, m.geom(d.contact.geom[i][1]).name} & {"desk"}]
    assert fr and all(f == pytest.approx(0.1) for f in fr)  # the desk's 1.0 is no floor any more


@arm_only
def test_the_path_checker_sees_an_arm_trajectory_hit_an_object_before_it_runs():
    import mink

    from deskorg.robot.controller import ArmController
    from deskorg.robot.ik import ArmIK
    from deskorg.robot.mjcf import build_world

    mujoco = robotsim.import_mujoco()
    base = PANDA.arms[0].base
    # a 40 cm tall box right where the hand hovers in its ready pose (0.45 m in front of the base, 0.35 m up)
    tower = box("tower", base.x, base.y + 0.45, 0.08, 0.08, h=0.40)
    for scene, hit in ((Scene("s", (box("far", 0.6, 0.3, h=0.05),), DESK), False), (Scene("s", (tower,), DESK), True)):
        w = build_world(mujoco, scene, PANDA, {}, {})
        ik = ArmIK(mujoco, mink, PANDA.arms[0])
        w.data.qpos[w.qadr["panda"]] = ik.park
        w.data.ctrl[w.act["panda"]] = ik.park
        mujoco.mj_forward(w.model, w.data)
        ctl = ArmController(w, {"panda": ik}, mink)
        found = ctl.checker.first_hit("panda", [ctl._joint_path("panda", ik.ready)])
        assert (found is not None) == hit, found
        if hit:
            assert "would hit tower" in found[1]
            z0 = float(w.data.xpos[w.bid["tower"]][2])
            why = ctl.home("panda")  # refuses rather than sweeping through it
            assert why is not None and "would hit tower" in why
            assert abs(float(w.data.xpos[w.bid["tower"]][2]) - z0) < 1e-3
