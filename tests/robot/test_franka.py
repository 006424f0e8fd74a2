"""The real Panda's model (deskorg.robot.franka) against Franka's own published kinematics, and the simulated arm
against it: the one place where the simulation's joints become a real arm's."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from deskorg.robot import franka
from tests.helpers import ARM_MISSING, robot_arm

#: Franka's published modified (Craig) Denavit-Hartenberg table for the arm (a, d, alpha per joint, then the flange),
#: from the FCI documentation's "Robot and interface specifications": written out here, not taken from franka.py
DH = ((0.0, 0.333, 0.0), (0.0, 0.0, -math.pi / 2), (0.0, 0.316, math.pi / 2), (0.0825, 0.0, math.pi / 2),
      (-0.0825, 0.384, -math.pi / 2), (0.0, 0.0, math.pi / 2), (0.088, 0.0, math.pi / 2))
FLANGE_D = 0.107


def _mdh(a, d, alpha, theta):
    ca, sa, ct, st_ = math.cos(alpha), math.sin(alpha), math.cos(theta), math.sin(theta)
    return np.array([[ct, -st_, 0, a], [st_ * ca, ct * ca, -sa, -d * sa], [st_ * sa, ct * sa, ca, d * ca],
                     [0, 0, 0, 1]])


def dh_fk(q) -> np.ndarray:
    """panda_hand_tcp from the DH table, the flange, the hand's -45 degree turn and its 103.4 mm TCP."""
    t = np.eye(4)
    for (a, d, alpha), th in zip(DH, q):
        t = t @ _mdh(a, d, alpha, th)
    t = t @ _mdh(0.0, FLANGE_D, 0.0, -math.pi / 4)
    tcp = np.eye(4)
    tcp[2, 3] = 0.1034
    return t @ tcp


joints = st.tuples(*[st.floats(float(lo), float(hi)) for lo, hi in zip(franka.LOWER, franka.UPPER)])


@settings(max_examples=200, deadline=None)
@given(joints)
def test_the_urdf_chain_agrees_with_franka_dh_table(q):
    a, b = franka.fk(q), dh_fk(q)
    assert np.allclose(a, b, atol=1e-9)


def test_ready_posture_points_the_hand_straight_down():
    # franka_description's "ready" posture: the hand points down, its fingers close along the base's y
    t = franka.fk([0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4])
    assert t[:3, 2] == pytest.approx([0.0, 0.0, -1.0], abs=1e-9)
    assert abs(t[1, 1]) == pytest.approx(1.0, abs=1e-9)
    assert t[:3, 3] == pytest.approx([0.3069, 0.0, 0.4866], abs=5e-4)


def test_limits_are_the_datasheet_s():
    assert franka.LOWER[6] == -2.8973 and franka.UPPER[6] == 2.8973
    assert franka.LOWER[5] == -0.0175 and franka.UPPER[5] == 3.7525
    assert franka.UPPER[3] == -0.0698
    assert list(franka.VELOCITY) == [2.175] * 4 + [2.61] * 3
    assert list(franka.ACCELERATION) == [15, 7.5, 10, 12.5, 15, 20, 20]
    assert list(franka.JERK) == [7500, 3750, 5000, 6250, 7500, 10000, 10000]
    q = np.array([0.1, 0.2, 0.3, -1.0, 0.4, 1.5, 2.0])
    assert np.allclose(franka.to_sim(franka.to_real(q)), q)
    assert franka.outside_limits([0, 0, 0, -1, 0, 1, 2.9]) == [6]
    assert franka.outside_limits([0, 0, 0, 0, 0, 1, 0]) == [3]


def test_the_simulated_arm_is_the_real_one_in_its_own_joint_convention():
    """The simulated model at ``to_sim(q)`` puts its TCP where the real Panda's ``panda_hand_tcp`` is at ``q``
    (within the 1.57-for-pi/2 rounding of the kitchen model's link frames), and its joint ranges lie inside the
    real limits."""
    if robot_arm() is None:  # pragma: no cover - the robot extra is not installed
        pytest.skip(ARM_MISSING)
    from deskorg.robot.mjcf import TCP_SITE, panda_xml
    from deskorg.robot.mjutil import import_mujoco

    mj = import_mujoco()
    m = mj.MjModel.from_xml_string(panda_xml())
    d = mj.MjData(m)
    adr = [m.joint(f"robot:panda0_joint{i}").qposadr[0] for i in range(1, 8)]
    lo, hi = franka.to_real(m.jnt_range[:7, 0]), franka.to_real(m.jnt_range[:7, 1])
    assert np.all(lo >= franka.LOWER) and np.all(hi <= franka.UPPER)
    # joint 7: the kitchen model's own range reached 0.785 rad past the real one; now the real range, all of it
    # that the kitchen's allows
    assert hi[6] == pytest.approx(franka.UPPER[6] - franka.LIMIT_MARGIN, abs=1e-5)
    rng = np.random.default_rng(0)
    site = m.site(TCP_SITE).id
    for _ in range(50):
        q = rng.uniform(franka.LOWER, franka.UPPER)
        d.qpos[adr] = franka.to_sim(q)
        mj.mj_kinematics(m, d)
        t = franka.fk(q)
        assert np.linalg.norm(d.site_xpos[site] - t[:3, 3]) < 5e-4
        r = d.site_xmat[site].reshape(3, 3).T @ t[:3, :3]
        assert math.degrees(math.acos(max(-1.0, min(1.0, (np.trace(r) - 1) / 2)))) < 0.2


def test_the_plan_schema_bounds_what_a_real_arm_would_read():
    import json
    from pathlib import Path

    import jsonschema

    from deskorg.robot.steps import OUTCOMES

    schema = json.loads((Path(__file__).resolve().parents[2] / "docs" / "plan.schema.json").read_text())
    seg = schema["$defs"]["segment"]["properties"]
    pos = seg["points"]["items"]["properties"]["positions"]["prefixItems"]
    vel = seg["points"]["items"]["properties"]["velocities"]["prefixItems"]
    assert [p["minimum"] for p in pos] == list(franka.LOWER) and [p["maximum"] for p in pos] == list(franka.UPPER)
    assert [p["maximum"] for p in vel] == list(franka.VELOCITY)
    assert schema["$defs"]["motion"]["properties"]["outcome"]["enum"] == list(OUTCOMES) + [None]
    point = {"$defs": schema["$defs"], **schema["$defs"]["segment"]["properties"]["points"]["items"]}
    good = {"time_from_start": 0.0, "positions": [0, 0, 0, -1, 0, 1, 0], "velocities": [0] * 7,
            "accelerations": [0] * 7}
    jsonschema.validate(good, point)
    for key, i, v in (("positions", 5, 10.0), ("velocities", 0, 50.0), ("accelerations", 1, 8.0)):
        bad = dict(good, **{key: [v if k == i else good[key][k] for k in range(7)]})
        with pytest.raises(jsonschema.ValidationError):
            jsonschema.validate(bad, point)
    motion = {"$defs": schema["$defs"], **schema["$defs"]["motion"]}
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate({"arm": "panda", "source": "simulate-robot", "joints": "franka_description",
                             "outcome": "banana", "carry_height": 0.2, "routed": [], "segments": []}, motion)
    frame = {"$defs": schema["$defs"], **schema["$defs"]["pose_record"]}
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate({"frame_id": "desk; rm -rf", "position": [0, 0, 0], "orientation": [0, 0, 0, 1]}, frame)
