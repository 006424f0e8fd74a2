"""Collision-aware motion: the route search and the time parameterisation on their own (a point among discs, no
physics), then the simulated Panda carrying a can around a lamp that the straight carry cannot clear.

The lamp test fails on the code before deskorg.robot.motion (main 9cf53f2): there the carry went straight at the
plan's height, 2 cm over the lamp, which no top-down hand reaches, and the step came out ``unreachable``."""

from __future__ import annotations

import contextlib
import hashlib
import math
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from deskorg.robot import franka, motion, steps
from deskorg.robot import sim as robotsim
from deskorg.robot.planfile import tcp_in_desk
from tests.helpers import ARM_MISSING, robot_arm

LOW, HIGH = np.array([-1.0, -1.0]), np.array([1.0, 1.0])


def discs(*cs, r=0.3):
    def hit(q):
        for c in cs:
            if math.dist(q, c) < r:
                return f"the disc at {c}"
        return None
    return hit


def test_the_direct_edge_is_kept_when_it_is_free():
    way = motion.plan_route([-0.8, 0.0], [0.8, 0.0], discs((0.0, 0.7)), low=LOW, high=HIGH)
    assert len(way) == 2


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_route_goes_around_a_disc_the_straight_edge_crosses_and_every_edge_is_free(seed):
    hit = discs((0.0, 0.0))
    assert motion.edge_hit(hit, np.array([-0.8, 0.0]), np.array([0.8, 0.0])) is not None
    way = motion.plan_route([-0.8, 0.0], [0.8, 0.0], hit, low=LOW, high=HIGH, seed=seed)
    assert np.allclose(way[0], [-0.8, 0.0]) and np.allclose(way[-1], [0.8, 0.0])
    assert all(motion.edge_hit(hit, a, b, resolution=0.005) is None for a, b in zip(way, way[1:]))
    assert all(np.all(q >= LOW) and np.all(q <= HIGH) for q in way)
    # shortcut: a detour around one disc needs few corners
    assert len(way) <= 5


@pytest.mark.parametrize("planner", ["ours", "ompl"])
def test_a_route_is_the_same_for_its_seed_whatever_ran_before_it(planner):
    if planner == "ompl":
        pytest.importorskip("ompl")
    hit = discs((0.0, 0.0), (0.5, 0.5))
    first = motion.plan_route([-0.8, 0.0], [0.8, 0.0], hit, low=LOW, high=HIGH, seed=3, planner=planner)
    motion.plan_route([-0.8, -0.5], [0.8, 0.6], hit, low=LOW, high=HIGH, seed=7, planner=planner)
    again = motion.plan_route([-0.8, 0.0], [0.8, 0.0], hit, low=LOW, high=HIGH, seed=3, planner=planner)
    assert len(first) == len(again) and all(np.allclose(p, q) for p, q in zip(first, again))
    assert all(motion.edge_hit(hit, a, b) is None for a, b in zip(first, first[1:]))


def test_our_search_s_budget_is_cpu_time_not_what_the_wall_clock_lost_to_other_processes(monkeypatch):
    # the machine busy elsewhere: 10 s of wall time pass between two tree growths; the route is the seed's
    clock = iter(range(0, 10_000_000, 10))
    monkeypatch.setattr(motion.time, "perf_counter", lambda: float(next(clock)))
    hit = discs((0.0, 0.0))
    way = motion.plan_route([-0.8, 0.0], [0.8, 0.0], hit, low=LOW, high=HIGH, seed=1, planner="ours")
    assert np.allclose(way[-1], [0.8, 0.0])


@contextlib.contextmanager
def busy_threads(n: int):
    """``n`` threads hashing 1 MiB blocks while the block runs (hashlib lets go of the GIL, as MuJoCo's renderer
    does for --video's frames); yields a list that holds each thread's CPU seconds once the block is done."""
    stop, busy = threading.Event(), []

    def render():
        c0, data = time.thread_time(), b"x" * (1 << 20)
        while not stop.is_set():
            hashlib.sha256(data).digest()
        busy.append(time.thread_time() - c0)

    others = [threading.Thread(target=render, daemon=True) for _ in range(n)]
    for t in others:
        t.start()
    try:
        yield busy
    finally:
        stop.set()
        for t in others:
            t.join()


