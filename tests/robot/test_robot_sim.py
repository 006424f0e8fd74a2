"""The physics check of a plan: MuJoCo executes it, and the outcome is measured, not assumed."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from click.testing import CliRunner

from deskorg.cli import main
from deskorg.core.annotation import annotate
from deskorg.core.catalogue import instance, load_catalogue
from deskorg.core.domain import Scene
from deskorg.core.packing import STUDY_DESK
from deskorg.robot import sim as robotsim
from deskorg.robot.planfile import plan_from_dict, plan_to_dict, write_plan
from deskorg.robot.planner import make_plan
from tests.helpers import box

try:
    mujoco = robotsim.import_mujoco()  # picks a headless GL backend before mujoco's first import
except RuntimeError:  # pragma: no cover - the robot extra is not installed
    pytest.skip("mujoco is not installed (pip install 'deskorg[robot]')", allow_module_level=True)

CANS = ("soda-can-red", "soda-can-blue", "soda-can-red", "soda-can-blue", "soda-can-red")


def cans_on_the_right(seed: int) -> Scene:
    """The study's start: 5 soda cans at random, non-overlapping spots on the right half of the desk."""
    cat = {o.id: o for o in load_catalogue()}
    rng = np.random.default_rng(seed)
    objs = []
    hw, hd = STUDY_DESK.width / 2, STUDY_DESK.depth / 2
    while len(objs) < len(CANS):
        x, y = rng.uniform(0.05, hw - 0.05), rng.uniform(-hd + 0.05, hd - 0.05)
        if all(math.hypot(x - o.x, y - o.y) > 0.09 for o in objs):
            objs.append(instance(cat[CANS[len(objs)]], f"can{len(objs) + 1}", x=float(x), y=float(y)))
    return annotate(Scene(scene="soda-cans", objects=tuple(objs), desk=STUDY_DESK))


def check_demo(current: Scene, goal: Scene):
    plan = make_plan(current, goal)
    result = robotsim.simulate_plan(plan)
    report = result.report()
    errors = {o["id"]: o["error_m"] for o in report["objects"]}
    print("final errors (m):", errors, "relations match:", report["relations_match"])
    assert set(errors) == {o.id for o in goal.objects}
    assert max(errors.values()) < 0.02, errors
    assert report["relations_match"], report["mismatches"]
    assert result.ok
    return result


def test_import_deskorg_does_not_import_mujoco():
    code = "import sys, deskorg, deskorg.robot.planner, deskorg.robot.sim; assert 'mujoco' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True)


@pytest.mark.slow
def test_soda_can_demo_hand_made_goal():
    """5 cans from random starts on the right half to a hand-made goal (annotated), as the study did."""
    current = cans_on_the_right(seed=7)
    spots = [(-0.55, 0.25), (-0.45, 0.25), (-0.35, 0.25), (-0.55, -0.25), (-0.45, -0.25)]
    goal = annotate(current.with_objects(o.moved(x, y) for o, (x, y) in zip(current.objects, spots)))
    check_demo(current, goal)


@pytest.mark.slow
def test_soda_can_demo_forest_goal():
    """The same with the goal organised by a random forest trained on study-shaped data (needs decode/layout)."""
    from deskorg.datasets.simulate import simulate_study
    from deskorg.models.registry import make_model

    model = make_model("forest", random_state=0).fit(simulate_study(participants=4, scenes=30, objects=5, seed=3))
    current = cans_on_the_right(seed=11)
    [goal] = model.organize([current.unplaced()])
    check_demo(current, goal)


@pytest.mark.slow
def test_place_noise_shows_in_the_errors_and_is_seeded():
    """An imprecise arm (4 mm per axis): errors become visible, stay under 2 cm, and repeat with the seed."""
    current = cans_on_the_right(seed=5)
    spots = [(-0.6, 0.3), (-0.45, 0.3), (-0.3, 0.3), (-0.6, -0.3), (-0.45, -0.3)]
    goal = annotate(current.with_objects(o.moved(x, y) for o, (x, y) in zip(current.objects, spots)))
    plan = make_plan(current, goal)
    noisy = robotsim.simulate_plan(plan, place_noise=0.004, random_state=1)
    assert noisy.max_error > 0.001  # an exact arm ends within about 0.1 mm (the demo tests)
    assert noisy.ok, noisy.report()
    assert robotsim.simulate_plan(plan, place_noise=0.004, random_state=1).errors == noisy.errors
    assert robotsim.simulate_plan(plan, place_noise=0.05, random_state=1).ok is False


def test_two_objects_swapping_places_complete_in_the_simulation():
    cur = Scene("swap", (box("a", 0.3, 0.2, 0.08, 0.08, shape="cylinder", h=0.1, mass=0.2),
                         box("b", -0.3, 0.2, 0.1, 0.06, h=0.05, mass=0.3), box("c", 0.4, -0.3, h=0.04)), STUDY_DESK)
    goal = annotate(Scene("swap", (cur.objects[0].moved(-0.3, 0.2), cur.objects[1].moved(0.3, 0.2), cur.objects[2]),
                          STUDY_DESK))
    plan = make_plan(cur, goal)
    assert any(s.kind == "buffer" for s in plan.steps)
    result = robotsim.simulate_plan(plan)
    assert result.max_error < 0.02 and result.relations_match, result.report()


