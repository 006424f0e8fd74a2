"""The pick-and-place planner: ordering, buffers, errors, frames and the plan file."""

from __future__ import annotations

import dataclasses
import json
import math

import pytest
import yaml
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from deskorg.cli import main
from deskorg.core.domain import Desk, Scene
from deskorg.core.geometry import overlap_area
from deskorg.core.scenefile import write_scenes
from deskorg.robot.planfile import plan_from_dict, plan_to_dict, read_plan, write_plan
from deskorg.robot.planner import PlanError, make_plan
from deskorg.robot.poses import Pose, base_to_desk, desk_to_base, parse_pose
from tests.helpers import box

DESK = Desk(1.6, 0.9)


def scene(*objs, desk=DESK, sid="s1") -> Scene:
    return Scene(scene=sid, objects=tuple(objs), desk=desk)


def replay(current: Scene, goal: Scene, plan, tol=0.005):
    """An independent replay of the plan: returns final centres; asserts every place is clear and on the desk."""
    fp = {o.id: o for o in current.objects}
    tgt = {o.id: o for o in goal.objects}
    for s in plan.steps:
        here = fp[s.object]
        assert math.hypot(here.x - s.pick.x, here.y - s.pick.y) <= tol, f"pick of {s.object} is not where it is"
        at_goal = math.hypot(s.place.x - tgt[s.object].x, s.place.y - tgt[s.object].y) <= tol
        new = (tgt[s.object] if at_goal else here).moved(s.place.x, s.place.y)
        assert current.desk.contains(new.x, new.y, new.w, new.d), f"{s.object} set down off the desk"
        for oid, o in fp.items():
            if oid != s.object and overlap_area(new, o) > 1e-9:
                # Only allowed: IN its goal container, which is already at its goal.
                g = tgt[oid]
                assert at_goal and overlap_area(new, g) >= 0.5 * new.w * new.d and new.w * new.d < g.w * g.d, \
                    f"{s.object} set down overlapping {oid}"
                assert math.hypot(o.x - g.x, o.y - g.y) <= tol
        fp[s.object] = new
    return {oid: (o.x, o.y) for oid, o in fp.items()}


def test_two_objects_swapping_places_go_through_a_buffer_spot():
    cur = scene(box("a", 0.3, 0.2), box("b", -0.3, 0.2), box("c", 0.5, -0.3))
    goal = scene(box("a", -0.3, 0.2), box("b", 0.3, 0.2), box("c", 0.5, -0.3))
    plan = make_plan(cur, goal)
    assert [s.kind for s in plan.steps] == ["buffer", "goal", "goal"]
    assert plan.steps[0].object == plan.steps[2].object
    assert plan.unchanged == ("c",)  # already at its goal: left alone
    final = replay(cur, goal, plan)
    assert all(math.dist(final[o.id], (o.x, o.y)) <= 0.005 for o in goal.objects)
    assert plan.final_positions()["a"] == pytest.approx((-0.3, 0.2))


def test_a_three_cycle_needs_one_buffer_move_only():
    cur = scene(box("a", 0.3, 0.2), box("b", -0.3, 0.2), box("c", 0.0, -0.3))
    goal = scene(box("a", -0.3, 0.2), box("b", 0.0, -0.3), box("c", 0.3, 0.2))
    plan = make_plan(cur, goal)
    assert len(plan.steps) == 4 and sum(s.kind == "buffer" for s in plan.steps) == 1
    replay(cur, goal, plan)


def test_objects_within_tolerance_are_left_alone_and_others_move_directly():
    cur = scene(box("a", 0.3, 0.2), box("b", -0.3, 0.2))
    goal = scene(box("a", 0.303, 0.2), box("b", -0.3, -0.2))
    plan = make_plan(cur, goal, tolerance=0.005)
    assert [(s.object, s.kind) for s in plan.steps] == [("b", "goal")]
    assert make_plan(cur, goal, tolerance=0.001).steps[0].object == "a"


def test_container_goes_first_and_what_goes_in_it_is_set_on_top():
    cup = box("cup", 0.3, 0.2, 0.09, 0.09, h=0.1)
    pen = box("pen", -0.2, -0.2, 0.02, 0.02, h=0.13)
    cur = scene(pen, cup)
    goal = scene(pen.moved(-0.4, -0.3), cup.moved(-0.4, -0.3))
    plan = make_plan(cur, goal)
    assert [s.object for s in plan.steps] == ["cup", "pen"]
    assert plan.steps[1].place.z == pytest.approx(0.1 + 0.13 / 2)
    # The carry clears the tallest object on the desk by the clearance.
    assert plan.steps[0].approach >= 0.13 + 0.02 - 1e-9
    replay(cur, goal, plan)


