"""Benchmark robot execution: planning latency, simulation speed, and how often the simulated robot succeeds.

Run: `python benchmarks/run.py robot` (or this file; `--quick` for a smoke run).
Every ratio compares against a baseline measured in this same run:

* planning: `make_plan` per scene (messy start -> study-shaped goal) at K = 5, 7, 10 objects,
  against annotating the goal scene (deskorg.core.annotation, the O(K^2) geometry every scene already pays);
* simulation: simulated seconds per wall second while executing plans (no frames), against
  stepping the same MuJoCo model with the gripper idle (bare physics);
* success: on the bundled study scenes (7 objects, cups and pens included) from random
  non-overlapping starts, the share of runs whose report is ok (every object within 2 cm, upright,
  goal relations exact), with the median and worst final error.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import numpy as np

from deskorg.core.annotation import annotate
from deskorg.core.datasets import load_study
from deskorg.core.geometry import overlap_area
from deskorg.robot.planner import PlanError, make_plan
from deskorg.robot.sim import build_mjcf, import_mujoco, simulate_plan
from deskorg.simulate import simulate_study


def messy_start(goal, rng):
    """The goal's objects at random, non-overlapping spots (rejection sampling), or None."""
    objs = []
    hw, hd = goal.desk.width / 2, goal.desk.depth / 2
    for o in goal.objects:
        for _ in range(2000):
            c = o.moved(rng.uniform(-hw + o.w / 2, hw - o.w / 2), rng.uniform(-hd + o.d / 2, hd - o.d / 2))
            if all(overlap_area(c, p) == 0 for p in objs):
                objs.append(c)
                break
        else:
            return None
    return goal.with_objects(objs)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer scenes")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(0)
    n_scenes = 3 if args.quick else 10

    print("planning latency per scene (median), ratio = plan / annotate")
    for k in (5, 7, 10):
        goals = simulate_study(participants=1, scenes=n_scenes, objects=k, seed=k)
        t_plan, t_ann, n_buf = [], [], 0
        for g in goals:
            cur = messy_start(g, rng)
            if cur is None:
                continue
            t = time.perf_counter()
            try:
                plan = make_plan(cur, g)
            except PlanError:
                continue
            t_plan.append(time.perf_counter() - t)
            n_buf += sum(s.kind == "buffer" for s in plan.steps)
            t = time.perf_counter()
            annotate(g)
            t_ann.append(time.perf_counter() - t)
        if t_plan:
            mp, ma = statistics.median(t_plan), statistics.median(t_ann)
            print(f"  K={k:2d}: plan {mp * 1e3:7.1f} ms, annotate {ma * 1e3:6.2f} ms, ratio {mp / ma:6.1f}x "
                  f"({len(t_plan)} scenes, {n_buf} buffer moves)")

    mujoco = import_mujoco()
    study = load_study()[:: (30 if args.quick else 10)]
    ok, errors, sim_s, wall_s = 0, [], 0.0, 0.0
    n = 0
    for goal in study:
        cur = messy_start(goal, rng)
        if cur is None:
            continue
        plan = make_plan(cur, goal)
        t = time.perf_counter()
        r = simulate_plan(plan)
        wall_s += time.perf_counter() - t
        sim_s += r.sim_time
        n += 1
        ok += r.ok
        errors += list(r.errors.values())
    # Baseline: the last plan's model stepped with the gripper idle, as long as its plan took.
    model = mujoco.MjModel.from_xml_string(build_mjcf(plan))
    data = mujoco.MjData(model)
    steps = int(r.sim_time / model.opt.timestep)
    t = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(model, data)
    bare = (steps * model.opt.timestep) / (time.perf_counter() - t)
    rtf = sim_s / wall_s
    print(f"simulation speed: {rtf:.1f} simulated s per wall s; bare physics {bare:.1f}; ratio {rtf / bare:.2f}")
    print(f"success: {ok}/{n} study scenes ok; final error median {statistics.median(errors) * 1e3:.3f} mm, "
          f"worst {max(errors) * 1e3:.3f} mm")
    return 0 if ok == n else 1


if __name__ == "__main__":
    sys.exit(main())
