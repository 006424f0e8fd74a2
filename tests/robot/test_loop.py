"""The closed loop (`deskorg demo --robot`): its photos perceive back to the desk they draw, its desk is
reachable everywhere, relation accuracy counts what is missing, and (slow) the whole loop runs."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("cv2", reason="the closed loop perceives photos: the vision extra (OpenCV)")

from deskorg.cli import main  # noqa: E402
from deskorg.core.annotation import annotate  # noqa: E402
from deskorg.core.domain import Desk  # noqa: E402
from deskorg.core.geometry import centre  # noqa: E402
from deskorg.core.scenefile import read_scenes  # noqa: E402
from deskorg.perceive import perceive  # noqa: E402
from deskorg.robot.loop import DEMO_DESK, DEMO_SETBACK, desk_photo, messy_desk, relation_accuracy  # noqa: E402
from deskorg.robot.poses import Pose  # noqa: E402
from deskorg.robot.profiles import reaches, robot_profile  # noqa: E402

PANDA = robot_profile("panda", DEMO_DESK, [Pose(0.0, -DEMO_DESK.depth / 2 - DEMO_SETBACK, 0.0, math.pi / 2)])


@settings(max_examples=6, deadline=None)
@given(st.integers(0, 10_000), st.sampled_from([DEMO_DESK, Desk(1.6, 0.9)]))
def test_the_drawn_photo_perceives_back_to_its_desk(seed, desk):
    prof = robot_profile("panda-pair", desk) if desk.width > 1 else PANDA
    truth = messy_desk(desk, prof, 4, np.random.default_rng(seed))
    img, corners = desk_photo(truth, seed=seed)
    seen = perceive(img, desk, corners=corners)
    assert len(seen.objects) == len(truth.objects)
    for t in truth.objects:
        assert min(math.dist(centre(t), centre(o)) for o in seen.objects) < 0.01
        nearest = min(seen.objects, key=lambda o: math.dist(centre(t), centre(o)))
        assert nearest.color == t.color


def test_every_object_centre_on_the_demo_desk_is_reachable():
    # the reason for the demo's small desk and set-back mount: any layout the model picks can be executed
    hw, hd = DEMO_DESK.width / 2 - 0.035, DEMO_DESK.depth / 2 - 0.035
    for x in np.linspace(-hw, hw, 15):
        for y in np.linspace(-hd, hd, 7):
            assert reaches(PANDA.arms[0], PANDA, float(x), float(y), 0.05), (x, y)


def test_relation_accuracy_counts_a_missing_object_as_wrong():
    goal = annotate(messy_desk(DEMO_DESK, PANDA, 4, np.random.default_rng(3)))
    assert relation_accuracy(goal, goal)[0] == 1.0
    acc, same, total = relation_accuracy(goal, goal.with_objects(goal.objects[1:]))
    assert total == 4 + 4 * 3 and same == 3 + 3 * 2 and acc == pytest.approx(same / total)
    moved = goal.with_objects([goal.objects[0].moved(-goal.objects[0].x, -goal.objects[0].y)] + list(goal.objects[1:]))
    assert relation_accuracy(goal, moved)[0] < 1.0


@pytest.mark.slow
def test_demo_robot_runs_the_closed_loop(tmp_path):
    pytest.importorskip("mink")
    out = tmp_path / "loop"
    r = CliRunner().invoke(main, ["demo", "--robot", "panda", "--objects", "4", "--seed", "1", "-o", str(out)])
    assert r.exit_code == 0, r.output
    rep = json.loads((out / "report.json").read_text())
    assert rep["robot"] == "panda" and rep["objects"] == 4 and len(rep["step_outcomes"]) == rep["steps"] >= 1
    from deskorg.robot.steps import OUTCOMES

    assert {s["outcome"] for s in rep["step_outcomes"]} <= set(OUTCOMES)
    # the physics ran the true desk; a failed step says whether perception was to blame
    assert rep["simulated"].startswith("the true desk")
    assert all((s["cause"] is None) == (s["outcome"] == "ok") for s in rep["step_outcomes"])
    assert rep["perception_caused_failures"] <= sum(s["outcome"] != "ok" for s in rep["step_outcomes"])
    # the executed desk keeps most of the model's goal relations (the study's simple reference is far below)
    assert rep["relation_accuracy_executed"] >= 0.8
    assert rep["relation_accuracy_perceived_after"] is not None
    for name in ("before.png", "after.png", "side_by_side.png", "plan.json", "scenes.jsonl"):
        assert (out / name).stat().st_size > 0
    scenes = read_scenes(out / "scenes.jsonl")
    assert [s.scene.rsplit("-", 1)[1] for s in scenes] == ["truth", "perceived", "goal", "executed"]


def test_the_side_by_side_figure_is_readable_names_each_object_once_and_never_covers_a_quadrant_number():
    from types import SimpleNamespace

    from deskorg.robot.loop import side_by_side

    # a crowded goal: objects in every corner of the desk, where the quadrant numbers used to be drawn
    truth = messy_desk(DEMO_DESK, PANDA, 4, np.random.default_rng(5))
    hw, hd = DEMO_DESK.width / 2 - 0.04, DEMO_DESK.depth / 2 - 0.04
    goal = truth.with_objects(o.moved(x, y) for o, (x, y) in zip(truth.objects, [(hw, hd), (-hw, hd), (-hw, -hd),
                                                                                (hw, -hd)]))
    img, corners = desk_photo(truth, seed=5)
    seen = perceive(img, DEMO_DESK, corners=corners)
    after, after_corners = desk_photo(goal, seed=6)
    seen_after = perceive(after, DEMO_DESK, corners=after_corners)
    result = SimpleNamespace(goal=goal.with_objects(
        o.moved(*centre(g)) for o, g in zip(sorted(seen.objects, key=lambda o: o.id), goal.objects)),
        perceived=seen, perceived_after=seen_after, before_photo=img, after_photo=after, seed=5)
    boxes = []
    side_by_side(result, boxes)
    panels, current = [], None
    for kind, text, box in boxes:
        if kind == "panel":
            current = {"quadrant": [], "label": [], "object": []}
            panels.append(current)
        else:
            current[kind].append((text, box))

    def meet(a, b):
        return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]

    assert len(panels) == 3
    for p in panels:
        assert sorted(t for t, _ in p["quadrant"]) == ["1", "2", "3", "4"]
        names = [t for t, _ in p["label"]]
        assert len(names) == len(set(names)) == 4 and all(n.startswith("o") for n in names)  # one name each
        assert all(b[3] - b[1] >= 24 for _, b in p["label"])  # text readable at the figure's size
        for _, q in p["quadrant"]:
            assert not any(meet(q, b) for _, b in p["label"] + p["object"])
        labels = [b for _, b in p["label"]]
        assert not any(meet(a, b) for i, a in enumerate(labels) for b in labels[i + 1:])
