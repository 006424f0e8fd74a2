"""Robot commands: ``deskorg plan`` (pick-and-place steps) and ``deskorg simulate-robot`` (MuJoCo check)."""

from __future__ import annotations

import json
import time
from contextlib import ExitStack

import click
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
)

from ..core.domain import Scene
from ..core.files import atomic_dir, atomic_write_text, check_output_dir, check_output_file
from ..core.scenefile import read_scenes
from ..errors import InputError
from ..robot.planfile import read_plan, write_plan
from ..robot.planner import make_plan, with_verdicts
from ..robot.poses import Pose, base_to_desk, parse_pose
from ..robot.profiles import robot_profile
from ..robot.registry import robot_names
from . import main
from ._common import (
    err_console,
    friendly_errors,
    info,
    plain_numbers,
    refuse_empty,
    refuse_input_as_output,
    seed_option,
)


def _pick_scene(scenes: list[Scene], scene_id: str | None, path: str) -> Scene:
    if scene_id is not None:
        for s in scenes:
            if s.scene == scene_id:
                return s
        raise InputError(f"{path}: no scene {scene_id!r} (scenes: {', '.join(s.scene for s in scenes[:10])})")
    if len(scenes) != 1:
        raise InputError(f"{path} has {len(scenes)} scenes; choose one with --scene")
    return scenes[0]


@main.command("plan")
@click.option("--current", "current_path", required=True, type=click.Path(dir_okay=False, allow_dash=True),
              help="The desk as it is now (scene file, placed).")
@click.option("--goal", "goal_path", required=True, type=click.Path(dir_okay=False, allow_dash=True),
              help="The organized desk (scene file, placed; e.g. from organize).")
@click.option("--scene", "scene_id", default=None,
              help="Scene id to plan for when a file holds several (both files must have it).")
@click.option("-o", "--output", default="-", show_default=True, type=click.Path(dir_okay=False, allow_dash=True),
              help="PLAN.json, or PLAN.yaml/.yml for YAML ('-' writes JSON to stdout).")
@click.option("--desk-pose", default=None, metavar="x,y,z,yaw",
              help="The desk frame's pose in the robot base frame (m, rad): poses are then written in the base frame.")
@click.option("--tolerance", default=0.005, show_default=True, type=click.FloatRange(min=0, min_open=True),
              help="An object within this distance (m) of its goal is left alone.")
@click.option("--approach", default=0.10, show_default=True, type=click.FloatRange(min=0, min_open=True),
              help="Lift above pick and place poses (m); raised where needed to clear the tallest object.")
@click.option("--robot", "robot_name", default=None, type=click.Choice(robot_names()),
              help="Check every step for this robot (reach, grasp, finger clearance) and refuse a plan it cannot "
                   "execute; adds grasp poses and verdicts to the file.")
@click.option("--mount", "mounts", multiple=True, metavar="x,y,z,yaw",
              help="An arm's base pose in the desk frame (m, rad), once per arm; default: docs/plan.md.")
@friendly_errors
def plan_cmd(current_path: str, goal_path: str, scene_id: str | None, output: str, desk_pose: str | None,
             tolerance: float, approach: float, robot_name: str | None, mounts: tuple[str, ...]) -> None:
    """Plan the pick-and-place steps that take the CURRENT desk to the GOAL (docs/plan.md).

    \b
    deskorg plan --current now.jsonl --goal organized.jsonl -o plan.json
    deskorg plan --current now.jsonl --goal organized.jsonl --desk-pose 0.6,0,0.72,1.5708 -o plan.yaml
    """
    refuse_input_as_output([("-o", output)], current_path, goal_path)
    pose = parse_pose(desk_pose) if desk_pose is not None else None
    current = _pick_scene(read_scenes(current_path), scene_id, current_path)
    goal = _pick_scene(read_scenes(goal_path), scene_id if scene_id is not None else None, goal_path)
    robot = None
    if mounts and robot_name is None:
        raise InputError("--mount needs --robot")
    if robot_name is not None:
        bases = [parse_pose(m, "--mount") for m in mounts] or None
        robot = robot_profile(robot_name, current.desk, bases)
        if pose is not None:
            # --desk-pose says where the desk is in the (first) arm's base frame: that arm stands there
            if mounts:
                raise InputError("give --desk-pose or --mount, not both: each says where the arm stands")
            first = base_to_desk(Pose(0.0, 0.0, 0.0, 0.0), pose)
            robot = robot.with_mount([first] + [a.base for a in robot.arms[1:]])
    plan = make_plan(current, goal, tolerance=tolerance, approach_height=approach, desk_pose=pose,
                     where=(current_path, goal_path), robot=robot)
    write_plan(plan, output)
    n_buf = sum(s.kind == "buffer" for s in plan.steps)
    n_hand = sum(s.kind == "handover" for s in plan.steps)
    if output != "-":
        checked = f", every step feasible for {robot.name}" if robot is not None else ""
        hand = f"{n_hand} hand-over{'s' if n_hand != 1 else ''} between the arms, " if n_hand else ""
        info(f"planned {len(plan.steps)} steps ({hand}{n_buf} via a buffer spot, {len(plan.unchanged)} objects left "
             f"alone{checked}) -> {output}")


