"""Execute a plan with simulated Franka Panda arms in MuJoCo (the run driver): the world built
(:mod:`.mjcf`), one IK copy per arm (:mod:`.ik`), the controller (:mod:`.controller`), every step planned,
collision-checked (:mod:`.collision`), executed and judged (:mod:`.steps`, whose docstring lists the outcomes).

Each arm stands at its profile's mount, gravity-compensated; every control tick a ``mink`` differential-IK solve on
a kinematic copy of that arm turns the next tool-centre waypoint into joint targets for the servos.  Objects are
held only by finger contact and friction: no weld, no mocap object.

mujoco and mink are imported only inside :func:`run_arm`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..core.domain import Scene
from ..errors import InputError, MissingExtraError
from .controller import ArmController
from .ik import CTRL_DT, ArmIK
from .judge import Body, centres_and_tilts
from .mjcf import build_world
from .mjutil import import_mujoco
from .planner import Plan
from .profiles import RobotProfile
from .push_exec import run_push
from .registry import arm_mjcf
from .steps import StepExecutor, StepOutcome


@dataclass
class ArmRun:
    """The arm simulation's raw result: per-step outcomes, timings, and each object's
    :class:`~deskorg.robot.judge.Body` at the end (for the 3-D verdict), its final pose and tilt derived from it."""

    steps: list[StepOutcome]
    sim_time: float
    wall_time: float
    ik_ms: list[float]
    bodies: dict[str, Body] = field(default_factory=dict, repr=False)
    #: per step that ran (1-based), its validated motion (:func:`motion_record`)
    motions: dict[int, dict] = field(default_factory=dict, repr=False)

    @property
    def final(self) -> dict[str, tuple[float, float, float]]:
        """Each object's centre at the end."""
        return centres_and_tilts(self.bodies)[0]

    @property
    def tilt_deg(self) -> dict[str, float]:
        """Each object's tilt (degrees) at the end."""
        return centres_and_tilts(self.bodies)[1]


def run_arm(plan: Plan, robot: RobotProfile, friction: dict[str, float] | None = None,
            masses: dict[str, float] | None = None, pick_noise: float = 0.0, random_state: int | None = 0,
            on_step: Callable[[int, int], None] | None = None, frames=None, world: Scene | None = None) -> ArmRun:
    """Execute ``plan`` with ``robot``'s arms (see the module docstring).

    ``world``: the desk as it physically is, when it differs from the plan's ``current`` (the closed loop plans
    from a perceived desk and executes on the true one); the same object ids.  Default: ``plan.current``.

    ``friction`` / ``masses`` override per-object values (trials draw them); ``pick_noise`` (m) offsets every
    grasp by a Gaussian of that standard deviation per axis in the plane, drawn from ``random_state``.
    ``frames``, when given, is called as ``frames(mujoco, model, data)`` once and then ``tick()`` per physics step.
    ``on_step(done, total)`` is called exactly once per step, whatever its outcome.
    """
    mujoco = import_mujoco()
    try:
        import mink
    except ImportError as e:  # pragma: no cover - depends on the install
        raise MissingExtraError("--robot panda", "robot", e.name) from e
    rng = np.random.default_rng(random_state)
    physical = plan.current if world is None else world
    if sorted(physical.ids) != sorted(plan.current.ids):
        raise InputError(f"the simulated desk has objects {', '.join(physical.ids)}, the plan "
                         f"{', '.join(plan.current.ids)}: expected the same ids")
    world = build_world(mujoco, physical, robot, friction or {}, masses or {})
    xml = arm_mjcf(robot.name)
    iks = {a.name: ArmIK(mujoco, mink, a, xml) for a in robot.arms}
    data = world.data
    # With several arms each waits parked over its own edge (the ready pose hovers over the middle of the desk,
    # where the other arm works) until a step needs it.
    for a in robot.arms:
        q0 = iks[a.name].park if len(robot.arms) > 1 else iks[a.name].ready
        data.qpos[world.qadr[a.name]] = q0
        data.ctrl[world.act[a.name]] = q0
        iks[a.name].set_arm(q0)
        data.ctrl[world.fact[a.name]] = 0.04
    mujoco.mj_forward(world.model, data)
    tick = frames(mujoco, world.model, data) if frames is not None else None
    ctl = ArmController(world, iks, mink, tick)
    ctl.physics(int(0.2 / CTRL_DT))
    steps = StepExecutor(ctl, plan, robot, rng, pick_noise)
    outcomes: list[StepOutcome] = []
    t_wall = time.perf_counter()
    for n, s in enumerate(plan.steps, start=1):
        # a push (deskorg.robot.push) runs by its own executor, judged the same way
        outcomes.append(run_push(steps, n, s) if s.push is not None else steps.run(n, s))
        if on_step is not None:
            on_step(n, len(plan.steps))
    # park the arms out of the way (nothing hidden under a hand in the last frame) and let the desk settle
    ctl.watch("", ())
    for a in iks:
        if not ctl.parked[a]:
            ctl.home(a, park=True)
    ctl.physics(int(0.3 / CTRL_DT))
    bodies = {oid: world.body(oid) for oid in world.bid}
    ik_ms = [t * 1000 for ik in iks.values() for t in ik.times]
    return ArmRun(outcomes, float(data.time), time.perf_counter() - t_wall, ik_ms, bodies, steps.records)

