"""The robot registry: the profiles, the CLI's choices and the simulator's model all come from one entry."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from deskorg.cli import demo as cli_demo
from deskorg.cli import robot as cli_robot
from deskorg.core.domain import Desk
from deskorg.errors import InputError
from deskorg.robot import registry
from deskorg.robot.profiles import ROBOTS, default_mounts, robot_profile
from tests.helpers import ARM_MISSING, robot_arm

DESK = Desk(1.6, 0.9)


def _choices(command, option: str) -> tuple[str, ...]:
    return tuple(next(p for p in command.params if p.name == option).type.choices)


def test_the_cli_offers_exactly_the_registered_robots():
    names = registry.robot_names()
    assert names[:2] == ("panda", "panda-pair")
    assert _choices(cli_robot.plan_cmd, "robot_name") == names
    assert _choices(cli_robot.simulate_robot_cmd, "robot_name") == names + ("ideal",)
    assert _choices(cli_demo.demo, "robot") == registry.single_arm_robots()
    assert ROBOTS == names + ("ideal",)


def test_a_profile_is_its_registry_entry_at_the_desk():
    for name in registry.robot_names():
        d = registry.describe(name)
        p = robot_profile(name, DESK)
        assert [(a.name, a.frame_id) for a in p.arms] == list(d.arms)
        assert tuple(a.base for a in p.arms) == d.mounts(DESK) == default_mounts(name, DESK)
        assert (p.reach, p.min_reach, p.max_height) == (d.reach, d.min_reach, d.max_height)
        assert (p.stroke, p.force, p.payload, p.pad_depth) == (d.hand.stroke, d.hand.force, d.hand.payload,
                                                               d.hand.pad_depth)
    near, far = default_mounts("panda-pair", DESK)
    assert near.y == pytest.approx(-DESK.depth / 2 - registry.MOUNT_OFFSET) and near.yaw == pytest.approx(math.pi / 2)
    assert far.y == pytest.approx(DESK.depth / 2 + registry.MOUNT_OFFSET) and far.yaw == pytest.approx(-math.pi / 2)


def test_a_new_robot_is_one_entry(monkeypatch):
    monkeypatch.setattr(registry, "_REGISTRY", dict(registry._REGISTRY))
    small = replace(registry.FRANKA_HAND, name="small", stroke=0.05)
    registry.register_robot(replace(registry.describe("panda"), name="panda-small-hand", hand=small, reach=0.6))
    p = robot_profile("panda-small-hand", DESK)
    assert p.stroke == 0.05 and p.reach == 0.6 and "panda-small-hand" in registry.robot_names()
    assert registry.describe("panda-small-hand").mjcf == "deskorg.robot.mjcf:panda_xml"


def test_the_simulator_builds_the_arm_its_entry_names():
    if robot_arm() is None:  # pragma: no cover - the robot extra is not installed
        pytest.skip(ARM_MISSING)
    from deskorg.robot.mjcf import panda_xml

    assert registry.arm_mjcf("panda") == panda_xml()


def test_registry_refusals_name_what_is_wrong():
    with pytest.raises(InputError, match="unknown robot 'nao'; expected one of panda, panda-pair"):
        robot_profile("nao", DESK)
    with pytest.raises(InputError, match="already registered"):
        registry.register_robot(registry.describe("panda"))
    with pytest.raises(InputError, match="base is 'wheels'"):
        registry.register_robot(replace(registry.describe("panda"), name="x", base="wheels"))
    with pytest.raises(InputError, match="each with its own name"):
        registry.register_robot(replace(registry.describe("panda"), name="y", arms=(("a", "f"), ("a", "g"))))