def test_work_on_another_thread_such_as_rendering_a_video_does_not_eat_the_search_s_budget():
    # --video draws frames on a thread of its own; the budget was the process's CPU time, so every second the
    # renderer ran came off the search's.  Here the search faces a wall it cannot pass while another thread
    # works: it must still get its whole budget of its own CPU
    wall = lambda q: "the wall" if abs(q[0]) < 0.1 else None  # noqa: E731
    limit = 0.4
    with busy_threads(1) as busy:
        c0 = time.thread_time()
        with pytest.raises(motion.NoRoute, match=r"no collision-free route found in 0.4 s CPU"):
            motion.plan_route([-0.8, 0.0], [0.8, 0.0], wall, low=LOW, high=HIGH, max_iters=10**6, time_limit=limit,
                              planner="ours")
        spent = time.thread_time() - c0
    assert busy[0] > 0.05  # the other thread did work meanwhile (else this test shows nothing)
    assert spent >= limit


def test_no_route_is_refused_with_the_reason():
    with pytest.raises(motion.NoRoute, match="goal configuration itself is in collision: the disc"):
        motion.plan_route([-0.8, 0.0], [0.0, 0.1], discs((0.0, 0.0)), low=LOW, high=HIGH)
    # a wall across the whole space: the search gives up and says so
    wall = lambda q: "the wall" if abs(q[0]) < 0.1 else None  # noqa: E731
    with pytest.raises(motion.NoRoute, match="no collision-free route found"):
        motion.plan_route([-0.8, 0.0], [0.8, 0.0], wall, low=LOW, high=HIGH, max_iters=200)


def test_the_timed_route_keeps_to_its_segments_and_its_limits():
    way = [np.array([0.0, 0.0]), np.array([1.0, 0.5]), np.array([1.0, -0.5])]
    tr = motion.time_parameterise(way, vmax=0.5, amax=1.0, dt=0.01)
    assert np.allclose(tr.positions[0], way[0]) and np.allclose(tr.positions[-1], way[-1])
    assert np.all(np.diff(tr.times) > 0) and np.all(np.diff(tr.times) <= 0.01 + 1e-9)
    assert np.max(np.abs(tr.velocities)) <= 0.5 + 1e-9
    acc = np.diff(tr.velocities, axis=0) / np.diff(tr.times)[:, None]
    assert np.max(np.abs(acc)) <= 1.0 + 1e-6
    # at rest at every waypoint, and every sample on one of the two segments
    for q in way:
        k = int(np.argmin(np.linalg.norm(tr.positions - q, axis=1)))
        assert np.allclose(tr.positions[k], q) and np.allclose(tr.velocities[k], 0.0)
    for q in tr.positions:
        on = [abs((b - a)[0] * (q - a)[1] - (b - a)[1] * (q - a)[0]) < 1e-9 and -1e-9 <= np.dot(q - a, b - a) <= np.dot(b - a, b - a) + 1e-9
              for a, b in zip(way, way[1:])]
        assert any(on)
    # the first segment: 1 rad at 0.5 rad/s, 0.5 s to speed up and to slow down -> 2.5 s
    assert abs(tr.times[np.argmin(np.linalg.norm(tr.positions - way[1], axis=1))] - 2.5) < 0.011


# --- the simulated Panda ------------------------------------------------------------------------

robotarm = robot_arm()
HAVE_ARM = robotarm is not None
arm_only = pytest.mark.skipif(not HAVE_ARM, reason=ARM_MISSING)


def lamp_plan():
    """A can picked and placed on an arc 0.5 m from the Panda's base, a 70 cm lamp pole on the arc between them:
    the straight carry passes through the pole; over it, 2 cm above its top, no top-down hand reaches."""
    from deskorg.core.catalogue import instance, load_catalogue
    from deskorg.core.domain import Desk, Scene
    from deskorg.robot.planner import make_plan
    from deskorg.robot.profiles import robot_profile
    from tests.helpers import box

    desk = Desk(1.6, 0.9)
    prof = robot_profile("panda", desk)
    base = prof.arms[0].base

    def on_arc(deg):
        return base.x + 0.5 * math.cos(math.radians(deg)), base.y + 0.5 * math.sin(math.radians(deg))

    x, y = on_arc(30)
    can = instance({o.id: o for o in load_catalogue()}["soda-can-red"], "can", x=x, y=y)
    lamp = box("lamp", *on_arc(55), 0.06, 0.06, h=0.70)
    cur = Scene("s", (can, lamp), desk)
    return make_plan(cur, cur.with_objects([can.moved(*on_arc(80)), lamp]), robot=prof), prof


