"""The export's time parameterisation: the validated path kept, every joint within the real Panda's velocity,
acceleration and jerk limits along the whole profile, never faster than the simulation."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from deskorg.robot import franka, timing

pytest.importorskip("ruckig")


def _on_polyline(p, pts, tol=1e-9) -> bool:
    for a, b in zip(pts, pts[1:]):
        d = b - a
        u = float(np.clip(np.dot(p - a, d) / np.dot(d, d), 0.0, 1.0)) if np.dot(d, d) > 0 else 0.0
        if np.max(np.abs(a + u * d - p)) <= tol:
            return True
    return False


def _dense_check(tr: timing.Timed) -> None:
    assert all(x <= 1.0 + 1e-9 for x in tr.peak), tr.peak
    assert np.all(np.abs(tr.velocities) <= franka.VELOCITY) and np.all(np.abs(tr.accelerations) <= franka.ACCELERATION)
    assert not np.any(tr.velocities[0]) and not np.any(tr.velocities[-1])
    assert np.all(np.diff(tr.times) > 0)


waypoints = st.lists(st.tuples(*[st.floats(-0.8, 0.8) for _ in range(7)]), min_size=2, max_size=5)


@settings(max_examples=25, deadline=None)
@given(waypoints)
def test_a_joint_route_is_followed_piece_by_piece_within_every_limit(ws):
    w = [np.array(x) for x in ws]
    ticks = np.concatenate([np.linspace(a, b, 20)[1:] for a, b in zip(w, w[1:])])
    tr = timing.retime(ticks, curve=False, start=w[0])
    _dense_check(tr)
    assert np.allclose(tr.positions[0], w[0]) and np.allclose(tr.positions[-1], w[-1])
    assert all(_on_polyline(p, w, 1e-7) for p in tr.positions)  # every sample on the checked pieces


def test_a_straight_tool_move_keeps_its_curve_and_lasts_at_least_as_long_as_simulated():
    s = np.linspace(0.0, 1.0, 120)
    ticks = np.stack([0.6 * np.sin(1.5 * s + k) for k in range(7)], axis=1)
    tr = timing.retime(ticks, curve=True, min_duration=2.0)
    _dense_check(tr)
    assert tr.duration == pytest.approx(2.0, abs=timing.EXPORT_DT)
    assert np.allclose(tr.positions[-1], ticks[-1])
    fine = np.stack([np.interp(np.linspace(0, 1, 5000), s, ticks[:, k]) for k in range(7)], axis=1)
    dev = max(float(np.min(np.max(np.abs(fine - p), axis=1))) for p in tr.positions)
    assert dev < 1e-4  # on the simulated path (its 120 ticks interpolated), within 0.1 mrad
    fast = timing.retime(ticks, curve=True)
    _dense_check(fast)
    assert fast.duration < tr.duration and max(fast.peak) > 0.5  # without the floor it runs near a limit


def test_a_move_that_does_not_move_is_one_point_at_rest():
    q = np.tile(np.array(franka.READY), (4, 1))
    tr = timing.retime(q, curve=True, start=franka.READY)
    assert len(tr.times) == 1 and tr.duration == 0.0 and not np.any(tr.velocities)


def test_a_move_home_lasts_in_the_simulation_what_its_export_is_timed_by():
    """One count of control ticks (motion.substeps) for what the controller plays and what the export times: a park
    move's smoothstep peaks above JOINT_SPEED, and was played one target per tick while the export split those
    ticks (the exported home and park moves lasted 58% longer than simulated)."""
    from tests.helpers import ARM_MISSING, robot_arm

    if robot_arm() is None:  # pragma: no cover - the robot extra is not installed
        pytest.skip(ARM_MISSING)
    import mink

    from deskorg.core.domain import Desk, Scene
    from deskorg.robot.controller import JOINT_SPEED, ArmController
    from deskorg.robot.ik import CTRL_DT, ArmIK
    from deskorg.robot.mjcf import build_world
    from deskorg.robot.motion import tick_times
    from deskorg.robot.profiles import robot_profile
    from deskorg.robot.sim import import_mujoco

    mj = import_mujoco()
    prof = robot_profile("panda", Desk(1.6, 0.9))
    w = build_world(mj, Scene(scene="s", desk=Desk(1.6, 0.9), objects=()), prof, {}, {})
    arm = prof.arms[0]
    ik = ArmIK(mj, mink, arm)
    w.data.qpos[w.qadr[arm.name]] = w.data.ctrl[w.act[arm.name]] = ik.ready
    ctl = ArmController(w, {arm.name: ik}, mink)
    start, t0 = np.array(w.data.ctrl[w.act[arm.name]]), w.data.time
    assert ctl.home(arm.name, park=True) is None
    (_, _, _, path), = ctl.log
    played = w.data.time - t0 - 0.2  # less the settle after it
    assert played == pytest.approx(float(tick_times(path, dt=CTRL_DT, vmax=JOINT_SPEED, start=start)[-1]), abs=1e-6)
    # and no joint target moved faster than JOINT_SPEED on the way (the smoothstep's peak split)
    assert played > len(path) * CTRL_DT


def test_every_exported_point_of_a_curve_is_within_the_limits_not_only_the_checked_profile():
    # the limits were checked every 1 ms of the profile; an exported sample between two such checks reached 1.025x
    # the acceleration limit on this curve (the 150th of bench-like random ones; bench_robot found one at 1.01x)
    from scipy.interpolate import CubicSpline

    rng = np.random.default_rng(0)
    for _ in range(150):
        n = rng.integers(3, 8)
        ctrl = rng.uniform(-0.6, 0.6, (n, 7)).cumsum(axis=0) * rng.uniform(0.05, 0.5)
    ticks = CubicSpline(np.linspace(0, 1, n), ctrl)(np.linspace(0, 1, 200))
    tr = timing.retime(ticks, curve=True)
    assert np.max(np.abs(tr.accelerations) / franka.ACCELERATION) <= 1.0
    assert np.max(np.abs(tr.velocities) / franka.VELOCITY) <= 1.0
    assert np.allclose(tr.positions[-1], ticks[-1]) and np.allclose(tr.positions[0], ticks[0])
