"""The plan file, version 2: the JSON Schema in docs/, ROS pose records, v1 compatibility, hostile YAML."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import jsonschema
import pytest
import yaml

from deskorg.core.catalogue import instance, load_catalogue
from deskorg.core.domain import Desk, Scene
from deskorg.robot.planfile import plan_from_dict, plan_to_dict, read_plan, write_plan
from deskorg.robot.planner import PlanError, make_plan
from deskorg.robot.poses import Pose
from deskorg.robot.profiles import robot_profile
from tests.helpers import box

SCHEMA = json.loads((Path(__file__).resolve().parents[2] / "docs" / "plan.schema.json").read_text())
DESK = Desk(1.6, 0.9)
CAT = {o.id: o for o in load_catalogue()}


def rotate(q, v):
    """The vector ``v`` rotated by the unit quaternion ``q = (x, y, z, w)`` (independent of deskorg)."""
    x, y, z, w = q
    r = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
         [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
         [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    return [sum(r[i][j] * v[j] for j in range(3)) for i in range(3)]


def robot_plan(desk_pose=None):
    cur = Scene(scene="s1", desk=DESK, objects=(
        instance(CAT["soda-can-red"], "can", x=0.1, y=0.0),
        instance(CAT["marker-red"], "marker", x=-0.15, y=0.05),
        instance(CAT["stapler"], "stapler", x=0.2, y=0.05)))
    goal = cur.with_objects([cur.objects[0].moved(-0.1, 0.08), cur.objects[1].moved(0.2, -0.15),
                             cur.objects[2].moved(0.2, 0.05)])
    return make_plan(cur, goal, robot=robot_profile("panda", DESK), desk_pose=desk_pose)


def test_v3_file_validates_against_the_schema_and_its_records_are_consistent():
    plan = robot_plan()
    data = json.loads(json.dumps(plan_to_dict(plan)))
    jsonschema.validate(data, SCHEMA)
    assert data["version"] == 3 and data["frames"]["poses"] == "desk"
    assert data["robot"]["arms"][0]["frame_id"] == "panda_link0"
    for s in data["steps"]:
        assert s["verdict"]["feasible"] and s["arm"] == "panda"
        g = s["grasp"]
        for key in ("pick_tcp", "place_tcp"):
            q = g[key]["orientation"]
            assert math.isclose(sum(c * c for c in q), 1.0, abs_tol=1e-6)
            # the tool's z points into the desk and its y along the finger closing axis
            assert rotate(q, [0, 0, 1]) == pytest.approx([0, 0, -1], abs=1e-6)
            closing = rotate(q, [0, 1, 0])
            assert abs(sum(a * b for a, b in zip(closing, g["axis"]))) == pytest.approx(1.0, abs=1e-6)
        assert s["approach"]["direction"] == [0, 0, -1] and s["retreat"]["direction"] == [0, 0, 1]
        assert g["width"] < g["pre_grasp_opening"] <= data["robot"]["stroke"]
        assert s["pick_pose"]["position"] == [s["pick"]["x"], s["pick"]["y"], s["pick"]["z"]]
    objs = {o["id"]: o for o in data["objects"]}
    assert objs["can"]["collision"]["type"] == "cylinder" and objs["can"]["collision"]["axis"] == "z"
    mk = objs["marker"]["collision"]
    assert mk["type"] == "cylinder" and mk["axis"] == "x" and mk["dimensions"] == [0.13, 0.01]
    # a lying cylinder's axis (its local z in MoveIt) lies along the desk's x
    assert rotate(mk["pose"]["orientation"], [0, 0, 1]) == pytest.approx([1, 0, 0], abs=1e-6)
    assert objs["stapler"]["collision"]["type"] == "box"


def _yaw(q):
    x, y, z, w = q
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def _turned(o, deg):
    from dataclasses import replace

    a = math.radians(deg)
    c, s = math.cos(a), math.sin(a)
    return replace(o, polygon=tuple((o.x + c * dx - s * dy, o.y + s * dx + c * dy) for dx, dy in
                                    ((-o.w / 2, -o.d / 2), (o.w / 2, -o.d / 2), (o.w / 2, o.d / 2), (-o.w / 2, o.d / 2))))


@pytest.mark.parametrize("desk_pose", [None, Pose(0.6, 0.0, 0.72, math.pi / 2)])
def test_v3_pose_records_carry_the_objects_orientation_in_one_frame_and_the_wrist_turn(desk_pose):
    # a stapler turned 30 degrees, set down turned 90: before, its pose records said identity (only the
    # collision pose had the yaw), and under --desk-pose collision.yaw stayed in the desk frame
    st = _turned(instance(CAT["stapler"], "stapler", x=0.1, y=0.0), 30)
    cur = Scene(scene="s", desk=DESK, objects=(st,))
    goal = cur.with_objects([_turned(instance(CAT["stapler"], "stapler", x=-0.1, y=0.1), 90)])
    plan = make_plan(cur, goal, robot=robot_profile("panda", DESK), desk_pose=desk_pose)
    data = json.loads(json.dumps(plan_to_dict(plan)))
    jsonschema.validate(data, SCHEMA)
    turn = 0.0 if desk_pose is None else desk_pose.yaw
    (o,) = data["objects"]
    s = data["steps"][0]
    long_side = {p: _yaw(rec["orientation"]) - turn for p, rec in (("start", o["start_pose"]),
                                                                    ("pick", s["pick_pose"]))}
    # the stapler's long side (16 cm, its footprint's d) lies at 30 + 90 degrees
    for v in long_side.values():
        assert math.cos(2 * (v - math.radians(120))) == pytest.approx(1.0, abs=1e-6)
    assert math.cos(2 * (_yaw(s["place_pose"]["orientation"]) - turn - math.radians(180))) == pytest.approx(1.0)
    assert math.cos(2 * (o["collision"]["yaw"] - turn - math.radians(120))) == pytest.approx(1.0, abs=1e-6)
    g = s["grasp"]
    wrist = _yaw(g["place_tcp"]["orientation"]) - _yaw(g["pick_tcp"]["orientation"])
    assert math.cos(wrist - g["wrist_rotation"]) == pytest.approx(1.0, abs=1e-6) and g["in_hand_rotation"] == 0.0
    assert g["speed"] > 0 and g["epsilon"]["inner"] > 0
    assert data["desk_collision"]["dimensions"][:2] == [DESK.width, DESK.depth]
    assert data["desk_collision"]["pose"]["position"][2] < 0 or desk_pose is not None


def test_v3_tf_tree_gives_every_frame_one_parent_for_two_arms():
    cur = Scene(scene="s", desk=DESK, objects=(instance(CAT["soda-can-red"], "can", x=0.1, y=0.0),))
    plan = make_plan(cur, cur.with_objects([cur.objects[0].moved(-0.1, 0.08)]), robot=robot_profile("panda-pair", DESK))
    data = json.loads(json.dumps(plan_to_dict(plan)))
    jsonschema.validate(data, SCHEMA)
    tree = data["tf_tree"]
    children = [e["child"] for e in tree]
    assert len(children) == len(set(children)) == 2  # tf2: one parent per frame (v2 gave desk two)
    assert {e["parent"] for e in tree} == {"left_panda_link0", "desk"}
    assert set(children) == {"desk", "right_panda_link0"}


def test_poses_written_in_the_robot_frame_turn_with_the_desk():
    plan = robot_plan(desk_pose=Pose(0.6, 0.0, 0.72, math.pi / 2))
    data = json.loads(json.dumps(plan_to_dict(plan)))
    jsonschema.validate(data, SCHEMA)
    assert data["frames"]["poses"] == "panda_link0" and data["desk_pose_full"]["frame_id"] == "panda_link0"
    s = data["steps"][0]
    # desk +x is base +y after a quarter turn: the grasp axis turns with it
    assert s["pick_pose"]["frame_id"] == "panda_link0"
    assert rotate(s["grasp"]["pick_tcp"]["orientation"], [0, 0, 1]) == pytest.approx([0, 0, -1], abs=1e-6)
    back = plan_from_dict(data)
    assert back.steps[0].pick.x == pytest.approx(plan.steps[0].pick.x, abs=1e-6)
    assert back.robot is not None and back.robot.name == "panda"


def test_a_version_1_file_still_reads():
    cur = Scene(scene="s1", desk=DESK, objects=(box("a", 0.3, 0.2), box("b", -0.3, 0.2)))
    goal = Scene(scene="s1", desk=DESK, objects=(box("a", -0.3, -0.2), box("b", -0.3, 0.2)))
    data = json.loads(json.dumps(plan_to_dict(make_plan(cur, goal))))
    v1 = {k: v for k, v in data.items() if k not in ("frames", "desk_pose_full", "robot")}
    v1["version"] = 1
    v1["objects"] = [{k: v for k, v in o.items() if k in ("id", "name", "shape", "w", "d", "h", "mass", "defaults",
                                                           "start", "goal")} for o in data["objects"]]
    v1["steps"] = [{k: v for k, v in s.items() if k in ("step", "object", "kind", "pick", "place", "approach_height")}
                   for s in data["steps"]]
    jsonschema.validate(v1, SCHEMA)
    plan = plan_from_dict(v1, "old.json")
    assert [s.object for s in plan.steps] == ["a"]


def test_yaml_date_in_a_plan_is_a_located_error_not_a_traceback(tmp_path):
    p = tmp_path / "plan.yaml"
    p.write_text("format: 2024-01-01\nversion: 2\nframe: desk\nsteps: []\n")
    with pytest.raises(PlanError) as e:
        read_plan(p)
    assert f"{p}: format \"2024-01-01\" is not 'deskorg-plan'" in str(e.value)


def test_yaml_alias_bomb_is_refused_at_once(tmp_path):
    lines = ['a: &a ["x","x","x","x","x","x","x","x","x"]']
    for i in range(1, 9):
        lines.append(f"{chr(97 + i)}: &{chr(97 + i)} [" + ",".join([f"*{chr(96 + i)}"] * 9) + "]")
    p = tmp_path / "bomb.yaml"
    p.write_text("\n".join(lines) + "\n")
    assert p.stat().st_size < 1100
    t = time.perf_counter()
    with pytest.raises(PlanError) as e:
        read_plan(p)
    assert time.perf_counter() - t < 5  # the unpatched reader took over a minute, then ran out of memory
    assert "bomb.yaml:2: not valid YAML" in str(e.value) and "alias *a is not allowed" in str(e.value)


def test_yaml_round_trip_of_a_robot_plan(tmp_path):
    plan = robot_plan()
    p = tmp_path / "plan.yml"
    write_plan(plan, p)
    jsonschema.validate(yaml.safe_load(p.read_text()), SCHEMA)
    back = read_plan(p)
    assert [s.object for s in back.steps] == [s.object for s in plan.steps]
