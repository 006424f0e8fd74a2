"""docs/plan.md's MoveIt consumer, run as written on a file ``simulate-robot --trajectories`` wrote, against stand-ins
for the ROS 2 and moveit_py calls it makes (no ROS here).  The stand-ins take the arguments moveit_py's bindings
take (moveit2 main, moveit_py/src: ``PlanningSceneMonitor.new_planning_scene_message(scene)``,
``read_only``/``read_write``, ``PlanningScene.planning_scene_message``, ``is_path_valid(trajectory,
joint_model_group_name)``, ``RobotState.get_joint_group_positions(name)``, ``RobotTrajectory(robot_model)`` and
``set_robot_trajectory_msg(robot_state, msg)``, ``MoveItPy.execute(robot_trajectory, controllers)``) and keep the
state the consumer depends on: where each arm is (so that every replayed segment must start where the last one left
it), the allowed-collision matrix (changed only by a PlanningScene diff), the attached objects.  What this cannot
check: MoveIt's own collision checks, controllers and a real arm."""

from __future__ import annotations

import copy
import json
import math
import re
import sys
import types
from pathlib import Path

import pytest

from deskorg.core.catalogue import instance, load_catalogue
from deskorg.core.domain import Desk, Scene
from deskorg.robot.planfile import write_plan
from deskorg.robot.planner import make_plan
from deskorg.robot.profiles import robot_profile
from tests.helpers import ARM_MISSING, robot_arm

DOC = Path(__file__).resolve().parents[2] / "docs" / "plan.md"


def consumer_source() -> str:
    text = DOC.read_text()
    start = text.index("a worked ROS 2 consumer")
    block = re.search(r"```python\n(.*?)```", text[start:], re.S)
    assert block is not None
    return block.group(1)


class Msg:
    """A ROS message stand-in: keyword fields, attribute access, nested messages made on first use."""

    def __init__(self, **kw):
        self.__dict__.update(kw)

    def __getattr__(self, name):
        if name.startswith("__"):
            raise AttributeError(name)
        v = Msg()
        setattr(self, name, v)
        return v


class World:
    """What the stand-ins record, and the state they keep."""

    def __init__(self, start: dict[str, list[float]]):
        self.q = dict(start)  # group -> joint positions
        self.objects: dict[str, Msg] = {}
        self.acm = Msg(entry_names=[], entry_values=[])
        self.attached: list[tuple[str, int]] = []
        self.executed: list[tuple[str, int]] = []  # (group, points)
        self.diffs = 0
        self.goals: list[tuple[str, float]] = []
        self.acm_log: list[dict] = []


