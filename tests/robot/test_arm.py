"""The simulated Panda: IK reaches what the profile calls reachable, a can is picked by finger friction,
outcomes are measured, and `simulate-robot --robot panda` reports them.  Kept to one or two picks: the
>= 200-pick trials are `python benchmarks/run.py robot`."""

from __future__ import annotations

import json
import math

import pytest
from click.testing import CliRunner

from deskorg.cli import main
from deskorg.core.catalogue import instance, load_catalogue
from deskorg.core.domain import Desk, Scene
from deskorg.robot import sim as robotsim
from deskorg.robot.planfile import write_plan
from deskorg.robot.planner import make_plan
from deskorg.robot.poses import Pose
from deskorg.robot.profiles import Arm, robot_profile

try:
    mujoco = robotsim.import_mujoco()
    import mink

    from deskorg.robot import ik as robotik
    from deskorg.robot import steps as robotsteps
    from deskorg.robot.mjcf import panda_assets

    panda_assets()
except (RuntimeError, ImportError):  # pragma: no cover - the robot extra is not installed
    pytest.skip("the robot extra (mujoco, mink, gymnasium-robotics) is not installed", allow_module_level=True)

DESK = Desk(1.6, 0.9)
CAT = {o.id: o for o in load_catalogue()}
PANDA = robot_profile("panda", DESK)


def one_can_plan(robot=PANDA, item="soda-can-red", start=(0.1, 0.0), goal=(-0.1, 0.08)):
    cur = Scene(scene="s", desk=DESK, objects=(instance(CAT[item], "obj", x=start[0], y=start[1]),))
    return make_plan(cur, cur.with_objects([cur.objects[0].moved(*goal)]), robot=robot)


@pytest.mark.parametrize("bearing", [-120, -60, 0, 60, 120])
def test_the_reach_the_profile_promises_solves_to_a_millimetre(bearing):
    arm = Arm("p", "p", Pose(0.0, 0.0, 0.0, 0.0))
    ik = robotik.ArmIK(mujoco, mink, arm)
    for r in (PANDA.min_reach, PANDA.reach):
        for z in (PANDA.min_tcp_z, 0.2):
            b = math.radians(bearing)
            x, y = r * math.cos(b), r * math.sin(b)
            # the controller's choice: of a grasp and its half-turn twin, the one a dry run solves
            def moves(yw):
                return [(robotik.tool_target(mink, x, y, 0.3, yw), robotsteps.SPEED),
                        (robotik.tool_target(mink, x, y, z, yw), robotsteps.SLOW)]

            yaw = min((b + math.pi / 2, b - math.pi / 2), key=lambda yw: ik.trial(moves(yw)))
            if ik.trial(moves(yaw)) > 0.001:
                # as the controller does (StepExecutor): from a tangled posture, back to ready and choose again
                q = ik.cfg.q.copy()
                q[:7] = ik.ready
                ik.cfg.update(q)
                yaw = min((b + math.pi / 2, b - math.pi / 2), key=lambda yw: ik.trial(moves(yw)))
            for t, speed in moves(yaw):
                for _ in ik.path(t, speed):
                    pass
            at = moves(yaw)[-1][0]
            assert ik.error(at) <= 0.001, (r, z, bearing, ik.error(at))
            tool_z = ik.tcp().rotation().as_matrix()[:, 2]
            assert math.degrees(math.acos(min(1.0, -tool_z[2]))) <= 1.0


def _off_line(ik, ticks, a, b) -> float:
    """The farthest the TCP gets (m) from the segment a-b over ``ticks`` (the kinematic copy's postures)."""
    worst = 0.0
    d = b - a
    for q in ticks:
        ik.set_arm(q)
        p = ik.tcp().translation()
        u = min(1.0, max(0.0, float((p - a) @ d / (d @ d))))
        worst = max(worst, float(((p - (a + u * d)) ** 2).sum() ** 0.5))
    return worst


