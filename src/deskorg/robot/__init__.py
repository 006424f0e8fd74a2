"""From a desk as it is to the desk as the model organised it: plans, plan files and (with the ``robot`` extra)
their simulation.

* :func:`make_plan` / :class:`Planner` (:mod:`.planner`): the pick-and-place steps, checked; :class:`Plan`,
  :class:`PlanStep`;
* :func:`read_plan` / :func:`write_plan` (:mod:`.planfile`, ``docs/plan.md``);
* :func:`simulate_plan` (:mod:`.sim`) and :func:`closed_loop` (:mod:`.loop`) run plans in MuJoCo;
* :class:`Pose` (:mod:`.poses`), :func:`robot_profile` and :data:`ROBOTS` (:mod:`.profiles`);
* the robots offered, by name: :func:`robot_names`, :class:`RobotDescription`, :func:`register_robot`
  (:mod:`.registry`).

``import deskorg.robot`` is light: MuJoCo loads only when a simulation runs.
"""

from .._deprecated import lazy as _lazy

_LAZY = {
    **{n: "deskorg.robot.planner" for n in ("Plan", "PlanStep", "Planner", "make_plan")},
    **{n: "deskorg.robot.planfile" for n in ("read_plan", "write_plan")},
    "Pose": "deskorg.robot.poses", "parse_pose": "deskorg.robot.poses",
    "ROBOTS": "deskorg.robot.profiles", "RobotProfile": "deskorg.robot.profiles",
    "robot_profile": "deskorg.robot.profiles",
    "RobotDescription": "deskorg.robot.registry", "register_robot": "deskorg.robot.registry",
    "robot_names": "deskorg.robot.registry",
    "SimResult": "deskorg.robot.sim", "simulate_plan": "deskorg.robot.sim",
    "LoopResult": "deskorg.robot.loop", "closed_loop": "deskorg.robot.loop",
}
__all__ = sorted(_LAZY)
__getattr__, __dir__ = _lazy(__name__, _LAZY, __all__)
