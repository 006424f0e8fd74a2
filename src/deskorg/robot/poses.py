"""Poses and frames of the robot path: planar desk poses, quaternions, and the ROS-style pose record.

A :class:`Pose` is a planar pose ``(x, y, z, yaw)``: a position and a rotation
about z, which is all a desk-top pick-and-place needs.  Quaternions are
``(x, y, z, w)`` as in ROS ``geometry_msgs/Quaternion``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import InputError

#: TF frame names written into plan files
DESK_FRAME = "desk"
WORLD_FRAME = "world"


@dataclass(frozen=True)
class Pose:
    """A planar pose: position (m) and rotation about z (rad)."""

    x: float
    y: float
    z: float
    yaw: float = 0.0

    def to_dict(self) -> dict[str, float]:
        return {"x": round(self.x, 6), "y": round(self.y, 6), "z": round(self.z, 6), "yaw": round(self.yaw, 6)}

    def quaternion(self) -> tuple[float, float, float, float]:
        """The rotation as a unit quaternion ``(x, y, z, w)``."""
        return yaw_quaternion(self.yaw)

    def moved(self, dx: float = 0.0, dy: float = 0.0, dz: float = 0.0) -> "Pose":
        return Pose(self.x + dx, self.y + dy, self.z + dz, self.yaw)


def wrap_angle(a: float) -> float:
    """``a`` wrapped into [-pi, pi)."""
    return (a + math.pi) % (2 * math.pi) - math.pi


def yaw_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """The quaternion ``(x, y, z, w)`` of a rotation by ``yaw`` about z."""
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


def tool_down_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """The quaternion of a tool frame whose z points down and whose x points along ``yaw`` in the plane:
    a rotation by ``yaw`` about z followed by pi about the (new) x axis."""
    c, s = math.cos(yaw / 2), math.sin(yaw / 2)
    # q_yaw * q_x(pi), with q_x(pi) = (1, 0, 0, 0) in (x, y, z, w)
    return (c, s, 0.0, 0.0)


def quaternion_yaw(q) -> float:
    """The rotation about z of a quaternion ``(x, y, z, w)`` that rotates only about z."""
    x, y, z, w = q
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def desk_to_base(p: Pose, desk_pose: Pose) -> Pose:
    """``p`` (desk frame) in the robot base frame, where the desk frame sits at ``desk_pose``."""
    c, s = math.cos(desk_pose.yaw), math.sin(desk_pose.yaw)
    return Pose(desk_pose.x + c * p.x - s * p.y, desk_pose.y + s * p.x + c * p.y, desk_pose.z + p.z,
                wrap_angle(p.yaw + desk_pose.yaw))


def base_to_desk(p: Pose, desk_pose: Pose) -> Pose:
    """The inverse of :func:`desk_to_base`."""
    c, s = math.cos(desk_pose.yaw), math.sin(desk_pose.yaw)
    dx, dy = p.x - desk_pose.x, p.y - desk_pose.y
    return Pose(c * dx + s * dy, -s * dx + c * dy, p.z - desk_pose.z, wrap_angle(p.yaw - desk_pose.yaw))


def parse_pose(text: str, what: str = "desk pose") -> Pose:
    """``"x,y,z,yaw"`` (metres, radians) as a :class:`Pose`; ``ValueError`` naming the bad text."""
    parts = [p.strip() for p in text.split(",")]
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        vals = []
    if len(vals) != 4 or not all(math.isfinite(v) for v in vals):
        raise InputError(f"{what} {text!r} is not 'x,y,z,yaw': four numbers (metres, radians) separated by commas")
    return Pose(*vals)


def quat_mul(a, b) -> tuple[float, float, float, float]:
    """The Hamilton product ``a * b`` of quaternions ``(x, y, z, w)`` (rotate by ``b``, then by ``a``)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz)


def matrix_quaternion(r) -> tuple[float, float, float, float]:
    """The unit quaternion ``(x, y, z, w)`` of the rotation matrix ``r`` (3x3, rows of floats), ``w >= 0``."""
    m = [[float(r[i][j]) for j in range(3)] for i in range(3)]
    tr = m[0][0] + m[1][1] + m[2][2]
    if tr > 0:
        s = 2 * math.sqrt(1 + tr)
        q = ((m[2][1] - m[1][2]) / s, (m[0][2] - m[2][0]) / s, (m[1][0] - m[0][1]) / s, s / 4)
    else:
        i = max(range(3), key=lambda k: m[k][k])
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2 * math.sqrt(1 + m[i][i] - m[j][j] - m[k][k])
        v = [0.0, 0.0, 0.0]
        v[i], v[j], v[k] = s / 4, (m[j][i] + m[i][j]) / s, (m[k][i] + m[i][k]) / s
        q = (v[0], v[1], v[2], (m[k][j] - m[j][k]) / s)
    n = math.sqrt(sum(c * c for c in q))
    sign = -1.0 if q[3] < 0 else 1.0
    return tuple(sign * c / n for c in q)  # type: ignore[return-value]


def pose_record(p: Pose, frame_id: str, orientation=None) -> dict:
    """``{frame_id, position: [x, y, z], orientation: [x, y, z, w]}`` (ROS ``PoseStamped`` fields); the
    orientation is ``p``'s yaw unless given."""
    q = p.quaternion() if orientation is None else orientation
    return {"frame_id": frame_id, "position": [round(p.x, 6), round(p.y, 6), round(p.z, 6)],
            "orientation": [round(float(v), 9) for v in q]}