def test_an_item_already_on_the_containers_goal_spot_makes_way_for_it():
    cup = box("cup", 0.3, 0.2, 0.09, 0.09, h=0.1)
    pen = box("pen", -0.2, -0.2, 0.02, 0.02, h=0.13)
    plan = make_plan(scene(cup, pen), scene(cup.moved(-0.2, -0.2), pen))
    assert [(s.object, s.kind) for s in plan.steps] == [("pen", "buffer"), ("cup", "goal"), ("pen", "goal")]


def test_contents_come_off_before_their_container_moves():
    cup = box("cup", 0.3, 0.2, 0.09, 0.09, h=0.1)
    pen = box("pen", 0.3, 0.2, 0.02, 0.02, h=0.13)
    cur = scene(cup, pen)
    goal = scene(cup.moved(-0.3, -0.2), pen.moved(-0.3, -0.2))
    plan = make_plan(cur, goal)
    assert [(s.object, s.kind) for s in plan.steps] == [("pen", "buffer"), ("cup", "goal"), ("pen", "goal")]
    assert plan.steps[0].pick.z == pytest.approx(0.1 + 0.13 / 2)  # picked from the top of the cup


def test_unreachable_goals_are_refused_with_every_reason():
    cur = scene(box("a", 0.3, 0.2), box("b", -0.3, 0.2))
    goal = scene(box("a", 0.76, 0.2), box("b", -0.3, 0.2), box("z", 0.0, 0.0))
    with pytest.raises(PlanError) as e:
        make_plan(cur, goal, where=("now.jsonl", "goal.jsonl"))
    msg = str(e.value)
    assert "goal.jsonl scene s1 object z: is in the goal but missing from the current desk" in msg
    assert "object a: goal footprint x 0.710..0.810" in msg and "off the 1.6 x 0.9 desk" in msg
    assert len(e.value.problems) == 2


def test_a_goal_naming_other_objects_under_the_same_ids_is_refused():
    # e.g. a goal organised from another scene whose objects happen to use the same ids
    cur = scene(box("a", 0.3, 0.2), box("b", -0.3, 0.2))
    goal = scene(dataclasses.replace(box("a", 0.3, -0.2), name="mouse"), box("b", -0.3, -0.2))
    with pytest.raises(PlanError) as e:
        make_plan(cur, goal, where=("now.jsonl", "goal.jsonl"))
    assert len(e.value.problems) == 1
    assert "goal.jsonl scene s1 object a: name 'mouse' differs from the current desk's 'a'" in str(e.value)


def test_two_objects_sent_to_one_spot_are_refused():
    cur = scene(box("a", 0.3, 0.2), box("b", -0.3, 0.2))
    goal = scene(box("a", 0.0, 0.2), box("b", 0.05, 0.2))
    with pytest.raises(PlanError, match="objects a and b are sent to one spot"):
        make_plan(cur, goal)


def test_no_free_buffer_spot_is_a_clear_error():
    tiny = Desk(0.22, 0.1)
    cur = scene(box("a", -0.055, 0), box("b", 0.055, 0), desk=tiny)
    goal = scene(box("a", 0.055, 0), box("b", -0.055, 0), desk=tiny)
    with pytest.raises(PlanError, match="no free buffer spot on the 0.22 x 0.1 desk"):
        make_plan(cur, goal)


def test_desk_pose_writes_robot_frame_poses_and_reads_back_to_the_desk_frame():
    p = Pose(0.5, 0.1, 0.72, math.pi / 2)
    q = desk_to_base(Pose(0.2, 0.0, 0.05), p)
    assert (q.x, q.y, q.z, q.yaw) == pytest.approx((0.5, 0.3, 0.77, math.pi / 2))
    back = base_to_desk(q, p)
    assert (back.x, back.y, back.z, back.yaw) == pytest.approx((0.2, 0.0, 0.05, 0.0), abs=1e-12)
    cur = scene(box("a", 0.3, 0.2), box("b", -0.3, 0.2))
    goal = scene(box("a", -0.3, 0.2), box("b", 0.3, 0.2))
    plan = make_plan(cur, goal, desk_pose=p)
    data = json.loads(json.dumps(plan_to_dict(plan)))
    assert data["frame"] == "robot" and data["desk_pose"]["yaw"] == pytest.approx(math.pi / 2)
    s0 = data["steps"][0]["pick"]
    assert (s0["x"], s0["y"]) == pytest.approx((0.5 - 0.2, 0.1 + 0.3))  # desk (0.3, 0.2) rotated by 90 deg
    again = plan_from_dict(data)
    for a, b in zip(again.steps, plan.steps):
        assert (a.place.x, a.place.y, a.place.z) == pytest.approx((b.place.x, b.place.y, b.place.z), abs=1e-5)