def fake_ros(world: World) -> dict[str, types.ModuleType]:
    def mod(name, **attrs):
        m = types.ModuleType(name)
        m.__dict__.update(attrs)
        return m

    class CollisionObject(Msg):
        ADD, REMOVE = 0, 1

        def __init__(self, **kw):
            super().__init__(primitives=[], primitive_poses=[], **kw)

    class SolidPrimitive(Msg):
        BOX, CYLINDER = 1, 3

    class AttachedCollisionObject(Msg):
        def __init__(self, **kw):
            super().__init__(object=CollisionObject(), **kw)

    class PlanningSceneMsg(Msg):
        def __init__(self, is_diff=False, allowed_collision_matrix=None):
            super().__init__(is_diff=is_diff, allowed_collision_matrix=allowed_collision_matrix)

    class JointTrajectory(Msg):
        def __init__(self, joint_names):
            super().__init__(joint_names=list(joint_names), points=[])

    class JointTrajectoryPoint(Msg):
        def __init__(self, positions, velocities, accelerations):
            super().__init__(positions=list(positions), velocities=list(velocities),
                             accelerations=list(accelerations), time_from_start=Msg(sec=0, nanosec=0))

    class State:
        def get_joint_group_positions(self, joint_model_group_name):
            return list(world.q[joint_model_group_name])

    class Scene:
        current_state = State()

        def apply_collision_object(self, collision_object_msg, color_msg=None):
            world.objects[collision_object_msg.id] = collision_object_msg

        def process_attached_collision_object(self, attached_collision_object_msg):
            a = attached_collision_object_msg
            assert a.object.id in world.objects and a.link_name.endswith("hand")
            world.attached.append((a.object.id, a.object.operation))

        def is_path_valid(self, trajectory, joint_model_group_name, verbose=False, invalid_index=None):
            names = trajectory.msg.joint_trajectory.joint_names
            assert all(n.startswith(joint_model_group_name[: -len("arm")]) for n in names), names
            return True

        @property
        def planning_scene_message(self):
            return PlanningSceneMsg(allowed_collision_matrix=copy.deepcopy(world.acm))

    class Locked:
        def __enter__(self):
            return Scene()

        def __exit__(self, *exc):
            return False

    class Monitor:
        def read_only(self):
            return Locked()

        def read_write(self):
            return Locked()

        def new_planning_scene_message(self, scene):
            assert scene.is_diff
            m = scene.allowed_collision_matrix
            n = len(m.entry_names)
            assert len(m.entry_values) == n and all(len(r.enabled) == n for r in m.entry_values)
            assert all(m.entry_values[i].enabled[j] == m.entry_values[j].enabled[i] for i in range(n) for j in range(n))
            world.acm = copy.deepcopy(m)
            world.diffs += 1
            world.acm_log.append({(a, b): m.entry_values[i].enabled[j] for i, a in enumerate(m.entry_names)
                                  for j, b in enumerate(m.entry_names)})

    class RobotTrajectory:
        def __init__(self, robot_model):
            self.joint_model_group_name = ""

        def set_robot_trajectory_msg(self, robot_state, msg):
            self.msg = msg

    class MoveItPy:
        def __init__(self, node_name="moveit_py", name_space="", launch_params_filepaths=None, config_dict=None,
                     provide_planning_service=True, remappings=None):
            assert config_dict == {"robot_description": "panda"}

        def get_planning_scene_monitor(self):
            return Monitor()

        def get_robot_model(self):
            return "panda"

        def execute(self, robot_trajectory, controllers):
            pts = robot_trajectory.msg.joint_trajectory.points
            t = [p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in pts]
            assert all(b > a for a, b in zip(t, t[1:])), "time_from_start must increase"
            world.q[robot_trajectory.joint_model_group_name] = pts[-1].positions
            world.executed.append((robot_trajectory.joint_model_group_name, len(pts)))

    class Builder:
        def __init__(self, robot_name, package_name=None):
            pass

        def to_moveit_configs(self):
            return Msg(to_dict=lambda: {"robot_description": "panda"})

    class Future:
        def __init__(self, value):
            self.value = value

        def result(self):
            return self.value

    class ActionClient:
        def __init__(self, node, action_type, action_name):
            self.name = action_name

        def wait_for_server(self, timeout_sec=None):
            return True

        def send_goal_async(self, goal):
            world.goals.append((self.name, goal.width))
            return Future(Msg(get_result_async=lambda: Future(Msg(result=Msg(success=True)))))

    class Goal(Msg):
        def __init__(self, **kw):
            super().__init__(epsilon=Msg(), **kw)

    action = Msg(Goal=Goal)
    return {
        "rclpy": mod("rclpy", init=lambda: None, create_node=lambda name: Msg(name=name),
                     spin_until_future_complete=lambda node, fut: None),
        "rclpy.action": mod("rclpy.action", ActionClient=ActionClient),
        "franka_msgs": mod("franka_msgs"), "franka_msgs.action": mod("franka_msgs.action", Grasp=action, Move=action),
        "geometry_msgs": mod("geometry_msgs"), "geometry_msgs.msg": mod("geometry_msgs.msg", Pose=Msg, PoseStamped=Msg),
        "moveit": mod("moveit"), "moveit.core": mod("moveit.core"),
        "moveit.core.robot_trajectory": mod("moveit.core.robot_trajectory", RobotTrajectory=RobotTrajectory),
        "moveit.planning": mod("moveit.planning", MoveItPy=MoveItPy),
        "moveit_configs_utils": mod("moveit_configs_utils", MoveItConfigsBuilder=Builder),
        "moveit_msgs": mod("moveit_msgs"),
        "moveit_msgs.msg": mod("moveit_msgs.msg", AllowedCollisionEntry=Msg, AttachedCollisionObject=AttachedCollisionObject,
                               CollisionObject=CollisionObject, PlanningScene=PlanningSceneMsg, RobotTrajectory=Msg),
        "shape_msgs": mod("shape_msgs"), "shape_msgs.msg": mod("shape_msgs.msg", SolidPrimitive=SolidPrimitive),
        "trajectory_msgs": mod("trajectory_msgs"),
        "trajectory_msgs.msg": mod("trajectory_msgs.msg", JointTrajectory=JointTrajectory,
                                   JointTrajectoryPoint=JointTrajectoryPoint),
    }


