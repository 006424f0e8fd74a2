"""The real Franka Emika Panda (FER) as a real arm sees it: franka_description's joint convention, its limits and its
forward kinematics; the one place where the simulated model's joint values become a real Panda's.

The simulated arm is the ``kitchen_franka`` MJCF (:mod:`deskorg.robot.mjcf`), whose joints 6 and 7 are zeroed
elsewhere than franka_description's (MoveIt's panda config, MuJoCo Menagerie's ``franka_emika_panda``):
``q_sim = q_real + SIM_OFFSET`` (measured: ``tests/robot/test_franka.py`` checks it against this module's forward
kinematics and an independent one from Franka's published DH table).  Everything a real arm or MoveIt reads
(exported joint positions, limits) goes through :func:`to_real`; the simulated model's joint ranges are the real
limits moved into its convention (:func:`sim_limits`), so the IK, the routes and the physics stay inside what the
real arm allows.

Sources (read 2026-12-25): franka_description ``robots/fer/kinematics.yaml`` and ``robots/fer/joint_limits.yaml``
(joint origins, position and velocity limits), ``end_effectors/franka_hand/franka_hand_arguments.xacro`` (the hand
turned -pi/4 on the flange, ``panda_hand_tcp`` 0.1034 m beyond it); libfranka ``include/franka/rate_limiting.h``
and Franka's "Robot and interface specifications" (acceleration and jerk limits).  Plain numpy: nothing here needs
MuJoCo.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

#: the real joints' names (ROS, franka_description); a prefixed arm's are ``{prefix}panda_joint1..7``
JOINT_NAMES = tuple(f"panda_joint{i}" for i in range(1, 8))
#: each joint's origin in its parent link (franka_description robots/fer/kinematics.yaml): xyz (m), rpy (rad)
ORIGINS = (((0.0, 0.0, 0.333), (0.0, 0.0, 0.0)),
           ((0.0, 0.0, 0.0), (-math.pi / 2, 0.0, 0.0)),
           ((0.0, -0.316, 0.0), (math.pi / 2, 0.0, 0.0)),
           ((0.0825, 0.0, 0.0), (math.pi / 2, 0.0, 0.0)),
           ((-0.0825, 0.384, 0.0), (-math.pi / 2, 0.0, 0.0)),
           ((0.0, 0.0, 0.0), (math.pi / 2, 0.0, 0.0)),
           ((0.088, 0.0, 0.0), (math.pi / 2, 0.0, 0.0)))
#: the flange (link 8) beyond joint 7 along its axis, the hand's turn on it, the TCP beyond the hand (m, rad)
FLANGE = 0.107
HAND_YAW = -math.pi / 4
TCP = 0.1034
#: position limits (rad), franka_description robots/fer/joint_limits.yaml
LOWER = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
UPPER = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
#: velocity (rad/s), acceleration (rad/s^2) and jerk (rad/s^3) limits (joint_limits.yaml; libfranka rate_limiting.h)
VELOCITY = np.array([2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61])
ACCELERATION = np.array([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0])
JERK = np.array([7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0])
#: franka_description's (and MoveIt's panda config's) "ready" posture: the hand pointing down 0.31 m in front of the
#: base, 0.49 m up
READY = (0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4)
#: the simulated (kitchen_franka) model's joint values minus the real ones
SIM_OFFSET = np.array([0.0, 0.0, 0.0, 0.0, 0.0, -math.pi / 2, -math.pi / 4])


def to_real(q_sim: Sequence[float]) -> np.ndarray:
    """The simulated model's joint positions (rows of 7, any leading shape) as the real Panda's."""
    return np.asarray(q_sim, dtype=float) - SIM_OFFSET


def to_sim(q_real: Sequence[float]) -> np.ndarray:
    """The inverse of :func:`to_real`."""
    return np.asarray(q_real, dtype=float) + SIM_OFFSET


#: the simulation keeps this far (rad) inside the real position limits: the differential IK's limit constraint lets
#: a joint pressed against it overshoot by up to ~0.15 mrad (measured on bench_robot's picks)
LIMIT_MARGIN = 0.002


def sim_limits(sim_lower: Sequence[float], sim_upper: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """The simulated model's joint ranges (``sim_lower``..``sim_upper``, its own convention) cut to the real limits
    (less :data:`LIMIT_MARGIN`) moved into that convention: what the simulation may use so that every posture is one
    the real arm reaches."""
    lo = np.maximum(np.asarray(sim_lower, dtype=float), to_sim(LOWER + LIMIT_MARGIN))
    hi = np.minimum(np.asarray(sim_upper, dtype=float), to_sim(UPPER - LIMIT_MARGIN))
    return lo, hi


def _rot(axis: int, a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    r = np.eye(3)
    r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
    return r


def _tf(xyz, rot: np.ndarray) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3] = rot
    t[:3, 3] = xyz
    return t


def fk(q_real: Sequence[float]) -> np.ndarray:
    """The 4x4 pose of ``panda_hand_tcp`` in ``panda_link0`` at the real joint positions ``q_real``: the URDF
    chain (each joint's origin, then its rotation about its z), the flange, the hand, the TCP."""
    t = np.eye(4)
    for q, (xyz, (r, p, y)) in zip(np.asarray(q_real, dtype=float), ORIGINS):
        t = t @ _tf(xyz, _rot(2, y) @ _rot(1, p) @ _rot(0, r)) @ _tf((0, 0, 0), _rot(2, float(q)))
    return t @ _tf((0, 0, FLANGE), _rot(2, HAND_YAW)) @ _tf((0, 0, TCP), np.eye(3))


def outside_limits(q_real: Sequence[float], tol: float = 1e-9) -> list[int]:
    """The (0-based) joints of ``q_real`` outside the real position limits by more than ``tol`` rad."""
    q = np.asarray(q_real, dtype=float)
    return [i for i in range(7) if q[i] < LOWER[i] - tol or q[i] > UPPER[i] + tol]
