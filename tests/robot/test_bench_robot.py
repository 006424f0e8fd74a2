"""What bench_robot's figures rest on (benchmarks/bench_robot.py): the exported motion replayed from the file alone
(every step of every profile, a mobile base where the file's drives take it), franka_description's own kinematics,
and its counts refused when negative."""

from __future__ import annotations

import importlib.util
import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

from deskorg.robot import franka
from tests.helpers import ARM_MISSING, robot_arm

BENCH = Path(__file__).resolve().parents[2] / "benchmarks"
#: a franka_description checkout or bare git directory (its own files; never committed here)
DESCRIPTION = os.environ.get("DESKORG_FRANKA_DESCRIPTION")


@pytest.fixture(scope="module")
def bench():
    # loaded from its file (it puts benchmarks/ on sys.path itself, for its targets module)
    spec = importlib.util.spec_from_file_location("bench_robot", BENCH / "bench_robot.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("flag", ["--upright", "--mobile", "--picks", "--route"])
def test_a_negative_count_is_refused_not_run_as_none(bench, flag, capsys):
    with pytest.raises(SystemExit) as e:
        bench.main([flag, "-1"])
    assert e.value.code == 2 and "is not a whole number >= 0" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        bench.main(["--workers", "0"])


@pytest.mark.skipif(not DESCRIPTION, reason="DESKORG_FRANKA_DESCRIPTION (a franka_description checkout) not set")
def test_franka_description_s_own_files_give_the_transcribed_chain_and_limits(bench):
    chain = bench.Chain(DESCRIPTION)
    rng = np.random.default_rng(0)
    for q in rng.uniform(franka.LOWER, franka.UPPER, (50, 7)):
        assert np.allclose(chain.fk(q), franka.fk(q), atol=1e-12)
    assert np.array_equal(chain.lower, franka.LOWER) and np.array_equal(chain.upper, franka.UPPER)
    assert np.array_equal(chain.velocity, franka.VELOCITY)


def test_a_urdf_origin_is_roll_then_pitch_then_yaw_about_fixed_axes(bench):
    t = bench._origin((0.1, 0.2, 0.3), (math.pi / 2, 0.0, math.pi / 2))
    # roll a quarter turn about x, then yaw a quarter turn about z: x -> y, y -> z, z -> x
    assert np.allclose(t[:3, :3] @ [1, 0, 0], [0, 1, 0]) and np.allclose(t[:3, :3] @ [0, 1, 0], [0, 0, 1])
    assert np.allclose(t[:3, 3], [0.1, 0.2, 0.3])
    text = '<xacro:arg name="rpy_ee" default= "0 0 ${-pi/4}" />'
    assert bench._xacro_arg(text, "rpy_ee") == pytest.approx([0, 0, -math.pi / 4])
    with pytest.raises(ValueError, match="cannot read"):
        bench._xacro_arg('<xacro:arg name="x" default="0 0 ${__import__}" />', "x")


@pytest.fixture(scope="module")
def mobile_run(bench):
    """A panda-mobile pick-and-place that drives while holding, simulated, and its export."""
    if robot_arm() is None:
        pytest.skip(ARM_MISSING)
    from deskorg.robot.planfile import plan_to_dict
    from deskorg.robot.planner import make_plan
    from deskorg.robot.profiles import robot_profile
    from deskorg.robot.sim import simulate_plan
    from tests.robot.test_mobile import DESK, across

    prof = robot_profile("panda-mobile", DESK)
    plan = make_plan(*across(), robot=prof)
    r = simulate_plan(plan, robot=prof)
    assert [o.outcome for o in r.step_outcomes] == ["ok", "ok"]
    return plan, r, json.loads(json.dumps(plan_to_dict(plan, r.motions)))


@pytest.mark.slow
def test_every_straight_move_of_a_mobile_pick_and_place_is_checked_where_the_file_s_drives_take_the_base(
        bench, mobile_run):
    plan, r, data = mobile_run
    assert plan.steps[0].push is None and any(s.base[0] != s.base[1] for s in plan.steps)
    # bench_robot skipped mobile pick-and-place steps (pushes_only): their goal_tcp error went unseen
    e = bench.export_check(plan, r)
    assert e["profile"] == "panda-mobile" and e["linear"] >= 10
    assert e["pos_mm"] < 1.0 and e["ang_deg"] < 1.0 and e["outside"] == 0
    assert e["line_mm"] < 10.0
    # the replay reads the base from the file: a drive that ends 5 cm elsewhere moves every move after it
    moved = json.loads(json.dumps(data))
    drives = [sg for st in moved["steps"] for sg in st["motion"]["segments"] if sg["type"] == "base"]
    drives[1]["base_points"][-1]["pose"][1] += 0.05
    assert bench.replay_export(moved, bench.Chain())["pos_mm"] == pytest.approx(50.0, abs=1.0)