@main.command("simulate-robot")
@click.argument("plan_path", metavar="PLAN.json", type=click.Path(dir_okay=False))
@click.option("--video", default=None, type=click.Path(dir_okay=False), callback=refuse_empty,
              help="Write an mp4 of the run.")
@click.option("--frames", "frames_dir", default=None, type=click.Path(file_okay=False), callback=refuse_empty,
              help="Write PNG frames to this directory.")
@click.option("--report", "report_path", default=None, type=click.Path(dir_okay=False, allow_dash=True),
              callback=refuse_empty,
              help="Write the per-object errors and the relations check as JSON ('-' for stdout).")
@click.option("--trajectories", "trajectories_path", default=None, type=click.Path(dir_okay=False),
              callback=refuse_empty,
              help="With an arm: write the plan again with each step's validated motion (timed joint trajectories, "
                   "gripper commands, attach/detach events; docs/plan.md) for a MoveIt replay.")
@click.option("--fps", default=10, show_default=True, type=click.IntRange(1, 60), help="Frames per simulated second.")
@click.option("--size", default="480x320", show_default=True, metavar="WxH", help="Frame size in pixels.")
@click.option("--place-noise", default=0.0, show_default=True, type=click.FloatRange(min=0),
              help="Ideal gripper only: each set-down lands off by this standard deviation (m) per axis.")
@click.option("--robot", "robot_name", default=None, type=click.Choice(robot_names() + ("ideal",)),
              help="Who executes the plan: a simulated Panda (or two), or the ideal mocap gripper (fast logic "
                   "check). Default: the plan's robot, else ideal.")
