"""Files a reader brings to the docs' examples (their photo, their measurements, their desk), made for
tests/test_docs.py: ``python tests/docs_files.py photo|measurements|robot-desks`` in the current directory."""

from __future__ import annotations

import json
import sys


def photo() -> None:
    """photo.png: an overhead photo of a desk with six objects (deskorg.perceive.synth)."""
    import cv2

    from deskorg.perceive.synth import synth_photo

    cv2.imwrite("photo.png", synth_photo(6, seed=1).image)


def measurements() -> None:
    """measurements.csv: a stiffness and a mass for every object of scene.jsonl (docs/haptics.md)."""
    with open("scene.jsonl", encoding="utf-8") as fh:
        scene = json.loads(fh.readline())
    rows = ["id,stiffness_n_per_mm,mass_kg"]
    rows += [f"{o['id']},{0.5 + i % 3},{0.1 + 0.3 * (i % 2):.1f}" for i, o in enumerate(scene["objects"])]
    with open("measurements.csv", "w", encoding="utf-8") as fh:
        fh.write("\n".join(rows) + "\n")


def robot_desks() -> None:
    """now.jsonl and organised.jsonl: three objects a Panda at the near edge reaches, and where they go."""
    import deskorg
    from deskorg.core.catalogue import instance, load_catalogue

    cat = {c.id: c for c in load_catalogue()}
    moves = [("o1", "soda-can-red", (-0.2, -0.15), (0.15, -0.1)), ("o2", "soda-can-blue", (0.0, -0.1), (-0.15, -0.1)),
             ("o3", "stapler", (0.2, -0.15), (0.1, 0.03))]
    now = deskorg.Scene(scene="desk", objects=tuple(instance(cat[item], oid).moved(*a) for oid, item, a, _ in moves))
    goal = now.with_objects(o.moved(*m[3]) for o, m in zip(now.objects, moves))
    deskorg.write_scenes([deskorg.annotate(now)], "now.jsonl")
    deskorg.write_scenes([deskorg.annotate(goal)], "organised.jsonl")


if __name__ == "__main__":
    {"photo": photo, "measurements": measurements, "robot-desks": robot_desks}[sys.argv[1]]()