def test_the_simulation_catches_a_carry_that_knocks_an_object_over():
    """Carried too low, the moved can sweeps through the one in its path: physics shows it."""
    cat = {o.id: o for o in load_catalogue()}
    a = instance(cat["soda-can-red"], "a", x=0.5, y=0.2)
    b = instance(cat["soda-can-blue"], "b", x=0.3, y=0.2)
    cur = Scene("knock", (a, b), STUDY_DESK)
    goal = Scene("knock", (a.moved(0.1, 0.2), b), STUDY_DESK)
    good = make_plan(cur, goal)
    assert robotsim.simulate_plan(good).ok
    raw = plan_to_dict(good)
    raw["steps"][0]["approach_height"] = 0.005  # valid on paper: positive; but the can is dragged through b
    low = plan_from_dict(json.loads(json.dumps(raw)))
    result = robotsim.simulate_plan(low)
    assert not result.ok
    assert result.errors["b"] > 0.02 or result.tilt_deg["b"] > robotsim.TILT_LIMIT


@pytest.mark.slow
def test_frames_video_and_the_top_down_fallback(tmp_path, monkeypatch):
    cur = Scene("one", (box("a", 0.3, 0.2, h=0.05),), STUDY_DESK)
    plan = make_plan(cur, Scene("one", (box("a", -0.3, 0.2, h=0.05),), STUDY_DESK))
    result = robotsim.simulate_plan(plan, fps=2, size=(160, 120))
    assert result.frames and result.ok
    if result.renderer.startswith("mujoco"):  # where a GL backend works: frames at the asked size and rate
        assert result.frames[0].shape == (120, 160, 3)
        assert len(result.frames) >= int(result.sim_time * 2)
    paths = robotsim.write_frames(result.frames, tmp_path / "frames")
    import imageio.v3 as iio

    assert iio.imread(paths[0]).ndim == 3
    robotsim.write_video(result.frames, tmp_path / "run.mp4", fps=2)
    assert (tmp_path / "run.mp4").stat().st_size > 1000
    with pytest.raises(ValueError, match="no frames"):
        robotsim.write_video([], tmp_path / "empty.mp4")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["frames", "run.mp4"]  # nothing half-written
    # Streaming to a sink keeps nothing in memory and counts the same frames.
    sink = robotsim.FrameWriter(tmp_path / "streamed")
    streamed = robotsim.simulate_plan(plan, fps=2, size=(160, 120), on_frame=sink)
    assert not streamed.frames and streamed.n_frames == len(sink.paths) == len(result.frames)

    def no_gl(*args, **kwargs):
        raise RuntimeError("no GL here")

    monkeypatch.setattr(mujoco, "Renderer", no_gl)
    fallback = robotsim.simulate_plan(plan, fps=2)
    assert fallback.renderer.startswith("deskorg.render top-down")
    assert len(fallback.frames) == len(plan.steps) + 2  # start, one per step, settled
    assert fallback.ok


@pytest.mark.slow
def test_cli_simulates_a_plan_and_refuses_a_bad_one_before_simulating(tmp_path, monkeypatch):
    cur = Scene("s", (box("a", 0.3, 0.2, h=0.05), box("b", -0.3, 0.2, h=0.05)), STUDY_DESK)
    goal = Scene("s", (box("a", -0.3, 0.2, h=0.05), box("b", 0.3, 0.2, h=0.05)), STUDY_DESK)
    write_plan(make_plan(cur, goal), tmp_path / "plan.json")
    r = CliRunner().invoke(main, ["simulate-robot", str(tmp_path / "plan.json"), "--report", str(tmp_path / "r.json"),
                                  "--frames", str(tmp_path / "frames"), "--fps", "1", "--size", "64x48"])
    assert r.exit_code == 0, r.output
    assert len(list((tmp_path / "frames").glob("frame-*.png"))) >= 3
    report = json.loads((tmp_path / "r.json").read_text())
    assert {o["id"] for o in report["objects"]} == {"a", "b"} and report["relations_match"] is True
    assert all(isinstance(o["error_m"], float) and o["error_m"] < 0.02 for o in report["objects"])

    bad = json.loads((tmp_path / "plan.json").read_text())
    bad["goal"]["objects"][1].update(x=-0.3, y=0.2)  # two objects to one spot
    (tmp_path / "bad.json").write_text(json.dumps(bad))
    monkeypatch.setattr(robotsim, "simulate_plan", lambda *a, **k: pytest.fail("simulated a bad plan"))
    r = CliRunner().invoke(main, ["simulate-robot", str(tmp_path / "bad.json"), "--report", str(tmp_path / "b.json")])
    assert r.exit_code == 2
    assert "objects a and b are sent to one spot" in r.output
    assert not (tmp_path / "b.json").exists()


def test_a_relation_flipped_at_a_boundary_within_the_plan_tolerance_is_not_a_mismatch():
    # the goal puts a on the quadrant line x = 0, b straight west of it; the end state has a 0.1 mm across the line
    desk = STUDY_DESK
    goal = Scene(scene="g", desk=desk, objects=(box("a", 0.0, 0.1), box("b", -0.3, 0.1)))
    nudged = goal.with_objects([box("a", -0.0001, 0.1), box("b", -0.3, 0.1)])
    far = goal.with_objects([box("a", -0.02, 0.1), box("b", -0.3, 0.1)])
    assert robotsim.compare_relations(goal, nudged)  # without a tolerance the flip is a mismatch
    bad, within = robotsim.relation_changes(goal, nudged, tolerance=0.005)
    assert bad == [] and within and any("quadrant" in w for w in within)
    bad, _ = robotsim.relation_changes(goal, far, tolerance=0.005)  # 2 cm off is not "at the goal"
    assert any("a: quadrant 1 wanted, got 2" == b for b in bad)