@pytest.fixture(scope="module")
def lamp_run():
    plan, prof = lamp_plan()
    return plan, prof, robotsim.simulate_plan(plan, robot=prof)


@arm_only
def test_the_carry_is_routed_around_a_lamp_the_straight_carry_cannot_clear(lamp_run):
    plan, prof, r = lamp_run
    (step,) = plan.steps
    assert step.approach > 0.7  # the plan's carry: over the lamp
    (out,) = r.step_outcomes
    assert out.outcome == "ok", out.to_dict()
    # the straight transit from the ready pose passes the lamp too (its wrist would hit it): both are routed
    assert out.routed == ["transit", "carry"]
    assert r.errors["can"] < 0.005 and r.errors["lamp"] < 1e-3
    assert out.slip_m < steps.SLIP_LIMIT


@arm_only
def test_a_step_s_planning_cpu_is_its_own_thread_s_not_what_other_threads_ran_meanwhile():
    # plan_cpu_s was the process's CPU time: with threads hashing beside it (as --video's renderer draws) a step
    # reported 3.3 s of planning CPU while the thread that planned used 1.4 s for the whole simulation
    plan, prof = lamp_plan()
    with busy_threads(2) as busy:
        c0 = time.thread_time()
        (out,) = robotsim.simulate_plan(plan, robot=prof).step_outcomes
        spent = time.thread_time() - c0
    assert sum(busy) > spent  # the other threads did more work than this one meanwhile
    assert out.outcome == "ok" and 0 < out.plan_cpu_s <= spent


@arm_only
def test_with_straight_moves_only_the_lamp_is_in_the_way(monkeypatch):
    # a straight move is straight now: SE3.interpolate's screw motion bowed the "straight" transit and carry round
    # the lamp, and this step came out ok with no route at all
    plan, prof = lamp_plan()
    monkeypatch.setattr(steps, "ROUTE", False)
    (out,) = robotsim.simulate_plan(plan, robot=prof).step_outcomes
    assert out.outcome == "blocked" and "would hit lamp" in out.detail, out.to_dict()


@arm_only
def test_the_validated_motion_is_exported_timed_with_its_gripper_and_attach_events(lamp_run, tmp_path):
    import json

    import jsonschema

    from deskorg.robot.planfile import read_plan, write_plan

    plan, prof, r = lamp_run
    path = tmp_path / "validated.json"
    write_plan(plan, path, r.motions)
    data = json.loads(path.read_text())
    schema = json.loads((Path(__file__).resolve().parents[2] / "docs" / "plan.schema.json").read_text())
    jsonschema.validate(data, schema)
    (back,) = read_plan(path).steps  # additive: the reader takes the file as the plan it was
    assert back.object == "can" and math.dist(back.place.to_dict().values(), plan.steps[0].place.to_dict().values()) < 1e-5
    m = data["steps"][0]["motion"]
    assert m["outcome"] == "ok" and m["routed"] == ["transit", "carry"]
    names = [(sg["name"], sg["type"]) for sg in m["segments"]]
    assert names == [("transit", "joint"), ("open", "gripper"), ("allow_touch", "allow_touch"),
                     ("descent", "linear"), ("grasp", "linear"), ("grasp", "gripper"), ("attach", "attach"),
                     ("lift", "linear"), ("lift", "linear"), ("carry", "joint"), ("descent to the place", "linear"),
                     ("set-down", "linear"), ("open", "gripper"), ("detach", "detach"), ("retreat", "linear"),
                     ("retreat", "linear"), ("restore_touch", "restore_touch")]
    # the real Panda's joints: franka_description's names, inside its limits, continuous from move to move; each
    # straight move's last point puts the real arm's TCP (its forward kinematics) on the planned pose
    base = prof.arms[0].base
    prev = None
    for sg in m["segments"]:
        if sg["type"] not in ("joint", "linear"):
            continue
        assert sg["joint_names"] == [f"panda_joint{i}" for i in range(1, 8)]
        t = [p["time_from_start"] for p in sg["points"]]
        assert all(b > a for a, b in zip(t, t[1:])) and abs(t[-1] - sg["duration"]) < 1e-6
        q = np.array([p["positions"] for p in sg["points"]])
        assert np.all(q >= franka.LOWER) and np.all(q <= franka.UPPER)
        assert np.all(np.abs([p["velocities"] for p in sg["points"]]) <= franka.VELOCITY)
        assert np.all(np.abs([p["accelerations"] for p in sg["points"]]) <= franka.ACCELERATION)
        assert not np.any(sg["points"][0]["velocities"]) and not np.any(sg["points"][-1]["velocities"])
        if prev is not None:
            assert np.max(np.abs(q[0] - prev)) < 1e-5, sg["name"]
        prev = q[-1]
        if sg["type"] == "linear":
            where, quat = tcp_in_desk(base, q[-1])
            assert sg["goal_tcp"]["position"] == pytest.approx([where.x, where.y, where.z], abs=2e-6)
            assert sg["goal_tcp"]["orientation"] == pytest.approx(list(quat), abs=2e-6)
            target = sg["target_tcp"]
            assert math.dist(target["position"], sg["goal_tcp"]["position"]) < 0.001, sg["name"]
            dot = abs(sum(a * b for a, b in zip(target["orientation"], sg["goal_tcp"]["orientation"])))
            assert 2 * math.degrees(math.acos(min(1.0, dot))) < 1.0, sg["name"]


