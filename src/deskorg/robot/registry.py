"""The robots deskorg offers, by name: what each one is built from, which hand it carries and where it stands.

One :class:`RobotDescription` per robot is all the CLI (``--robot`` choices), the planner (through
:func:`deskorg.robot.profiles.robot_profile`, the reach and hand limits every step is checked against) and the
simulator (the MJCF it builds the arms from) read, so that a new robot is one :func:`register_robot` call.

Plain data: nothing here imports MuJoCo.  ``mjcf`` names the function that builds one arm's MJCF as
``"module:function"``, resolved only when a simulation runs (:func:`arm_mjcf`).
"""

from __future__ import annotations

import importlib
import math
from dataclasses import dataclass
from typing import Callable

from ..core.domain import Desk
from ..errors import InputError
from .poses import Pose

#: the arm's base stands this far (m) beyond the desk's edge, its base at desk-top height
MOUNT_OFFSET = 0.10


@dataclass(frozen=True)
class Hand:
    """A parallel gripper: its stroke (m, fully open), its continuous grip force (N) and the payload (kg) the arm
    carries with it.  ``pad_depth``: how far the finger pads reach below the TCP (m)."""

    name: str
    stroke: float
    force: float
    payload: float
    pad_depth: float


@dataclass(frozen=True)
class RobotDescription:
    """One robot: ``arms`` as ``(name, TF frame of its base)`` pairs, their default base poses at a desk
    (``mounts(desk)``, desk frame, one per arm), the arm's MJCF (``mjcf``, ``"module:function"``), its hand, and the
    reach limits of a top-down grasp (``reach``, ``min_reach``: horizontal distance of the TCP from the base axis;
    ``max_height``: above the base).  ``base``: ``"fixed"`` (mounted) or ``"mobile"`` (the mounts are where it
    starts)."""

    name: str
    summary: str
    arms: tuple[tuple[str, str], ...]
    mounts: Callable[[Desk], tuple[Pose, ...]]
    mjcf: str
    hand: Hand
    reach: float
    min_reach: float
    max_height: float
    base: str = "fixed"


_REGISTRY: dict[str, RobotDescription] = {}


def register_robot(d: RobotDescription) -> RobotDescription:
    """Add ``d`` to the registry (its name must be new); returns it."""
    if d.name in _REGISTRY or d.name == "ideal":
        raise InputError(f"robot {d.name!r} is already registered")
    if d.base not in ("fixed", "mobile"):
        raise InputError(f"robot {d.name!r}: base is {d.base!r}, expected 'fixed' or 'mobile'")
    if not d.arms or len({a for a, _ in d.arms}) != len(d.arms):
        raise InputError(f"robot {d.name!r}: expected at least one arm, each with its own name")
    _REGISTRY[d.name] = d
    return d


def robot_names() -> tuple[str, ...]:
    """The registered robots' names, in registration order (``ideal``, the mocap gripper, is not one)."""
    return tuple(_REGISTRY)


def single_arm_robots() -> tuple[str, ...]:
    """The registered robots with one arm (the closed loop's demo drives one arm)."""
    return tuple(n for n, d in _REGISTRY.items() if len(d.arms) == 1)


def describe(name: str) -> RobotDescription:
    """The description of robot ``name``; :class:`~deskorg.errors.InputError` naming the known ones otherwise."""
    try:
        return _REGISTRY[name]
    except KeyError:
        raise InputError(f"unknown robot {name!r}; expected one of {', '.join(_REGISTRY)}") from None


def arm_mjcf(name: str) -> str:
    """One arm of robot ``name`` as a standalone MJCF string (its ``mjcf`` builder called)."""
    module, _, func = describe(name).mjcf.partition(":")
    return getattr(importlib.import_module(module), func)()


def _near(desk: Desk) -> Pose:
    return Pose(0.0, -desk.depth / 2 - MOUNT_OFFSET, 0.0, math.pi / 2)


def _far(desk: Desk) -> Pose:
    return Pose(0.0, desk.depth / 2 + MOUNT_OFFSET, 0.0, -math.pi / 2)


#: Franka Hand: 80 mm stroke, 70 N continuous grip force; the Panda's 3 kg payload.  The pads end 8 mm beyond the
#: standard hand's ``panda_hand_tcp`` (deskorg.robot.mjcf.PAD_END; the simulated hand is built to match).
FRANKA_HAND = Hand("franka-hand", stroke=0.08, force=70.0, payload=3.0, pad_depth=0.008)

# Franka Emika Panda: 855 mm nominal reach.  Measured with the gymnasium-robotics MJCF and mink (descending
# from 0.3 m): top-down TCPs at 0.046-0.2 m solve to < 0.5 mm from 0.26 to 0.78 m out at every bearing
# tried; min_reach keeps 4 cm inside that (tests/robot/test_arm.py re-checks the edges).  Reach is 0.68 m, not
# the 0.74 m IK solves: in the benchmark's randomised picks most grasp failures (missed, dropped, knocked:
# the arm stretched flat, its links low over the desk) had an end 0.69-0.74 m out, so the profile does not
# claim that ring.  With the standard hand's TCP (pads 8 mm beyond it) the lowest grasp is 0.010 m: at
# 0.30-0.68 m it solves from the ready posture at every bearing (measured at -120 to 120 degrees in 30-degree
# steps, 0.62-0.68 m out: 0.0 mm), the controller going back to ready when a dry run from elsewhere fails.
_PANDA = dict(mjcf="deskorg.robot.mjcf:panda_xml", hand=FRANKA_HAND, reach=0.68, min_reach=0.30, max_height=0.45)

register_robot(RobotDescription(
    "panda", "one Franka Panda at the middle of the desk's near edge, facing it",
    (("panda", "panda_link0"),), lambda desk: (_near(desk),), **_PANDA))
register_robot(RobotDescription(
    "panda-pair", "two Franka Pandas facing each other across the desk, at the middle of its near and far edges",
    (("left", "left_panda_link0"), ("right", "right_panda_link0")), lambda desk: (_near(desk), _far(desk)), **_PANDA))
register_robot(RobotDescription(
    "panda-mobile", "one Franka Panda on a holonomic base that drives around the desk (deskorg.robot.mobile), "
    "starting at the middle of its near edge",
    (("panda", "panda_link0"),), lambda desk: (_near(desk),), base="mobile", **_PANDA))
