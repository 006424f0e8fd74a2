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


def pose_record(p: Pose, frame_id: str, orientation=None) -> dict:
    """``{frame_id, position: [x, y, z], orientation: [x, y, z, w]}`` (ROS ``PoseStamped`` fields); the
    orientation is ``p``'s yaw unless given."""
    q = p.quaternion() if orientation is None else orientation
    return {"frame_id": frame_id, "position": [round(p.x, 6), round(p.y, 6), round(p.z, 6)],
            "orientation": [round(float(v), 9) for v in q]}