@arm_only
def test_cli_simulate_robot_writes_the_validated_trajectories_and_refuses_them_for_the_ideal_gripper(tmp_path):
    import json

    from click.testing import CliRunner

    from deskorg.cli import main
    from deskorg.robot.planfile import write_plan

    plan, _ = lamp_plan()
    write_plan(plan, tmp_path / "plan.json")
    out = tmp_path / "validated.yaml"
    r = CliRunner().invoke(main, ["simulate-robot", str(tmp_path / "plan.json"), "--trajectories", str(out)])
    assert r.exit_code == 0, r.output
    import yaml

    step = yaml.safe_load(out.read_text())["steps"][0]
    assert "carry" in step["motion"]["routed"] and step["motion"]["outcome"] == "ok"
    assert step["arm"] == "panda" and step["verdict"]["feasible"]  # the plan plus its motion
    r = CliRunner().invoke(main, ["simulate-robot", str(tmp_path / "plan.json"), "--robot", "ideal",
                                  "--trajectories", str(tmp_path / "x.json")])
    assert r.exit_code == 2 and "--trajectories needs an arm" in r.output
    assert not (tmp_path / "x.json").exists()
    json.loads((tmp_path / "plan.json").read_text())  # the input is left as it was


@arm_only
def test_a_joint_move_home_that_would_sweep_through_a_post_is_routed_around_it():
    import mink

    from deskorg.core.domain import Desk, Scene
    from deskorg.robot.controller import ArmController
    from deskorg.robot.ik import ArmIK
    from deskorg.robot.mjcf import build_world
    from deskorg.robot.profiles import robot_profile
    from tests.helpers import box

    mujoco = robotsim.import_mujoco()
    desk = Desk(1.6, 0.9)
    prof = robot_profile("panda", desk)
    base = prof.arms[0].base
    # a 45 cm post 30 cm in front of the base: clear of the parking and the ready posture, but the straight
    # joint move between them sweeps a finger through it
    w = build_world(mujoco, Scene("s", (box("post", base.x, base.y + 0.30, 0.05, 0.05, h=0.45),), desk), prof, {}, {})
    ik = ArmIK(mujoco, mink, prof.arms[0])
    w.data.qpos[w.qadr["panda"]] = ik.park
    w.data.ctrl[w.act["panda"]] = ik.park
    mujoco.mj_forward(w.model, w.data)
    ctl = ArmController(w, {"panda": ik}, mink)
    straight = ctl.checker.first_hit("panda", [ctl._joint_path("panda", ik.ready)])
    assert straight is not None and "would hit post" in straight[1]
    z0 = w.data.xpos[w.bid["post"]].copy()
    ctl.watch("", ())
    assert ctl.home("panda") is None
    (arm, name, routed, path), = ctl.log
    assert (arm, name, routed) == ("panda", "ready", True)
    assert ctl.checker.first_hit("panda", [path]) is None
    assert np.linalg.norm(w.data.xpos[w.bid["post"]] - z0) < 1e-3 and not ctl.hits
    assert np.max(np.abs(w.data.qpos[w.qadr["panda"]] - ik.ready)) < 0.05