@pytest.mark.parametrize("turn", [0, 90, -90, 180])
def test_a_straight_move_that_turns_the_hand_stays_on_its_line(turn):
    # SE3.interpolate is a screw motion: a 0.53 m transit turning the hand a quarter turn bowed 108 mm off its
    # line, exported as a straight move; every tick must now lie on the line (the knots' chords, < 1 mm)
    ik = robotik.ArmIK(mujoco, mink, PANDA.arms[0])
    start = ik.tcp()
    rot = start.rotation().as_matrix()
    goal = robotik.tool_target(mink, 0.449, -0.363, 0.245, math.atan2(rot[1, 1], rot[0, 1]) + math.radians(turn))
    a, b = start.translation().copy(), goal.translation().copy()
    ticks = list(ik.path(goal, robotsteps.SPEED))
    assert ik.error(goal) <= 0.001
    assert _off_line(ik, ticks, a, b) < 0.001
    assert ik.stray == 0.0


def test_a_sideways_stray_on_a_move_across_counts_against_the_limit():
    # the knot where the hand stands 3 cm beside the line of a move across: before, only its sinking counted
    ik = robotik.ArmIK(mujoco, mink, PANDA.arms[0])
    here = ik.tcp()
    p = here.translation().copy()
    a, b = p + [-0.2, 0.03, 0.0], p + [0.2, 0.03, 0.0]
    assert ik._stray(here, False, a, b) == pytest.approx(0.03, abs=1e-6)
    assert ik._stray(here, False, a - [0, 0.025, 0], b - [0, 0.025, 0]) == 0.0  # 5 mm beside it: within the limit


def test_a_panda_picks_a_can_by_friction_and_sets_it_down_at_its_goal():
    plan = one_can_plan()
    result = robotsim.simulate_plan(plan, robot=PANDA)
    (st,) = result.step_outcomes
    assert st.outcome == "ok", st.to_dict()
    assert st.error_m < 0.005 and st.slip_m < 0.005
    assert result.errors["obj"] < 0.005 and result.tilt_deg["obj"] < 5
    assert result.robot == "panda" and result.ok
    # the IK budget of the issue: a few milliseconds per waypoint at most (median far below)
    assert result.report()["step_outcomes"][0]["ik_error_m"] <= 0.001


def test_with_two_arms_the_idle_one_parks_out_of_the_way():
    # the nearer arm (the far one here) does the step while the other waits folded over its base: parked at its
    # ready pose over the middle of the desk, it was in the way and the can ended 4 cm off
    pair = robot_profile("panda-pair", DESK)
    result = robotsim.simulate_plan(one_can_plan(robot=pair), robot=pair)
    (st,) = result.step_outcomes
    assert st.arm == "right" and st.outcome == "ok", st.to_dict()
    assert st.error_m < 0.005 and st.tracking_m < 0.005


def test_what_the_hand_cannot_hold_is_not_attempted(tmp_path):
    plan = one_can_plan(robot=None, item="mug")  # planned without a robot check
    result = robotsim.simulate_plan(plan, robot=PANDA)
    (st,) = result.step_outcomes
    assert st.outcome == "too_wide" and "90 mm" in st.detail
    assert result.errors["obj"] > 0.1 and not result.ok


def test_cli_simulate_robot_panda_reports_outcomes_and_never_leaves_partial_frames(tmp_path, monkeypatch):
    p = tmp_path / "plan.json"
    write_plan(one_can_plan(), p)
    rep = tmp_path / "report.json"
    shots = tmp_path / "shots"
    r = CliRunner().invoke(main, ["simulate-robot", str(p), "--report", str(rep), "--frames", str(shots),
                                  "--fps", "1", "--size", "96x64"])
    assert r.exit_code == 0, r.output
    report = json.loads(rep.read_text())
    assert report["robot"] == "panda" and report["step_outcomes"][0]["outcome"] == "ok"
    assert report["frames"] >= 2 and len(list(shots.glob("frame-*.png"))) == report["frames"]
    assert "step  1" in r.output and ": ok" in r.output
    # a run that fails after some frames leaves the earlier frames folder as it was, and no staging folder
    before = sorted(x.name for x in shots.iterdir())
    calls = []

    def boom(self, frame):
        calls.append(1)
        if len(calls) > 1:
            raise RuntimeError("disk full")

    monkeypatch.setattr(robotsim.FrameWriter, "__call__", boom)
    r = CliRunner().invoke(main, ["simulate-robot", str(p), "--robot", "ideal", "--frames", str(shots)])
    assert r.exit_code != 0 and len(calls) == 2
    assert sorted(x.name for x in shots.iterdir()) == before
    assert sorted(x.name for x in tmp_path.iterdir()) == ["plan.json", "report.json", "shots"]
    # a folder of files deskorg did not write is refused before anything is simulated
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "keep.txt").write_text("mine")
    r = CliRunner().invoke(main, ["simulate-robot", str(p), "--robot", "ideal", "--frames", str(mine)])
    assert r.exit_code != 0 and "did not write" in r.output
    assert [x.name for x in mine.iterdir()] == ["keep.txt"]