@pytest.fixture(scope="module")
def validated(tmp_path_factory):
    """A panda-pair run of two cans, one in each arm's half (each arm moves; the first parks for the second),
    exported with its motion as simulate-robot --trajectories writes it."""
    if robot_arm() is None:  # pragma: no cover - the robot extra is not installed
        pytest.skip(ARM_MISSING)
    from deskorg.robot.planner import with_verdicts
    from deskorg.robot.sim import simulate_plan

    desk = Desk(1.6, 0.9)
    cat = {o.id: o for o in load_catalogue()}
    cans = (instance(cat["soda-can-red"], "near", x=0.1, y=-0.1), instance(cat["soda-can-blue"], "far", x=-0.1, y=0.1))
    cur = Scene(scene="two-cans", desk=desk, objects=cans)
    goal = cur.with_objects([cans[0].moved(-0.1, -0.12), cans[1].moved(0.12, 0.12)])
    plan = make_plan(cur, goal, robot=robot_profile("panda-pair", desk))
    r = simulate_plan(plan, robot=plan.robot)
    assert all(s.ok for s in r.step_outcomes), [s.to_dict() for s in r.step_outcomes]
    path = tmp_path_factory.mktemp("consumer") / "validated.json"
    write_plan(with_verdicts(plan, plan.robot), path, r.motions)
    return path


def test_the_documented_moveit_consumer_runs_the_exported_motion(validated, monkeypatch):
    data = json.loads(validated.read_text())
    segs = [sg for st in data["steps"] for sg in st["motion"]["segments"]]
    prefix = {a["name"]: a["frame_id"][: -len("panda_link0")] for a in data["robot"]["arms"]}
    # each arm stands where its first exported move starts
    start = {}
    for sg in segs:
        if sg["type"] in ("joint", "linear"):
            start.setdefault(f"{prefix[sg['arm']]}panda_arm", sg["points"][0]["positions"])
    world = World(start)
    for name, m in fake_ros(world).items():
        monkeypatch.setitem(sys.modules, name, m)
    monkeypatch.chdir(validated.parent)
    exec(compile(consumer_source(), str(DOC), "exec"), {"__name__": "consumer"})

    moves = [sg for sg in segs if sg["type"] in ("joint", "linear")]
    assert [(f"{prefix[sg['arm']]}panda_arm", len(sg["points"])) for sg in moves] == world.executed
    assert {g for g, _ in world.executed} == {"left_panda_arm", "right_panda_arm"}  # per arm, each its own group
    assert set(world.objects) == {"desk", "near", "far"}
    assert world.attached == [("near", 0), ("near", 1), ("far", 0), ("far", 1)]
    touches = [sg for sg in segs if sg["type"] in ("allow_touch", "restore_touch")]
    assert world.diffs == len(touches) == 4
    # while an object is held, it and its hand may touch; afterwards no longer
    first = touches[0]
    link = first["links"][0]
    assert world.acm_log[0][(first["objects"][0], link)] is True
    assert world.acm_log[1][(first["objects"][0], link)] is False
    grasps = [(f"/{prefix[sg['arm']]}franka_gripper/{sg['action']}", sg["width"]) for sg in segs if sg["type"] == "gripper"]
    assert world.goals == grasps


def test_a_motion_that_does_not_start_where_the_arm_is_is_refused(validated, monkeypatch):
    data = json.loads(validated.read_text())
    first = next(sg for st in data["steps"] for sg in st["motion"]["segments"] if sg["type"] in ("joint", "linear"))
    group = f"{first['arm']}_panda_arm"
    world = World({group: [q + 0.05 for q in first["points"][0]["positions"]]})
    for name, m in fake_ros(world).items():
        monkeypatch.setitem(sys.modules, name, m)
    monkeypatch.chdir(validated.parent)
    with pytest.raises(AssertionError, match="rad from where the motion starts"):
        exec(compile(consumer_source(), str(DOC), "exec"), {"__name__": "consumer"})
    assert world.executed == [] and math.isclose(world.q[group][0], first["points"][0]["positions"][0] + 0.05)