@seed_option
@friendly_errors
def simulate_robot_cmd(plan_path: str, video: str | None, frames_dir: str | None, report_path: str | None,
                       trajectories_path: str | None, fps: int, size: str, place_noise: float, robot_name: str | None,
                       seed: int) -> None:
    """Execute PLAN.json in a MuJoCo physics scene and report where every object ended up.

    The plan is validated whole first; a bad plan is refused before anything is simulated.
    Exit status 1 when an object does not end where the goal wants it in 3-D (within 2 cm in the plane,
    upright, on the desk or IN what the goal puts it in), the goal relations do not hold (or the goal is
    contradictory, or does not name every object of the desk), or (with an arm) a step's outcome is not ok.

    \b
    deskorg simulate-robot plan.json --frames frames/ --report report.json
    deskorg simulate-robot plan.json --robot panda --video run.mp4
    deskorg simulate-robot plan.json --robot panda --trajectories validated.json
    """
    refuse_input_as_output([("--video", video), ("--frames", frames_dir), ("--report", report_path),
                            ("--trajectories", trajectories_path)], plan_path)
    if video and frames_dir:
        raise InputError("give --video or --frames, not both")
    width, height = plain_numbers(size.lower(), f"--size {size!r} is not WxH in pixels, e.g. 480x320", kind=int,
                                  sep="x", count=2)
    if min(width, height) < 1:
        raise InputError(f"--size {size!r} is not WxH in pixels, e.g. 480x320")
    plan = read_plan(plan_path)
    from ..robot.sim import FrameWriter, VideoWriter, gl_backend, simulate_plan

    if robot_name is None:
        robot = plan.robot
    elif robot_name == "ideal":
        robot = None
    elif plan.robot is not None and plan.robot.name == robot_name:
        robot = plan.robot  # keep the plan's mounts
    else:
        robot = robot_profile(robot_name, plan.current.desk)
    if robot is not None and place_noise:
        raise InputError("--place-noise models the ideal gripper; the simulated arm has its own errors")
    if trajectories_path and robot is None:
        raise InputError(f"--trajectories needs an arm (--robot {' or '.join(robot_names())}): the ideal gripper has no "
                         "joints")
    if trajectories_path:
        check_output_file(trajectories_path)

    sink, video_fps = None, fps
    if frames_dir:
        check_output_dir(frames_dir)  # refuse a folder of other files before simulating
    if report_path and report_path != "-":
        check_output_file(report_path)
    if video or frames_dir:
        if gl_backend() is None:
            info("no MuJoCo GL backend works here (try MUJOCO_GL=egl or osmesa): drawing one top-down frame "
                 "per step with deskorg.render instead")
            video_fps = 1
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    # Frames go into a temporary folder swapped in whole, a video into a temporary file renamed on success:
    # a run that fails half-way leaves the previous output as it was.
    with ExitStack() as stack:
        if video:
            sink = stack.enter_context(VideoWriter(video, video_fps))
        elif frames_dir:
            sink = FrameWriter(stack.enter_context(atomic_dir(frames_dir)))
        frames = [0]

        def counted(frame):
            frames[0] += 1
            sink(frame)

        t0 = time.perf_counter()
        with Progress(*columns, console=err_console, transient=True, disable=not err_console.is_terminal) as bar:
            task = bar.add_task("simulating steps", total=len(plan.steps))

            def on_step(done: int, total: int) -> None:
                bar.update(task, completed=done)
                if not err_console.is_terminal:  # into a log: a line per step, not silence until the end
                    info(f"simulated step {done}/{total} ({time.perf_counter() - t0:.0f} s"
                         + (f", {frames[0]} frames)" if sink is not None else ")"))

            result = simulate_plan(plan, fps=fps if sink else 0, size=(width, height), place_noise=place_noise,
                                   random_state=seed, on_step=on_step, on_frame=counted if sink else None,
                                   robot=robot)
        report = result.report()
        if report_path:  # written before the frames or video land: a failure here leaves every output as it was
            atomic_write_text(report_path, json.dumps(report, indent=2) + "\n")
        if trajectories_path:
            # the plan with the robot that ran it, so that the arm names and frames of the motions are its own
            # and each step's verdict for it (a plan read back carries none)
            write_plan(with_verdicts(plan, robot), trajectories_path, result.motions)
    if sink is not None:
        info(f"wrote {result.n_frames} frames ({result.renderer}) -> {video or frames_dir}")
    for st in report["step_outcomes"]:
        extra = f", slip {st['slip_m'] * 1000:.1f} mm" if st["slip_m"] is not None else ""
        kind = plan.steps[st["step"] - 1].kind if 0 < st["step"] <= len(plan.steps) else "goal"
        via = ", hand-over: set down for the other arm" if kind == "handover" else ""
        info(f"  step {st['step']:>2} {st['object']:>12} ({st['arm'] or '-'}{via}): {st['outcome']}{extra}"
             + (f" ({st['detail']})" if st["detail"] else ""))
    for o in report["objects"]:
        info(f"  {o['id']:>12}: error {o['error_m'] * 1000:.2f} mm, tilt {o['tilt_deg']:.1f} deg"
             + (f"; {'; '.join(o['problems'])}" if o["problems"] else ""))
    rel = "match" if report["relations_match"] else "DO NOT match: " + "; ".join(report["mismatches"][:5])
    if report["relations_within_tolerance"]:
        rel += (f" ({len(report['relations_within_tolerance'])} within the plan's {plan.tolerance * 1000:g} mm "
                f"tolerance at a boundary: " + "; ".join(report["relations_within_tolerance"][:3]) + ")")
    if report["goal_missing"]:
        # a partial goal is not a desk: its relations say nothing of the objects it leaves out
        rel = (f"not judged: the goal names {len(report['objects']) - len(report['goal_missing'])} of "
               f"{len(report['objects'])} objects ({', '.join(report['goal_missing'])} left where they were); "
               + ("over the whole desk they " + rel if report["relations_match"] else rel))
    info(f"max error {report['max_error_m'] * 1000:.2f} mm (limit {report['error_limit_m'] * 1000:g} mm); "
         f"goal relations {rel}")
    if not result.ok:
        raise SystemExit(1)