def _view(cam, aspect: float = 1.5):
    """The camera's eye and ``in_view(x, y)``: whether that desk point lies inside its field of view."""
    import numpy as np

    az, el = math.radians(cam.azimuth), math.radians(cam.elevation)
    fwd = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    eye = np.asarray(cam.lookat) - cam.distance * fwd
    right = np.cross(fwd, [0, 0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    half_v = math.radians(45 / 2)
    half_h = math.atan(math.tan(half_v) * aspect)

    def in_view(x, y):
        v = np.array([x, y, 0.0]) - eye
        return abs(math.atan2(v @ right, v @ fwd)) < half_h and abs(math.atan2(v @ up, v @ fwd)) < half_v

    return eye, in_view


@pytest.mark.parametrize("name", ["panda", "panda-pair"])
def test_the_video_camera_keeps_the_whole_desk_in_view_and_the_last_frame_hides_nothing(name):
    import numpy as np

    prof = robot_profile(name, DESK)
    cam = robotsim.camera(mujoco, DESK, prof, 480 / 320)
    eye, in_view = _view(cam)
    for x in (-DESK.width / 2, DESK.width / 2):
        for y in (-DESK.depth / 2, DESK.depth / 2):
            assert in_view(x, y)
    for a in prof.arms:  # looking past the arms, not over them: no base stands between the camera and the desk
        assert np.linalg.norm(np.array([a.base.x, a.base.y, 0]) - eye) > cam.distance * 0.8
    if name == "panda":
        result = robotsim.simulate_plan(one_can_plan(), robot=PANDA, fps=1, size=(160, 120))
        if result.renderer.startswith("mujoco"):
            assert result.report()["last_frame_hides"] == []


def test_the_video_camera_keeps_every_stop_of_a_mobile_base_in_view():
    from deskorg.robot.mobile import stops

    prof = robot_profile("panda-mobile", DESK)
    _, in_view = _view(robotsim.camera(mujoco, DESK, prof, 480 / 320))
    for b in stops(DESK, prof.base).bases:  # wherever the base drives, it stays in the picture
        assert in_view(b.x, b.y), b


def test_frames_are_drawn_on_their_own_thread_in_order_and_its_failure_is_raised():
    from deskorg.errors import RobotError

    if robotsim.gl_backend() is None:  # pragma: no cover - no offscreen GL here
        pytest.skip("no MuJoCo GL backend")
    model = mujoco.MjModel.from_xml_string("<mujoco><worldbody><body><freejoint/><geom size='.05'/></body>"
                                           "</worldbody></mujoco>")
    data = mujoco.MjData(model)
    got = []
    cam = mujoco.MjvCamera()
    r = robotsim._RenderThread(mujoco, model, (64, 48), cam, lambda f: got.append((f.shape, len(got))))
    for k in range(6):
        data.qpos[2] = 0.1 * k
        r.draw(data)
    r.close()
    assert got == [((48, 64, 3), k) for k in range(6)]

    def broken(frame):
        raise OSError("disk full")

    r = robotsim._RenderThread(mujoco, model, (64, 48), cam, broken)
    r.draw(data)
    with pytest.raises(RobotError, match="drawing a video frame failed: OSError: disk full"):
        r.close()
