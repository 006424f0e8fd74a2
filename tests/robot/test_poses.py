"""Poses and quaternions: properties against an independent rotation-matrix computation."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from deskorg.robot.poses import (
    Pose,
    base_to_desk,
    desk_to_base,
    quat_mul,
    quaternion_yaw,
    tool_down_quaternion,
    yaw_quaternion,
)

angles = st.floats(-math.pi, math.pi, allow_nan=False)
coords = st.floats(-2, 2, allow_nan=False)


def matrix(q):
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


@given(angles, angles)
def test_quaternion_product_is_rotation_composition(a, b):
    qa, qb = yaw_quaternion(a), tool_down_quaternion(b)
    assert np.allclose(matrix(quat_mul(qa, qb)), matrix(qa) @ matrix(qb), atol=1e-9)
    assert np.allclose(matrix(qa), rz(a), atol=1e-9)
    assert math.isclose(math.cos(quaternion_yaw(qa) - a), 1.0, abs_tol=1e-9)


@given(angles)
def test_tool_down_points_z_into_the_desk_and_x_along_the_yaw(yaw):
    m = matrix(tool_down_quaternion(yaw))
    assert np.allclose(m[:, 2], [0, 0, -1], atol=1e-9)
    assert np.allclose(m[:, 0], [math.cos(yaw), math.sin(yaw), 0], atol=1e-9)


@given(coords, coords, coords, angles, coords, coords, coords, angles)
def test_desk_and_base_frames_round_trip(x, y, z, yaw, dx, dy, dz, dyaw):
    p, d = Pose(x, y, z, yaw), Pose(dx, dy, dz, dyaw)
    back = base_to_desk(desk_to_base(p, d), d)
    assert math.isclose(back.x, x, abs_tol=1e-9) and math.isclose(back.y, y, abs_tol=1e-9)
    assert math.isclose(back.z, z, abs_tol=1e-9) and math.isclose(math.cos(back.yaw - yaw), 1, abs_tol=1e-9)
    b = desk_to_base(p, d)
    assert np.allclose([b.x, b.y], np.array([dx, dy]) + rz(dyaw)[:2, :2] @ [x, y], atol=1e-9)