def test_parse_pose_names_the_bad_text():
    assert parse_pose("1, 2,3,0.5") == Pose(1, 2, 3, 0.5)
    with pytest.raises(ValueError, match="desk pose '1,2,3' is not 'x,y,z,yaw'"):
        parse_pose("1,2,3")


@pytest.mark.parametrize("suffix", [".json", ".yaml"])
def test_plan_file_round_trips_and_reads_without_deskorg(tmp_path, suffix):
    cup = box("cup", 0.3, 0.2, 0.09, 0.09, h=0.1, mass=0.12)
    cur = scene(cup, box("b", -0.3, 0.2))
    goal = scene(cup.moved(-0.3, 0.2), box("b", 0.3, 0.2))
    plan = make_plan(cur, goal)
    path = tmp_path / f"plan{suffix}"
    write_plan(plan, path)
    raw = json.loads(path.read_text()) if suffix == ".json" else yaml.safe_load(path.read_text())
    assert raw["format"] == "deskorg-plan" and raw["frame"] == "desk"
    assert [s["object"] for s in raw["steps"]] == [s.object for s in plan.steps]
    objs = {o["id"]: o for o in raw["objects"]}
    assert objs["cup"]["h"] == 0.1 and objs["cup"]["mass"] == 0.12 and objs["b"]["defaults"] == ["h", "mass"]
    again = read_plan(path)
    assert again.steps == plan.steps and again.current == plan.current and again.goal == plan.goal


def _good_plan_dict():
    cur = scene(box("a", 0.3, 0.2), box("b", -0.3, 0.2), box("c", 0.3, -0.2))
    goal = scene(box("a", -0.3, -0.2), box("b", 0.0, 0.2), box("c", 0.3, -0.2))
    return json.loads(json.dumps(plan_to_dict(make_plan(cur, goal))))


def test_a_plan_setting_two_objects_on_one_spot_is_refused_whole():
    bad = _good_plan_dict()
    first, second = bad["steps"][0], bad["steps"][1]
    second["place"] = dict(first["place"])  # b goes where a was just put
    second["place_pose"] = dict(first["place_pose"])  # (the v2 record beside it agrees)
    with pytest.raises(PlanError) as e:
        plan_from_dict(bad, "bad.json")
    msg = str(e.value)
    assert "bad.json scene s1 object b: steps[1] (step 2): place (-0.300, -0.200) overlaps object a" in msg
    assert "object b: ends at (-0.300, -0.200), not at its goal (0.000, 0.200)" in msg


def test_a_plan_whose_goal_sends_two_objects_to_one_spot_is_refused():
    bad = _good_plan_dict()
    bad["goal"]["objects"][1].update(x=-0.3, y=-0.2)
    with pytest.raises(PlanError, match="objects a and b are sent to one spot"):
        plan_from_dict(bad, "bad.json")


def test_a_malformed_plan_lists_every_problem():
    bad = _good_plan_dict()
    bad["version"] = 9
    bad["steps"][0]["pick"]["x"] = "left"
    bad["steps"][1]["approach_height"] = -1
    del bad["goal"]["objects"][0]["id"]
    with pytest.raises(PlanError) as e:
        plan_from_dict(bad, "p.json")
    msgs = [str(p) for p in e.value.problems]
    assert any("version 9 is not one of 1, 2" in m for m in msgs)
    assert any("steps[0].pick.x \"left\" is not a finite number" in m for m in msgs)
    assert any("steps[1].approach_height -1 is not a positive number" in m for m in msgs)
    assert any("goal: id is missing" in m for m in msgs)


def test_objects_table_must_agree_with_the_scene():
    bad = _good_plan_dict()
    bad["objects"][0]["h"] = 0.5
    with pytest.raises(PlanError, match=r"objects\[0\].h 0.5 disagrees with the current scene"):
        plan_from_dict(bad)


# --- properties -------------------------------------------------------------------------------

PROP_DESK = Desk(1.0, 0.6)
CELLS = [(-0.4 + 0.2 * i, -0.2 + 0.2 * j) for i in range(5) for j in range(3)]


@st.composite
def desks(draw):
    """Current and goal placements on a 5 x 3 grid of 0.2 m cells: never overlapping by construction."""
    k = draw(st.integers(1, 6))
    sizes = [(draw(st.floats(0.04, 0.15)), draw(st.floats(0.04, 0.15))) for _ in range(k)]
    cells_now = draw(st.permutations(range(len(CELLS))))[:k]
    spare = [c for c in draw(st.permutations(range(len(CELLS)))) if c not in cells_now][:2]
    cells_goal = draw(st.permutations(cells_now + spare))[:k]
    jit = st.floats(-0.02, 0.02)
    cur, goal = [], []
    for i, (w, d) in enumerate(sizes):
        cx, cy = CELLS[cells_now[i]]
        gx, gy = CELLS[cells_goal[i]]
        cur.append(box(f"o{i}", cx + draw(jit), cy + draw(jit), w, d))
        same = draw(st.booleans()) and cells_goal[i] == cells_now[i]
        goal.append(cur[-1] if same else box(f"o{i}", gx + draw(jit), gy + draw(jit), w, d))
    return scene(*cur, desk=PROP_DESK), scene(*goal, desk=PROP_DESK)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(desks())
def test_property_a_plan_never_overlaps_and_ends_at_the_goal(pair):
    cur, goal = pair
    plan = make_plan(cur, goal)
    final = replay(cur, goal, plan)
    for o in goal.objects:
        assert math.dist(final[o.id], (o.x, o.y)) <= 0.005
        assert math.dist(plan.final_positions()[o.id], (o.x, o.y)) <= 0.005
    at_goal = {o.id for o, g in zip(cur.objects, goal.objects) if math.dist((o.x, o.y), (g.x, g.y)) <= 0.005}
    assert not at_goal & {s.object for s in plan.steps}, "an object already at its goal was moved"
    # Each object moves to its goal at most once and to a buffer at most once.
    for o in goal.objects:
        kinds = [s.kind for s in plan.steps if s.object == o.id]
        assert kinds.count("goal") <= 1 and kinds.count("buffer") <= 1
    # The plan file replays the same (poses are written to the micrometre).
    again = plan_from_dict(json.loads(json.dumps(plan_to_dict(plan)))).steps
    assert [(s.object, s.kind) for s in again] == [(s.object, s.kind) for s in plan.steps]
    for a, b in zip(again, plan.steps):
        assert (a.place.x, a.place.y, a.pick.x, a.pick.y) == pytest.approx((b.place.x, b.place.y, b.pick.x, b.pick.y),
                                                                           abs=1e-6)


# --- the command ------------------------------------------------------------------------------

def test_cli_plan_writes_json_and_yaml_and_refuses_bad_goals(tmp_path):
    cur = scene(box("a", 0.3, 0.2), box("b", -0.3, 0.2))
    goal = scene(box("a", -0.3, 0.2), box("b", 0.3, 0.2))
    write_scenes([cur], tmp_path / "now.jsonl")
    write_scenes([goal], tmp_path / "goal.jsonl")
    r = CliRunner().invoke(main, ["plan", "--current", str(tmp_path / "now.jsonl"), "--goal",
                                  str(tmp_path / "goal.jsonl"), "-o", str(tmp_path / "p.yaml"),
                                  "--desk-pose", "0.6,0,0.7,0"])
    assert r.exit_code == 0, r.output
    data = yaml.safe_load((tmp_path / "p.yaml").read_text())
    assert data["frame"] == "robot" and data["steps"][0]["pick"]["z"] == pytest.approx(0.7 + 0.025)
    write_scenes([scene(box("a", 0.0, 0.2), box("b", 0.02, 0.2))], tmp_path / "bad.jsonl")
    r = CliRunner().invoke(main, ["plan", "--current", str(tmp_path / "now.jsonl"), "--goal",
                                  str(tmp_path / "bad.jsonl"), "-o", str(tmp_path / "q.json")])
    assert r.exit_code == 2 and "objects a and b are sent to one spot" in r.output
    assert not (tmp_path / "q.json").exists()
    r = CliRunner().invoke(main, ["plan", "--current", str(tmp_path / "now.jsonl"), "--goal",
                                  str(tmp_path / "goal.jsonl"), "--desk-pose", "1,2"])
    assert r.exit_code == 2 and "is not 'x,y,z,yaw'" in r.output
